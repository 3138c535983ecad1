//! Closed form for 6R arms whose axes 2 and 3 are parallel, axis 1 is not
//! parallel to them, and axes 4-6 meet in a wrist centre (Viper, KUKA, ABB,
//! FANUC): q1 puts the wrist centre in the plane that joints 2-3 move it in;
//! q3 from the shoulder-wrist distance (subproblem 3); q2 by one rotation
//! (subproblem 1); q4, q5 by two rotations (subproblem 2); q6 by
//! subproblem 1. Up to 8 geometric branches, labelled shoulder/elbow/wrist
//! from the configuration itself, so that a label can be followed along a
//! path. The same arm solves wrist-centre targets (joints 1-3, thesis 3.3.1).

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Vector3};

use super::subproblems::{rot, sp1, sp2, wrap};
use super::types::{Elbow, Shoulder, Singularity, Wrist};
use crate::fk::fk_unchecked;
use crate::plain::{Motion, PlainModel};

/// Screw data of the arm, derived once from the zero configuration (base frame).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SphericalArm {
    pub(crate) w: [Vector3<f64>; 6],
    pub(crate) r: [Point3<f64>; 6],
    pub(crate) base_from_flange0: Isometry3<f64>,
    pub(crate) wrist_in_flange: Point3<f64>,
    wrist0: Point3<f64>,
    forward0: Vector3<f64>,
    up: Vector3<f64>,
    wrist_sign: f64,
}

/// Joint axes, points on them, and the flange pose at zero, in the base frame.
pub(crate) type Screws = (Vec<Vector3<f64>>, Vec<Point3<f64>>, Isometry3<f64>);

/// Joint screws (unit axis, point, base frame, zero configuration) of the joints on the flange path,
/// when every one is revolute with scale +-1 and they are the joints 0..n in order.
pub(crate) fn screws(model: &PlainModel) -> Option<Screws> {
    if model.joints.iter().any(|j| j.prismatic) {
        return None;
    }
    let path = crate::fk::path_to(model, model.flange);
    let moving: Vec<usize> = path
        .iter()
        .copied()
        .filter(|k| model.bodies[*k].joint().is_some())
        .collect();
    if moving.len() != model.dof() {
        return None;
    }
    let q0 = vec![0.0; model.dof()];
    let base = model.world_from_base.inverse();
    let fk0 = fk_unchecked(model, &q0);
    let axes = crate::fk::joint_axes(model, &fk0);
    let mut w = Vec::with_capacity(moving.len());
    let mut r = Vec::with_capacity(moving.len());
    for (i, k) in moving.iter().enumerate() {
        let (axis, point, scale, joint, _) = axes[*k]?;
        if joint != i || (scale.abs() - 1.0).abs() > 1e-12 {
            return None;
        }
        if !matches!(model.bodies[*k].motion, Motion::Revolute { .. }) {
            return None;
        }
        w.push((base.rotation * axis * scale).normalize());
        r.push(base * point);
    }
    Some((w, r, base * fk0.world_from_flange))
}

/// The point where three axes meet, if they do (within 1e-9 m).
pub(crate) fn meeting_point(w: &[Vector3<f64>], r: &[Point3<f64>]) -> Option<Point3<f64>> {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for (wi, ri) in w.iter().zip(r) {
        let p = Matrix3::identity() - wi * wi.transpose();
        a += p;
        b += p * ri.coords;
    }
    let centre = Point3::from(a.try_inverse()? * b);
    w.iter()
        .zip(r)
        .all(|(wi, ri)| {
            let d = centre - ri;
            (d - wi * wi.dot(&d)).norm() <= 1e-9
        })
        .then_some(centre)
}

pub(crate) fn parallel(a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
    a.cross(b).norm() < 1e-9
}

impl SphericalArm {
    pub(crate) fn derive(model: &PlainModel) -> Option<SphericalArm> {
        if model.dof() != 6 {
            return None;
        }
        let (wv, rv, base_from_flange0) = screws(model)?;
        let w: [Vector3<f64>; 6] = wv.try_into().ok()?;
        let r: [Point3<f64>; 6] = rv.try_into().ok()?;
        if !parallel(&w[1], &w[2]) || parallel(&w[0], &w[1]) || parallel(&w[3], &w[4]) || parallel(&w[4], &w[5]) {
            return None;
        }
        let centre = meeting_point(&w[3..], &r[3..])?;
        let mut forward0 = w[1].cross(&w[0]).normalize();
        if (centre - r[0]).dot(&forward0) < 0.0 {
            forward0 = -forward0;
        }
        let up = if w[0].z < 0.0 { -w[0] } else { w[0] };
        let mut cf = SphericalArm {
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
        self.wrist_measure_from(&self.joint_rotations(q))
    }

    /// The rotations of joints 1-5 at `q`, each computed once for the labels that share them.
    fn joint_rotations(&self, q: &[f64]) -> [Rotation3<f64>; 5] {
        std::array::from_fn(|k| rot(&self.w[k], q[k]))
    }

    fn wrist_measure_from(&self, r: &[Rotation3<f64>; 5]) -> f64 {
        let r123 = r[0] * r[1] * r[2];
        let r4 = r123 * r[3];
        let r5 = r4 * r[4];
        let w4 = r123 * self.w[3];
        let w5 = r4 * self.w[4];
        let w6 = r5 * self.w[5];
        w4.cross(&w6).dot(&w5)
    }

    /// Shoulder, elbow and wrist flags and the singularity of a configuration.
    pub(crate) fn labels(&self, q: &[f64]) -> (Shoulder, Elbow, Wrist, Option<Singularity>) {
        let r = self.joint_rotations(q);
        let (shoulder, elbow, wrist_centre) = self.arm_labels_from(&r[0], &r[1], &r[2]);
        let m = self.wrist_measure_from(&r);
        let wrist = if m * self.wrist_sign >= 0.0 {
            Wrist::NoFlip
        } else {
            Wrist::Flip
        };
        let pw = wrist_centre - self.r[0];
        let singular = if (pw - self.w[0] * self.w[0].dot(&pw)).norm() < 1e-9 {
            Some(Singularity::Shoulder)
        } else if m.abs() < 1e-9 {
            Some(Singularity::Wrist)
        } else {
            None
        };
        (shoulder, elbow, wrist, singular)
    }

    pub(crate) fn arm_labels(&self, q: &[f64]) -> (Shoulder, Elbow) {
        let (shoulder, elbow, _) =
            self.arm_labels_from(&rot(&self.w[0], q[0]), &rot(&self.w[1], q[1]), &rot(&self.w[2], q[2]));
        (shoulder, elbow)
    }

    /// Shoulder and elbow flags and the wrist centre from the rotations of joints 1-3.
    fn arm_labels_from(
        &self,
        r1: &Rotation3<f64>,
        r2: &Rotation3<f64>,
        r3: &Rotation3<f64>,
    ) -> (Shoulder, Elbow, Point3<f64>) {
        let o = self.r[0];
        let p2 = o + r1 * (self.r[1] - o);
        // e1 e2 applied to r3: rotate about axis 2 (through r2 at q=0), then axis 1.
        let p3_after2 = self.r[1] + r2 * (self.r[2] - self.r[1]);
        let p3 = o + r1 * (p3_after2 - o);
        let pw = self.wrist_point(r1, r2, r3);
        let f = r1 * self.forward0;
        let shoulder = if (pw - o).dot(&f) >= 0.0 {
            Shoulder::Front
        } else {
            Shoulder::Back
        };
        let f_arm = if shoulder == Shoulder::Front { f } else { -f };
        let s = (p3 - p2).cross(&(pw - p3)).dot(&f_arm.cross(&self.up));
        let elbow = if s < 0.0 { Elbow::Up } else { Elbow::Down };
        (shoulder, elbow, pw)
    }

    fn wrist_point(&self, r1: &Rotation3<f64>, r2: &Rotation3<f64>, r3: &Rotation3<f64>) -> Point3<f64> {
        let p3 = self.r[2] + r3 * (self.wrist0 - self.r[2]);
        let p2 = self.r[1] + r2 * (p3 - self.r[1]);
        self.r[0] + r1 * (p2 - self.r[0])
    }

    /// Arm joints (q1..q3) placing the wrist centre at `pw` (base frame); geometric, no limits.
    pub(crate) fn arm(&self, pw: &Point3<f64>) -> Result<Vec<[f64; 3]>, f64> {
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
            // Wrist centre on axis 1 (shoulder singularity): every q1 works; q1 = 0 represents them.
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
    pub(crate) fn wrist(&self, arm: &[f64; 3], target: &Rotation3<f64>) -> Vec<[f64; 3]> {
        let r123 = rot(&self.w[0], arm[0]) * rot(&self.w[1], arm[1]) * rot(&self.w[2], arm[2]);
        let rw = r123.inverse() * target * self.base_from_flange0.rotation.to_rotation_matrix().inverse();
        wrist_angles(&[self.w[3], self.w[4], self.w[5]], &rw)
            .map(|(v, _)| v.into_iter().map(|(a, _)| a).collect())
            .unwrap_or_default()
    }
}

/// Wrist solutions (angles, `-` root taken) and whether the pose is wrist-singular.
type WristSolutions = (Vec<([f64; 3], bool)>, bool);

/// Angles of three axes through one point with `R(w0, a) R(w1, b) R(w2, c) = rw`: subproblem 2 for
/// (a, b), subproblem 1 for c. Each solution says whether it took the `-` root; the flag is true
/// at the singularity (axes 0 and 2 aligned: one representative of the family a + c).
pub(crate) fn wrist_angles(w: &[Vector3<f64>; 3], rw: &Rotation3<f64>) -> Option<WristSolutions> {
    let (sols, degenerate) = sp2(&w[0], &w[1], &w[2], &(rw * w[2])).ok()?;
    let h = if w[2].x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let perp = w[2].cross(&h).normalize();
    let out = sols
        .into_iter()
        .map(|(a, b, minus)| {
            let y = (rot(&w[0], a) * rot(&w[1], b)).inverse() * rw * perp;
            let c = sp1(&w[2], &perp, &y);
            ([wrap(a), wrap(b), wrap(c)], minus)
        })
        .collect();
    Some((out, degenerate))
}
