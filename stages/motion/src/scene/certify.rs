//! Certified motion checks: conservative advancement along the actual
//! trajectory with the exact clearance and the joint-motion bound, so no
//! collision can hide between two checked configurations.
//!
//! The bound. [`spindle_geometry::SweepBound`] gives per body `b` and joint
//! `j` a constant lever `c[b][j]` (m/rad, link lengths added up): no point
//! of `b`'s capsules, hulls and meshes is farther than it from `j`'s axis.
//! Over `[t, t']` of a trajectory (any shape: stop-and-go segments, joints
//! on different profiles, splines), with `V_j` joint `j`'s path length
//! (total variation, closed form from the pieces of [`crate::law`]), a
//! point `p` of `b` moves at `|qdot_j| dist(p, axis_j)` due to joint `j`;
//! that distance is at most `r_j(t)`, the distance of `b`'s bounding-sphere
//! centre from the axis at `q(t)` plus the sphere's radius (from the FK of
//! the evaluation at `t`), plus `p`'s travel relative to `j`'s frame, which
//! only the joints after `j` cause. So `b` travels at most `L_b(t, t') =
//! sum_j V_j min(c[b][j], r_j(t) + R_j)` between `t` and `t'`, `R_j` the same
//! sum over the joints after `j` (`SweepBound::travel_from_m`; prismatic
//! joints keep their constant term), never more than the constant levers'
//! `sum_j c[b][j] V_j` (the first step's guess, from the peak speeds, and
//! the cap below use that one). If body `b` is
//! `a_b` away from everything it is checked against at `q(t)` (less the
//! safety margin), nothing of it can touch before the first `t'` where
//! `L_b(t, t') = a_b`; the next check sits at the largest `t'` with
//! `L_b(t, t') <= a_b` for every body (a bisection on `t'`). Path lengths
//! add up, so `a_b` less the body's travel since it was evaluated stays a
//! bound later: only bodies that used up three quarters of theirs are evaluated again.
//! Self-collision pairs (cheap capsule distances, evaluated at every check)
//! give each of their two bodies half their clearance.
//!
//! The clearance `a_b` of a body is the smallest over its capsules and
//! their obstacles of a lower bound on the distance of the body's mesh:
//! the exact capsule distance (against a mesh obstacle the bounding-sphere
//! distance when that is already `FAR_M` or more), raised to the hulls' exact distance when
//! the capsule's is under `REFINE_BELOW_M` (the mesh lies inside both the
//! capsule and its hulls, so the larger of the two distances bounds it);
//! against a mesh obstacle the capsule's distance comes from one pruned
//! traversal of the mesh's BVH (`exact::clearance`, never over the
//! distance, at least `KAPPA` of it), and the hulls' as the largest of the
//! levels `REFINE_BELOW_M / 2^k` at which the pruned hit test with the
//! margin widened by it is false (down to 2 um), tried first at `KAPPA`
//! times the hulls' distance to the capsule's nearest triangle (an upper
//! bound on theirs: when it cannot beat the capsule, the hulls are
//! skipped), each less parry's tolerance; for the contact zone against the
//! workpiece, the larger of that and the TCP's depth inside the stated
//! exemption zone (radius `tool.approach_mm`, the rule the tool's docs
//! state; the sampled check ends the exemption at 80 % of it so that its
//! samples cannot step over the exit, as [`Scene::clearance_m`]). A bound
//! is capped at the body's travel to the motion's end (plus twice the
//! resolution): a larger one changes no step, and lowering a lower bound
//! keeps it one.
//!
//! A trajectory is certified when the advancement reaches its end. It is
//! refused at the first checked time where a clearance is at or under
//! `RESOLUTION_M` (a contact, or a near contact the advancement would need
//! ever smaller steps to pass), when `MAX_EVALUATIONS` configurations did
//! not reach the end, or when a joint leaves its limits anywhere (from the
//! pieces' extremes). The planners treat a refusal as a collision at that
//! time and search on; a motion is reported feasible only when certified.

use super::{centre_reach, Exemption, Group, Hit, Scene};
use crate::catalog::ObstacleRole;
use crate::law::{Piece, Trajectory};
use spindle_geometry::collision::capsule_obstacle;
use spindle_geometry::exact::clearance::{capsule_mesh_clearance, convex_triangle_distance, ClearanceQuery};
use spindle_geometry::exact::HULL_ROUNDING_M;
use std::sync::atomic::{AtomicU64, Ordering};

mod ladder;
mod marks;

use ladder::{ladder, LEVELS};

/// A clearance at or under this (m) refuses the motion.
pub const RESOLUTION_M: f64 = 1e-5;
/// Configurations one certification may evaluate before it refuses.
pub const MAX_EVALUATIONS: usize = 4000;
/// Bounding-sphere clearances from this on (m) are used as they are.
const FAR_M: f64 = 0.15;
/// Capsule clearances under this (m) are raised to the hulls' distance.
pub(super) const REFINE_BELOW_M: f64 = 0.03;

/// Counts of a scene's certified checks (for benches and reports; they
/// never enter results).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CertificationStats {
    /// Trajectories certified.
    pub certified: u64,
    /// Trajectories refused.
    pub refused: u64,
    /// Configurations evaluated (clearances).
    pub evaluations: u64,
    /// Time spent certifying, ns (all threads).
    pub nanos: u64,
}

/// The scene's running counts behind [`CertificationStats`].
#[derive(Debug, Default)]
pub(super) struct CertificationCounters {
    certified: AtomicU64,
    refused: AtomicU64,
    evaluations: AtomicU64,
    nanos: AtomicU64,
}

/// Relaxation of the mesh clearances: a part of the mesh is skipped once a
/// bound on its distance is this fraction of the nearest found, so bounds are
/// within this factor of the distance (tighter than the factor 2 of the
/// ladder of hit tests they replace).
const KAPPA: f64 = 0.75;

/// Where one capsule-obstacle clearance stood at the previous configuration.
#[derive(Debug, Clone, Copy)]
struct Warm {
    /// The mesh triangle nearest to the capsule.
    triangle: u32,
    /// The level the hulls' ladder found.
    hull_level: u8,
}

impl Default for Warm {
    fn default() -> Self {
        Warm {
            triangle: u32::MAX,
            hull_level: LEVELS / 2,
        }
    }
}

/// What [`Scene::body_clearances`] keeps between the configurations of one certification.
#[derive(Debug, Default)]
struct Scratch {
    /// Per capsule and target, its warm start.
    hints: Vec<Vec<Warm>>,
    /// The travel bound's distances at the last configuration.
    radii: Vec<f64>,
    /// Per body, the largest running bound an own mesh obstacle's pruned
    /// queries were capped with at the last configuration (their answers and
    /// warm starts depend on it): an obstacle under it, placed before that
    /// mesh, could change them, so a shadow under it is marked.
    mesh_caps: Vec<f64>,
}

/// What bounds a body's clearance.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Nearest {
    /// Nothing checked against the body.
    Nothing,
    /// Capsule `.0` of the body and obstacle `.1`.
    Obstacle(usize, usize),
    /// Self-collision pair of capsules.
    Pair(usize, usize),
}

impl Scene<'_> {
    /// Per body, a lower bound (m, less the margin) on its distance to
    /// everything it is checked against at `q`, and what attains it (see
    /// the module doc); marks, while recording, the own obstacles that set
    /// a bound and the shadows that could lower one.
    ///
    /// Only the bodies flagged in `fresh` get their obstacle bound in `out`
    /// (the others keep theirs), capped at `need` (a body's travel to the
    /// end of the motion: a larger bound changes nothing, so obstacles that
    /// cannot go under it are not refined); `pairs` gets every body's
    /// self-collision bound (half of its nearest pair's clearance), cheap
    /// capsule distances; `scratch.radii` the travel bound's distances at `q`
    /// ([`spindle_geometry::SweepBound::radii_into`], from the same FK).
    #[allow(clippy::too_many_arguments)]
    fn body_clearances(
        &self,
        q: &[f64],
        exempt: Option<&Exemption>,
        fresh: &[bool],
        need: &[f64],
        scratch: &mut Scratch,
        out: &mut Vec<(f64, Nearest)>,
        pairs: &mut Vec<(f64, Nearest)>,
    ) {
        let Scratch {
            hints,
            radii,
            mesh_caps,
        } = scratch;
        if hints.len() != self.capsules.len() {
            hints.clear();
            hints.extend(self.targets.iter().map(|t| vec![Warm::default(); t.len()]));
        }
        let bodies = self.model.bodies().len();
        out.resize(bodies, (f64::INFINITY, Nearest::Nothing));
        for ((o, &f), &cap) in out.iter_mut().zip(fresh).zip(need) {
            if f {
                *o = (cap, Nearest::Nothing);
            }
        }
        pairs.clear();
        pairs.resize(bodies, (f64::INFINITY, Nearest::Nothing));
        mesh_caps.clear();
        mesh_caps.resize(bodies, f64::NEG_INFINITY);
        self.with_world_capsules(q, |caps, tcp, links| {
            self.sweep.radii_into(links, radii);
            // The stated zone (`tool.approach_mm`): the sampled check's 80 %
            // keeps samples from stepping over the exit, which the advancement cannot.
            let zone = exempt.map_or(f64::NEG_INFINITY, |e| {
                let radius = e.radius_m.max(self.params.tool.approach_mm * 1e-3);
                e.points
                    .iter()
                    .map(|p| radius - (p - tcp).norm())
                    .fold(f64::NEG_INFINITY, f64::max)
            });
            for (ci, c) in caps.iter().enumerate() {
                let bc = &self.capsules[ci];
                if !fresh[bc.body] {
                    continue;
                }
                let mid = nalgebra::center(&c.a, &c.b);
                let reach = centre_reach(c, self.margin_m);
                for (ti, &(oi, _)) in self.targets[ci].iter().enumerate() {
                    let o = &self.part.obstacles[oi];
                    let hint = &mut hints[ci][ti];
                    let tol = if matches!(o.shape, spindle_geometry::Obstacle::Mesh(_)) {
                        spindle_geometry::collision::MESH_DISTANCE_TOL_M
                    } else {
                        0.0
                    };
                    // Every refinement only raises `clear`: once it is at the
                    // body's bound so far it cannot set it, the rest is skipped.
                    let best = out[bc.body].0;
                    let mut clear = self.obstacle_spheres[oi]
                        .map_or(f64::NEG_INFINITY, |(centre, r)| (mid - centre).norm() - reach - r - tol);
                    // A mesh near enough to be queried depends on the running bound (its
                    // skips, the query's cap, its warm start): the own obstacle setting
                    // that bound is recorded, a part without it could query it otherwise.
                    if let (true, true, Nearest::Obstacle(_, setter)) = (
                        self.recording,
                        matches!(o.shape, spindle_geometry::Obstacle::Mesh(_)) && clear < FAR_M,
                        out[bc.body].1,
                    ) {
                        self.mark_own(setter);
                    }
                    let contact = bc.group == Group::Contact && o.role == ObstacleRole::Workpiece;
                    if contact && zone >= best {
                        continue;
                    }
                    if clear >= best {
                        continue;
                    }
                    if let (true, spindle_geometry::Obstacle::Mesh(mesh)) = (clear < FAR_M, &o.shape) {
                        mesh_caps[bc.body] = mesh_caps[bc.body].max(best);
                        // One pruned traversal of the mesh's BVH per shape (geometry's
                        // `exact::clearance`), capped at what can still set the body's bound.
                        let query = ClearanceQuery {
                            cap_m: best + tol + self.margin_m,
                            kappa: KAPPA,
                        };
                        let caps_free = capsule_mesh_clearance(&mesh.mesh, c, &query, &mut hint.triangle);
                        clear = clear.max(caps_free - tol - self.margin_m);
                        if clear >= best {
                            continue;
                        }
                        if clear < REFINE_BELOW_M && !bc.hulls.is_empty() {
                            // The hulls' hit tests at halving margins: a link hull's distance
                            // to a fine mesh costs more in GJK than the pruned tests.
                            let m = self.margin_m + HULL_ROUNDING_M;
                            let hits = |l: f64| bc.hulls.iter().any(|h| o.shape.convex_hits(h, &links[bc.body], m + l));
                            // The hulls' distance to the capsule's nearest triangle bounds theirs
                            // from above: when it cannot beat the capsule nothing can; else
                            // `KAPPA` of it is mostly free, and one test settles the bound.
                            let upper = bc
                                .hulls
                                .iter()
                                .filter_map(|h| convex_triangle_distance(&mesh.mesh, h, &links[bc.body], hint.triangle))
                                .fold(f64::INFINITY, f64::min)
                                - m;
                            if upper - tol > clear {
                                let guess = (KAPPA * upper).min(best + tol);
                                let hull = if guess - tol > clear && !hits(guess) {
                                    guess
                                } else {
                                    ladder(REFINE_BELOW_M, &mut hint.hull_level, best + tol, hits)
                                };
                                clear = clear.max(hull - tol);
                            }
                        }
                    } else if !matches!(o.shape, spindle_geometry::Obstacle::Mesh(_)) {
                        // Every shape but a mesh gets its capsule distance (closed form),
                        // however far its sphere: then a far obstacle's bound is the same
                        // function of the two shapes as a near one's, which the family
                        // marks reproduce exactly (a far sphere alone would set the bound
                        // below the distance the shadow marks compare).
                        clear = clear.max(capsule_obstacle(c, &o.shape).distance_m - tol - self.margin_m);
                        if clear >= best {
                            continue;
                        }
                        if clear < REFINE_BELOW_M && !bc.hulls.is_empty() {
                            // The hulls' distance only counts where it beats the
                            // capsule's: the first hull that does not ends the refinement.
                            let mut hull = f64::INFINITY;
                            for h in &bc.hulls {
                                let d = o.shape.convex_proximity(h, &links[bc.body]).distance_m - HULL_ROUNDING_M;
                                hull = hull.min(d);
                                if hull - tol - self.margin_m <= clear {
                                    break;
                                }
                            }
                            clear = clear.max(hull - tol - self.margin_m);
                        }
                    }
                    if contact {
                        clear = clear.max(zone);
                    }
                    if clear < out[bc.body].0 {
                        out[bc.body] = (clear, Nearest::Obstacle(ci, oi));
                    }
                }
            }
            for &(i, j, _) in &self.self_pairs {
                let half = 0.5 * (spindle_geometry::capsule::capsule_capsule(&caps[i], &caps[j]).0 - self.margin_m);
                for b in [self.capsules[i].body, self.capsules[j].body] {
                    if half < pairs[b].0 {
                        pairs[b] = (half, Nearest::Pair(i, j));
                    }
                }
            }
            if self.recording {
                self.mark_certification(caps, links, zone, fresh, out, mesh_caps);
            }
        });
    }

    /// What the certified checks did so far.
    pub fn certification_stats(&self) -> CertificationStats {
        let c = &self.certification;
        CertificationStats {
            certified: c.certified.load(Ordering::Relaxed),
            refused: c.refused.load(Ordering::Relaxed),
            evaluations: c.evaluations.load(Ordering::Relaxed),
            nanos: c.nanos.load(Ordering::Relaxed),
        }
    }

    /// Certifies `traj` by conservative advancement (module doc): `Ok` with
    /// the number of configurations evaluated, or `Err(t_s)`, the time
    /// where it was refused. Its start must be free under the same rules.
    pub fn certify_trajectory(&self, traj: &Trajectory, exempt: Option<&Exemption>) -> Result<usize, f64> {
        self.certify_with(traj, exempt, RESOLUTION_M)
    }

    fn certify_with(&self, traj: &Trajectory, exempt: Option<&Exemption>, resolution_m: f64) -> Result<usize, f64> {
        let start = std::time::Instant::now();
        let out = self.advance_all(traj, exempt, resolution_m);
        let counts = &self.certification;
        let counter = if out.is_ok() {
            &counts.certified
        } else {
            &counts.refused
        };
        counter.fetch_add(1, Ordering::Relaxed);
        counts
            .nanos
            .fetch_add(start.elapsed().as_nanos() as u64, Ordering::Relaxed);
        out
    }

    fn advance_all(&self, traj: &Trajectory, exempt: Option<&Exemption>, resolution_m: f64) -> Result<usize, f64> {
        if !traj.within(&self.q_min, &self.q_max, 1e-9) {
            return Err(0.0);
        }
        let end = traj.duration_s();
        let peak = traj.peak_speeds();
        let bodies = self.model.bodies().len();
        // Fastest speed of any point of each body over the whole motion, m/s.
        let rate: Vec<f64> = (0..bodies).map(|b| self.sweep.body_bound_m(b, &peak)).collect();
        let (mut clear, mut pairs) = (Vec::with_capacity(bodies), Vec::with_capacity(bodies));
        // Per body, its obstacle bound at the time it was last evaluated less
        // its travel since (path lengths add up, so this stays a lower bound):
        // only bodies that used up three quarters of it are evaluated again.
        let mut slack = vec![f64::INFINITY; bodies];
        let mut fresh = vec![true; bodies];
        let mut limit = vec![f64::INFINITY; bodies];
        let mut need = vec![f64::INFINITY; bodies];
        let mut scratch = Scratch::default();
        let mut q = vec![0.0; traj.dof()];
        let mut tv = vec![0.0; traj.dof()];
        let mut t = 0.0;
        let mut evaluations = 0;
        loop {
            traj.eval_into(t, &mut q);
            traj.variation_into(t, end, &mut tv);
            for (b, n) in need.iter_mut().enumerate() {
                // A hair over the travel, so that the end fits on rounding, and
                // over the refusal's resolution, which only a true clearance may reach;
                // the constant levers' travel, at least the tightened one's (the cap
                // is only a cap: any value keeps the bounds lower bounds).
                *n = self.sweep.body_bound_m(b, &tv) * (1.0 + 1e-6) + 2.0 * resolution_m;
            }
            self.body_clearances(&q, exempt, &fresh, &need, &mut scratch, &mut clear, &mut pairs);
            let radii = &scratch.radii;
            evaluations += 1;
            self.certification.evaluations.fetch_add(1, Ordering::Relaxed);
            let mut worst = f64::INFINITY;
            for b in 0..bodies {
                if fresh[b] {
                    slack[b] = clear[b].0;
                    worst = worst.min(slack[b]);
                }
                worst = worst.min(pairs[b].0);
                limit[b] = slack[b].min(pairs[b].0);
            }
            if worst <= resolution_m || evaluations >= MAX_EVALUATIONS {
                return Err(t);
            }
            // Every body's travel from t up to `t1` within its limit.
            let mut fits = |t1: f64| {
                traj.variation_into(t, t1, &mut tv);
                limit
                    .iter()
                    .enumerate()
                    .all(|(b, c)| !c.is_finite() || self.sweep.travel_from_m(b, radii, &tv) <= *c)
            };
            if fits(end) {
                return Ok(evaluations);
            }
            // A step the peak speeds allow under the constant levers (so it fits
            // the tightened bound, never larger); then doubled while it fits, and bisected.
            let dt = limit
                .iter()
                .zip(&rate)
                .filter(|(c, r)| c.is_finite() && **r > 0.0)
                .map(|(c, r)| c / r)
                .fold(f64::INFINITY, f64::min);
            let (mut lo, mut hi) = ((t + dt).min(end), end);
            loop {
                let next = t + 2.0 * (lo - t);
                if next >= hi {
                    break;
                }
                if fits(next) {
                    lo = next;
                } else {
                    hi = next;
                    break;
                }
            }
            for _ in 0..6 {
                let mid = 0.5 * (lo + hi);
                if fits(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            if lo <= t {
                return Err(t);
            }
            traj.variation_into(t, lo, &mut tv);
            for b in 0..bodies {
                fresh[b] = slack[b].is_finite() && {
                    // A hair more than the step's travel, for rounding.
                    slack[b] -= self.sweep.travel_from_m(b, radii, &tv) * (1.0 + 1e-9);
                    slack[b] < 0.25 * clear[b].0
                };
            }
            t = lo;
        }
    }

    /// The hit a refusal at `q` is charged to: what bounds the smallest clearance.
    fn nearest_hit(&self, q: &[f64], exempt: Option<&Exemption>) -> Hit {
        let mut clear = Vec::new();
        if !self.model.within_limits(q, 1e-9) {
            return Hit {
                obstacle: None,
                body: 0,
                capsule: usize::MAX,
                other_capsule: None,
            };
        }
        let mut pairs = Vec::new();
        let bodies = self.model.bodies().len();
        let (all, need) = (vec![true; bodies], vec![f64::INFINITY; bodies]);
        self.body_clearances(q, exempt, &all, &need, &mut Scratch::default(), &mut clear, &mut pairs);
        let nearest = clear
            .iter()
            .chain(&pairs)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map_or(Nearest::Nothing, |c| c.1);
        match nearest {
            Nearest::Obstacle(ci, oi) => Hit {
                obstacle: Some(oi),
                body: self.capsules[ci].body,
                capsule: ci,
                other_capsule: None,
            },
            Nearest::Pair(i, j) => Hit {
                obstacle: None,
                body: self.capsules[i].body,
                capsule: i,
                other_capsule: Some(j),
            },
            Nearest::Nothing => Hit {
                obstacle: None,
                body: 0,
                capsule: usize::MAX,
                other_capsule: None,
            },
        }
    }

    /// The planners' acceptance check of a motion: the sampled check first
    /// (cheap rejection, coarse to fine as [`Scene::trajectory_collides`]),
    /// then certification. `Some(t_s)`: a sampled collision, or where
    /// certification refused the motion; `None`: the motion is certified free.
    pub fn motion_blocked(&self, traj: &Trajectory, exempt: Option<&Exemption>) -> Option<f64> {
        self.trajectory_collides(traj, exempt)
            .or_else(|| self.certify_trajectory(traj, exempt).err())
    }

    /// [`Scene::motion_blocked`] with the configuration and the hit: the
    /// first sampled collision, else the refusal's time, configuration and
    /// the body-obstacle pair (or self pair) nearest there.
    pub fn check_motion(&self, traj: &Trajectory, exempt: Option<&Exemption>) -> Option<(f64, Vec<f64>, Hit)> {
        if let Some(hit) = self.check_trajectory(traj, exempt) {
            return Some(hit);
        }
        let t = self.certify_trajectory(traj, exempt).err()?;
        let q = traj.eval(t);
        let hit = self.nearest_hit(&q, exempt);
        Some((t, q, hit))
    }

    /// Certifies the straight joint move `qa -> qb` (its path parameter as
    /// time, see [`Scene::certify_trajectory`]) with refusal at clearances
    /// under `resolution_m`: `Ok(evaluations)` or `Err(fraction)`. Any
    /// timing of the move along the same line inherits the verdict.
    pub fn certify_segment(
        &self,
        qa: &[f64],
        qb: &[f64],
        exempt: Option<&Exemption>,
        resolution_m: f64,
    ) -> Result<usize, f64> {
        let line = Trajectory {
            joints: qa
                .iter()
                .zip(qb)
                .map(|(&q0, &q1)| crate::law::JointProfile {
                    knots_s: vec![0.0, 1.0],
                    pieces: vec![Piece::Hermite {
                        q0,
                        q1,
                        v0: q1 - q0,
                        v1: q1 - q0,
                    }],
                })
                .collect(),
        };
        self.certify_with(&line, exempt, resolution_m)
    }
}
