//! The roadmap objective's candidates (direct or over the net, from the tasks
//! or their departures) and the search with checks, bans and recomputation.

use super::entry::{bits, LazyEntries, WordSet};
use super::objective::{Item, RoadmapObjective};
use super::Plan;
use super::{half_penalty_s, least_direct_s};
use crate::law::{move_time_s, point_to_point, Trajectory};
use crate::redundancy::{Candidate, PairObjective};
use std::collections::BinaryHeap;
use std::sync::Arc;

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
    bans: WordSet<(usize, usize)>,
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
        least_direct_s(self.scene, self.a, self.b, ta, tb)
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
        // At most two candidates a combination, eight with departures.
        let most = ca.len() * cb.len() * if self.departures { 8 } else { 2 };
        let mut cands: Vec<CandState> = Vec::with_capacity(most);
        let mut heap = BinaryHeap::with_capacity(most);
        let mut push = |heap: &mut BinaryHeap<Item>, t: f64, c: Cand, estimated: bool| {
            if t < bound_s {
                heap.push(Item(t, false, cands.len()));
                cands.push(CandState {
                    c,
                    bans: WordSet::default(),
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
                // A net candidate takes at least the straight time: none is pushed at or over the bound.
                let straight = self.straight_time(&x.q, &y.q);
                if straight + p < bound_s {
                    let net = ea.get(self, xi).net_time(&eb.get(self, yi));
                    push(&mut heap, net.max(straight) + p, c(false, false, false), true);
                }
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
        // Verified plans with their movement time (the heap holds costs):
        // a few per call, so a list. Recomputations by candidate id.
        let mut verified: Vec<(usize, f64, Plan)> = Vec::new();
        let mut attempts = vec![0usize; cands.len()];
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
                let at = verified.iter().position(|v| v.0 == id)?;
                let (_, time_s, plan) = verified.swap_remove(at);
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
                // The backing-off move is the one `departure_is_free` checked under A's exemption.
                let legs_free = (!c.depart_a || self.leg_is_free(&x.q, qa, true))
                    && (!c.depart_b || {
                        let approach = scene.approach_is_free(self.b, tb, c.y);
                        self.leg_is_free(qb, &y.q, approach)
                    });
                if legs_free && self.direct_is_free(qa, qb) {
                    let traj = self.with_legs(&c, ends, point_to_point(law, &self.scene.limits, qa, qb));
                    verified.push((id, traj.duration_s(), plan(traj)));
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
            // The route's start in the motion, its end, and the branch a time
            // falls on (0: the backing-off or approach move, then 1 + the index).
            let t0 = traj.joints[0].knots_s[usize::from(c.depart_a)];
            let last = route_knots.len() - 1;
            let end = route_knots[last];
            let branch_of = |t: f64| {
                let r = t - t0;
                if r < 0.0 || r > end {
                    0
                } else {
                    1 + route_knots[1..].partition_point(|&kt| kt < r).min(path.len())
                }
            };
            // A route of the pair blocked like the last one is hit at about the same stage of its end branch.
            let hint = self.route_hit.map(|(exit, f)| {
                if exit {
                    t0 + end - f * (end - route_knots[last - 1])
                } else {
                    t0 + f * route_knots[1]
                }
            });
            let blocked = self
                .verdicts
                .blocked_in(self.scene, &traj, &self.exempt, self.certify, branch_of, hint);
            match blocked {
                None => {
                    let time = traj.duration_s();
                    verified.push((id, time, plan(traj)));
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
                    attempts[id] += 1;
                    if attempts[id] > self.max_recompute {
                        continue;
                    }
                    // The branch (segment) being travelled at the collision;
                    // one on a backing-off or approach move (free alone, but
                    // sampled differently here) leaves nothing to ban.
                    let Some(s) = branch_of(hit_t).checked_sub(1) else {
                        continue;
                    };
                    let (k0, k1) = (route_knots[s], route_knots[s + 1]);
                    let into = (hit_t - t0 - k0) / (k1 - k0);
                    if s == 0 {
                        self.route_hit = Some((false, into));
                    } else if s == last - 1 {
                        self.route_hit = Some((true, 1.0 - into));
                    }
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
