//! Iterated local search for large instances: neighbour lists, Lin-Kernighan
//! style chains of 2-opt flips (Lin & Kernighan 1973, in the flip formulation
//! of Johnson & McGeoch) and Or-opt (segments of 1-3 nodes, both
//! orientations) with don't-look bits,
//! perturbed by a seeded segment-swap (double-bridge) kick, accepting
//! better-or-equal tours (Lourenço, Martin & Stützle, "Iterated local search").
//!
//! Constraints are exact, not soft: the search runs on costs shifted by a
//! constant M > n * max cost per unit of violation (an edge crossing a cluster
//! boundary, a forbidden edge; a used forced edge earns a larger multiple of
//! M). Every feasible tour has the same, minimal violation count and any
//! infeasible one at least M more, so once a feasible tour is held no
//! accepted move can leave the feasible set, and the caller re-checks the
//! final tour anyway. The start is a greedy-edge construction on the same
//! shifted costs.

use std::collections::VecDeque;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::budget::Cap;
use crate::constraints::EdgeState;
use crate::instance::Instance;
use crate::StopRule;

/// Neighbours kept per node, by shifted cost.
const NEIGHBOURS_SHIFTED: usize = 10;
/// Extra neighbours per node by raw cost, so that cluster exits have candidates.
const NEIGHBOURS_RAW: usize = 5;
/// First-level alternatives tried by a Lin-Kernighan move.
const LK_BREADTH: usize = 5;
/// Most flips in one Lin-Kernighan move.
const LK_DEPTH: usize = 25;
/// Longest stretch a kick rearranges.
const KICK_SPAN: usize = 50;

/// Costs with constraint violations priced in, plus neighbour lists.
pub(crate) struct Shifted {
    n: usize,
    d: Vec<f64>,
    neigh: Vec<Vec<u32>>,
    eps: f64,
}

impl Shifted {
    /// Builds the shifted matrix and neighbour lists of `inst`.
    ///
    /// # Performance
    /// O(n^2 (1 + depth of the cluster family) + n^2 log n) time, n^2 f64 memory.
    pub fn new(inst: &Instance) -> Self {
        let n = inst.n;
        let max_c = inst.cost.iter().copied().fold(0.0, f64::max);
        let m = (n as f64) * max_c.max(1.0) * 2.0 + 1.0;
        // A forced edge earns more than any number of boundary crossings costs, so it is always
        // the cheapest edge at its ends; feasible tours still share one violation count.
        let depth = (0..n)
            .map(|v| inst.member.iter().filter(|mem| mem[v]).count())
            .max()
            .unwrap_or(0);
        let forced_bonus = m * (2 * depth + 2) as f64;
        let mut d = inst.cost.clone();
        for a in 0..n {
            for b in 0..n {
                if a == b {
                    continue;
                }
                let mut v = 0.0;
                match inst.state[a * n + b] {
                    EdgeState::In => v -= forced_bonus,
                    EdgeState::Out => v += m,
                    EdgeState::Free => {}
                }
                for mem in &inst.member {
                    if mem[a] != mem[b] {
                        v += m;
                    }
                }
                d[a * n + b] += v;
            }
        }
        let mut neigh = Vec::with_capacity(n);
        for a in 0..n {
            let mut by_shift: Vec<u32> = (0..n as u32).filter(|&b| b as usize != a).collect();
            by_shift.sort_by(|&x, &y| d[a * n + x as usize].total_cmp(&d[a * n + y as usize]).then(x.cmp(&y)));
            let mut list: Vec<u32> = by_shift.iter().copied().take(NEIGHBOURS_SHIFTED).collect();
            let mut by_raw: Vec<u32> = by_shift
                .iter()
                .copied()
                .filter(|&b| inst.state[a * n + b as usize] != EdgeState::Out)
                .collect();
            by_raw.sort_by(|&x, &y| inst.c(a, x as usize).total_cmp(&inst.c(a, y as usize)).then(x.cmp(&y)));
            for b in by_raw.into_iter().take(NEIGHBOURS_RAW) {
                if !list.contains(&b) {
                    list.push(b);
                }
            }
            neigh.push(list);
        }
        let eps = 1e-9 * (max_c.max(1.0)) * (n as f64).max(1.0);
        Self { n, d, neigh, eps }
    }

    /// Shifted cost of the edge a-b.
    #[inline]
    pub fn cost(&self, a: usize, b: usize) -> f64 {
        self.d[a * self.n + b]
    }

    fn cycle_cost(&self, t: &[u32]) -> f64 {
        let n = t.len();
        (0..n).map(|p| self.cost(t[p] as usize, t[(p + 1) % n] as usize)).sum()
    }
}

/// Array tour with node positions.
#[derive(Clone)]
struct Tour {
    t: Vec<u32>,
    pos: Vec<u32>,
}

impl Tour {
    fn from_order(order: &[usize]) -> Self {
        let t: Vec<u32> = order.iter().map(|&v| v as u32).collect();
        let mut pos = vec![0u32; t.len()];
        for (p, &v) in t.iter().enumerate() {
            pos[v as usize] = p as u32;
        }
        Self { t, pos }
    }

    #[inline]
    fn next(&self, v: usize) -> usize {
        let p = self.pos[v] as usize + 1;
        self.t[if p == self.t.len() { 0 } else { p }] as usize
    }

    #[inline]
    fn prev(&self, v: usize) -> usize {
        let p = self.pos[v] as usize;
        self.t[if p == 0 { self.t.len() - 1 } else { p - 1 }] as usize
    }

    /// Reverses the stretch of positions i..=j (forward, circular), or its complement when shorter.
    fn reverse(&mut self, i: usize, j: usize) {
        let n = self.t.len();
        let len = (j + n - i) % n + 1;
        let (mut a, mut b, len) = if 2 * len > n {
            ((j + 1) % n, (i + n - 1) % n, n - len)
        } else {
            (i, j, len)
        };
        for _ in 0..len / 2 {
            self.t.swap(a, b);
            self.pos[self.t[a] as usize] = a as u32;
            self.pos[self.t[b] as usize] = b as u32;
            a = if a + 1 == n { 0 } else { a + 1 };
            b = if b == 0 { n - 1 } else { b - 1 };
        }
    }

    /// Replaces edges {a,b}, {c,d} by {a,c}, {b,d}; b, d both successors or both predecessors of a, c.
    fn two_opt_move(&mut self, a: usize, b: usize, c: usize, d: usize) {
        if self.next(a) == b {
            self.reverse(self.pos[b] as usize, self.pos[c] as usize);
        } else {
            self.reverse(self.pos[a] as usize, self.pos[d] as usize);
        }
    }
}

/// Local search state: shifted costs, tour, don't-look-bit queue.
struct Search<'a> {
    s: &'a Shifted,
    tour: Tour,
    queue: VecDeque<u32>,
    queued: Vec<bool>,
    /// Shifted-cost gain of the moves applied since the last reset.
    gained: f64,
}

impl Search<'_> {
    fn push(&mut self, v: usize) {
        if !self.queued[v] {
            self.queued[v] = true;
            self.queue.push_back(v as u32);
        }
    }

    fn run(&mut self) {
        while let Some(v) = self.queue.pop_front() {
            let v = v as usize;
            self.queued[v] = false;
            while self.improve_lk(v) || self.improve_or_opt(v) {}
        }
    }

    /// Lin-Kernighan-style move from `t1`: a chain of 2-opt flips, each keeping a Hamiltonian
    /// cycle, guided by the positive-gain criterion with one-step lookahead; breadth
    /// [`LK_BREADTH`] at the first level, greedy below, and the chain is cut back to its best
    /// prefix. Depth 1 is plain 2-opt.
    fn improve_lk(&mut self, t1: usize) -> bool {
        let s = self.s;
        for forward in [true, false] {
            let t2 = if forward {
                self.tour.next(t1)
            } else {
                self.tour.prev(t1)
            };
            let g0 = s.cost(t1, t2);
            let mut first: Vec<(f64, usize, usize)> = Vec::with_capacity(s.neigh[t2].len());
            self.candidates(t1, t2, g0, &[], &mut first);
            first.sort_by(|a, b| b.0.total_cmp(&a.0));
            for &(_, t3, t4) in first.iter().take(LK_BREADTH) {
                let mut log: Vec<[usize; 4]> = Vec::new();
                let mut added: Vec<(usize, usize)> = Vec::new();
                let (mut t2c, mut t3c, mut t4c, mut g) = (t2, t3, t4, g0);
                let (mut best_gain, mut best_len) = (s.eps, 0);
                let mut next: Vec<(f64, usize, usize)> = Vec::new();
                loop {
                    g += s.cost(t3c, t4c) - s.cost(t2c, t3c);
                    self.tour.two_opt_move(t2c, t1, t3c, t4c);
                    log.push([t2c, t1, t3c, t4c]);
                    added.push((t2c, t3c));
                    let close = g - s.cost(t4c, t1);
                    if close > best_gain {
                        best_gain = close;
                        best_len = log.len();
                    }
                    if log.len() >= LK_DEPTH {
                        break;
                    }
                    t2c = t4c;
                    next.clear();
                    self.candidates(t1, t2c, g, &added, &mut next);
                    let Some(&(_, a, b)) = next.iter().max_by(|x, y| x.0.total_cmp(&y.0)) else {
                        break;
                    };
                    t3c = a;
                    t4c = b;
                }
                while log.len() > best_len {
                    let [a, b, c, d] = log.pop().expect("non-empty log");
                    self.tour.two_opt_move(a, c, b, d);
                }
                if best_len > 0 {
                    self.gained += best_gain;
                    for v in log.iter().flatten() {
                        self.push(*v);
                    }
                    return true;
                }
            }
        }
        false
    }

    /// Next flips from the chain end `t2` (tour edge t1-t2 to be removed, cumulative gain `g`).
    fn candidates(&self, t1: usize, t2: usize, g: f64, added: &[(usize, usize)], out: &mut Vec<(f64, usize, usize)>) {
        let s = self.s;
        let t1_after_t2 = self.tour.next(t2) == t1;
        let (n2, p2) = (self.tour.next(t2), self.tour.prev(t2));
        for &t3 in &s.neigh[t2] {
            let t3 = t3 as usize;
            if t3 == t1 || t3 == n2 || t3 == p2 {
                continue;
            }
            let g1 = g - s.cost(t2, t3);
            if g1 <= s.eps {
                continue;
            }
            let t4 = if t1_after_t2 {
                self.tour.next(t3)
            } else {
                self.tour.prev(t3)
            };
            if t4 == t1 || added.iter().any(|&(a, b)| (a, b) == (t3, t4) || (a, b) == (t4, t3)) {
                continue;
            }
            out.push((g1 + s.cost(t3, t4), t3, t4));
        }
    }

    fn improve_or_opt(&mut self, v: usize) -> bool {
        let n = self.tour.t.len();
        let s = self.s;
        for k in 1..=3usize.min(n.saturating_sub(5)) {
            for v_is_first in [true, false] {
                if k == 1 && !v_is_first {
                    continue;
                }
                let (s1, s2) = if v_is_first {
                    let mut e = v;
                    for _ in 1..k {
                        e = self.tour.next(e);
                    }
                    (v, e)
                } else {
                    let mut b = v;
                    for _ in 1..k {
                        b = self.tour.prev(b);
                    }
                    (b, v)
                };
                let p = self.tour.prev(s1);
                let nx = self.tour.next(s2);
                let removal = s.cost(p, s1) + s.cost(s2, nx) - s.cost(p, nx);
                if removal <= s.eps {
                    continue;
                }
                let (ps1, pp) = (self.tour.pos[s1] as usize, self.tour.prev(p));
                let in_segment = |x: usize| (self.tour.pos[x] as usize + n - ps1) % n < k;
                for (end, other) in [(s1, s2), (s2, s1)] {
                    for &c in &s.neigh[end] {
                        let c = c as usize;
                        if in_segment(c) {
                            continue;
                        }
                        for x in [c, self.tour.prev(c)] {
                            let y = self.tour.next(x);
                            if x == p || x == nx || x == pp || in_segment(x) || in_segment(y) {
                                continue;
                            }
                            let (xa, ya) = if x == c { (end, other) } else { (other, end) };
                            let gain = removal + s.cost(x, y) - s.cost(x, xa) - s.cost(ya, y);
                            if gain > s.eps {
                                let reversed = xa == s2;
                                self.apply_or_opt(s1, s2, p, nx, x, y, reversed);
                                self.gained += gain;
                                for w in [s1, s2, p, nx, x, y] {
                                    self.push(w);
                                }
                                return true;
                            }
                        }
                    }
                }
            }
        }
        false
    }

    /// Moves segment s1..s2 (forward) between x and y = next(x), reversed when x-s2 becomes an edge.
    #[allow(clippy::too_many_arguments)]
    fn apply_or_opt(&mut self, s1: usize, s2: usize, p: usize, nx: usize, x: usize, y: usize, reversed: bool) {
        self.tour.two_opt_move(p, s1, x, y);
        self.tour.two_opt_move(p, x, nx, s2);
        if !reversed {
            self.tour.two_opt_move(x, s2, s1, y);
        }
    }
}

/// Result of a heuristic run on the internal instance.
pub(crate) struct HeuristicRun {
    /// Best internal cycle found.
    pub cycle: Vec<usize>,
    /// Kicks performed.
    pub iterations: u64,
    /// Which limit ended the run.
    pub stop: StopRule,
    /// When `cycle` was found.
    pub best_at: Instant,
}

/// When a local search stops: the first of a number of kicks, a number of kicks in a row
/// without a better tour, and the solve's wall-clock cap.
pub(crate) struct Limits<'a> {
    /// Most kicks.
    pub max_iterations: u64,
    /// Most kicks in a row without a better tour.
    pub stall: u64,
    /// The solve's outer cap.
    pub cap: &'a Cap,
}

impl Limits<'_> {
    /// The rule that ends a run after `iterations` kicks, `since` of them without improvement.
    pub fn reached(&self, iterations: u64, since: u64) -> Option<StopRule> {
        if iterations >= self.max_iterations {
            Some(StopRule::IterationLimit)
        } else if since >= self.stall {
            Some(StopRule::Stalled)
        } else if self.cap.expired() {
            Some(StopRule::TimeLimit)
        } else {
            None
        }
    }
}

/// Greedy-edge start on the shifted costs: candidate edges in increasing shifted cost (so
/// forced edges first, then edges inside the innermost clusters, then edges crossing one
/// boundary, ...) join path fragments; the fragments are then chained nearest-end first.
/// This respects cluster structure far better than a nearest-neighbour walk.
fn greedy_edges(s: &Shifted) -> Vec<usize> {
    greedy_from(s, &[])
}

/// The greedy edge tour that takes the `preferred` edges first, in their order, then the
/// neighbour-list edges by cost, and joins the fragments left by nearest free ends.
pub(crate) fn greedy_from(s: &Shifted, preferred: &[(usize, usize)]) -> Vec<usize> {
    let n = s.n;
    let mut edges: Vec<(u32, u32)> = Vec::with_capacity(n * s.neigh.first().map_or(0, |l| l.len()));
    for (a, list) in s.neigh.iter().enumerate() {
        for &b in list {
            if (a as u32) < b {
                edges.push((a as u32, b));
            } else if !s.neigh[b as usize].contains(&(a as u32)) {
                edges.push((b, a as u32));
            }
        }
    }
    edges.sort_by(|&(a, b), &(c, d)| {
        s.cost(a as usize, b as usize)
            .total_cmp(&s.cost(c as usize, d as usize))
            .then((a, b).cmp(&(c, d)))
    });
    let edges = preferred.iter().map(|&(a, b)| (a as u32, b as u32)).chain(edges);
    let mut adj = vec![[u32::MAX; 2]; n];
    let mut deg = vec![0usize; n];
    let mut root: Vec<usize> = (0..n).collect();
    fn find(root: &mut [usize], mut v: usize) -> usize {
        while root[v] != v {
            root[v] = root[root[v]];
            v = root[v];
        }
        v
    }
    for (a, b) in edges {
        let (a, b) = (a as usize, b as usize);
        if deg[a] == 2 || deg[b] == 2 {
            continue;
        }
        let (ra, rb) = (find(&mut root, a), find(&mut root, b));
        if ra == rb {
            continue;
        }
        root[ra] = rb;
        adj[a][deg[a]] = b as u32;
        adj[b][deg[b]] = a as u32;
        deg[a] += 1;
        deg[b] += 1;
    }
    let mut used = vec![false; n];
    let walk = |start: usize, used: &mut Vec<bool>, order: &mut Vec<usize>| -> usize {
        let (mut prev, mut cur) = (usize::MAX, start);
        loop {
            used[cur] = true;
            order.push(cur);
            let next = adj[cur][..deg[cur]]
                .iter()
                .map(|&v| v as usize)
                .find(|&v| v != prev && !used[v]);
            match next {
                Some(v) => {
                    prev = cur;
                    cur = v;
                }
                None => return cur,
            }
        }
    };
    let mut order = Vec::with_capacity(n);
    let first = (0..n).find(|&v| deg[v] < 2).unwrap_or(0);
    let mut tail = walk(first, &mut used, &mut order);
    while order.len() < n {
        let next = (0..n)
            .filter(|&v| !used[v] && deg[v] < 2)
            .min_by(|&a, &b| s.cost(tail, a).total_cmp(&s.cost(tail, b)))
            .or_else(|| (0..n).find(|&v| !used[v]))
            .unwrap_or(0);
        tail = walk(next, &mut used, &mut order);
    }
    order
}

/// Runs the iterated local search until one of `limits` is reached.
///
/// Deterministic for a given seed and number of kicks.
pub(crate) fn iterated_local_search(
    shifted: &Shifted,
    start: Option<&[usize]>,
    seed: u64,
    limits: &Limits,
) -> HeuristicRun {
    let n = shifted.n;
    let order = start.map(|s| s.to_vec()).unwrap_or_else(|| greedy_edges(shifted));
    if n < 8 {
        return HeuristicRun {
            cycle: order,
            iterations: 0,
            stop: StopRule::IterationLimit,
            best_at: Instant::now(),
        };
    }
    let mut search = Search {
        s: shifted,
        tour: Tour::from_order(&order),
        queue: VecDeque::new(),
        queued: vec![false; n],
        gained: 0.0,
    };
    for v in 0..n {
        search.push(v);
    }
    search.run();
    let mut cur = shifted.cycle_cost(&search.tour.t);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut saved = search.tour.clone();
    let mut iterations = 0;
    let mut since = 0;
    let mut best_at = Instant::now();
    let stop = loop {
        if let Some(rule) = limits.reached(iterations, since) {
            break rule;
        }
        iterations += 1;
        since += 1;
        saved.t.copy_from_slice(&search.tour.t);
        saved.pos.copy_from_slice(&search.tour.pos);
        search.gained = 0.0;
        let delta = kick(&mut search, &mut rng);
        search.run();
        // Tracked incrementally: a full recomputation is n cache misses on large matrices.
        let cost = cur + delta - search.gained;
        if cost <= cur + shifted.eps * 1e-3 {
            if cost < cur - shifted.eps {
                since = 0;
                best_at = Instant::now();
            }
            cur = cost;
        } else {
            search.tour.t.copy_from_slice(&saved.t);
            search.tour.pos.copy_from_slice(&saved.pos);
        }
        if iterations % 1024 == 0 {
            cur = shifted.cycle_cost(&search.tour.t);
        }
    };
    HeuristicRun {
        cycle: search.tour.t.iter().map(|&v| v as usize).collect(),
        iterations,
        stop,
        best_at,
    }
}

/// Segment swap X Y -> Y X of two adjacent stretches after a random position; returns the cost change.
fn kick(search: &mut Search, rng: &mut ChaCha8Rng) -> f64 {
    let n = search.tour.t.len();
    let span = KICK_SPAN.min(n - 2);
    let p0 = rng.random_range(0..n);
    let o1 = rng.random_range(1..span);
    let o2 = rng.random_range(o1 + 1..=span);
    let window: Vec<u32> = (1..=o2).map(|k| search.tour.t[(p0 + k) % n]).collect();
    let ends = [
        search.tour.t[p0] as usize,
        window[0] as usize,
        window[o1 - 1] as usize,
        window[o1] as usize,
        window[o2 - 1] as usize,
        search.tour.t[(p0 + o2 + 1) % n] as usize,
    ];
    for (k, &v) in window[o1..].iter().chain(window[..o1].iter()).enumerate() {
        let p = (p0 + 1 + k) % n;
        search.tour.t[p] = v;
        search.tour.pos[v as usize] = p as u32;
    }
    for v in ends {
        search.push(v);
    }
    let [a, x0, x1, y0, y1, z0] = ends;
    let c = |p: usize, q: usize| search.s.cost(p, q);
    c(a, y0) + c(y1, x0) + c(x1, z0) - c(a, x0) - c(x1, y0) - c(y1, z0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed_cases::random_euclidean;
    use crate::Problem;

    /// The preferred edges, when they form paths, are all in the greedy tour.
    #[test]
    fn greedy_from_keeps_the_preferred_paths() {
        let inst = Instance::build(&Problem::new(random_euclidean(30, 7, false))).expect("valid");
        let shifted = Shifted::new(&inst);
        let preferred = [(0, 17), (17, 4), (9, 22), (3, 28)];
        let tour = greedy_from(&shifted, &preferred);
        let mut sorted = tour.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..30).collect::<Vec<_>>());
        let adjacent = |a: usize, b: usize| {
            (0..30).any(|k| {
                let (p, q) = (tour[k], tour[(k + 1) % 30]);
                (p, q) == (a, b) || (q, p) == (a, b)
            })
        };
        assert!(preferred.iter().all(|&(a, b)| adjacent(a, b)));
    }
}
