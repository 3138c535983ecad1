//! Robots, kinematics and collision geometry (thesis 3.2, 3.3.1, 3.5, App. A.1).
//!
//! Pure computation: parsers take `&str` / `&[u8]`, files are resolved by the
//! caller. SI units inside (m, rad); the model file uses mm and degrees.
//!
//! # API for the pipeline and the motion planners
//!
//! Models
//! - [`RobotModel::from_toml`]`(text, file) -> Result<RobotModel, ModelError>`;
//!   [`RobotModel::shipped`]`("viper_s650" | "kuka_kr180_r2500")`;
//!   [`urdf::load`]`(xml, file, resolver, &UrdfOptions) -> Result<UrdfImport, UrdfError>`
//!   (resolver: `Fn(&str) -> Result<Vec<u8>, String>` maps a mesh file name to its bytes;
//!   the import reports each link's fitted capsule radius and volume overshoot; links rigid
//!   below the tip become the tool's bodies). [`urdf_file::UrdfModelFile`] is the TOML model
//!   file over a URDF (tip, TCP and contact links, or tool bodies for a bare arm).
//! - [`RobotFile`] is the serde/JSON-Schema type of the TOML file; its `[[tool.bodies]]`
//!   ([`ToolBodyRow`]) name the tool's bodies (primitives or STL meshes, read through
//!   [`RobotModel::from_toml_with_meshes`]), kept as [`ToolBody`]s ([`PlainModel::tool_bodies`]).
//!
//! Kinematics
//! - [`fk::fk`]`(&model, &q) -> Result<Fk, ModelError>` (every link frame + flange + tool, `Isometry3<f64>`);
//!   [`fk::fk_tool`]; [`fk::jacobian`]`(&model, &q) -> Matrix6xX` (tool point, linear rows first).
//! - [`ik::solve`]`(&model, &world_from_tool) -> Result<Vec<IkSolution>, Unreachable>`:
//!   every branch (multi-turn copies, limits): closed form by subproblem decomposition for 6R
//!   arms with a spherical wrist, three parallel axes or intersecting axes, a 1-D search for a
//!   general arm with a spherical wrist, the redundant joint of 7R arms sampled on a grid
//!   ([`ik::solve_samples`], [`ik::redundant_grid`], [`RobotModel::with_redundant_step`]), numeric
//!   otherwise; [`ik::solver`]`(&model)` says which; [`IkSolution`]` { joints, branch: Option<Branch> }`,
//!   [`Unreachable`]` { by_m, cause }`.
//! - [`ik::solve_wrist_centre`]`(&model, &world_wrist) -> Result<Vec<ArmSolution>, Unreachable>` (joints 1-3);
//!   [`ik::wrist_centre`]`(&model, &world_from_tool)`; [`ik::wrist_centre_in_tool`].
//! - [`ik::solve_numeric`]`(&model, &target, initial, &NumericIkParams{seed, ..})`; [`ik::branch_of`]`(&model, &q)`.
//! - [`redundancy::tool_target`]`(&world_from_task, theta_rad)` = task frame rotated about its z;
//!   [`redundancy::window`], [`redundancy::sweep`].
//!
//! Collision
//! - Obstacles: [`Obb`] (from six eq. 63 planes or centre/half-extents/rotation), [`HalfSpace`], [`ConvexPlanes`],
//!   [`MeshObstacle`] (STL via [`stl::parse_stl`], automatic OBB); [`Obstacle`], [`Scene`].
//! - [`collision::check`]`(&model, &scene, &q) -> Result<CollisionReport, ModelError>` (contacts with
//!   signed distance and closest points), [`collision::check_with`], [`collision::is_free`],
//!   [`collision::distances`], [`collision::min_distance`], [`collision::point_distances`].
//! - [`collision::check_segment`]`(&model, &scene, &qa, &qb, &SegmentParams) -> Result<SegmentCheck, _>`:
//!   certified straight joint moves (bound documented there and in [`motion_bound`]).
//! - Self-collision: one rule, [`self_pairs::pairs_among`] (wrist side against arm side, at least
//!   three joints apart, apart at the zero configuration), behind
//!   [`RobotModel::self_collision_pairs`] and the planner's scene (its capsules and the tool's).
//! - Batches: [`batch::PlaneSet`], [`batch::CapsuleSoa`] (`push_configuration` runs FK into a reused
//!   buffer), [`batch::candidates`] (eq. 65, SIMD layout); [`collision::check_fk`] on precomputed FK.
//! - Exactness: capsule-box and capsule-half-space distances are closed form while separated
//!   ([`obstacle::segment_obb_distance`]); parry3d gives penetration depths and mesh distances
//!   (within [`collision::MESH_DISTANCE_TOL_M`]); every parry call sits in [`exact`].
//!
//! Output for the CLI: [`report::PoseReport`], [`report::SolutionsReport`] (serde `Serialize`).
//!
//! # Layering
//!
//! The module import graph has no cycle (checked by `tests/module_graph.rs`). Bottom to top:
//!
//! 1. Leaves: [`capsule`], [`error`], [`stl`], [`concave`], [`shapes`] (planes and boxes), then
//!    [`exact`] (every parry call) and [`obstacle`] (the obstacle types, over both).
//! 2. The plain model: [`plain`] ([`PlainModel`]: kinematic tree, joints, limits, tool and its
//!    bodies, capsules, meshes, hulls, validated), [`model_file`] (the TOML file into a plain
//!    model) and [`tool_file`] (its `[[tool.bodies]]`); they import no kinematics or collision
//!    module.
//! 3. What sees only the plain model: [`fk`], the IK solver modules (`ik::select` and the
//!    subproblem, spherical, chain, turn and numeric modules), [`motion_bound`], [`self_pairs`].
//! 4. [`model`]: [`RobotModel`] = a plain model + the caches derived from it once by layer 3 (the
//!    IK solver, the sweep bound, the self-collision pairs); it dereferences to [`PlainModel`].
//! 5. What takes the robot model: the IK entry points ([`ik::solve`] and friends), [`collision`],
//!    [`batch`], [`redundancy`], [`report`], [`urdf`].

#![warn(missing_docs)]

pub mod batch;
pub mod capsule;
pub mod collision;
pub mod concave;
pub mod error;
pub mod exact;
pub mod fk;
pub mod ik;
pub mod model;
pub mod model_file;
pub mod motion_bound;
pub mod obstacle;
pub mod plain;
pub mod redundancy;
pub mod report;
pub mod revolved;
pub mod self_pairs;
pub mod shapes;
pub mod stl;
pub mod tool_file;
pub mod urdf;
pub mod urdf_file;

pub use capsule::{Capsule, CapsuleFit};
pub use collision::{CollisionParams, CollisionReport, Contact, Other, PairDistance, SegmentCheck, SegmentParams};
pub use error::{MeshError, ModelError, ObstacleError, UrdfError};
pub use fk::Fk;
pub use ik::{ArmSolution, Branch, Elbow, IkSolution, NumericIkParams, Shoulder, Unreachable, UnreachableCause, Wrist};
pub use ik::{RedundantSample, Singularity, SolverInfo, SolverKind};
pub use model::{
    Body, JointSpec, LinkCapsule, LinkHull, LinkId, LinkMesh, Motion, PlainModel, RobotFile, RobotModel, ToolBody,
    ToolBodyRow, SHIPPED_MODELS,
};
pub use motion_bound::SweepBound;
pub use obstacle::{ConvexPlanes, HalfSpace, MeshObstacle, Obb, Obstacle, ObstacleId, Plane, Scene};
