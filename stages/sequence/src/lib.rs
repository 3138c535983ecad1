//! Sequencing: clustered, constrained travelling-salesman problems (thesis
//! ch. 4, eq. 25-33, Tables 9-11) and configuration-consistent tours (GTSP).
//!
//! # Public API (what the pipeline calls)
//!
//! * Inputs: [`CostMatrix`] (validated symmetric costs; from rows, flat data,
//!   [`parse_csv_matrix`] or [`parse_tsplib`]), wrapped in a [`Problem`] with
//!   [`Ends`], [`Cluster`]s, forced / forbidden pairs, [`Task`]s and a
//!   tool-change cost. Constraint files parse with [`parse_clusters`] and
//!   [`parse_pairs`].
//! * [`solve`]`(&Problem, &SolveOptions) -> Result<Solution, SequenceError>`:
//!   Held-Karp DP for tiny instances, branch-and-bound with a Lagrangian
//!   1-tree bound (proof of optimality) up to `exact_max_nodes`, iterated
//!   local search beyond (with a Held-Karp root bound for the gap).
//! * [`solve_gtsp`]`(&GtspProblem, &SolveOptions) -> Result<GtspSolution, _>`:
//!   one configuration per task; [`configuration_gap`] measures how much the
//!   thesis' independent per-pair choice underestimates the executable cycle.
//! * [`SolveOptions`] is the stage's serde parameter struct
//!   (`deny_unknown_fields`, thesis-scale defaults).
//! * [`seed_cases`]: our own 22-point case of thesis 4.2 (Tables 9-10), the
//!   19-position real case of 4.3 (Table 11) with stand-in costs, and a seeded
//!   tasks x configurations GTSP generator, for tests, benches and demos.
//!
//! Node ids are 0-based everywhere; a returned tour or path satisfies every
//! constraint (it is re-checked by [`Problem::check_sequence`]) or the call
//! fails with the reason.

mod constraints;
mod error;
mod exact;
mod gtsp;
mod heuristic;
mod lists;
mod matrix;
mod problem;
pub mod seed_cases;
mod tsplib;

use std::time::{Duration, Instant};

use serde::Deserialize;

pub use error::SequenceError;
pub use gtsp::{configuration_gap, solve_gtsp, ConfigurationGap, GtspProblem, GtspSolution};
pub use lists::{parse_clusters, parse_pairs};
pub use matrix::{parse_csv_matrix, CostMatrix};
pub use problem::{Cluster, Ends, Problem, Task};
pub use tsplib::{parse_tour, parse_tsplib, TsplibInstance, TsplibKind};

use problem::Instance;

/// When to run the exact branch-and-bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExactMode {
    /// Exact up to `exact_max_nodes`, heuristic beyond.
    #[default]
    Auto,
    /// Always branch-and-bound (until the time limit).
    Always,
    /// Heuristic only (plus the root lower bound).
    Never,
}

/// Solver parameters (the `sequence` stage's parameters).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolveOptions {
    /// Wall-clock budget of one solve, s.
    pub time_limit_s: f64,
    /// Seed of every randomized step.
    pub seed: u64,
    /// Cap on heuristic kicks; set it for byte-identical results independent of machine speed.
    pub max_iterations: Option<u64>,
    /// Exact search policy.
    pub exact: ExactMode,
    /// Largest instance (nodes, incl. an open path's dummy) for which `Auto` searches exactly.
    pub exact_max_nodes: usize,
    /// Largest instance solved by dynamic programming.
    pub dp_max_nodes: usize,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            time_limit_s: 10.0,
            seed: 0,
            max_iterations: None,
            exact: ExactMode::Auto,
            exact_max_nodes: 200,
            dp_max_nodes: 12,
        }
    }
}

impl SolveOptions {
    fn check(&self) -> Result<(), SequenceError> {
        if !(self.time_limit_s.is_finite() && self.time_limit_s > 0.0) {
            return Err(SequenceError::BadParameter {
                name: "time_limit_s",
                message: format!("{} is not a positive number of seconds", self.time_limit_s),
            });
        }
        if self.dp_max_nodes > 16 {
            return Err(SequenceError::BadParameter {
                name: "dp_max_nodes",
                message: format!("{} exceeds 16 (the DP needs 2^n n memory)", self.dp_max_nodes),
            });
        }
        Ok(())
    }
}

/// Which algorithm produced a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Three nodes or fewer: a single tour.
    Trivial,
    /// Held-Karp dynamic programming.
    DynamicProgramming,
    /// Branch-and-bound with the Lagrangian 1-tree bound.
    BranchAndBound,
    /// Iterated local search (with the root bound).
    Heuristic,
}

/// A solved sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Node ids (0-based) in visiting order; a closed tour returns to `tour[0]`.
    pub tour: Vec<usize>,
    /// Whether the last node connects back to the first.
    pub closed: bool,
    /// Cost of each leg in order (n legs when closed, n - 1 when open).
    pub legs: Vec<f64>,
    /// Total cost, the sum of `legs`.
    pub length: f64,
    /// Proven lower bound on the cost of every feasible sequence.
    pub lower_bound: f64,
    /// `(length - lower_bound) / length`.
    pub gap: f64,
    /// Whether `length` is proven optimal.
    pub optimal: bool,
    /// Algorithm used.
    pub method: Method,
    /// Heuristic kicks performed.
    pub iterations: u64,
    /// Branch-and-bound nodes processed.
    pub search_nodes: u64,
}

impl Solution {
    /// Cost without the slowest leg (Table 10, second column): a closed tour opened at its worst leg.
    pub fn length_without_slowest_leg(&self) -> f64 {
        self.length - self.legs.iter().copied().fold(0.0, f64::max)
    }
}

/// Solves a constrained sequencing problem: exact with a proof when small enough, else heuristic.
///
/// # Performance
/// n <= `dp_max_nodes`: O(2^n n^2). Up to `exact_max_nodes`: a short heuristic
/// run then branch-and-bound (each node O(n^2) per subgradient step) for up to
/// 60 % of `time_limit_s`, then local search from its best tour if unproven. Beyond:
/// about 85 % of `time_limit_s` of local search, the rest on the root bound.
pub fn solve(problem: &Problem, opts: &SolveOptions) -> Result<Solution, SequenceError> {
    opts.check()?;
    let started = Instant::now();
    let deadline = started + Duration::from_secs_f64(opts.time_limit_s);
    let inst = Instance::build(problem)?;
    let n = inst.n;
    let infeasible = |how: &str| SequenceError::Infeasible {
        reason: format!("no tour satisfies all constraints ({how})"),
    };
    if n <= 3 {
        let cycle: Vec<usize> = (0..n).collect();
        if n == 3 && !inst.is_feasible(&cycle) {
            return Err(infeasible("the only tour over three nodes violates them"));
        }
        return finish(problem, &inst, &cycle, None, Method::Trivial, 0, 0);
    }
    let shifted = heuristic::Shifted::new(&inst);
    // Below 8 nodes the local-search moves degenerate: the DP is exact and instant there.
    if n <= opts.dp_max_nodes.max(7) {
        let cycle = exact::held_karp_dp(n, &shifted);
        if !inst.is_feasible(&cycle) {
            return Err(infeasible("exhaustive dynamic programming"));
        }
        return finish(problem, &inst, &cycle, None, Method::DynamicProgramming, 0, 0);
    }
    let exact_planned = match opts.exact {
        ExactMode::Auto => n <= opts.exact_max_nodes,
        ExactMode::Always => true,
        ExactMode::Never => false,
    };
    let budget = opts.time_limit_s;
    let (h_deadline, h_iters) = if exact_planned {
        (
            started + Duration::from_secs_f64(0.1 * budget),
            opts.max_iterations.unwrap_or((n * n / 100) as u64),
        )
    } else {
        (
            started + Duration::from_secs_f64(0.85 * budget),
            opts.max_iterations.unwrap_or(u64::MAX),
        )
    };
    let run = heuristic::iterated_local_search(&shifted, None, opts.seed, h_deadline, h_iters);
    let incumbent = inst.is_feasible(&run.cycle).then_some(run.cycle);
    if exact_planned {
        // The search gets most of the budget; if it cannot finish, the local search resumes
        // from its best tour for the rest, and the search's bound stays the certificate.
        let search_deadline = match opts.exact {
            ExactMode::Always => deadline,
            _ => started + Duration::from_secs_f64(0.6 * budget),
        };
        let ex = exact::branch_and_bound(&inst, incumbent, search_deadline);
        if ex.proven {
            return match ex.cycle {
                Some(cycle) => finish(
                    problem,
                    &inst,
                    &cycle,
                    None,
                    Method::BranchAndBound,
                    run.iterations,
                    ex.nodes,
                ),
                None => Err(infeasible("proven by exhaustive branch-and-bound")),
            };
        }
        let Some(best) = ex.cycle else {
            return Err(infeasible("none found within the time limit"));
        };
        let left = opts
            .max_iterations
            .map_or(u64::MAX, |m| m.saturating_sub(run.iterations));
        let more = heuristic::iterated_local_search(&shifted, Some(&best), opts.seed, deadline, left);
        let cycle = if inst.is_feasible(&more.cycle) && inst.cycle_cost(&more.cycle) < inst.cycle_cost(&best) {
            more.cycle
        } else {
            best
        };
        let iterations = run.iterations + more.iterations;
        return finish(
            problem,
            &inst,
            &cycle,
            Some(ex.lower_bound),
            Method::BranchAndBound,
            iterations,
            ex.nodes,
        );
    }
    let Some(cycle) = incumbent else {
        return Err(infeasible("none found by the heuristic within the time limit"));
    };
    let lb = exact::root_bound(&inst, inst.cycle_cost(&cycle), deadline);
    finish(problem, &inst, &cycle, Some(lb), Method::Heuristic, run.iterations, 0)
}

/// Maps an internal cycle back, re-checks every constraint and fills the solution.
fn finish(
    problem: &Problem,
    inst: &Instance,
    cycle: &[usize],
    lower_bound: Option<f64>,
    method: Method,
    iterations: u64,
    search_nodes: u64,
) -> Result<Solution, SequenceError> {
    let tour = inst.to_sequence(cycle);
    let legs = problem.check_sequence(&tour)?;
    let length: f64 = legs.iter().sum();
    let optimal = lower_bound.is_none();
    let lower_bound = lower_bound.map_or(length, |lb| {
        if inst.integral {
            (lb - 1e-6).ceil().min(length)
        } else {
            lb.min(length)
        }
    });
    let gap = if length > 0.0 {
        (length - lower_bound) / length
    } else {
        0.0
    };
    let optimal = optimal || gap <= 0.0;
    Ok(Solution {
        tour,
        closed: problem.is_closed(),
        legs,
        length,
        lower_bound,
        gap,
        optimal,
        method,
        iterations,
        search_nodes,
    })
}
