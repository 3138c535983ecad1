//! Seed cases of thesis chapter 3 on the scenes under `datasets/scenes/`.

use spindle_geometry::model::RobotModel;
use spindle_motion::catalog::parse_part;
use spindle_motion::costs::{movement_costs, PartCosts};
use spindle_motion::params::{Method, MotionParams};

fn scene(name: &str) -> spindle_motion::catalog::Part {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../datasets/scenes/").to_string() + name;
    parse_part(&std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))).unwrap()
}

fn run(name: &str, method: Method, steps: &[f64]) -> PartCosts {
    let part = scene(name);
    let robot = RobotModel::shipped(&part.robot).unwrap();
    let mut p = MotionParams { method, ..Default::default() };
    p.redundancy.steps_deg = steps.to_vec();
    movement_costs(&part, &robot, &p, 1).unwrap()
}

#[test]
fn test_1_direct_collides_and_graph_is_free() {
    let t0 = std::time::Instant::now();
    let d = run("test1_viper.toml", Method::Direct, &[30.0, 5.0]);
    println!("direct {:?} in {:?}", d.rows[0], t0.elapsed());
    println!("tasks {:?}", d.tasks);
    let t0 = std::time::Instant::now();
    let g = run("test1_viper.toml", Method::Graph, &[30.0, 5.0]);
    println!("graph {:?} in {:?}", g.rows[0], t0.elapsed());
    println!("net {:?}", g.roadmap);
    for s in &g.schedules[0] { println!("{s:?}"); }
    assert!(!d.rows[0].feasible);
    assert!(g.rows[0].feasible);
}

#[test]
fn debug_test1_task_a() {
    let part = scene("test1_viper.toml");
    let robot = RobotModel::shipped(&part.robot).unwrap();
    let p = MotionParams::default();
    let r = part.validate(&part.robot, &|_| None).unwrap();
    let s = spindle_motion::scene::Scene::new(&robot, &r, &p).unwrap();
    for th in [0.0f64, 90.0, 180.0, -90.0] {
        for (q, h) in s.task_ik_checked(0, th.to_radians()) {
            println!("th {th} q {:?} hit {:?}", q.iter().map(|v| v.to_degrees().round()).collect::<Vec<_>>(), h);
        }
    }
}
