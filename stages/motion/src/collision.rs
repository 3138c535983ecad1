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
use nalgebra::{Point3, Vector3};
use spindle_geometry::capsule::Capsule;

/// Distance from a point to the box (0 inside).
fn point_box_distance(obb: &Obb, p: &Point3<f64>) -> f64 {
    let local = obb.world_from_box.inverse_transform_point(p);
    let d = local.coords.abs() - obb.half_extents_m;
    d.sup(&Vector3::zeros()).norm()
}

/// Distance between a segment and a box (0 when they meet).
pub fn segment_box_distance(obb: &Obb, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    let f = |t: f64| point_box_distance(obb, &(a + (b - a) * t));
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..40 {
        let m1 = lo + (hi - lo) / 3.0;
        let m2 = hi - (hi - lo) / 3.0;
        if f(m1) <= f(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    f((lo + hi) / 2.0).min(f(0.0)).min(f(1.0))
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

    fn unit_box() -> ConvexObstacle {
        let obb = Obb {
            world_from_box: Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.3, 0.2, -0.1)),
            half_extents_m: Vector3::new(0.2, 0.1, 0.05),
        };
        ConvexObstacle { id: "b".into(), role: ObstacleRole::Workpiece, planes: box_planes(&obb), obb: Some(obb), exempt_links: Vec::new() }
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
