//! Capsules (line swept-sphere volumes, SSV: thesis App. A.1): the segment
//! a-b swept by a sphere of radius r. Closed-form segment distances, and the
//! tight capsule fit of a link's collision mesh (minimum-volume capsule over
//! the principal axes, line centred on the minimal enclosing circle of the
//! projected vertices, end caps shrunk to the last covered vertex).

use nalgebra::{Isometry3, Matrix3, Point2, Point3, SymmetricEigen, Vector3};
use serde::Serialize;

/// A capsule: segment `a`-`b` swept by a sphere of `radius_m`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Capsule {
    /// First segment end point (m).
    pub a: Point3<f64>,
    /// Second segment end point (m).
    pub b: Point3<f64>,
    /// Radius (m).
    pub radius_m: f64,
}

impl Capsule {
    /// A capsule from its segment and radius.
    pub fn new(a: Point3<f64>, b: Point3<f64>, radius_m: f64) -> Self {
        Capsule { a, b, radius_m }
    }
    /// True when all coordinates and the radius are finite.
    pub fn is_finite(&self) -> bool {
        self.a.coords.iter().chain(self.b.coords.iter()).all(|v| v.is_finite()) && self.radius_m.is_finite()
    }
    /// The capsule moved by `iso`.
    pub fn transformed(&self, iso: &Isometry3<f64>) -> Capsule {
        Capsule {
            a: iso * self.a,
            b: iso * self.b,
            radius_m: self.radius_m,
        }
    }
    /// The capsule grown by `margin_m`.
    pub fn inflated(&self, margin_m: f64) -> Capsule {
        Capsule {
            radius_m: self.radius_m + margin_m,
            ..*self
        }
    }
    /// Volume pi r^2 L + 4/3 pi r^3 (m^3).
    pub fn volume_m3(&self) -> f64 {
        let r = self.radius_m;
        std::f64::consts::PI * r * r * ((self.b - self.a).norm() + 4.0 / 3.0 * r)
    }
    /// Signed distance to a point (negative inside) and the closest point on the surface axis.
    pub fn point_distance(&self, p: &Point3<f64>) -> (f64, Point3<f64>) {
        let c = closest_on_segment(&self.a, &self.b, p);
        ((p - c).norm() - self.radius_m, c)
    }
}

/// Closest point to `p` on segment `a`-`b`.
pub fn closest_on_segment(a: &Point3<f64>, b: &Point3<f64>, p: &Point3<f64>) -> Point3<f64> {
    let ab = b - a;
    let l2 = ab.norm_squared();
    if l2 <= f64::MIN_POSITIVE {
        return *a;
    }
    let t = ((p - a).dot(&ab) / l2).clamp(0.0, 1.0);
    a + ab * t
}

/// Closest points between segments p1-q1 and p2-q2 (Ericson, Real-Time Collision Detection 5.1.9).
pub fn segment_segment(
    p1: &Point3<f64>,
    q1: &Point3<f64>,
    p2: &Point3<f64>,
    q2: &Point3<f64>,
) -> (Point3<f64>, Point3<f64>) {
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let eps = 1e-300;
    let (s, t);
    if a <= eps && e <= eps {
        return (*p1, *p2);
    }
    if a <= eps {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(&r);
        if e <= eps {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s0 = if denom > 1e-18 * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t0 = 0.0;
                s0 = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t0 = 1.0;
                s0 = ((b - c) / a).clamp(0.0, 1.0);
            }
            s = s0;
            t = t0;
        }
    }
    (p1 + d1 * s, p2 + d2 * t)
}

/// Distance between segment p-q and triangle a-b-c (0 when they meet): the nearest pair lies at an end
/// point of the segment over the triangle's interior, on a triangle edge, or where the segment pierces it.
pub fn segment_triangle_distance(
    p: &Point3<f64>,
    q: &Point3<f64>,
    a: &Point3<f64>,
    b: &Point3<f64>,
    c: &Point3<f64>,
) -> f64 {
    let mut d2 = f64::INFINITY;
    for (e0, e1) in [(a, b), (b, c), (c, a)] {
        let (x, y) = segment_segment(p, q, e0, e1);
        d2 = d2.min((y - x).norm_squared());
    }
    let n = (b - a).cross(&(c - a));
    let nn = n.norm_squared();
    if nn <= 0.0 {
        return d2.sqrt();
    }
    // Barycentric inside test of a point already in the plane.
    let inside = |x: &Point3<f64>| {
        [(a, b), (b, c), (c, a)]
            .iter()
            .all(|(u, v)| (*v - *u).cross(&(x - *u)).dot(&n) >= 0.0)
    };
    let (sp, sq) = (n.dot(&(p - a)), n.dot(&(q - a)));
    for (x, s) in [(p, sp), (q, sq)] {
        if inside(&(x - n * (s / nn))) {
            d2 = d2.min(s * s / nn);
        }
    }
    if (sp <= 0.0 && sq >= 0.0) || (sp >= 0.0 && sq <= 0.0) {
        let t = if sp == sq { 0.0 } else { sp / (sp - sq) };
        if inside(&(p + (q - p) * t)) {
            return 0.0;
        }
    }
    d2.sqrt()
}

/// Signed distance between two capsules (negative = penetration depth) and the surface points.
pub fn capsule_capsule(c1: &Capsule, c2: &Capsule) -> (f64, Point3<f64>, Point3<f64>) {
    let (x1, x2) = segment_segment(&c1.a, &c1.b, &c2.a, &c2.b);
    let d = x2 - x1;
    let n = d.norm();
    let dir = if n > 1e-15 { d / n } else { Vector3::z() };
    (
        n - c1.radius_m - c2.radius_m,
        x1 + dir * c1.radius_m,
        x2 - dir * c2.radius_m,
    )
}

/// Result of a capsule fit to a mesh.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CapsuleFit {
    /// The fitted capsule (contains every vertex).
    pub capsule: Capsule,
    /// Fitted radius (m).
    pub radius_m: f64,
    /// Capsule volume (m^3).
    pub capsule_volume_m3: f64,
    /// Enclosed mesh volume (m^3) (divergence theorem; 0 for open meshes).
    pub mesh_volume_m3: f64,
    /// capsule volume / mesh volume - 1 (infinite when the mesh volume is ~0).
    pub overshoot: f64,
}

/// Enclosed volume of a closed triangle mesh (absolute value of the signed volume).
pub fn mesh_volume_m3(vertices: &[Point3<f64>], triangles: &[[u32; 3]]) -> f64 {
    let v: f64 = triangles
        .iter()
        .map(|t| {
            let (a, b, c) = (
                vertices[t[0] as usize].coords,
                vertices[t[1] as usize].coords,
                vertices[t[2] as usize].coords,
            );
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum();
    v.abs()
}

/// Tight capsule around all `vertices`; `None` for fewer than one vertex.
///
/// The three principal axes are tried, then the best is refined by a pattern search on the
/// axis direction (steps 0.3 rad down to 2 mrad); each trial axis gets its optimal radius.
///
/// # Performance
/// O(k * n) for n vertices, k ~ 50 axis trials x 100 radius evaluations (milliseconds per link).
pub fn fit_capsule(vertices: &[Point3<f64>], triangles: &[[u32; 3]]) -> Option<CapsuleFit> {
    if vertices.is_empty() {
        return None;
    }
    let n = vertices.len() as f64;
    let mean = vertices.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let mut cov = Matrix3::zeros();
    for p in vertices {
        let d = p.coords - mean;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov / n);
    let mut best: Option<Capsule> = None;
    for k in 0..3 {
        let axis = eig.eigenvectors.column(k).normalize();
        if let Some(c) = fit_along(vertices, &axis) {
            if best.is_none_or(|b| c.volume_m3() < b.volume_m3()) {
                best = Some(c);
            }
        }
    }
    let mut capsule = best?;
    // Pattern search on the axis direction from the best principal axis: the principal axis of the
    // vertex cloud is only a heuristic for the minimum-volume axis.
    let mut axis = (capsule.b - capsule.a)
        .try_normalize(1e-12)
        .unwrap_or_else(|| eig.eigenvectors.column(0).normalize());
    let mut step: f64 = 0.3;
    while step > 2e-3 {
        let helper = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let u = axis.cross(&helper).normalize();
        let v = axis.cross(&u);
        let mut improved = false;
        for dir in [u, -u, v, -v] {
            let trial = (axis + dir * step.tan()).normalize();
            if let Some(c) = fit_along(vertices, &trial) {
                if c.volume_m3() < capsule.volume_m3() {
                    capsule = c;
                    axis = trial;
                    improved = true;
                    break;
                }
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    let capsule_volume_m3 = capsule.volume_m3();
    let mesh_volume_m3 = mesh_volume_m3(vertices, triangles);
    let overshoot = if mesh_volume_m3 > 1e-15 {
        capsule_volume_m3 / mesh_volume_m3 - 1.0
    } else {
        f64::INFINITY
    };
    Some(CapsuleFit {
        capsule,
        radius_m: capsule.radius_m,
        capsule_volume_m3,
        mesh_volume_m3,
        overshoot,
    })
}

fn fit_along(vertices: &[Point3<f64>], axis: &Vector3<f64>) -> Option<Capsule> {
    let helper = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u = axis.cross(&helper).normalize();
    let v = axis.cross(&u);
    let projected: Vec<Point2<f64>> = vertices
        .iter()
        .map(|p| Point2::new(p.coords.dot(&u), p.coords.dot(&v)))
        .collect();
    let (centre, _) = min_enclosing_circle(&projected);
    let tv: Vec<(f64, f64)> = vertices
        .iter()
        .zip(&projected)
        .map(|(p, q)| (p.coords.dot(axis), (q - centre).norm()))
        .collect();
    // The radius is re-measured so containment never depends on the circle's rounding.
    let rho_max = tv.iter().fold(0.0f64, |m, (_, rho)| m.max(*rho));
    let (tmin, tmax) = tv.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (t, _)| {
        (lo.min(*t), hi.max(*t))
    });
    let extent = (tmax - tmin).max(0.0);
    let segment_for = |r: f64| {
        let mut t0 = f64::INFINITY;
        let mut t1 = f64::NEG_INFINITY;
        for (t, rho) in &tv {
            let s = (r * r - rho * rho).max(0.0).sqrt();
            t0 = t0.min(t + s);
            t1 = t1.max(t - s);
        }
        if t1 < t0 {
            let mid = 0.5 * (t0 + t1);
            (mid, mid)
        } else {
            (t0, t1)
        }
    };
    let volume = |r: f64| {
        let (t0, t1) = segment_for(r);
        std::f64::consts::PI * r * r * ((t1 - t0) + 4.0 / 3.0 * r)
    };
    let r_lo = rho_max * (1.0 + 1e-12) + 1e-12;
    let r_hi = r_lo.max(0.5 * extent.hypot(2.0 * rho_max)) + 1e-12;
    let steps = 40;
    let mut best_r = r_lo;
    let mut best_v = volume(r_lo);
    for i in 1..=steps {
        let r = r_lo + (r_hi - r_lo) * i as f64 / steps as f64;
        let vol = volume(r);
        if vol < best_v {
            best_v = vol;
            best_r = r;
        }
    }
    let h = (r_hi - r_lo) / steps as f64;
    let (mut lo, mut hi) = ((best_r - h).max(r_lo), (best_r + h).min(r_hi));
    for _ in 0..60 {
        let m1 = lo + (hi - lo) / 3.0;
        let m2 = hi - (hi - lo) / 3.0;
        if volume(m1) < volume(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let r = if volume(0.5 * (lo + hi)) < best_v {
        0.5 * (lo + hi)
    } else {
        best_r
    };
    let (t0, t1) = segment_for(r);
    let base = u * centre.x + v * centre.y;
    Some(Capsule::new(
        Point3::from(base + axis * t0),
        Point3::from(base + axis * t1),
        r,
    ))
}

/// Minimal enclosing circle of 2-D points (Welzl, iterative; deterministic order).
fn min_enclosing_circle(points: &[Point2<f64>]) -> (Point2<f64>, f64) {
    let mut c = points[0];
    let mut r = 0.0;
    let inside = |c: &Point2<f64>, r: f64, p: &Point2<f64>| (p - c).norm() <= r * (1.0 + 1e-12) + 1e-15;
    for i in 0..points.len() {
        if inside(&c, r, &points[i]) {
            continue;
        }
        c = points[i];
        r = 0.0;
        for j in 0..i {
            if inside(&c, r, &points[j]) {
                continue;
            }
            c = nalgebra::center(&points[i], &points[j]);
            r = (points[i] - c).norm();
            for k in 0..j {
                if inside(&c, r, &points[k]) {
                    continue;
                }
                if let Some((cc, rr)) = circumcircle(&points[i], &points[j], &points[k]) {
                    c = cc;
                    r = rr;
                }
            }
        }
    }
    (c, r)
}

fn circumcircle(a: &Point2<f64>, b: &Point2<f64>, c: &Point2<f64>) -> Option<(Point2<f64>, f64)> {
    let d = 2.0 * (a.x * (b.y - c.y) + b.x * (c.y - a.y) + c.x * (a.y - b.y));
    if d.abs() < 1e-300 {
        return None;
    }
    let (a2, b2, c2) = (
        a.coords.norm_squared(),
        b.coords.norm_squared(),
        c.coords.norm_squared(),
    );
    let ux = (a2 * (b.y - c.y) + b2 * (c.y - a.y) + c2 * (a.y - b.y)) / d;
    let uy = (a2 * (c.x - b.x) + b2 * (a.x - c.x) + c2 * (b.x - a.x)) / d;
    let centre = Point2::new(ux, uy);
    Some((centre, (a - centre).norm()))
}

/// Several capsules covering the mesh: it is cut into `pieces` slabs of equal length along its principal
/// axis; each slab's capsule contains the slab's vertices and the points where triangle edges cross the
/// slab's cut planes, hence (capsules being convex) every triangle part inside the slab.
/// Figure 79 uses several SSVs per link.
pub fn fit_capsule_pieces(vertices: &[Point3<f64>], triangles: &[[u32; 3]], pieces: usize) -> Vec<Capsule> {
    if vertices.is_empty() || pieces == 0 {
        return Vec::new();
    }
    let n = vertices.len() as f64;
    let mean = vertices.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let mut cov = Matrix3::zeros();
    for p in vertices {
        let d = p.coords - mean;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov / n);
    let axis = eig.eigenvectors.column(eig.eigenvalues.imax()).normalize();
    let t: Vec<f64> = vertices.iter().map(|p| p.coords.dot(&axis)).collect();
    let (lo, hi) = t
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
    // The outer cuts are the extremes themselves, so rounding can never drop an end vertex.
    let cuts: Vec<f64> = (0..=pieces)
        .map(|k| {
            if k == pieces {
                hi
            } else {
                lo + (hi - lo) * k as f64 / pieces as f64
            }
        })
        .collect();
    let mut out = Vec::with_capacity(pieces);
    for k in 0..pieces {
        let (c0, c1) = (cuts[k], cuts[k + 1]);
        let mut pts: Vec<Point3<f64>> = vertices
            .iter()
            .zip(&t)
            .filter(|(_, tv)| **tv >= c0 && **tv <= c1)
            .map(|(p, _)| *p)
            .collect();
        for tri in triangles {
            for e in 0..3 {
                let (i, j) = (tri[e] as usize, tri[(e + 1) % 3] as usize);
                for c in [c0, c1] {
                    if (t[i] - c) * (t[j] - c) < 0.0 {
                        let s = (c - t[i]) / (t[j] - t[i]);
                        pts.push(vertices[i] + (vertices[j] - vertices[i]) * s);
                    }
                }
            }
        }
        if let Some(f) = fit_capsule(&pts, &[]) {
            out.push(f.capsule);
        }
    }
    out
}
