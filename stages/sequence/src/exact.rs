//! Exact solvers with a certificate.
//!
//! * [`crate::dp::held_karp_dp`]: dynamic programming for very small instances.
//! * [`branch_and_bound`]: depth-first branch-and-bound whose bound is the
//!   Lagrangian 1-tree of Held & Karp (1970/71), maximised by subgradient
//!   ascent, generalised to clusters: each cluster S adds the relaxed
//!   equality x(delta(S)) = 2 (contiguity, eq. 31-33) with its own
//!   multiplier, exactly as the node-degree equalities (eq. 28) carry theirs.
//!   Forced edges (eq. 29) are kept in every 1-tree, forbidden ones (eq. 30)
//!   never enter it; branching fixes edges at a node or cluster boundary
//!   crossed more than twice (Volgenant & Jonker 1982); reduced-cost edge
//!   elimination and constraint propagation shrink every subproblem.

use crate::budget::{root_ascent_steps, Cap};
use crate::constraints::{propagate, EdgeState};
use crate::instance::Instance;

/// Outcome of the branch-and-bound.
pub(crate) struct ExactRun {
    /// Best feasible internal cycle known (the incumbent or better).
    pub cycle: Option<Vec<usize>>,
    /// Proven lower bound on every feasible tour.
    pub lower_bound: f64,
    /// Whether the search finished, proving `upper` optimal (or infeasibility when `cycle` is None).
    pub proven: bool,
    /// Search nodes processed.
    pub nodes: u64,
}

/// A 1-tree: parent links over nodes 1..n-1 and the two edges of node 0.
struct OneTree {
    value: f64,
    parent: Vec<usize>,
    zero: [usize; 2],
    deg: Vec<u32>,
}

impl OneTree {
    fn edges(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (2..self.parent.len())
            .map(|v| (self.parent[v], v))
            .chain(self.zero.iter().map(|&u| (0, u)))
    }
}

/// One open subproblem.
struct Node {
    state: Vec<EdgeState>,
    pi: Vec<f64>,
    mu: Vec<f64>,
    lb: f64,
}

/// What a subgradient ascent concluded.
enum Ascent {
    /// The subproblem cannot hold a better tour (or none at all).
    Pruned,
    /// Bound and 1-tree at the best multipliers; branch on it.
    Open { lb: f64, tree: OneTree },
    /// The cap passed before any bound was computed.
    TimedOut,
}

struct Bnb<'a> {
    inst: &'a Instance,
    n: usize,
    w: Vec<f64>,
    ub: f64,
    best: Option<Vec<usize>>,
    nodes: u64,
    cap: &'a Cap,
}

impl Bnb<'_> {
    fn can_prune(&self, lb: f64) -> bool {
        if self.inst.integral {
            lb > self.ub - 1.0 + 1e-7
        } else {
            lb >= self.ub - 1e-9 * self.ub.abs().max(1.0)
        }
    }

    fn fill_weights(&mut self, pi: &[f64], mu: &[f64]) {
        let n = self.n;
        for i in 0..n {
            for j in 0..n {
                self.w[i * n + j] = self.inst.cost[i * n + j] + pi[i] + pi[j];
            }
        }
        for (k, s) in self.inst.sets.iter().enumerate() {
            if mu[k] == 0.0 {
                continue;
            }
            let m = &self.inst.member[k];
            for &a in s {
                for (b, &inside) in m.iter().enumerate() {
                    if !inside {
                        self.w[a * n + b] += mu[k];
                        self.w[b * n + a] += mu[k];
                    }
                }
            }
        }
    }

    /// Lagrangian weight of edge i-j: cost plus node and cluster multipliers.
    #[inline]
    fn weight(&self, i: usize, j: usize, pi: &[f64], mu: &[f64]) -> f64 {
        let mut w = self.inst.cost[i * self.n + j] + pi[i] + pi[j];
        for (k, m) in self.inst.member.iter().enumerate() {
            if m[i] != m[j] {
                w += mu[k];
            }
        }
        w
    }

    /// Minimum 1-tree under the Lagrangian weights, forced edges kept, forbidden ones excluded.
    ///
    /// `adj` lists the non-forbidden edges of every node, so each call is O(|E| + n^2 / 2) with
    /// cheap comparisons only.
    fn one_tree(&self, state: &[EdgeState], adj: &[Vec<u32>], pi: &[f64], mu: &[f64]) -> Option<OneTree> {
        let n = self.n;
        let mut sel = vec![f64::INFINITY; n];
        let mut key = vec![0.0; n];
        let mut parent = vec![usize::MAX; n];
        let mut in_tree = vec![false; n];
        let mut deg = vec![0u32; n];
        let mut rest: Vec<u32> = (2..n as u32).collect();
        let mut value = 0.0;
        in_tree[0] = true;
        in_tree[1] = true;
        let mut last = 1;
        while !rest.is_empty() {
            for &j in &adj[last] {
                let j = j as usize;
                if in_tree[j] {
                    continue;
                }
                let w = self.weight(last, j, pi, mu);
                let s = if state[last * n + j] == EdgeState::In {
                    f64::NEG_INFINITY
                } else {
                    w
                };
                if s < sel[j] {
                    sel[j] = s;
                    key[j] = w;
                    parent[j] = last;
                }
            }
            let mut best = 0;
            for k in 1..rest.len() {
                if sel[rest[k] as usize] < sel[rest[best] as usize] {
                    best = k;
                }
            }
            let pick = rest.swap_remove(best) as usize;
            if sel[pick] == f64::INFINITY {
                return None;
            }
            in_tree[pick] = true;
            value += key[pick];
            deg[parent[pick]] += 1;
            deg[pick] += 1;
            last = pick;
        }
        let mut zero = [usize::MAX; 2];
        let mut zero_w = [f64::INFINITY; 2];
        let mut forced = 0;
        for &u in &adj[0] {
            let u = u as usize;
            if state[u] == EdgeState::In {
                if forced == 2 {
                    return None;
                }
                zero[forced] = u;
                zero_w[forced] = f64::NEG_INFINITY;
                forced += 1;
            }
        }
        for &u in &adj[0] {
            let u = u as usize;
            if state[u] == EdgeState::In {
                continue;
            }
            let w = self.weight(0, u, pi, mu);
            if w < zero_w[1] {
                if w < zero_w[0] {
                    zero[1] = zero[0];
                    zero_w[1] = zero_w[0];
                    zero[0] = u;
                    zero_w[0] = w;
                } else {
                    zero[1] = u;
                    zero_w[1] = w;
                }
            }
        }
        if zero.contains(&usize::MAX) {
            return None;
        }
        for &u in &zero {
            value += self.weight(0, u, pi, mu);
            deg[u] += 1;
        }
        deg[0] = 2;
        Some(OneTree {
            value,
            parent,
            zero,
            deg,
        })
    }

    /// Subgradient ascent on node and cluster multipliers (Polyak steps towards the incumbent).
    fn ascent(&mut self, state: &[EdgeState], pi: &mut [f64], mu: &mut [f64], root: bool) -> Ascent {
        let n = self.n;
        let adj: Vec<Vec<u32>> = (0..n)
            .map(|i| {
                (0..n as u32)
                    .filter(|&j| state[i * n + j as usize] != EdgeState::Out)
                    .collect()
            })
            .collect();
        let k_sets = self.inst.sets.len();
        let (max_iter, patience, mut lambda) = if root {
            (root_ascent_steps(n), 30, 2.0)
        } else {
            (100, 10, 1.0)
        };
        let mut best_lb = f64::NEG_INFINITY;
        let mut best_pi = pi.to_vec();
        let mut best_mu = mu.to_vec();
        let mut since = 0;
        let mut g = vec![0.0; n];
        let mut gs = vec![0.0; k_sets];
        for _ in 0..max_iter {
            if self.cap.expired() {
                break;
            }
            let Some(tree) = self.one_tree(state, &adj, pi, mu) else {
                return Ascent::Pruned;
            };
            let lb = tree.value - 2.0 * pi.iter().sum::<f64>() - 2.0 * mu.iter().sum::<f64>();
            let mut norm = 0.0;
            for (gv, &d) in g.iter_mut().zip(&tree.deg) {
                *gv = d as f64 - 2.0;
                norm += *gv * *gv;
            }
            for (k, m) in self.inst.member.iter().enumerate() {
                gs[k] = tree.edges().filter(|&(a, b)| m[a] != m[b]).count() as f64 - 2.0;
                norm += gs[k] * gs[k];
            }
            if lb > best_lb + 1e-12 * lb.abs().max(1.0) {
                best_lb = lb;
                best_pi.copy_from_slice(pi);
                best_mu.copy_from_slice(mu);
                since = 0;
            } else {
                since += 1;
                if since >= patience {
                    lambda *= 0.5;
                    since = 0;
                }
            }
            if self.can_prune(lb) {
                return Ascent::Pruned;
            }
            if norm == 0.0 {
                self.record_tour(&tree);
                return Ascent::Pruned;
            }
            if lambda < 1e-3 {
                break;
            }
            let target = if self.ub.is_finite() {
                self.ub
            } else {
                lb + 0.05 * lb.abs() + 1.0
            };
            let step = lambda * (target - lb).max(1e-9 * lb.abs().max(1.0)) / norm;
            for v in 0..n {
                pi[v] += step * g[v];
            }
            for k in 0..k_sets {
                mu[k] += step * gs[k];
            }
        }
        if !best_lb.is_finite() {
            return Ascent::TimedOut;
        }
        pi.copy_from_slice(&best_pi);
        mu.copy_from_slice(&best_mu);
        self.fill_weights(pi, mu);
        let Some(tree) = self.one_tree(state, &adj, pi, mu) else {
            return Ascent::Pruned;
        };
        Ascent::Open { lb: best_lb, tree }
    }

    /// A 1-tree with all degrees 2 and every cluster crossed twice is a feasible tour.
    fn record_tour(&mut self, tree: &OneTree) {
        let n = self.n;
        let mut adj = vec![Vec::with_capacity(2); n];
        for (a, b) in tree.edges() {
            adj[a].push(b);
            adj[b].push(a);
        }
        let mut cycle = vec![0];
        let (mut prev, mut cur) = (0, adj[0][0]);
        while cur != 0 {
            cycle.push(cur);
            let next = if adj[cur][0] == prev { adj[cur][1] } else { adj[cur][0] };
            prev = cur;
            cur = next;
        }
        let cost = self.inst.cycle_cost(&cycle);
        if cycle.len() == n && cost < self.ub && self.inst.is_feasible(&cycle) {
            self.ub = cost;
            self.best = Some(cycle);
        }
    }

    /// Forbids every free edge whose reduced cost lifts the bound past the incumbent.
    fn eliminate(&self, state: &mut [EdgeState], tree: &OneTree, lb: f64) {
        let n = self.n;
        let w = &self.w;
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
        for v in 2..n {
            adj[v].push(tree.parent[v]);
            adj[tree.parent[v]].push(v);
        }
        let removable_zero = tree
            .zero
            .iter()
            .filter(|&&u| state[u] != EdgeState::In)
            .map(|&u| w[u])
            .fold(f64::NEG_INFINITY, f64::max);
        for u in 1..n {
            if state[u] == EdgeState::Free
                && !tree.zero.contains(&u)
                && removable_zero.is_finite()
                && self.can_prune(lb + w[u] - removable_zero)
            {
                state[u] = EdgeState::Out;
                state[u * n] = EdgeState::Out;
            }
        }
        let mut max_on_path = vec![f64::NEG_INFINITY; n];
        let mut stack = Vec::with_capacity(n);
        let mut seen = vec![usize::MAX; n];
        for s in 1..n {
            max_on_path[s] = f64::NEG_INFINITY;
            seen[s] = s;
            stack.push(s);
            while let Some(v) = stack.pop() {
                for &u in &adj[v] {
                    if seen[u] != s {
                        seen[u] = s;
                        let e = if state[v * n + u] == EdgeState::In {
                            f64::NEG_INFINITY
                        } else {
                            w[v * n + u]
                        };
                        max_on_path[u] = max_on_path[v].max(e);
                        stack.push(u);
                    }
                }
            }
            for t in (s + 1)..n {
                if state[s * n + t] == EdgeState::Free
                    && tree.parent[t] != s
                    && tree.parent[s] != t
                    && max_on_path[t].is_finite()
                    && self.can_prune(lb + w[s * n + t] - max_on_path[t])
                {
                    state[s * n + t] = EdgeState::Out;
                    state[t * n + s] = EdgeState::Out;
                }
            }
        }
    }

    /// Children of an open node: fix edges at a node (or cluster) crossed more than twice.
    fn branch(&self, state: &[EdgeState], tree: &OneTree) -> Vec<Vec<EdgeState>> {
        let n = self.n;
        let edges: Vec<(usize, usize)> = tree.edges().collect();
        let mut choice: Option<(Vec<(usize, usize)>, usize)> = None;
        // The most constrained over-full node (fewest free edges) gives the smallest trees.
        let free_edges = |v: usize| (0..n).filter(|&u| state[v * n + u] == EdgeState::Free).count();
        if let Some(v) = (0..n)
            .filter(|&v| tree.deg[v] > 2)
            .min_by_key(|&v| (free_edges(v), std::cmp::Reverse(v)))
        {
            let incident: Vec<(usize, usize)> = edges.iter().copied().filter(|&(a, b)| a == v || b == v).collect();
            let ins = (0..n).filter(|&u| state[v * n + u] == EdgeState::In).count();
            choice = Some((incident, ins));
        } else {
            for m in &self.inst.member {
                let crossing: Vec<(usize, usize)> = edges.iter().copied().filter(|&(a, b)| m[a] != m[b]).collect();
                if crossing.len() > 2 {
                    let ins = (0..n)
                        .filter(|&a| m[a])
                        .flat_map(|a| (0..n).filter(|&b| !m[b]).map(move |b| (a, b)))
                        .filter(|&(a, b)| state[a * n + b] == EdgeState::In)
                        .count();
                    choice = Some((crossing, ins));
                    break;
                }
            }
        }
        let Some((cands, ins)) = choice else {
            return Vec::new();
        };
        let mut free: Vec<(usize, usize)> = cands
            .into_iter()
            .filter(|&(a, b)| state[a * n + b] == EdgeState::Free)
            .collect();
        free.sort_by(|&(a, b), &(c, d)| self.w[c * n + d].total_cmp(&self.w[a * n + b]));
        let fix = |base: &[EdgeState], e: (usize, usize), s: EdgeState| {
            let mut st = base.to_vec();
            st[e.0 * n + e.1] = s;
            st[e.1 * n + e.0] = s;
            st
        };
        match (free.first(), free.get(1), ins) {
            (Some(&e1), Some(&e2), 0) => {
                let with_e1 = fix(state, e1, EdgeState::In);
                vec![
                    fix(state, e1, EdgeState::Out),
                    fix(&with_e1, e2, EdgeState::Out),
                    fix(&with_e1, e2, EdgeState::In),
                ]
            }
            (Some(&e1), _, _) => vec![fix(state, e1, EdgeState::Out), fix(state, e1, EdgeState::In)],
            _ => Vec::new(),
        }
    }
}

/// Proves optimality (or improves `incumbent`) by branch-and-bound within `max_nodes`
/// search nodes (and the cap).
///
/// # Performance
/// Each search node costs a few dozen O(n^2) 1-tree evaluations; the root ascent runs up to
/// [`root_ascent_steps`].
pub(crate) fn branch_and_bound(inst: &Instance, incumbent: Option<Vec<usize>>, cap: &Cap, max_nodes: u64) -> ExactRun {
    let n = inst.n;
    let ub = cut_off(inst, incumbent.as_deref());
    let mut bnb = Bnb {
        inst,
        n,
        w: vec![0.0; n * n],
        ub,
        best: incumbent,
        nodes: 0,
        cap,
    };
    let mut stack = vec![Node {
        state: inst.state.clone(),
        pi: vec![0.0; n],
        mu: vec![0.0; inst.sets.len()],
        lb: f64::NEG_INFINITY,
    }];
    let mut root = true;
    let mut root_lb = f64::NEG_INFINITY;
    while let Some(mut node) = stack.pop() {
        if bnb.nodes >= max_nodes || cap.expired() {
            let open = stack
                .iter()
                .map(|s| s.lb)
                .chain([node.lb])
                .fold(f64::INFINITY, f64::min);
            let lower_bound = open.max(root_lb).min(bnb.ub);
            return ExactRun {
                cycle: bnb.best,
                lower_bound,
                proven: false,
                nodes: bnb.nodes,
            };
        }
        if bnb.can_prune(node.lb) {
            continue;
        }
        bnb.nodes += 1;
        let outcome = bnb.ascent(&node.state, &mut node.pi, &mut node.mu, root);
        let was_root = root;
        root = false;
        let (lb, tree) = match outcome {
            Ascent::Open { lb, tree } => (lb, tree),
            Ascent::Pruned => continue,
            Ascent::TimedOut => {
                stack.push(node);
                continue;
            }
        };
        let lb = lb.max(node.lb);
        if was_root {
            root_lb = lb;
        }
        bnb.eliminate(&mut node.state, &tree, lb);
        if propagate(n, &inst.sets, &inst.member, &mut node.state).is_err() {
            continue;
        }
        let children = bnb.branch(&node.state, &tree);
        for state in children.into_iter().rev() {
            let mut st = state;
            if propagate(n, &inst.sets, &inst.member, &mut st).is_ok() {
                stack.push(Node {
                    state: st,
                    pi: node.pi.clone(),
                    mu: node.mu.clone(),
                    lb,
                });
            }
        }
    }
    let lower_bound = if bnb.best.is_some() { bnb.ub } else { f64::INFINITY };
    ExactRun {
        cycle: bnb.best,
        lower_bound,
        proven: true,
        nodes: bnb.nodes,
    }
}

/// Lagrangian (Held-Karp) lower bound of the root alone, for instances too large to search.
pub(crate) fn root_bound(inst: &Instance, incumbent_cost: f64, cap: &Cap) -> f64 {
    let n = inst.n;
    let mut bnb = Bnb {
        inst,
        n,
        w: vec![0.0; n * n],
        ub: incumbent_cost,
        best: None,
        nodes: 0,
        cap,
    };
    if cap.expired() {
        return 0.0;
    }
    let mut pi = vec![0.0; n];
    let mut mu = vec![0.0; inst.sets.len()];
    match bnb.ascent(&inst.state, &mut pi, &mut mu, true) {
        Ascent::Open { lb, .. } => lb.min(incumbent_cost),
        Ascent::Pruned => incumbent_cost,
        Ascent::TimedOut => 0.0,
    }
}

/// The incumbent's cost; without one, the sum of each node's dearest edge, which every tour
/// undercuts: a finite cut-off lets the (then unbounded) Lagrangian prune infeasible subproblems.
pub(crate) fn cut_off(inst: &Instance, incumbent: Option<&[usize]>) -> f64 {
    let n = inst.n;
    incumbent.map_or_else(
        || {
            (0..n)
                .map(|i| (0..n).map(|j| inst.c(i, j)).fold(0.0, f64::max))
                .sum::<f64>()
                + 1.0
        },
        |c| inst.cycle_cost(c),
    )
}

/// What the root's Lagrangian bound, the fast first check before any LP, concluded.
pub(crate) enum Root {
    /// No tour beats `cycle` (the incumbent, or a 1-tree that is a better tour); `None`: no tour at all.
    Proven { cycle: Option<Vec<usize>> },
    /// The bound, and the edge states left after reduced-cost elimination and propagation:
    /// every tour cheaper than the incumbent uses only edges they allow.
    Open { lower_bound: f64, state: Vec<EdgeState> },
    /// The cap passed before a bound was computed.
    TimedOut,
}

/// Held-Karp ascent at the root, then reduced-cost edge elimination against the incumbent.
///
/// # Performance
/// Up to [`root_ascent_steps`] 1-tree evaluations of O(n^2), then one O(n^2) elimination pass.
pub(crate) fn root_reduction(inst: &Instance, incumbent: Option<Vec<usize>>, cap: &Cap) -> Root {
    let n = inst.n;
    let ub = cut_off(inst, incumbent.as_deref());
    let mut bnb = Bnb {
        inst,
        n,
        w: vec![0.0; n * n],
        ub,
        best: incumbent,
        nodes: 0,
        cap,
    };
    let mut pi = vec![0.0; n];
    let mut mu = vec![0.0; inst.sets.len()];
    let (lb, tree) = match bnb.ascent(&inst.state, &mut pi, &mut mu, true) {
        Ascent::Open { lb, tree } => (lb, tree),
        Ascent::Pruned => return Root::Proven { cycle: bnb.best },
        Ascent::TimedOut => return Root::TimedOut,
    };
    let mut state = inst.state.clone();
    bnb.eliminate(&mut state, &tree, lb);
    if propagate(n, &inst.sets, &inst.member, &mut state).is_err() {
        return Root::Proven { cycle: bnb.best };
    }
    Root::Open { lower_bound: lb, state }
}
