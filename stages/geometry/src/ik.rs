//! Inverse kinematics.
//!
//! - Closed form for 6R arms whose axes 2 and 3 are parallel, axis 1 is not
//!   parallel to them, and axes 4-6 meet in a wrist centre (spherical wrist:
//!   Viper, KUKA, ABB, FANUC). The model's zero configuration gives the joint
//!   screws (product of exponentials), and the Paden-Kahan subproblems
//!   solve it: q1 puts the wrist centre in the plane that joints 2-3 move it
//!   in; q3 from the shoulder-wrist distance (subproblem 3); q2 by one
//!   rotation (subproblem 1); q4, q5 by two rotations (subproblem 2); q6 by
//!   subproblem 1. Up to 8 geometric branches, each labelled
//!   shoulder/elbow/wrist by [`branch_of`], then multi-turn copies
//!   (q + 2 pi k) inside the joint limits, then limit filtering.
//! - Wrist-centre IK (joints 1-3 only, thesis 3.3.1): the graph method's via
//!   points are wrist-centre positions.
//! - Numeric IK (damped least squares with Levenberg-Marquardt damping,
//!   seeded random restarts) for every other chain (7-axis arms, UR5e).
//!
//! An unreachable pose is a typed [`Unreachable`] with the distance by which
//! it is out of reach, not an error string.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Unit, UnitQuaternion, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::fk::{fk_unchecked, jacobian_at};
use crate::model::{Motion, RobotModel};

/// Shoulder flag: wrist centre in front of or behind the first axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Shoulder {
    /// Wrist centre on the arm's forward side of axis 1.
    Front,
    /// Wrist centre behind axis 1 (the arm reaches over backwards).
    Back,
}

/// Elbow flag, relative to the line shoulder -> wrist centre.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Elbow {
    /// Elbow above the shoulder-wrist line.
    Up,
    /// Elbow below it.
    Down,
}

/// Wrist flag: sign of the angle between axes 4 and 6 about axis 5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Wrist {
    /// The side that positive q5 reaches from the model's zero wrist.
    NoFlip,
    /// The other side.
    Flip,
}

/// Configuration label of a 6R spherical-wrist arm; follow it along a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Branch {
    /// Shoulder flag.
    pub shoulder: Shoulder,
    /// Elbow flag.
    pub elbow: Elbow,
    /// Wrist flag.
    pub wrist: Wrist,
    /// Whole turns k of each joint relative to the 2 pi window centred on its range:
    /// k = floor((q - mid + pi) / 2 pi), mid = (min + max) / 2; 0 for joints spanning at most 2 pi.
    pub turns: [i8; 6],
}

impl std::fmt::Display for Branch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = match self.shoulder {
            Shoulder::Front => "front",
            Shoulder::Back => "back",
        };
        let e = match self.elbow {
            Elbow::Up => "up",
            Elbow::Down => "down",
        };
        let w = match self.wrist {
            Wrist::NoFlip => "noflip",
            Wrist::Flip => "flip",
        };
        write!(f, "{s}/{e}/{w}")?;
        for (j, k) in self.turns.iter().enumerate() {
            if *k != 0 {
                write!(f, "/j{}{:+}", j + 1, k)?;
            }
        }
        Ok(())
    }
}

/// One IK solution.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IkSolution {
    /// Joint values (rad), inside the limits.
    pub joints: Vec<f64>,
    /// Branch label (closed-form models); `None` for numeric solutions.
    pub branch: Option<Branch>,
}

/// Why a pose has no solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum UnreachableCause {
    /// The wrist centre (or TCP) is outside the workspace.
    OutOfReach,
    /// Geometric solutions exist, but each violates a joint limit; the smallest violation.
    JointLimits {
        /// Joint index whose limit is violated.
        joint: usize,
        /// Smallest violation over the geometric solutions (rad).
        by_rad: f64,
    },
    /// Numeric IK did not converge from any restart.
    NoConvergence,
}

/// A pose out of reach: the distance by which it misses (m) and the cause.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Unreachable {
    /// Distance out of reach (m) (0 for joint-limit causes).
    pub by_m: f64,
    /// Cause.
    pub cause: UnreachableCause,
}

/// Solution of the first three joints for a wrist-centre target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArmSolution {
    /// q1, q2, q3 (rad).
    pub joints: [f64; 3],
    /// Shoulder flag.
    pub shoulder: Shoulder,
    /// Elbow flag.
    pub elbow: Elbow,
}

/// Parameters of the numeric IK.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct NumericIkParams {
    /// Seed of the random restarts.
    pub seed: u64,
    /// Number of starts (the first is the initial guess when one is given).
    pub restarts: usize,
    /// Iterations per start.
    pub max_iters: usize,
    /// Position tolerance (m).
    pub tol_m: f64,
    /// Orientation tolerance (rad).
    pub tol_rad: f64,
}

impl Default for NumericIkParams {
    fn default() -> Self {
        NumericIkParams {
            seed: 0,
            restarts: 24,
            max_iters: 300,
            tol_m: 1e-10,
            tol_rad: 1e-10,
        }
    }
}

/// Screw data of a closed-form arm, derived once from the zero configuration (base frame).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ClosedForm {
    w: [Vector3<f64>; 6],
    r: [Point3<f64>; 6],
    base_from_flange0: Isometry3<f64>,
    wrist_in_flange: Point3<f64>,
    wrist0: Point3<f64>,
    forward0: Vector3<f64>,
    up: Vector3<f64>,
    wrist_sign: f64,
}

fn rot(w: &Vector3<f64>, angle: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Unit::new_unchecked(*w), angle)
}

/// Angle that rotates u onto v about unit w (both projected onto the plane normal to w).
fn sp1(w: &Vector3<f64>, u: &Vector3<f64>, v: &Vector3<f64>) -> f64 {
    let up = u - w * w.dot(u);
    let vp = v - w * w.dot(v);
    w.dot(&up.cross(&vp)).atan2(up.dot(&vp))
}

fn wrap(a: f64) -> f64 {
    let mut x = a % (2.0 * PI);
    if x <= -PI {
        x += 2.0 * PI;
    } else if x > PI {
        x -= 2.0 * PI;
    }
    x
}

impl ClosedForm {
    pub(crate) fn derive(model: &RobotModel) -> Option<ClosedForm> {
        if model.dof() != 6 || model.joints.iter().any(|j| j.prismatic) {
            return None;
        }
        let path = crate::fk::path_to(model, model.flange);
        let moving: Vec<usize> = path
            .iter()
            .copied()
            .filter(|k| model.bodies[*k].joint().is_some())
            .collect();
        if moving.len() != 6 {
            return None;
        }
        let q0 = [0.0; 6];
        let base = model.world_from_base.inverse();
        let fk0 = fk_unchecked(model, &q0);
        let axes = crate::fk::joint_axes(model, &fk0);
        let mut w = [Vector3::zeros(); 6];
        let mut r = [Point3::origin(); 6];
        for (i, k) in moving.iter().enumerate() {
            let (axis, point, scale, joint, _) = axes[*k]?;
            if joint != i || (scale.abs() - 1.0).abs() > 1e-12 {
                return None;
            }
            if !matches!(model.bodies[*k].motion, Motion::Revolute { .. }) {
                return None;
            }
            w[i] = (base.rotation * axis * scale).normalize();
            r[i] = base * point;
        }
        let par = |a: &Vector3<f64>, b: &Vector3<f64>| a.cross(b).norm() < 1e-9;
        if !par(&w[1], &w[2]) || par(&w[0], &w[1]) || par(&w[3], &w[4]) || par(&w[4], &w[5]) {
            return None;
        }
        let mut a = Matrix3::zeros();
        let mut b = Vector3::zeros();
        for i in 3..6 {
            let p = Matrix3::identity() - w[i] * w[i].transpose();
            a += p;
            b += p * r[i].coords;
        }
        let centre = Point3::from(a.try_inverse()? * b);
        for i in 3..6 {
            let d = centre - r[i];
            if (d - w[i] * w[i].dot(&d)).norm() > 1e-9 {
                return None;
            }
        }
        let base_from_flange0 = base * fk0.world_from_flange;
        let mut forward0 = w[1].cross(&w[0]).normalize();
        if (centre - r[0]).dot(&forward0) < 0.0 {
            forward0 = -forward0;
        }
        let up = if w[0].z < 0.0 { -w[0] } else { w[0] };
        let mut cf = ClosedForm {
            w,
            r,
            base_from_flange0,
            wrist_in_flange: base_from_flange0.inverse() * centre,
            wrist0: centre,
            forward0,
            up,
            wrist_sign: 1.0,
        };
        let s = cf.wrist_measure(&[0.0, 0.0, 0.0, 0.0, 0.5, 0.0]);
        cf.wrist_sign = if s < 0.0 { -1.0 } else { 1.0 };
        Some(cf)
    }

    fn wrist_measure(&self, q: &[f64]) -> f64 {
        let r123 = rot(&self.w[0], q[0]) * rot(&self.w[1], q[1]) * rot(&self.w[2], q[2]);
        let r4 = r123 * rot(&self.w[3], q[3]);
        let r5 = r4 * rot(&self.w[4], q[4]);
        let w4 = r123 * self.w[3];
        let w5 = r4 * self.w[4];
        let w6 = r5 * self.w[5];
        w4.cross(&w6).dot(&w5)
    }

    fn arm_labels(&self, q: &[f64]) -> (Shoulder, Elbow) {
        let r1 = rot(&self.w[0], q[0]);
        let o = self.r[0];
        let r2 = o + r1 * (self.r[1] - o);
        // e1 e2 applied to r3: rotate about axis 2 (through r2 at q=0), then axis 1.
        let r3_after2 = self.r[1] + rot(&self.w[1], q[1]) * (self.r[2] - self.r[1]);
        let r3 = o + r1 * (r3_after2 - o);
        let pw = self.wrist_point(&r1, q);
        let f = r1 * self.forward0;
        let shoulder = if (pw - o).dot(&f) >= 0.0 {
            Shoulder::Front
        } else {
            Shoulder::Back
        };
        let f_arm = if shoulder == Shoulder::Front { f } else { -f };
        let s = (r3 - r2).cross(&(pw - r3)).dot(&f_arm.cross(&self.up));
        let elbow = if s < 0.0 { Elbow::Up } else { Elbow::Down };
        (shoulder, elbow)
    }

    fn wrist_point(&self, r1: &Rotation3<f64>, q: &[f64]) -> Point3<f64> {
        let p3 = self.r[2] + rot(&self.w[2], q[2]) * (self.wrist0 - self.r[2]);
        let p2 = self.r[1] + rot(&self.w[1], q[1]) * (p3 - self.r[1]);
        self.r[0] + r1 * (p2 - self.r[0])
    }

    /// Arm joints (q1..q3) placing the wrist centre at `pw` (base frame); geometric, no limits.
    fn arm(&self, pw: &Point3<f64>) -> Result<Vec<[f64; 3]>, f64> {
        let (w1, w2, w3) = (self.w[0], self.w[1], self.w[2]);
        let v = pw - self.r[0];
        let n_par = w1 * w1.dot(&w2);
        let n_perp = w2 - n_par;
        let scale = n_perp.norm();
        let a = v.dot(&n_perp);
        let b = v.dot(&w1.cross(&n_perp));
        let c = (self.wrist0 - self.r[0]).dot(&w2) - v.dot(&n_par);
        let rho = a.hypot(b);
        let q1s: Vec<f64> = if rho < 1e-12 {
            if c.abs() > 1e-9 {
                return Err((c.abs() - rho) / scale);
            }
            vec![0.0]
        } else {
            let ratio = c / rho;
            if ratio.abs() > 1.0 + 1e-12 {
                return Err((c.abs() - rho) / scale);
            }
            let phi = b.atan2(a);
            let beta = ratio.clamp(-1.0, 1.0).acos();
            vec![phi + beta, phi - beta]
        };
        let mut out = Vec::with_capacity(4);
        let mut deficit = f64::INFINITY;
        for q1 in q1s {
            let x = self.r[0] + rot(&w1, -q1) * v;
            let delta = (x - self.r[1]).norm();
            let u = self.wrist0 - self.r[2];
            let vv = self.r[1] - self.r[2];
            let up = u - w3 * w3.dot(&u);
            let vp = vv - w3 * w3.dot(&vv);
            let axial = w3.dot(&(u - vv));
            let d2 = delta * delta - axial * axial;
            let dp = d2.max(0.0).sqrt();
            let (nu, nv) = (up.norm(), vp.norm());
            if nu < 1e-12 || nv < 1e-12 {
                continue;
            }
            let k = (nu * nu + nv * nv - dp * dp) / (2.0 * nu * nv);
            if k.abs() > 1.0 + 1e-12 {
                let miss = if k < -1.0 { dp - (nu + nv) } else { (nu - nv).abs() - dp };
                deficit = deficit.min(miss.max(0.0));
                continue;
            }
            let theta0 = w3.dot(&up.cross(&vp)).atan2(up.dot(&vp));
            let gamma = k.clamp(-1.0, 1.0).acos();
            let mut q3s = vec![theta0 + gamma];
            if gamma > 1e-12 {
                q3s.push(theta0 - gamma);
            }
            for q3 in q3s {
                let p3 = self.r[2] + rot(&w3, q3) * u;
                let q2 = sp1(&w2, &(p3 - self.r[1]), &(x - self.r[1]));
                out.push([wrap(q1), wrap(q2), wrap(q3)]);
            }
        }
        if out.is_empty() {
            Err(if deficit.is_finite() { deficit } else { 0.0 })
        } else {
            Ok(out)
        }
    }

    /// Wrist joints (q4..q6) for a given arm and target flange rotation (base frame).
    fn wrist(&self, arm: &[f64; 3], target: &Rotation3<f64>) -> Vec<[f64; 3]> {
        let r123 = rot(&self.w[0], arm[0]) * rot(&self.w[1], arm[1]) * rot(&self.w[2], arm[2]);
        let rw = r123.inverse() * target * self.base_from_flange0.rotation.to_rotation_matrix().inverse();
        let (w4, w5, w6) = (self.w[3], self.w[4], self.w[5]);
        let u = w6;
        let tgt = rw * w6;
        let c45 = w4.dot(&w5);
        let den = c45 * c45 - 1.0;
        let alpha = (c45 * w5.dot(&u) - w4.dot(&tgt)) / den;
        let beta = (c45 * w4.dot(&tgt) - w5.dot(&u)) / den;
        let cr = w4.cross(&w5);
        let g2 = (u.norm_squared() - alpha * alpha - beta * beta - 2.0 * alpha * beta * c45) / cr.norm_squared();
        if g2 < -1e-9 {
            return Vec::new();
        }
        let g = g2.max(0.0).sqrt();
        let mut gs = vec![g];
        if g > 1e-12 {
            gs.push(-g);
        }
        let perp = {
            let h = if w6.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
            w6.cross(&h).normalize()
        };
        gs.into_iter()
            .map(|gamma| {
                let z = w4 * alpha + w5 * beta + cr * gamma;
                let q5 = sp1(&w5, &u, &z);
                let q4 = sp1(&w4, &z, &tgt);
                let r45 = rot(&w4, q4) * rot(&w5, q5);
                let y = r45.inverse() * rw * perp;
                let q6 = sp1(&w6, &perp, &y);
                [wrap(q4), wrap(q5), wrap(q6)]
            })
            .collect()
    }
}

/// Wrist centre (world) of the arm when its tool is at `world_from_tool`; `None` without a spherical wrist.
pub fn wrist_centre(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Option<Point3<f64>> {
    let cf = model.closed_form.as_ref()?;
    Some(world_from_tool * (model.flange_from_tool.inverse() * cf.wrist_in_flange))
}

/// Wrist centre expressed in the tool frame (constant per model and tool).
pub fn wrist_centre_in_tool(model: &RobotModel) -> Option<Point3<f64>> {
    let cf = model.closed_form.as_ref()?;
    Some(model.flange_from_tool.inverse() * cf.wrist_in_flange)
}

/// Branch label of a configuration (closed-form models only). IK labels its solutions with this.
pub fn branch_of(model: &RobotModel, q: &[f64]) -> Option<Branch> {
    let cf = model.closed_form.as_ref()?;
    if q.len() != 6 {
        return None;
    }
    let (shoulder, elbow) = cf.arm_labels(q);
    let wrist = if cf.wrist_measure(q) * cf.wrist_sign >= 0.0 {
        Wrist::NoFlip
    } else {
        Wrist::Flip
    };
    let mut turns = [0i8; 6];
    for ((t, v), j) in turns.iter_mut().zip(q).zip(&model.joints) {
        let mid = 0.5 * (j.limits[0] + j.limits[1]);
        *t = ((v - mid + PI) / (2.0 * PI)).floor() as i8;
    }
    Some(Branch {
        shoulder,
        elbow,
        wrist,
        turns,
    })
}

/// Copies of a geometric solution shifted by whole turns that fit the limits; else the smallest violation.
fn expand_turns(model: &RobotModel, base: &[f64], out: &mut Vec<Vec<f64>>) -> Option<(usize, f64)> {
    let mut options: Vec<Vec<f64>> = Vec::with_capacity(base.len());
    let mut worst: Option<(usize, f64)> = None;
    for (j, v) in base.iter().enumerate() {
        let [lo, hi] = model.joints[j].limits;
        let tol = 1e-9;
        let mut opts = Vec::new();
        let mut best_violation = f64::INFINITY;
        for k in -3i32..=3 {
            let c = v + 2.0 * PI * k as f64;
            if c >= lo - tol && c <= hi + tol {
                opts.push(c.clamp(lo, hi));
            } else {
                best_violation = best_violation.min((lo - c).max(c - hi));
            }
        }
        if opts.is_empty() {
            if worst.is_none_or(|(_, b)| best_violation < b) {
                worst = Some((j, best_violation));
            }
            return worst;
        }
        options.push(opts);
    }
    let mut idx = vec![0usize; options.len()];
    loop {
        out.push(idx.iter().enumerate().map(|(j, i)| options[j][*i]).collect());
        let mut j = 0;
        while j < idx.len() {
            idx[j] += 1;
            if idx[j] < options[j].len() {
                break;
            }
            idx[j] = 0;
            j += 1;
        }
        if j == idx.len() {
            return None;
        }
    }
}

/// A few damped Newton steps on a closed-form solution: near singular wrists the square root of
/// subproblem 2 costs half the digits; this restores them (accepted only while the error shrinks).
fn polish(model: &RobotModel, target: &Isometry3<f64>, q: &mut [f64; 6]) {
    let mut f = fk_unchecked(model, q);
    let mut e = twist_error(target, &f.world_from_tool);
    for _ in 0..4 {
        let tcp = Point3::from(f.world_from_tool.translation.vector);
        let jac = jacobian_at(model, &f, model.flange, &tcp);
        // Pseudo-inverse with a cutoff: at the singular wrist J loses a rank and plain damping would
        // amplify round-off along the lost direction.
        let Ok(pinv) = jac.pseudo_inverse(1e-9) else {
            return;
        };
        let dq = pinv * e;
        let trial: [f64; 6] = std::array::from_fn(|i| q[i] + dq[i]);
        let ft = fk_unchecked(model, &trial);
        let et = twist_error(target, &ft.world_from_tool);
        if et.norm() >= e.norm() {
            return;
        }
        *q = trial;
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

/// All IK solutions of a tool pose: closed form when the model has one, else [`solve_numeric`] with defaults.
///
/// # Performance
/// Closed form: 8 geometric branches, each checked by one FK (a few microseconds per pose).
pub fn solve(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Result<Vec<IkSolution>, Unreachable> {
    if model.closed_form.is_some() {
        solve_closed_form(model, world_from_tool)
    } else {
        solve_numeric(model, world_from_tool, None, &NumericIkParams::default())
    }
}

/// Closed-form IK (see module docs); `Unreachable` with `OutOfReach` if the model has no closed form.
pub fn solve_closed_form(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Result<Vec<IkSolution>, Unreachable> {
    let Some(cf) = model.closed_form.as_ref() else {
        return Err(Unreachable {
            by_m: f64::INFINITY,
            cause: UnreachableCause::NoConvergence,
        });
    };
    let base_from_flange = model.world_from_base.inverse() * world_from_tool * model.flange_from_tool.inverse();
    let pw = base_from_flange * cf.wrist_in_flange;
    let arms = cf.arm(&pw).map_err(|by_m| Unreachable {
        by_m,
        cause: UnreachableCause::OutOfReach,
    })?;
    let target_rot = base_from_flange.rotation.to_rotation_matrix();
    let mut expanded = Vec::new();
    let mut worst_limit: Option<(usize, f64)> = None;
    let mut geometric = 0usize;
    for arm in &arms {
        for wr in cf.wrist(arm, &target_rot) {
            let mut q = [arm[0], arm[1], arm[2], wr[0], wr[1], wr[2]];
            let got = fk_unchecked(model, &q).world_from_tool;
            let (ep, er) = pose_error(&got, world_from_tool);
            if ep > 1e-7 || er > 1e-7 {
                continue;
            }
            if ep > 1e-13 || er > 1e-13 {
                polish(model, world_from_tool, &mut q);
            }
            geometric += 1;
            if let Some((j, v)) = expand_turns(model, &q, &mut expanded) {
                if worst_limit.is_none_or(|(_, b)| v < b) {
                    worst_limit = Some((j, v));
                }
            }
        }
    }
    if geometric == 0 {
        return Err(Unreachable {
            by_m: 0.0,
            cause: UnreachableCause::OutOfReach,
        });
    }
    let mut out: Vec<IkSolution> = Vec::with_capacity(expanded.len());
    for q in expanded {
        if out
            .iter()
            .any(|s| s.joints.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-9))
        {
            continue;
        }
        let branch = branch_of(model, &q);
        out.push(IkSolution { joints: q, branch });
    }
    if out.is_empty() {
        let (joint, by_rad) = worst_limit.unwrap_or((0, 0.0));
        return Err(Unreachable {
            by_m: 0.0,
            cause: UnreachableCause::JointLimits { joint, by_rad },
        });
    }
    Ok(out)
}

/// Wrist-centre IK: joints 1-3 placing the wrist centre at `world_wrist` (limits of J1-J3 applied, multi-turn copies included).
pub fn solve_wrist_centre(model: &RobotModel, world_wrist: &Point3<f64>) -> Result<Vec<ArmSolution>, Unreachable> {
    let Some(cf) = model.closed_form.as_ref() else {
        return Err(Unreachable {
            by_m: f64::INFINITY,
            cause: UnreachableCause::NoConvergence,
        });
    };
    let pw = model.world_from_base.inverse() * world_wrist;
    let arms = cf.arm(&pw).map_err(|by_m| Unreachable {
        by_m,
        cause: UnreachableCause::OutOfReach,
    })?;
    let mut out: Vec<ArmSolution> = Vec::new();
    let mut worst: Option<(usize, f64)> = None;
    for arm in arms {
        let mut opts: Vec<Vec<f64>> = Vec::new();
        let mut ok = true;
        for (j, v) in arm.iter().enumerate() {
            let [lo, hi] = model.joints[j].limits;
            let o: Vec<f64> = (-3i32..=3)
                .map(|k| v + 2.0 * PI * k as f64)
                .filter(|c| *c >= lo - 1e-9 && *c <= hi + 1e-9)
                .collect();
            if o.is_empty() {
                let viol = (-3i32..=3)
                    .map(|k| v + 2.0 * PI * k as f64)
                    .map(|c| (lo - c).max(c - hi))
                    .fold(f64::INFINITY, f64::min);
                if worst.is_none_or(|(_, b)| viol < b) {
                    worst = Some((j, viol));
                }
                ok = false;
                break;
            }
            opts.push(o);
        }
        if !ok {
            continue;
        }
        for a in &opts[0] {
            for b in &opts[1] {
                for c in &opts[2] {
                    let q = [*a, *b, *c, 0.0, 0.0, 0.0];
                    let (shoulder, elbow) = cf.arm_labels(&q);
                    out.push(ArmSolution {
                        joints: [*a, *b, *c],
                        shoulder,
                        elbow,
                    });
                }
            }
        }
    }
    if out.is_empty() {
        let (joint, by_rad) = worst.unwrap_or((0, 0.0));
        return Err(Unreachable {
            by_m: 0.0,
            cause: UnreachableCause::JointLimits { joint, by_rad },
        });
    }
    Ok(out)
}

fn twist_error(target: &Isometry3<f64>, current: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr: UnitQuaternion<f64> = target.rotation * current.rotation.inverse();
    let w = dr.scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, w.x, w.y, w.z)
}

/// Numeric IK by damped least squares (Levenberg-Marquardt damping) from `initial` and seeded random starts.
///
/// Returns every distinct converged solution (limits enforced by clamping), in the order found.
///
/// # Performance
/// About `restarts x iterations` FK + Jacobian evaluations (~1 us each); tens of milliseconds worst case.
pub fn solve_numeric(
    model: &RobotModel,
    world_from_tool: &Isometry3<f64>,
    initial: Option<&[f64]>,
    params: &NumericIkParams,
) -> Result<Vec<IkSolution>, Unreachable> {
    let n = model.dof();
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut found: Vec<Vec<f64>> = Vec::new();
    let mut best_residual = f64::INFINITY;
    let clamp = |q: &mut [f64]| {
        for (v, j) in q.iter_mut().zip(&model.joints) {
            *v = v.clamp(j.limits[0], j.limits[1]);
        }
    };
    for start in 0..params.restarts.max(1) {
        let mut q: Vec<f64> = match (start, initial) {
            (0, Some(init)) if init.len() == n => init.to_vec(),
            _ => model
                .joints
                .iter()
                .map(|j| {
                    let (lo, hi) = (j.limits[0].max(-2.0 * PI), j.limits[1].min(2.0 * PI));
                    rng.random_range(lo..=hi.max(lo))
                })
                .collect(),
        };
        clamp(&mut q);
        let mut lambda = 1e-2;
        let mut f = fk_unchecked(model, &q);
        let mut e = twist_error(world_from_tool, &f.world_from_tool);
        let mut cost = e.norm_squared();
        for _ in 0..params.max_iters {
            if e.fixed_rows::<3>(0).norm() < params.tol_m && e.fixed_rows::<3>(3).norm() < params.tol_rad {
                break;
            }
            let tcp = Point3::from(f.world_from_tool.translation.vector);
            let jac = jacobian_at(model, &f, model.flange, &tcp);
            let jjt = &jac * jac.transpose();
            let mut accepted = false;
            for _ in 0..8 {
                let damped = jjt + nalgebra::Matrix6::identity() * (lambda * lambda);
                let Some(chol) = damped.cholesky() else {
                    lambda *= 4.0;
                    continue;
                };
                let dq = jac.transpose() * chol.solve(&e);
                let mut trial: Vec<f64> = q.iter().zip(dq.iter()).map(|(a, b)| a + b).collect();
                clamp(&mut trial);
                let ft = fk_unchecked(model, &trial);
                let et = twist_error(world_from_tool, &ft.world_from_tool);
                let ct = et.norm_squared();
                if ct < cost {
                    q = trial;
                    f = ft;
                    e = et;
                    cost = ct;
                    lambda = (lambda * 0.3).max(1e-9);
                    accepted = true;
                    break;
                }
                lambda *= 4.0;
            }
            if !accepted {
                break;
            }
        }
        let ep = e.fixed_rows::<3>(0).norm();
        best_residual = best_residual.min(ep);
        let converged =
            ep < params.tol_m.max(1e-9) * 10.0 && e.fixed_rows::<3>(3).norm() < params.tol_rad.max(1e-9) * 10.0;
        if converged
            && !found
                .iter()
                .any(|s| s.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-6))
        {
            found.push(q);
        }
    }
    if found.is_empty() {
        return Err(Unreachable {
            by_m: best_residual,
            cause: UnreachableCause::NoConvergence,
        });
    }
    Ok(found
        .into_iter()
        .map(|joints| IkSolution {
            branch: branch_of(model, &joints),
            joints,
        })
        .collect())
}
