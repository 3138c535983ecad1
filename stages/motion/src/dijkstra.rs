//! Shortest paths on the via-point graph (Dijkstra 1959, thesis 3.3.2) and
//! all-pairs times over a part's net, computed once and reused for every pair.

use rayon::prelude::*;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Adjacency list: `adj[u]` holds `(v, weight_s)`.
pub type Adjacency = Vec<Vec<(usize, f64)>>;

#[derive(PartialEq)]
struct Entry(f64, usize);
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then_with(|| other.1.cmp(&self.1))
    }
}

/// Single-source shortest times and predecessors from `source`.
pub fn shortest_from(adj: &Adjacency, source: usize) -> (Vec<f64>, Vec<Option<usize>>) {
    let n = adj.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![None; n];
    let mut heap = BinaryHeap::new();
    dist[source] = 0.0;
    heap.push(Entry(0.0, source));
    while let Some(Entry(d, u)) = heap.pop() {
        if d > dist[u] {
            continue;
        }
        for &(v, w) in &adj[u] {
            let nd = d + w;
            if nd < dist[v] {
                dist[v] = nd;
                prev[v] = Some(u);
                heap.push(Entry(nd, v));
            }
        }
    }
    (dist, prev)
}

/// Node sequence from the source to `target` following `prev`, if reachable.
pub fn path_to(prev: &[Option<usize>], source: usize, target: usize) -> Option<Vec<usize>> {
    let mut path = vec![target];
    let mut cur = target;
    while cur != source {
        cur = prev[cur]?;
        path.push(cur);
    }
    path.reverse();
    Some(path)
}

/// All-pairs shortest times with successor table for path recovery.
#[derive(Debug, Clone)]
pub struct AllPairs {
    /// Number of nodes.
    pub n: usize,
    /// `dist[u * n + v]`, s.
    pub dist: Vec<f64>,
    /// `next[u * n + v]`: the node after `u` on the shortest path to `v`.
    pub next: Vec<u32>,
}

impl AllPairs {
    /// Runs Dijkstra from every node (sparse graphs: O(n m log n)).
    pub fn new(adj: &Adjacency) -> Self {
        let n = adj.len();
        let mut dist = vec![f64::INFINITY; n * n];
        let mut next = vec![u32::MAX; n * n];
        // One source per row, rows in parallel (each row is written by its source alone).
        dist.par_chunks_mut(n.max(1))
            .zip(next.par_chunks_mut(n.max(1)))
            .enumerate()
            .for_each(|(s, (dist_row, next_row))| {
                let (d, prev) = shortest_from(adj, s);
                dist_row.copy_from_slice(&d);
                // The node after s towards v is found by walking prev back from v.
                for v in 0..n {
                    if d[v].is_finite() {
                        let mut cur = v;
                        while let Some(p) = prev[cur] {
                            if p == s {
                                break;
                            }
                            cur = p;
                        }
                        next_row[v] = cur as u32;
                    }
                }
            });
        Self { n, dist, next }
    }

    /// Shortest time from `u` to `v`, s (infinite when disconnected).
    pub fn time_s(&self, u: usize, v: usize) -> f64 {
        self.dist[u * self.n + v]
    }

    /// Node sequence from `u` to `v`, inclusive.
    pub fn path(&self, u: usize, v: usize) -> Option<Vec<usize>> {
        if !self.time_s(u, v).is_finite() {
            return None;
        }
        let mut p = vec![u];
        let mut cur = u;
        while cur != v {
            cur = self.next[cur * self.n + v] as usize;
            p.push(cur);
        }
        Some(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn all_pairs_agrees_with_single_source(edges in proptest::collection::vec((0usize..8, 0usize..8, 0.01f64..5.0), 0..30)) {
            let mut adj: Adjacency = vec![Vec::new(); 8];
            for &(u, v, w) in &edges { if u != v { adj[u].push((v, w)); adj[v].push((u, w)); } }
            let ap = AllPairs::new(&adj);
            for s in 0..8 {
                let (d, prev) = shortest_from(&adj, s);
                for t in 0..8 {
                    prop_assert_eq!(d[t].is_finite(), ap.time_s(s, t).is_finite());
                    if d[t].is_finite() {
                        prop_assert!((d[t] - ap.time_s(s, t)).abs() < 1e-9);
                        let p = ap.path(s, t).unwrap();
                        let sum: f64 = p.windows(2).map(|w| adj[w[0]].iter().filter(|e| e.0 == w[1]).map(|e| e.1).fold(f64::INFINITY, f64::min)).sum();
                        prop_assert!((sum - d[t]).abs() < 1e-9);
                        prop_assert_eq!(path_to(&prev, s, t).map(|p| p.len()).is_some(), true);
                    }
                }
            }
        }
    }
}
