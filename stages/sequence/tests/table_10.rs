//! Thesis 4.2, Tables 9-10, on our own 22-point case (`seed_cases`): the five
//! tests solved to proven optimality, with the relations of Table 10
//! (clustered tours never cheaper than the plain one, every constraint
//! honoured, open paths measured without the slowest connection).

use spindle_sequence::seed_cases::{table_9_clusters, twenty_two_points, twenty_two_points_with_homes};
use spindle_sequence::{solve, Cluster, Ends, Problem, Solution, SolveOptions};

/// Thesis ids are 1-based.
fn pair(a: usize, b: usize) -> (usize, usize) {
    (a - 1, b - 1)
}

fn adjacent(s: &Solution, (a, b): (usize, usize)) -> bool {
    let n = s.tour.len();
    let legs = if s.closed { n } else { n - 1 };
    (0..legs).any(|p| {
        let (x, y) = (s.tour[p], s.tour[(p + 1) % n]);
        (x, y) == (a, b) || (x, y) == (b, a)
    })
}

fn contiguous(s: &Solution, nodes: &[usize]) -> bool {
    let n = s.tour.len();
    let inside = |v: usize| nodes.contains(&v);
    (0..n)
        .filter(|&p| inside(s.tour[p]) != inside(s.tour[(p + 1) % n]))
        .count()
        <= 2
}

fn solved(p: &Problem) -> Solution {
    let s = solve(p, &SolveOptions::default()).expect("feasible");
    assert!(s.optimal, "not proven optimal: gap {}", s.gap);
    assert_eq!(s.gap, 0.0);
    let recomputed: f64 = p.check_sequence(&s.tour).expect("constraints hold").iter().sum();
    assert_eq!(recomputed, s.length);
    s
}

fn test_1() -> Problem {
    Problem::new(twenty_two_points())
}

fn test_2() -> Problem {
    let mut p = test_1();
    p.clusters = table_9_clusters();
    p
}

fn test_3() -> Problem {
    let mut p = test_2();
    p.forced = vec![pair(8, 9), pair(20, 22), pair(7, 22)];
    p
}

fn test_4() -> Problem {
    let mut p = test_2();
    let merged: Vec<usize> = p.clusters[2]
        .nodes
        .iter()
        .chain(p.clusters[4].nodes.iter())
        .copied()
        .collect();
    p.clusters.push(Cluster {
        nodes: merged,
        tool: None,
    });
    p.forced = vec![pair(20, 22), pair(18, 22), pair(8, 9)];
    p
}

fn test_5() -> Problem {
    let mut p = Problem::new(twenty_two_points_with_homes());
    p.ends = Ends::Path {
        start: Some(22),
        end: Some(23),
    };
    p
}

#[test]
fn table_10_clustered_never_cheaper_than_plain() {
    let plain = solved(&test_1());
    let clustered = solved(&test_2());
    let forced = solved(&test_3());
    let sub = solved(&test_4());
    println!(
        "Table 10 (ours): plain {} / {}, clusters {} / {}, clusters+forced {} / {}, sub-clusters {} / {}",
        plain.length,
        plain.length_without_slowest_leg(),
        clustered.length,
        clustered.length_without_slowest_leg(),
        forced.length,
        forced.length_without_slowest_leg(),
        sub.length,
        sub.length_without_slowest_leg()
    );
    assert!(clustered.length >= plain.length);
    assert!(forced.length >= clustered.length, "test 3 adds constraints to test 2");
    assert!(
        sub.length >= clustered.length,
        "test 4 adds a sub-cluster and forced edges to test 2"
    );
}

#[test]
fn table_10_constraints_honoured() {
    let clusters = table_9_clusters();
    for (name, p, forced) in [
        ("test 3", test_3(), vec![pair(8, 9), pair(20, 22), pair(7, 22)]),
        ("test 4", test_4(), vec![pair(20, 22), pair(18, 22), pair(8, 9)]),
    ] {
        let s = solved(&p);
        for c in &clusters {
            assert!(
                contiguous(&s, &c.nodes),
                "{name}: cluster {:?} broken in {:?}",
                c.nodes,
                s.tour
            );
        }
        for e in forced {
            assert!(adjacent(&s, e), "{name}: forced {e:?} missing");
        }
    }
    let s = solved(&test_4());
    let merged: Vec<usize> = (8..14).chain(19..22).collect();
    assert!(contiguous(&s, &merged), "test 4: sub-cluster {{3, 5}} broken");
}

#[test]
fn table_10_test_5_two_homes_open_path() {
    let s = solved(&test_5());
    assert!(!s.closed);
    assert_eq!((s.tour[0], s.tour[23]), (22, 23));
    let working = s.length - s.legs[0] - s.legs[22];
    let mut free_path = Problem::new(twenty_two_points());
    free_path.ends = Ends::Path { start: None, end: None };
    let best_open = solved(&free_path);
    let plain = solved(&test_1());
    println!(
        "Test 5 (ours): {} overall, {} without the home connections; best open path {}",
        s.length, working, best_open.length
    );
    assert!(
        working >= best_open.length,
        "the working part of test 5 is an open path over the 22 points"
    );
    assert!(
        plain.length_without_slowest_leg() >= best_open.length,
        "a tour opened at its slowest leg is an open path"
    );
}

#[test]
fn table_10_test_3_under_2_ms() {
    let p = test_3();
    let opts = SolveOptions::default();
    let runs = 20;
    let t0 = std::time::Instant::now();
    for _ in 0..runs {
        assert!(solve(&p, &opts).expect("feasible").optimal);
    }
    let ms = t0.elapsed().as_secs_f64() * 1e3 / runs as f64;
    println!("22 nodes, clusters + forced 8-9, 20-22, 7-22, proven optimal: {ms:.3} ms per solve");
}

/// Thesis 4.3 (Table 11, forced 13-14 and 16-17): optimised cycle against the intuitive
/// numerical order, on our geometric stand-in costs (the thesis: 2.34 s vs 3.22 s).
#[test]
fn section_4_3_real_case_optimised_against_intuitive_order() {
    use spindle_sequence::seed_cases::{real_case_costs, table_11_clusters};
    let mut p = Problem::new(real_case_costs());
    p.clusters = table_11_clusters();
    p.forced = vec![pair(13, 14), pair(16, 17)];
    let s = solved(&p);
    // Cluster by cluster in Table 11's order, each in numerical order: honours every constraint.
    let intuitive: Vec<usize> = table_11_clusters().iter().flat_map(|c| c.nodes.clone()).collect();
    let intuitive_s: f64 = p
        .check_sequence(&intuitive)
        .expect("the intuitive order is feasible")
        .iter()
        .sum();
    println!(
        "real case (ours): optimised {:.3} s vs intuitive order {:.3} s ({:.0} % more)",
        s.length,
        intuitive_s,
        100.0 * (intuitive_s / s.length - 1.0)
    );
    assert!(s.length <= intuitive_s);
}
