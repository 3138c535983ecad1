//! `spindle sequence FILE`: solves one sequencing instance from the command
//! line (thesis ch. 4, eq. 25-33), outside any pipeline.
//!
//! FILE is a TSPLIB file (TYPE TSP or GTSP), a square cost matrix as CSV
//! (one row per line; a header line of column names is skipped) or a Parquet
//! file whose float columns form the matrix. Constraint lists (`--clusters`,
//! `--forced`, `--forbidden`) use the formats of `spindle_sequence`'s list
//! parsers. A GTSP file is solved configuration-consistently by
//! `solve_gtsp`; its lower bound is the proven bound of the TSP over the
//! cheapest connection between every two sets, a relaxation of the GTSP.
//! That relaxation's tour is what the thesis method reports (each leg picks
//! its own configurations): its length and the length of its order executed
//! with one node per set are printed too, the configuration gap.
//! Every bad input is one line naming the file and what is wrong (exit 1).

use crate::tableio;
use arrow::array::{Array, Float32Array, Float64Array};
use arrow::datatypes::DataType;
use serde::Serialize;
use spindle_sequence::{
    parse_clusters, parse_csv_matrix, parse_pairs, parse_tsplib, solve, solve_gtsp, CostMatrix, Ends, GtspProblem,
    Method, Problem, SolveOptions, TsplibKind,
};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Arguments of `spindle sequence`.
#[derive(Debug, clap::Args)]
pub struct SequenceArgs {
    /// Instance: a TSPLIB file (.tsp, .gtsp: TYPE TSP or GTSP), a square cost
    /// matrix as CSV (an optional header line is skipped) or Parquet (all float
    /// columns, in order, form the matrix).
    pub file: PathBuf,
    /// Wall-clock cap of the solve, in seconds: every phase ends by counted
    /// work, so results depend on machine speed only when the cap fires
    /// (stop_rule = time_limit).
    #[arg(long, value_name = "SECONDS", default_value_t = SolveOptions::default().time_limit_s)]
    pub time_limit: f64,
    /// Seed of every randomized step.
    #[arg(long, value_name = "N", default_value_t = SolveOptions::default().seed)]
    pub seed: u64,
    /// Cap on heuristic kicks (without it the stall rule ends the search).
    #[arg(long, value_name = "N")]
    pub max_iterations: Option<u64>,
    /// Stop rule: end the local search after N kicks in a row without a
    /// better tour (a proof of optimality, --time-limit and
    /// --max-iterations stop it too).
    #[arg(long, value_name = "N", default_value_t = SolveOptions::default().stall_iterations)]
    pub stall_iterations: u64,
    /// Print one JSON object {"n", "length", "lower_bound", "optimal", "gap",
    /// "tour", "seconds", "best_found_at_s", "stop_rule"} (tour: 0-based node
    /// indices in visiting order; best_found_at_s: when the solve found the
    /// returned tour; stop_rule: proven | time_limit | stalled |
    /// iteration_limit; a GTSP adds "independent_choice_length",
    /// "independent_order_length").
    #[arg(long)]
    pub json: bool,
    /// Clusters visited contiguously (eq. 31): one cluster per line, node ids
    /// separated by commas or spaces; clusters may nest.
    #[arg(long, value_name = "FILE")]
    pub clusters: Option<PathBuf>,
    /// Forced connections (eq. 29): one "i,j" pair per line.
    #[arg(long, value_name = "FILE")]
    pub forced: Option<PathBuf>,
    /// Forbidden connections (eq. 30): one "i,j" pair per line.
    #[arg(long, value_name = "FILE")]
    pub forbidden: Option<PathBuf>,
    /// Fixed first node: the result is an open path from it (a closed tour
    /// through it when --end is the same node).
    #[arg(long, value_name = "ID")]
    pub start: Option<usize>,
    /// Fixed last node of an open path.
    #[arg(long, value_name = "ID")]
    pub end: Option<usize>,
    /// Node ids in constraint files and --start/--end count from 1 (as TSPLIB
    /// and the thesis do); without it they are 0-based. The printed tour and
    /// error messages are always 0-based.
    #[arg(long)]
    pub one_based: bool,
}

/// The `--json` output.
#[derive(Debug, Serialize)]
struct Report {
    n: usize,
    length: f64,
    lower_bound: f64,
    optimal: bool,
    gap: f64,
    tour: Vec<usize>,
    seconds: f64,
    /// Seconds from the start until the returned tour was found.
    best_found_at_s: f64,
    /// Which stop rule ended the solve.
    stop_rule: &'static str,
    /// GTSP: what the thesis method reports, the best tour over the cheapest node pair of every two sets.
    #[serde(skip_serializing_if = "Option::is_none")]
    independent_choice_length: Option<f64>,
    /// GTSP: that tour's set order executed with one node per set (best choice).
    #[serde(skip_serializing_if = "Option::is_none")]
    independent_order_length: Option<f64>,
}

/// What the summary says about how the result was obtained.
struct Detail {
    name: String,
    closed: bool,
    method: &'static str,
}

/// Runs the subcommand: prints the result, or one error line and exits 1.
pub fn run(args: &SequenceArgs) -> ExitCode {
    match solve_file(args) {
        Ok((report, detail)) => {
            if args.json {
                match serde_json::to_string(&report) {
                    Ok(s) => println!("{s}"),
                    Err(e) => {
                        eprintln!("error: {e}");
                        return ExitCode::from(1);
                    }
                }
            } else {
                print!("{}", summary(&report, &detail));
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

fn summary(r: &Report, d: &Detail) -> String {
    let shape = if d.closed { "closed tour" } else { "open path" };
    let proof = if r.optimal {
        "proven optimal"
    } else {
        "not proven optimal"
    };
    let tour: Vec<String> = r.tour.iter().map(|v| v.to_string()).collect();
    let mut s = format!(
        "{}: {} nodes, {shape}\nlength       {}\nlower bound  {} (gap {:.3} %)\noptimal      {} ({})\nseconds      {:.3} (best found at {:.3}, stopped: {})\ntour         {}\n",
        d.name,
        r.n,
        r.length,
        r.lower_bound,
        100.0 * r.gap,
        if r.optimal { "yes" } else { "no" },
        format_args!("{proof}, {}", d.method),
        r.seconds,
        r.best_found_at_s,
        r.stop_rule,
        tour.join(" ")
    );
    if let (Some(estimate), Some(executed)) = (r.independent_choice_length, r.independent_order_length) {
        let short = if executed > 0.0 {
            100.0 * (executed - estimate) / executed
        } else {
            0.0
        };
        s.push_str(&format!(
            "thesis-style {estimate} (each leg picks its own nodes); its order executed with one node per set {executed} (the estimate is {short:.2} % short)\n"
        ));
    }
    s
}

fn method_name(m: Method) -> &'static str {
    match m {
        Method::Trivial => "trivial",
        Method::DynamicProgramming => "dynamic programming",
        Method::BranchAndBound => "branch-and-bound",
        Method::BranchAndCut => "branch-and-cut",
        Method::Heuristic => "iterated local search",
    }
}

/// The kinds of instance file.
enum Instance {
    Tsp {
        name: String,
        costs: CostMatrix,
    },
    Gtsp {
        name: String,
        costs: CostMatrix,
        sets: Vec<Vec<usize>>,
    },
}

fn solve_file(args: &SequenceArgs) -> Result<(Report, Detail), String> {
    let opts = SolveOptions {
        time_limit_s: args.time_limit,
        seed: args.seed,
        max_iterations: args.max_iterations,
        stall_iterations: args.stall_iterations,
        ..SolveOptions::default()
    };
    if !(opts.time_limit_s.is_finite() && opts.time_limit_s > 0.0) {
        return Err(format!(
            "--time-limit {}: expected a positive number of seconds",
            args.time_limit
        ));
    }
    let file = args.file.display().to_string();
    match read_instance(&args.file)? {
        Instance::Tsp { name, costs } => {
            let problem = constrained(args, costs)?;
            let t0 = Instant::now();
            let s = solve(&problem, &opts).map_err(|e| format!("{file}: {e}"))?;
            let seconds = t0.elapsed().as_secs_f64();
            let report = Report {
                n: problem.n(),
                length: s.length,
                lower_bound: s.lower_bound,
                optimal: s.optimal,
                gap: s.gap,
                tour: s.tour,
                seconds,
                best_found_at_s: s.best_found_at_s,
                stop_rule: s.stop_rule.name(),
                independent_choice_length: None,
                independent_order_length: None,
            };
            Ok((
                report,
                Detail {
                    name,
                    closed: s.closed,
                    method: method_name(s.method),
                },
            ))
        }
        Instance::Gtsp { name, costs, sets } => {
            if let Some(flag) = constraint_flag(args) {
                return Err(format!(
                    "{file}: {flag} applies to TSP instances; a GTSP instance takes no constraints"
                ));
            }
            let t0 = Instant::now();
            let problem = GtspProblem::new(costs, sets).map_err(|e| format!("{file}: {e}"))?;
            let s = solve_gtsp(&problem, &opts).map_err(|e| format!("{file}: {e}"))?;
            let relaxed = solve(&Problem::new(problem.independent_choice_costs()), &opts)
                .map_err(|e| format!("{file}: set-level bound: {e}"))?;
            // The relaxation's tour is the thesis method's: each leg picks its configurations alone.
            let executed = problem.best_configurations(&relaxed.tour).1;
            let seconds = t0.elapsed().as_secs_f64();
            let lower_bound = relaxed.lower_bound.min(s.length);
            let gap = if s.length > 0.0 {
                (s.length - lower_bound) / s.length
            } else {
                0.0
            };
            let report = Report {
                n: s.configurations.len(),
                length: s.length,
                lower_bound,
                optimal: gap <= 0.0,
                gap,
                tour: s.configurations,
                seconds,
                best_found_at_s: s.best_found_at_s,
                stop_rule: if gap <= 0.0 { "proven" } else { s.stop_rule.name() },
                independent_choice_length: Some(relaxed.length),
                independent_order_length: Some(executed),
            };
            Ok((
                report,
                Detail {
                    name,
                    closed: true,
                    method: "GTSP local search, set-level TSP bound",
                },
            ))
        }
    }
}

fn constraint_flag(args: &SequenceArgs) -> Option<&'static str> {
    [
        (args.clusters.is_some(), "--clusters"),
        (args.forced.is_some(), "--forced"),
        (args.forbidden.is_some(), "--forbidden"),
        (args.start.is_some(), "--start"),
        (args.end.is_some(), "--end"),
    ]
    .into_iter()
    .find_map(|(given, flag)| given.then_some(flag))
}

/// The problem over `costs` with the constraint files and ends of `args`.
fn constrained(args: &SequenceArgs, costs: CostMatrix) -> Result<Problem, String> {
    let base = usize::from(args.one_based);
    let mut problem = Problem::new(costs);
    if let Some(path) = &args.clusters {
        problem.clusters = parse_clusters(&read_text(path)?, base).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    if let Some(path) = &args.forced {
        problem.forced = parse_pairs(&read_text(path)?, base).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    if let Some(path) = &args.forbidden {
        problem.forbidden = parse_pairs(&read_text(path)?, base).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let id = |flag: &str, v: Option<usize>| -> Result<Option<usize>, String> {
        v.map(|v| {
            v.checked_sub(base)
                .ok_or_else(|| format!("{flag} {v}: node ids count from 1 with --one-based"))
        })
        .transpose()
    };
    let (start, end) = (id("--start", args.start)?, id("--end", args.end)?);
    if start.is_some() || end.is_some() {
        problem.ends = Ends::Path { start, end };
    }
    Ok(problem)
}

fn read_text(path: &Path) -> Result<String, String> {
    std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))
}

fn read_instance(path: &Path) -> Result<Instance, String> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| format!("{file}: {e}"))?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| file.clone());
    if bytes.starts_with(b"PAR1") {
        return Ok(Instance::Tsp {
            name,
            costs: parquet_matrix(path)?,
        });
    }
    let text = String::from_utf8(bytes).map_err(|_| format!("{file}: neither a Parquet file nor UTF-8 text"))?;
    let first = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .unwrap_or("");
    if is_tsplib_keyword(first) {
        let inst = parse_tsplib(&text).map_err(|e| format!("{file}: {e}"))?;
        let name = if inst.name.is_empty() { name } else { inst.name };
        return Ok(match inst.kind {
            TsplibKind::Tsp => Instance::Tsp {
                name,
                costs: inst.costs,
            },
            TsplibKind::Gtsp => Instance::Gtsp {
                name,
                costs: inst.costs,
                sets: inst.sets,
            },
        });
    }
    let costs = parse_csv_matrix(&without_header(&text)).map_err(|e| format!("{file}: {e}"))?;
    Ok(Instance::Tsp { name, costs })
}

/// Whether a line opens a TSPLIB file (a specification keyword).
fn is_tsplib_keyword(line: &str) -> bool {
    let key = line.split(':').next().unwrap_or("").trim().to_ascii_uppercase();
    matches!(
        key.as_str(),
        "NAME" | "TYPE" | "COMMENT" | "DIMENSION" | "EDGE_WEIGHT_TYPE"
    )
}

/// The CSV text with its first content line blanked when it is a header
/// (no field parses as a number); line numbers in errors stay those of the file.
fn without_header(text: &str) -> String {
    let mut lines: Vec<&str> = text.lines().collect();
    if let Some(k) = lines
        .iter()
        .position(|l| !l.trim().is_empty() && !l.trim().starts_with('#'))
    {
        let fields: Vec<&str> = lines[k]
            .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
            .filter(|t| !t.is_empty())
            .collect();
        if fields.iter().all(|t| t.trim_matches('"').parse::<f64>().is_err()) {
            lines[k] = "";
        }
    }
    lines.join("\n")
}

/// A Parquet file's float columns as a square matrix (row r = matrix row r).
fn parquet_matrix(path: &Path) -> Result<CostMatrix, String> {
    let file = path.display().to_string();
    let batches = tableio::read_parquet(path)?;
    let Some(first) = batches.first() else {
        return Err(format!("{file}: the Parquet file holds no rows"));
    };
    let schema = first.schema();
    let columns: Vec<usize> = (0..schema.fields().len())
        .filter(|&i| matches!(schema.field(i).data_type(), DataType::Float64 | DataType::Float32))
        .collect();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for b in &batches {
        for r in 0..b.num_rows() {
            let mut row = Vec::with_capacity(columns.len());
            for &c in &columns {
                let col = b.column(c);
                let name = schema.field(c).name();
                if col.is_null(r) {
                    return Err(format!("{file}: row {}: column '{name}' is empty", rows.len() + 1));
                }
                let v = match col.data_type() {
                    DataType::Float64 => col.as_any().downcast_ref::<Float64Array>().map(|a| a.value(r)),
                    _ => col
                        .as_any()
                        .downcast_ref::<Float32Array>()
                        .map(|a| f64::from(a.value(r))),
                };
                row.push(v.ok_or_else(|| format!("{file}: column '{name}' is not a float column"))?);
            }
            rows.push(row);
        }
    }
    if columns.len() != rows.len() {
        return Err(format!(
            "{file}: {} rows but {} float columns; a cost matrix must be square",
            rows.len(),
            columns.len()
        ));
    }
    CostMatrix::from_rows(&rows).map_err(|e| format!("{file}: {e}"))
}
