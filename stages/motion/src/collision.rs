//! The planner's collision test: capsules (line swept-sphere volumes) of the
//! robot links and tool against the part's convex obstacles (thesis App. A.1).
//!
//! Each obstacle is a set of planes `n . x + lambda >= 0` (inside). A capsule
//! is clear of it when one plane has both segment ends beyond the radius (the
//! eq. 64-65 test: `l < -R` at both ends) — exact for half-spaces and most box
//! cases. Otherwise, for a box, the exact segment-box distance decides: the
//! distance from a moving point to a convex set is convex along the segment,
//! so a ternary search finds its minimum. Plane sets that are not boxes keep
//! the conservative answer (collision).

use crate::catalog::{ConvexObstacle, Obb};
use nalgebra::Point3;
use spindle_geometry::capsule::Capsule;

/// Distance between a segment and a box (0 when they meet), exact.
///
/// In the box frame the squared distance along the segment is a convex
/// piecewise quadratic whose pieces break where a coordinate crosses a face
/// plane (at most six breaks); each piece is minimised in closed form.
pub fn segment_box_distance(obb: &Obb, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    let p = obb.world_from_box.inverse_transform_point(a).coords;
    let d = obb.world_from_box.rotation.inverse_transform_vector(&(b - a));
    let h = obb.half_extents_m;
    let mut breaks = [0.0f64; 8];
    let mut n = 0;
    breaks[n] = 0.0;
    n += 1;
    breaks[n] = 1.0;
    n += 1;
    for k in 0..3 {
        if d[k].abs() > 1e-300 {
            for face in [-h[k], h[k]] {
                let t = (face - p[k]) / d[k];
                if t > 0.0 && t < 1.0 {
                    breaks[n] = t;
                    n += 1;
                }
            }
        }
    }
    let breaks = &mut breaks[..n];
    breaks.sort_by(f64::total_cmp);
    let sq = |t: f64| -> f64 {
        (0..3)
            .map(|k| {
                let x = p[k] + t * d[k];
                let e = (x.abs() - h[k]).max(0.0);
                e * e
            })
            .sum()
    };
    let mut best = sq(0.0).min(sq(1.0));
    for w in breaks.windows(2) {
        let (t0, t1) = (w[0], w[1]);
        if t1 - t0 <= 0.0 {
            continue;
        }
        // Active faces on this piece, from its midpoint: f(t) = A t^2 + B t + C.
        let tm = 0.5 * (t0 + t1);
        let (mut qa, mut qb) = (0.0, 0.0);
        for k in 0..3 {
            let x = p[k] + tm * d[k];
            if x.abs() > h[k] {
                let face = h[k] * x.signum();
                qa += d[k] * d[k];
                qb += 2.0 * d[k] * (p[k] - face);
            }
        }
        if qa > 0.0 {
            let t = (-qb / (2.0 * qa)).clamp(t0, t1);
            best = best.min(sq(t));
        }
    }
    best.sqrt()
}

/// Whether a capsule touches (or is within `margin_m` of) an obstacle.
pub fn capsule_hits(obstacle: &ConvexObstacle, c: &Capsule, margin_m: f64) -> bool {
    let r = c.radius_m + margin_m;
    for (n, l) in &obstacle.planes {
        if n.dot(&c.a.coords) + l < -r && n.dot(&c.b.coords) + l < -r {
            return false;
        }
    }
    match &obstacle.obb {
        Some(obb) => segment_box_distance(obb, &c.a, &c.b) <= r,
        None => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::{box_planes, ObstacleRole};
    use nalgebra::{Isometry3, Vector3};
    use proptest::prelude::*;

    /// Distance from a point to the box (0 inside).
    fn point_box_distance(obb: &Obb, p: &Point3<f64>) -> f64 {
        let local = obb.world_from_box.inverse_transform_point(p);
        let d = local.coords.abs() - obb.half_extents_m;
        d.sup(&Vector3::zeros()).norm()
    }

    fn unit_box() -> ConvexObstacle {
        let obb = Obb {
            world_from_box: Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.3, 0.2, -0.1)),
            half_extents_m: Vector3::new(0.2, 0.1, 0.05),
        };
        ConvexObstacle {
            id: "b".into(),
            role: ObstacleRole::Workpiece,
            planes: box_planes(&obb),
            obb: Some(obb),
            exempt_links: Vec::new(),
        }
    }

    proptest! {
        #[test]
        fn capsule_box_test_agrees_with_dense_sampling(
            ax in -0.6f64..0.6, ay in -0.8f64..0.4, az in -0.2f64..0.8,
            bx in -0.6f64..0.6, by in -0.8f64..0.4, bz in -0.2f64..0.8, r in 0.0f64..0.1,
        ) {
            let o = unit_box();
            let obb = o.obb.unwrap();
            let c = Capsule { a: Point3::new(ax, ay, az), b: Point3::new(bx, by, bz), radius_m: r };
            let dense = (0..=2000).map(|i| point_box_distance(&obb, &(c.a + (c.b - c.a) * (i as f64 / 2000.0)))).fold(f64::INFINITY, f64::min);
            let step = (c.b - c.a).norm() / 2000.0;
            // Skip cases within the sampling resolution of the boundary.
            prop_assume!((dense - r).abs() > step + 1e-9);
            prop_assert_eq!(capsule_hits(&o, &c, 0.0), dense <= r);
        }

    }
}
