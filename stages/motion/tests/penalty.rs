//! Configuration penalties (beyond the thesis, end of 5.3.2): rejected
//! configurations are never used, weights steer the choice, and a zero
//! penalty changes nothing.

mod common;

use common::scene;
use spindle_geometry::fk::fk_unchecked;
use spindle_geometry::model::RobotModel;
use spindle_motion::catalog::ResolvedPart;
use spindle_motion::costs::{costs_resolved, costs_resolved_with_penalty, PartCosts};
use spindle_motion::params::{Method, MotionParams};
use spindle_motion::penalty::ConfigPenalty;
use spindle_motion::scene::tool_pose;
use std::sync::Mutex;

/// Rejects every configuration with joint 6 above zero.
struct Joint6NotPositive;
impl ConfigPenalty for Joint6NotPositive {
    fn penalty_s(&self, _: &RobotModel, _: usize, q: &[f64]) -> Option<f64> {
        (q[5] <= 0.0).then_some(0.0)
    }
}

/// Weighs joint 4's distance from zero.
struct Joint4Weight(f64);
impl ConfigPenalty for Joint4Weight {
    fn penalty_s(&self, _: &RobotModel, _: usize, q: &[f64]) -> Option<f64> {
        Some(self.0 * q[3].abs())
    }
}

/// Zero penalty that records how far the model's TCP is from the task.
struct ZeroCheckingModel<'a> {
    part: &'a ResolvedPart,
    worst_m: Mutex<f64>,
}
impl ConfigPenalty for ZeroCheckingModel<'_> {
    fn penalty_s(&self, model: &RobotModel, task: usize, q: &[f64]) -> Option<f64> {
        let tcp = fk_unchecked(model, q).world_from_tool.translation.vector;
        let err = (tcp - self.part.tasks[task].world_from_tool.translation.vector).norm();
        let mut w = self.worst_m.lock().unwrap();
        *w = w.max(err);
        Some(0.0)
    }
}

/// Rejects everything at one task.
struct RejectTask(usize);
impl ConfigPenalty for RejectTask {
    fn penalty_s(&self, _: &RobotModel, task: usize, _: &[f64]) -> Option<f64> {
        (task != self.0).then_some(0.0)
    }
}

fn setup(name: &str) -> (ResolvedPart, RobotModel) {
    let part = scene(name);
    let robot = RobotModel::shipped(&part.robot).unwrap();
    (part.validate(robot.name(), &|_| None).unwrap(), robot)
}

fn params(method: Method, steps: &[f64], refine: bool) -> MotionParams {
    let mut p = MotionParams {
        method,
        ..Default::default()
    };
    p.redundancy.steps_deg = steps.to_vec();
    p.redundancy.refine = refine;
    if steps.len() == 1 {
        // The comparisons of a single full-turn grid step below take it as
        // an exact search over the grid, which the roadmap methods' per-pair
        // failed-check budget would break (it runs out on the pairs of tasks
        // 1-3 here, after a first motion is found).
        p.graph.max_failed_checks = usize::MAX;
        p.prm.max_failed_checks = usize::MAX;
    }
    p
}

/// The rows' end configurations reach their tasks at the rows' angles.
fn assert_joints_reach_tasks(part: &ResolvedPart, robot: &RobotModel, c: &PartCosts) {
    let model = robot.with_base(part.world_from_base * robot.world_from_base()).unwrap();
    let model = match part.flange_from_tool {
        Some(t) => model.with_tool(t, model.r_tool_m()).unwrap(),
        None => model,
    };
    let index = |id: &str| part.tasks.iter().position(|t| t.id.0 == id).unwrap();
    for r in c.rows.iter().filter(|r| r.time_s.is_finite()) {
        for (task, q, theta) in [
            (index(&r.task_a), &r.joints_a_rad, r.theta_a_rad),
            (index(&r.task_b), &r.joints_b_rad, r.theta_b_rad),
        ] {
            let want = tool_pose(&part.tasks[task].world_from_tool, theta);
            let got = fk_unchecked(&model, q).world_from_tool;
            assert!(
                (want.translation.vector - got.translation.vector).norm() < 1e-6,
                "{r:?}"
            );
            assert!(want.rotation.angle_to(&got.rotation) < 1e-6, "{r:?}");
        }
    }
}

#[test]
fn rejected_configurations_are_never_used_and_never_faster() {
    let (part, robot) = setup("real_43_viper.toml");
    for (method, steps, refine) in [
        (Method::Direct, &[30.0][..], false),
        (Method::Graph, &[30.0][..], false),
        (Method::Graph, &[30.0, 5.0][..], true),
        (Method::Prm, &[30.0, 5.0][..], true),
    ] {
        let p = params(method, steps, refine);
        let free = costs_resolved(&part, &robot, &p, 1).unwrap();
        let pen = costs_resolved_with_penalty(&part, &robot, &p, 1, Some(&Joint6NotPositive)).unwrap();
        let mut with_motion = 0;
        for (f, r) in free.rows.iter().zip(&pen.rows) {
            assert_eq!(r.penalty_s, 0.0);
            if r.time_s.is_finite() {
                with_motion += 1;
                assert!(r.joints_a_rad[5] <= 0.0 && r.joints_b_rad[5] <= 0.0, "{r:?}");
            } else {
                assert!(r.joints_a_rad.is_empty() && r.joints_b_rad.is_empty());
            }
            // A single full-turn grid step is an exact search over the grid,
            // and the admissible set is a subset of the unrestricted one.
            if steps.len() == 1 && r.feasible && f.feasible {
                assert!(r.time_s >= f.time_s - 1e-12, "{method:?}: {r:?} vs {f:?}");
            }
        }
        assert!(with_motion > 50, "{method:?}: {with_motion}");
        let first = &pen.motions[0].positions_rad;
        let row = pen.rows.iter().find(|r| r.time_s.is_finite()).unwrap();
        assert_eq!(first[0], row.joints_a_rad);
        assert_joints_reach_tasks(&part, &robot, &pen);
        common::assert_part_motions_free(&scene("real_43_viper.toml"), &robot, &pen);
    }
    // The adaptive method honours it too.
    let (part, robot) = setup("adaptive_364_kuka.toml");
    let p = params(Method::Adaptive, &[30.0, 5.0], true);
    let pen = costs_resolved_with_penalty(&part, &robot, &p, 1, Some(&Joint6NotPositive)).unwrap();
    let r = &pen.rows[0];
    assert!(r.feasible, "{r:?}");
    assert!(r.joints_a_rad[5] <= 0.0 && r.joints_b_rad[5] <= 0.0, "{r:?}");
    assert_joints_reach_tasks(&part, &robot, &pen);
}

#[test]
fn a_weighing_penalty_minimises_time_plus_penalty() {
    let (part, robot) = setup("real_43_viper.toml");
    let weight = Joint4Weight(0.3);
    for method in [Method::Direct, Method::Graph] {
        let p = params(method, &[30.0], false);
        let free = costs_resolved(&part, &robot, &p, 1).unwrap();
        let pen = costs_resolved_with_penalty(&part, &robot, &p, 1, Some(&weight)).unwrap();
        let mut changed = 0;
        let mut saved = 0.0;
        for (f, r) in free.rows.iter().zip(&pen.rows) {
            if !f.time_s.is_finite() || method == Method::Graph && !f.feasible {
                continue;
            }
            assert!(r.time_s.is_finite(), "{r:?}");
            let expect = (weight.0 * r.joints_a_rad[3].abs() + weight.0 * r.joints_b_rad[3].abs()) / 2.0;
            assert!((r.penalty_s - expect).abs() < 1e-12, "{r:?}");
            // The unpenalised choice is on the same grid: priced under the
            // penalty, it is never cheaper than the penalised optimum.
            let f_cost = f.time_s + (weight.0 * f.joints_a_rad[3].abs() + weight.0 * f.joints_b_rad[3].abs()) / 2.0;
            assert!(r.time_s + r.penalty_s <= f_cost + 1e-12, "{method:?}: {r:?} vs {f:?}");
            assert!(r.time_s >= f.time_s - 1e-12, "{method:?}: {r:?} vs {f:?}");
            if r.joints_a_rad != f.joints_a_rad || r.joints_b_rad != f.joints_b_rad {
                changed += 1;
                saved += f_cost - r.time_s - r.penalty_s;
            }
        }
        println!("{method:?}: penalty changed {changed} pairs, saving {saved:.4} s of time + penalty");
        assert!(changed > 10 && saved > 0.0, "{method:?}: {changed} {saved}");
    }
}

#[test]
fn a_zero_penalty_changes_nothing_and_sees_the_mounted_model() {
    let (part, robot) = setup("real_43_viper.toml");
    let p = params(Method::Graph, &[30.0, 5.0], true);
    let free = costs_resolved(&part, &robot, &p, 1).unwrap();
    let zero = ZeroCheckingModel {
        part: &part,
        worst_m: Mutex::new(0.0),
    };
    let pen = costs_resolved_with_penalty(&part, &robot, &p, 1, Some(&zero)).unwrap();
    assert_eq!(free.rows, pen.rows);
    assert_eq!(free.tasks, pen.tasks);
    assert_eq!(free.motions, pen.motions);
    assert_eq!(free.via_points, pen.via_points);
    // The part mounts its own tool: the model the penalty sees has it.
    assert!(part.flange_from_tool.is_some());
    let worst = *zero.worst_m.lock().unwrap();
    assert!(worst < 1e-9, "TCP {worst} m from the task");
}

#[test]
fn a_task_without_admissible_configuration_is_unreachable() {
    let (part, robot) = setup("test1_viper.toml");
    let p = params(Method::Graph, &[30.0, 5.0], true);
    let c = costs_resolved_with_penalty(&part, &robot, &p, 1, Some(&RejectTask(1))).unwrap();
    assert!(c.tasks[0].reachable);
    assert!(!c.tasks[1].reachable);
    let reason = c.tasks[1].reason.as_deref().unwrap();
    assert!(
        reason.starts_with("no admissible configuration under the configuration penalty"),
        "{reason}"
    );
    let row = &c.rows[0];
    assert!(!row.feasible && row.time_s.is_infinite());
    assert!(row.reason.as_deref().unwrap().contains(reason), "{row:?}");
}
