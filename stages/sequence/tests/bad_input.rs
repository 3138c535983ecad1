//! Every bad-input case of issue 5: each is rejected with an error naming
//! the matrix entry or the conflicting constraint, and infeasible problems
//! never come back as a tour.

use spindle_sequence::{
    parse_csv_matrix, parse_tsplib, solve, Cluster, CostMatrix, Ends, Problem, SequenceError, SolveOptions, Task,
};

fn grid(n: usize) -> CostMatrix {
    CostMatrix::from_fn(n, |i, j| ((i as f64 - j as f64).abs() + 1.0).sqrt()).unwrap()
}

fn err(p: &Problem) -> SequenceError {
    let e = solve(p, &SolveOptions::default()).expect_err("must be rejected");
    assert_eq!(
        p.validate()
            .err()
            .as_ref()
            .map(|v| v.to_string())
            .unwrap_or_else(|| e.to_string()),
        e.to_string()
    );
    e
}

fn cluster(nodes: &[usize]) -> Cluster {
    Cluster {
        nodes: nodes.to_vec(),
        tool: None,
    }
}

#[test]
fn non_square_matrix() {
    let e = CostMatrix::from_rows(&[vec![0.0, 1.0], vec![1.0]]).unwrap_err();
    assert_eq!(
        e,
        SequenceError::NotSquare {
            row: 1,
            len: 1,
            expected: 2
        }
    );
    assert!(matches!(
        parse_csv_matrix("0,1,2\n1,0\n2,1,0"),
        Err(SequenceError::NotSquare { row: 1, .. })
    ));
}

#[test]
fn asymmetric_matrix() {
    let e = CostMatrix::from_rows(&[vec![0.0, 1.0, 2.0], vec![1.0, 0.0, 3.0], vec![2.0, 4.0, 0.0]]).unwrap_err();
    assert!(e.to_string().contains("c[1][2] = 3"), "{e}");
    let text = "TYPE : TSP\nDIMENSION : 2\nEDGE_WEIGHT_TYPE : EXPLICIT\nEDGE_WEIGHT_FORMAT : FULL_MATRIX\nEDGE_WEIGHT_SECTION\n0 1\n2 0\nEOF\n";
    assert!(matches!(
        parse_tsplib(text),
        Err(SequenceError::Asymmetric { i: 0, j: 1, .. })
    ));
}

#[test]
fn negative_nan_and_infinite_costs() {
    for bad in [-1.0, f64::NAN, f64::INFINITY] {
        let e = CostMatrix::from_rows(&[vec![0.0, bad], vec![bad, 0.0]]).unwrap_err();
        assert!(matches!(e, SequenceError::InvalidCost { i: 0, j: 1, .. }), "{e}");
    }
    assert!(matches!(
        parse_csv_matrix("0,NaN\nNaN,0"),
        Err(SequenceError::InvalidCost { .. })
    ));
}

#[test]
fn forced_connections_closing_a_sub_tour() {
    let mut p = Problem::new(grid(6));
    p.forced = vec![(0, 1), (1, 2), (2, 0)];
    let e = err(&p);
    assert!(
        matches!(e, SequenceError::ForcedSubtour { ref cycle, n: 6 } if cycle.len() == 3),
        "{e}"
    );
    assert!(e.to_string().contains("sub-tour"), "{e}");
}

#[test]
fn forced_connections_giving_degree_three() {
    let mut p = Problem::new(grid(6));
    p.forced = vec![(0, 1), (0, 2), (3, 0)];
    let e = err(&p);
    assert_eq!(
        e,
        SequenceError::ForcedDegree {
            node: 0,
            edges: vec![(0, 1), (0, 2), (0, 3)]
        }
    );
    assert!(e.to_string().contains("node 0"), "{e}");
}

#[test]
fn forced_and_forbidden_at_once() {
    let mut p = Problem::new(grid(6));
    p.forced = vec![(1, 4)];
    p.forbidden = vec![(4, 1)];
    assert_eq!(err(&p), SequenceError::ForcedAndForbidden { a: 4, b: 1 });
}

#[test]
fn clusters_contradicting_forced_connections() {
    let mut p = Problem::new(grid(8));
    p.clusters = vec![cluster(&[0, 1, 2])];
    p.forced = vec![(0, 5), (1, 6), (2, 7)];
    let e = err(&p);
    assert!(
        matches!(e, SequenceError::ClusterContradiction { cluster: 0, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("0-5, 1-6, 2-7"), "{e}");

    p.forced = vec![(0, 5), (0, 6)];
    let e = err(&p);
    assert!(
        matches!(e, SequenceError::ClusterContradiction { cluster: 0, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("node 0"), "{e}");
}

#[test]
fn clusters_contradicting_forbidden_connections() {
    let mut p = Problem::new(grid(6));
    p.clusters = vec![cluster(&[0, 1])];
    p.forbidden = (2..6).map(|v| (0, v)).chain((3..6).map(|v| (1, v))).collect();
    let e = err(&p);
    assert!(
        matches!(e, SequenceError::ClusterContradiction { cluster: 0, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("forbidden"), "{e}");
}

#[test]
fn overlapping_clusters() {
    let mut p = Problem::new(grid(6));
    p.clusters = vec![cluster(&[0, 1, 2]), cluster(&[2, 3])];
    assert_eq!(
        err(&p),
        SequenceError::ClustersOverlap {
            first: 0,
            second: 1,
            node: 2
        }
    );
}

#[test]
fn forbidden_connections_leaving_no_tour() {
    let mut p = Problem::new(grid(6));
    p.forbidden = (1..5).map(|v| (0, v)).collect();
    let e = err(&p);
    assert!(matches!(e, SequenceError::NoTour { .. }), "{e}");
    assert!(e.to_string().contains("node 0"), "{e}");

    // Two triangles joined only by one allowed edge: every node has degree >= 2, no tour exists.
    let mut p = Problem::new(grid(6));
    p.forbidden = [0, 1, 2]
        .iter()
        .flat_map(|&a| [3, 4, 5].iter().map(move |&b| (a, b)))
        .filter(|&e| e != (2, 3))
        .collect();
    let e = err(&p);
    assert!(
        matches!(e, SequenceError::Infeasible { .. } | SequenceError::NoTour { .. }),
        "{e}"
    );

    // Larger than the DP: the branch-and-bound must prove it.
    let mut p = Problem::new(grid(16));
    p.forbidden = (0..8)
        .flat_map(|a| (8..16).map(move |b| (a, b)))
        .filter(|&e| e != (7, 8) && e != (6, 9))
        .collect();
    p.forced = vec![(6, 7)];
    let e = err(&p);
    assert!(
        matches!(e, SequenceError::Infeasible { .. } | SequenceError::NoTour { .. }),
        "{e}"
    );
}

/// One way of breaking a valid problem.
type Edit = Box<dyn Fn(&mut Problem)>;

#[test]
fn unknown_node_ids() {
    let cases: Vec<Edit> = vec![
        Box::new(|p| p.forced = vec![(0, 9)]),
        Box::new(|p| p.forbidden = vec![(7, 1)]),
        Box::new(|p| p.clusters = vec![cluster(&[1, 2, 6])]),
        Box::new(|p| {
            p.ends = Ends::Path {
                start: Some(6),
                end: None,
            }
        }),
        Box::new(|p| {
            p.tasks = vec![Task {
                from: 0,
                to: 8,
                duration_s: 1.0,
            }]
        }),
    ];
    for set in cases {
        let mut p = Problem::new(grid(6));
        set(&mut p);
        let e = err(&p);
        assert!(matches!(e, SequenceError::UnknownNode { n: 6, .. }), "{e}");
    }
}

#[test]
fn open_path_end_with_two_forced_connections() {
    let mut p = Problem::new(grid(6));
    p.forced = vec![(0, 1), (0, 2)];
    p.ends = Ends::Path {
        start: Some(0),
        end: None,
    };
    let e = err(&p);
    assert!(matches!(e, SequenceError::Infeasible { .. }), "{e}");
    assert!(e.to_string().contains("node 0"), "{e}");
}

#[test]
fn negative_task_duration() {
    let mut p = Problem::new(grid(6));
    p.tasks = vec![Task {
        from: 1,
        to: 2,
        duration_s: -0.5,
    }];
    assert!(matches!(err(&p), SequenceError::InvalidCost { i: 1, j: 2, .. }));
}
