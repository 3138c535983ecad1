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
//! * blossoms x(E(H)) + sum x(e_i) <= |H| + (k - 1) / 2 over an odd number k
//!   >= 3 of disjoint teeth e_i, by the odd-component heuristic of Padberg &
//!   Hong (1980): handles are the components of the fractional edges, teeth
//!   the edges at 1 leaving them.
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

use crate::constraints::EdgeState;
use crate::problem::Instance;

/// Values within this distance of 0 or 1 count as integral.
const INT_EPS: f64 = 1e-6;
/// A cut is added only when violated by more than this.
const CUT_EPS: f64 = 1e-4;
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
struct Cut {
    terms: Vec<(usize, f64)>,
    ge: bool,
    rhs: f64,
}

impl Cut {
    fn violation(&self, x: &[f64]) -> f64 {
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
    deadline: Instant,
}

/// Why a node's cutting loop stopped.
enum Node {
    /// Bound, values and the solved LP; branch unless pruned.
    Done(f64, Vec<f64>, Solution),
    /// Infeasible or bounded above the incumbent.
    Pruned,
    /// Deadline or an LP failure.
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
            if Instant::now() >= self.deadline {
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
                cuts = self.subtour_cuts(&x);
                if cuts.is_empty() {
                    cuts = self.blossom_cuts(&x);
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
            for cut in cuts.iter().take(CUTS_PER_ROUND) {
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
            if Instant::now() >= self.deadline {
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

    /// Capacities of the support graph, dense `n * n`.
    fn support(&self, x: &[f64]) -> Vec<f64> {
        let n = self.inst.n;
        let mut w = vec![0.0; n * n];
        for (e, &(a, b)) in self.edges.iter().enumerate() {
            if x[e] > INT_EPS {
                w[a * n + b] += x[e];
                w[b * n + a] += x[e];
            }
        }
        w
    }

    /// The cut x(delta(S)) >= 2 of a node set given by membership.
    fn subtour_cut(&self, inside: &[bool]) -> Cut {
        let terms = self
            .edges
            .iter()
            .enumerate()
            .filter(|&(_, &(a, b))| inside[a] != inside[b])
            .map(|(e, _)| (e, 1.0))
            .collect();
        Cut {
            terms,
            ge: true,
            rhs: 2.0,
        }
    }

    /// Violated subtour cuts: components of the support graph, else Stoer-Wagner phase cuts below 2.
    fn subtour_cuts(&self, x: &[f64]) -> Vec<Cut> {
        let n = self.inst.n;
        let w = self.support(x);
        let comp = components(n, |a, b| w[a * n + b] > INT_EPS);
        let count = comp.iter().copied().max().map_or(0, |m| m + 1);
        let mut sets: Vec<Vec<bool>> = Vec::new();
        if count > 1 {
            for k in 0..count {
                sets.push(comp.iter().map(|&c| c == k).collect());
            }
        } else {
            sets = self.shrunk_min_cuts(x);
        }
        let mut seen: Vec<Vec<bool>> = Vec::new();
        let mut cuts = Vec::new();
        for mut s in sets {
            // delta(S) = delta(V \ S): one representative per cut, the side without node 0.
            if s[0] {
                s.iter_mut().for_each(|b| *b = !*b);
            }
            if seen.contains(&s) {
                continue;
            }
            let cut = self.subtour_cut(&s);
            if cut.violation(x) > CUT_EPS {
                cuts.push(cut);
            }
            seen.push(s);
        }
        cuts
    }

    /// Stoer-Wagner phase cuts below 2 on the support graph with every edge at 1 shrunk: exact,
    /// since with the degree equations a violated cut separating the ends u, v of such an edge
    /// stays violated when v joins u's side (x(delta(S + v)) = x(delta(S)) + 2 - 2 x(v, S)).
    fn shrunk_min_cuts(&self, x: &[f64]) -> Vec<Vec<bool>> {
        let n = self.inst.n;
        let mut root: Vec<usize> = (0..n).collect();
        fn find(root: &mut [usize], mut v: usize) -> usize {
            while root[v] != v {
                root[v] = root[root[v]];
                v = root[v];
            }
            v
        }
        for (e, &(a, b)) in self.edges.iter().enumerate() {
            if x[e] >= 1.0 - INT_EPS {
                let (ra, rb) = (find(&mut root, a), find(&mut root, b));
                root[ra.max(rb)] = ra.min(rb);
            }
        }
        // Roots are the smallest node of their group, so each is numbered before its members.
        let mut group = vec![usize::MAX; n];
        let mut m = 0;
        for v in 0..n {
            let r = find(&mut root, v);
            if group[r] == usize::MAX {
                group[r] = m;
                m += 1;
            }
            group[v] = group[r];
        }
        let mut w = vec![0.0; m * m];
        for (e, &(a, b)) in self.edges.iter().enumerate() {
            let (ga, gb) = (group[a], group[b]);
            if ga != gb && x[e] > INT_EPS {
                w[ga * m + gb] += x[e];
                w[gb * m + ga] += x[e];
            }
        }
        stoer_wagner_cuts(m, w, 2.0 - CUT_EPS)
            .into_iter()
            .map(|inside| (0..n).map(|v| inside[group[v]]).collect())
            .collect()
    }

    /// Blossoms by the odd-component heuristic: handles from the fractional edges, teeth at 1.
    fn blossom_cuts(&self, x: &[f64]) -> Vec<Cut> {
        let n = self.inst.n;
        let frac = |e: usize| x[e] > INT_EPS && x[e] < 1.0 - INT_EPS;
        let mut fadj = vec![false; n * n];
        for (e, &(a, b)) in self.edges.iter().enumerate() {
            if frac(e) {
                fadj[a * n + b] = true;
                fadj[b * n + a] = true;
            }
        }
        let comp = components(n, |a, b| fadj[a * n + b]);
        let count = comp.iter().copied().max().map_or(0, |m| m + 1);
        let mut cuts = Vec::new();
        for k in 0..count {
            let mut inside: Vec<bool> = comp.iter().map(|&c| c == k).collect();
            if inside.iter().filter(|&&b| b).count() < 3 {
                continue;
            }
            // Two teeth meeting outside the handle: that node joins the handle and both teeth
            // go, which keeps their number odd (Grötschel & Holland 1991).
            let teeth = loop {
                let teeth: Vec<usize> = (0..self.edges.len())
                    .filter(|&e| x[e] >= 1.0 - INT_EPS && inside[self.edges[e].0] != inside[self.edges[e].1])
                    .collect();
                let mut outer = vec![0u8; n];
                for &e in &teeth {
                    let (a, b) = self.edges[e];
                    outer[if inside[a] { b } else { a }] += 1;
                }
                match outer.iter().position(|&c| c >= 2) {
                    Some(w) => inside[w] = true,
                    None => break teeth,
                }
            };
            let size = inside.iter().filter(|&&b| b).count();
            let k_teeth = teeth.len();
            if k_teeth < 3 || k_teeth % 2 == 0 || size + 1 >= n {
                continue;
            }
            let mut terms: Vec<(usize, f64)> = (0..self.edges.len())
                .filter(|&e| inside[self.edges[e].0] && inside[self.edges[e].1])
                .map(|e| (e, 1.0))
                .collect();
            terms.extend(teeth.iter().map(|&e| (e, 1.0)));
            let cut = Cut {
                terms,
                ge: false,
                rhs: size as f64 + ((k_teeth - 1) / 2) as f64,
            };
            if cut.violation(x) > CUT_EPS {
                cuts.push(cut);
            }
        }
        cuts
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

/// Connected-component label of every node under `linked`.
fn components(n: usize, linked: impl Fn(usize, usize) -> bool) -> Vec<usize> {
    let mut comp = vec![usize::MAX; n];
    let mut next = 0;
    for s in 0..n {
        if comp[s] != usize::MAX {
            continue;
        }
        comp[s] = next;
        let mut stack = vec![s];
        while let Some(v) = stack.pop() {
            for u in 0..n {
                if comp[u] == usize::MAX && linked(v, u) {
                    comp[u] = next;
                    stack.push(u);
                }
            }
        }
        next += 1;
    }
    comp
}

/// Every cut of a phase of the Stoer-Wagner minimum cut with value below `limit`, as membership vectors.
///
/// # Performance
/// O(n^3) on the dense capacity matrix `w` (consumed).
fn stoer_wagner_cuts(n: usize, mut w: Vec<f64>, limit: f64) -> Vec<Vec<bool>> {
    let mut groups: Vec<Vec<usize>> = (0..n).map(|v| vec![v]).collect();
    let mut active: Vec<usize> = (0..n).collect();
    let mut out = Vec::new();
    let mut key = vec![0.0; n];
    let mut added = vec![false; n];
    while active.len() > 1 {
        for &v in &active {
            key[v] = 0.0;
            added[v] = false;
        }
        let (mut prev, mut last) = (active[0], active[0]);
        for _ in 0..active.len() {
            let pick = active
                .iter()
                .copied()
                .filter(|&v| !added[v])
                .fold(None, |best: Option<usize>, v| match best {
                    Some(b) if key[b] >= key[v] => Some(b),
                    _ => Some(v),
                })
                .unwrap_or(active[0]);
            added[pick] = true;
            prev = last;
            last = pick;
            for &v in &active {
                if !added[v] {
                    key[v] += w[pick * n + v];
                }
            }
        }
        if key[last] < limit {
            let mut inside = vec![false; n];
            for &v in &groups[last] {
                inside[v] = true;
            }
            out.push(inside);
        }
        let moved = std::mem::take(&mut groups[last]);
        groups[prev].extend(moved);
        for &v in &active {
            w[prev * n + v] += w[last * n + v];
            w[v * n + prev] = w[prev * n + v];
        }
        w[prev * n + prev] = 0.0;
        active.retain(|&v| v != last);
    }
    out
}

/// Proves `incumbent` optimal (or improves it) by branch and cut over the edges `state`
/// leaves allowed; `None` when the LP solver fails, so the caller can search otherwise.
///
/// # Performance
/// Each LP re-solve is a few dual simplex pivots; separation is O(n^3) per round.
pub(crate) fn branch_and_cut(
    inst: &Instance,
    state: &[EdgeState],
    incumbent: Option<Vec<usize>>,
    ub: f64,
    deadline: Instant,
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
    let left = deadline.saturating_duration_since(Instant::now());
    if left.is_zero() {
        return None;
    }
    lp.set_time_limit(left);
    let mut search = Search {
        inst,
        edges,
        vars,
        pool: Vec::new(),
        ub,
        best: incumbent,
        improved_at: None,
        deadline,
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
                let lb = open.iter().map(|o| o.bound).fold(node.bound, f64::min);
                return Some(stopped(search, lb, nodes));
            }
        };
        let Some(children) = search.strong_branch(&lp, &x, bound) else {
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
