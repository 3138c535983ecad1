//! Blossom separation by minimum odd cuts (Padberg & Rao 1982).
//!
//! A tour crosses every node set H an even number of times, so it cannot use
//! exactly the edges F of delta(H) when |F| is odd:
//! x(delta(H) \ F) + sum over F of (1 - x_e) >= 1 (a blossom, or 2-matching
//! inequality, valid whether or not the edges of F share ends). With the edge
//! weights min(x_e, 1 - x_e) and F the edges above 1/2, the left side is the
//! weight of delta(H), and |F| is odd exactly when H holds an odd number of
//! the nodes with an odd count of such edges (the terminals). The lightest of
//! these T-odd cuts lies among the cuts of a Gomory-Hu tree, which Gusfield's
//! algorithm (1990) builds from n - 1 maximum flows; every one of its cuts
//! below 1 is a violated blossom. (This is exact for F fixed to the edges
//! above 1/2; Letchford, Reinelt & Theis 2008 also search the other choices.)

use std::collections::VecDeque;

use crate::cut::{Cut, CUT_EPS, INT_EPS};

/// Violated blossoms of the LP point `x` over the columns `edges` of an `n`-node LP, in
/// the form x(E(H)) + x(F) <= |H| + (|F| - 1) / 2 on the smaller side H (equivalent under
/// the degree equations, and sparser).
///
/// # Performance
/// n - 1 maximum flows (Edmonds-Karp) on the support graph: O(n |support|) per augmenting
/// path, a few paths per flow since the weights are at most 1/2 per edge.
pub(crate) fn odd_cut_blossoms(n: usize, edges: &[(usize, usize)], x: &[f64]) -> Vec<Cut> {
    let support: Vec<usize> = (0..edges.len()).filter(|&e| x[e] > INT_EPS).collect();
    let weight: Vec<f64> = support.iter().map(|&e| x[e].min(1.0 - x[e]).max(0.0)).collect();
    let mut odd_count = vec![0usize; n];
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (k, &e) in support.iter().enumerate() {
        let (a, b) = edges[e];
        adj[a].push(k);
        adj[b].push(k);
        if x[e] > 0.5 {
            odd_count[a] += 1;
            odd_count[b] += 1;
        }
    }
    let terminal: Vec<bool> = odd_count.iter().map(|c| c % 2 == 1).collect();
    if !terminal.iter().any(|&t| t) {
        return Vec::new();
    }
    let graph = Graph {
        ends: support.iter().map(|&e| edges[e]).collect(),
        weight,
        adj,
    };
    let mut parent = vec![0usize; n];
    let mut seen: Vec<Vec<bool>> = Vec::new();
    let mut cuts = Vec::new();
    for s in 1..n {
        let t = parent[s];
        let (value, side) = graph.min_cut(s, t);
        for j in (s + 1)..n {
            if side[j] && parent[j] == t {
                parent[j] = s;
            }
        }
        let odd = (0..n).filter(|&v| side[v] && terminal[v]).count() % 2 == 1;
        if !odd || value >= 1.0 - CUT_EPS {
            continue;
        }
        let size = side.iter().filter(|&&b| b).count();
        let handle: Vec<bool> = if 2 * size <= n {
            side
        } else {
            side.iter().map(|b| !b).collect()
        };
        if seen.contains(&handle) {
            continue;
        }
        if let Some(cut) = blossom(edges, x, &handle) {
            cuts.push(cut);
        }
        seen.push(handle);
    }
    cuts
}

/// The blossom of handle H with teeth the edges of delta(H) above 1/2, when violated and
/// not implied by a subtour cut (at least three teeth).
fn blossom(edges: &[(usize, usize)], x: &[f64], handle: &[bool]) -> Option<Cut> {
    let size = handle.iter().filter(|&&b| b).count();
    if size < 2 || size + 2 > handle.len() {
        return None;
    }
    let teeth: Vec<usize> = (0..edges.len())
        .filter(|&e| handle[edges[e].0] != handle[edges[e].1] && x[e] > 0.5)
        .collect();
    if teeth.len() < 3 || teeth.len().is_multiple_of(2) {
        return None;
    }
    let mut terms: Vec<(usize, f64)> = (0..edges.len())
        .filter(|&e| handle[edges[e].0] && handle[edges[e].1])
        .map(|e| (e, 1.0))
        .collect();
    terms.extend(teeth.iter().map(|&e| (e, 1.0)));
    let cut = Cut {
        terms,
        ge: false,
        rhs: size as f64 + ((teeth.len() - 1) / 2) as f64,
    };
    (cut.violation(x) > CUT_EPS).then_some(cut)
}

/// An undirected capacitated graph: edge k joins `ends[k]` with capacity `weight[k]`.
struct Graph {
    ends: Vec<(usize, usize)>,
    weight: Vec<f64>,
    adj: Vec<Vec<usize>>,
}

impl Graph {
    /// Maximum s-t flow value and the source side of a minimum cut (Edmonds-Karp).
    fn min_cut(&self, s: usize, t: usize) -> (f64, Vec<bool>) {
        let n = self.adj.len();
        // Flow along each edge from its first end to its second (negative: the other way).
        let mut flow = vec![0.0; self.ends.len()];
        let residual = |flow: &[f64], k: usize, from: usize| {
            if self.ends[k].0 == from {
                self.weight[k] - flow[k]
            } else {
                self.weight[k] + flow[k]
            }
        };
        let mut value = 0.0;
        loop {
            let mut via = vec![usize::MAX; n];
            let mut reached = vec![false; n];
            reached[s] = true;
            let mut queue = VecDeque::from([s]);
            while let Some(v) = queue.pop_front() {
                if v == t {
                    break;
                }
                for &k in &self.adj[v] {
                    let (a, b) = self.ends[k];
                    let u = if a == v { b } else { a };
                    if !reached[u] && residual(&flow, k, v) > 1e-9 {
                        reached[u] = true;
                        via[u] = k;
                        queue.push_back(u);
                    }
                }
            }
            if !reached[t] {
                return (value, reached);
            }
            let mut push = f64::INFINITY;
            let mut v = t;
            while v != s {
                let k = via[v];
                let from = if self.ends[k].0 == v {
                    self.ends[k].1
                } else {
                    self.ends[k].0
                };
                push = push.min(residual(&flow, k, from));
                v = from;
            }
            let mut v = t;
            while v != s {
                let k = via[v];
                let from = if self.ends[k].0 == v {
                    self.ends[k].1
                } else {
                    self.ends[k].0
                };
                if self.ends[k].0 == from {
                    flow[k] += push;
                } else {
                    flow[k] -= push;
                }
                v = from;
            }
            value += push;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles joined by three edges at 1 (the fractional point of Petersen-like
    /// 2-matchings): every subtour cut holds, the blossom on either triangle is violated by 1/2.
    #[test]
    fn finds_the_blossom_of_two_half_triangles() {
        let edges = vec![(0, 1), (1, 2), (0, 2), (3, 4), (4, 5), (3, 5), (0, 3), (1, 4), (2, 5)];
        let x = vec![0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1.0, 1.0, 1.0];
        let cuts = odd_cut_blossoms(6, &edges, &x);
        assert!(!cuts.is_empty());
        for c in &cuts {
            assert!((c.violation(&x) - 0.5).abs() < 1e-9);
            assert_eq!(c.rhs, 4.0);
            assert_eq!(c.terms.len(), 6);
        }
        // The tour 0-1-2-5-4-3-0 satisfies every blossom found.
        let tour = [1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 1.0];
        assert!(cuts.iter().all(|c| c.violation(&tour) <= 0.0));
    }

    #[test]
    fn an_integral_point_has_no_blossom() {
        let edges = vec![(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)];
        let x = vec![1.0, 1.0, 1.0, 1.0, 0.0];
        assert!(odd_cut_blossoms(4, &edges, &x).is_empty());
    }
}
