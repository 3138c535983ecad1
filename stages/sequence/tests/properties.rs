//! Random property tests: tours are permutations, every constraint holds,
//! reported length = recomputed length, lower bound <= length, and the exact
//! solvers agree (DP with brute force on n <= 7, branch-and-bound with the DP
//! on n = 8..12), including the infeasible cases.

use proptest::prelude::*;
use spindle_sequence::{solve, Cluster, CostMatrix, Ends, ExactMode, Problem, SequenceError, SolveOptions};

fn permutations(items: &mut Vec<usize>, k: usize, out: &mut dyn FnMut(&[usize])) {
    if k == items.len() {
        out(items);
        return;
    }
    for i in k..items.len() {
        items.swap(k, i);
        permutations(items, k + 1, out);
        items.swap(k, i);
    }
}

fn brute_force(p: &Problem) -> Option<f64> {
    let mut best: Option<f64> = None;
    let mut items: Vec<usize> = (0..p.n()).collect();
    permutations(&mut items, 0, &mut |seq| {
        if let Ok(legs) = p.check_sequence(seq) {
            let len: f64 = legs.iter().sum();
            if best.is_none_or(|b| len < b) {
                best = Some(len);
            }
        }
    });
    best
}

prop_compose! {
    fn problem(min_n: usize, max_n: usize)(n in min_n..=max_n)(
        costs in proptest::collection::vec(0u32..100, n * n),
        group in proptest::collection::vec(0usize..4, n),
        nest in any::<bool>(),
        pairs in proptest::collection::vec((0..n, 0..n, 0u8..6), 0..4),
        ends in 0u8..4,
        a in 0..n, b in 0..n,
        n in Just(n),
    ) -> Problem {
        let costs = CostMatrix::from_fn(n, |i, j| costs[i * n + j] as f64).unwrap();
        let mut p = Problem::new(costs);
        for g in 1..4 {
            let nodes: Vec<usize> = (0..n).filter(|&v| group[v] == g).collect();
            if !nodes.is_empty() {
                p.clusters.push(Cluster { nodes, tool: None });
            }
        }
        if nest && p.clusters.len() >= 2 {
            let merged: Vec<usize> = p.clusters[0].nodes.iter().chain(p.clusters[1].nodes.iter()).copied().collect();
            p.clusters.push(Cluster { nodes: merged, tool: None });
        }
        for (x, y, kind) in pairs {
            if x == y {
                continue;
            }
            let e = (x.min(y), x.max(y));
            if p.forced.contains(&e) || p.forbidden.contains(&e) {
                continue;
            }
            if kind < 2 { p.forced.push(e) } else { p.forbidden.push(e) }
        }
        p.ends = match ends {
            0 => Ends::Closed,
            1 => Ends::Path { start: None, end: Some(b) },
            2 => Ends::Path { start: Some(a), end: if a != b { Some(b) } else { None } },
            _ => Ends::Path { start: None, end: None },
        };
        p
    }
}

fn structural(e: &SequenceError) -> bool {
    !matches!(e, SequenceError::BadParameter { .. } | SequenceError::Parse { .. })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 160, ..ProptestConfig::default() })]

    #[test]
    fn dp_equals_brute_force(p in problem(4, 7)) {
        let opts = SolveOptions { time_limit_s: 5.0, ..Default::default() };
        let expected = brute_force(&p);
        match (solve(&p, &opts), expected) {
            (Ok(s), Some(best)) => {
                prop_assert!(s.optimal);
                prop_assert_eq!(s.length, best);
                let legs = p.check_sequence(&s.tour).expect("returned tour satisfies every constraint");
                prop_assert_eq!(legs.iter().sum::<f64>(), s.length);
                prop_assert!(s.lower_bound <= s.length);
            }
            (Err(e), None) => prop_assert!(structural(&e), "{}", e),
            (Ok(s), None) => prop_assert!(false, "returned {:?} for an infeasible problem", s.tour),
            (Err(e), Some(best)) => prop_assert!(false, "rejected a feasible problem (best {}): {}", best, e),
        }
    }

    #[test]
    fn branch_and_bound_equals_dp(p in problem(8, 12)) {
        let bnb = SolveOptions { dp_max_nodes: 0, exact: ExactMode::Always, time_limit_s: 10.0, ..Default::default() };
        let dp = SolveOptions { dp_max_nodes: 13, ..Default::default() };
        match (solve(&p, &bnb), solve(&p, &dp)) {
            (Ok(a), Ok(b)) => {
                prop_assert!(a.optimal && b.optimal);
                prop_assert_eq!(a.length, b.length);
                p.check_sequence(&a.tour).expect("constraints hold");
            }
            (Err(a), Err(b)) => prop_assert!(structural(&a) && structural(&b), "{} / {}", a, b),
            (a, b) => prop_assert!(false, "branch-and-bound {:?} vs DP {:?}", a.map(|s| s.length), b.map(|s| s.length)),
        }
    }

    #[test]
    fn heuristic_tours_satisfy_every_constraint(p in problem(4, 40), seed in any::<u64>()) {
        let opts = SolveOptions { exact: ExactMode::Never, max_iterations: Some(50), seed, time_limit_s: 5.0, ..Default::default() };
        if let Ok(s) = solve(&p, &opts) {
            let mut sorted = s.tour.clone();
            sorted.sort_unstable();
            prop_assert_eq!(sorted, (0..p.n()).collect::<Vec<_>>());
            let legs = p.check_sequence(&s.tour).expect("constraints hold");
            prop_assert_eq!(&legs, &s.legs);
            prop_assert!((legs.iter().sum::<f64>() - s.length).abs() < 1e-9);
            prop_assert!(s.lower_bound <= s.length + 1e-9);
            prop_assert!((0.0..=1.0).contains(&s.gap));
        }
    }

    #[test]
    fn seeded_runs_are_identical(p in problem(4, 40), seed in any::<u64>()) {
        let opts = SolveOptions { exact: ExactMode::Never, max_iterations: Some(100), seed, time_limit_s: 30.0, ..Default::default() };
        let a = solve(&p, &opts).map(|s| (s.tour, s.length));
        let b = solve(&p, &opts).map(|s| (s.tour, s.length));
        prop_assert_eq!(a, b);
    }
}
