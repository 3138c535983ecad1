//! The heuristic on a large constrained instance (beyond the exact solvers):
//! 400 random points, 20 clusters of 20 scattered nodes, a super-cluster of
//! five of them, forced connections inside and across clusters, forbidden
//! ones. Regression: a nearest-neighbour start left cross-cluster forced
//! edges unreachable for the local search; the greedy-edge start does not.

use rand::{Rng, SeedableRng};
use spindle_sequence::{solve, Cluster, CostMatrix, ExactMode, Problem, SolveOptions};

#[test]
fn heuristic_honours_nested_clusters_and_cross_cluster_forced_edges() {
    let n = 400;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(400);
    let pts: Vec<(f64, f64)> = (0..n)
        .map(|_| (rng.random_range(0.0..1e4), rng.random_range(0.0..1e4)))
        .collect();
    let costs = CostMatrix::from_fn(n, |i, j| {
        ((pts[i].0 - pts[j].0).hypot(pts[i].1 - pts[j].1) + 0.5).floor()
    })
    .unwrap();
    let mut p = Problem::new(costs);
    p.clusters = (0..20)
        .map(|k| Cluster {
            nodes: (k * 20..(k + 1) * 20).collect(),
            tool: None,
        })
        .collect();
    p.clusters.push(Cluster {
        nodes: (0..100).collect(),
        tool: None,
    });
    p.forced = vec![(0, 1), (25, 26), (40, 300), (150, 390)];
    p.forbidden = vec![(2, 3), (4, 5)];
    let opts = SolveOptions {
        exact: ExactMode::Never,
        time_limit_s: 20.0,
        max_iterations: Some(200),
        seed: 3,
        ..Default::default()
    };
    let s = solve(&p, &opts).expect("a feasible tour exists and must be found");
    let legs = p.check_sequence(&s.tour).expect("every constraint holds");
    assert_eq!(legs.iter().sum::<f64>(), s.length);
    assert!(s.lower_bound <= s.length);
    println!(
        "400 nodes, 21 clusters, 4 forced, 2 forbidden: length {} bound {} gap {:.2} %",
        s.length,
        s.lower_bound,
        100.0 * s.gap
    );
}
