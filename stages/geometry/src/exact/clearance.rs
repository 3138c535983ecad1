//! Lower bounds on the clearance of a capsule to a triangle mesh, for
//! conservative advancement: one traversal of the mesh's BVH that
//! prunes at the best distance found so far (relaxed by a factor), ignores
//! distances the caller has no use for (over a cap), and starts from the
//! triangle nearest at the previous query. It replaces a ladder of hit tests
//! at halving margins.
//!
//! Soundness: every triangle is either measured (closed form) or dropped by
//! a lower bound on its distance (the capsule against a BVH box or the
//! triangle's bounding sphere); the answer is the smallest of the measured
//! distances and the dropped bounds, so it never exceeds the true distance.
//!
//! A link hull is not measured this way: its GJK distance to every triangle
//! near a finely meshed face cost four times the hit tests it would replace
//! (19-task casting); [`convex_triangle_distance`] gives one triangle's, an
//! upper bound that tells the caller where to test.

use super::*;
use std::cell::Cell;

/// What a clearance query needs to know beyond the two shapes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClearanceQuery {
    /// Distances at or over this (m) are not told apart: the answer is at most it.
    pub cap_m: f64,
    /// In (0, 1]: a box or triangle is dropped once a lower bound on its
    /// distance is `kappa` times the best distance found, so the answer is at
    /// least `kappa` times the distance (capped); 1 is exact.
    pub kappa: f64,
}

/// A lower bound (m) on the distance between `capsule` and `mesh` (both in
/// world coordinates, as obstacles hold their meshes): never more than the
/// distance, 0 when they touch or the capsule lies inside a solid mesh; at
/// least `kappa * min(distance, cap_m)`. `hint`: the
/// triangle nearest at the previous query (`u32::MAX` for none), updated.
pub fn capsule_mesh_clearance(mesh: &ExactMesh, capsule: &Capsule, query: &ClearanceQuery, hint: &mut u32) -> f64 {
    let (a, b, r) = (p(&capsule.a), p(&capsule.b), capsule.radius_m);
    let d = search(&mesh.trimesh, (a, b, r), query, hint, |t| segment_triangle(a, b, t) - r);
    contained(mesh, d, &capsule.a)
}

/// The distance (m) between a convex body posed by `world_from_body` and
/// triangle `triangle` of `mesh` (GJK): an upper bound on the body's distance
/// to the mesh; `None` for an index out of range.
pub fn convex_triangle_distance(
    mesh: &ExactMesh,
    body: &ExactConvex,
    world_from_body: &Isometry3<f64>,
    triangle: u32,
) -> Option<f64> {
    convex_distance_to(&mesh.trimesh, body, world_from_body, triangle)
}

fn convex_distance_to(
    mesh: &TriMesh,
    body: &ExactConvex,
    world_from_body: &Isometry3<f64>,
    triangle: u32,
) -> Option<f64> {
    use parry3d_f64::query::details::distance_support_map_support_map;
    if triangle as usize >= mesh.indices().len() {
        return None;
    }
    let body_from_mesh = pose(world_from_body).inverse();
    Some(distance_support_map_support_map(
        &body_from_mesh,
        &body.climb,
        &mesh.triangle(triangle),
    ))
}

/// 0 when `d` is positive but `inside` (a point of the shape) lies inside
/// the solid mesh: the shape is then wholly inside it. The per-thread cache of
/// points found outside answers most: a certification step moves a capsule less
/// than its clearance, so its end stays within the distance it had from the surface.
fn contained(mesh: &ExactMesh, d: f64, inside: &Point3<f64>) -> f64 {
    if d > 0.0 && mesh.contains_cached(inside) {
        0.0
    } else {
        d
    }
}

/// Distance between segment a-b and a triangle, closed form.
fn segment_triangle(a: Vector, b: Vector, t: [Vector; 3]) -> f64 {
    crate::capsule::segment_triangle_distance(&back(a), &back(b), &back(t[0]), &back(t[1]), &back(t[2]))
}

/// The traversal behind the query. `axis`: a capsule (mesh frame) whose
/// distances bound the shape's from below; `measure(triangle)`: the shape's
/// distance to the triangle.
fn search(
    mesh: &TriMesh,
    axis: (Vector, Vector, f64),
    query: &ClearanceQuery,
    hint: &mut u32,
    measure: impl Fn([Vector; 3]) -> f64,
) -> f64 {
    let (vs, ts) = (mesh.vertices(), mesh.indices());
    let corners = |i: u32| ts[i as usize].map(|k| vs[k as usize]);
    let (a, b, r) = axis;
    // Smallest measured distance, and smallest bound of what was dropped.
    let best = Cell::new(f64::INFINITY);
    let dropped = Cell::new(f64::INFINITY);
    let threshold = || (query.kappa * best.get()).min(query.cap_m);
    if (*hint as usize) < ts.len() {
        best.set(measure(corners(*hint)));
    }
    let keep = |bound: f64| {
        let keep = bound < threshold();
        if !keep {
            dropped.set(dropped.get().min(bound));
        }
        keep
    };
    let (lo, hi) = (a.min(b), a.max(b));
    let leaves = mesh.bvh().leaves(|node| {
        // The gap between the axis' box and the node's first (cheap), then the exact segment-box distance.
        let gap = (node.mins() - hi).max(lo - node.maxs()).max(Vector::ZERO).length() - r;
        if !keep(gap) {
            return false;
        }
        // An end of the axis near the box keeps the node without the exact distance: that distance is
        // the least of terms that include both ends' (so never over them), and a kept node's is unused.
        if ends_box_distance(a, b, node.mins(), node.maxs()) - r < threshold() {
            return true;
        }
        keep(segment_box_distance(a, b, node.mins(), node.maxs()) - r)
    });
    for i in leaves {
        let t = corners(i);
        let centre = (t[0] + t[1] + t[2]) / 3.0;
        let spread = (t[0] - centre)
            .length()
            .max((t[1] - centre).length())
            .max((t[2] - centre).length());
        if !keep(segment_point(a, b, centre) - spread - r) {
            continue;
        }
        let d = measure(t);
        if d < best.get() {
            best.set(d);
            *hint = i;
        }
    }
    best.get().min(dropped.get()).min(query.cap_m).max(0.0)
}

/// Distance from point `x` to segment a-b.
fn segment_point(a: Vector, b: Vector, x: Vector) -> f64 {
    let d = b - a;
    let s = ((x - a).dot(d) / d.length_squared().max(1e-300)).clamp(0.0, 1.0);
    (x - (a + d * s)).length()
}

/// The smaller distance of the ends of segment a-b to the box `lo`-`hi`, each evaluated as
/// [`segment_box_distance`] evaluates it, so that distance is never over this one.
fn ends_box_distance(a: Vector, b: Vector, lo: Vector, hi: Vector) -> f64 {
    let d = b - a;
    let f = |t: f64| {
        let x = a + d * t;
        box_gap(x, lo, hi).length_squared()
    };
    f(0.0).min(f(1.0)).sqrt()
}

/// Distance from segment a-b to the axis-aligned box `lo`-`hi`. The squared
/// distance along the segment is convex and piecewise quadratic, with
/// breakpoints where the segment crosses a face plane: minimised piece by
/// piece in closed form.
pub(super) fn segment_box_distance(a: Vector, b: Vector, lo: Vector, hi: Vector) -> f64 {
    let d = b - a;
    let f = |t: f64| {
        let x = a + d * t;
        box_gap(x, lo, hi).length_squared()
    };
    let mut breaks = [0.0f64; 8];
    breaks[1] = 1.0;
    let mut n = 2;
    for k in 0..3 {
        if d[k].abs() > 1e-300 {
            for s in [lo[k], hi[k]] {
                let t = (s - a[k]) / d[k];
                if t > 0.0 && t < 1.0 {
                    // Insertion keeps the few breakpoints sorted.
                    let mut j = n;
                    while j > 0 && breaks[j - 1] > t {
                        breaks[j] = breaks[j - 1];
                        j -= 1;
                    }
                    breaks[j] = t;
                    n += 1;
                }
            }
        }
    }
    // breaks[0] = 0 stays first; 1 sits where the insertion left it, last.
    let mut best = f(0.0).min(f(1.0));
    for w in breaks[..n].windows(2) {
        if let Some(t) = super::prune::piece_minimiser(a, d, lo, hi, [w[0], w[1]]) {
            best = best.min(f(t));
        }
    }
    best.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A clearance and its hint's triangle distance.
    type Variant = (
        fn(&ExactMesh, &Capsule, &ClearanceQuery, &mut u32) -> f64,
        fn(&ExactMesh, &ExactConvex, &Isometry3<f64>, u32) -> Option<f64>,
    );
    const VARIANTS: [Variant; 1] = [(capsule_mesh_clearance, convex_triangle_distance)];

    /// The segment-box distance agrees with a dense scan along the segment and is never over its ends'.
    #[test]
    fn segment_box_distance_matches_a_scan() {
        let mut next = test_support::uniform_centred(0x9e37_79b9_7f4a_7c15);
        for _ in 0..2000 {
            let a = Vector::new(next(), next(), next());
            let b = Vector::new(next(), next(), next());
            let c = Vector::new(next(), next(), next()) * 0.5;
            let h = Vector::new(next().abs(), next().abs(), next().abs()) * 0.3;
            let (lo, hi) = (c - h, c + h);
            let scan = (0..=4000)
                .map(|k| {
                    let x = a + (b - a) * (k as f64 / 4000.0);
                    box_gap(x, lo, hi).length()
                })
                .fold(f64::INFINITY, f64::min);
            let d = segment_box_distance(a, b, lo, hi);
            assert!(d <= scan + 1e-12 && d >= scan - 1e-3, "{d} against {scan}");
            assert!(d <= ends_box_distance(a, b, lo, hi), "the ends' distance bounds it");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        /// The clearance never exceeds parry's distance on the raw mesh (0 inside the solid), and is
        /// within `kappa` of it under the cap, for capsules anywhere around and inside the part, with and
        /// without a hint from a nearby pose; a hull's distance to one triangle is never under its distance.
        #[test]
        fn clearances_bound_parrys_distance(
            x in -0.02f64..0.14, y in -0.02f64..0.1, z in -0.01f64..0.06,
            ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0,
            len in 0.0f64..0.05, r in 0.001f64..0.012,
            kappa in prop_oneof![Just(1.0), 0.5f64..1.0], cap in 0.005f64..0.1,
        ) {
            let mesh = test_support::casting();
            let dir = Vector3::new(ax, ay, az).try_normalize(1e-9).unwrap_or(Vector3::z());
            let a = Point3::new(x, y, z);
            let capsule = Capsule::new(a, a + dir * len, r);
            let hull = test_support::box_hull(len, r);
            let iso = test_support::pose_along(a, &dir);
            let id = Isometry3::identity();
            let query = ClearanceQuery { cap_m: cap, kappa };
            for ((clearance, triangle_distance), hinted) in VARIANTS.into_iter().flat_map(|v| [(v, false), (v, true)]) {
                let truth = proximity(Placed::Capsule(&capsule), Placed::Mesh(&mesh, &id)).unwrap().distance_m.max(0.0);
                // A hint from the same capsule moved 5 mm.
                let mut hint = u32::MAX;
                if hinted {
                    let moved = Capsule::new(capsule.a + Vector3::x() * 0.005, capsule.b + Vector3::x() * 0.005, r);
                    clearance(&mesh, &moved, &ClearanceQuery { kappa: 1.0, ..query }, &mut hint);
                }
                let d = clearance(&mesh, &capsule, &query, &mut hint);
                // parry's distance is good to its tolerance.
                let tol = crate::collision::MESH_DISTANCE_TOL_M;
                prop_assert!(d <= truth + tol, "{d} over the distance {truth}");
                prop_assert!(d >= kappa * truth.min(cap) - tol, "{d} under kappa x {truth} (cap {cap})");
                // A hull's distance to the nearest triangle bounds its distance from above.
                let hull_truth = proximity(Placed::Convex(&hull, &iso), Placed::Mesh(&mesh, &id)).unwrap().distance_m.max(0.0);
                if let Some(upper) = triangle_distance(&mesh, &hull, &iso, hint) {
                    prop_assert!(upper >= hull_truth - tol, "{upper} under the hull's distance {hull_truth}");
                }
            }
        }

        /// On the casting turned off the axes (its merged surface carries a slack) the clearance still
        /// never exceeds parry's distance, and a hull's distance to the hinted triangle never falls
        /// under the hull's distance to the mesh.
        #[test]
        fn turned_clearances_bound_parrys_distance(
            x in -0.02f64..0.14, y in -0.02f64..0.1, z in -0.01f64..0.06,
            ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0,
            len in 0.0f64..0.05, r in 0.001f64..0.012, cap in 0.005f64..0.1,
        ) {
            let flat = test_support::casting();
            let turn = Isometry3::from_parts(
                Vector3::new(0.3, -0.1, 0.2).into(),
                nalgebra::UnitQuaternion::from_euler_angles(0.4, -0.3, 0.9),
            );
            let mesh = ExactMesh::new(flat.vertices().iter().map(|v| turn * v).collect(), flat.triangles().to_vec()).unwrap();
            prop_assert!(mesh.surface().2 > 0.0);
            let dir = turn.rotation * Vector3::new(ax, ay, az).try_normalize(1e-9).unwrap_or(Vector3::z());
            let a = turn * Point3::new(x, y, z);
            let capsule = Capsule::new(a, a + dir * len, r);
            let hull = test_support::box_hull(len, r);
            let iso = test_support::pose_along(a, &dir);
            let id = Isometry3::identity();
            let tol = crate::collision::MESH_DISTANCE_TOL_M;
            let truth = proximity(Placed::Capsule(&capsule), Placed::Mesh(&mesh, &id)).unwrap().distance_m.max(0.0);
            let hull_truth = proximity(Placed::Convex(&hull, &iso), Placed::Mesh(&mesh, &id)).unwrap().distance_m.max(0.0);
            for (clearance, triangle_distance) in VARIANTS {
                let mut hint = u32::MAX;
                let d = clearance(&mesh, &capsule, &ClearanceQuery { cap_m: cap, kappa: 1.0 }, &mut hint);
                prop_assert!(d <= truth + tol, "{d} over the distance {truth}");
                if let Some(upper) = triangle_distance(&mesh, &hull, &iso, hint) {
                    prop_assert!(upper >= hull_truth - tol, "{upper} under the hull's distance {hull_truth}");
                }
            }
        }
    }
}
