//! Paden-Kahan subproblems 1-4 in the form IK-Geo (Elias and Wen, 2022)
//! uses them: unit axes `k` through the origin, vectors relative to a point
//! on the axis, every solution returned (two for subproblems 2-4 in general,
//! one at a tangency), and the least-squares miss when there is none.

use nalgebra::{Rotation3, Unit, Vector3};
use std::f64::consts::PI;

/// Rotation by `angle` about the unit vector `w`.
pub(crate) fn rot(w: &Vector3<f64>, angle: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Unit::new_unchecked(*w), angle)
}

/// Angle in (-pi, pi].
pub(crate) fn wrap(a: f64) -> f64 {
    let mut x = a % (2.0 * PI);
    if x <= -PI {
        x += 2.0 * PI;
    } else if x > PI {
        x -= 2.0 * PI;
    }
    x
}

/// Subproblem 1: the angle that rotates `u` onto `v` about unit `w` (both projected onto the plane normal to `w`).
pub(crate) fn sp1(w: &Vector3<f64>, u: &Vector3<f64>, v: &Vector3<f64>) -> f64 {
    let up = u - w * w.dot(u);
    let vp = v - w * w.dot(v);
    w.dot(&up.cross(&vp)).atan2(up.dot(&vp))
}

/// Up to two angles: `centre +- acos(ratio)`, one at a tangency; `Err(miss)` when |ratio| > 1.
fn pair(centre: f64, ratio: f64, miss: f64) -> Result<Roots, f64> {
    if !ratio.is_finite() || ratio.abs() > 1.0 + 1e-12 {
        return Err(miss.max(0.0));
    }
    // At a tangency acos turns round-off in the ratio into ~1e-8 rad (and the other subproblems
    // are first-order sensitive there): roots that close are the one tangent root.
    if ratio.abs() >= 1.0 - 1e-13 {
        Ok(Roots::One(if ratio > 0.0 { centre } else { centre + PI }))
    } else {
        let gamma = ratio.acos();
        Ok(Roots::Two(centre + gamma, centre - gamma))
    }
}

/// Solutions of a one-angle subproblem: the `+` root first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Roots {
    /// A tangency (or a degenerate problem): one root.
    One(f64),
    /// Two roots, `+` then `-`.
    Two(f64, f64),
}

impl Roots {
    /// `(root, is_minus_root)` pairs.
    pub(crate) fn each(self) -> impl Iterator<Item = (f64, bool)> {
        let (a, b) = match self {
            Roots::One(a) => (a, None),
            Roots::Two(a, b) => (a, Some(b)),
        };
        std::iter::once((a, false)).chain(b.map(|b| (b, true)))
    }
}

/// Subproblem 3: angles with `|R(k, t) p1 - p2| = delta`; `Err(miss)` (m) when the circle never gets that far or near.
pub(crate) fn sp3(k: &Vector3<f64>, p1: &Vector3<f64>, p2: &Vector3<f64>, delta: f64) -> Result<Roots, f64> {
    let (a1, a2) = (k.dot(p1), k.dot(p2));
    let u1 = p1 - k * a1;
    let u2 = p2 - k * a2;
    let (n1, n2) = (u1.norm(), u2.norm());
    let axial = a1 - a2;
    let planar2 = delta * delta - axial * axial;
    let planar = planar2.max(0.0).sqrt();
    if n1 < 1e-12 || n2 < 1e-12 {
        // The distance does not depend on t: either every angle or none; the caller picks t = 0.
        let d0 = (p1 - p2).norm();
        return if (d0 - delta).abs() < 1e-9 {
            Ok(Roots::One(0.0))
        } else {
            Err((d0 - delta).abs())
        };
    }
    let c = (n1 * n1 + n2 * n2 - planar * planar) / (2.0 * n1 * n2);
    // Reachable distances run from hypot(axial, |n1 - n2|) to hypot(axial, n1 + n2).
    let nearest = axial.hypot(n1 - n2);
    let miss = if delta < nearest {
        nearest - delta
    } else {
        delta - axial.hypot(n1 + n2)
    };
    pair(sp1(k, &u1, &u2), c, miss)
}

/// Subproblem 4: angles with `h . R(k, t) p = d` (h, k unit); `Err(miss)` when |d| is out of range.
pub(crate) fn sp4(h: &Vector3<f64>, k: &Vector3<f64>, p: &Vector3<f64>, d: f64) -> Result<Roots, f64> {
    let kp = k.dot(p);
    let perp = p - k * kp;
    let a = h.dot(&perp);
    let b = h.dot(&k.cross(p));
    let c = d - h.dot(k) * kp;
    let rho = a.hypot(b);
    if rho < 1e-12 {
        // h . R p is constant (p or h along k): every angle or none; the caller picks t = 0.
        return if c.abs() < 1e-9 {
            Ok(Roots::One(0.0))
        } else {
            Err(c.abs())
        };
    }
    pair(b.atan2(a), c / rho, c.abs() - rho)
}

/// Solutions `(t1, t2, - root taken)` of subproblem 2 and whether it is degenerate.
type Sp2Solutions = (Vec<(f64, f64, bool)>, bool);

/// Subproblem 2: `(t1, t2)` with `R(k1, t1) R(k2, t2) p1 = p2` for non-parallel unit axes through one point.
///
/// Returns the solutions (`+` first) and whether the problem is degenerate (`p2` along `k1` or `p1`
/// along `k2`: a whole family of solutions, of which the one with the free angle 0 is returned).
pub(crate) fn sp2(
    k1: &Vector3<f64>,
    k2: &Vector3<f64>,
    p1: &Vector3<f64>,
    p2: &Vector3<f64>,
) -> Result<Sp2Solutions, f64> {
    let c = k1.dot(k2);
    let den = 1.0 - c * c;
    let (b1, b2) = (k1.dot(p2), k2.dot(p1));
    let alpha = (b1 - c * b2) / den;
    let beta = (b2 - c * b1) / den;
    let cr = k1.cross(k2);
    let g2 = (p1.norm_squared() - alpha * alpha - beta * beta - 2.0 * alpha * beta * c) / cr.norm_squared();
    let scale = p1.norm().max(1e-300);
    if g2 < -1e-9 * scale * scale {
        return Err((-g2).sqrt() * cr.norm());
    }
    let g = g2.max(0.0).sqrt();
    let degenerate = k1.cross(p2).norm() < 1e-9 * scale || k2.cross(p1).norm() < 1e-9 * scale;
    let mut out = Vec::with_capacity(2);
    for (gamma, minus) in [(g, false), (-g, true)] {
        if minus && g < 1e-12 * scale {
            break;
        }
        let z = k1 * alpha + k2 * beta + cr * gamma;
        out.push((sp1(k1, &z, p2), sp1(k2, p1, &z), minus));
    }
    Ok((out, degenerate))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z).normalize()
    }

    #[test]
    fn subproblems_reproduce_their_equations() {
        let k1 = unit(0.2, -0.3, 1.0);
        let k2 = unit(1.0, 0.4, -0.1);
        let p = Vector3::new(0.3, -0.7, 0.4);
        let (t1, t2) = (0.7, -1.9);
        let q = rot(&k1, t1) * rot(&k2, t2) * p;
        let (sols, degenerate) = sp2(&k1, &k2, &p, &q).unwrap();
        assert!(!degenerate);
        assert_eq!(sols.len(), 2);
        assert!(sols
            .iter()
            .any(|(a, b, _)| (wrap(a - t1)).abs() < 1e-12 && (wrap(b - t2)).abs() < 1e-12));
        for (a, b, _) in sols {
            assert!((rot(&k1, a) * rot(&k2, b) * p - q).norm() < 1e-12);
        }
        let p2 = Vector3::new(-0.2, 0.1, 0.5);
        let delta = (rot(&k1, 1.1) * p - p2).norm();
        let roots: Vec<_> = sp3(&k1, &p, &p2, delta).unwrap().each().collect();
        assert!(roots.iter().any(|(t, _)| wrap(t - 1.1).abs() < 1e-12));
        for (t, _) in roots {
            assert!(((rot(&k1, t) * p - p2).norm() - delta).abs() < 1e-12);
        }
        let d = k2.dot(&(rot(&k1, -2.5) * p));
        let roots: Vec<_> = sp4(&k2, &k1, &p, d).unwrap().each().collect();
        assert_eq!(roots.len(), 2);
        assert!(roots.iter().any(|(t, _)| wrap(t + 2.5).abs() < 1e-12));
        for (t, _) in roots {
            assert!((k2.dot(&(rot(&k1, t) * p)) - d).abs() < 1e-12);
        }
        assert!(sp3(&k1, &p, &p2, 10.0).unwrap_err() > 8.0);
        assert!(sp4(&k2, &k1, &p, 5.0).is_err());
    }
}
