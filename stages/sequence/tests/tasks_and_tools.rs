//! Thesis 3.7 / ch. 4: a grinding path between two locations is a forced
//! connection with its own time; tool changes between clusters cost extra.
//! Also the open-path variants (fixed start, fixed end, start = end).

use spindle_sequence::seed_cases::{table_9_clusters, twenty_two_points};
use spindle_sequence::{solve, Ends, Problem, SolveOptions, Task};

fn leg_between(tour: &[usize], legs: &[f64], a: usize, b: usize) -> Option<f64> {
    let n = tour.len();
    (0..legs.len())
        .find(|&p| (tour[p], tour[(p + 1) % n]) == (a, b) || (tour[p], tour[(p + 1) % n]) == (b, a))
        .map(|p| legs[p])
}

#[test]
fn section_3_7_grinding_path_is_a_forced_connection_with_its_own_time() {
    let mut p = Problem::new(twenty_two_points());
    p.tasks = vec![
        Task {
            from: 0,
            to: 13,
            duration_s: 2.5,
        },
        Task {
            from: 4,
            to: 16,
            duration_s: 0.0,
        },
    ];
    let s = solve(&p, &SolveOptions::default()).expect("feasible");
    assert!(s.optimal);
    assert_eq!(leg_between(&s.tour, &s.legs, 0, 13), Some(2.5));
    assert_eq!(leg_between(&s.tour, &s.legs, 4, 16), Some(0.0));
    assert_eq!(s.legs.iter().sum::<f64>(), s.length);
}

#[test]
fn tool_change_cost_is_paid_on_every_leg_between_tools() {
    let mut p = Problem::new(twenty_two_points());
    p.clusters = table_9_clusters();
    for (k, c) in p.clusters.iter_mut().enumerate() {
        c.tool = Some(if k < 2 { 1 } else { 2 });
    }
    let plain = solve(&p, &SolveOptions::default()).expect("feasible");
    p.tool_change_cost = 100.0;
    let with_changes = solve(&p, &SolveOptions::default()).expect("feasible");
    assert!(with_changes.optimal);
    // A closed tour changes tool at least twice; contiguous clusters allow exactly two changes.
    assert!(with_changes.length >= plain.length + 200.0 - 1e-9);
    let changes = (0..22)
        .filter(|&q| {
            let (a, b) = (with_changes.tour[q], with_changes.tour[(q + 1) % 22]);
            (a < 8) != (b < 8)
        })
        .count();
    assert_eq!(changes, 2, "the optimum groups the tool-1 clusters together");
}

#[test]
fn open_paths_respect_fixed_ends() {
    let base = Problem::new(twenty_two_points());
    for (start, end) in [
        (Some(3), None),
        (None, Some(17)),
        (Some(5), Some(5)),
        (Some(2), Some(20)),
    ] {
        let mut p = base.clone();
        p.ends = Ends::Path { start, end };
        let s = solve(&p, &SolveOptions::default()).expect("feasible");
        assert!(s.optimal);
        if let Some(a) = start {
            assert_eq!(s.tour[0], a);
        }
        if let (Some(b), false) = (end, s.closed) {
            assert_eq!(s.tour[21], b);
        }
        assert_eq!(s.closed, start.is_some() && start == end);
        assert_eq!(s.legs.len(), if s.closed { 22 } else { 21 });
    }
}
