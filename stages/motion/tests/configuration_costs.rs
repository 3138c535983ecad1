//! Configuration-level leg costs for configuration-consistent sequencing
//! (beyond the thesis): every task's grid configurations and the direct move
//! between every two of them, checked against the stage's own planners and
//! the independent dense check.

mod common;

use common::{assert_part_motions_free, scene};
use spindle_geometry::fk::fk_unchecked;
use spindle_geometry::model::RobotModel;
use spindle_motion::catalog::{Part, ResolvedPart};
use spindle_motion::costs::{
    configuration_costs, costs_resolved, ConfigCosts, CostRow, MotionError, PairMotion, PartCosts,
};
use spindle_motion::law::point_to_point;
use spindle_motion::params::{Method, MotionParams};
use spindle_motion::penalty::ConfigPenalty;
use spindle_motion::scene::{tool_pose, Scene};

fn setup(name: &str) -> (Part, ResolvedPart, RobotModel) {
    let part = scene(name);
    let robot = RobotModel::shipped(&part.robot).unwrap();
    let resolved = part.validate(robot.name(), &|_| None).unwrap();
    (part, resolved, robot)
}

/// One grid step, no refinement: the planners search exactly the legs' grid.
fn grid_params(method: Method) -> MotionParams {
    let mut p = MotionParams {
        method,
        ..Default::default()
    };
    p.redundancy.steps_deg = vec![30.0];
    p.redundancy.refine = false;
    p
}

fn count(c: &ConfigCosts, task: &str) -> usize {
    c.configs.iter().filter(|k| k.task == task).count()
}

#[test]
fn configurations_reach_their_tasks_and_every_pair_has_its_legs() {
    let (_, part, robot) = setup("test1_viper.toml");
    let c = configuration_costs(&part, &robot, &MotionParams::default(), 30.0, None).unwrap();
    let model = robot.with_base(part.world_from_base * robot.world_from_base()).unwrap();
    for k in &c.configs {
        let t = part.tasks.iter().find(|t| t.id.0 == k.task).unwrap();
        let want = tool_pose(&t.world_from_tool, k.theta_rad);
        let got = fk_unchecked(&model, &k.joints_rad).world_from_tool;
        assert!(
            (want.translation.vector - got.translation.vector).norm() < 1e-6,
            "{k:?}"
        );
        assert!(want.rotation.angle_to(&got.rotation) < 1e-6, "{k:?}");
        assert_eq!(k.penalty_s, 0.0);
    }
    let (na, nb) = (count(&c, "A"), count(&c, "B"));
    assert!(na > 0 && nb > 0);
    assert_eq!(c.legs.len(), na * nb);
    for (i, leg) in c.legs.iter().enumerate() {
        assert_eq!((leg.config_a as usize, leg.config_b as usize), (i / nb, i % nb));
    }
}

#[test]
fn the_cheapest_leg_is_the_direct_method_and_free_legs_bound_the_graph_method() {
    for name in ["test1_viper.toml", "test2_viper.toml", "test3_viper.toml"] {
        let (raw, part, robot) = setup(name);
        let c = configuration_costs(&part, &robot, &MotionParams::default(), 30.0, None).unwrap();
        let config = |task: &str, index: u32| c.configs.iter().find(|k| k.task == task && k.index == index).unwrap();
        let cheapest = c.legs.iter().map(|l| l.time_s).fold(f64::INFINITY, f64::min);
        let direct = costs_resolved(&part, &robot, &grid_params(Method::Direct), 1).unwrap();
        let row = &direct.rows[0];
        assert_eq!(row.time_s, cheapest, "{name}");
        // The direct method's own move, found among the legs, has its verdict.
        let own = c
            .legs
            .iter()
            .find(|l| {
                config("A", l.config_a).joints_rad == row.joints_a_rad
                    && config("B", l.config_b).joints_rad == row.joints_b_rad
            })
            .unwrap();
        assert_eq!(own.collides, !row.feasible, "{name}");
        // The graph method tries every free direct move on the same grid.
        let free: Vec<_> = c.legs.iter().filter(|l| !l.collides).collect();
        let graph = costs_resolved(&part, &robot, &grid_params(Method::Graph), 1).unwrap();
        let best_free = free.iter().map(|l| l.time_s).fold(f64::INFINITY, f64::min);
        assert!(
            graph.rows[0].time_s <= best_free,
            "{name}: {} > {best_free}",
            graph.rows[0].time_s
        );
        println!(
            "{name}: {} x {} configurations, {} of {} legs free, cheapest {cheapest:.4} s, cheapest free {best_free:.4} s",
            count(&c, "A"),
            count(&c, "B"),
            free.len(),
            c.legs.len()
        );
        // Free legs (up to about 40 of them) pass the independent dense check.
        let mut costs = PartCosts {
            part_id: c.part_id.clone(),
            rows: Vec::new(),
            via_points: Vec::new(),
            tasks: Vec::new(),
            motions: Vec::new(),
            roadmap: None,
            schedules: Vec::new(),
            exact: Default::default(),
            certification: Default::default(),
        };
        let params = MotionParams::default();
        let limits = Scene::new(&robot, &part, &params).unwrap().limits.clone();
        for l in free.iter().step_by((free.len() / 40).max(1)) {
            let (qa, qb) = (&config("A", l.config_a).joints_rad, &config("B", l.config_b).joints_rad);
            let traj = point_to_point(params.law, &limits, qa, qb);
            let samples = traj.sample(0.01);
            costs.rows.push(CostRow {
                feasible: true,
                ..row.clone()
            });
            costs.motions.push(PairMotion {
                task_a: l.task_a.clone(),
                task_b: l.task_b.clone(),
                time_s: samples.iter().map(|s| s.0).collect(),
                positions_rad: samples.into_iter().map(|s| s.1).collect(),
            });
        }
        assert_part_motions_free(&raw, &robot, &costs);
    }
}

struct Joint6NotPositive;
impl ConfigPenalty for Joint6NotPositive {
    fn penalty_s(&self, _: &RobotModel, _: usize, q: &[f64]) -> Option<f64> {
        (q[5] <= 0.0).then_some(0.1 * q[5].abs())
    }
}

#[test]
fn the_penalty_drops_and_prices_configurations() {
    let (_, part, robot) = setup("test1_viper.toml");
    let all = configuration_costs(&part, &robot, &MotionParams::default(), 30.0, None).unwrap();
    let some = configuration_costs(&part, &robot, &MotionParams::default(), 30.0, Some(&Joint6NotPositive)).unwrap();
    assert!(some.configs.len() < all.configs.len());
    assert!(!some.configs.is_empty());
    for k in &some.configs {
        assert!(k.joints_rad[5] <= 0.0);
        assert_eq!(k.penalty_s, 0.1 * k.joints_rad[5].abs());
    }
    // The admissible configurations are exactly the unpenalised ones that pass.
    let kept: Vec<_> = all.configs.iter().filter(|k| k.joints_rad[5] <= 0.0).collect();
    assert_eq!(kept.len(), some.configs.len());
    for (a, b) in kept.iter().zip(&some.configs) {
        assert_eq!(
            (a.theta_rad, &a.branch, &a.joints_rad),
            (b.theta_rad, &b.branch, &b.joints_rad)
        );
    }
}

#[test]
fn a_bad_angle_step_is_a_parameter_error() {
    let (_, part, robot) = setup("test2_viper.toml");
    for step in [0.0, -5.0, f64::NAN, 400.0] {
        let e = configuration_costs(&part, &robot, &MotionParams::default(), step, None).unwrap_err();
        assert!(
            matches!(e, MotionError::Parameter { ref name, .. } if name == "theta_step_deg"),
            "{e:?}"
        );
    }
}
