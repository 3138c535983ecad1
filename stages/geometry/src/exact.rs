//! The one bridge to parry3d-f64 (which speaks glam since 0.26): every
//! nalgebra <-> glam conversion and every parry call lives here. Exact
//! signed distances and closest points between capsules, oriented boxes and
//! triangle meshes (BVH-accelerated); callers see only nalgebra types.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::query::{self, PointQuery};
use parry3d_f64::shape::{Capsule as PCapsule, ConvexPolyhedron, Cuboid, Shape, SupportMap, TriMesh, TriMeshFlags};

use crate::capsule::Capsule;
use crate::shapes::Obb;

pub mod clearance;
mod climb;
mod contact;
mod merge;
mod prune;
mod section;
mod verdicts;

pub use verdicts::convex_mesh_within;

/// Fixtures shared by the exact phase's unit tests.
#[cfg(test)]
mod test_support {
    use super::{ExactConvex, ExactMesh};
    use crate::concave::{ConcavePart, Feature};
    use nalgebra::{Isometry3, Point3, Vector3};

    /// A seeded xorshift stream of uniform values in [-0.5, 0.5).
    pub fn uniform_centred(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// A link-like box hull along +z: `len + r` long, from `-r` to `r` across and `-r` to `2r` deep.
    pub fn box_hull(len: f64, r: f64) -> ExactConvex {
        let corners: Vec<Point3<f64>> = (0..8)
            .map(|i| {
                Point3::new(
                    if i & 1 == 0 { -r } else { r },
                    if i & 2 == 0 { -r } else { 2.0 * r },
                    if i & 4 == 0 { 0.0 } else { len + r },
                )
            })
            .collect();
        ExactConvex::hull(&corners).unwrap()
    }

    /// The pose at `at` whose +z axis points along `dir`.
    pub fn pose_along(at: Point3<f64>, dir: &Vector3<f64>) -> Isometry3<f64> {
        let rot = nalgebra::UnitQuaternion::rotation_between(&Vector3::z(), dir).unwrap_or_default();
        Isometry3::from_parts(at.coords.into(), rot)
    }

    /// The part's mesh (mm) as an exact mesh in metres.
    pub fn mesh_in_metres(part: &ConcavePart) -> ExactMesh {
        let m = part.mesh();
        ExactMesh::new(m.vertices.iter().map(|v| v * 1e-3).collect(), m.triangles).unwrap()
    }

    /// A channel block with a boss, a pocket and a hole, 4 mm cells, in metres.
    pub fn casting() -> ExactMesh {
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
        mesh_in_metres(&part)
    }
}
use climb::Climb;
use prune::{mesh_near, Patches};

/// How far point `x` lies outside the axis-aligned box `lo`-`hi` along each axis (0 inside): its
/// length is the point's distance to the box.
fn box_gap(x: Vector, lo: Vector, hi: Vector) -> Vector {
    (lo - x).max(x - hi).max(Vector::ZERO)
}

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
    /// Plane groups of the mesh (clustered where it is curved, see [`prune::Patches::clustered`]) when
    /// nothing merged; else the exact planes the merge used.
    patches: Patches,
    /// The merged surface the near-tests traverse, its plane groups and slack (m); `None`: the mesh itself.
    merged: Option<(TriMesh, Patches, f64)>,
    /// Unique per mesh built, so cached containment answers never outlive their mesh.
    id: u64,
}

/// Source of [`ExactMesh`] ids.
static NEXT_MESH_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Points recently found outside a closed mesh, with how far they are from its surface: per thread, a
/// few (mesh id, point, distance) entries, replaced in turn; enough for every capsule of a robot's links
/// and tool (the clearance queries of one configuration ask for each in turn).
const OUTSIDE_CACHE: usize = 32;
type OutsideCache = ([(u64, Point3<f64>, f64); OUTSIDE_CACHE], usize);
thread_local! {
    static OUTSIDE: std::cell::RefCell<OutsideCache> =
        const { std::cell::RefCell::new(([(u64::MAX, Point3::new(0.0, 0.0, 0.0), 0.0); OUTSIDE_CACHE], 0)) };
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
        // The merge needs exact planes; the near-tests take a curved surface's triangles in clusters.
        let merged = merge::coarsen(&trimesh, &patches).map(|(m, slack)| {
            let p = Patches::clustered(&m);
            (m, p, slack)
        });
        let patches = if merged.is_some() {
            patches
        } else {
            Patches::clustered(&trimesh)
        };
        Ok(ExactMesh {
            vertices,
            triangles,
            trimesh,
            oriented: oriented && closed,
            patches,
            merged,
            id: NEXT_MESH_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
        })
    }
    /// Vertices (m).
    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }
    /// The surface the near-tests traverse (coplanar triangles merged), its plane groups and how far it may
    /// lie from the mesh (m).
    fn surface(&self) -> (&TriMesh, &Patches, f64) {
        match &self.merged {
            Some((m, p, slack)) => (m, p, *slack),
            None => (&self.trimesh, &self.patches, 0.0),
        }
    }
    /// Triangles the near-tests traverse: the mesh's, fewer where coplanar triangles merged.
    pub fn surface_triangles(&self) -> usize {
        self.surface().0.indices().len()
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
    /// [`Self::contains`], answered without a traversal for a point near one found outside before: a point
    /// at distance d outside the surface has only outside points within d of it (a path from outside to
    /// inside crosses the surface). The repeated tests of one pose (a ladder of margins) and of nearby
    /// poses mostly hit.
    fn contains_cached(&self, point: &Point3<f64>) -> bool {
        if !self.oriented {
            return false;
        }
        let hit = OUTSIDE.with(|c| {
            c.borrow()
                .0
                .iter()
                .any(|(id, x, d)| *id == self.id && (point - x).norm_squared() < d * d)
        });
        if hit {
            return false;
        }
        let proj = self.trimesh.project_local_point(p(point), true);
        if proj.is_inside {
            return true;
        }
        // parry's projection is exact to rounding: keep a relative 1e-9 and 1e-12 m of it in hand.
        let d = (back(proj.point) - point).norm() * (1.0 - 1e-9) - 1e-12;
        if d > 0.0 {
            OUTSIDE.with(|c| {
                let (entries, next) = &mut *c.borrow_mut();
                entries[*next] = (self.id, *point, d);
                *next = (*next + 1) % OUTSIDE_CACHE;
            });
        }
        false
    }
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
    /// Unique per hull built, so remembered verdicts never outlive their hull.
    id: u64,
}

/// Source of [`ExactConvex`] ids.
static NEXT_HULL_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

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
            id: NEXT_HULL_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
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
        Placed::Mesh(m, iso) => m.contains_cached(&(iso.inverse() * interior_point(other))),
        _ => false,
    }
}

/// `query` on a hull-box pair (either order, in the pair's order) with parry's support-map pair
/// queries, the hull's support found by climbing its vertex graph ([`climb::Warm`]) where parry's
/// `ConvexPolyhedron` scans every vertex (a link hull has a few hundred); `None` for other pairs.
fn hull_box<R>(a: &Placed<'_>, b: &Placed<'_>, query: impl FnOnce(&dyn SupportMap, &dyn SupportMap) -> R) -> Option<R> {
    match (a, b) {
        (Placed::Convex(c, _), Placed::Obb(o)) => {
            Some(query(&climb::Warm::new(&c.climb), &Cuboid::new(v(&o.half_extents_m))))
        }
        (Placed::Obb(o), Placed::Convex(c, _)) => {
            Some(query(&Cuboid::new(v(&o.half_extents_m)), &climb::Warm::new(&c.climb)))
        }
        _ => None,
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
    let pos12 = pa.inv_mul(&pb);
    let d = match hull_box(&a, &b, |g1, g2| {
        query::details::distance_support_map_support_map(&pos12, g1, g2)
    }) {
        Some(d) => d,
        None => query::distance(&pa, sa.shape(), &pb, sb.shape()).ok()?.distance,
    };
    if d > 0.0 && !contained {
        let closest = match hull_box(&a, &b, |g1, g2| {
            query::details::closest_points_support_map_support_map(&pos12, g1, g2, f64::MAX).transform_by(&pa, &pb)
        }) {
            Some(c) => c,
            None => query::closest_points(&pa, sa.shape(), &pb, sb.shape(), f64::MAX).ok()?,
        };
        return match closest {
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
    let contact =
        contact::mesh_contact(&a, &b).map_or_else(|| query::contact(&pa, sa.shape(), &pb, sb.shape(), 0.0), Ok);
    match contact {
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
    // The surface first: a shape near it needs no containment test.
    if let Some(near) = mesh_near(&a, &b, margin_m) {
        return near || inside_mesh(&a, &b) || inside_mesh(&b, &a);
    }
    let (pa, sa) = lower(&a);
    let (pb, sb) = lower(&b);
    if inside_mesh(&a, &b) || inside_mesh(&b, &a) {
        return true;
    }
    if let Some(near) = hull_box(&a, &b, |g1, g2| {
        query::details::closest_points_support_map_support_map(&pa.inv_mul(&pb), g1, g2, margin_m)
    }) {
        return !matches!(near, query::ClosestPoints::Disjoint);
    }
    !matches!(
        query::closest_points(&pa, sa.shape(), &pb, sb.shape(), margin_m),
        Ok(query::ClosestPoints::Disjoint)
    )
}

/// True when the two shapes touch or overlap (cheaper than [`proximity`]).
pub fn intersects(a: Placed<'_>, b: Placed<'_>) -> bool {
    if let Some(near) = mesh_near(&a, &b, 0.0) {
        return near || inside_mesh(&a, &b) || inside_mesh(&b, &a);
    }
    let (pa, sa) = lower(&a);
    let (pb, sb) = lower(&b);
    if inside_mesh(&a, &b) || inside_mesh(&b, &a) {
        return true;
    }
    if let Some(hit) = hull_box(&a, &b, |g1, g2| {
        query::details::intersection_test_support_map_support_map(&pa.inv_mul(&pb), g1, g2)
    }) {
        return hit;
    }
    query::intersection_test(&pa, sa.shape(), &pb, sb.shape())
        .map(|s| s.intersecting)
        .unwrap_or(true)
}
