//! Movement costs: redundancy-aware, collision-free motions between the tasks
//! of a part (thesis chapter 3, App. A.1), and the pairwise cost matrix.
//!
//! Pure computation: parsers take `&str`, meshes come in as vertices, results
//! are plain rows. The pipeline writes them (Parquet, MCAP).
//!
//! # API for the pipeline
//!
//! - [`catalog::parse_part`]`(toml: &str) -> Result<Part, CatalogError>`: one
//!   per-part TOML file (format documented in [`catalog`]).
//! - [`costs::movement_costs`]`(&Part, &RobotModel, &MotionParams, seed: u64)
//!   -> Result<PartCosts, MotionError>`; [`costs::movement_costs_with_meshes`]
//!   adds `meshes: &dyn Fn(&str) -> Option<TriangleMesh>` for STL
//!   obstacles (world coordinates in m, the pipeline reads the files);
//!   [`costs::costs_resolved`] runs on an already validated [`catalog::ResolvedPart`].
//!   Bad input is a [`costs::MotionError::Catalog`] listing every problem of
//!   the part (unknown robot, NaN pose, non-orthonormal rotation, empty part,
//!   duplicate task ids, coincident tasks, obstacle enclosing the base, ...):
//!   record it in the error table and go on with the next part.
//! - [`costs::PartCosts`]: `rows: Vec<CostRow>` (one per unordered task pair,
//!   i < j in file order: `costs.parquet`), `via_points: Vec<ViaPointRow>`
//!   (`via_points.parquet`), `tasks: Vec<TaskReport>` (per-task reachability),
//!   `motions: Vec<PairMotion>` (sampled joint trajectories for
//!   `sensor_msgs/msg/JointState`), `roadmap: Option<NetStats>`,
//!   `schedules: Vec<Vec<StepBest>>` (per-pair redundancy history).
//! - [`costs::configuration_costs`]`(&ResolvedPart, &RobotModel, &MotionParams,
//!   theta_step_deg, penalty) -> Result<ConfigCosts, MotionError>`: every
//!   task's grid configurations (angle x IK branch, free at the task) and the
//!   direct move between every two of them with its collision verdict, for
//!   configuration-consistent sequencing (GTSP).
//! - [`params::MotionParams`] (serde, `deny_unknown_fields`, thesis defaults,
//!   `schemars::JsonSchema` for the pipeline's params schema):
//!   `method = "direct" | "graph" | "adaptive" | "prm"`, `law = "cubic" |
//!   "trapezoidal"`, `redundancy = { steps_deg, window_multipliers, refine,
//!   refine_max_evals, refine_stall_evals }`, `tool`, `graph`, `adaptive`,
//!   `prm`, check step, margin, output sampling period.
//! - [`generator::generate`]`(n_parts, &GeneratorParams, seed) -> Vec<Part>`
//!   and [`generator::to_toml`]: seeded catalogs of part variants (example
//!   binary `generate_catalog`).
//!
//! - [`costs::costs_reusing`] with a [`family::Reuse`]: pair results shared
//!   between the variants of a part family and across runs, keyed by
//!   content hashes, rows identical to costing alone ([`family`]);
//!   [`family::variants::generate_families`] generates such families.
//!
//! Parallelism: pairs of a part (and its tasks' reach reports, its net's
//! points and branches, its all-pairs shortest times) run on the current
//! rayon pool with work stealing, so a part alone keeps every core busy;
//! run parts in parallel outside. Deterministic: same inputs and seed, same
//! rows.
//!
//! # Modules
//!
//! [`law`] motion laws and splines (eq. 10, 20-21), [`redundancy`] the
//! Table 2 grid and refinement, [`nelder_mead`], [`dijkstra`], [`scene`]
//! robot + tool + obstacles and the planner's checks (the obstacles and
//! their capsule test are `spindle-geometry`'s), [`roadmap`] graph net (eq. 9) and PRM, [`methods`] direct and
//! roadmap objectives (eq. 11), [`repulsion`] (eq. 12-19), [`adaptive`]
//! (3.6, eq. 22), [`penalty`] configuration penalties, [`costs`] the stage,
//! [`catalog`], [`params`], [`generator`], [`family`] variant families and reuse.
pub mod adaptive;
pub mod catalog;
pub mod concave_parts;
pub mod costs;
pub mod dijkstra;
pub mod family;
pub mod generator;
pub mod law;
pub mod methods;
pub mod nelder_mead;
pub mod params;
pub mod penalty;
pub mod redundancy;
mod release;
pub mod repulsion;
pub mod roadmap;
pub mod rrt;
pub mod scene;
