//! Obstacles and scenes: oriented boxes (OBB) given as six planes
//! `a x + b y + c z + lambda >= 0` with the unit normal pointing inside
//! (thesis eq. 63) or as centre + half-extents + rotation; half-spaces (the
//! table); convex plane sets; triangle meshes with an automatic box
//! ([`Obb::fit`]) kept in front of the exact mesh. [`Obstacle::capsule_hits`]
//! is the planner's capsule test; [`crate::collision`] builds the full
//! queries on the same shapes.

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Vector3};
use serde::Serialize;

use crate::capsule::Capsule;
use crate::error::ObstacleError;
use crate::exact::{
    convex_mesh_within, intersects, proximity, within_margin, ExactConvex, ExactMesh, Placed, Proximity,
};
pub use crate::shapes::{Obb, Plane};

/// Index of an obstacle in its [`Scene`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct ObstacleId(pub usize);

/// A half-space obstacle `{x : plane(x) >= 0}` (e.g. the table: c = -1, lambda = table height).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HalfSpace {
    /// Bounding plane with unit normal pointing into the obstacle.
    pub plane: Plane,
}

impl HalfSpace {
    /// A half-space from a plane (normalised); errors on a zero normal.
    pub fn new(plane: Plane) -> Result<Self, ObstacleError> {
        Ok(HalfSpace {
            plane: plane.normalized().ok_or(ObstacleError::BadPlane { index: 0 })?,
        })
    }
}

/// A convex region bounded by planes: inside where every plane is >= 0 (eq. 63 with any number of planes).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConvexPlanes {
    /// Bounding planes, unit normals pointing inside.
    pub planes: Vec<Plane>,
}

impl ConvexPlanes {
    /// A plane set (normalised); the error names the first plane with a zero or non-finite normal.
    pub fn new(planes: &[Plane]) -> Result<Self, ObstacleError> {
        let planes = planes
            .iter()
            .enumerate()
            .map(|(index, p)| p.normalized().ok_or(ObstacleError::BadPlane { index }))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(ConvexPlanes { planes })
    }
    /// `min_k plane_k(p)`: >= 0 inside, and outside minus a lower bound on the distance.
    pub fn depth_m(&self, p: &Point3<f64>) -> f64 {
        self.planes.iter().map(|pl| pl.eval(p)).fold(f64::INFINITY, f64::min)
    }
    /// The plane that separates a capsule best: largest `-max(plane(a), plane(b))` (None without planes).
    pub fn best_separating(&self, c: &Capsule) -> Option<(Plane, f64)> {
        self.planes
            .iter()
            .map(|pl| (*pl, -pl.eval(&c.a).max(pl.eval(&c.b))))
            .max_by(|x, y| x.1.total_cmp(&y.1))
    }
}

/// A mesh obstacle: exact mesh (world coordinates) plus its fitted box for the fast test.
///
/// A closed, consistently oriented mesh is a solid (a robot body entirely
/// inside it collides); an open mesh is a surface (only its triangles count).
#[derive(Debug, Clone)]
pub struct MeshObstacle {
    /// Box around the mesh ([`Obb::fit`]).
    pub obb: Obb,
    /// Exact mesh, world coordinates.
    pub mesh: Arc<ExactMesh>,
}

impl MeshObstacle {
    /// Wraps a mesh (world coordinates) and fits its box.
    pub fn new(mesh: ExactMesh) -> Option<Self> {
        let obb = Obb::fit(mesh.vertices())?;
        Some(MeshObstacle {
            obb,
            mesh: Arc::new(mesh),
        })
    }
    /// True when the mesh is closed and oriented, so it bounds a solid.
    pub fn is_solid(&self) -> bool {
        self.mesh.is_oriented()
    }
}

/// An obstacle of a scene.
#[derive(Debug, Clone)]
pub enum Obstacle {
    /// Oriented box.
    Box(Obb),
    /// Half-space.
    HalfSpace(HalfSpace),
    /// Convex region bounded by planes that do not form a box.
    Planes(ConvexPlanes),
    /// Triangle mesh with its box.
    Mesh(MeshObstacle),
}

impl Obstacle {
    /// The planes of the fast test: six for a box or mesh box, one for a half-space, all of a plane set.
    pub fn planes(&self) -> Vec<Plane> {
        match self {
            Obstacle::Box(b) => b.planes().to_vec(),
            Obstacle::Mesh(m) => m.obb.planes().to_vec(),
            Obstacle::HalfSpace(h) => vec![h.plane],
            Obstacle::Planes(p) => p.planes.clone(),
        }
    }
    /// A bounding sphere (centre, radius) of a bounded obstacle, for quick rejects.
    pub fn bounding_sphere(&self) -> Option<(Point3<f64>, f64)> {
        match self {
            Obstacle::Box(b) => Some((b.centre, b.half_extents_m.norm())),
            Obstacle::Mesh(m) => Some((m.obb.centre, m.obb.half_extents_m.norm())),
            Obstacle::HalfSpace(_) | Obstacle::Planes(_) => None,
        }
    }
    /// The box of a box or mesh obstacle.
    pub fn obb(&self) -> Option<&Obb> {
        match self {
            Obstacle::Box(b) => Some(b),
            Obstacle::Mesh(m) => Some(&m.obb),
            Obstacle::HalfSpace(_) | Obstacle::Planes(_) => None,
        }
    }
    /// How deep `p` lies inside (m, > 0 inside). Box, half-space and plane set:
    /// the smallest plane value (exact inside; outside minus a lower bound on
    /// the distance). Mesh: the distance to the surface, positive only inside
    /// a solid (closed) mesh.
    pub fn depth_m(&self, p: &Point3<f64>) -> f64 {
        match self {
            Obstacle::Box(b) => b.planes().iter().map(|pl| pl.eval(p)).fold(f64::INFINITY, f64::min),
            Obstacle::HalfSpace(h) => h.plane.eval(p),
            Obstacle::Planes(s) => s.depth_m(p),
            Obstacle::Mesh(m) => {
                let d = m.mesh.surface_distance(p);
                if m.mesh.contains(p) {
                    d
                } else {
                    -d
                }
            }
        }
    }
    /// Whether a capsule grown by `margin_m` touches the obstacle: exact for
    /// boxes, half-spaces and meshes (closed form / parry with the mesh's
    /// BVH), conservative for plane sets (clear only when one plane
    /// separates both end points, eq. 64-65).
    ///
    /// # Performance
    /// Boxes: one closed-form segment-box distance, allocation-free. Meshes:
    /// the box first, parry only when the capsule reaches the box.
    pub fn capsule_hits(&self, c: &Capsule, margin_m: f64) -> bool {
        let r = c.radius_m + margin_m;
        match self {
            Obstacle::HalfSpace(h) => h.plane.eval(&c.a).max(h.plane.eval(&c.b)) >= -r,
            Obstacle::Planes(s) => s.best_separating(c).is_none_or(|(_, sep)| sep <= r),
            Obstacle::Box(b) => segment_obb_within(&c.a, &c.b, b, r),
            Obstacle::Mesh(m) => {
                segment_obb_within(&c.a, &c.b, &m.obb, r)
                    && intersects(
                        Placed::Capsule(&c.inflated(margin_m)),
                        Placed::Mesh(&m.mesh, &Isometry3::identity()),
                    )
            }
        }
    }
    /// Whether a convex body (posed by `world_from_body`) comes within
    /// `margin_m` of the obstacle: the exact phase behind a capsule hit.
    /// Box and mesh: parry (GJK on the hull, the mesh's BVH; a hull inside a
    /// solid mesh collides). Half-space: the deepest hull vertex, exact. Plane
    /// set: conservative, clear only when one plane separates every vertex.
    pub fn convex_hits(&self, body: &ExactConvex, world_from_body: &Isometry3<f64>, margin_m: f64) -> bool {
        let beyond = |pl: &Plane| {
            body.vertices()
                .iter()
                .all(|v| pl.eval(&(world_from_body * v)) < -margin_m)
        };
        let placed = Placed::Convex(body, world_from_body);
        match self {
            Obstacle::HalfSpace(h) => !beyond(&h.plane),
            Obstacle::Planes(s) => !s.planes.iter().any(beyond),
            Obstacle::Box(b) => within(placed, Placed::Obb(b), margin_m),
            Obstacle::Mesh(m) => convex_mesh_within(body, world_from_body, &m.mesh, margin_m),
        }
    }
    /// Signed distance (m, negative = penetration depth) of a convex body to the obstacle, with the closest points;
    /// plane sets give the best separating plane's bound.
    pub fn convex_proximity(&self, body: &ExactConvex, world_from_body: &Isometry3<f64>) -> Proximity {
        let placed = Placed::Convex(body, world_from_body);
        let plane_bound = |pl: &Plane| {
            let (v, l) = body
                .vertices()
                .iter()
                .map(|v| (world_from_body * v, pl.eval(&(world_from_body * v))))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((world_from_body * Point3::origin(), 0.0));
            Proximity {
                distance_m: -l,
                point_a: v,
                point_b: v - pl.normal() * l,
            }
        };
        let exact = match self {
            Obstacle::HalfSpace(h) => return plane_bound(&h.plane),
            Obstacle::Planes(s) => {
                return s
                    .planes
                    .iter()
                    .map(plane_bound)
                    .max_by(|a, b| a.distance_m.total_cmp(&b.distance_m))
                    .unwrap_or(plane_bound(&Plane::new(0.0, 0.0, 1.0, 0.0)))
            }
            Obstacle::Box(b) => proximity(placed, Placed::Obb(b)),
            Obstacle::Mesh(m) => proximity(placed, Placed::Mesh(&m.mesh, &Isometry3::identity())),
        };
        exact.unwrap_or(Proximity {
            distance_m: 0.0,
            point_a: world_from_body.translation.vector.into(),
            point_b: world_from_body.translation.vector.into(),
        })
    }
    /// The obstacle point nearest to a capsule's axis (the repulsion's
    /// obstacle point): box and mesh exact; half-space and plane set: the
    /// deeper end point projected onto the plane that separates the capsule best.
    pub fn nearest_point(&self, c: &Capsule) -> Point3<f64> {
        let project = |pl: &Plane| {
            let p = if pl.eval(&c.a) >= pl.eval(&c.b) { c.a } else { c.b };
            p - pl.normal() * pl.eval(&p)
        };
        match self {
            Obstacle::Box(b) => segment_obb_distance(&c.a, &c.b, b).2,
            Obstacle::HalfSpace(h) => project(&h.plane),
            Obstacle::Planes(s) => s.best_separating(c).map_or(c.a, |(pl, _)| project(&pl)),
            Obstacle::Mesh(m) => proximity(
                Placed::Capsule(&Capsule::new(c.a, c.b, 0.0)),
                Placed::Mesh(&m.mesh, &Isometry3::identity()),
            )
            .map_or(c.a, |p| p.point_b),
        }
    }
}

/// True when two shapes come within `margin_m` (intersection test at zero margin, pruned closest points otherwise).
fn within(a: Placed<'_>, b: Placed<'_>, margin_m: f64) -> bool {
    if margin_m > 0.0 {
        within_margin(a, b, margin_m)
    } else {
        intersects(a, b)
    }
}

/// A set of obstacles in world coordinates.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// Obstacles; index = [`ObstacleId`].
    pub obstacles: Vec<Obstacle>,
}

impl Scene {
    /// An empty scene.
    pub fn new() -> Self {
        Scene::default()
    }
    /// Adds an obstacle and returns its id.
    pub fn push(&mut self, obstacle: Obstacle) -> ObstacleId {
        self.obstacles.push(obstacle);
        ObstacleId(self.obstacles.len() - 1)
    }
}

/// Whether segment a-b comes within `r` of a box: the same answer as
/// `segment_obb_distance(a, b, obb).0 <= r`, bit for bit, but a segment
/// beyond one of the box's slabs by more than `r` (most of the planner's
/// near misses) is decided without the distance. In box coordinates every
/// point of the segment then lies beyond that slab by at least the nearer
/// end's (rounding is monotone), and the distance, at least that, is over `r`.
pub fn segment_obb_within(a: &Point3<f64>, b: &Point3<f64>, obb: &Obb, r: f64) -> bool {
    // The distance's own box coordinates, so that the far ends agree to the bit.
    let (pa, d) = box_coordinates(a, b, obb);
    let pb = pa + d;
    let h = obb.half_extents_m;
    for k in 0..3 {
        if pa[k].min(pb[k]) - h[k] > r || -pa[k].max(pb[k]) - h[k] > r {
            return false;
        }
    }
    segment_box_distance_local(pa, d, obb).0 <= r
}

/// Segment a-b in box coordinates: its start and its direction (end minus start).
fn box_coordinates(a: &Point3<f64>, b: &Point3<f64>, obb: &Obb) -> (Vector3<f64>, Vector3<f64>) {
    let inv = obb.rotation.inverse();
    (inv * (a - obb.centre), inv * (b - a))
}

/// Exact distance between segment a-b and a box (0 when they meet), with the closest points (segment, box).
///
/// In box coordinates the squared distance `f(t) = sum_k max(|p_k(t)| - h_k, 0)^2` is convex and piecewise
/// quadratic in the segment parameter t, with breakpoints where `p_k(t) = +-h_k`; the minimum is found
/// exactly by minimising each quadratic piece in closed form.
pub fn segment_obb_distance(a: &Point3<f64>, b: &Point3<f64>, obb: &Obb) -> (f64, Point3<f64>, Point3<f64>) {
    let (pa, d) = box_coordinates(a, b, obb);
    segment_box_distance_local(pa, d, obb)
}

/// [`segment_obb_distance`] of the segment from `pa` along `d`, both in box coordinates.
fn segment_box_distance_local(pa: Vector3<f64>, d: Vector3<f64>, obb: &Obb) -> (f64, Point3<f64>, Point3<f64>) {
    let h = obb.half_extents_m;
    // At most six face crossings plus the two ends: a fixed array keeps the planner's hot loop allocation-free.
    let mut buf = [0.0f64; 8];
    buf[1] = 1.0;
    let mut n = 2;
    for k in 0..3 {
        if d[k].abs() > 1e-300 {
            for s in [-h[k], h[k]] {
                let t = (s - pa[k]) / d[k];
                if t > 0.0 && t < 1.0 {
                    buf[n] = t;
                    n += 1;
                }
            }
        }
    }
    let breaks = &mut buf[..n];
    breaks.sort_unstable_by(f64::total_cmp);
    let f = |t: f64| {
        let p = pa + d * t;
        (0..3).map(|k| (p[k].abs() - h[k]).max(0.0).powi(2)).sum::<f64>()
    };
    let mut best_t = 0.0;
    let mut best_f = f(0.0);
    for w in breaks.windows(2) {
        let (t0, t1) = (w[0], w[1]);
        let mid = pa + d * (0.5 * (t0 + t1));
        // On this piece each axis is either inside its slab or beyond one face (fixed sign): f is quadratic.
        let (mut qa, mut qb) = (0.0, 0.0);
        for k in 0..3 {
            if mid[k].abs() > h[k] {
                let face = h[k] * mid[k].signum();
                qa += d[k] * d[k];
                qb += d[k] * (pa[k] - face);
            }
        }
        let t = if qa > 0.0 { (-qb / qa).clamp(t0, t1) } else { t0 };
        for cand in [t, t1] {
            let v = f(cand);
            if v < best_f {
                best_f = v;
                best_t = cand;
            }
        }
    }
    let p = pa + d * best_t;
    let q = Vector3::from_fn(|k, _| p[k].clamp(-h[k], h[k]));
    let to_world = |v: Vector3<f64>| obb.centre + obb.rotation * v;
    (best_f.sqrt(), to_world(p), to_world(q))
}
