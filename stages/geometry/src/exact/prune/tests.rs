use super::super::*;
use super::*;
use proptest::prelude::*;

/// A ring (x from -30 to 30 mm, radii 25 to 60 mm) with every edge rounded at 8 mm, turned about x in
/// 120 steps: each quad its own plane, as a CAD export of a turned part. Built once.
fn rounded_ring() -> &'static ExactMesh {
    static RING: std::sync::OnceLock<ExactMesh> = std::sync::OnceLock::new();
    RING.get_or_init(|| {
        let profile = crate::revolved::rounded_rectangle([-0.03, 0.03], [0.025, 0.06], 0.008, 10);
        let crate::stl::TriangleMesh { vertices, triangles } = crate::revolved::revolve(&profile, 120);
        let mesh = ExactMesh::new(vertices, triangles).unwrap();
        assert!(mesh.is_oriented() && mesh.surface_triangles() == mesh.triangles().len());
        assert!(
            mesh.surface().1.planes.len() * 4 < mesh.triangles().len(),
            "{} groups",
            mesh.surface().1.planes.len()
        );
        mesh
    })
}

/// Parry's own verdict on the raw shapes: within `margin` (closest points) or, at zero, intersecting.
fn parry_near(other: &Placed, placed: &Placed, margin: f64) -> bool {
    let (po, so) = lower(other);
    let (pm, sm) = lower(placed);
    if margin > 0.0 {
        !matches!(
            query::closest_points(&po, so.shape(), &pm, sm.shape(), margin),
            Ok(query::ClosestPoints::Disjoint)
        )
    } else {
        query::intersection_test(&po, so.shape(), &pm, sm.shape()).map_or(true, |s| s.intersecting)
    }
}

/// A capsule and a box hull of length `len`, radius `r` from `a` along `dir`: the pruned near-test's
/// verdict against `mesh` is parry's own traversal of every triangle.
fn agrees_with_parry(
    mesh: &ExactMesh,
    a: Point3<f64>,
    dir: Vector3<f64>,
    len: f64,
    r: f64,
    margin: f64,
) -> Result<(), TestCaseError> {
    let dir = dir.try_normalize(1e-9).unwrap_or(Vector3::z());
    let capsule = Capsule::new(a, a + dir * len, r);
    let hull = test_support::box_hull(len, r);
    let iso = test_support::pose_along(a, &dir);
    let id = Isometry3::identity();
    let rounded = scattered_hull(len, r, a.coords.norm().to_bits());
    for other in [
        Placed::Capsule(&capsule),
        Placed::Convex(&hull, &iso),
        Placed::Convex(&rounded, &iso),
    ] {
        let placed = Placed::Mesh(mesh, &id);
        let parry = parry_near(&other, &placed, margin);
        prop_assert_eq!(mesh_near(&other, &placed, margin).unwrap(), parry);
    }
    Ok(())
}

/// A hull of 60 points scattered in an ellipsoid along +z (`len + r` long, `r` across): faces in every
/// direction, so its 26-direction slab bound is loose and GJK decides what the bound leaves.
fn scattered_hull(len: f64, r: f64, seed: u64) -> ExactConvex {
    let mut next = test_support::uniform_centred(seed | 1);
    let points: Vec<Point3<f64>> = (0..60)
        .map(|_| {
            let d = Vector3::new(next(), next(), next());
            let d = d / d.norm().max(1e-9) * (0.5 + next().abs());
            Point3::new(d.x * r, d.y * r, (0.5 + 0.5 * d.z) * (len + r))
        })
        .collect();
    ExactConvex::hull(&points).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]
    /// The plane-group pruning never changes a verdict: it agrees with parry's own traversal of every
    /// triangle, for capsules and hulls posed anywhere around and inside the part, with and without a margin.
    #[test]
    fn plane_groups_keep_parrys_verdict(
        x in -0.01f64..0.13, y in -0.01f64..0.09, z in 0.0f64..0.05,
        ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0,
        len in 0.0f64..0.04, r in 0.001f64..0.012, margin in prop_oneof![Just(0.0), 0.0f64..0.003],
    ) {
        agrees_with_parry(&test_support::casting(), Point3::new(x, y, z), Vector3::new(ax, ay, az), len, r, margin)?;
    }

    /// On a turned ring with rounded edges (every triangle curved, the plane groups regrouped into
    /// clusters of a 0.4 mm flatness) the pruned test still agrees with parry's traversal of every triangle.
    #[test]
    fn curved_clusters_keep_parrys_verdict(
        x in -0.05f64..0.05, y in -0.07f64..0.07, z in -0.07f64..0.07,
        ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0,
        len in 0.0f64..0.04, r in 0.001f64..0.012, margin in prop_oneof![Just(0.0), 0.0f64..0.003],
    ) {
        agrees_with_parry(rounded_ring(), Point3::new(x, y, z), Vector3::new(ax, ay, az), len, r, margin)?;
    }

    /// On the casting turned off the axes (its faces flat only to rounding, so the merged surface
    /// carries a slack) the pruned, merged test never clears what parry finds on the raw mesh.
    #[test]
    fn turned_mesh_never_cleared_against_parry(
        x in -0.01f64..0.13, y in -0.01f64..0.09, z in 0.0f64..0.05,
        ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0,
        len in 0.0f64..0.04, r in 0.001f64..0.012, margin in prop_oneof![Just(0.0), 0.0f64..0.003],
    ) {
        let flat = test_support::casting();
        let turn = Isometry3::from_parts(
            Vector3::new(0.3, -0.1, 0.2).into(),
            nalgebra::UnitQuaternion::from_euler_angles(0.4, -0.3, 0.9),
        );
        let mesh = ExactMesh::new(flat.vertices().iter().map(|v| turn * v).collect(), flat.triangles().to_vec()).unwrap();
        prop_assert!(mesh.surface().2 > 0.0 && mesh.surface_triangles() * 4 < mesh.triangles().len());
        let dir = Vector3::new(ax, ay, az).try_normalize(1e-9).unwrap_or(Vector3::z());
        let a = turn * Point3::new(x, y, z);
        let capsule = Capsule::new(a, a + turn.rotation * dir * len, r);
        let hull = test_support::box_hull(len, r);
        let iso = turn * test_support::pose_along(Point3::new(x, y, z), &dir);
        let id = Isometry3::identity();
        for other in [Placed::Capsule(&capsule), Placed::Convex(&hull, &iso)] {
            let placed = Placed::Mesh(&mesh, &id);
            let parry = parry_near(&other, &placed, margin);
            let ours = mesh_near(&other, &placed, margin).unwrap();
            prop_assert!(ours || !parry, "cleared a shape parry finds within {margin} m");
        }
    }
}
