//! The one bridge to parry3d-f64 (which speaks glam since 0.26): every
//! nalgebra <-> glam conversion and every parry call lives here. Exact
//! signed distances and closest points between capsules, oriented boxes and
//! triangle meshes (BVH-accelerated); callers see only nalgebra types.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::query::{self, PointQuery};
use parry3d_f64::shape::{Capsule as PCapsule, Cuboid, Shape, TriMesh, TriMeshFlags};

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
    /// Builds the BVH; `Err` names why parry rejected the mesh.
    pub fn new(vertices: Vec<Point3<f64>>, triangles: Vec<[u32; 3]>) -> Result<Self, String> {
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
        Ok(ExactMesh {
            vertices,
            triangles,
            trimesh,
            oriented,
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
    /// True when inside/outside tests are reliable (closed, consistently oriented).
    pub fn is_oriented(&self) -> bool {
        self.oriented
    }
    /// True when `point` (mesh frame) lies inside the closed mesh.
    pub fn contains(&self, point: &Point3<f64>) -> bool {
        self.oriented && self.trimesh.contains_point(&Pose::identity(), p(point))
    }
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
}

enum Owned<'a> {
    Capsule(PCapsule),
    Cuboid(Cuboid),
    Mesh(&'a TriMesh),
}

impl Owned<'_> {
    fn shape(&self) -> &dyn Shape {
        match self {
            Owned::Capsule(c) => c,
            Owned::Cuboid(c) => c,
            Owned::Mesh(m) => *m,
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
    }
}

/// A point certainly inside a shape (used to detect a shape fully inside a closed mesh).
fn interior_point(s: &Placed<'_>) -> Point3<f64> {
    match s {
        Placed::Capsule(c) => c.a,
        Placed::Obb(b) => b.centre,
        Placed::Mesh(m, iso) => *iso * m.vertices.first().copied().unwrap_or_else(Point3::origin),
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

/// True when the two shapes touch or overlap (cheaper than [`proximity`]).
pub fn intersects(a: Placed<'_>, b: Placed<'_>) -> bool {
    let (pa, sa) = lower(&a);
    let (pb, sb) = lower(&b);
    if inside_mesh(&a, &b) || inside_mesh(&b, &a) {
        return true;
    }
    query::intersection_test(&pa, sa.shape(), &pb, sb.shape())
        .map(|s| s.intersecting)
        .unwrap_or(true)
}
