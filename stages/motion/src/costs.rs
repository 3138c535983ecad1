//! The `movement_costs` stage for one part: validation, per-task reachability,
//! the roadmap built once, every unordered task pair planned in parallel
//! (rayon), and the rows the pipeline writes (costs, via points, task
//! reports, sampled joint trajectories for MCAP `JointState`).

use crate::adaptive;
use crate::catalog::{CatalogErrors, Part, ResolvedPart};
use crate::family::touch::Touched;
use crate::family::{ssv_bits, Deps, Origin, PairCounts, PairKey, PairResult, Reuse};
use crate::law::point_to_point;
use crate::methods::{half_penalty_s, DirectObjective, Plan, RoadmapObjective};
use crate::params::{Method, MotionParams};
use crate::penalty::ConfigPenalty;
use crate::redundancy::{search, Candidate, RedundancyResult, StepBest};
use crate::roadmap::workpiece_ssv;
use crate::roadmap::{NetStats, Roadmap};
use crate::rrt;
use crate::scene::{Config, ExactPhaseStats, Hit, HitDetail, Scene};
use nalgebra::Point3;
use rayon::prelude::*;
use spindle_geometry::model::RobotModel;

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
    /// the direct move between its best end configurations.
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
    // An upper bound on the reach: every link translation plus the tool.
    let reach_m: f64 = robot
        .bodies()
        .iter()
        .map(|b| b.pre.translation.vector.norm() + b.post.translation.vector.norm())
        .sum::<f64>()
        + robot.flange_from_tool().translation.vector.norm();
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
        scene = scene.with_shadows(r.shadows.iter().map(|s| s.1.clone()).collect());
    }
    if matches!(params.method, Method::Graph) && (scene.dof() != 6 || !scene.model.has_closed_form_ik()) {
        return Err(robot_err(
            part,
            robot,
            "the graph method needs a 6-axis arm with a spherical wrist".into(),
        ));
    }
    let part_id = part.id.0.clone();
    let (tasks, task_touch): (Vec<TaskReport>, Vec<Touched>) = (0..part.tasks.len())
        .into_par_iter()
        .map(|t| scene.record(|| task_report(&scene, t)))
        .unzip();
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
    let mut found: Vec<Option<std::sync::Arc<PairResult>>> = pairs
        .iter()
        .zip(&keys)
        .map(|(&(a, b), key)| {
            let (r, k) = (reuse?, key.as_ref()?);
            let (hit, origin) = r.find(k, a, b, ssv)?;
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
    for (i, ((r, o), touched)) in missing.into_iter().zip(computed) {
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
            rrt_indices: o,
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
    Ok((out, counts))
}

/// The rows of one planned pair (ids as in this part; a reused result gets
/// the reusing part's ids) and the task indices it is bound to.
fn pair_result(
    scene: &Scene,
    tasks: &[TaskReport],
    a: usize,
    b: usize,
    r: PairOutcome,
) -> (PairRows, Option<(usize, usize)>) {
    let params = scene.params;
    let part_id = &scene.part.id.0;
    let (ta, tb) = (scene.part.tasks[a].id.0.clone(), scene.part.tasks[b].id.0.clone());
    let (coarse_t, cta, ctb) = r.coarse.map_or((f64::INFINITY, 0.0, 0.0), |c| c);
    let mut row = CostRow {
        part_id: part_id.clone(),
        task_a: ta.clone(),
        task_b: tb.clone(),
        time_s: f64::INFINITY,
        theta_a_rad: 0.0,
        theta_b_rad: 0.0,
        branch_a: String::new(),
        branch_b: String::new(),
        method: r.method.unwrap_or(params.method.name()).into(),
        via_count: 0,
        feasible: false,
        reason: r.reason.clone(),
        coarse_time_s: coarse_t,
        coarse_theta_a_rad: cta,
        coarse_theta_b_rad: ctb,
        penalty_s: 0.0,
        joints_a_rad: Vec::new(),
        joints_b_rad: Vec::new(),
        blocked_body: None,
        blocked_obstacle: None,
    };
    let blocked = r.best.as_ref().map_or(true, |b| b.2.detail.collides);
    if blocked && tasks[a].reachable && tasks[b].reachable {
        if let Some(d) = blocking_contact(scene, a, b, r.best.as_ref().map(|b| (b.0, b.1))) {
            row.blocked_body = Some(d.body);
            row.blocked_obstacle = Some(d.obstacle);
        }
    }
    let mut via_points = Vec::new();
    let mut motion = None;
    if let Some((th_a, th_b, c)) = r.best {
        row.time_s = c.time_s;
        row.penalty_s = c.penalty_s;
        row.joints_a_rad = c.detail.joints_a_rad.clone();
        row.joints_b_rad = c.detail.joints_b_rad.clone();
        row.theta_a_rad = th_a;
        row.theta_b_rad = th_b;
        row.branch_a = c.branch_a;
        row.branch_b = c.branch_b;
        row.via_count = c.detail.via_points.len() as u32;
        row.feasible = !c.detail.collides;
        if c.detail.collides {
            row.reason = Some("direct move collides".into());
        }
        for (k, q) in c.detail.via_points.iter().enumerate() {
            let w = scene.arm_wrist_centre(q);
            via_points.push(ViaPointRow {
                part_id: part_id.clone(),
                task_a: ta.clone(),
                task_b: tb.clone(),
                index: k as u32,
                joints_rad: q.clone(),
                wrist_m: [w.x, w.y, w.z],
            });
        }
        let samples = c.detail.trajectory.sample(params.trajectory_period_s);
        motion = Some(PairMotion {
            task_a: ta,
            task_b: tb,
            time_s: samples.iter().map(|s| s.0).collect(),
            positions_rad: samples.into_iter().map(|s| s.1).collect(),
        });
    }
    let rows = PairRows {
        row,
        via_points,
        motion,
        steps: r.steps,
    };
    // The fallback's seed mixes in the task indices: valid for these indices only.
    (rows, r.rrt_tried.then_some((a, b)))
}

/// A planned pair's rows.
struct PairRows {
    row: CostRow,
    via_points: Vec<ViaPointRow>,
    motion: Option<PairMotion>,
    steps: Vec<StepBest>,
}

/// The first contact of the direct move between the end configurations of
/// a blocked pair: at the given angles when the pair has a (colliding)
/// motion, else at the first grid angles where each task has a free
/// configuration (first branch of each).
fn blocking_contact(scene: &Scene, a: usize, b: usize, thetas: Option<(f64, f64)>) -> Option<HitDetail> {
    let grid = theta_grid(scene.params.redundancy.steps_deg.first().copied().unwrap_or(30.0));
    let first = |t: usize, at: Option<f64>| {
        at.into_iter()
            .chain(grid.iter().copied())
            .find_map(|th| scene.task_configs(t, th).first().map(|c| c.q.clone()))
    };
    let qa = first(a, thetas.map(|t| t.0))?;
    let qb = first(b, thetas.map(|t| t.1))?;
    let traj = point_to_point(scene.params.law, &scene.limits, &qa, &qb);
    let (_, q, hit) = scene.check_trajectory(&traj, Some(&scene.exemption(a, b)))?;
    Some(scene.hit_detail(&q, &hit))
}

/// The outcome of one pair before it becomes rows.
struct PairOutcome {
    best: Option<(f64, f64, Candidate<Plan>)>,
    coarse: Option<(f64, f64, f64)>,
    steps: Vec<StepBest>,
    reason: Option<String>,
    /// The method that found the motion when not the stage's own (the RRT-Connect fallback).
    method: Option<&'static str>,
    /// Whether the RRT-Connect fallback ran (its seed depends on the task indices).
    rrt_tried: bool,
}

/// RRT-Connect between the end configurations of a pair the roadmap could
/// not connect: configuration pairs over the first grid step, fastest direct
/// move first, `rrt.attempts` of them, each seeded from `seed` and the pair.
fn rrt_fallback(scene: &Scene, a: usize, b: usize, seed: u64) -> Option<(f64, f64, Candidate<Plan>)> {
    let params = scene.params;
    let grid = theta_grid(params.redundancy.steps_deg.first().copied().unwrap_or(30.0));
    let configs = |t: usize| -> Vec<(f64, Config)> {
        grid.iter()
            .flat_map(|&th| {
                scene
                    .task_configs(t, th)
                    .iter()
                    .map(|c| (th, c.clone()))
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let (ca, cb) = (configs(a), configs(b));
    let mut pairs: Vec<(f64, usize, usize)> = Vec::with_capacity(ca.len() * cb.len());
    for (i, x) in ca.iter().enumerate() {
        for (j, y) in cb.iter().enumerate() {
            let t = point_to_point(params.law, &scene.limits, &x.1.q, &y.1.q).duration_s();
            pairs.push((t + half_penalty_s(&x.1, &y.1), i, j));
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let exempt = scene.exemption(a, b);
    pairs
        .iter()
        .take(params.rrt.attempts)
        .enumerate()
        .find_map(|(k, &(_, i, j))| {
            let pair_seed = seed ^ ((a as u64) << 40 | (b as u64) << 20 | k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            let (x, y) = (&ca[i], &cb[j]);
            let (trajectory, via_points) = rrt::connect(scene, &x.1.q, &y.1.q, &exempt, &params.rrt, pair_seed)?;
            Some((
                x.0,
                y.0,
                Candidate {
                    time_s: trajectory.duration_s(),
                    penalty_s: half_penalty_s(&x.1, &y.1),
                    branch_a: x.1.branch.clone(),
                    branch_b: y.1.branch.clone(),
                    detail: Plan {
                        trajectory,
                        via_points,
                        collides: false,
                        joints_a_rad: x.1.q.clone(),
                        joints_b_rad: y.1.q.clone(),
                    },
                },
            ))
        })
}

fn plan_pair(
    scene: &Scene,
    roadmap: Option<&Roadmap>,
    tasks: &[TaskReport],
    a: usize,
    b: usize,
    seed: u64,
) -> PairOutcome {
    let unreachable: Vec<String> = [a, b]
        .iter()
        .filter(|&&t| !tasks[t].reachable)
        .map(|&t| {
            format!(
                "task {} unreachable: {}",
                tasks[t].task,
                tasks[t].reason.clone().unwrap_or_default()
            )
        })
        .collect();
    if !unreachable.is_empty() {
        return PairOutcome {
            best: None,
            coarse: None,
            steps: Vec::new(),
            reason: Some(unreachable.join("; ")),
            method: None,
            rrt_tried: false,
        };
    }
    let params = scene.params;
    let summarize = |r: RedundancyResult<Plan>, none_reason: &str| {
        let coarse = r.coarse.as_ref().map(|(x, y, c)| (c.time_s, *x, *y));
        let reason = r.best.is_none().then(|| none_reason.to_string());
        PairOutcome {
            best: r.best,
            coarse,
            steps: r.steps,
            reason,
            method: None,
            rrt_tried: false,
        }
    };
    match params.method {
        Method::Direct => {
            let mut obj = DirectObjective::new(scene, a, b);
            summarize(search(&mut obj, &params.redundancy), "no branch pair reachable")
        }
        Method::Graph | Method::Prm => {
            let Some(map) = roadmap else {
                // No workpiece body to build a net around: only direct moves.
                let mut obj = DirectObjective::new(scene, a, b);
                let mut r = summarize(search(&mut obj, &params.redundancy), "no branch pair reachable");
                if r.best.as_ref().is_some_and(|b| b.2.detail.collides) {
                    r.reason = Some("no net (no workpiece body) and the direct move collides".into());
                    r.best = None;
                }
                return r;
            };
            let (max_re, max_fail) = if params.method == Method::Graph {
                (params.graph.max_recompute, params.graph.max_failed_checks)
            } else {
                (params.prm.max_recompute, params.prm.max_failed_checks)
            };
            let departures = params.method == Method::Graph && params.graph.departure_mm > 0.0;
            let mut obj = RoadmapObjective::new(scene, map, a, b, max_re, max_fail, departures);
            let mut r = summarize(
                search(&mut obj, &params.redundancy),
                "no collision-free path over the roadmap",
            );
            if r.best.is_none() && params.rrt.enabled {
                r.rrt_tried = true;
                match rrt_fallback(scene, a, b, seed) {
                    Some(found) => {
                        r.best = Some(found);
                        r.reason = None;
                        r.method = Some("rrt_connect");
                    }
                    None => {
                        r.reason = Some(format!(
                            "no collision-free path over the roadmap, nor by RRT-Connect ({} attempts x {} samples)",
                            params.rrt.attempts, params.rrt.max_samples
                        ))
                    }
                }
            }
            r
        }
        Method::Adaptive => {
            let mut obj = DirectObjective::new(scene, a, b);
            let mut grid_params = params.redundancy.clone();
            grid_params.refine = false;
            let first = search(&mut obj, &grid_params);
            let Some((ta, tb, c)) = first.best else {
                return PairOutcome {
                    best: None,
                    coarse: None,
                    steps: first.steps,
                    reason: Some("no branch pair reachable".into()),
                    method: None,
                    rrt_tried: false,
                };
            };
            let (start, best) = adaptive::plan(scene, a, b, (ta, tb, &c.branch_a, &c.branch_b));
            let coarse = start
                .as_ref()
                .map(|s| (s.candidate.time_s, s.theta_a_rad, s.theta_b_rad));
            let reason = best
                .is_none()
                .then(|| "repulsion found no collision-free path".to_string());
            PairOutcome {
                best: best.map(|r| (r.theta_a_rad, r.theta_b_rad, r.candidate)),
                coarse,
                steps: first.steps,
                reason,
                method: None,
                rrt_tried: false,
            }
        }
    }
}

/// The full-turn grid of redundant angles with step `step_deg`, from -180 deg, rad.
pub(crate) fn theta_grid(step_deg: f64) -> Vec<f64> {
    let n = (360.0 / step_deg).round().max(1.0) as usize;
    (0..n).map(|k| (-180.0 + k as f64 * step_deg).to_radians()).collect()
}

/// Reachability of task `t` over step 1 of the redundancy grid.
fn task_report(scene: &Scene, t: usize) -> TaskReport {
    let thetas = theta_grid(scene.params.redundancy.steps_deg.first().copied().unwrap_or(30.0));
    let task = &scene.part.tasks[t];
    let p = Point3::from(task.world_from_tool.translation.vector);
    scene.mark_inside(&p);
    let inside = scene.part.obstacles.iter().find(|o| o.shape.depth_m(&p) > 0.0);
    let feasible = thetas
        .iter()
        .filter(|&&th| !scene.task_configs(t, th).is_empty())
        .count();
    let reason = if let Some(o) = inside {
        Some(format!("contact point inside obstacle {}", o.id))
    } else if feasible == 0 {
        let ik: usize = thetas.iter().map(|&th| scene.task_ik_count(t, th)).sum();
        // Collision-free solutions that only the penalty rejected.
        let free: usize = if scene.has_penalty() {
            thetas
                .iter()
                .map(|&th| scene.task_ik_checked(t, th).iter().filter(|s| s.1.is_none()).count())
                .sum()
        } else {
            0
        };
        Some(if ik == 0 {
            "no theta and branch reaches the pose (out of reach or joint limits)".to_string()
        } else if free > 0 {
            format!("no admissible configuration under the configuration penalty ({free} collision-free)")
        } else {
            format!("all {ik} IK solutions over theta collide")
        })
    } else {
        None
    };
    // The least-colliding solution over the angles tried names what blocks the task:
    // ranked by the hit capsule's distance, the exact depth for the best few.
    let contact = (feasible == 0 && inside.is_none())
        .then(|| {
            let mut hits: Vec<(f64, Vec<f64>, Hit)> = thetas
                .iter()
                .flat_map(|&th| scene.task_ik_checked(t, th))
                .filter_map(|(q, hit)| hit.map(|h| (scene.hit_capsule_distance_m(&q, &h), q, h)))
                .collect();
            hits.sort_by(|x, y| y.0.total_cmp(&x.0));
            hits.iter()
                .take(3)
                .map(|(_, q, h)| scene.hit_detail(q, h))
                .max_by(|x, y| x.distance_m.total_cmp(&y.distance_m))
        })
        .flatten();
    TaskReport {
        part_id: scene.part.id.0.clone(),
        task: task.id.0.clone(),
        reachable: reason.is_none(),
        feasible_thetas: feasible as u32,
        thetas_tried: thetas.len() as u32,
        reason,
        task_duration_s: task.task_duration_s,
        contact,
    }
}

/// One candidate configuration of a task: a grid angle and an IK branch,
/// collision-free at the task (contact zone exempt) and admissible.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskConfig {
    /// Task id.
    pub task: String,
    /// Index among the task's configurations, from 0 (`config_a` / `config_b` of the legs).
    pub index: u32,
    /// Redundant angle, rad.
    pub theta_rad: f64,
    /// IK branch.
    pub branch: String,
    /// Joint vector, rad.
    pub joints_rad: Vec<f64>,
    /// Configuration penalty, s (0 without one).
    pub penalty_s: f64,
}

/// The direct joint move between one configuration of each of two tasks.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigLeg {
    /// First task id (i < j in task order).
    pub task_a: String,
    /// Second task id.
    pub task_b: String,
    /// Configuration index at A.
    pub config_a: u32,
    /// Configuration index at B.
    pub config_b: u32,
    /// Movement time under the motion law, s.
    pub time_s: f64,
    /// True when the planner's check finds a collision along the move.
    pub collides: bool,
}

/// Configuration-level costs of a part, for configuration-consistent sequencing (GTSP).
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigCosts {
    /// Part id.
    pub part_id: String,
    /// Every task's configurations, task by task in task order.
    pub configs: Vec<TaskConfig>,
    /// One leg per unordered task pair and configuration pair, pairs in
    /// (i < j) order, then by configuration at A, then at B.
    pub legs: Vec<ConfigLeg>,
}

/// The configurations of every task on the full-turn grid of step
/// `theta_step_deg` (times IK branch, collision-free at the task, admissible
/// under `penalty`), and the direct move between every configuration pair of
/// every two tasks with its collision verdict: only the collision-free legs
/// are usable, the rest say why a pair of choices is not.
///
/// # Performance
/// One collision-checked move per leg: with c configurations per task and n
/// tasks, c^2 n (n - 1) / 2 checks (task pairs run in parallel).
pub fn configuration_costs(
    part: &ResolvedPart,
    robot: &RobotModel,
    params: &MotionParams,
    theta_step_deg: f64,
    penalty: Option<&dyn ConfigPenalty>,
) -> Result<ConfigCosts, MotionError> {
    if !(theta_step_deg.is_finite() && theta_step_deg > 0.0 && theta_step_deg <= 360.0) {
        return Err(MotionError::Parameter {
            name: "theta_step_deg".into(),
            reason: format!("{theta_step_deg} is not in (0, 360]"),
        });
    }
    let scene = Scene::new(robot, part, params)
        .map_err(|r| robot_err(part, robot, r))?
        .with_penalty(penalty);
    let thetas = theta_grid(theta_step_deg);
    let per_task: Vec<Vec<(f64, Config)>> = (0..part.tasks.len())
        .map(|t| {
            thetas
                .iter()
                .flat_map(|&th| {
                    scene
                        .task_configs(t, th)
                        .iter()
                        .map(|c| (th, c.clone()))
                        .collect::<Vec<_>>()
                })
                .collect()
        })
        .collect();
    let n = part.tasks.len();
    let pairs: Vec<(usize, usize)> = (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).collect();
    let legs: Vec<Vec<ConfigLeg>> = pairs
        .par_iter()
        .map(|&(a, b)| {
            let exempt = scene.exemption(a, b);
            let mut out = Vec::with_capacity(per_task[a].len() * per_task[b].len());
            for (ia, (_, x)) in per_task[a].iter().enumerate() {
                for (ib, (_, y)) in per_task[b].iter().enumerate() {
                    let traj = point_to_point(params.law, &scene.limits, &x.q, &y.q);
                    out.push(ConfigLeg {
                        task_a: part.tasks[a].id.0.clone(),
                        task_b: part.tasks[b].id.0.clone(),
                        config_a: ia as u32,
                        config_b: ib as u32,
                        time_s: traj.duration_s(),
                        collides: scene.trajectory_collides(&traj, Some(&exempt)).is_some(),
                    });
                }
            }
            out
        })
        .collect();
    let configs = per_task
        .into_iter()
        .enumerate()
        .flat_map(|(t, cs)| {
            cs.into_iter().enumerate().map(move |(k, (th, c))| TaskConfig {
                task: part.tasks[t].id.0.clone(),
                index: k as u32,
                theta_rad: th,
                branch: c.branch,
                joints_rad: c.q,
                penalty_s: c.penalty_s,
            })
        })
        .collect();
    Ok(ConfigCosts {
        part_id: part.id.0.clone(),
        configs,
        legs: legs.into_iter().flatten().collect(),
    })
}
