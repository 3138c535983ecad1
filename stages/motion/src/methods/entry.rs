//! Entry times of a configuration over the roadmap (first hops plus all-pairs times), with bans.

use super::objective::RoadmapObjective;
use crate::scene::Config;
use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::Arc;

/// A multiply-rotate hash of machine words (FxHash's): the search's maps
/// are keyed by joint bits and node indices, never by untrusted input, and
/// SipHash cost more than the lookups it guarded. Lookups only: no result
/// depends on iteration order.
#[derive(Default, Clone, Copy)]
pub(super) struct WordHasher(u64);

impl Hasher for WordHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut word = [0u8; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(word));
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64);
    }
}

/// A map with [`WordHasher`].
pub(super) type WordMap<K, V> = HashMap<K, V, BuildHasherDefault<WordHasher>>;
/// A set with [`WordHasher`].
pub(super) type WordSet<K> = HashSet<K, BuildHasherDefault<WordHasher>>;

/// The exact bits of a joint vector, as a map key.
pub(super) fn bits(q: &[f64]) -> Vec<u64> {
    q.iter().map(|v| v.to_bits()).collect()
}

/// The exact bits of joint vectors `parts`, one after the other, written into
/// `key`: a reused buffer, so that a map lookup allocates nothing.
pub(super) fn bits_into(key: &mut Vec<u64>, parts: &[&[f64]]) {
    key.clear();
    for p in parts {
        key.extend(p.iter().map(|v| v.to_bits()));
    }
}

/// Entry times of one configuration: `e[j] = min_i T(c, node_i) + D(i, j)`.
pub(super) struct Entry {
    pub(super) e: Vec<f64>,
    pub(super) first_hop: Vec<f64>,
}

impl Entry {
    /// Entry times from first-hop times (infinite = no branch to that node).
    pub(super) fn new(first_hop: Vec<f64>, dist: &[f64]) -> Self {
        let n = first_hop.len();
        let mut e = vec![f64::INFINITY; n];
        for (i, &t) in first_hop.iter().enumerate() {
            if !t.is_finite() {
                continue;
            }
            // A plain min (the argmin is found on demand), so the loop vectorises.
            for (ej, &dij) in e.iter_mut().zip(&dist[i * n..(i + 1) * n]) {
                let d = t + dij;
                *ej = if d < *ej { d } else { *ej };
            }
        }
        Self { e, first_hop }
    }

    /// Best time over the roadmap from this entry to another's configuration:
    /// `min_j e[j] + other.e[j]` (a min in any order is exact, so four lanes
    /// run side by side).
    pub(super) fn net_time(&self, other: &Entry) -> f64 {
        let (a, b) = (self.e.chunks_exact(4), other.e.chunks_exact(4));
        let (ra, rb) = (a.remainder(), b.remainder());
        let mut m = [f64::INFINITY; 4];
        for (a, b) in a.zip(b) {
            for k in 0..4 {
                let t = a[k] + b[k];
                m[k] = if t < m[k] { t } else { m[k] };
            }
        }
        let mut best = m[0].min(m[1]).min(m[2].min(m[3]));
        for (a, b) in ra.iter().zip(rb) {
            best = best.min(a + b);
        }
        best
    }

    /// The first node where the optimum `t` of [`Entry::net_time`] is attained.
    pub(super) fn meeting_node(&self, other: &Entry, t: f64) -> usize {
        (0..self.e.len())
            .find(|&j| self.e[j] + other.e[j] == t)
            .unwrap_or(usize::MAX)
    }

    /// The entry node of the optimum to node `j`: the first node attaining it.
    pub(super) fn via(&self, dist: &[f64], j: usize) -> usize {
        let n = self.e.len();
        (0..n)
            .find(|&i| self.first_hop[i].is_finite() && self.first_hop[i] + dist[i * n + j] == self.e[j])
            .unwrap_or(usize::MAX)
    }

    /// The entry times with the branch to `node` removed: only the nodes
    /// whose optimum it attained are recomputed.
    pub(super) fn without(&self, node: usize, dist: &[f64]) -> Self {
        let n = self.e.len();
        let mut first_hop = self.first_hop.clone();
        let t_node = first_hop[node];
        first_hop[node] = f64::INFINITY;
        let mut e = self.e.clone();
        if t_node.is_finite() {
            for (j, ej) in e.iter_mut().enumerate() {
                if t_node + dist[node * n + j] != *ej {
                    continue;
                }
                *ej = f64::INFINITY;
                for (i, &t) in first_hop.iter().enumerate() {
                    let d = t + dist[i * n + j];
                    if t.is_finite() && d < *ej {
                        *ej = d;
                    }
                }
            }
        }
        Self { e, first_hop }
    }
}

/// Entry times of a combination's configurations, each looked up once.
pub(super) struct LazyEntries<'c> {
    configs: &'c [Config],
    entries: Vec<Option<Arc<Entry>>>,
}

impl<'c> LazyEntries<'c> {
    pub(super) fn new(configs: &'c [Config]) -> Self {
        Self {
            configs,
            entries: vec![None; configs.len()],
        }
    }

    pub(super) fn get(&mut self, obj: &mut RoadmapObjective, i: usize) -> Arc<Entry> {
        self.entries[i]
            .get_or_insert_with(|| obj.entry(&self.configs[i].q))
            .clone()
    }
}
