//! Support maps of link hulls for the exact phase: hill climbing over the
//! hull's vertex graph instead of scanning every vertex, warm-started within
//! one query, and the capsule enclosing a hull that prunes mesh nodes.

use super::*;

type Aabb = parry3d_f64::bounding_volume::Aabb;

/// A convex polytope's support map by hill climbing over its vertex graph: on a convex polytope a
/// vertex no neighbour improves on is the farthest in that direction, so a query visits a path of
/// vertices instead of all of them (a fitted link hull has a few hundred).
pub(super) struct Climb {
    pub(super) points: Vec<Vector>,
    /// Neighbours of vertex k: `neighbours[offsets[k]..offsets[k + 1]]`.
    offsets: Vec<u32>,
    neighbours: Vec<u32>,
    /// The neighbours' points, in `neighbours`' order: a step reads one contiguous run.
    neighbour_points: Vec<Vector>,
    /// Starting vertices: the extremes along +-x, +-y, +-z (the best of them starts the climb).
    starts: [u32; 6],
    /// Their points.
    start_points: [Vector; 6],
    /// The polytope's edges (vertex pairs), for clipping it to a slab.
    pub(super) edges: Vec<[u32; 2]>,
    /// A capsule enclosing the polytope (axis ends, radius; own frame): its principal axis over the
    /// vertices' span, the radius their largest distance from that line.
    pub(super) bound: (Vector, Vector, f64),
    /// The polytope's support value along each of [`dop_directions`] (own frame): it lies in those 26
    /// half-spaces (a discrete oriented polytope around it).
    pub(super) dop: [f64; DOP],
    /// The vertices' mean (own frame): a point inside the polytope.
    pub(super) centre: Vector,
}

/// Directions of a hull's discrete oriented polytope ([`Climb::dop`]).
pub(super) const DOP: usize = 26;

/// The 26 unit directions of [`Climb::dop`]: the axes, the face diagonals and the corner diagonals, both ways.
pub(super) fn dop_directions() -> [Vector; DOP] {
    let mut out = [Vector::ZERO; DOP];
    let mut n = 0;
    for x in -1i32..=1 {
        for y in -1i32..=1 {
            for z in -1i32..=1 {
                if (x, y, z) != (0, 0, 0) {
                    out[n] = Vector::new(x as f64, y as f64, z as f64).normalize();
                    n += 1;
                }
            }
        }
    }
    out
}

/// A hull's discrete oriented polytope posed in the mesh frame: per direction, the posed unit normal and
/// the support value there, so the hull lies in every half-space `n . x <= h`.
pub(super) struct PosedDop([(Vector, f64); DOP]);

impl PosedDop {
    /// [`Climb::dop`] posed by `mesh_from_own`.
    pub(super) fn new(climb: &Climb, mesh_from_own: &Pose) -> PosedDop {
        let dirs = dop_directions();
        PosedDop(std::array::from_fn(|k| {
            let n = mesh_from_own.rotation * dirs[k];
            (n, climb.dop[k] + n.dot(mesh_from_own.translation))
        }))
    }
    /// True when one of the half-spaces, grown by `margin` (and 1e-12 m against rounding), leaves every
    /// point of the box `lo`-`hi` outside: then no point of the box comes within `margin` of the hull.
    pub(super) fn beyond_box(&self, lo: Vector, hi: Vector, margin: f64) -> bool {
        let (c, e) = ((lo + hi) * 0.5, (hi - lo) * 0.5);
        let gap = margin + 1e-12;
        self.0.iter().any(|&(n, h)| n.dot(c) - n.abs().dot(e) - h > gap)
    }
    /// [`Self::beyond_box`] for a triangle.
    pub(super) fn beyond_triangle(&self, t: [Vector; 3], margin: f64) -> bool {
        let gap = margin + 1e-12;
        self.0
            .iter()
            .any(|&(n, h)| n.dot(t[0]).min(n.dot(t[1])).min(n.dot(t[2])) - h > gap)
    }
}

impl Climb {
    pub(super) fn of(shape: &ConvexPolyhedron) -> Climb {
        let points = shape.points().to_vec();
        let mut adj = vec![Vec::new(); points.len()];
        let edges: Vec<[u32; 2]> = shape.edges().iter().map(|e| e.vertices).collect();
        for e in shape.edges() {
            let [a, b] = e.vertices;
            adj[a as usize].push(b);
            adj[b as usize].push(a);
        }
        let mut offsets = vec![0u32];
        let mut neighbours = Vec::new();
        for mut list in adj {
            list.sort_unstable();
            list.dedup();
            neighbours.extend(list);
            offsets.push(neighbours.len() as u32);
        }
        let axes = [Vector::X, -Vector::X, Vector::Y, -Vector::Y, Vector::Z, -Vector::Z];
        let starts = axes.map(|d| parry3d_f64::utils::point_cloud_support_point_id(d, &points) as u32);
        let bound = enclosing_capsule(&points);
        let neighbour_points = neighbours.iter().map(|&n| points[n as usize]).collect();
        let start_points = starts.map(|s| points[s as usize]);
        let dirs = dop_directions();
        let dop = std::array::from_fn(|k| points.iter().map(|p| p.dot(dirs[k])).fold(f64::NEG_INFINITY, f64::max));
        let centre = points.iter().fold(Vector::ZERO, |s, p| s + *p) / points.len().max(1) as f64;
        Climb {
            centre,
            points,
            offsets,
            neighbours,
            neighbour_points,
            starts,
            start_points,
            edges,
            bound,
            dop,
        }
    }
}

/// A capsule around a point set: the principal axis through the centroid, spanning the points'
/// projections, radius the largest distance of a point from the axis line (so from the segment too).
fn enclosing_capsule(points: &[Vector]) -> (Vector, Vector, f64) {
    let n = points.len().max(1) as f64;
    let mean = points.iter().fold(Vector::ZERO, |s, p| s + *p) / n;
    let mut cov = nalgebra::Matrix3::zeros();
    for p in points {
        let d = nalgebra::Vector3::new(p.x - mean.x, p.y - mean.y, p.z - mean.z);
        cov += d * d.transpose();
    }
    let eig = nalgebra::SymmetricEigen::new(cov);
    let u = eig.eigenvectors.column(eig.eigenvalues.imax()).normalize();
    let u = Vector::new(u.x, u.y, u.z);
    let (mut t0, mut t1, mut r) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for p in points {
        let t = (*p - mean).dot(u);
        t0 = t0.min(t);
        t1 = t1.max(t);
        r = r.max((*p - mean - u * t).length());
    }
    (mean + u * t0, mean + u * t1, r)
}

impl Climb {
    /// The vertex farthest along `dir`, climbing from the best of the axis extremes and `from`.
    fn climb_from(&self, dir: Vector, from: Option<u32>) -> u32 {
        let mut best = self.starts[0];
        let mut best_dot = self.start_points[0].dot(dir);
        for (&s, v) in self.starts[1..].iter().zip(&self.start_points[1..]) {
            let d = v.dot(dir);
            if d > best_dot {
                best = s;
                best_dot = d;
            }
        }
        if let Some(s) = from {
            let d = self.points[s as usize].dot(dir);
            if d > best_dot {
                best = s;
                best_dot = d;
            }
        }
        loop {
            let (lo, hi) = (
                self.offsets[best as usize] as usize,
                self.offsets[best as usize + 1] as usize,
            );
            let mut moved = false;
            for (&n, v) in self.neighbours[lo..hi].iter().zip(&self.neighbour_points[lo..hi]) {
                let d = v.dot(dir);
                if d > best_dot {
                    best = n;
                    best_dot = d;
                    moved = true;
                }
            }
            if !moved {
                return best;
            }
        }
    }
}

impl SupportMap for Climb {
    fn local_support_point(&self, dir: Vector) -> Vector {
        self.points[self.climb_from(dir, None) as usize]
    }
}

/// A [`Climb`] for one query: each climb also starts from the vertex the previous one ended at (GJK's
/// successive directions, and the box's, are mostly close, so the path is short). Any start finds the
/// farthest vertex: on a convex polytope a vertex no neighbour improves on is the farthest.
pub(super) struct Warm<'a> {
    climb: &'a Climb,
    last: std::cell::Cell<Option<u32>>,
}

impl<'a> Warm<'a> {
    pub(super) fn new(climb: &'a Climb) -> Self {
        Warm {
            climb,
            last: std::cell::Cell::new(None),
        }
    }
    /// The box of the polytope posed by `pose`: its farthest vertices along the frame's axes (the same
    /// vertices as a scan of all of them), grown by 1e-12 m against the rounding of the posed points.
    pub(super) fn aabb(&self, pose: &Pose) -> Aabb {
        let inv = pose.rotation.inverse();
        let mut lo = Vector::ZERO;
        let mut hi = Vector::ZERO;
        for k in 0..3 {
            let axis = Vector::AXES[k];
            hi[k] = pose.transform_point(self.local_support_point(inv * axis))[k];
            lo[k] = pose.transform_point(self.local_support_point(inv * -axis))[k];
        }
        Aabb::new(lo - Vector::splat(1e-12), hi + Vector::splat(1e-12))
    }
}

impl SupportMap for Warm<'_> {
    fn local_support_point(&self, dir: Vector) -> Vector {
        let v = self.climb.climb_from(dir, self.last.get());
        self.last.set(Some(v));
        self.climb.points[v as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::super::*;
    use super::*;

    fn pt(v: Vector) -> Point3<f64> {
        Point3::new(v.x, v.y, v.z)
    }

    /// The hull of 300 points drawn from `next` in a 0.2 x 0.05 x 0.08 m box.
    fn scattered_hull(next: &mut impl FnMut() -> f64) -> ExactConvex {
        let points: Vec<Point3<f64>> = (0..300)
            .map(|_| Point3::new(0.2 * next(), 0.05 * next(), 0.08 * next()))
            .collect();
        ExactConvex::hull(&points).unwrap()
    }

    /// The hill climb finds the same support value as a scan of every vertex, on a hull of 300 scattered
    /// points, cold and warm-started (one query's successive directions); the warm box is the posed
    /// hull's box; the slab bound holds every vertex.
    #[test]
    fn climb_matches_the_full_scan() {
        let mut next = test_support::uniform_centred(0x2545_f491_4f6c_dd1d);
        let hull = scattered_hull(&mut next);
        let warm = Warm::new(&hull.climb);
        for _ in 0..2000 {
            let dir = Vector::new(next(), next(), next());
            let scan = parry3d_f64::utils::point_cloud_support_point(dir, hull.shape.points()).dot(dir);
            assert!((hull.climb.local_support_point(dir).dot(dir) - scan).abs() < 1e-15);
            assert!((warm.local_support_point(dir).dot(dir) - scan).abs() < 1e-15);
        }
        for _ in 0..50 {
            let iso = Isometry3::new(
                Vector3::new(next(), next(), next()),
                Vector3::new(next(), next(), next()) * 6.0,
            );
            let posed = pose(&iso);
            // Every posed vertex lies in the slab bound's half-spaces, and the bound drops no box or
            // triangle that holds one.
            let dop = PosedDop::new(&hull.climb, &posed);
            for v in &hull.climb.points {
                let x = posed.transform_point(*v);
                assert!(dop.0.iter().all(|&(n, h)| n.dot(x) <= h + 1e-12));
                let e = Vector::splat(1e-3);
                assert!(!dop.beyond_box(x - e, x + e, 0.0));
                assert!(!dop.beyond_triangle([x, x + Vector::X, x + Vector::Y], 0.0));
            }
            let (ours, parry) = (warm.aabb(&posed), hull.shape.compute_aabb(&posed));
            assert!(
                (ours.mins - parry.mins).abs().max_element() <= 2e-12,
                "{ours:?} vs {parry:?}"
            );
            assert!(
                (ours.maxs - parry.maxs).abs().max_element() <= 2e-12,
                "{ours:?} vs {parry:?}"
            );
            assert!(ours.mins.cmple(parry.mins).all() && ours.maxs.cmpge(parry.maxs).all());
        }
        let (a, b, r) = hull.climb.bound;
        for v in &hull.climb.points {
            let (x, y) = crate::capsule::segment_segment(&pt(a), &pt(b), &pt(*v), &pt(*v));
            assert!((y - x).norm() <= r + 1e-12, "the enclosing capsule holds every vertex");
        }
    }

    /// Hull-box queries through the climb ([`within_margin`], [`intersects`], [`proximity`]) agree with parry's own on
    /// the hull's `ConvexPolyhedron`, at random poses near, touching and overlapping a box.
    #[test]
    fn hull_box_queries_match_parry() {
        let mut next = test_support::uniform_centred(0x9e37_79b9_7f4a_7c15);
        let hull = scattered_hull(&mut next);
        let obb = Obb::new(
            Point3::new(0.05, -0.02, 0.01),
            Vector3::new(0.06, 0.1, 0.04),
            nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 0.9),
        )
        .unwrap();
        let (mut near, mut far) = (0, 0);
        for _ in 0..3000 {
            let iso = Isometry3::new(
                Vector3::new(next(), next(), next()) * 0.5,
                Vector3::new(next(), next(), next()) * 6.0,
            );
            let (pa, pb) = (pose(&iso), pose(&obb.world_from_box()));
            let cuboid = Cuboid::new(v(&obb.half_extents_m));
            let margin = 0.02 * (next() + 0.5);
            let parry_near = !matches!(
                query::closest_points(&pa, &hull.shape, &pb, &cuboid, margin),
                Ok(query::ClosestPoints::Disjoint)
            );
            let (a, b) = (Placed::Convex(&hull, &iso), Placed::Obb(&obb));
            assert_eq!(within_margin(a, b, margin), parry_near);
            assert_eq!(within_margin(b, a, margin), parry_near);
            let parry_hit = query::intersection_test(&pa, &hull.shape, &pb, &cuboid)
                .unwrap()
                .intersecting;
            assert_eq!((intersects(a, b), intersects(b, a)), (parry_hit, parry_hit));
            let d = query::distance(&pa, &hull.shape, &pb, &cuboid).unwrap().distance;
            let ours = proximity(a, b).unwrap();
            assert!(
                d <= 0.0 || (ours.distance_m - d).abs() < 1e-12,
                "{} vs {d}",
                ours.distance_m
            );
            if d > 0.0 {
                let (x, y) = (ours.point_a, ours.point_b);
                assert!(
                    ((y - x).norm() - d).abs() < 1e-9,
                    "closest points {} apart, distance {d}",
                    (y - x).norm()
                );
                let back = proximity(b, a).unwrap();
                assert!((back.distance_m - d).abs() < 1e-12 && (back.point_a - y).norm() < 1e-9);
            }
            if parry_near {
                near += 1;
            } else {
                far += 1;
            }
        }
        assert!(near > 300 && far > 300, "{near} near, {far} far");
    }
}
