//! IK of a 6R chain given by its joint screws `(w_i, r_i)` (unit axis and a
//! point on it, zero configuration), for a target `H = e1(q1) ... e6(q6)`
//! (the flange pose times the inverse of its zero pose). Kinds, chosen from
//! the screws:
//!
//! - [`Kind6::Intersecting`]: axes 1 and 2 meet at S, axes 4-6 at the wrist
//!   centre C. |H C - S| depends on q3 only (subproblem 3), then q1, q2 by
//!   subproblem 2 and the wrist by subproblems 2 and 1: up to 8 solutions.
//!   The KUKA iiwa with q1 fixed is one; the Panda with q7 fixed is one
//!   read backwards.
//! - [`Kind6::ThreeParallel`] (UR type): axes 2-4 parallel to h, axes 5 and
//!   6 meet at P. Rotations about h keep h components, so q1 from h . (H P)
//!   (subproblem 4), q5 from h . (R w6) (subproblem 4), q6 and q2+q3+q4 by
//!   subproblem 1, q3 by subproblem 3, q2 by subproblem 1: up to 8.
//! - [`Kind6::Search`]: axes 4-6 meet at C, the arm is general. For each q1
//!   subproblem 3 gives q3 (two roots); what is left is the mismatch along
//!   axis 2, a function of q1 whose zeros are bracketed on a grid and
//!   bisected; then q2 by subproblem 1 and the wrist as above.
//!
//! Each solution records which root it took in each subproblem (its branch
//! flags) and whether the pose is singular (a family of solutions, of which
//! one representative is returned).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::PI;

use super::spherical::{meeting_point, parallel, wrist_angles};
use super::subproblems::{rot, sp1, sp2, sp3, sp4, wrap, Roots};
use super::types::Singularity;

/// Joint screws of a 6R chain (base frame, zero configuration).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Chain6 {
    pub(crate) w: [Vector3<f64>; 6],
    pub(crate) r: [Point3<f64>; 6],
}

/// Which closed form (or search) solves a chain, with its special points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Kind6 {
    /// Axes 1, 2 meet at `s`; axes 4-6 at `c`.
    Intersecting { s: Point3<f64>, c: Point3<f64> },
    /// Axes 2-4 parallel; axes 5, 6 meet at `p`.
    ThreeParallel { p: Point3<f64> },
    /// Axes 4-6 meet at `c`; 1-D search over q1.
    Search { c: Point3<f64> },
}

/// One geometric solution: angles in (-pi, pi], the root taken per subproblem (`true` = `-` root).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Geo6 {
    pub(crate) q: [f64; 6],
    pub(crate) shoulder: bool,
    pub(crate) elbow: bool,
    pub(crate) wrist: bool,
    pub(crate) root: u8,
    pub(crate) singular: Option<Singularity>,
}

/// Grid of the 1-D search over q1 (intervals per turn).
const SEARCH_GRID: usize = 96;

/// Screw motion `x -> r + R(w, q) (x - r)` as an isometry.
pub(crate) fn screw(w: &Vector3<f64>, r: &Point3<f64>, q: f64) -> Isometry3<f64> {
    let rq = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_unchecked(*w), q);
    Isometry3::from_parts(Translation3::from(r.coords - rq * r.coords), rq)
}

/// The point where two non-parallel axes meet, if they do (within 1e-9 m).
fn crossing(w: [&Vector3<f64>; 2], r: [&Point3<f64>; 2]) -> Option<Point3<f64>> {
    if parallel(w[0], w[1]) {
        return None;
    }
    meeting_point(&[*w[0], *w[1]], &[*r[0], *r[1]])
}

impl Chain6 {
    /// The chain read from the flange: `H^-1 = e6(-q6) ... e1(-q1)`, joint j' = 5 - j, same angles.
    pub(crate) fn reversed(&self) -> Chain6 {
        Chain6 {
            w: std::array::from_fn(|j| -self.w[5 - j]),
            r: std::array::from_fn(|j| self.r[5 - j]),
        }
    }

    /// The kind that solves this chain, if any.
    pub(crate) fn classify(&self) -> Option<Kind6> {
        let (w, r) = (&self.w, &self.r);
        let wrist = || {
            if parallel(&w[3], &w[4]) || parallel(&w[4], &w[5]) {
                return None;
            }
            meeting_point(&w[3..], &r[3..])
        };
        if let (Some(s), Some(c)) = (crossing([&w[0], &w[1]], [&r[0], &r[1]]), wrist()) {
            return Some(Kind6::Intersecting { s, c });
        }
        if parallel(&w[1], &w[2]) && parallel(&w[1], &w[3]) && !parallel(&w[0], &w[1]) && !parallel(&w[4], &w[1]) {
            if let Some(p) = crossing([&w[4], &w[5]], [&r[4], &r[5]]) {
                return Some(Kind6::ThreeParallel { p });
            }
        }
        wrist().map(|c| Kind6::Search { c })
    }

    /// Every geometric solution of `H`; `Err(miss)` (m) when there is none.
    pub(crate) fn solve(&self, kind: &Kind6, h: &Isometry3<f64>) -> Result<Vec<Geo6>, f64> {
        let mut out = Vec::with_capacity(8);
        let mut miss = f64::INFINITY;
        match *kind {
            Kind6::Intersecting { s, c } => self.intersecting(s, c, h, &mut out, &mut miss),
            Kind6::ThreeParallel { p } => self.three_parallel(p, h, &mut out, &mut miss),
            Kind6::Search { c } => self.search(c, h, &mut out, &mut miss),
        }
        if out.is_empty() {
            Err(if miss.is_finite() { miss } else { 0.0 })
        } else {
            Ok(out)
        }
    }

    /// Wrist joints 4-6 after the arm rotation `r123`, pushed with the arm's angles and flags.
    fn push_wrist(&self, arm: [f64; 3], flags: (bool, bool, u8, bool), h: &Isometry3<f64>, out: &mut Vec<Geo6>) {
        let w = &self.w;
        let r123 = rot(&w[0], arm[0]) * rot(&w[1], arm[1]) * rot(&w[2], arm[2]);
        let rw = r123.inverse() * h.rotation.to_rotation_matrix();
        let Some((sols, degenerate)) = wrist_angles(&[w[3], w[4], w[5]], &rw) else {
            return;
        };
        let (shoulder, elbow, root, shoulder_singular) = flags;
        for (wr, minus) in sols {
            out.push(Geo6 {
                q: [wrap(arm[0]), wrap(arm[1]), wrap(arm[2]), wr[0], wr[1], wr[2]],
                shoulder,
                elbow,
                wrist: minus,
                root,
                singular: if shoulder_singular {
                    Some(Singularity::Shoulder)
                } else if degenerate {
                    Some(Singularity::Wrist)
                } else {
                    None
                },
            });
        }
    }

    fn intersecting(&self, s: Point3<f64>, c: Point3<f64>, h: &Isometry3<f64>, out: &mut Vec<Geo6>, miss: &mut f64) {
        let (w, r) = (&self.w, &self.r);
        let hc = h * c;
        let v = hc - s;
        let roots = match sp3(&w[2], &(c - r[2]), &(s - r[2]), v.norm()) {
            Ok(roots) => roots,
            Err(m) => {
                *miss = miss.min(m);
                return;
            }
        };
        for (q3, elbow) in roots.each() {
            let u = r[2] + rot(&w[2], q3) * (c - r[2]) - s;
            match sp2(&w[0], &w[1], &u, &v) {
                Ok((sols, degenerate)) => {
                    for (q1, q2, shoulder) in sols {
                        self.push_wrist([q1, q2, q3], (shoulder, elbow, 0, degenerate), h, out);
                    }
                }
                Err(m) => *miss = miss.min(m),
            }
        }
    }

    fn three_parallel(&self, p: Point3<f64>, h: &Isometry3<f64>, out: &mut Vec<Geo6>, miss: &mut f64) {
        let (w, r) = (&self.w, &self.r);
        let axis = w[1];
        let sign = [
            w[1].dot(&axis).signum(),
            w[2].dot(&axis).signum(),
            w[3].dot(&axis).signum(),
        ];
        let hp = h * p;
        let rh = h.rotation.to_rotation_matrix();
        let q1s = match sp4(&axis, &w[0], &(hp - r[0]), axis.dot(&(p - r[0]))) {
            Ok(roots) => roots,
            Err(m) => {
                *miss = miss.min(m);
                return;
            }
        };
        let xp = {
            let t = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
            axis.cross(&t).normalize()
        };
        for (t1, shoulder) in q1s.each() {
            let q1 = -t1;
            let r1 = rot(&w[0], q1);
            let shoulder_singular = (hp - r[0]).cross(&w[0]).norm() < 1e-9;
            let a = r1.inverse() * rh;
            let q5s = match sp4(&axis, &w[4], &w[5], axis.dot(&(a * w[5]))) {
                Ok(roots) => roots,
                Err(m) => {
                    *miss = miss.min(m);
                    continue;
                }
            };
            let y = r[0] + r1.inverse() * (hp - r[0]);
            // Axis 6 parallel to the three: only q2 + q3 + q4 + q6 is fixed.
            let wrist_singular = axis.cross(&(a * w[5])).norm() < 1e-9;
            for (q5, wrist) in q5s.each() {
                let r5 = rot(&w[4], q5);
                let h5 = r5.inverse() * axis;
                let q6 = sp1(&w[5], &(a.inverse() * axis), &h5);
                let rest = a * rot(&w[5], q6).inverse() * r5.inverse();
                let phi = sp1(&axis, &xp, &(rest * xp));
                let z = y - rot(&axis, phi) * (p - r[3]);
                let roots = match sp3(&w[2], &(r[3] - r[2]), &(r[1] - r[2]), (z - r[1]).norm()) {
                    Ok(roots) => roots,
                    Err(m) => {
                        *miss = miss.min(m);
                        continue;
                    }
                };
                for (q3, elbow) in roots.each() {
                    let e3 = r[2] + rot(&w[2], q3) * (r[3] - r[2]);
                    let q2 = sp1(&w[1], &(e3 - r[1]), &(z - r[1]));
                    let q4 = sign[2] * (phi - sign[0] * q2 - sign[1] * q3);
                    out.push(Geo6 {
                        q: [wrap(q1), wrap(q2), wrap(q3), wrap(q4), wrap(q5), wrap(q6)],
                        shoulder,
                        elbow,
                        wrist,
                        root: 0,
                        singular: if shoulder_singular {
                            Some(Singularity::Shoulder)
                        } else if wrist_singular {
                            Some(Singularity::Wrist)
                        } else {
                            None
                        },
                    });
                }
            }
        }
    }

    /// q3 (root `minus`) for a given q1 and the mismatch along axis 2 that q2 cannot fix.
    fn residual(&self, c: &Point3<f64>, hc: &Point3<f64>, q1: f64, minus: bool) -> Option<(f64, f64)> {
        let (w, r) = (&self.w, &self.r);
        let y = r[0] + rot(&w[0], -q1) * (hc - r[0]);
        let q3 = match sp3(&w[2], &(c - r[2]), &(r[1] - r[2]), (y - r[1]).norm()).ok()? {
            Roots::One(a) => a,
            Roots::Two(a, b) => {
                if minus {
                    b
                } else {
                    a
                }
            }
        };
        let e3 = r[2] + rot(&w[2], q3) * (c - r[2]);
        Some((w[1].dot(&(e3 - y)), q3))
    }

    fn search(&self, c: Point3<f64>, h: &Isometry3<f64>, out: &mut Vec<Geo6>, miss: &mut f64) {
        let hc = h * c;
        let step = 2.0 * PI / SEARCH_GRID as f64;
        for elbow in [false, true] {
            let f = |q1: f64| self.residual(&c, &hc, q1, elbow).map(|(f, _)| f);
            // Grid points, plus the ends of the intervals where subproblem 3 has a solution: there
            // the two elbow roots meet, and zeros may sit between such an end and the next point.
            let mut points: Vec<(f64, Option<f64>)> = Vec::with_capacity(SEARCH_GRID + 8);
            let mut prev = (-PI, f(-PI));
            points.push(prev);
            for k in 1..=SEARCH_GRID {
                let x = -PI + k as f64 * step;
                let next = (x, f(x));
                if prev.1.is_some() != next.1.is_some() {
                    let (mut lo, mut hi) = if prev.1.is_some() { (prev.0, x) } else { (x, prev.0) };
                    for _ in 0..60 {
                        let m = 0.5 * (lo + hi);
                        if f(m).is_some() {
                            lo = m;
                        } else {
                            hi = m;
                        }
                    }
                    // Near an end the roots split like a square root: sample it densely there.
                    let toward = if prev.1.is_some() { prev.0 } else { x };
                    for t in [0.0, 1e-9, 1e-7, 1e-5, 1e-3, 0.01, 0.03, 0.1, 0.3, 0.6] {
                        let p = lo + (toward - lo) * t;
                        points.push((p, f(p)));
                    }
                }
                points.push(next);
                prev = next;
            }
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            // Two zeros close together leave no sign change between grid points: where |f| has a
            // local minimum, find the extremum of f; past zero it splits the interval, at zero
            // (within round-off) it is a double root.
            let mut tangent = Vec::new();
            let mut extra = Vec::new();
            for t in points.windows(3) {
                let (Some(f0), Some(f1), Some(f2)) = (t[0].1, t[1].1, t[2].1) else {
                    continue;
                };
                if (f0 < 0.0) != (f1 < 0.0) || (f1 < 0.0) != (f2 < 0.0) || f1.abs() > f0.abs() || f1.abs() > f2.abs() {
                    continue;
                }
                let sign = f1.signum();
                let (x, fx) = golden_min(&|x| f(x).map(|v| sign * v), t[0].0, t[2].0, 60);
                if fx <= 0.0 {
                    extra.push((x, Some(sign * fx)));
                } else if fx < 1e-12 {
                    tangent.push(x);
                }
            }
            points.extend(extra);
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut roots = tangent;
            for pair in points.windows(2) {
                let ((a, fa), (b, fb)) = (pair[0], pair[1]);
                let (Some(fa), Some(fb)) = (fa, fb) else { continue };
                *miss = miss.min(fa.abs()).min(fb.abs());
                // Half-open intervals [a, b): a zero on a grid point is counted once.
                if fa == 0.0 || (fa < 0.0) != (fb < 0.0) && fb != 0.0 {
                    roots.push(bisect(&f, a, b, fa));
                }
            }
            roots.sort_by(f64::total_cmp);
            let mut root = 0u8;
            for q1 in roots {
                if let Some((_, q3)) = self.residual(&c, &hc, q1, elbow) {
                    let y = self.r[0] + rot(&self.w[0], -q1) * (hc - self.r[0]);
                    let e3 = self.r[2] + rot(&self.w[2], q3) * (c - self.r[2]);
                    let q2 = sp1(&self.w[1], &(e3 - self.r[1]), &(y - self.r[1]));
                    self.push_wrist([q1, q2, q3], (false, elbow, root, false), h, out);
                    root += 1;
                }
            }
        }
    }
}

/// Minimum of `f` (one valley assumed, `None` = infinite) over [a, b] by golden-section search
/// in `iterations` steps: (x, f(x)).
pub(crate) fn golden_min(f: &dyn Fn(f64) -> Option<f64>, mut a: f64, mut b: f64, iterations: usize) -> (f64, f64) {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let value = |x: f64| f(x).unwrap_or(f64::INFINITY);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (value(c), value(d));
    for _ in 0..iterations {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = value(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = value(d);
        }
    }
    if fc < fd {
        (c, fc)
    } else {
        (d, fd)
    }
}

/// Zero of `f` in [a, b] with f(a) = fa on one side of it (bisection to round-off).
fn bisect(f: &dyn Fn(f64) -> Option<f64>, mut a: f64, mut b: f64, mut fa: f64) -> f64 {
    if fa == 0.0 {
        return a;
    }
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        match f(m) {
            Some(0.0) => return m,
            Some(fm) if (fm < 0.0) == (fa < 0.0) => {
                a = m;
                fa = fm;
            }
            _ => b = m,
        }
    }
    0.5 * (a + b)
}
