//! Results do not depend on machine load: every phase of a solve ends by
//! counted work (kicks, stalls, subgradient steps, search nodes), and the time
//! limit is only an outer cap, reported when it fires. Each case is solved
//! once on a quiet machine and once while busy threads compete for the cores,
//! under a short time limit that the work budgets stay below; the outputs
//! must be bit-identical.

use std::sync::atomic::{AtomicBool, Ordering};

use spindle_sequence::seed_cases::{configuration_case, random_euclidean};
use spindle_sequence::{configuration_gap, solve, solve_gtsp, Cluster, Problem, Solution, SolveOptions, StopRule};

/// Runs `f` while `threads` threads spin, so that the solve gets a fraction of a core.
fn under_load<T>(threads: usize, f: impl FnOnce() -> T) -> T {
    let stop = AtomicBool::new(false);
    std::thread::scope(|s| {
        for k in 0..threads {
            let stop = &stop;
            s.spawn(move || {
                let mut x = k as u64 + 1;
                while !stop.load(Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1));
                }
            });
        }
        let out = f();
        stop.store(true, Ordering::Relaxed);
        out
    })
}

/// Everything a solve reports except `best_found_at_s` (a timing, not a result), as bits.
fn fingerprint(s: &Solution) -> (Vec<usize>, Vec<u64>, u64, u64, bool, u64, u64, &'static str) {
    (
        s.tour.clone(),
        s.legs.iter().map(|l| l.to_bits()).collect(),
        s.length.to_bits(),
        s.lower_bound.to_bits(),
        s.optimal,
        s.iterations,
        s.search_nodes,
        s.stop_rule.name(),
    )
}

/// The same solve on a quiet machine and under load: identical, and not cut by the cap.
fn same_under_load(name: &str, p: &Problem, opts: &SolveOptions) {
    let quiet = solve(p, opts).expect("solves");
    let loaded = under_load(4, || solve(p, opts).expect("solves"));
    assert_ne!(
        quiet.stop_rule,
        StopRule::TimeLimit,
        "{name}: the cap fired, raise time_limit_s"
    );
    assert_eq!(fingerprint(&quiet), fingerprint(&loaded), "{name}");
}

#[test]
fn tsp_phases_are_budgeted_by_work_not_by_time() {
    // Exact path (heuristic warm-up, 1-tree root, branch and cut) and heuristic path
    // (local search to the stall rule, then the root bound).
    let opts = SolveOptions {
        time_limit_s: 60.0,
        ..Default::default()
    };
    same_under_load("uni120 exact", &Problem::new(random_euclidean(120, 9, false)), &opts);
    let mut clustered = Problem::new(random_euclidean(80, 4, true));
    clustered.clusters = (0..8)
        .map(|k| Cluster {
            nodes: (10 * k..10 * k + 10).collect(),
            tool: None,
        })
        .collect();
    clustered.forced = vec![(0, 1), (22, 23)];
    same_under_load("clu80 clustered", &clustered, &opts);
    let heuristic = SolveOptions {
        exact_max_nodes: 100,
        stall_iterations: 500,
        ..opts
    };
    same_under_load(
        "uni300 heuristic",
        &Problem::new(random_euclidean(300, 2, false)),
        &heuristic,
    );
}

#[test]
fn gtsp_and_its_relaxation_are_budgeted_by_work_not_by_time() {
    let p = configuration_case(30, 8, 2, 7);
    let opts = SolveOptions {
        time_limit_s: 60.0,
        stall_iterations: 1000,
        ..Default::default()
    };
    let quiet = solve_gtsp(&p, &opts).expect("solves");
    let loaded = under_load(4, || solve_gtsp(&p, &opts).expect("solves"));
    assert_eq!(quiet.stop_rule, StopRule::Stalled);
    let bits = |s: &spindle_sequence::GtspSolution| {
        (
            s.order.clone(),
            s.configurations.clone(),
            s.length.to_bits(),
            s.iterations,
        )
    };
    assert_eq!(bits(&quiet), bits(&loaded));
    let a = configuration_gap(&p, &opts).expect("solves");
    let b = under_load(4, || configuration_gap(&p, &opts).expect("solves"));
    assert_eq!(
        (a.thesis_order, a.thesis_length.to_bits(), bits(&a.consistent)),
        (b.thesis_order, b.thesis_length.to_bits(), bits(&b.consistent))
    );
}

#[test]
fn a_cap_that_fires_is_reported() {
    let p = Problem::new(random_euclidean(600, 1, false));
    let s = solve(
        &p,
        &SolveOptions {
            time_limit_s: 0.05,
            ..Default::default()
        },
    )
    .expect("solves");
    assert_eq!(s.stop_rule, StopRule::TimeLimit);
    p.check_sequence(&s.tour).expect("still a valid tour");
}

#[test]
fn an_iteration_cap_above_the_warm_up_changes_no_exact_solve() {
    // `max_iterations` is a cap: the `sequence` stage sets 2,000 for every part, which must
    // neither lengthen the warm-up of an exact solve nor change its result.
    for (n, seed) in [(20, 1), (20, 2), (40, 3)] {
        let p = Problem::new(random_euclidean(n, seed, false));
        let free = solve(&p, &SolveOptions::default()).expect("solves");
        let capped = solve(
            &p,
            &SolveOptions {
                max_iterations: Some(2000),
                ..SolveOptions::default()
            },
        )
        .expect("solves");
        assert!(free.optimal, "n = {n}, seed {seed}: proven");
        assert_eq!(fingerprint(&capped), fingerprint(&free), "n = {n}, seed {seed}");
    }
}
