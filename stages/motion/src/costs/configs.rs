//! Configuration costs for configuration-consistent sequencing (GTSP): every task's grid configurations and the direct moves between them.

use crate::catalog::ResolvedPart;
use crate::law::point_to_point;
use crate::params::MotionParams;
use crate::penalty::ConfigPenalty;
use crate::scene::{Config, Scene};
use rayon::prelude::*;
use spindle_geometry::model::RobotModel;

use super::{robot_err, theta_grid, MotionError};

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
                        collides: scene.motion_blocked(&traj, Some(&exempt)).is_some(),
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
