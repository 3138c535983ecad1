//! Solves TSPLIB / GTSPLIB files and prints one JSON object per file, for
//! `bench/sequence/compare_lkh.py`:
//! `solve_tsplib [--time-limit S] [--seed N] [--max-iterations N] [--max-search-nodes N] [--stall-iterations N]
//! [--exact auto|never|always] FILE...`; a FILE of the form `uni:N:SEED` or `clu:N:SEED`
//! is `seed_cases::random_euclidean(N, SEED, clustered)` (the tests' generated instances).

use std::time::Instant;

use spindle_sequence::seed_cases::random_euclidean;
use spindle_sequence::{
    parse_tsplib, solve, solve_gtsp, ExactMode, GtspProblem, Problem, SolveOptions, TsplibInstance, TsplibKind,
};

fn main() {
    let mut opts = SolveOptions::default();
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--time-limit" => opts.time_limit_s = args.next().and_then(|v| v.parse().ok()).expect("--time-limit S"),
            "--seed" => opts.seed = args.next().and_then(|v| v.parse().ok()).expect("--seed N"),
            "--max-iterations" => opts.max_iterations = args.next().and_then(|v| v.parse().ok()),
            "--max-search-nodes" => opts.max_search_nodes = args.next().and_then(|v| v.parse().ok()),
            "--stall-iterations" => {
                opts.stall_iterations = args.next().and_then(|v| v.parse().ok()).expect("--stall-iterations N")
            }
            "--exact" => {
                opts.exact = match args.next().as_deref() {
                    Some("never") => ExactMode::Never,
                    Some("always") => ExactMode::Always,
                    _ => ExactMode::Auto,
                }
            }
            _ => files.push(a),
        }
    }
    for f in files {
        let inst = match generated(&f) {
            Some(inst) => Ok(inst),
            None => parse_tsplib(&std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{f}: {e}"))),
        };
        let inst = match inst {
            Ok(i) => i,
            Err(e) => {
                println!("{}", serde_json::json!({"file": f, "error": e.to_string()}));
                continue;
            }
        };
        let n = inst.costs.n();
        let t0 = Instant::now();
        let out = if inst.kind == TsplibKind::Gtsp {
            GtspProblem::new(inst.costs, inst.sets)
                .and_then(|p| solve_gtsp(&p, &opts))
                .map(|s| {
                    serde_json::json!({"length": s.length, "tour": s.configurations, "iterations": s.iterations,
                        "stop_rule": s.stop_rule.name(), "best_found_at_s": s.best_found_at_s})
                })
        } else {
            solve(&Problem::new(inst.costs), &opts).map(|s| {
                serde_json::json!({"length": s.length, "lower_bound": s.lower_bound, "optimal": s.optimal, "gap": s.gap,
                    "tour": s.tour, "method": format!("{:?}", s.method), "iterations": s.iterations, "search_nodes": s.search_nodes,
                    "stop_rule": s.stop_rule.name(), "best_found_at_s": s.best_found_at_s})
            })
        };
        let seconds = t0.elapsed().as_secs_f64();
        let mut obj = match out {
            Ok(v) => v,
            Err(e) => serde_json::json!({"error": e.to_string()}),
        };
        obj["name"] = serde_json::json!(inst.name);
        obj["n"] = serde_json::json!(n);
        obj["seconds"] = serde_json::json!(seconds);
        println!("{obj}");
    }
}

/// `uni:N:SEED` / `clu:N:SEED` as a generated instance.
fn generated(spec: &str) -> Option<TsplibInstance> {
    let mut parts = spec.split(':');
    let clustered = match parts.next()? {
        "uni" => false,
        "clu" => true,
        _ => return None,
    };
    let n = parts.next()?.parse().ok()?;
    let seed = parts.next()?.parse().ok()?;
    Some(TsplibInstance {
        name: spec.to_string(),
        kind: TsplibKind::Tsp,
        costs: random_euclidean(n, seed, clustered),
        sets: Vec::new(),
    })
}
