//! Criterion benches of the seed cases' speed targets:
//! - one Test-1 pair by the graph method with the (30, 5) schedule, one core
//!   (thesis 11.41 s; target <= 20 ms);
//! - the 171-pair matrix of the 19-task part of 4.3 on two cores (thesis
//!   317 s; target <= 1 s).
//!
//! `cargo bench -p spindle-motion --bench motion`

use criterion::{criterion_group, criterion_main, Criterion};
use spindle_geometry::model::RobotModel;
use spindle_motion::catalog::{parse_part, Part};
use spindle_motion::costs::movement_costs;
use spindle_motion::params::{Method, MotionParams};

fn scene(name: &str) -> Part {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../datasets/scenes/").to_string() + name;
    parse_part(&std::fs::read_to_string(&path).expect("scene file")).expect("scene parses")
}

fn params() -> MotionParams {
    let mut p = MotionParams {
        method: Method::Graph,
        ..Default::default()
    };
    p.redundancy.steps_deg = vec![30.0, 5.0];
    p
}

fn bench(c: &mut Criterion) {
    let p = params();
    let test1 = scene("test1_viper.toml");
    let viper = RobotModel::shipped("viper_s650").expect("shipped model");
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let mut g = c.benchmark_group("movement_costs");
    g.sample_size(10);
    g.bench_function("test1_graph_pair_30_5_one_core", |b| {
        b.iter(|| one.install(|| movement_costs(&test1, &viper, &p, 1).expect("costs")))
    });
    let real = scene("real_43_viper.toml");
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool");
    g.bench_function("real_43_171_pairs_graph_30_5_two_cores", |b| {
        b.iter(|| two.install(|| movement_costs(&real, &viper, &p, 1).expect("costs")))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
