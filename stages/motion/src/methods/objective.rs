//! The roadmap objective (graph or PRM): its state, net times, routes and their eq. 11 timing.

use super::entry::{bits_into, Entry, WordMap, WordSet};
use super::Verdicts;
use crate::law::{law_profile, move_time_s, point_to_point, stop_and_go_profile, Trajectory};
use crate::roadmap::Roadmap;
use crate::scene::{Exemption, Scene};
use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;
use std::sync::Arc;

/// A time ordered by `total_cmp` (heap key).
#[derive(PartialEq)]
struct Ord64(f64);
impl Eq for Ord64 {}
impl PartialOrd for Ord64 {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Ord64 {
    fn cmp(&self, o: &Self) -> Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// Graph or PRM method over a prebuilt roadmap.
pub struct RoadmapObjective<'s, 'a> {
    pub(super) scene: &'s Scene<'a>,
    pub(super) map: &'s Roadmap,
    pub(super) a: usize,
    pub(super) b: usize,
    pub(super) exempt: Exemption,
    /// Entry times by the roadmap's joints of a configuration.
    pub(super) entries: WordMap<Vec<u64>, Arc<Entry>>,
    /// Entry times of the configurations (all joints) that have banned entry branches.
    pub(super) banned_entries: WordMap<Vec<u64>, Arc<Entry>>,
    /// Whether the direct move is free, by the bits of its two ends (start, then end).
    pub(super) direct_free: WordMap<Vec<u64>, bool>,
    /// The lookup key of the maps above, reused so that a hit allocates nothing.
    key: Vec<u64>,
    pub(super) max_recompute: usize,
    pub(super) failed_checks: usize,
    pub(super) max_failed_checks: usize,
    pub(super) departures: bool,
    /// Whether accepted moves are certified (else the caller certifies the final motion).
    pub(super) certify: bool,
    /// The pair's verdicts so far (kept across its searches).
    pub(super) verdicts: Verdicts,
    /// Where the pair's last route was hit on its entry or exit branch:
    /// whether the exit, and the fraction of that branch's time from its task's end.
    pub(super) route_hit: Option<(bool, f64)>,
}

#[derive(PartialEq)]
pub(super) struct Item(pub(super) f64, pub(super) bool, pub(super) usize);
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        o.0.total_cmp(&self.0)
            .then_with(|| self.1.cmp(&o.1))
            .then_with(|| o.2.cmp(&self.2))
    }
}

impl<'s, 'a> RoadmapObjective<'s, 'a> {
    /// Objective for the move from task `a` to task `b` over `map`; with
    /// `departures`, routes may also start and end at the tasks' departures
    /// ([`Scene::task_departures`]).
    pub fn new(
        scene: &'s Scene<'a>,
        map: &'s Roadmap,
        a: usize,
        b: usize,
        max_recompute: usize,
        max_failed_checks: usize,
        departures: bool,
    ) -> Self {
        Self {
            scene,
            map,
            a,
            b,
            exempt: scene.exemption(a, b),
            entries: WordMap::default(),
            banned_entries: WordMap::default(),
            direct_free: WordMap::default(),
            key: Vec::new(),
            max_recompute,
            failed_checks: 0,
            max_failed_checks,
            departures,
            certify: true,
            verdicts: Verdicts::default(),
            route_hit: None,
        }
    }

    /// The same objective judging moves by the sampled check only (see the module doc of [`crate::methods`]).
    pub fn deferred(mut self) -> Self {
        self.certify = false;
        self
    }

    /// The same objective starting from the verdicts of an earlier search of the pair.
    pub fn with_verdicts(mut self, verdicts: Verdicts) -> Self {
        self.verdicts = verdicts;
        self
    }

    /// The verdicts gathered (for the pair's next search).
    pub fn into_verdicts(self) -> Verdicts {
        self.verdicts
    }

    pub(super) fn entry(&mut self, q: &[f64]) -> Arc<Entry> {
        if !self.banned_entries.is_empty() {
            bits_into(&mut self.key, &[q]);
            if let Some(e) = self.banned_entries.get(self.key.as_slice()) {
                return e.clone();
            }
        }
        let k = self.map.k;
        bits_into(&mut self.key, &[&q[..k]]);
        if let Some(e) = self.entries.get(self.key.as_slice()) {
            return e.clone();
        }
        let key = self.key.clone();
        let law = self.scene.params.law;
        let first_hop: Vec<f64> = self
            .map
            .nodes
            .iter()
            .map(|node| move_time_s(law, &self.scene.limits, &q[..k], node, 0..k))
            .collect();
        let entry = Arc::new(Entry::new(first_hop, &self.map.apsp.dist));
        self.entries.insert(key, entry.clone());
        entry
    }

    /// Best roadmap time between two configurations and its meeting node.
    pub(super) fn net_time(&mut self, x: &[f64], y: &[f64]) -> (f64, usize) {
        let ea = self.entry(x);
        let eb = self.entry(y);
        let t = ea.net_time(&eb);
        (t, ea.meeting_node(&eb, t))
    }

    /// Whether the direct move between two configurations is certified free (cached).
    pub(super) fn direct_is_free(&mut self, x: &[f64], y: &[f64]) -> bool {
        self.cached_direct(x, y, |o, traj| {
            !o.verdicts.is_blocked(o.scene, traj, &o.exempt, o.certify)
        })
    }

    /// [`RoadmapObjective::direct_is_free`] of a backing-off or approach
    /// move whose sampled check under its task's own exemption is known to
    /// be free (`sampled_free`): then it passes under the pair's too
    /// ([`Scene::implies_sampled_free`]) and is only certified.
    pub(super) fn leg_is_free(&mut self, x: &[f64], y: &[f64], sampled_free: bool) -> bool {
        if !(sampled_free && self.scene.implies_sampled_free()) {
            return self.direct_is_free(x, y);
        }
        self.cached_direct(x, y, |o, traj| {
            o.verdicts
                .sampled_free_blocked_at(o.scene, traj, &o.exempt, o.certify)
                .is_none()
        })
    }

    /// The direct move `x -> y`'s cached verdict, else `free` of its trajectory, kept.
    fn cached_direct(&mut self, x: &[f64], y: &[f64], free: impl FnOnce(&mut Self, &Trajectory) -> bool) -> bool {
        bits_into(&mut self.key, &[x, y]);
        if let Some(&f) = self.direct_free.get(self.key.as_slice()) {
            return f;
        }
        let key = self.key.clone();
        let traj = point_to_point(self.scene.params.law, &self.scene.limits, x, y);
        let verdict = free(self, &traj);
        self.direct_free.insert(key, verdict);
        verdict
    }

    pub(super) fn straight_time(&self, x: &[f64], y: &[f64]) -> f64 {
        move_time_s(
            self.scene.params.law,
            &self.scene.limits,
            x,
            y,
            self.map.k..self.scene.dof(),
        )
    }

    /// Node path of the unbanned optimum through meeting node `j`.
    pub(super) fn path_through(&mut self, x: &[f64], y: &[f64], j: usize) -> Vec<usize> {
        let ea = self.entry(x);
        let eb = self.entry(y);
        let i = ea.via(&self.map.apsp.dist, j);
        let i2 = eb.via(&self.map.apsp.dist, j);
        let mut p = self.map.apsp.path(i, j).unwrap_or_default();
        let mut back = self.map.apsp.path(i2, j).unwrap_or_default();
        back.reverse();
        p.extend(back.into_iter().skip(1));
        p
    }

    /// Dijkstra over the roadmap plus A (index n) and B (n + 1) without `bans`.
    pub(super) fn banned_path(
        &mut self,
        x: &[f64],
        y: &[f64],
        bans: &WordSet<(usize, usize)>,
    ) -> Option<(f64, Vec<usize>)> {
        let n = self.map.nodes.len();
        let ea = self.entry(x);
        let eb = self.entry(y);
        let banned = |u: usize, v: usize| bans.contains(&(u.min(v), u.max(v)));
        // Dijkstra over the net plus A (n) and B (n + 1) without copying
        // the net: a node's edges in the net's order, then its exit to B; A's
        // entries in node order (`crate::dijkstra::shortest_from`'s order).
        let mut dist = vec![f64::INFINITY; n + 2];
        let mut prev: Vec<Option<usize>> = vec![None; n + 2];
        let mut heap = BinaryHeap::new();
        dist[n] = 0.0;
        heap.push(Reverse((Ord64(0.0), n)));
        while let Some(Reverse((Ord64(d), u))) = heap.pop() {
            if d > dist[u] {
                continue;
            }
            let mut relax = |v: usize, w: f64, heap: &mut BinaryHeap<_>| {
                let nd = d + w;
                if nd < dist[v] {
                    dist[v] = nd;
                    prev[v] = Some(u);
                    heap.push(Reverse((Ord64(nd), v)));
                }
            };
            if u == n {
                for (v, &t) in ea.first_hop.iter().enumerate() {
                    if t.is_finite() && !banned(n, v) {
                        relax(v, t, &mut heap);
                    }
                }
            } else if u < n {
                for &(v, w) in &self.map.adj[u] {
                    if !banned(u, v) {
                        relax(v, w, &mut heap);
                    }
                }
                if eb.first_hop[u].is_finite() && !banned(u, n + 1) {
                    relax(n + 1, eb.first_hop[u], &mut heap);
                }
            }
        }
        if !dist[n + 1].is_finite() {
            return None;
        }
        let p = crate::dijkstra::path_to(&prev, n, n + 1)?;
        Some((dist[n + 1], p[1..p.len() - 1].to_vec()))
    }

    /// The trajectory A -> nodes -> B (eq. 11 timing).
    pub(super) fn trajectory(&self, x: &[f64], y: &[f64], path: &[usize]) -> Trajectory {
        let k = self.map.k;
        let dof = self.scene.dof();
        let law = self.scene.params.law;
        // The arm joints' waypoints: a segment's time reads joints 0..k only.
        let mut pts: Vec<&[f64]> = Vec::with_capacity(path.len() + 2);
        pts.push(&x[..k]);
        pts.extend(path.iter().map(|&i| self.map.nodes[i].as_slice()));
        pts.push(&y[..k]);
        let mut seg: Vec<f64> = pts
            .windows(2)
            .map(|w| move_time_s(law, &self.scene.limits, w[0], w[1], 0..k).max(1e-9))
            .collect();
        let t_net: f64 = seg.iter().sum();
        let t_straight = self.straight_time(x, y);
        if t_straight > t_net {
            for s in &mut seg {
                *s *= t_straight / t_net;
            }
        }
        let total: f64 = seg.iter().sum();
        let mut joints = Vec::with_capacity(dof);
        let mut q = Vec::with_capacity(pts.len());
        for j in 0..dof {
            let acc = self.scene.limits.qddot_max_rad_s2[j];
            if j < k {
                q.clear();
                q.extend(pts.iter().map(|p| p[j]));
                joints.push(stop_and_go_profile(law, &q, &seg, acc));
            } else {
                joints.push(law_profile(law, x[j], y[j], total, acc));
            }
        }
        Trajectory { joints }
    }
}
