//! Shared helpers of the integration tests: loading scenes and the
//! independent dense collision check.
//!
//! The independent check uses a different code path from the planner's: the
//! geometry crate's `collision::check` (vectorised plane pass + exact
//! capsule-obstacle distances, hits confirmed on the links' convex hulls) on
//! the robot model's capsules, at a joint step four times finer than the
//! planner's, plus point sampling of the tool's wheel axis against the
//! obstacles (planes, or the exact distance to a mesh) outside the stated
//! exemption (contact zone near the two tasks).

#![allow(dead_code)]

use nalgebra::{Point3, Vector3};
use spindle_geometry::capsule::Capsule;
use spindle_geometry::collision::{check_with, CollisionParams, Other};
use spindle_geometry::fk::fk_unchecked;
use spindle_geometry::model::{LinkCapsule, RobotModel};
use spindle_geometry::obstacle::{Obstacle, Scene};
use spindle_geometry::stl::TriangleMesh;
use spindle_motion::catalog::{parse_part, ObstacleRole, Part, ResolvedPart};
use spindle_motion::costs::{movement_costs, PartCosts};
use spindle_motion::params::{Method, MotionParams};

/// Reads a scene of `datasets/scenes/`.
pub fn scene(name: &str) -> Part {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../datasets/scenes/").to_string() + name;
    parse_part(&std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))).unwrap()
}

/// Runs `method` with redundancy steps `steps` on a scene.
pub fn run(name: &str, method: Method, steps: &[f64]) -> PartCosts {
    run_with(name, method, steps, |_| {})
}

/// [`run`] with a parameter tweak.
pub fn run_with(name: &str, method: Method, steps: &[f64], tweak: impl Fn(&mut MotionParams)) -> PartCosts {
    let part = scene(name);
    let robot = RobotModel::shipped(&part.robot).unwrap();
    let mut p = MotionParams {
        method,
        ..Default::default()
    };
    p.redundancy.steps_deg = steps.to_vec();
    tweak(&mut p);
    movement_costs(&part, &robot, &p, 1).unwrap()
}

/// The part's obstacles as a geometry-crate scene.
fn geometry_scene(part: &ResolvedPart) -> Scene {
    let mut s = Scene::new();
    for o in &part.obstacles {
        s.push(o.shape.clone());
    }
    s
}

/// Asserts every feasible motion of `costs` is collision-free by the independent check.
pub fn assert_motions_free(name: &str, costs: &PartCosts) {
    let part = scene(name);
    let robot = RobotModel::shipped(&part.robot).unwrap();
    assert_part_motions_free(&part, &robot, costs);
}

/// [`assert_motions_free`] for any part.
pub fn assert_part_motions_free(part: &Part, robot: &RobotModel, costs: &PartCosts) {
    assert_part_motions_free_with(part, &|_| None, robot, costs)
}

/// [`assert_part_motions_free`] for a part with mesh obstacles.
pub fn assert_part_motions_free_with(
    part: &Part,
    meshes: &dyn Fn(&str) -> Option<TriangleMesh>,
    robot: &RobotModel,
    costs: &PartCosts,
) {
    let r = part.validate(robot.name(), meshes).unwrap();
    let tools = MotionParams::default().tool;
    let mut model = robot.with_base(r.world_from_base * robot.world_from_base()).unwrap();
    if let Some(t) = r.flange_from_tool {
        // The stated tool model: the part's tool replaces the model's flange
        // capsules in front of the flange by the spindle body.
        let flange = model.flange();
        let mut caps: Vec<LinkCapsule> = model
            .capsules()
            .iter()
            .filter(|c| c.link != flange || c.capsule.a.z.max(c.capsule.b.z) <= 1e-6)
            .copied()
            .collect();
        let tcp = Point3::from(t.translation.vector);
        let split = tcp - t.rotation * Vector3::z() * (tools.contact_length_mm * 1e-3);
        caps.push(LinkCapsule {
            link: flange,
            capsule: Capsule::new(Point3::origin(), split, tools.body_radius_mm * 1e-3),
        });
        model = model
            .with_tool(t, model.r_tool_m())
            .unwrap()
            .with_capsules(caps)
            .unwrap();
    }
    let scene = geometry_scene(&r);
    // Capsule hits confirmed on the links' convex hulls (the model's exact bodies).
    let params = CollisionParams {
        self_collision: false,
        refine_meshes: true,
        margin_m: 0.0,
    };
    let mut checked = 0;
    for (row, m) in costs
        .rows
        .iter()
        .filter(|r| r.feasible)
        .zip(costs.motions.iter().filter(|m| {
            costs
                .rows
                .iter()
                .any(|r| r.feasible && r.task_a == m.task_a && r.task_b == m.task_b)
        }))
    {
        assert_eq!((&row.task_a, &row.task_b), (&m.task_a, &m.task_b));
        let ia = r.tasks.iter().position(|t| t.id.0 == row.task_a).unwrap();
        let ib = r.tasks.iter().position(|t| t.id.0 == row.task_b).unwrap();
        let ends = [
            r.tasks[ia].world_from_tool.translation.vector,
            r.tasks[ib].world_from_tool.translation.vector,
        ];
        // Densify: four sub-steps between the stored samples, and samples no
        // more than 0.25 deg apart.
        for w in m.positions_rad.windows(2) {
            let span = w[0].iter().zip(&w[1]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            let n = ((span / 0.25f64.to_radians()).ceil() as usize).max(4);
            for k in 0..=n {
                let s = k as f64 / n as f64;
                let q: Vec<f64> = w[0].iter().zip(&w[1]).map(|(a, b)| a + (b - a) * s).collect();
                assert!(
                    model.within_limits(&q, 1e-6),
                    "{}-{}: joint limits at {q:?}",
                    row.task_a,
                    row.task_b
                );
                let rep = check_with(&model, &scene, &q, &params).unwrap();
                let hits: Vec<_> = rep
                    .contacts
                    .iter()
                    .filter(|c| match c.other {
                        Other::Obstacle(o) => c.link.0 != 0 && !r.obstacles[o.0].exempt_links.contains(&c.link.0),
                        Other::Link(_) => false,
                    })
                    .collect();
                assert!(
                    hits.is_empty(),
                    "{}-{}: contact {:?} at q {q:?}",
                    row.task_a,
                    row.task_b,
                    hits[0]
                );
                // The wheel: points of the contact-zone axis, outside the
                // exemption near the tasks, stay out of every obstacle by its radius.
                let tool = fk_unchecked(&model, &q).world_from_tool;
                let tcp = tool.translation.vector;
                let near = ends.iter().any(|e| (e - tcp).norm() <= tools.approach_mm * 1e-3);
                for i in 0..=10 {
                    let p = tool * Point3::new(0.0, 0.0, -tools.contact_length_mm * 1e-3 * i as f64 / 10.0);
                    for (o, g) in r.obstacles.iter().zip(&scene.obstacles) {
                        if near && o.role == ObstacleRole::Workpiece {
                            continue;
                        }
                        let depth = g.depth_m(&p);
                        assert!(
                            depth < -tools.contact_radius_mm * 1e-3 + 1e-9
                                || g.planes().len() == 6 && outside_box_by(g, &p, tools.contact_radius_mm * 1e-3),
                            "{}-{}: wheel inside {} by {:.2} mm at q {q:?}, tcp {:.1} mm from the tasks",
                            row.task_a,
                            row.task_b,
                            o.id,
                            (depth + tools.contact_radius_mm * 1e-3) * 1e3,
                            ends.iter().map(|e| (e - tcp).norm()).fold(f64::INFINITY, f64::min) * 1e3
                        );
                    }
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 0 || costs.rows.iter().all(|r| !r.feasible));
}

/// True when `p` is farther than `r` from box obstacle `g` (exact point-box distance).
fn outside_box_by(g: &Obstacle, p: &Point3<f64>, r: f64) -> bool {
    match g {
        Obstacle::Box(b) => {
            let local = b.world_from_box().inverse_transform_point(p);
            let d = (local.coords.abs() - b.half_extents_m).sup(&Vector3::zeros()).norm();
            d > r - 1e-9
        }
        _ => false,
    }
}
