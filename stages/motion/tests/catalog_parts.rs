//! Whole parts: the 19-task part of thesis 4.3, the demo catalog and
//! generated variants; every feasible motion re-checked independently.

mod common;

use common::{assert_part_motions_free, scene};
use spindle_geometry::model::RobotModel;
use spindle_motion::costs::movement_costs;
use spindle_motion::generator::{generate, GeneratorParams};
use spindle_motion::params::{Method, MotionParams};

fn params(method: Method) -> MotionParams {
    let mut p = MotionParams {
        method,
        ..Default::default()
    };
    p.redundancy.steps_deg = vec![30.0, 5.0];
    p
}

#[test]
fn section_4_3_nineteen_task_part_has_171_pairs() {
    let part = scene("real_43_viper.toml");
    let robot = RobotModel::shipped(&part.robot).unwrap();
    let t0 = std::time::Instant::now();
    let c = movement_costs(&part, &robot, &params(Method::Graph), 1).unwrap();
    let elapsed = t0.elapsed();
    assert_eq!(c.rows.len(), 171);
    let feasible = c.rows.iter().filter(|r| r.feasible).count();
    println!(
        "4.3 part: {feasible} of 171 pairs feasible in {elapsed:?}; unreachable tasks: {:?}",
        c.tasks
            .iter()
            .filter(|t| !t.reachable)
            .map(|t| (&t.task, &t.reason))
            .collect::<Vec<_>>()
    );
    for r in c.rows.iter().filter(|r| !r.feasible) {
        assert!(r.reason.is_some(), "{r:?}");
    }
    // Every pair, those of the face looking at the robot (tasks 1-3) through
    // the graph method's departures.
    assert_eq!(feasible, 171);
    assert_part_motions_free(&part, &robot, &c);
}

#[test]
fn demo_catalog_parts_are_free() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../datasets/catalogs/demo");
    let robot = RobotModel::shipped("viper_s650").unwrap();
    let mut names: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    names.sort();
    assert!(!names.is_empty());
    for path in names {
        let part = spindle_motion::catalog::parse_part(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let c = movement_costs(&part, &robot, &params(Method::Graph), 1).unwrap();
        let n = part.tasks.len();
        assert_eq!(c.rows.len(), n * (n - 1) / 2);
        println!(
            "{}: {} of {} pairs feasible",
            part.id.0,
            c.rows.iter().filter(|r| r.feasible).count(),
            c.rows.len()
        );
        assert_part_motions_free(&part, &robot, &c);
    }
}

#[test]
fn generated_parts_are_free_and_deterministic() {
    let robot = RobotModel::shipped("viper_s650").unwrap();
    let gp = GeneratorParams {
        tasks_per_part: 5,
        ..Default::default()
    };
    for part in generate(3, &gp, 11) {
        let a = movement_costs(&part, &robot, &params(Method::Graph), 3).unwrap();
        let b = movement_costs(&part, &robot, &params(Method::Graph), 3).unwrap();
        assert_eq!(a.rows, b.rows);
        assert_eq!(a.motions, b.motions);
        assert_part_motions_free(&part, &robot, &a);
    }
}

#[test]
fn bad_parts_fail_alone() {
    let robot = RobotModel::shipped("viper_s650").unwrap();
    let mut parts = generate(
        3,
        &GeneratorParams {
            tasks_per_part: 3,
            ..Default::default()
        },
        5,
    );
    parts[1].tasks[0].position_mm[0] = f64::NAN;
    let results: Vec<_> = parts
        .iter()
        .map(|p| movement_costs(p, &robot, &params(Method::Direct), 0))
        .collect();
    assert!(results[0].is_ok() && results[2].is_ok());
    let e = results[1].as_ref().unwrap_err().to_string();
    assert!(e.contains("gen00001") && e.contains("position_mm"), "{e}");
}

#[test]
fn a_negative_or_nan_departure_is_a_parameter_error() {
    let part = scene("test2_viper.toml");
    let robot = RobotModel::shipped(&part.robot).unwrap();
    for d in [-1.0, f64::NAN] {
        let mut p = params(Method::Graph);
        p.graph.departure_mm = d;
        let e = movement_costs(&part, &robot, &p, 1).unwrap_err();
        assert!(
            matches!(e, spindle_motion::costs::MotionError::Parameter { ref name, .. } if name == "graph.departure_mm"),
            "{e:?}"
        );
    }
}

/// End-to-end catalog throughput: `SPINDLE_PARTS` generated parts x 20 tasks
/// (default 10), parts in parallel, pairs inside. Run with
/// `SPINDLE_PARTS=1000 cargo test -p spindle-motion --release --test catalog_parts -- --ignored --nocapture catalog_throughput`.
#[test]
#[ignore]
fn catalog_throughput() {
    use rayon::prelude::*;
    let n: usize = std::env::var("SPINDLE_PARTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let robot = RobotModel::shipped("viper_s650").unwrap();
    let parts = generate(n, &GeneratorParams::default(), 2026);
    let p = params(Method::Graph);
    let t0 = std::time::Instant::now();
    let stats: Vec<(usize, usize)> = parts
        .par_iter()
        .map(|part| {
            let c = movement_costs(part, &robot, &p, 1).unwrap();
            (c.rows.len(), c.rows.iter().filter(|r| r.feasible).count())
        })
        .collect();
    let dt = t0.elapsed().as_secs_f64();
    let pairs: usize = stats.iter().map(|s| s.0).sum();
    let feasible: usize = stats.iter().map(|s| s.1).sum();
    println!(
        "{n} parts, {pairs} pairs ({feasible} feasible) in {dt:.1} s: {:.3} parts/s",
        n as f64 / dt
    );
}
