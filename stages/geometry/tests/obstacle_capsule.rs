//! The planner's capsule test [`Obstacle::capsule_hits`] on every obstacle
//! kind: boxes agree with dense point sampling of the capsule axis (and the
//! slab shortcut with the exact distance, to the bit), a closed
//! box mesh agrees with the box, plane sets are conservative (never clear a
//! capsule that meets the region), and [`Obb::fit`] boxes a point cloud no
//! larger than either the axis-aligned or the principal-axis box.

use nalgebra::{Point3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use spindle_geometry::exact::ExactMesh;
use spindle_geometry::{Capsule, ConvexPlanes, MeshObstacle, Obb, Obstacle, Plane};

fn rotated_box() -> Obb {
    Obb::new(
        Point3::new(0.1, -0.2, 0.3),
        Vector3::new(0.2, 0.1, 0.05),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.3, 0.2, -0.1)),
    )
    .unwrap()
}

fn point_box_distance(obb: &Obb, p: &Point3<f64>) -> f64 {
    let local = obb.world_from_box().inverse_transform_point(p);
    (local.coords.abs() - obb.half_extents_m).sup(&Vector3::zeros()).norm()
}

/// The closed twelve-triangle mesh of a box.
fn box_mesh(obb: &Obb) -> MeshObstacle {
    let corners = obb.corners();
    // Corner index bits: x = 1, y = 2, z = 4; each face as two triangles, turned to face outwards.
    let faces: [[u32; 4]; 6] = [
        [0, 2, 6, 4],
        [1, 3, 7, 5],
        [0, 1, 5, 4],
        [2, 3, 7, 6],
        [0, 1, 3, 2],
        [4, 5, 7, 6],
    ];
    let outward = |t: [u32; 3]| {
        let [a, b, c] = t.map(|k| corners[k as usize]);
        let centroid = Point3::from((a.coords + b.coords + c.coords) / 3.0);
        if (b - a).cross(&(c - a)).dot(&(centroid - obb.centre)) < 0.0 {
            [t[0], t[2], t[1]]
        } else {
            t
        }
    };
    let triangles = faces
        .iter()
        .flat_map(|f| [outward([f[0], f[1], f[2]]), outward([f[0], f[2], f[3]])])
        .collect();
    MeshObstacle::new(ExactMesh::new(corners.to_vec(), triangles).unwrap()).unwrap()
}

proptest! {
    #[test]
    fn capsule_box_test_agrees_with_dense_sampling(
        ax in -0.6f64..0.6, ay in -0.8f64..0.4, az in -0.2f64..0.8,
        bx in -0.6f64..0.6, by in -0.8f64..0.4, bz in -0.2f64..0.8, r in 0.0f64..0.1,
    ) {
        let obb = rotated_box();
        let c = Capsule::new(Point3::new(ax, ay, az), Point3::new(bx, by, bz), r);
        let dense = (0..=2000)
            .map(|i| point_box_distance(&obb, &(c.a + (c.b - c.a) * (i as f64 / 2000.0))))
            .fold(f64::INFINITY, f64::min);
        let step = (c.b - c.a).norm() / 2000.0;
        // Skip cases within the sampling resolution of the boundary.
        prop_assume!((dense - r).abs() > step + 1e-9);
        prop_assert_eq!(Obstacle::Box(obb).capsule_hits(&c, 0.0), dense <= r);
        // The margin grows the capsule.
        prop_assert_eq!(Obstacle::Box(obb).capsule_hits(&Capsule::new(c.a, c.b, 0.0), r), dense <= r);
    }

    #[test]
    fn the_slab_shortcut_answers_as_the_distance(
        ax in -0.6f64..0.6, ay in -0.8f64..0.4, az in -0.2f64..0.8,
        bx in -0.6f64..0.6, by in -0.8f64..0.4, bz in -0.2f64..0.8,
        r in 0.0f64..0.3, ulps in -3i64..=3,
    ) {
        let obb = rotated_box();
        let (a, b) = (Point3::new(ax, ay, az), Point3::new(bx, by, bz));
        let d = spindle_geometry::obstacle::segment_obb_distance(&a, &b, &obb).0;
        // Radii at the distance itself and a few ulps either side: the
        // shortcut must not flip the answer where the comparison is closest.
        let at = f64::from_bits((d.to_bits() as i64 + ulps).max(0) as u64);
        for radius in [r, at] {
            prop_assert_eq!(
                spindle_geometry::obstacle::segment_obb_within(&a, &b, &obb, radius),
                d <= radius
            );
        }
    }

    #[test]
    fn closed_box_mesh_agrees_with_the_box(
        ax in -0.6f64..0.6, ay in -0.8f64..0.4, az in -0.2f64..0.8,
        bx in -0.6f64..0.6, by in -0.8f64..0.4, bz in -0.2f64..0.8, r in 0.0f64..0.1,
    ) {
        let obb = rotated_box();
        let c = Capsule::new(Point3::new(ax, ay, az), Point3::new(bx, by, bz), r);
        let d = spindle_geometry::obstacle::segment_obb_distance(&c.a, &c.b, &obb).0;
        prop_assume!((d - r).abs() > 1e-6);
        let mesh = Obstacle::Mesh(box_mesh(&obb));
        prop_assert_eq!(mesh.capsule_hits(&c, 0.0), d <= r);
    }

    #[test]
    fn plane_set_test_is_conservative(
        ax in -0.6f64..0.6, ay in -0.6f64..0.6, az in -0.6f64..0.6,
        bx in -0.6f64..0.6, by in -0.6f64..0.6, bz in -0.6f64..0.6, r in 0.0f64..0.1,
    ) {
        // A tetrahedron-like wedge: four planes, not a box.
        let set = ConvexPlanes::new(&[
            Plane::new(0.0, 0.0, 1.0, 0.0),
            Plane::new(1.0, 0.0, -1.0, 0.2),
            Plane::new(-1.0, 0.0, -1.0, 0.2),
            Plane::new(0.0, -1.0, 0.0, 0.3),
        ])
        .unwrap();
        let c = Capsule::new(Point3::new(ax, ay, az), Point3::new(bx, by, bz), r);
        let touches = (0..=400).any(|i| {
            let p = c.a + (c.b - c.a) * (i as f64 / 400.0);
            set.depth_m(&p) >= 0.0
        });
        if touches {
            prop_assert!(Obstacle::Planes(set).capsule_hits(&c, 0.0));
        }
    }
}

#[test]
fn obb_fit_takes_the_smaller_box() {
    // An axis-aligned slab: the axis-aligned box is exact.
    let slab: Vec<Point3<f64>> = (0..8)
        .map(|s| {
            Point3::new(
                (s & 1) as f64 * 0.4,
                ((s >> 1) & 1) as f64 * 0.1,
                ((s >> 2) & 1) as f64 * 0.02,
            )
        })
        .collect();
    let b = Obb::fit(&slab).unwrap();
    assert!((b.half_extents_m.iter().product::<f64>() - 0.2 * 0.05 * 0.01).abs() < 1e-12);
    // The same slab turned 30 degrees about z: the principal axes find it again.
    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 30f64.to_radians());
    let turned: Vec<Point3<f64>> = slab.iter().map(|p| rot * p).collect();
    let t = Obb::fit(&turned).unwrap();
    assert!((t.half_extents_m.iter().product::<f64>() - 0.2 * 0.05 * 0.01).abs() < 1e-9);
}
