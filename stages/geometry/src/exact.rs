//! The one bridge to parry3d-f64 (which speaks glam since 0.26): every
//! nalgebra <-> glam conversion and every parry call lives here. Exact
//! signed distances and closest points between capsules, oriented boxes and
//! triangle meshes (BVH-accelerated); callers see only nalgebra types.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::query::{self, PointQuery};
use parry3d_f64::shape::{Capsule as PCapsule, ConvexPolyhedron, Cuboid, Shape, SupportMap, TriMesh, TriMeshFlags};

use crate::capsule::Capsule;
use crate::obstacle::Obb;

fn v(p: &Vector3<f64>) -> Vector {
    Vector::new(p.x, p.y, p.z)
}
fn p(p: &Point3<f64>) -> Vector {
    Vector::new(p.x, p.y, p.z)
}
fn back(x: Vector) -> Point3<f64> {
    Point3::new(x.x, x.y, x.z)
}
fn pose(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation.quaternion();
    Pose::from_parts(v(&iso.translation.vector), Rotation::from_xyzw(q.i, q.j, q.k, q.w))
}

/// A triangle mesh with its BVH, for exact queries. Vertices in metres, in the owner's frame.
pub struct ExactMesh {
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    trimesh: TriMesh,
    oriented: bool,
    patches: Patches,
}

impl std::fmt::Debug for ExactMesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExactMesh")
            .field("vertices", &self.vertices.len())
            .field("triangles", &self.triangles.len())
            .finish()
    }
}

impl ExactMesh {
    /// Builds the BVH; `Err` names why parry rejected the mesh. A closed mesh wound inside out (negative
    /// enclosed volume, as in STL files whose facets list their vertices clockwise) bounds the same solid:
    /// its triangles are turned so inside/outside tests see it the right way round.
    pub fn new(vertices: Vec<Point3<f64>>, mut triangles: Vec<[u32; 3]>) -> Result<Self, String> {
        // A solid needs every directed edge once and its reverse once: closed, manifold, consistently wound.
        let mut edges = std::collections::HashMap::with_capacity(3 * triangles.len());
        for t in &triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0u32) += 1;
            }
        }
        let closed = edges
            .iter()
            .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1));
        let indexed = triangles.iter().flatten().all(|&k| (k as usize) < vertices.len());
        if closed && indexed && signed_volume(&vertices, &triangles) < 0.0 {
            for t in &mut triangles {
                t.swap(1, 2);
            }
        }
        let pv: Vec<Vector> = vertices.iter().map(p).collect();
        // Oriented pseudo-normals let point queries tell inside from outside; fall back when the topology is not manifold.
        let (trimesh, oriented) = match TriMesh::with_flags(
            pv.clone(),
            triangles.clone(),
            TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES,
        ) {
            Ok(m) => (m, true),
            Err(_) => (
                TriMesh::new(pv, triangles.clone()).map_err(|e| format!("{e:?}"))?,
                false,
            ),
        };
        let patches = Patches::of(&trimesh);
        Ok(ExactMesh {
            vertices,
            triangles,
            trimesh,
            oriented: oriented && closed,
            patches,
        })
    }
    /// Vertices (m).
    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }
    /// Triangles (vertex indices).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
    /// True when inside/outside tests are reliable: closed, manifold and consistently oriented
    /// (every directed edge once, its reverse once).
    pub fn is_oriented(&self) -> bool {
        self.oriented
    }
    /// Distance (m) from `point` (mesh frame) to the nearest triangle.
    pub fn surface_distance(&self, point: &Point3<f64>) -> f64 {
        let proj = self.trimesh.project_local_point(p(point), false);
        (back(proj.point) - point).norm()
    }
    /// True when `point` (mesh frame) lies inside the closed mesh.
    pub fn contains(&self, point: &Point3<f64>) -> bool {
        self.oriented && self.trimesh.contains_point(&Pose::identity(), p(point))
    }
}

/// The triangles of a mesh grouped by the plane they lie in. A convex shape wholly on one side of a
/// group's plane, farther than the margin, misses every triangle of the group: one support query per
/// group instead of one GJK per triangle (a machined face meshed finely is thousands of triangles on one plane).
struct Patches {
    /// Group of each triangle (parry's triangle order, which is the BVH's leaf order).
    of_triangle: Vec<u32>,
    /// Per group: unit normal, offset (n . x on the plane, m) and how far a vertex of the group
    /// may sit from the plane (m; infinite for a degenerate triangle, which is never cleared this way).
    planes: Vec<(Vector, f64, f64)>,
}

impl Patches {
    fn of(mesh: &TriMesh) -> Patches {
        let (vs, ts) = (mesh.vertices(), mesh.indices());
        // Planes equal to a nanometre (and 1e-9 in the normal) share a group; the tolerance pass below
        // makes the verdict exact whatever the rounding put together.
        let key = |x: f64| (x * 1e9).round() as i64;
        let mut groups = std::collections::HashMap::new();
        let mut planes: Vec<(Vector, f64, f64)> = Vec::new();
        let mut of_triangle = Vec::with_capacity(ts.len());
        for t in ts {
            let [a, b, c] = t.map(|k| vs[k as usize]);
            let n = (b - a).cross(c - a);
            let len = n.length();
            let id = if len > 0.0 && len.is_finite() {
                let n = n / len;
                let off = n.dot(a);
                *groups
                    .entry([key(n.x), key(n.y), key(n.z), key(off)])
                    .or_insert_with(|| {
                        planes.push((n, off, 0.0));
                        planes.len() as u32 - 1
                    })
            } else {
                planes.push((Vector::Z, 0.0, f64::INFINITY));
                planes.len() as u32 - 1
            };
            of_triangle.push(id);
        }
        for (t, &id) in ts.iter().zip(&of_triangle) {
            let (n, off, tol) = &mut planes[id as usize];
            for &k in t {
                *tol = tol.max((n.dot(vs[k as usize]) - *off).abs());
            }
        }
        Patches { of_triangle, planes }
    }
}

/// What [`near_triangles`] knows of a shape's extent, to keep only the triangles of a plane group
/// that can come near it.
enum Extent<'a> {
    /// A capsule: its axis (mesh frame) and radius.
    Capsule(Vector, Vector, f64),
    /// A polytope: its vertices in the mesh frame and its edges.
    Polytope(Vec<Vector>, &'a [[u32; 2]]),
    /// Only the bounding box.
    Box,
}

impl Extent<'_> {
    /// The box (mesh frame) of the shape's part within `w` of the plane `n . x = off`, grown by `grow`:
    /// every point of the shape that comes within `grow` of a triangle lying within `w - grow` of the plane
    /// is inside it. `None` when no part of the shape is that close to the plane.
    fn slab_box(&self, n: Vector, off: f64, w: f64, grow: f64) -> Option<parry3d_f64::bounding_volume::Aabb> {
        use parry3d_f64::bounding_volume::Aabb;
        // The clipped pieces of segments p-q to the slab |n . x - off| <= w.
        let mut lo = Vector::splat(f64::INFINITY);
        let mut hi = Vector::splat(f64::NEG_INFINITY);
        let mut clip = |p: Vector, q: Vector, w: f64| {
            let (sp, sq) = (n.dot(p) - off, n.dot(q) - off);
            let (mut t0, mut t1) = (0.0f64, 1.0f64);
            let ds = sq - sp;
            if ds.abs() < 1e-300 {
                if sp.abs() > w {
                    return;
                }
            } else {
                let (ta, tb) = ((-w - sp) / ds, (w - sp) / ds);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
                if t0 > t1 {
                    return;
                }
            }
            for t in [t0, t1] {
                let x = p + (q - p) * t;
                lo = lo.min(x);
                hi = hi.max(x);
            }
        };
        match self {
            Extent::Capsule(a, b, r) => {
                clip(*a, *b, w + r);
                if lo.x > hi.x {
                    return None;
                }
                return Some(Aabb::new(lo - Vector::splat(r + grow), hi + Vector::splat(r + grow)));
            }
            Extent::Polytope(pts, edges) => {
                for v in pts {
                    clip(*v, *v, w);
                }
                for &[i, j] in *edges {
                    clip(pts[i as usize], pts[j as usize], w);
                }
            }
            Extent::Box => {
                return Some(Aabb::new(
                    Vector::splat(f64::NEG_INFINITY),
                    Vector::splat(f64::INFINITY),
                ))
            }
        }
        (lo.x <= hi.x).then(|| Aabb::new(lo - Vector::splat(grow), hi + Vector::splat(grow)))
    }
}

/// True when a convex shape (posed in the mesh's frame by `mesh_from_shape`, given by its support
/// map, its extent and its box in the mesh's frame) comes within `margin_m` of a triangle of `mesh`
/// (touches one at zero margin). Of the BVH's candidates, a group whose plane separates the shape by more
/// than the margin is skipped whole; of the others, a triangle is tried (GJK) only when its box meets the
/// box of the shape's part near the group's plane.
fn near_triangles<S: SupportMap + ?Sized>(
    mesh: &ExactMesh,
    mesh_from_shape: &Pose,
    support: &S,
    extent: &Extent<'_>,
    aabb: &parry3d_f64::bounding_volume::Aabb,
    margin_m: f64,
) -> bool {
    use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
    use parry3d_f64::query::details::{
        closest_points_support_map_support_map, intersection_test_support_map_support_map,
    };
    let margin = margin_m.max(0.0);
    let aabb = aabb.loosened(margin);
    // Groups already judged in this query: (group, box of the shape near its plane; None = separated).
    let mut judged: Vec<(u32, Option<Aabb>)> = Vec::new();
    // The triangles sit in the mesh frame: their pose relative to the shape.
    let shape_from_mesh = mesh_from_shape.inverse();
    let (vs, ts) = (mesh.trimesh.vertices(), mesh.trimesh.indices());
    let query_node = parry3d_f64::partitioning::BvhNode::leaf(aabb, 0);
    // A capsule also prunes the nodes its axis passes farther than radius plus margin from (closed form).
    let reaches = |node: &parry3d_f64::partitioning::BvhNode| match extent {
        Extent::Capsule(p, q, r) => {
            let (lo, hi) = (node.mins(), node.maxs());
            let pt = |v: Vector| Point3::new(v.x, v.y, v.z);
            crate::obstacle::Obb::from_aabb(pt(lo), pt(hi))
                .is_ok_and(|b| crate::obstacle::segment_obb_distance(&pt(*p), &pt(*q), &b).0 <= r + margin)
        }
        _ => true,
    };
    let mut last: Option<(u32, Option<Aabb>)> = None;
    for i in mesh
        .trimesh
        .bvh()
        .leaves(|node| node.intersects(&query_node) && reaches(node))
    {
        let group = mesh.patches.of_triangle[i as usize];
        // Neighbouring leaves mostly share a group: look at the last one before the list.
        let known = match last {
            Some((g, b)) if g == group => Some(b),
            _ => judged.iter().find(|(g, _)| *g == group).map(|&(_, b)| b),
        };
        let near_box = match known {
            Some(b) => b,
            None => {
                let (n, off, tol) = mesh.patches.planes[group as usize];
                let b = if !tol.is_finite() {
                    Some(aabb)
                } else {
                    let w = margin + tol;
                    let hi = n.dot(support.support_point(mesh_from_shape, n)) - off;
                    let lo = n.dot(support.support_point(mesh_from_shape, -n)) - off;
                    if lo > w || hi < -w {
                        None
                    } else {
                        extent.slab_box(n, off, w, margin)
                    }
                };
                judged.push((group, b));
                b
            }
        };
        last = Some((group, near_box));
        let Some(near_box) = near_box else {
            continue;
        };
        let [a, b, c] = ts[i as usize].map(|k| vs[k as usize]);
        if !near_box.intersects(&Aabb::new(a.min(b).min(c), a.max(b).max(c))) {
            continue;
        }
        let near = if let Extent::Capsule(p, q, r) = extent {
            // Closed form for a capsule: its axis against the triangle.
            let pt = |v: Vector| Point3::new(v.x, v.y, v.z);
            // The triangle's sphere about its centroid first: most candidates lie beside the axis.
            let centre = (a + b + c) / 3.0;
            let spread = (a - centre)
                .length()
                .max((b - centre).length())
                .max((c - centre).length());
            let axis = *q - *p;
            let t = ((centre - *p).dot(axis) / axis.length_squared().max(1e-300)).clamp(0.0, 1.0);
            (centre - (*p + axis * t)).length() <= r + margin + spread
                && crate::capsule::segment_triangle_distance(&pt(*p), &pt(*q), &pt(a), &pt(b), &pt(c)) <= r + margin
        } else if margin_m > 0.0 {
            let tri = mesh.trimesh.triangle(i);
            !matches!(
                closest_points_support_map_support_map(&shape_from_mesh, support, &tri, margin_m),
                query::ClosestPoints::Disjoint
            )
        } else {
            intersection_test_support_map_support_map(&shape_from_mesh, support, &mesh.trimesh.triangle(i))
        };
        if near {
            return true;
        }
    }
    false
}

/// [`near_triangles`] for a placed shape against a mesh; `None` for a pair it does not cover (mesh-mesh).
fn mesh_near(a: &Placed<'_>, b: &Placed<'_>, margin_m: f64) -> Option<bool> {
    let (m, world_from_mesh, other) = match (a, b) {
        (Placed::Mesh(m, iso), o) | (o, Placed::Mesh(m, iso)) if !matches!(o, Placed::Mesh(..)) => (*m, *iso, o),
        _ => return None,
    };
    let (world_from_other, shape) = lower(other);
    let rel = pose(&world_from_mesh.inverse()) * world_from_other;
    let aabb = shape.shape().compute_aabb(&rel);
    Some(match (other, &shape) {
        (Placed::Convex(c, _), _) => {
            let points = c.climb.points.iter().map(|v| rel.transform_point(*v)).collect();
            near_triangles(
                m,
                &rel,
                &c.climb,
                &Extent::Polytope(points, &c.climb.edges),
                &aabb,
                margin_m,
            )
        }
        (_, Owned::Capsule(c)) => {
            let ends = Extent::Capsule(
                rel.transform_point(c.segment.a),
                rel.transform_point(c.segment.b),
                c.radius,
            );
            near_triangles(m, &rel, c, &ends, &aabb, margin_m)
        }
        (_, Owned::Cuboid(c)) => near_triangles(m, &rel, c, &Extent::Box, &aabb, margin_m),
        _ => return None,
    })
}

/// The volume a triangle surface encloses by the divergence theorem (m^3): positive when wound
/// counter-clockwise seen from outside.
fn signed_volume(vertices: &[Point3<f64>], triangles: &[[u32; 3]]) -> f64 {
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|k| vertices[k as usize].coords);
            a.dot(&b.cross(&c))
        })
        .sum::<f64>()
        / 6.0
}

/// A convex polyhedron (the convex hull of a point set) for exact queries. Points in metres, owner's frame.
pub struct ExactConvex {
    vertices: Vec<Point3<f64>>,
    centroid: Point3<f64>,
    shape: ConvexPolyhedron,
    climb: Climb,
}

/// A convex polytope's support map by hill climbing over its vertex graph: on a convex polytope a
/// vertex no neighbour improves on is the farthest in that direction, so a query visits a path of
/// vertices instead of all of them (a fitted link hull has a few hundred).
struct Climb {
    points: Vec<Vector>,
    /// Neighbours of vertex k: `neighbours[offsets[k]..offsets[k + 1]]`.
    offsets: Vec<u32>,
    neighbours: Vec<u32>,
    /// Starting vertices: the extremes along +-x, +-y, +-z (the best of them starts the climb).
    starts: [u32; 6],
    /// The polytope's edges (vertex pairs), for clipping it to a slab.
    edges: Vec<[u32; 2]>,
}

impl Climb {
    fn of(shape: &ConvexPolyhedron) -> Climb {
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
        Climb {
            points,
            offsets,
            neighbours,
            starts,
            edges,
        }
    }
}

impl SupportMap for Climb {
    fn local_support_point(&self, dir: Vector) -> Vector {
        let mut best = self.starts[0];
        let mut best_dot = self.points[best as usize].dot(dir);
        for &s in &self.starts[1..] {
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
            for &n in &self.neighbours[lo..hi] {
                let d = self.points[n as usize].dot(dir);
                if d > best_dot {
                    best = n;
                    best_dot = d;
                    moved = true;
                }
            }
            if !moved {
                return self.points[best as usize];
            }
        }
    }
}

impl std::fmt::Debug for ExactConvex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExactConvex")
            .field("vertices", &self.vertices.len())
            .finish()
    }
}

impl ExactConvex {
    /// The convex hull of `points`; `Err` when they are fewer than four, not finite or flat.
    pub fn hull(points: &[Point3<f64>]) -> Result<Self, String> {
        if points.len() < 4 {
            return Err(format!("{} points; a hull needs at least 4", points.len()));
        }
        if let Some(i) = points.iter().position(|q| !q.coords.iter().all(|c| c.is_finite())) {
            return Err(format!("point {i} is not finite"));
        }
        let pv: Vec<Vector> = points.iter().map(p).collect();
        let shape = ConvexPolyhedron::from_convex_hull(&pv).ok_or("the points are flat (no volume)")?;
        let vertices: Vec<Point3<f64>> = shape.points().iter().map(|v| back(*v)).collect();
        let centroid =
            Point3::from(vertices.iter().fold(Vector3::zeros(), |s, v| s + v.coords) / vertices.len() as f64);
        let climb = Climb::of(&shape);
        Ok(ExactConvex {
            vertices,
            centroid,
            shape,
            climb,
        })
    }
    /// Hull vertices (m).
    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }
    /// Volume (m^3).
    pub fn volume_m3(&self) -> f64 {
        use parry3d_f64::shape::Shape as _;
        self.shape.mass_properties(1.0).mass()
    }
}

/// How far a stored hull vertex may sit from the true hull (m): model files keep hull points to 0.01 mm,
/// and the exact phase grows every hull query by this much so rounding never clears a contact.
pub const HULL_ROUNDING_M: f64 = 1e-5;

/// The facets of a point set's convex hull: outward unit normal and area (m^2) of each triangle.
pub fn hull_facets(points: &[Point3<f64>]) -> Vec<(Vector3<f64>, f64)> {
    let pv: Vec<Vector> = points.iter().map(p).collect();
    let (vertices, triangles) = parry3d_f64::transformation::convex_hull(&pv);
    triangles
        .iter()
        .filter_map(|t| {
            let [a, b, c] = t.map(|k| back(vertices[k as usize]));
            let n = (b - a).cross(&(c - a));
            let area = 0.5 * n.norm();
            n.try_normalize(1e-18).map(|n| (n, area))
        })
        .collect()
}

/// The convex hull of a point set as its vertices only (m), for writing derived hull data.
pub fn hull_vertices(points: &[Point3<f64>]) -> Result<Vec<Point3<f64>>, String> {
    Ok(ExactConvex::hull(points)?.vertices)
}

/// Exact proximity of two shapes: signed distance (negative = penetration depth) and a closest point on each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Proximity {
    /// Signed distance (m).
    pub distance_m: f64,
    /// Closest point on the first shape (world).
    pub point_a: Point3<f64>,
    /// Closest point on the second shape (world).
    pub point_b: Point3<f64>,
}

/// A shape placed in the world, for exact queries.
#[derive(Clone, Copy)]
pub enum Placed<'a> {
    /// A capsule in world coordinates.
    Capsule(&'a Capsule),
    /// An oriented box.
    Obb(&'a Obb),
    /// A mesh posed by `world_from_mesh`.
    Mesh(&'a ExactMesh, &'a Isometry3<f64>),
    /// A convex polyhedron posed by `world_from_convex`.
    Convex(&'a ExactConvex, &'a Isometry3<f64>),
}

enum Owned<'a> {
    Capsule(PCapsule),
    Cuboid(Cuboid),
    Mesh(&'a TriMesh),
    Convex(&'a ConvexPolyhedron),
}

impl Owned<'_> {
    fn shape(&self) -> &dyn Shape {
        match self {
            Owned::Capsule(c) => c,
            Owned::Cuboid(c) => c,
            Owned::Mesh(m) => *m,
            Owned::Convex(c) => *c,
        }
    }
}

fn lower<'a>(s: &Placed<'a>) -> (Pose, Owned<'a>) {
    match s {
        Placed::Capsule(c) => (
            Pose::identity(),
            Owned::Capsule(PCapsule::new(p(&c.a), p(&c.b), c.radius_m)),
        ),
        Placed::Obb(b) => (
            pose(&b.world_from_box()),
            Owned::Cuboid(Cuboid::new(v(&b.half_extents_m))),
        ),
        Placed::Mesh(m, iso) => (pose(iso), Owned::Mesh(&m.trimesh)),
        Placed::Convex(c, iso) => (pose(iso), Owned::Convex(&c.shape)),
    }
}

/// A point certainly inside a shape (used to detect a shape fully inside a closed mesh).
fn interior_point(s: &Placed<'_>) -> Point3<f64> {
    match s {
        Placed::Capsule(c) => c.a,
        Placed::Obb(b) => b.centre,
        Placed::Mesh(m, iso) => *iso * m.vertices.first().copied().unwrap_or_else(Point3::origin),
        Placed::Convex(c, iso) => *iso * c.centroid,
    }
}

fn inside_mesh(mesh: &Placed<'_>, other: &Placed<'_>) -> bool {
    match mesh {
        Placed::Mesh(m, iso) => m.contains(&(iso.inverse() * interior_point(other))),
        _ => false,
    }
}

/// Exact signed distance and closest points; `None` if parry does not support the pair.
///
/// # Performance
/// Capsule-box: GJK/EPA, about a microsecond. Mesh pairs: BVH traversal, O(log n) typical.
pub fn proximity(a: Placed<'_>, b: Placed<'_>) -> Option<Proximity> {
    let (pa, sa) = lower(&a);
    let (pb, sb) = lower(&b);
    let contained = inside_mesh(&a, &b) || inside_mesh(&b, &a);
    let d = query::distance(&pa, sa.shape(), &pb, sb.shape()).ok()?.distance;
    if d > 0.0 && !contained {
        return match query::closest_points(&pa, sa.shape(), &pb, sb.shape(), f64::MAX).ok()? {
            query::ClosestPoints::WithinMargin(x, y) => Some(Proximity {
                distance_m: d,
                point_a: back(x),
                point_b: back(y),
            }),
            _ => Some(Proximity {
                distance_m: d,
                point_a: back(pa.translation),
                point_b: back(pb.translation),
            }),
        };
    }
    match query::contact(&pa, sa.shape(), &pb, sb.shape(), 0.0) {
        Ok(Some(c)) => Some(Proximity {
            distance_m: c.dist.min(0.0),
            point_a: back(c.point1),
            point_b: back(c.point2),
        }),
        _ => {
            let x = interior_point(&a);
            let y = interior_point(&b);
            Some(Proximity {
                distance_m: 0.0,
                point_a: x,
                point_b: y,
            })
        }
    }
}

/// True when the two shapes come within `margin_m` of each other (one pruned traversal: parry's closest
/// points with `margin_m` as the maximum distance; a shape inside a closed mesh counts).
pub fn within_margin(a: Placed<'_>, b: Placed<'_>, margin_m: f64) -> bool {
    let (pa, sa) = lower(&a);
    let (pb, sb) = lower(&b);
    if inside_mesh(&a, &b) || inside_mesh(&b, &a) {
        return true;
    }
    if let Some(near) = mesh_near(&a, &b, margin_m) {
        return near;
    }
    !matches!(
        query::closest_points(&pa, sa.shape(), &pb, sb.shape(), margin_m),
        Ok(query::ClosestPoints::Disjoint)
    )
}

/// True when the two shapes touch or overlap (cheaper than [`proximity`]).
pub fn intersects(a: Placed<'_>, b: Placed<'_>) -> bool {
    let (pa, sa) = lower(&a);
    let (pb, sb) = lower(&b);
    if inside_mesh(&a, &b) || inside_mesh(&b, &a) {
        return true;
    }
    if let Some(near) = mesh_near(&a, &b, 0.0) {
        return near;
    }
    query::intersection_test(&pa, sa.shape(), &pb, sb.shape())
        .map(|s| s.intersecting)
        .unwrap_or(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::concave::{ConcavePart, Feature};
    use proptest::prelude::*;

    /// A channel block with a boss, a pocket and a hole, 4 mm cells, in metres.
    fn casting() -> ExactMesh {
        let part = ConcavePart {
            length_mm: 120.0,
            width_mm: 80.0,
            height_mm: 40.0,
            cell_mm: 4.0,
            features: vec![
                Feature::Channel {
                    centre_y_mm: 40.0,
                    width_mm: 32.0,
                    floor_mm: 12.0,
                },
                Feature::Boss {
                    centre_mm: [60.0, 40.0],
                    radius_mm: 8.0,
                    top_mm: 30.0,
                },
                Feature::Pocket {
                    centre_mm: [20.0, 10.0],
                    size_mm: [16.0, 12.0],
                    floor_mm: 20.0,
                },
                Feature::Hole {
                    centre_mm: [100.0, 12.0],
                    radius_mm: 6.0,
                },
            ],
        };
        let m = part.mesh();
        ExactMesh::new(m.vertices.iter().map(|v| v * 1e-3).collect(), m.triangles).unwrap()
    }

    /// The hill climb finds the same support value as a scan of every vertex, on a hull of 300 scattered points.
    #[test]
    fn climb_matches_the_full_scan() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let points: Vec<Point3<f64>> = (0..300)
            .map(|_| Point3::new(0.2 * next(), 0.05 * next(), 0.08 * next()))
            .collect();
        let hull = ExactConvex::hull(&points).unwrap();
        for _ in 0..2000 {
            let dir = Vector::new(next(), next(), next());
            let scan = parry3d_f64::utils::point_cloud_support_point(dir, hull.shape.points()).dot(dir);
            assert!((hull.climb.local_support_point(dir).dot(dir) - scan).abs() < 1e-15);
        }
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
            let mesh = casting();
            let dir = Vector3::new(ax, ay, az).try_normalize(1e-9).unwrap_or(Vector3::z());
            let a = Point3::new(x, y, z);
            let capsule = Capsule::new(a, a + dir * len, r);
            let box_points: Vec<Point3<f64>> = (0..8)
                .map(|i| Point3::new(
                    if i & 1 == 0 { -r } else { r },
                    if i & 2 == 0 { -r } else { 2.0 * r },
                    if i & 4 == 0 { 0.0 } else { len + r },
                ))
                .collect();
            let hull = ExactConvex::hull(&box_points).unwrap();
            let rot = nalgebra::UnitQuaternion::rotation_between(&Vector3::z(), &dir).unwrap_or_default();
            let iso = Isometry3::from_parts(a.coords.into(), rot);
            let id = Isometry3::identity();
            for other in [Placed::Capsule(&capsule), Placed::Convex(&hull, &iso)] {
                let placed = Placed::Mesh(&mesh, &id);
                let (po, so) = lower(&other);
                let (pm, sm) = lower(&placed);
                let parry = if margin > 0.0 {
                    !matches!(
                        query::closest_points(&po, so.shape(), &pm, sm.shape(), margin),
                        Ok(query::ClosestPoints::Disjoint)
                    )
                } else {
                    query::intersection_test(&po, so.shape(), &pm, sm.shape()).map_or(true, |s| s.intersecting)
                };
                let ours = mesh_near(&other, &placed, margin).unwrap();
                prop_assert_eq!(ours, parry);
            }
        }
    }
}
