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
//!
//! Layout: this file the plan and the direct method; `entry` the entry times
//! of configurations over the net; `objective` the roadmap objective's state
//! and routes; `search` its candidates and the search with recomputation.
//!
//! Certification ([`Scene::motion_blocked`]): every move an objective
//! accepts is sampled, then certified; a refusal counts as a collision at
//! its time (the roadmap search bans the branch travelled then). A
//! `deferred()` objective judges by the sampled check alone, for a search
//! whose caller certifies the final motion and searches again with a
//! certifying objective when it is refused (`costs`): an incumbent that
//! certification would refuse only prunes candidates no faster than it, so
//! the deferred answer, once certified, is a certified motion, and the
//! certifying search's answer unless that one met a refusal on the way.
//! The pair's [`Verdicts`] carry over from the deferred search to the
//! certifying one: the refused final motion is not certified again, and
//! the last blocked motion names an infeasible pair's contact.

use crate::law::{move_time_s, point_to_point, Piece, Trajectory};
use crate::redundancy::{Candidate, PairObjective};
use crate::scene::{Config, Exemption, Scene};

mod entry;
mod objective;
mod search;

pub use objective::RoadmapObjective;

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

/// The exact bits of a trajectory (knots and pieces of every joint), as a map key.
fn trajectory_key(traj: &Trajectory) -> Vec<u64> {
    let mut key = Vec::new();
    for j in &traj.joints {
        key.push(j.knots_s.len() as u64);
        key.extend(j.knots_s.iter().map(|t| t.to_bits()));
        for p in &j.pieces {
            match *p {
                Piece::Hermite { q0, q1, v0, v1 } => {
                    key.extend([0, q0.to_bits(), q1.to_bits(), v0.to_bits(), v1.to_bits()])
                }
                Piece::Trapezoid { q0, q1, v_rad_s } => key.extend([1, q0.to_bits(), q1.to_bits(), v_rad_s.to_bits()]),
            }
        }
    }
    key
}

/// One pair's memory of certification verdicts (under the pair's
/// exemption), by the motion's exact bits (certification is
/// deterministic), and the last motion a search found blocked.
#[derive(Debug, Default)]
pub struct Verdicts {
    certified: entry::WordMap<Vec<u64>, Option<f64>>,
    last_blocked: Option<Trajectory>,
    /// Where the last motion judged by its verdict alone was hit, as a fraction of its duration.
    hit_fraction: Option<f64>,
}

impl Verdicts {
    /// Where `traj` is blocked, for a caller that reads only the part
    /// (`part_of` a time) of the motion hit: in the part of the sampled
    /// check's first collision ([`Scene::trajectory_collides_in`], testing
    /// first near `hint_s`), else, with `certify`, where certification
    /// refused it; `None` when free (certified, with `certify`).
    pub fn blocked_in(
        &mut self,
        scene: &Scene,
        traj: &Trajectory,
        exempt: &Exemption,
        certify: bool,
        part_of: impl Fn(f64) -> usize,
        hint_s: Option<f64>,
    ) -> Option<f64> {
        let sampled = scene.trajectory_collides_in(traj, Some(exempt), part_of, hint_s);
        self.blocked_after(scene, traj, exempt, certify, sampled)
    }

    /// Whether `traj` is blocked (as [`Verdicts::blocked_in`]): its sampled
    /// check tests first where the previous such motion was hit (the pair's
    /// blocked moves tend to hit the part at the same stage of the motion).
    pub fn is_blocked(&mut self, scene: &Scene, traj: &Trajectory, exempt: &Exemption, certify: bool) -> bool {
        let sampled = match self.hit_fraction {
            Some(f) => scene.trajectory_collides_from(traj, Some(exempt), f),
            None => scene.trajectory_collides(traj, Some(exempt)),
        };
        if let Some(t) = sampled {
            self.hit_fraction = Some(t / traj.duration_s());
        }
        self.blocked_after(scene, traj, exempt, certify, sampled).is_some()
    }

    /// Where a motion whose sampled check is known to be free is blocked
    /// (refused by certification, with `certify`).
    pub fn sampled_free_blocked_at(
        &mut self,
        scene: &Scene,
        traj: &Trajectory,
        exempt: &Exemption,
        certify: bool,
    ) -> Option<f64> {
        self.blocked_after(scene, traj, exempt, certify, None)
    }

    /// The verdict after the sampled check's `sampled`: certified when free, with `certify`.
    fn blocked_after(
        &mut self,
        scene: &Scene,
        traj: &Trajectory,
        exempt: &Exemption,
        certify: bool,
        sampled: Option<f64>,
    ) -> Option<f64> {
        let hit = sampled.or_else(|| {
            if certify {
                self.refused_at(scene, traj, exempt)
            } else {
                None
            }
        });
        if hit.is_some() {
            // Kept for the blocked-pair diagnostic; a clone only on a blocked check.
            match &mut self.last_blocked {
                Some(last) => last.copy_from(traj),
                None => self.last_blocked = Some(traj.clone()),
            }
        }
        hit
    }

    /// Where certification refuses `traj` (`None`: certified), certified once.
    pub fn refused_at(&mut self, scene: &Scene, traj: &Trajectory, exempt: &Exemption) -> Option<f64> {
        let key = trajectory_key(traj);
        *self
            .certified
            .entry(key)
            .or_insert_with(|| scene.certify_trajectory(traj, Some(exempt)).err())
    }

    /// The last motion a search of the pair found blocked (sampled or refused).
    pub fn last_blocked(&self) -> Option<&Trajectory> {
        self.last_blocked.as_ref()
    }
}

/// The least direct-move time plus half penalty over the branch pairs of
/// tasks `a` and `b` at angles `ta`, `tb`, s: a lower bound of every method's
/// time there, whether or not the move is free. A route over a net is never
/// faster: each joint's time is subadditive in its travel, so stopping at
/// nodes only adds.
fn least_direct_s(scene: &Scene, a: usize, b: usize, ta: f64, tb: f64) -> f64 {
    let (ca, cb) = (scene.task_configs(a, ta), scene.task_configs(b, tb));
    let mut least = f64::INFINITY;
    for x in ca.iter() {
        for y in cb.iter() {
            let t = move_time_s(scene.params.law, &scene.limits, &x.q, &y.q, 0..scene.dof());
            least = least.min(t + half_penalty_s(x, y));
        }
    }
    least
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
    certify: bool,
    verdicts: Verdicts,
}

impl<'s, 'a> DirectObjective<'s, 'a> {
    /// Objective for the move from task `a` to task `b`.
    pub fn new(scene: &'s Scene<'a>, a: usize, b: usize) -> Self {
        Self {
            scene,
            a,
            b,
            exempt: scene.exemption(a, b),
            certify: true,
            verdicts: Verdicts::default(),
        }
    }

    /// The same objective judging moves by the sampled check only: for a
    /// search whose final motion is certified afterwards (module doc).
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
        least_direct_s(self.scene, self.a, self.b, ta, tb)
    }
    fn evaluate(&mut self, ta: f64, tb: f64, _bound_s: f64) -> Option<Candidate<Plan>> {
        let (t, p, x, y) = self.best(ta, tb)?;
        let traj = point_to_point(self.scene.params.law, &self.scene.limits, &x.q, &y.q);
        let collides = self.verdicts.is_blocked(self.scene, &traj, &self.exempt, self.certify);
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
