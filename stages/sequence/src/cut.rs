//! Branch and cut on the internal closed tour (Padberg & Rinaldi 1991;
//! Applegate, Bixby, Chvátal & Cook, "The Traveling Salesman Problem", 2006).
//!
//! The LP relaxation has one variable per edge left free or forced after the
//! root's reduced-cost elimination ([`crate::exact::root_reduction`]: an
//! eliminated edge is in no tour cheaper than the incumbent, so the LP over
//! the rest bounds every tour that could improve on it), the degree
//! equations x(delta(v)) = 2 (eq. 28), the cluster equations
//! x(delta(S)) = 2 (eq. 31-33), forced edges (eq. 29) at x = 1 and forbidden
//! ones (eq. 30) absent. Cuts, all valid for every tour and kept in a global
//! pool:
//!
//! * subtour elimination x(delta(S)) >= 2, separated exactly: the components
//!   of the support graph, else every cut of a phase of Stoer & Wagner's
//!   minimum cut (1997) below 2;
//! * blossoms x(E(H)) + sum x(e_i) <= |H| + (k - 1) / 2 over an odd number
//!   k of at least 3 teeth e_i, by the odd-component heuristic of Padberg & Hong
//!   (1980; handles are the components of the fractional edges, teeth the
//!   edges at 1 leaving them) and by Padberg & Rao's minimum odd cuts
//!   ([`crate::odd_cuts`]);
//! * combs whose teeth are the paths of edges at 1 crossing a handle's
//!   boundary ([`crate::combs`]).
//!
//! Separation lives in [`crate::separation`], [`crate::odd_cuts`] and [`crate::combs`].
//!
//! Nodes are branched on an edge by strong branching (of the few edges
//! closest to 1/2, the one whose children's LPs raise the bound most) and
//! explored best bound first; an integral LP solution without violated cuts is a tour
//! and becomes the incumbent.
//!
//! The LP solver is `microlp`'s dual simplex: every cut and every branching
//! fix is a warm-started re-solve from the parent's basis, which an
//! interior-point method such as clarabel cannot do (it restarts each solve
//! from scratch).

use std::time::Instant;

use microlp::{ComparisonOp, LinearExpr, OptimizationDirection, Solution, SolveOutcome, Variable};

use crate::budget::Cap;
use crate::combs::path_tooth_combs;
use crate::constraints::EdgeState;
use crate::odd_cuts::odd_cut_blossoms;
use crate::problem::Instance;
use crate::separation::Separator;

/// Values within this distance of 0 or 1 count as integral.
pub(crate) const INT_EPS: f64 = 1e-6;
/// A cut is added only when violated by more than this.
pub(crate) const CUT_EPS: f64 = 1e-4;
/// Most cuts added to one LP per separation round.
const CUTS_PER_ROUND: usize = 60;
/// Edges tried by strong branching at each node.
const BRANCH_CANDIDATES: usize = 5;

/// Outcome of the branch and cut.
pub(crate) struct CutRun {
    /// Best feasible internal cycle known (the incumbent or better).
    pub cycle: Option<Vec<usize>>,
    /// Proven lower bound on every feasible tour.
    pub lower_bound: f64,
    /// Whether the search finished, proving the incumbent optimal.
    pub proven: bool,
    /// Search nodes processed.
    pub nodes: u64,
    /// When the search improved on the given incumbent, if it did.
    pub improved_at: Option<Instant>,
}

/// A cut over edge indices: `sum coef * x  (>= or <=)  rhs`.
#[derive(Clone)]
pub(crate) struct Cut {
    /// (edge index, coefficient).
    pub terms: Vec<(usize, f64)>,
    /// `>=` (else `<=`).
    pub ge: bool,
    /// Right-hand side.
    pub rhs: f64,
}

impl Cut {
    /// By how much `x` violates the cut (negative when it holds).
    pub fn violation(&self, x: &[f64]) -> f64 {
        let lhs: f64 = self.terms.iter().map(|&(e, c)| c * x[e]).sum();
        if self.ge {
            self.rhs - lhs
        } else {
            lhs - self.rhs
        }
    }
}

/// An open search node: its LP (cuts and fixes so far) and its bound.
struct Open {
    lp: Solution,
    bound: f64,
}

struct Search<'a> {
    inst: &'a Instance,
    edges: Vec<(usize, usize)>,
    vars: Vec<Variable>,
    pool: Vec<Cut>,
    ub: f64,
    best: Option<Vec<usize>>,
    improved_at: Option<Instant>,
    cap: &'a Cap,
}

/// Why a node's cutting loop stopped.
enum Node {
    /// Bound, values and the solved LP; branch unless pruned.
    Done(f64, Vec<f64>, Solution),
    /// Infeasible or bounded above the incumbent.
    Pruned,
    /// The cap or an LP failure.
    Stopped,
}

impl Search<'_> {
    fn can_prune(&self, lb: f64) -> bool {
        // The LP's tolerances: never prune on a bound that is only numerically above the incumbent.
        let lb = lb - 1e-7 * lb.abs().max(1.0);
        if self.inst.integral {
            lb > self.ub - 1.0 + 1e-6
        } else {
            lb >= self.ub - 1e-9 * self.ub.abs().max(1.0)
        }
    }

    fn values(&self, lp: &Solution) -> Vec<f64> {
        self.vars.iter().map(|&v| lp.var_value(v)).collect()
    }

    fn add(&self, lp: Solution, cut: &Cut) -> Option<Result<Solution, ()>> {
        let expr: LinearExpr = cut
            .terms
            .iter()
            .map(|&(e, c)| (self.vars[e], c))
            .collect::<Vec<_>>()
            .into();
        let op = if cut.ge { ComparisonOp::Ge } else { ComparisonOp::Le };
        settle(lp.add_constraint(expr, op, cut.rhs))
    }

    /// Cutting-plane loop of one node: pool cuts, then separated cuts, until none is violated.
    fn cut_loop(&mut self, mut lp: Solution) -> Node {
        loop {
            if self.cap.expired() {
                return Node::Stopped;
            }
            let bound = lp.objective();
            if self.can_prune(bound) {
                return Node::Pruned;
            }
            let x = self.values(&lp);
            let mut cuts: Vec<Cut> = self
                .pool
                .iter()
                .filter(|c| c.violation(&x) > CUT_EPS)
                .cloned()
                .collect();
            if cuts.is_empty() {
                let sep = Separator {
                    n: self.inst.n,
                    edges: &self.edges,
                };
                cuts = sep.subtour_cuts(&x);
                if cuts.is_empty() {
                    // The exact separator costs n - 1 maximum flows (under a millisecond at 150
                    // nodes): only when the heuristic finds none.
                    cuts = sep.blossom_cuts(&x);
                    if cuts.is_empty() {
                        cuts = odd_cut_blossoms(self.inst.n, &self.edges, &x);
                    }
                    for comb in path_tooth_combs(self.inst.n, &self.edges, &x) {
                        if !cuts.iter().any(|c| c.terms == comb.terms && c.rhs == comb.rhs) {
                            cuts.push(comb);
                        }
                    }
                }
                self.pool.extend(cuts.iter().cloned());
            }
            if cuts.is_empty() {
                if x.iter().all(|&v| v < INT_EPS || v > 1.0 - INT_EPS) {
                    self.record(&x);
                    return Node::Pruned;
                }
                return Node::Done(bound, x, lp);
            }
            cuts.sort_by(|a, b| b.violation(&x).total_cmp(&a.violation(&x)));
            for (k, cut) in cuts.iter().take(CUTS_PER_ROUND).enumerate() {
                // Each added cut is a re-solve: skip the ones the re-solves so far already satisfy.
                if k > 0 && cut.violation(&self.values(&lp)) <= CUT_EPS {
                    continue;
                }
                lp = match self.add(lp, cut) {
                    Some(Ok(next)) => next,
                    Some(Err(())) => return Node::Pruned,
                    None => return Node::Stopped,
                };
            }
        }
    }

    /// Strong branching: of the [`BRANCH_CANDIDATES`] edges closest to 1/2, the one whose two
    /// children (edge fixed out, edge fixed in) raise the smaller bound most; its children,
    /// infeasible ones left out. `None` when the LP solver stops.
    fn strong_branch(&self, lp: &Solution, x: &[f64], bound: f64) -> Option<Vec<Open>> {
        let mut cands: Vec<usize> = (0..x.len())
            .filter(|&e| x[e] > INT_EPS && x[e] < 1.0 - INT_EPS)
            .collect();
        cands.sort_by(|&a, &b| (x[a] - 0.5).abs().total_cmp(&(x[b] - 0.5).abs()).then(a.cmp(&b)));
        let mut best: Option<(f64, Vec<Open>)> = None;
        for &e in cands.iter().take(BRANCH_CANDIDATES) {
            let mut children = Vec::with_capacity(2);
            let mut rise = [f64::INFINITY; 2];
            for (k, val) in [0.0, 1.0].into_iter().enumerate() {
                match settle(lp.clone().fix_var(self.vars[e], val)) {
                    Some(Ok(child)) => {
                        let b = child.objective().max(bound);
                        rise[k] = b - bound;
                        if !self.can_prune(b) {
                            children.push(Open { bound: b, lp: child });
                        }
                    }
                    Some(Err(())) => {}
                    None => return None,
                }
            }
            let score = rise[0].min(rise[1]) * 1e3 + rise[0].max(rise[1]).min(1e300) * 1e-3;
            if best.as_ref().is_none_or(|(s, _)| score > *s) {
                best = Some((score, children));
            }
            if self.cap.expired() {
                break;
            }
        }
        Some(best.map_or_else(Vec::new, |(_, c)| c))
    }

    /// An integral LP point without violated subtour cuts is a tour.
    fn record(&mut self, x: &[f64]) {
        let n = self.inst.n;
        let mut adj = vec![Vec::with_capacity(2); n];
        for (e, &(a, b)) in self.edges.iter().enumerate() {
            if x[e] > 0.5 {
                adj[a].push(b);
                adj[b].push(a);
            }
        }
        if adj.iter().any(|l| l.len() != 2) {
            return;
        }
        let mut cycle = vec![0];
        let (mut prev, mut cur) = (0, adj[0][0]);
        while cur != 0 && cycle.len() <= n {
            cycle.push(cur);
            let next = if adj[cur][0] == prev { adj[cur][1] } else { adj[cur][0] };
            prev = cur;
            cur = next;
        }
        let cost = self.inst.cycle_cost(&cycle);
        if cycle.len() == n && cost < self.ub - 1e-9 * cost.abs().max(1.0) && self.inst.is_feasible(&cycle) {
            self.ub = cost;
            self.best = Some(cycle);
            self.improved_at = Some(Instant::now());
        }
    }
}

/// Turns a solve-like outcome into: a solution, `Err` (infeasible: prune), or `None` (stop).
fn settle(outcome: Result<SolveOutcome, microlp::Error>) -> Option<Result<Solution, ()>> {
    match outcome {
        Ok(o) => o.into_solution().ok().map(Ok),
        Err(microlp::Error::Infeasible) => Some(Err(())),
        Err(_) => None,
    }
}

/// Proves `incumbent` optimal (or improves it) by branch and cut over the edges `state`
/// leaves allowed, within `max_nodes` search nodes (and the cap); `None` when the LP solver
/// fails, so the caller can search otherwise.
///
/// # Performance
/// Each LP re-solve is a few dual simplex pivots; separation is O(n^3) per round.
pub(crate) fn branch_and_cut(
    inst: &Instance,
    state: &[EdgeState],
    incumbent: Option<Vec<usize>>,
    ub: f64,
    cap: &Cap,
    max_nodes: u64,
) -> Option<CutRun> {
    let n = inst.n;
    let mut lp = microlp::Problem::new(OptimizationDirection::Minimize);
    let mut edges = Vec::new();
    let mut vars = Vec::new();
    for a in 0..n {
        for b in (a + 1)..n {
            let s = state[a * n + b];
            if s == EdgeState::Out {
                continue;
            }
            let lo = if s == EdgeState::In { 1.0 } else { 0.0 };
            vars.push(lp.add_var(inst.c(a, b), (lo, 1.0)));
            edges.push((a, b));
        }
    }
    for v in 0..n {
        let expr: Vec<(Variable, f64)> = edges
            .iter()
            .zip(&vars)
            .filter(|&(&(a, b), _)| a == v || b == v)
            .map(|(_, &x)| (x, 1.0))
            .collect();
        lp.add_constraint(expr, ComparisonOp::Eq, 2.0);
    }
    for m in &inst.member {
        let expr: Vec<(Variable, f64)> = edges
            .iter()
            .zip(&vars)
            .filter(|&(&(a, b), _)| m[a] != m[b])
            .map(|(_, &x)| (x, 1.0))
            .collect();
        lp.add_constraint(expr, ComparisonOp::Eq, 2.0);
    }
    if cap.expired() {
        return None;
    }
    lp.set_time_limit(cap.remaining());
    let mut search = Search {
        inst,
        edges,
        vars,
        pool: Vec::new(),
        ub,
        best: incumbent,
        improved_at: None,
        cap,
    };
    let stopped = |search: Search, bound: f64, nodes: u64| CutRun {
        lower_bound: bound.min(search.ub),
        cycle: search.best,
        proven: false,
        nodes,
        improved_at: search.improved_at,
    };
    let root = match settle(lp.solve()) {
        Some(Ok(s)) => s,
        Some(Err(())) => {
            return Some(CutRun {
                lower_bound: search.ub,
                proven: true,
                cycle: search.best,
                nodes: 1,
                improved_at: None,
            })
        }
        None => return None,
    };
    let mut open = vec![Open {
        bound: root.objective(),
        lp: root,
    }];
    let mut nodes = 0;
    while !open.is_empty() {
        if nodes >= max_nodes {
            let lb = open.iter().map(|o| o.bound).fold(f64::INFINITY, f64::min);
            return Some(stopped(search, lb, nodes));
        }
        // Best bound first: the open node with the smallest bound (the earliest on ties).
        let k = (0..open.len())
            .min_by(|&a, &b| open[a].bound.total_cmp(&open[b].bound))
            .unwrap_or(0);
        let node = open.swap_remove(k);
        if search.can_prune(node.bound) {
            continue;
        }
        nodes += 1;
        let outcome = search.cut_loop(node.lp);
        let (bound, x, lp) = match outcome {
            Node::Done(b, x, lp) => (b, x, lp),
            Node::Pruned => continue,
            Node::Stopped => {
                // An LP interrupted by its time limit (the cap's remaining time) marks the cap.
                cap.expired();
                let lb = open.iter().map(|o| o.bound).fold(node.bound, f64::min);
                return Some(stopped(search, lb, nodes));
            }
        };
        let Some(children) = search.strong_branch(&lp, &x, bound) else {
            cap.expired();
            let lb = open.iter().map(|o| o.bound).fold(bound, f64::min);
            return Some(stopped(search, lb, nodes));
        };
        open.extend(children);
    }
    Some(CutRun {
        lower_bound: search.ub,
        cycle: search.best,
        proven: true,
        nodes,
        improved_at: search.improved_at,
    })
}
