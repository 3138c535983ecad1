//! Collision queries of a robot configuration against a [`Scene`] and
//! against itself.
//!
//! [`check`] runs the fast plane test of eq. 65 ([`crate::batch`]) on all
//! capsules x all obstacles, asks the exact query (parry3d, via
//! [`crate::exact`]) only for the pairs it cannot separate, and, when the
//! link has an exact mesh (or else convex hulls), confirms the capsule hit
//! on it (the thesis' "point cloud only on an SSV hit"). Self-collision: capsules of
//! links that are not joined by a joint, excluding pairs already touching
//! in the reference configuration (joint values clamped from zero into the
//! limits), which are structural overlaps. Capsules of static bodies (the
//! base and anything rigidly fixed to it) are not checked against the scene:
//! a static pair is in contact either always or never, and no motion can
//! change it; they still take part in self-collision. [`distances`] gives signed
//! distances and closest points for the repulsion method.
//! [`check_segment`] certifies a straight joint-space move (see its docs for
//! the guarantee).

use nalgebra::Point3;
use serde::Serialize;

use crate::batch::{candidates, CapsuleSoa, PlaneSet};
use crate::capsule::{capsule_capsule, Capsule};
use crate::error::ModelError;
use crate::exact::{intersects, proximity, Placed, Proximity};
use crate::fk::{fk_unchecked, Fk};
use crate::model::{LinkHull, LinkId, RobotModel};
use crate::obstacle::{Obstacle, ObstacleId, Plane, Scene};

/// Options of a collision check.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct CollisionParams {
    /// Check link capsules against each other (non-adjacent links).
    pub self_collision: bool,
    /// Confirm capsule hits on the link's convex hulls, or else its exact mesh, when it has them.
    pub refine_meshes: bool,
    /// Safety margin added to every capsule radius (m).
    pub margin_m: f64,
}

impl Default for CollisionParams {
    fn default() -> Self {
        CollisionParams {
            self_collision: true,
            refine_meshes: true,
            margin_m: 0.0,
        }
    }
}

/// What a link touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Other {
    /// An obstacle of the scene.
    Obstacle(ObstacleId),
    /// Another link of the robot.
    Link(LinkId),
}

/// One contact (or near contact within the margin).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Contact {
    /// The robot link.
    pub link: LinkId,
    /// Index into [`RobotModel::capsules`].
    pub capsule: usize,
    /// What it touches.
    pub other: Other,
    /// Signed distance of the capsules/boxes (m) (negative = penetration).
    pub distance_m: f64,
    /// Closest point on the link capsule (world).
    pub point_on_link: Point3<f64>,
    /// Closest point on the other body (world).
    pub point_on_other: Point3<f64>,
}

/// Result of [`check`].
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct CollisionReport {
    /// Every contact found.
    pub contacts: Vec<Contact>,
    /// Capsule-obstacle pairs the plane test could not separate (exact queries run).
    pub exact_queries: usize,
}

impl CollisionReport {
    /// True when nothing touches.
    pub fn is_free(&self) -> bool {
        self.contacts.is_empty()
    }
}

/// Signed distance between one link capsule and one obstacle or link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PairDistance {
    /// The robot link.
    pub link: LinkId,
    /// Index into [`RobotModel::capsules`].
    pub capsule: usize,
    /// The other body.
    pub other: Other,
    /// Signed distance (m).
    pub distance_m: f64,
    /// Closest point on the capsule (world).
    pub point_on_link: Point3<f64>,
    /// Closest point on the other body (world).
    pub point_on_other: Point3<f64>,
}

/// Capsules of a configuration in world coordinates, in [`RobotModel::capsules`] order.
pub fn world_capsules(model: &RobotModel, fk: &Fk) -> Vec<Capsule> {
    model
        .capsules
        .iter()
        .map(|c| c.capsule.transformed(&fk.world_from_link[c.link.0]))
        .collect()
}

/// True when the capsule's body moves with some joint (static bodies are skipped against the scene).
fn moves(model: &RobotModel, capsule: usize) -> bool {
    model.moving[model.capsules[capsule].link.0]
}

fn halfspace_proximity(c: &Capsule, plane: &Plane) -> Proximity {
    let (la, lb) = (plane.eval(&c.a), plane.eval(&c.b));
    let x = if la >= lb { c.a } else { c.b };
    let l = la.max(lb);
    let n = plane.normal();
    Proximity {
        distance_m: -l - c.radius_m,
        point_a: x + n * c.radius_m,
        point_b: x - n * l,
    }
}

/// Tolerance of parry's mesh distances (m); subtracted where a distance must not be overestimated.
pub const MESH_DISTANCE_TOL_M: f64 = 1e-4;

/// Capsule-box: closed form outside the box (exact), parry's EPA depth once the axis enters the box.
fn box_proximity(c: &Capsule, b: &crate::obstacle::Obb) -> Option<Proximity> {
    let (d, on_axis, on_box) = crate::obstacle::segment_obb_distance(&c.a, &c.b, b);
    if d > 0.0 {
        let dir = (on_box - on_axis) / d;
        return Some(Proximity {
            distance_m: d - c.radius_m,
            point_a: on_axis + dir * c.radius_m,
            point_b: on_box,
        });
    }
    proximity(Placed::Capsule(c), Placed::Obb(b)).map(|p| Proximity {
        distance_m: p.distance_m.min(-c.radius_m),
        ..p
    })
}

/// Exact signed distance and closest points between a world capsule and an obstacle.
///
/// Boxes and half-spaces: closed form while separated. Plane sets: the best separating plane's
/// distance, a lower bound. Meshes: parry3d (BVH + GJK), within [`MESH_DISTANCE_TOL_M`].
/// Penetration depths come from parry's EPA.
pub fn capsule_obstacle(c: &Capsule, o: &Obstacle) -> Proximity {
    let exact = match o {
        Obstacle::HalfSpace(h) => return halfspace_proximity(c, &h.plane),
        // A lower bound on the distance (exact when one face is nearest): the best separating plane.
        Obstacle::Planes(s) => s.best_separating(c).map(|(pl, _)| halfspace_proximity(c, &pl)),
        Obstacle::Box(b) => box_proximity(c, b),
        Obstacle::Mesh(m) => proximity(
            Placed::Capsule(c),
            Placed::Mesh(&m.mesh, &nalgebra::Isometry3::identity()),
        ),
    };
    exact.unwrap_or(Proximity {
        distance_m: 0.0,
        point_a: c.a,
        point_b: c.a,
    })
}

/// The hulls that may clear a hit of capsule `k` (index into [`RobotModel::capsules`]): those of its
/// body lying inside it (see [`hull_inside`]). A capsule standing for something else on the same body
/// (a tool head on the flange) contains no hull of the link and keeps its own verdict.
pub fn refining_hulls(model: &RobotModel, k: usize) -> impl Iterator<Item = &LinkHull> {
    let c = model.capsules[k];
    model
        .hulls
        .iter()
        .filter(move |h| h.link == c.link && hull_inside(&h.hull, &c.capsule))
}

/// How far a link's hull may reach outside a capsule fitted to the same mesh and still belong to it, as a
/// fraction of the capsule radius (the shipped polytopes exceed their tight capsule fits by at most 1.6 %).
/// Clearing a hit on the hull is safe either way: the mesh lies inside both the capsule and the hull.
pub const HULL_ASSOCIATION_FRACTION: f64 = 0.02;

/// True when `hull` belongs to capsule `c` (same frame): every vertex within
/// [`HULL_ASSOCIATION_FRACTION`] of its radius outside it.
pub fn hull_inside(hull: &crate::exact::ExactConvex, c: &Capsule) -> bool {
    let tol = HULL_ASSOCIATION_FRACTION * c.radius_m + crate::exact::HULL_ROUNDING_M;
    hull.vertices().iter().all(|v| c.point_distance(v).0 <= tol)
}

fn mesh_confirms(model: &RobotModel, fk: &Fk, capsule: usize, o: &Obstacle, margin_m: f64) -> bool {
    let link = model.capsules[capsule].link.0;
    let pose = fk.world_from_link[link];
    let meshes: Vec<_> = model.meshes.iter().filter(|m| m.link.0 == link).collect();
    if meshes.is_empty() {
        // The convex hulls of a model file when the link has no mesh (none: the capsule decides).
        let mut hulls = refining_hulls(model, capsule).peekable();
        return hulls.peek().is_none()
            || hulls.any(|h| o.convex_hits(&h.hull, &pose, margin_m + crate::exact::HULL_ROUNDING_M));
    }
    meshes.iter().any(|m| match o {
        Obstacle::HalfSpace(h) => m.mesh.vertices().iter().any(|v| h.plane.eval(&(pose * v)) > -margin_m),
        Obstacle::Planes(s) => !s
            .planes
            .iter()
            .any(|pl| m.mesh.vertices().iter().all(|v| pl.eval(&(pose * v)) <= -margin_m)),
        Obstacle::Box(b) => {
            if margin_m > 0.0 {
                proximity(Placed::Mesh(&m.mesh, &pose), Placed::Obb(b)).is_none_or(|p| p.distance_m <= margin_m)
            } else {
                intersects(Placed::Mesh(&m.mesh, &pose), Placed::Obb(b))
            }
        }
        Obstacle::Mesh(om) => {
            let id = nalgebra::Isometry3::identity();
            if margin_m > 0.0 {
                proximity(Placed::Mesh(&m.mesh, &pose), Placed::Mesh(&om.mesh, &id))
                    .is_none_or(|p| p.distance_m <= margin_m)
            } else {
                intersects(Placed::Mesh(&m.mesh, &pose), Placed::Mesh(&om.mesh, &id))
            }
        }
    })
}

/// Collision check of one configuration with default [`CollisionParams`].
pub fn check(model: &RobotModel, scene: &Scene, q: &[f64]) -> Result<CollisionReport, ModelError> {
    check_with(model, scene, q, &CollisionParams::default())
}

/// Collision check of one configuration: all contacts, robot vs scene and robot vs itself.
///
/// # Performance
/// One FK, one vectorised plane pass (eq. 65), exact queries only for the pairs the planes cannot separate.
pub fn check_with(
    model: &RobotModel,
    scene: &Scene,
    q: &[f64],
    params: &CollisionParams,
) -> Result<CollisionReport, ModelError> {
    model.check_joints(q)?;
    let fk = fk_unchecked(model, q);
    Ok(check_fk(model, scene, &PlaneSet::from_scene(scene), &fk, params, false))
}

/// True when the configuration is collision free (stops at the first contact).
pub fn is_free(model: &RobotModel, scene: &Scene, q: &[f64], params: &CollisionParams) -> Result<bool, ModelError> {
    model.check_joints(q)?;
    let fk = fk_unchecked(model, q);
    Ok(check_fk(model, scene, &PlaneSet::from_scene(scene), &fk, params, true).is_free())
}

/// [`check_with`] on precomputed FK and planes (for batches: build the [`PlaneSet`] once per scene).
pub fn check_fk(
    model: &RobotModel,
    scene: &Scene,
    planes: &PlaneSet,
    fk: &Fk,
    params: &CollisionParams,
    stop_at_first: bool,
) -> CollisionReport {
    let caps = world_capsules(model, fk);
    let mut soa = CapsuleSoa::with_capacity(caps.len());
    for c in &caps {
        soa.push(c, params.margin_m);
    }
    let (mut cand, mut scratch) = (Vec::new(), Vec::new());
    candidates(planes, &soa, &mut cand, &mut scratch);
    let m = caps.len();
    let mut report = CollisionReport::default();
    for (o, obstacle) in scene.obstacles.iter().enumerate() {
        for k in 0..m {
            if cand[o * m + k] == 0 || !moves(model, k) {
                continue;
            }
            report.exact_queries += 1;
            let p = capsule_obstacle(&caps[k], obstacle);
            if p.distance_m > params.margin_m {
                continue;
            }
            let link = model.capsules[k].link;
            if params.refine_meshes && !mesh_confirms(model, fk, k, obstacle, params.margin_m) {
                continue;
            }
            report.contacts.push(Contact {
                link,
                capsule: k,
                other: Other::Obstacle(ObstacleId(o)),
                distance_m: p.distance_m,
                point_on_link: p.point_a,
                point_on_other: p.point_b,
            });
            if stop_at_first {
                return report;
            }
        }
    }
    if params.self_collision {
        for &(i, j) in &model.self_pairs {
            let (d, pa, pb) = capsule_capsule(&caps[i], &caps[j]);
            if d <= 2.0 * params.margin_m {
                report.contacts.push(Contact {
                    link: model.capsules[i].link,
                    capsule: i,
                    other: Other::Link(model.capsules[j].link),
                    distance_m: d,
                    point_on_link: pa,
                    point_on_other: pb,
                });
                if stop_at_first {
                    return report;
                }
            }
        }
    }
    report
}

/// Signed distance and closest points for every capsule x obstacle pair.
pub fn distances(model: &RobotModel, scene: &Scene, q: &[f64]) -> Result<Vec<PairDistance>, ModelError> {
    model.check_joints(q)?;
    let fk = fk_unchecked(model, q);
    let caps = world_capsules(model, &fk);
    let mut out = Vec::with_capacity(caps.len() * scene.obstacles.len());
    for (o, obstacle) in scene.obstacles.iter().enumerate() {
        for (k, c) in caps.iter().enumerate() {
            if !moves(model, k) {
                continue;
            }
            let p = capsule_obstacle(c, obstacle);
            out.push(PairDistance {
                link: model.capsules[k].link,
                capsule: k,
                other: Other::Obstacle(ObstacleId(o)),
                distance_m: p.distance_m,
                point_on_link: p.point_a,
                point_on_other: p.point_b,
            });
        }
    }
    Ok(out)
}

/// The smallest signed distance between the robot capsules and the scene (`None` for an empty scene or no capsules).
pub fn min_distance(model: &RobotModel, scene: &Scene, q: &[f64]) -> Result<Option<PairDistance>, ModelError> {
    Ok(distances(model, scene, q)?
        .into_iter()
        .min_by(|a, b| a.distance_m.total_cmp(&b.distance_m)))
}

/// Signed distance from every capsule to an obstacle point (thesis 3.5 repulsion), with the closest capsule surface point.
pub fn point_distances(
    model: &RobotModel,
    q: &[f64],
    point: &Point3<f64>,
) -> Result<Vec<(LinkId, f64, Point3<f64>)>, ModelError> {
    model.check_joints(q)?;
    let fk = fk_unchecked(model, q);
    Ok(world_capsules(model, &fk)
        .iter()
        .zip(&model.capsules)
        .map(|(c, lc)| {
            let (d, axis_point) = c.point_distance(point);
            let dir = (point - axis_point)
                .try_normalize(1e-15)
                .unwrap_or(nalgebra::Vector3::z());
            (lc.link, d, axis_point + dir * c.radius_m)
        })
        .collect())
}

/// Options of [`check_segment`].
#[derive(Debug, Clone, PartialEq, serde::Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SegmentParams {
    /// Sub-segments whose displacement bound falls below this without a certificate are declared blocked (m).
    pub resolution_m: f64,
    /// Include self-collision.
    pub self_collision: bool,
    /// Maximum number of configurations evaluated before giving up (declared blocked).
    pub max_evaluations: usize,
}

impl Default for SegmentParams {
    fn default() -> Self {
        SegmentParams {
            resolution_m: 1e-3,
            self_collision: true,
            max_evaluations: 4096,
        }
    }
}

/// Result of [`check_segment`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SegmentCheck {
    /// True only when the whole segment is certified free (see [`check_segment`]).
    pub free: bool,
    /// Fraction in [0, 1] of a configuration in contact, or where certification failed.
    pub blocked_at: Option<f64>,
    /// True when `blocked_at` is an actual contact (false: clearance below the resolution).
    pub contact: bool,
    /// Configurations evaluated.
    pub evaluations: usize,
    /// Smallest clearance seen at the evaluated configurations (m).
    pub min_clearance_m: f64,
}

fn clearance(model: &RobotModel, scene: &Scene, q: &[f64], self_collision: bool) -> f64 {
    let fk = fk_unchecked(model, q);
    let caps = world_capsules(model, &fk);
    let mut d = f64::INFINITY;
    for o in &scene.obstacles {
        // Mesh distances are only good to parry's tolerance: never let them overstate the clearance.
        let tol = if matches!(o, Obstacle::Mesh(_)) {
            MESH_DISTANCE_TOL_M
        } else {
            0.0
        };
        for (k, c) in caps.iter().enumerate() {
            if moves(model, k) {
                d = d.min(capsule_obstacle(c, o).distance_m - tol);
            }
        }
    }
    if self_collision {
        for &(i, j) in &model.self_pairs {
            // Both capsules move: half the pair distance is each one's share.
            d = d.min(0.5 * capsule_capsule(&caps[i], &caps[j]).0);
        }
    }
    d
}

/// Certifies the straight joint-space move `qa -> qb` against the scene (capsule geometry).
///
/// Guarantee: with `D(s0, s1)` the bound of [`crate::SweepBound::displacement_bound_m`]
/// on how far any capsule point travels between fractions s0 and s1, a
/// sub-segment is free when the clearances at its ends satisfy
/// `d(s0) + d(s1) > D(s0, s1)` (a point cannot travel farther than D, so it
/// cannot close both gaps). Sub-segments are bisected until certified; a
/// configuration with `d <= 0` is a contact; a sub-segment whose bound falls
/// below `resolution_m` uncertified is "blocked" (the robot passes within
/// `resolution_m` of an obstacle). `free == true` therefore means no capsule
/// touches any obstacle anywhere on the segment, with no thickness
/// assumption on the obstacles.
pub fn check_segment(
    model: &RobotModel,
    scene: &Scene,
    qa: &[f64],
    qb: &[f64],
    params: &SegmentParams,
) -> Result<SegmentCheck, ModelError> {
    model.check_joints(qa)?;
    model.check_joints(qb)?;
    let dq: Vec<f64> = qa.iter().zip(qb).map(|(a, b)| b - a).collect();
    let at = |s: f64| -> Vec<f64> { qa.iter().zip(&dq).map(|(a, d)| a + d * s).collect() };
    let total = model.sweep.displacement_bound_m(&dq);
    let mut evaluations = 2;
    let da = clearance(model, scene, qa, params.self_collision);
    let db = clearance(model, scene, qb, params.self_collision);
    let mut min_clearance_m = da.min(db);
    let blocked = |s: f64, contact: bool, evaluations: usize, min_clearance_m: f64| SegmentCheck {
        free: false,
        blocked_at: Some(s),
        contact,
        evaluations,
        min_clearance_m,
    };
    if da <= 0.0 {
        return Ok(blocked(0.0, true, evaluations, min_clearance_m));
    }
    if db <= 0.0 {
        return Ok(blocked(1.0, true, evaluations, min_clearance_m));
    }
    let mut stack = vec![(0.0f64, da, 1.0f64, db)];
    while let Some((s0, d0, s1, d1)) = stack.pop() {
        let bound = total * (s1 - s0);
        if d0 + d1 > bound {
            continue;
        }
        if bound < params.resolution_m || evaluations >= params.max_evaluations {
            return Ok(blocked(s0, false, evaluations, min_clearance_m));
        }
        let sm = 0.5 * (s0 + s1);
        let dm = clearance(model, scene, &at(sm), params.self_collision);
        evaluations += 1;
        min_clearance_m = min_clearance_m.min(dm);
        if dm <= 0.0 {
            return Ok(blocked(sm, true, evaluations, min_clearance_m));
        }
        stack.push((sm, dm, s1, d1));
        stack.push((s0, d0, sm, dm));
    }
    Ok(SegmentCheck {
        free: true,
        blocked_at: None,
        contact: false,
        evaluations,
        min_clearance_m,
    })
}
