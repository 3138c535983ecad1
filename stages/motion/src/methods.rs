//! The per-pair planners as objectives of the redundancy search: `direct`
//! (joint move, obstacles ignored), and the roadmap methods `graph` (3.3) and
//! `prm` (3.4.1), which share the entry/exit-branch Dijkstra and the
//! full-path check with recomputation.
//!
//! Roadmap time of a pair (eq. 11): `max(T_Dijkstra, T_straight)`, where
//! `T_Dijkstra` is the shortest A -> via points -> B time over the roadmap's
//! joints (eq. 10 weights; A and B connect to every node) and `T_straight`
//! the time of the remaining joints (the wrist, for the graph method) moved
//! straight from A to B. The roadmap's joints stop at each via point; the
//! straight joints run one rest-to-rest move over the whole time. The
//! candidate path is then checked in full (every joint, tool included); when
//! it collides, the colliding branch is removed (an entry or exit branch for
//! that end configuration, wrist joints included, an inner branch for the
//! candidate) and the path recomputed. A direct A -> B move is a candidate
//! too.
//!
//! Graph method only (`graph.departure_mm` > 0): a route may also start at
//! A's departure, the same tool orientation with the TCP backed off along
//! the spindle axis (reached from A by a full joint move), and end at B's,
//! left for B by the reverse approach; between the two it runs straight or
//! over the net as above. An entry branch straight from a task moves joints
//! 1-3 with the wrist nearly still, which swings the tool about the wrist
//! centre: at a face that looks at the robot (thesis 4.3, tasks 1-3) every
//! such branch drags the tool into the face, and only a route that first
//! backs off reaches the net. The backing-off move and the departure are
//! checked when a candidate using them is first the front-runner.
//!
//! With a configuration penalty every method minimises movement time plus
//! half of each end configuration's penalty; the reported time stays the
//! movement time.

use crate::law::{law_profile, move_time_s, point_to_point, stop_and_go_profile, Trajectory};
use crate::redundancy::{Candidate, PairObjective};
use crate::roadmap::Roadmap;
use crate::scene::{Config, Exemption, Scene};
use std::collections::{BinaryHeap, HashMap, HashSet};
use std::sync::Arc;

/// What a method found for one (theta_A, theta_B): the motion and its via points.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The motion.
    pub trajectory: Trajectory,
    /// Full joint vectors at the via points, rad.
    pub via_points: Vec<Vec<f64>>,
    /// The planner's check found a collision (only the direct method returns such plans).
    pub collides: bool,
    /// Configuration at the start task, rad.
    pub joints_a_rad: Vec<f64>,
    /// Configuration at the end task, rad.
    pub joints_b_rad: Vec<f64>,
}

/// Half the sum of two end configurations' penalties, s.
pub fn half_penalty_s(x: &Config, y: &Config) -> f64 {
    (x.penalty_s + y.penalty_s) / 2.0
}

/// Direct method: the fastest joint move over the IK branches.
pub struct DirectObjective<'s, 'a> {
    scene: &'s Scene<'a>,
    a: usize,
    b: usize,
    exempt: Exemption,
}

impl<'s, 'a> DirectObjective<'s, 'a> {
    /// Objective for the move from task `a` to task `b`.
    pub fn new(scene: &'s Scene<'a>, a: usize, b: usize) -> Self {
        Self {
            scene,
            a,
            b,
            exempt: scene.exemption(a, b),
        }
    }

    /// The cheapest branch pair: `(time, penalty, x, y)`.
    fn best(&self, ta: f64, tb: f64) -> Option<(f64, f64, Config, Config)> {
        let ca = self.scene.task_configs(self.a, ta);
        let cb = self.scene.task_configs(self.b, tb);
        let dof = self.scene.dof();
        let mut best: Option<(f64, f64, &Config, &Config)> = None;
        for x in ca.iter() {
            for y in cb.iter() {
                let t = move_time_s(self.scene.params.law, &self.scene.limits, &x.q, &y.q, 0..dof);
                let p = half_penalty_s(x, y);
                if best.as_ref().is_none_or(|b| t + p < b.0 + b.1) {
                    best = Some((t, p, x, y));
                }
            }
        }
        best.map(|(t, p, x, y)| (t, p, x.clone(), y.clone()))
    }
}

impl PairObjective for DirectObjective<'_, '_> {
    type Detail = Plan;
    fn lower_bound(&mut self, ta: f64, tb: f64) -> f64 {
        self.best(ta, tb).map_or(f64::INFINITY, |b| b.0 + b.1)
    }
    fn evaluate(&mut self, ta: f64, tb: f64, _bound_s: f64) -> Option<Candidate<Plan>> {
        let (t, p, x, y) = self.best(ta, tb)?;
        let traj = point_to_point(self.scene.params.law, &self.scene.limits, &x.q, &y.q);
        let collides = self.scene.motion_blocked(&traj, Some(&self.exempt)).is_some();
        Some(Candidate {
            time_s: t,
            penalty_s: p,
            branch_a: x.branch,
            branch_b: y.branch,
            detail: Plan {
                trajectory: traj,
                via_points: Vec::new(),
                collides,
                joints_a_rad: x.q,
                joints_b_rad: y.q,
            },
        })
    }
}

/// The exact bits of a joint vector, as a map key.
fn bits(q: &[f64]) -> Vec<u64> {
    q.iter().map(|v| v.to_bits()).collect()
}

/// Entry times of one configuration: `e[j] = min_i T(c, node_i) + D(i, j)`.
struct Entry {
    e: Vec<f64>,
    first_hop: Vec<f64>,
}

impl Entry {
    /// Entry times from first-hop times (infinite = no branch to that node).
    fn new(first_hop: Vec<f64>, dist: &[f64]) -> Self {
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
    fn net_time(&self, other: &Entry) -> f64 {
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
    fn meeting_node(&self, other: &Entry, t: f64) -> usize {
        (0..self.e.len())
            .find(|&j| self.e[j] + other.e[j] == t)
            .unwrap_or(usize::MAX)
    }

    /// The entry node of the optimum to node `j`: the first node attaining it.
    fn via(&self, dist: &[f64], j: usize) -> usize {
        let n = self.e.len();
        (0..n)
            .find(|&i| self.first_hop[i].is_finite() && self.first_hop[i] + dist[i * n + j] == self.e[j])
            .unwrap_or(usize::MAX)
    }

    /// The entry times with the branch to `node` removed: only the nodes
    /// whose optimum it attained are recomputed.
    fn without(&self, node: usize, dist: &[f64]) -> Self {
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
struct LazyEntries<'c> {
    configs: &'c [Config],
    entries: Vec<Option<Arc<Entry>>>,
}

impl<'c> LazyEntries<'c> {
    fn new(configs: &'c [Config]) -> Self {
        Self {
            configs,
            entries: vec![None; configs.len()],
        }
    }

    fn get(&mut self, obj: &mut RoadmapObjective, i: usize) -> Arc<Entry> {
        self.entries[i]
            .get_or_insert_with(|| obj.entry(&self.configs[i].q))
            .clone()
    }
}

/// Graph or PRM method over a prebuilt roadmap.
pub struct RoadmapObjective<'s, 'a> {
    scene: &'s Scene<'a>,
    map: &'s Roadmap,
    a: usize,
    b: usize,
    exempt: Exemption,
    /// Entry times by the roadmap's joints of a configuration.
    entries: HashMap<Vec<u64>, Arc<Entry>>,
    /// Entry times of the configurations (all joints) that have banned entry branches.
    banned_entries: HashMap<Vec<u64>, Arc<Entry>>,
    direct_free: HashMap<(Vec<u64>, Vec<u64>), bool>,
    max_recompute: usize,
    failed_checks: usize,
    max_failed_checks: usize,
    departures: bool,
}

#[derive(PartialEq)]
struct Item(f64, bool, usize);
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
            entries: HashMap::new(),
            banned_entries: HashMap::new(),
            direct_free: HashMap::new(),
            max_recompute,
            failed_checks: 0,
            max_failed_checks,
            departures,
        }
    }

    fn entry(&mut self, q: &[f64]) -> Arc<Entry> {
        if !self.banned_entries.is_empty() {
            if let Some(e) = self.banned_entries.get(&bits(q)) {
                return e.clone();
            }
        }
        let k = self.map.k;
        let key = bits(&q[..k]);
        if let Some(e) = self.entries.get(&key) {
            return e.clone();
        }
        let law = self.scene.params.law;
        let mut full = q.to_vec();
        let first_hop: Vec<f64> = self
            .map
            .nodes
            .iter()
            .map(|node| {
                full[..k].copy_from_slice(node);
                move_time_s(law, &self.scene.limits, q, &full, 0..k)
            })
            .collect();
        let entry = Arc::new(Entry::new(first_hop, &self.map.apsp.dist));
        self.entries.insert(key, entry.clone());
        entry
    }

    /// Best roadmap time between two configurations and its meeting node.
    fn net_time(&mut self, x: &[f64], y: &[f64]) -> (f64, usize) {
        let ea = self.entry(x);
        let eb = self.entry(y);
        let t = ea.net_time(&eb);
        (t, ea.meeting_node(&eb, t))
    }

    /// Whether the direct move between two configurations is certified free (cached).
    fn direct_is_free(&mut self, x: &[f64], y: &[f64]) -> bool {
        let key = (bits(x), bits(y));
        if let Some(&f) = self.direct_free.get(&key) {
            return f;
        }
        let traj = point_to_point(self.scene.params.law, &self.scene.limits, x, y);
        let free = self.scene.motion_blocked(&traj, Some(&self.exempt)).is_none();
        self.direct_free.insert(key, free);
        free
    }

    fn straight_time(&self, x: &[f64], y: &[f64]) -> f64 {
        move_time_s(
            self.scene.params.law,
            &self.scene.limits,
            x,
            y,
            self.map.k..self.scene.dof(),
        )
    }

    /// Node path of the unbanned optimum through meeting node `j`.
    fn path_through(&mut self, x: &[f64], y: &[f64], j: usize) -> Vec<usize> {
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
    fn banned_path(&mut self, x: &[f64], y: &[f64], bans: &HashSet<(usize, usize)>) -> Option<(f64, Vec<usize>)> {
        let n = self.map.nodes.len();
        let ea = self.entry(x);
        let eb = self.entry(y);
        let mut adj: crate::dijkstra::Adjacency = self.map.adj.clone();
        adj.push(Vec::new());
        adj.push(Vec::new());
        let banned = |u: usize, v: usize| bans.contains(&(u.min(v), u.max(v)));
        for u in 0..n {
            adj[u].retain(|&(v, _)| !banned(u, v));
            if ea.first_hop[u].is_finite() && !banned(n, u) {
                adj[n].push((u, ea.first_hop[u]));
            }
            if eb.first_hop[u].is_finite() && !banned(u, n + 1) {
                adj[u].push((n + 1, eb.first_hop[u]));
            }
        }
        let (dist, prev) = crate::dijkstra::shortest_from(&adj, n);
        if !dist[n + 1].is_finite() {
            return None;
        }
        let p = crate::dijkstra::path_to(&prev, n, n + 1)?;
        Some((dist[n + 1], p[1..p.len() - 1].to_vec()))
    }

    /// The trajectory A -> nodes -> B (eq. 11 timing).
    fn trajectory(&self, x: &[f64], y: &[f64], path: &[usize]) -> Trajectory {
        let k = self.map.k;
        let dof = self.scene.dof();
        let law = self.scene.params.law;
        let mut pts: Vec<Vec<f64>> = vec![x[..k].to_vec()];
        pts.extend(path.iter().map(|&i| self.map.nodes[i].clone()));
        pts.push(y[..k].to_vec());
        let mut seg: Vec<f64> = pts
            .windows(2)
            .map(|w| {
                let mut a = x.to_vec();
                let mut b = x.to_vec();
                a[..k].copy_from_slice(&w[0]);
                b[..k].copy_from_slice(&w[1]);
                move_time_s(law, &self.scene.limits, &a, &b, 0..k).max(1e-9)
            })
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
        for j in 0..dof {
            let acc = self.scene.limits.qddot_max_rad_s2[j];
            if j < k {
                let q: Vec<f64> = pts.iter().map(|p| p[j]).collect();
                joints.push(stop_and_go_profile(law, &q, &seg, acc));
            } else {
                joints.push(law_profile(law, x[j], y[j], total, acc));
            }
        }
        Trajectory { joints }
    }
}

/// Candidate kinds of one combination: a configuration pair, straight or
/// over the roadmap, between the tasks themselves or their departures.
#[derive(Clone, Copy)]
struct Cand {
    x: usize,
    y: usize,
    direct: bool,
    /// The route starts at A's departure (reached from A by the backing-off move).
    depart_a: bool,
    /// The route ends at B's departure (left for B by the approach move).
    depart_b: bool,
}

/// A candidate's search state: the inner branches banned for it, and
/// whether the heap holds its estimate or only a lower bound of it.
struct CandState {
    c: Cand,
    bans: HashSet<(usize, usize)>,
    estimated: bool,
}

impl RoadmapObjective<'_, '_> {
    /// The route's ends of candidate `c`: the task configurations or their departures.
    fn route_ends<'q>(
        c: &Cand,
        x: &'q [f64],
        y: &'q [f64],
        da: Option<&'q Option<Vec<f64>>>,
        db: Option<&'q Option<Vec<f64>>>,
    ) -> (&'q [f64], &'q [f64]) {
        let pick = |dep: bool, q: &'q [f64], d: Option<&'q Option<Vec<f64>>>| match (dep, d) {
            (true, Some(Some(d))) => d.as_slice(),
            _ => q,
        };
        (pick(c.depart_a, x, da), pick(c.depart_b, y, db))
    }

    /// Time of the backing-off and approach moves of candidate `c`.
    fn legs_time(&self, c: &Cand, x: &[f64], qa: &[f64], qb: &[f64], y: &[f64]) -> f64 {
        let (law, l, dof) = (self.scene.params.law, &self.scene.limits, self.scene.dof());
        let leg_a = if c.depart_a {
            move_time_s(law, l, x, qa, 0..dof)
        } else {
            0.0
        };
        let leg_b = if c.depart_b {
            move_time_s(law, l, qb, y, 0..dof)
        } else {
            0.0
        };
        leg_a + leg_b
    }

    /// The route from `qa` to `qb` with the backing-off move from `x` before
    /// it and the approach to `y` after it.
    fn with_legs(&self, c: &Cand, [x, qa, qb, y]: [&[f64]; 4], route: Trajectory) -> Trajectory {
        let (law, l) = (self.scene.params.law, &self.scene.limits);
        let mut t = if c.depart_a {
            point_to_point(law, l, x, qa).then(&route)
        } else {
            route
        };
        if c.depart_b {
            t = t.then(&point_to_point(law, l, qb, y));
        }
        t
    }
}

impl PairObjective for RoadmapObjective<'_, '_> {
    type Detail = Plan;

    fn lower_bound(&mut self, ta: f64, tb: f64) -> f64 {
        let ca = self.scene.task_configs(self.a, ta);
        let cb = self.scene.task_configs(self.b, tb);
        let dof = self.scene.dof();
        let law = self.scene.params.law;
        let mut best = f64::INFINITY;
        let (mut ea, mut eb) = (LazyEntries::new(&ca), LazyEntries::new(&cb));
        for (xi, x) in ca.iter().enumerate() {
            for (yi, y) in cb.iter().enumerate() {
                let p = half_penalty_s(x, y);
                let straight = self.straight_time(&x.q, &y.q);
                if straight + p >= best {
                    continue;
                }
                let net = ea.get(self, xi).net_time(&eb.get(self, yi));
                best = best.min(net.max(straight) + p);
                // The direct time bounds from below whether or not the move
                // is free; `evaluate` checks it only when it is the front-runner.
                best = best.min(move_time_s(law, &self.scene.limits, &x.q, &y.q, 0..dof) + p);
            }
        }
        best
    }

    fn evaluate(&mut self, ta: f64, tb: f64, bound_s: f64) -> Option<Candidate<Plan>> {
        let ca = self.scene.task_configs(self.a, ta);
        let cb = self.scene.task_configs(self.b, tb);
        let (da, db) = if self.departures {
            (
                Some(self.scene.task_departures(self.a, ta)),
                Some(self.scene.task_departures(self.b, tb)),
            )
        } else {
            (None, None)
        };
        let dof = self.scene.dof();
        let law = self.scene.params.law;
        let mut cands: Vec<CandState> = Vec::new();
        let mut heap = BinaryHeap::new();
        let mut push = |heap: &mut BinaryHeap<Item>, t: f64, c: Cand, estimated: bool| {
            if t < bound_s {
                heap.push(Item(t, false, cands.len()));
                cands.push(CandState {
                    c,
                    bans: HashSet::new(),
                    estimated,
                });
            }
        };
        let (mut ea, mut eb) = (LazyEntries::new(&ca), LazyEntries::new(&cb));
        for (xi, x) in ca.iter().enumerate() {
            for (yi, y) in cb.iter().enumerate() {
                let p = half_penalty_s(x, y);
                let c = |direct, depart_a, depart_b| Cand {
                    x: xi,
                    y: yi,
                    direct,
                    depart_a,
                    depart_b,
                };
                let direct = move_time_s(law, &self.scene.limits, &x.q, &y.q, 0..dof) + p;
                push(&mut heap, direct, c(true, false, false), true);
                let net = ea.get(self, xi).net_time(&eb.get(self, yi));
                let t = net.max(self.straight_time(&x.q, &y.q)) + p;
                push(&mut heap, t, c(false, false, false), true);
                let (Some(da), Some(db)) = (&da, &db) else { continue };
                for (depart_a, depart_b) in [(true, false), (false, true), (true, true)] {
                    if depart_a && da[xi].is_none() || depart_b && db[yi].is_none() {
                        continue;
                    }
                    let k = c(true, depart_a, depart_b);
                    let (qa, qb) = Self::route_ends(&k, &x.q, &y.q, Some(&da[xi]), Some(&db[yi]));
                    let straight = p
                        + self.legs_time(&k, &x.q, qa, qb, &y.q)
                        + move_time_s(law, &self.scene.limits, qa, qb, 0..dof);
                    // Exact for the straight route; a lower bound for the net
                    // route, whose estimate waits until it is the front-runner.
                    push(&mut heap, straight, k, true);
                    push(&mut heap, straight, c(false, depart_a, depart_b), false);
                }
            }
        }
        // Verified plans with their movement time; the heap holds costs.
        let mut verified: HashMap<usize, (f64, Plan)> = HashMap::new();
        let mut attempts: HashMap<usize, usize> = HashMap::new();
        while let Some(Item(t, exact, id)) = heap.pop() {
            if t >= bound_s {
                return None;
            }
            let c = cands[id].c;
            let bans = cands[id].bans.clone();
            let (x, y) = (&ca[c.x], &cb[c.y]);
            let (qa, qb) = Self::route_ends(
                &c,
                &x.q,
                &y.q,
                da.as_ref().map(|d| &d[c.x]),
                db.as_ref().map(|d| &d[c.y]),
            );
            let penalty = half_penalty_s(x, y);
            if exact {
                let (time_s, plan) = verified.remove(&id)?;
                return Some(Candidate {
                    time_s,
                    penalty_s: penalty,
                    branch_a: x.branch.clone(),
                    branch_b: y.branch.clone(),
                    detail: plan,
                });
            }
            // The backing-off and approach moves are checked once they matter.
            let scene = self.scene;
            if c.depart_a && !scene.departure_is_free(self.a, ta, c.x)
                || c.depart_b && !scene.departure_is_free(self.b, tb, c.y)
            {
                continue;
            }
            // What the candidate costs besides its route.
            let p = penalty + self.legs_time(&c, &x.q, qa, qb, &y.q);
            let ends = [x.q.as_slice(), qa, qb, y.q.as_slice()];
            let plan = |trajectory: Trajectory| {
                let knots = &trajectory.joints[0].knots_s;
                let via_points = knots[1..knots.len() - 1]
                    .iter()
                    .map(|&kt| trajectory.eval(kt))
                    .collect();
                Plan {
                    trajectory,
                    via_points,
                    collides: false,
                    joints_a_rad: x.q.clone(),
                    joints_b_rad: y.q.clone(),
                }
            };
            if c.direct {
                // The backing-off and approach moves are certified here (the
                // scene's check of them is sampled); a net route is certified whole.
                let legs_free = (!c.depart_a || self.direct_is_free(&x.q, qa)) && (!c.depart_b || self.direct_is_free(qb, &y.q));
                if legs_free && self.direct_is_free(qa, qb) {
                    let traj = self.with_legs(&c, ends, point_to_point(law, &self.scene.limits, qa, qb));
                    verified.insert(id, (traj.duration_s(), plan(traj)));
                    heap.push(Item(t, true, id));
                }
                continue;
            }
            if !cands[id].estimated {
                cands[id].estimated = true;
                let (net, _) = self.net_time(qa, qb);
                let t_est = p + net.max(self.straight_time(qa, qb));
                if t_est < bound_s {
                    heap.push(Item(t_est, false, id));
                }
                continue;
            }
            let path = if bans.is_empty() {
                // A later entry ban may have cut this candidate off the net.
                let (net, j) = self.net_time(qa, qb);
                if !net.is_finite() {
                    continue;
                }
                self.path_through(qa, qb, j)
            } else {
                match self.banned_path(qa, qb, &bans) {
                    Some((_, p)) => p,
                    None => continue,
                }
            };
            if path.is_empty() {
                continue;
            }
            let route = self.trajectory(qa, qb, &path);
            let route_knots = route.joints[0].knots_s.clone();
            let traj = self.with_legs(&c, ends, route);
            match self.scene.motion_blocked(&traj, Some(&self.exempt)) {
                None => {
                    let time = traj.duration_s();
                    verified.insert(id, (time, plan(traj)));
                    heap.push(Item(time + penalty, true, id));
                }
                Some(hit_t) => {
                    // Two budgets: recomputations per candidate, and failed
                    // checks per pair (an infeasible pair would otherwise try
                    // every candidate of every combination).
                    self.failed_checks += 1;
                    if self.failed_checks > self.max_failed_checks {
                        return None;
                    }
                    let n_att = attempts.entry(id).or_insert(0);
                    *n_att += 1;
                    if *n_att > self.max_recompute {
                        continue;
                    }
                    // The route's time of the hit; one on a backing-off or
                    // approach move (free alone, but sampled differently
                    // here) leaves nothing to ban.
                    let t0 = traj.joints[0].knots_s[usize::from(c.depart_a)];
                    let hit_r = hit_t - t0;
                    if hit_r < 0.0 || hit_r > route_knots[route_knots.len() - 1] {
                        continue;
                    }
                    // The branch (segment) being travelled at the collision.
                    let s = route_knots[1..].partition_point(|&kt| kt < hit_r).min(path.len());
                    let n = self.map.nodes.len();
                    let mut full = vec![n];
                    full.extend(path.iter().copied());
                    full.push(n + 1);
                    let (u, v) = (full[s], full[s + 1]);
                    // A colliding entry or exit branch is removed for that
                    // configuration (every later combination reuses the
                    // verdict), keyed by all its joints: keyed by the arm's
                    // alone, one wrist solution's verdict also cut the others
                    // (another flip or j6 turn) off the net. A colliding inner
                    // branch is removed for this candidate only.
                    if u == n || v == n + 1 {
                        let (q, node) = if u == n { (qa, v) } else { (qb, u) };
                        let updated = Arc::new(self.entry(q).without(node, &self.map.apsp.dist));
                        self.banned_entries.insert(bits(q), updated);
                    } else {
                        cands[id].bans.insert((u.min(v), u.max(v)));
                    }
                    let bans = cands[id].bans.clone();
                    let t_new = p + if bans.is_empty() {
                        let (net, _) = self.net_time(qa, qb);
                        net.max(self.straight_time(qa, qb))
                    } else {
                        self.banned_path(qa, qb, &bans)
                            .map_or(f64::INFINITY, |(_, path)| self.trajectory(qa, qb, &path).duration_s())
                    };
                    if t_new < bound_s {
                        heap.push(Item(t_new, false, id));
                    }
                }
            }
        }
        None
    }
}
