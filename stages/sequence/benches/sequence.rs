//! Criterion benches: the 22-point constrained case of thesis 4.2 (Test 3:
//! Table 9 clusters + forced 8-9, 20-22, 7-22, proven optimal) and kroA100
//! (proven optimal), and a seeded uniform 200-point EUC_2D instance proven
//! optimal by branch and cut. Run: `cargo bench -p spindle-sequence`.

use criterion::{criterion_group, criterion_main, Criterion};
use spindle_sequence::seed_cases::{random_euclidean, table_9_clusters, twenty_two_points};
use spindle_sequence::{parse_tsplib, solve, Problem, SolveOptions};

fn test_3_problem() -> Problem {
    let mut p = Problem::new(twenty_two_points());
    p.clusters = table_9_clusters();
    p.forced = vec![(7, 8), (19, 21), (6, 21)];
    p
}

fn bench(c: &mut Criterion) {
    let opts = SolveOptions::default();
    let p = test_3_problem();
    c.bench_function("table_10_test_3_22_nodes_proven", |b| {
        b.iter(|| {
            let s = solve(&p, &opts).expect("feasible");
            assert!(s.optimal);
            s.length
        })
    });
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/datasets/tsplib/kroA100.tsp"
    );
    match std::fs::read_to_string(path) {
        Ok(text) => {
            let p = Problem::new(parse_tsplib(&text).expect("kroA100 parses").costs);
            let mut g = c.benchmark_group("kroA100");
            g.sample_size(10);
            g.bench_function("kroA100_proven", |b| {
                b.iter(|| {
                    let s = solve(&p, &opts).expect("feasible");
                    assert!(s.optimal);
                    s.length
                })
            });
            g.finish();
        }
        Err(_) => eprintln!("skipping kroA100 bench: {path} not found"),
    }
    let p = Problem::new(random_euclidean(200, 2, false));
    let mut g = c.benchmark_group("uniform200");
    g.sample_size(10);
    g.bench_function("uniform200_seed2_proven", |b| {
        b.iter(|| {
            let s = solve(&p, &opts).expect("feasible");
            assert!(s.optimal);
            s.length
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
