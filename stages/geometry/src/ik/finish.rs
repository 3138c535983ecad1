//! From geometric solutions to the returned set: FK check, Newton polish,
//! duplicates removed, whole-turn copies inside the limits (`ik/turns.rs`),
//! labels, and the reason when nothing is left.

use nalgebra::{Isometry3, Point3};

use super::branch::branch_of;
use super::turns::Solutions;
use super::types::{Branch, Elbow, Shoulder, SolverKind, Unreachable, UnreachableCause, Wrist};
use super::{numeric, subproblems};
use crate::fk::{fk_unchecked, jacobian_at};
use crate::model::RobotModel;

/// A few Newton steps on a geometric solution (joint `frozen` kept): near singular poses the
/// square roots of the subproblems cost half the digits, and nearly parallel axes (URDF round-off)
/// a little more; this restores them (accepted only while the error shrinks).
pub(crate) fn polish(model: &RobotModel, target: &Isometry3<f64>, q: &mut [f64], frozen: Option<usize>) {
    let mut f = fk_unchecked(model, q);
    let mut e = numeric::twist_error(target, &f.world_from_tool);
    for _ in 0..4 {
        let tcp = Point3::from(f.world_from_tool.translation.vector);
        let mut jac = jacobian_at(model, &f, model.flange, &tcp);
        if let Some(j) = frozen {
            jac = jac.remove_column(j);
        }
        // A 6x6 LU solve while J is well conditioned; near a singular pose the pseudo-inverse with
        // a cutoff, as J loses a rank and a plain solve would amplify round-off along the lost
        // direction.
        let square = nalgebra::Matrix6::from_iterator(jac.iter().copied());
        let dq = match square.lu().solve(&e) {
            Some(dq) if dq.norm() < 1e3 * e.norm() => nalgebra::DVector::from_column_slice(dq.as_slice()),
            _ => {
                let Ok(pinv) = jac.pseudo_inverse(1e-9) else {
                    return;
                };
                pinv * e
            }
        };
        let mut trial = q.to_vec();
        let free = (0..q.len()).filter(|i| Some(*i) != frozen);
        for (i, d) in free.zip(dq.iter()) {
            trial[i] += d;
        }
        let ft = fk_unchecked(model, &trial);
        let et = numeric::twist_error(target, &ft.world_from_tool);
        if et.norm() >= e.norm() {
            return;
        }
        q.copy_from_slice(&trial);
        f = ft;
        e = et;
    }
}

fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation),
    )
}

/// The tool pose from the bodies on the flange path only (the check of each candidate).
fn tool_pose(model: &RobotModel, path: &[usize], q: &[f64]) -> Isometry3<f64> {
    let bodies = model.bodies();
    path.iter()
        .fold(model.world_from_base, |t, k| t * bodies[*k].parent_from_body(q))
        * model.flange_from_tool
}

/// FK error (m, rad) above which a geometric solution is polished: a tenth of the 1e-9 the
/// solutions promise, so URDF round-off (axes parallel or meeting to ~1e-10) costs no Newton steps.
const POLISH_ABOVE: f64 = 1e-10;

/// Tally of one solve: solutions, geometric ones found, smallest miss and limit violation.
pub(crate) struct Tally {
    pub(crate) out: Solutions,
    pub(crate) geometric: usize,
    pub(crate) miss: f64,
    pub(crate) limit: Option<(usize, f64)>,
}

impl Tally {
    pub(crate) fn new() -> Self {
        Tally {
            out: Solutions::default(),
            geometric: 0,
            miss: f64::INFINITY,
            limit: None,
        }
    }

    /// Checks, polishes and expands geometric candidates into solutions within the limits.
    pub(crate) fn add(
        &mut self,
        model: &RobotModel,
        target: &Isometry3<f64>,
        cands: Vec<(Vec<f64>, Option<Branch>)>,
        skip: Option<usize>,
    ) {
        let relabel = cands
            .iter()
            .any(|(_, b)| b.is_some_and(|b| b.kind == SolverKind::SphericalWrist));
        let mut kept: Vec<Vec<f64>> = Vec::with_capacity(cands.len());
        let path = crate::fk::path_to(model, model.flange);
        for (mut q, mut branch) in cands {
            let (ep, er) = pose_error(&tool_pose(model, &path, &q), target);
            if ep > 1e-7 || er > 1e-7 {
                continue;
            }
            if ep > POLISH_ABOVE || er > POLISH_ABOVE {
                polish(model, target, &mut q, skip);
            }
            if kept
                .iter()
                .any(|k| k.iter().zip(&q).all(|(a, b)| subproblems::wrap(a - b).abs() < 1e-9))
            {
                continue;
            }
            self.geometric += 1;
            if relabel {
                // The spherical-wrist labels come from the geometry of the final configuration.
                branch = branch_of(model, &q);
            }
            if let Some((j, v)) = self.out.push(model, &q, skip, branch) {
                if self.limit.is_none_or(|(_, b)| v < b) {
                    self.limit = Some((j, v));
                }
            }
            kept.push(q);
        }
    }

    pub(crate) fn finish(self) -> Result<Solutions, Unreachable> {
        if !self.out.is_empty() {
            return Ok(self.out);
        }
        Err(match (self.geometric, self.limit) {
            (g, Some((joint, by_rad))) if g > 0 => Unreachable {
                by_m: 0.0,
                cause: UnreachableCause::JointLimits { joint, by_rad },
            },
            _ => Unreachable {
                by_m: if self.miss.is_finite() { self.miss } else { 0.0 },
                cause: UnreachableCause::OutOfReach,
            },
        })
    }
}

/// A label the spherical-wrist candidates carry until [`Tally::add`] labels them from their geometry.
pub(crate) fn spherical_placeholder() -> Branch {
    Branch {
        shoulder: Shoulder::Front,
        elbow: Elbow::Up,
        wrist: Wrist::NoFlip,
        turns: [0; 6],
        kind: SolverKind::SphericalWrist,
        root: 0,
        redundant: None,
        singular: None,
    }
}
