//! The `movement_costs` stage for one part: validation, per-task reachability,
//! the roadmap built once, every unordered task pair planned in parallel
//! (rayon), and the rows the pipeline writes (costs, via points, task
//! reports, sampled joint trajectories for MCAP `JointState`).

use crate::catalog::{CatalogErrors, Part, ResolvedPart};
use crate::family::touch::Touched;
use crate::family::{ssv_bits, Deps, Origin, PairCounts, PairKey, PairResult, Reuse};
use crate::params::{Method, MotionParams};
use crate::penalty::ConfigPenalty;
use crate::redundancy::StepBest;
use crate::roadmap::workpiece_ssv;
use crate::roadmap::{NetStats, Roadmap};
use crate::scene::{CertificationStats, ExactPhaseStats, HitDetail, Scene};
use rayon::prelude::*;
use spindle_geometry::model::RobotModel;

mod configs;
mod pairs;
mod reports;

pub use configs::{configuration_costs, ConfigCosts, ConfigLeg, TaskConfig};
use pairs::{pair_result, plan_pair};
use reports::{task_report, with_contacts};

/// Why a part could not be processed at all.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionError {
    /// The part's data is invalid (every problem listed).
    #[error(transparent)]
    Catalog(#[from] CatalogErrors),
    /// The robot could not be mounted or lacks what the method needs.
    #[error("part {part}: robot {robot}: {reason}")]
    Robot {
        /// Part id.
        part: String,
        /// Robot name.
        robot: String,
        /// What is wrong.
        reason: String,
    },
    /// A parameter is out of its range.
    #[error("parameter {name}: {reason}")]
    Parameter {
        /// Parameter name.
        name: String,
        /// What is wrong.
        reason: String,
    },
}

/// One row of `costs.parquet`: the best motion between two tasks.
#[derive(Debug, Clone, PartialEq)]
pub struct CostRow {
    /// Part id.
    pub part_id: String,
    /// First task id (the motion starts here).
    pub task_a: String,
    /// Second task id.
    pub task_b: String,
    /// Movement time, s (infinite when infeasible).
    pub time_s: f64,
    /// Redundant angle at A, rad.
    pub theta_a_rad: f64,
    /// Redundant angle at B, rad.
    pub theta_b_rad: f64,
    /// IK branch at A.
    pub branch_a: String,
    /// IK branch at B.
    pub branch_b: String,
    /// Method name.
    pub method: String,
    /// Number of via points of the motion.
    pub via_count: u32,
    /// True when the motion is collision-free by the planner's check.
    pub feasible: bool,
    /// Why the pair is infeasible (or why the direct move is flagged).
    pub reason: Option<String>,
    /// Best time on the redundancy grid before refinement, s.
    pub coarse_time_s: f64,
    /// theta_A of the grid optimum, rad.
    pub coarse_theta_a_rad: f64,
    /// theta_B of the grid optimum, rad.
    pub coarse_theta_b_rad: f64,
    /// Half the sum of the end configurations' penalties, s (0 without a penalty).
    pub penalty_s: f64,
    /// Configuration at A of the chosen motion, rad (empty when none).
    pub joints_a_rad: Vec<f64>,
    /// Configuration at B of the chosen motion, rad (empty when none).
    pub joints_b_rad: Vec<f64>,
    /// Infeasible or flagged pair: the robot body in the first contact of
    /// the last candidate motion its search found blocked (adaptive method:
    /// of the direct move between its best end configurations).
    pub blocked_body: Option<String>,
    /// The obstacle of that contact.
    pub blocked_obstacle: Option<String>,
}

/// One row of `via_points.parquet`.
#[derive(Debug, Clone, PartialEq)]
pub struct ViaPointRow {
    /// Part id.
    pub part_id: String,
    /// First task id.
    pub task_a: String,
    /// Second task id.
    pub task_b: String,
    /// Order along the motion, from 0.
    pub index: u32,
    /// Joint vector, rad.
    pub joints_rad: Vec<f64>,
    /// Wrist-centre position (world), m.
    pub wrist_m: [f64; 3],
}

/// Reachability of one task.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskReport {
    /// Part id.
    pub part_id: String,
    /// Task id.
    pub task: String,
    /// True when some theta and branch reach it without collision.
    pub reachable: bool,
    /// Grid angles (step 1 of the schedule) with at least one collision-free branch.
    pub feasible_thetas: u32,
    /// Grid angles tried.
    pub thetas_tried: u32,
    /// Why the task is unreachable.
    pub reason: Option<String>,
    /// Duration of the task's own path, s.
    pub task_duration_s: f64,
    /// Unreachable by collision: what its least-colliding IK solution over
    /// the tried angles touches (body, obstacle, signed distance).
    pub contact: Option<HitDetail>,
}

/// The best motion of a pair, sampled for `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, PartialEq)]
pub struct PairMotion {
    /// First task id.
    pub task_a: String,
    /// Second task id.
    pub task_b: String,
    /// Sample times from the motion's start, s.
    pub time_s: Vec<f64>,
    /// Joint positions per sample, rad.
    pub positions_rad: Vec<Vec<f64>>,
}

/// Everything `movement_costs` produces for one part.
#[derive(Debug, Clone)]
pub struct PartCosts {
    /// Part id.
    pub part_id: String,
    /// One row per unordered task pair (i < j in task order).
    pub rows: Vec<CostRow>,
    /// Via points of every feasible pair.
    pub via_points: Vec<ViaPointRow>,
    /// Per-task reachability.
    pub tasks: Vec<TaskReport>,
    /// Best motion of every pair with a motion (feasible or, for `direct`, flagged).
    pub motions: Vec<PairMotion>,
    /// Counts of the graph net or PRM roadmap.
    pub roadmap: Option<NetStats>,
    /// Per-step redundancy history of every pair, same order as `rows`.
    pub schedules: Vec<Vec<StepBest>>,
    /// What the exact phase did for this part (capsule hits it judged, cleared, and its time).
    pub exact: ExactPhaseStats,
    /// What the certified motion checks did for this part (certified, refused, configurations, time).
    pub certification: CertificationStats,
}

/// Computes the movement costs of every task pair of `part` (no mesh obstacles).
///
/// `seed` drives the PRM; every other method is deterministic.
pub fn movement_costs(
    part: &Part,
    robot: &RobotModel,
    params: &MotionParams,
    seed: u64,
) -> Result<PartCosts, MotionError> {
    movement_costs_with_meshes(part, &|_| None, robot, params, seed)
}

/// [`movement_costs`] with mesh obstacles: `meshes(path)` returns the world
/// vertices (m) of the STL a mesh obstacle names.
pub fn movement_costs_with_meshes(
    part: &Part,
    meshes: &dyn Fn(&str) -> Option<spindle_geometry::stl::TriangleMesh>,
    robot: &RobotModel,
    params: &MotionParams,
    seed: u64,
) -> Result<PartCosts, MotionError> {
    let resolved = part.validate(robot.name(), meshes)?;
    costs_resolved(&resolved, robot, params, seed)
}

/// Warnings about a part's mesh obstacles, one line each naming the obstacle:
/// an open or non-manifold mesh (treated as a surface, not a solid) and a
/// mesh more than ten times the robot's reach across (a wrong `scale_to_m`).
pub fn mesh_warnings(part: &ResolvedPart, robot: &RobotModel) -> Vec<String> {
    let reach_m = robot.reach_bound_m();
    let mut out = Vec::new();
    for o in &part.obstacles {
        let spindle_geometry::Obstacle::Mesh(m) = &o.shape else {
            continue;
        };
        if !m.is_solid() {
            out.push(format!(
                "part {}: obstacle {}: the mesh is open or not manifold; it is checked as a surface, not a solid",
                part.id.0, o.id
            ));
        }
        let span_m = 2.0 * m.obb.half_extents_m.norm();
        if span_m > 10.0 * reach_m {
            out.push(format!(
                "part {}: obstacle {}: the mesh spans {span_m:.1} m, more than ten times the robot's reach ({reach_m:.2} m): check scale_to_m (mesh units)",
                part.id.0, o.id
            ));
        }
    }
    out
}

fn robot_err(part: &ResolvedPart, robot: &RobotModel, reason: String) -> MotionError {
    MotionError::Robot {
        part: part.id.0.clone(),
        robot: robot.name().into(),
        reason,
    }
}

/// The pipeline's per-part work on an already validated part.
pub fn costs_resolved(
    part: &ResolvedPart,
    robot: &RobotModel,
    params: &MotionParams,
    seed: u64,
) -> Result<PartCosts, MotionError> {
    costs_resolved_with_penalty(part, robot, params, seed, None)
}

/// [`costs_resolved`] with a configuration penalty: configurations it rejects
/// are never used, and every method minimises movement time plus half of
/// each end's penalty (`time_s` stays the movement time, `penalty_s` the
/// half-sum).
pub fn costs_resolved_with_penalty(
    part: &ResolvedPart,
    robot: &RobotModel,
    params: &MotionParams,
    seed: u64,
    penalty: Option<&dyn ConfigPenalty>,
) -> Result<PartCosts, MotionError> {
    costs_reusing(part, robot, params, seed, penalty, None).map(|(c, _)| c)
}

/// [`costs_resolved_with_penalty`] taking pair results from `reuse` where
/// their content key matches and offering it every pair it computes. The
/// rows are identical to costing the part alone: a pair is reused only
/// when everything it depends on (robot, mount, tool, parameters, seed,
/// every obstacle, both task poses; see [`crate::family`]) hashes the same.
/// The roadmap is built only when some pair has to be computed.
pub fn costs_reusing(
    part: &ResolvedPart,
    robot: &RobotModel,
    params: &MotionParams,
    seed: u64,
    penalty: Option<&dyn ConfigPenalty>,
    reuse: Option<&Reuse>,
) -> Result<(PartCosts, PairCounts), MotionError> {
    let departure = params.graph.departure_mm;
    if !(departure.is_finite() && departure >= 0.0) {
        return Err(MotionError::Parameter {
            name: "graph.departure_mm".into(),
            reason: format!("{departure} is not a distance >= 0"),
        });
    }
    // A steering penalty depends on per-task data outside the keys: nothing is reused under one.
    let reuse = reuse.filter(|_| penalty.is_none());
    let mut scene = Scene::new(robot, part, params)
        .map_err(|r| robot_err(part, robot, r))?
        .with_penalty(penalty);
    if let Some(r) = reuse {
        scene = scene
            .with_shadows(r.shadows.iter().map(|s| s.1.clone()).collect())
            .with_ik_memo(r.ik_memo());
    }
    if matches!(params.method, Method::Graph) && (scene.dof() != 6 || !scene.model.has_closed_form_ik()) {
        return Err(robot_err(
            part,
            robot,
            "the graph method needs a 6-axis arm with a spherical wrist".into(),
        ));
    }
    let part_id = part.id.0.clone();
    let (tasks, task_touch): (Vec<_>, Vec<Touched>) = (0..part.tasks.len())
        .into_par_iter()
        .map(|t| scene.record(|| task_report(&scene, t)))
        .unzip();
    let tasks = with_contacts(&scene, tasks);
    let ssv = match params.method {
        Method::Graph => ssv_bits(workpiece_ssv(&scene)),
        _ => None,
    };
    let n = part.tasks.len();
    let pairs: Vec<(usize, usize)> = (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).collect();
    let keys: Vec<Option<PairKey>> = pairs
        .iter()
        .map(|&(a, b)| reuse.map(|r| r.pair_key(part, a, b)))
        .collect();
    let mut counts = PairCounts::default();
    let mut found: Vec<Option<std::sync::Arc<PairResult>>> = keys
        .iter()
        .map(|key| {
            let (r, k) = (reuse?, key.as_ref()?);
            let (hit, origin) = r.find(k, ssv)?;
            match origin {
                Origin::Family => counts.reused += 1,
                Origin::Cache => counts.cached += 1,
            }
            Some(hit)
        })
        .collect();
    let missing: Vec<usize> = (0..pairs.len()).filter(|&i| found[i].is_none()).collect();
    counts.computed = missing.len();
    let (roadmap, net_touch) = scene.record(|| {
        if missing.is_empty() {
            return None;
        }
        match params.method {
            Method::Graph => Roadmap::graph(&scene),
            Method::Prm => {
                let configs: Vec<Vec<f64>> = (0..part.tasks.len())
                    .flat_map(|t| {
                        scene
                            .task_configs(t, 0.0)
                            .iter()
                            .map(|c| c.q.clone())
                            .collect::<Vec<_>>()
                    })
                    .collect();
                Some(Roadmap::prm(&scene, &configs, seed))
            }
            _ => None,
        }
    });
    // Work stealing over the pairs: a large part alone keeps every core busy.
    let computed: Vec<_> = missing
        .par_iter()
        .with_max_len(1)
        .map(|&i| {
            let (a, b) = pairs[i];
            // The pair also rests on the net and on both tasks' reach reports:
            // their marks seed its recording, so its checks skip what they marked.
            let mut seed_marks = net_touch.clone();
            seed_marks.merge(&task_touch[a]);
            seed_marks.merge(&task_touch[b]);
            scene.record_from(seed_marks, || {
                let r = plan_pair(&scene, roadmap.as_ref(), &tasks, a, b, seed);
                pair_result(&scene, &tasks, a, b, r)
            })
        })
        .collect();
    for (i, (r, touched)) in missing.into_iter().zip(computed) {
        let deps = match reuse {
            Some(reuse) => reuse.deps(&touched, ssv),
            None => Deps {
                own: Vec::new(),
                evaluated: Vec::new(),
                touched: Vec::new(),
                ssv,
            },
        };
        let r = std::sync::Arc::new(PairResult {
            row: r.row,
            via_points: r.via_points,
            motion: r.motion,
            steps: r.steps,
            deps,
        });
        if let (Some(reuse), Some(key)) = (reuse, &keys[i]) {
            reuse.store.put(key.clone(), r.clone());
        }
        found[i] = Some(r);
    }
    let mut out = PartCosts {
        part_id: part_id.clone(),
        rows: Vec::with_capacity(pairs.len()),
        via_points: Vec::new(),
        tasks,
        motions: Vec::new(),
        roadmap: roadmap.as_ref().map(|r| r.stats),
        schedules: Vec::with_capacity(pairs.len()),
        exact: ExactPhaseStats::default(),
        certification: CertificationStats::default(),
    };
    for ((a, b), r) in pairs.into_iter().zip(found) {
        let r = r.expect("every pair found or computed");
        let (ta, tb) = (&part.tasks[a].id.0, &part.tasks[b].id.0);
        out.rows.push(CostRow {
            part_id: part_id.clone(),
            task_a: ta.clone(),
            task_b: tb.clone(),
            ..r.row.clone()
        });
        out.via_points.extend(r.via_points.iter().map(|v| ViaPointRow {
            part_id: part_id.clone(),
            task_a: ta.clone(),
            task_b: tb.clone(),
            ..v.clone()
        }));
        if let Some(m) = &r.motion {
            out.motions.push(PairMotion {
                task_a: ta.clone(),
                task_b: tb.clone(),
                ..m.clone()
            });
        }
        out.schedules.push(r.steps.clone());
    }
    out.exact = scene.exact_stats();
    out.certification = scene.certification_stats();
    Ok((out, counts))
}

/// The full-turn grid of redundant angles with step `step_deg`, from -180 deg, rad.
pub(crate) fn theta_grid(step_deg: f64) -> Vec<f64> {
    let n = (360.0 / step_deg).round().max(1.0) as usize;
    (0..n).map(|k| (-180.0 + k as f64 * step_deg).to_radians()).collect()
}
