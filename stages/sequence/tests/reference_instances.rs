//! External references: every TSPLIB instance in `../shared/datasets/tsplib/`
//! solved to its published optimum with `optimal = true`, the `.opt.tour`
//! lengths recomputed with our TSPLIB distance functions, and the GTSPLIB
//! instances of `../shared/datasets/gtsp/` reaching their reference values.

use spindle_sequence::{parse_tour, parse_tsplib, solve, solve_gtsp, GtspProblem, Problem, SolveOptions, TsplibKind};

/// A shared dataset file's text (`None`: absent, skipped outside CI).
#[track_caller]
fn read(rel: &str) -> Option<String> {
    let path = spindle_test_support::shared_dataset(rel)?;
    Some(std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
}

/// (instance, published optimum) from the dataset README.
const TSPLIB: [(&str, f64); 4] = [
    ("ulysses22", 7013.0),
    ("eil51", 426.0),
    ("berlin52", 7542.0),
    ("kroA100", 21282.0),
];

#[test]
fn tsplib_opt_tours_have_published_lengths() {
    for (name, optimum) in TSPLIB {
        let (Some(tsp), Some(tour)) = (
            read(&format!("tsplib/{name}.tsp")),
            read(&format!("tsplib/{name}.opt.tour")),
        ) else {
            return;
        };
        let inst = parse_tsplib(&tsp).expect("parses");
        let tour = parse_tour(&tour).expect("tour parses");
        assert_eq!(tour.len(), inst.costs.n());
        assert_eq!(inst.costs.tour_length(&tour), optimum, "{name}");
    }
}

#[test]
fn tsplib_solved_to_proven_optimum() {
    for (name, optimum) in TSPLIB {
        let Some(tsp) = read(&format!("tsplib/{name}.tsp")) else {
            return;
        };
        let inst = parse_tsplib(&tsp).expect("parses");
        assert_eq!(inst.kind, TsplibKind::Tsp);
        let t0 = std::time::Instant::now();
        let s = solve(
            &Problem::new(inst.costs.clone()),
            &SolveOptions {
                time_limit_s: 30.0,
                ..Default::default()
            },
        )
        .expect("solves");
        println!(
            "{name}: {} (bound {}, optimal {}) in {:.3} s, {} search nodes",
            s.length,
            s.lower_bound,
            s.optimal,
            t0.elapsed().as_secs_f64(),
            s.search_nodes
        );
        assert_eq!(s.length, optimum, "{name}");
        assert!(s.optimal, "{name} not proven");
        assert_eq!(inst.costs.tour_length(&s.tour), s.length);
    }
}

/// (instance, reference optimum) from the GTSP README.
const GTSPLIB: [(&str, f64); 3] = [("11eil51", 174.0), ("11berlin52", 4040.0), ("20kroA100", 9711.0)];

#[test]
fn gtsplib_reference_values_within_10_s() {
    for (name, reference) in GTSPLIB {
        let Some(text) = read(&format!("gtsp/{name}.gtsp")) else {
            return;
        };
        let inst = parse_tsplib(&text).expect("parses");
        assert_eq!(inst.kind, TsplibKind::Gtsp);
        let p = GtspProblem::new(inst.costs, inst.sets).expect("valid sets");
        let t0 = std::time::Instant::now();
        let s = solve_gtsp(
            &p,
            &SolveOptions {
                time_limit_s: 10.0,
                max_iterations: Some(2000),
                seed: 1,
                ..Default::default()
            },
        )
        .expect("solves");
        println!(
            "{name}: {} in {:.3} s ({} kicks)",
            s.length,
            t0.elapsed().as_secs_f64(),
            s.iterations
        );
        assert_eq!(s.length, reference, "{name}");
        let mut seen = vec![false; p.sets().len()];
        for (&task, &cfg) in s.order.iter().zip(&s.configurations) {
            assert!(p.sets()[task].contains(&cfg));
            assert!(!seen[task]);
            seen[task] = true;
        }
        let recomputed: f64 = (0..s.order.len())
            .map(|i| {
                p.costs()
                    .get(s.configurations[i], s.configurations[(i + 1) % s.order.len()])
            })
            .sum();
        assert_eq!(recomputed, s.length);
    }
}

#[test]
fn gtsplib_files_match_their_tsplib_coordinates() {
    for (g, t) in [
        ("11eil51", "eil51"),
        ("11berlin52", "berlin52"),
        ("20kroA100", "kroA100"),
    ] {
        let (Some(gt), Some(tt)) = (read(&format!("gtsp/{g}.gtsp")), read(&format!("tsplib/{t}.tsp"))) else {
            return;
        };
        let (gi, ti) = (
            parse_tsplib(&gt).expect("gtsp parses"),
            parse_tsplib(&tt).expect("tsp parses"),
        );
        assert_eq!(gi.costs, ti.costs, "{g}");
        let covered: usize = gi.sets.iter().map(|s| s.len()).sum();
        assert_eq!(covered, gi.costs.n(), "{g}: sets partition the nodes");
    }
}
