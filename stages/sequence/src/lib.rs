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
//!   Held-Karp DP for tiny instances; up to `exact_max_nodes` the Lagrangian
//!   1-tree bound as the fast first check, then branch and cut on the LP
//!   relaxation (subtour and blossom cuts, `microlp`'s dual simplex) for the
//!   proof of optimality; iterated local search beyond (with a Held-Karp root
//!   bound for the gap). Every solve reports the [`StopRule`] that ended it.
//! * [`solve_gtsp`]`(&GtspProblem, &SolveOptions) -> Result<GtspSolution, _>`:
//!   one configuration per task; [`configuration_gap`] measures how much the
//!   thesis' independent per-pair choice underestimates the executable cycle.
//! * [`SolveOptions`] is the stage's serde parameter struct
//!   (`deny_unknown_fields`, thesis-scale defaults).
//! * [`presolve`]: the tasks no tour can visit, the renumbering of the rest,
//!   the configurations a collision-free tour can use and the task-level
//!   relaxation of a configuration part.
//! * [`part::sequence_part`] and [`part_gtsp::sequence_configurations`]: one
//!   part of named tasks as the `sequence` stage reads it (costs, constraints,
//!   a reference order) presolved, solved and evaluated, with the notes for
//!   its row-level errors; the stage's adapter only decodes and encodes.
//! * [`seed_cases`]: our own 22-point case of thesis 4.2 (Tables 9-10), the
//!   19-position real case of 4.3 (Table 11) with stand-in costs, and a seeded
//!   tasks x configurations GTSP generator, for tests, benches and demos.
//!
//! Node ids are 0-based everywhere; a returned tour or path satisfies every
//! constraint (it is re-checked by [`Problem::check_sequence`]) or the call
//! fails with the reason.

mod budget;
mod combs;
mod constraints;
mod cut;
mod dp;
mod error;
mod exact;
mod gtsp;
mod heuristic;
mod instance;
mod lists;
mod matrix;
mod odd_cuts;
pub mod part;
pub mod part_gtsp;
pub mod presolve;
mod problem;
pub mod seed_cases;
mod separation;
mod sets;
mod tsplib;

use std::time::Instant;

use serde::Deserialize;

pub use error::SequenceError;
pub use gtsp::{configuration_gap, solve_gtsp, ConfigurationGap, GtspProblem, GtspSolution};
pub use lists::{parse_clusters, parse_pairs};
pub use matrix::{parse_csv_matrix, CostMatrix};
pub use problem::{Cluster, Ends, Problem, Task};
pub use tsplib::{parse_tour, parse_tsplib, TsplibInstance, TsplibKind};

use budget::Cap;
use instance::Instance;

/// When to run the exact branch-and-bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExactMode {
    /// Exact up to `exact_max_nodes`, heuristic beyond.
    #[default]
    Auto,
    /// Always search exactly (without a node budget, until the time cap).
    Always,
    /// Heuristic only (plus the root lower bound).
    Never,
}

/// Solver parameters (the `sequence` stage's parameters).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolveOptions {
    /// Wall-clock cap of one solve, s: results depend on machine speed only when it fires
    /// (the solution then reports `StopRule::TimeLimit`); every phase ends by counted work.
    pub time_limit_s: f64,
    /// Seed of every randomized step.
    pub seed: u64,
    /// Cap on heuristic kicks (unset: the stall rule ends the local search).
    pub max_iterations: Option<u64>,
    /// Stop rule: the local search ends after this many kicks in a row without a better tour.
    pub stall_iterations: u64,
    /// Exact search policy.
    pub exact: ExactMode,
    /// Largest instance (nodes, incl. an open path's dummy) for which `Auto` searches exactly.
    pub exact_max_nodes: usize,
    /// Largest instance solved by dynamic programming.
    pub dp_max_nodes: usize,
    /// Prove with branch and cut on the LP relaxation (true) or with the 1-tree branch-and-bound alone.
    pub branch_and_cut: bool,
    /// Cap on exact-search nodes; unset under `Auto`: branch and cut stops after a counted
    /// amount of LP work (simplex pivots times LP columns, about 5-11 s of CPU here) and
    /// the 1-tree search after a node count derived from the size; unbounded under `Always`.
    pub max_search_nodes: Option<u64>,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            time_limit_s: 10.0,
            seed: 0,
            max_iterations: None,
            stall_iterations: DEFAULT_STALL_ITERATIONS,
            exact: ExactMode::Auto,
            exact_max_nodes: 200,
            dp_max_nodes: 12,
            branch_and_cut: true,
            max_search_nodes: None,
        }
    }
}

/// Default of [`SolveOptions::stall_iterations`]: a 100-node, 20-set GTSP part makes 30,000
/// or more kicks a second on one core, so a search that stopped improving ends within about
/// 0.2 s (20kroA100: 0.07-0.18 s in all); on a 1,000-node TSP the local search still finds a
/// better tour every few hundred kicks long after it is within 0.5 % of LKH-3.
pub const DEFAULT_STALL_ITERATIONS: u64 = 5000;

impl SolveOptions {
    fn check(&self) -> Result<(), SequenceError> {
        if self.stall_iterations == 0 {
            return Err(SequenceError::BadParameter {
                name: "stall_iterations",
                message: "0 would stop before the first kick; expected at least 1".into(),
            });
        }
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
    /// The Lagrangian 1-tree bound alone (root of a branch-and-bound), or branch-and-bound on it.
    BranchAndBound,
    /// Branch and cut on the LP relaxation (subtour and blossom cuts).
    BranchAndCut,
    /// Iterated local search (with the root bound).
    Heuristic,
}

/// Which stop rule ended a solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopRule {
    /// Optimality proven (exact method, or a bound that meets the tour).
    Proven,
    /// `time_limit_s` reached.
    TimeLimit,
    /// `stall_iterations` kicks in a row without a better tour.
    Stalled,
    /// `max_iterations` kicks performed.
    IterationLimit,
}

impl StopRule {
    /// The rule's name in tables and JSON.
    pub fn name(self) -> &'static str {
        match self {
            StopRule::Proven => "proven",
            StopRule::TimeLimit => "time_limit",
            StopRule::Stalled => "stalled",
            StopRule::IterationLimit => "iteration_limit",
        }
    }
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
    /// Which stop rule ended the solve.
    pub stop_rule: StopRule,
    /// Seconds from the start of the solve until the returned tour was found.
    pub best_found_at_s: f64,
}

impl Solution {
    /// Cost without the slowest leg (Table 10, second column): a closed tour opened at its worst leg.
    pub fn length_without_slowest_leg(&self) -> f64 {
        self.length - self.legs.iter().copied().fold(0.0, f64::max)
    }
}

/// Solves a constrained sequencing problem: exact with a proof when small enough, else heuristic.
///
/// Stop rules: a proof of optimality ends the solve at once; otherwise it ends after
/// `stall_iterations` kicks without a better tour or `max_iterations` kicks, whichever
/// comes first, and reports the bound and gap it has. Every phase is budgeted by counted
/// work, so the result is the same on every run and machine; `time_limit_s` is an outer cap
/// only, and a solve it cuts short reports `StopRule::TimeLimit`.
///
/// # Performance
/// n <= `dp_max_nodes`: O(2^n n^2). Up to `exact_max_nodes`: a short heuristic run (about
/// n^3 / 2000 kicks), the Lagrangian 1-tree bound (which alone often proves the tour), then
/// branch and cut on the edges the bound leaves (each LP re-solve a few dual simplex pivots)
/// within its work budget or `max_search_nodes` nodes, then local search from its best tour
/// if unproven.
/// Beyond: local search until a stop rule, then the root bound (at most 10^9 / n^2
/// subgradient steps of O(n^2) each).
pub fn solve(problem: &Problem, opts: &SolveOptions) -> Result<Solution, SequenceError> {
    opts.check()?;
    let started = Instant::now();
    solve_within(problem, opts, &Cap::new(started, opts.time_limit_s), started)
}

/// [`solve`] under a given cap (shared by the phases of a GTSP solve); `opts` checked.
pub(crate) fn solve_within(
    problem: &Problem,
    opts: &SolveOptions,
    cap: &Cap,
    started: Instant,
) -> Result<Solution, SequenceError> {
    let inst = Instance::build(problem)?;
    let n = inst.n;
    let infeasible = |how: &str| SequenceError::Infeasible {
        reason: format!("no tour satisfies all constraints ({how})"),
    };
    let exact_end = |cycle: &[usize], method| {
        let found = Found {
            method,
            stop_rule: StopRule::Proven,
            found_at: Instant::now(),
            ..Found::default()
        };
        finish(problem, &inst, cycle, None, started, cap, found)
    };
    if n <= 3 {
        let cycle: Vec<usize> = (0..n).collect();
        if n == 3 && !inst.is_feasible(&cycle) {
            return Err(infeasible("the only tour over three nodes violates them"));
        }
        return exact_end(&cycle, Method::Trivial);
    }
    let shifted = heuristic::Shifted::new(&inst);
    // Below 8 nodes the local-search moves degenerate: the DP is exact and instant there.
    if n <= opts.dp_max_nodes.max(7) {
        let cycle = dp::held_karp_dp(n, &shifted);
        if !inst.is_feasible(&cycle) {
            return Err(infeasible("exhaustive dynamic programming"));
        }
        return exact_end(&cycle, Method::DynamicProgramming);
    }
    let exact_planned = match opts.exact {
        ExactMode::Auto => n <= opts.exact_max_nodes,
        ExactMode::Always => true,
        ExactMode::Never => false,
    };
    let limits = |max_iterations: u64| heuristic::Limits {
        max_iterations,
        stall: opts.stall_iterations,
        cap,
    };
    // `max_iterations` caps the warm-up, it does not lengthen it: a 20-task part proven at
    // the root needs 4 kicks, and 2,000 of them were 95 % of its solve.
    let warm_up = if exact_planned {
        budget::warm_up_kicks(n).min(opts.max_iterations.unwrap_or(u64::MAX))
    } else {
        opts.max_iterations.unwrap_or(u64::MAX)
    };
    let run = heuristic::iterated_local_search(&shifted, None, opts.seed, &limits(warm_up));
    let feasible_run = inst.is_feasible(&run.cycle);
    let incumbent = feasible_run.then(|| run.cycle.clone());
    if exact_planned {
        // The search works through its node budget; if it cannot finish, the local search
        // resumes from its best tour, and the search's bound stays the certificate.
        let max_nodes = opts.max_search_nodes.unwrap_or(match opts.exact {
            ExactMode::Always => u64::MAX,
            _ => budget::search_nodes(n),
        });
        // Branch and cut counts its work unless a node count is asked for.
        let limit = match (opts.max_search_nodes, opts.exact) {
            (Some(nodes), _) => cut::Limit { nodes, work: u64::MAX },
            (None, ExactMode::Always) => cut::Limit {
                nodes: u64::MAX,
                work: u64::MAX,
            },
            (None, _) => cut::Limit {
                nodes: u64::MAX,
                work: budget::CUT_WORK,
            },
        };
        // The branch and cut's primal heuristic: a greedy tour on the LP's edges, then a short
        // local search (a counted number of kicks, so the result never depends on time).
        let primal = |preferred: &[(usize, usize)]| {
            let start = heuristic::greedy_from(&shifted, preferred);
            let kicks = heuristic::Limits {
                max_iterations: budget::guided_kicks(n),
                stall: opts.stall_iterations,
                cap,
            };
            heuristic::iterated_local_search(&shifted, Some(&start), opts.seed, &kicks).cycle
        };
        let ex = prove(&inst, incumbent, cap, (max_nodes, limit), opts.branch_and_cut, &primal);
        let found_at = ex.improved_at.unwrap_or(run.best_at);
        if ex.proven {
            let Some(cycle) = ex.cycle else {
                return Err(infeasible("proven by exhaustive search"));
            };
            let found = Found {
                method: ex.method,
                stop_rule: StopRule::Proven,
                iterations: run.iterations,
                search_nodes: ex.nodes,
                found_at,
            };
            return finish(problem, &inst, &cycle, None, started, cap, found);
        }
        let Some(best) = ex.cycle else {
            return Err(infeasible("none found within the search budget"));
        };
        let left = opts
            .max_iterations
            .map_or(u64::MAX, |m| m.saturating_sub(run.iterations));
        let more = heuristic::iterated_local_search(&shifted, Some(&best), opts.seed, &limits(left));
        let better = inst.is_feasible(&more.cycle) && inst.cycle_cost(&more.cycle) < inst.cycle_cost(&best);
        let (cycle, found_at) = if better {
            (more.cycle, more.best_at)
        } else {
            (best, found_at)
        };
        let found = Found {
            method: ex.method,
            stop_rule: more.stop,
            iterations: run.iterations + more.iterations,
            search_nodes: ex.nodes,
            found_at,
        };
        return finish(problem, &inst, &cycle, Some(ex.lower_bound), started, cap, found);
    }
    let Some(cycle) = incumbent else {
        return Err(infeasible("none found by the heuristic"));
    };
    let lb = exact::root_bound(&inst, inst.cycle_cost(&cycle), cap);
    let found = Found {
        method: Method::Heuristic,
        stop_rule: run.stop,
        iterations: run.iterations,
        search_nodes: 0,
        found_at: run.best_at,
    };
    finish(problem, &inst, &cycle, Some(lb), started, cap, found)
}

/// Outcome of the exact search (1-tree check, then branch and cut).
struct Proof {
    cycle: Option<Vec<usize>>,
    lower_bound: f64,
    proven: bool,
    nodes: u64,
    method: Method,
    improved_at: Option<Instant>,
}

/// The 1-tree bound as the fast first check, then branch and cut on the edges it leaves; the
/// 1-tree branch-and-bound when `cuts` is off or should the LP solver fail.
fn prove(
    inst: &Instance,
    incumbent: Option<Vec<usize>>,
    cap: &Cap,
    (max_nodes, limit): (u64, cut::Limit),
    cuts: bool,
    primal: &cut::Primal,
) -> Proof {
    let n = inst.n;
    let given = incumbent.as_ref().map(|c| inst.cycle_cost(c));
    let improved = |cycle: &Option<Vec<usize>>| {
        let cost = cycle.as_ref().map(|c| inst.cycle_cost(c));
        (cost.is_some() && (given.is_none() || cost < given)).then(Instant::now)
    };
    let (lower_bound, state) = match exact::root_reduction(inst, incumbent.clone(), cap) {
        exact::Root::Proven { cycle } => {
            return Proof {
                improved_at: improved(&cycle),
                lower_bound: cycle.as_ref().map_or(f64::INFINITY, |c| inst.cycle_cost(c)),
                cycle,
                proven: true,
                nodes: 1,
                method: Method::BranchAndBound,
            }
        }
        exact::Root::TimedOut => {
            return Proof {
                cycle: incumbent,
                lower_bound: 0.0,
                proven: false,
                nodes: 0,
                method: Method::BranchAndBound,
                improved_at: None,
            }
        }
        exact::Root::Open { lower_bound, state } => (lower_bound, state),
    };
    // The 1-tree search is far cheaper per node: instances up to 60 nodes try it for a few
    // hundred nodes before an LP is built (beyond, its repeated root ascent alone costs more
    // than the cuts). Its cap counts nodes, not time, so the method never depends on load.
    let quick_nodes = match (cuts, n <= 60) {
        (false, _) => u64::MAX,
        (true, true) => (300_000 / (n * n)) as u64,
        (true, false) => 0,
    };
    let quick = exact::branch_and_bound(inst, incumbent.clone(), cap, quick_nodes.min(max_nodes));
    if quick.proven || !cuts {
        return Proof {
            improved_at: improved(&quick.cycle),
            cycle: quick.cycle,
            lower_bound: quick
                .lower_bound
                .max(if quick.proven { f64::NEG_INFINITY } else { lower_bound }),
            proven: quick.proven,
            nodes: quick.nodes,
            method: Method::BranchAndBound,
        };
    }
    let quick_improved = improved(&quick.cycle);
    let incumbent = quick.cycle.or(incumbent);
    let ub = exact::cut_off(inst, incumbent.as_deref());
    let run = cut::branch_and_cut(inst, &state, incumbent.clone(), ub, cap, limit, primal);
    if let Some(run) = run {
        return Proof {
            lower_bound: if run.proven {
                run.lower_bound
            } else {
                run.lower_bound.max(lower_bound)
            },
            cycle: run.cycle,
            proven: run.proven,
            nodes: run.nodes,
            method: Method::BranchAndCut,
            improved_at: run.improved_at.or(quick_improved),
        };
    }
    let ex = exact::branch_and_bound(inst, incumbent, cap, max_nodes);
    Proof {
        improved_at: improved(&ex.cycle),
        cycle: ex.cycle,
        lower_bound: ex
            .lower_bound
            .max(if ex.proven { f64::NEG_INFINITY } else { lower_bound }),
        proven: ex.proven,
        nodes: ex.nodes,
        method: Method::BranchAndBound,
    }
}

/// How a tour was obtained, for [`Solution`].
struct Found {
    method: Method,
    stop_rule: StopRule,
    iterations: u64,
    search_nodes: u64,
    found_at: Instant,
}

impl Default for Found {
    fn default() -> Self {
        Self {
            method: Method::Trivial,
            stop_rule: StopRule::Proven,
            iterations: 0,
            search_nodes: 0,
            found_at: Instant::now(),
        }
    }
}

/// Maps an internal cycle back, re-checks every constraint and fills the solution.
fn finish(
    problem: &Problem,
    inst: &Instance,
    cycle: &[usize],
    lower_bound: Option<f64>,
    started: Instant,
    cap: &Cap,
    found: Found,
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
        method: found.method,
        iterations: found.iterations,
        search_nodes: found.search_nodes,
        stop_rule: match (optimal, cap.fired()) {
            (true, _) => StopRule::Proven,
            (false, true) => StopRule::TimeLimit,
            (false, false) => found.stop_rule,
        },
        best_found_at_s: found.found_at.saturating_duration_since(started).as_secs_f64(),
    })
}
