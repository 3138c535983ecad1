//! The Foxglove scene of a cycle file: the part's geometry and task frames,
//! the robot's capsules, the transform tree and the tool path, as
//! `foxglove.SceneUpdate` entities and `/tf` messages.

use crate::data::Fingerprint;
use crate::error::{StageError, StageResult};
use crate::io::catalog::SourcedPart;
use crate::mcapio::{McapBuffer, TfMessage};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use serde_json::{json, Value};
use spindle_geometry::fk::links_into;
use spindle_geometry::{Obstacle as Geometry, RobotModel};
use spindle_motion::catalog::{ObstacleRole, ResolvedPart, Shape};
use std::collections::BTreeMap;

/// A part's static scene: obstacles and task frames as `foxglove.SceneUpdate` entities.
pub(super) struct PartGeometry {
    obstacles: Vec<Value>,
    tasks: Vec<Value>,
}

/// The part's geometry as scene entities, and the fingerprint of its mesh files.
pub(super) fn part_geometry(robot: &RobotModel, entry: &SourcedPart) -> StageResult<(PartGeometry, blake3::Hash)> {
    let mut fp = Fingerprint::new();
    let mut meshes = BTreeMap::new();
    for o in &entry.part.obstacles {
        if let Shape::Mesh { path, scale_to_m } = &o.shape {
            let file = entry.dir.join(path);
            let shown = file.display().to_string();
            let bytes = std::fs::read(&file).map_err(|e| {
                StageError::io(format!("{}: obstacle '{}': {shown}: {e}", entry.origin, o.id)).file(&shown)
            })?;
            let s = scale_to_m.unwrap_or(1e-3);
            let mesh = spindle_geometry::stl::parse_stl(&bytes, &shown, [s, s, s])
                .map_err(|e| StageError::input(format!("{}: obstacle '{}': {e}", entry.origin, o.id)).file(&shown))?;
            fp = fp.bytes(path.as_bytes()).bytes(&bytes);
            meshes.insert(path.clone(), mesh);
        }
    }
    let vertices = |path: &str| meshes.get(path).cloned();
    let resolved: ResolvedPart = entry
        .part
        .validate(robot.name(), &vertices)
        .map_err(|e| StageError::input(format!("{}: {e}", entry.origin)).file(&entry.origin))?;
    let mut obstacles = Vec::new();
    for (o, conv) in entry.part.obstacles.iter().zip(&resolved.obstacles) {
        let color = match conv.role {
            ObstacleRole::Workpiece => rgba(0.55, 0.62, 0.72, 1.0),
            ObstacleRole::Fixture => rgba(0.62, 0.52, 0.42, 0.6),
        };
        let id = format!("{}/{}", role_name(conv.role), o.id);
        let mut e = entity(&id);
        match &o.shape {
            Shape::Mesh { path, .. } => {
                let mesh = &meshes[path];
                e["triangles"] = json!([{
                    "pose": pose(&Isometry3::identity()),
                    "points": mesh.vertices.iter().map(point).collect::<Vec<_>>(),
                    "color": color,
                    "colors": [],
                    "indices": mesh.triangles.iter().flatten().collect::<Vec<_>>(),
                }]);
            }
            Shape::HalfSpace { .. } => {
                let Geometry::HalfSpace(half) = &conv.shape else {
                    continue;
                };
                let (n, lambda) = (half.plane.normal(), half.plane.lambda_m);
                // Inside is n . x + lambda >= 0: a slab of 10 mm on the inside of the plane.
                let on_plane = Point3::from(-n * lambda);
                let centre = on_plane + n * 0.005;
                let rotation = UnitQuaternion::rotation_between(&Vector3::z(), &n)
                    .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
                let frame = Isometry3::from_parts(centre.coords.into(), rotation);
                e["cubes"] = json!([{"pose": pose(&frame), "size": vector([2.0, 2.0, 0.01]), "color": color}]);
            }
            _ => match &conv.shape {
                Geometry::Box(obb) => {
                    let h = obb.half_extents_m * 2.0;
                    e["cubes"] = json!([{
                        "pose": pose(&obb.world_from_box()),
                        "size": vector([h.x, h.y, h.z]),
                        "color": color,
                    }]);
                }
                // A convex region that is not a box has no primitive of its own.
                _ => continue,
            },
        }
        obstacles.push(e);
    }
    // Foxglove's arrows point along their +x: rotate x onto the tool's z (spindle) axis.
    let x_to_z = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2);
    let shaft_m = 0.04;
    let tasks = resolved
        .tasks
        .iter()
        .map(|t| {
            let axis = t.world_from_tool.rotation * Vector3::z();
            let tail = Point3::from(t.world_from_tool.translation.vector - axis * (shaft_m + 0.01));
            let arrow = Isometry3::from_parts(tail.coords.into(), t.world_from_tool.rotation * x_to_z);
            let label = Isometry3::from_parts((tail.coords - axis * 0.01).into(), UnitQuaternion::identity());
            let mut e = entity(&format!("task/{}", t.id.0));
            e["arrows"] = json!([{
                "pose": pose(&arrow),
                "shaft_length": shaft_m,
                "shaft_diameter": 0.003,
                "head_length": 0.01,
                "head_diameter": 0.008,
                "color": rgba(0.95, 0.45, 0.1, 1.0),
            }]);
            e["texts"] = json!([{
                "pose": pose(&label),
                "billboard": true,
                "font_size": 14.0,
                "scale_invariant": true,
                "color": rgba(0.1, 0.1, 0.1, 1.0),
                "text": t.id.0,
            }]);
            e
        })
        .collect();
    Ok((PartGeometry { obstacles, tasks }, fp.finish()))
}

/// The entity-id prefix of an obstacle role.
pub(in crate::kinds::motion) fn role_name(role: ObstacleRole) -> &'static str {
    match role {
        ObstacleRole::Workpiece => "workpiece",
        ObstacleRole::Fixture => "fixture",
    }
}

/// An empty `foxglove.SceneEntity` in frame `world` at time 0, shown until replaced.
pub(in crate::kinds::motion) fn entity(id: &str) -> Value {
    entity_in(id, "world")
}

fn entity_in(id: &str, frame: &str) -> Value {
    json!({
        "timestamp": {"sec": 0, "nsec": 0},
        "frame_id": frame,
        "id": id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": frame != "world",
        "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
        "lines": [], "triangles": [], "texts": [], "models": [],
    })
}

/// A foxglove colour.
pub(in crate::kinds::motion) fn rgba(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": a})
}

/// A foxglove vector.
pub(in crate::kinds::motion) fn vector(v: [f64; 3]) -> Value {
    json!({"x": v[0], "y": v[1], "z": v[2]})
}

fn point(p: &Point3<f64>) -> Value {
    vector([p.x, p.y, p.z])
}

/// A foxglove pose.
pub(in crate::kinds::motion) fn pose(iso: &Isometry3<f64>) -> Value {
    let (t, r) = (iso.translation.vector, iso.rotation);
    json!({
        "position": vector([t.x, t.y, t.z]),
        "orientation": {"x": r.i, "y": r.j, "z": r.k, "w": r.w},
    })
}

/// The model's collision capsules as cylinders and end spheres in their link frames.
pub(in crate::kinds::motion) fn capsule_entities(model: &RobotModel) -> Vec<Value> {
    let color = rgba(0.85, 0.55, 0.2, 0.8);
    model
        .capsules()
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let link = &model.bodies()[c.link.0].name;
            let (a, b, r) = (c.capsule.a, c.capsule.b, c.capsule.radius_m);
            let d = b - a;
            let rotation = UnitQuaternion::rotation_between(&Vector3::z(), &d).unwrap_or_else(UnitQuaternion::identity);
            let mid = Isometry3::from_parts(nalgebra::center(&a, &b).coords.into(), rotation);
            let ball = |p: &Point3<f64>| {
                json!({"pose": pose(&Isometry3::translation(p.x, p.y, p.z)), "size": vector([2.0 * r; 3]), "color": color})
            };
            let mut e = entity_in(&format!("robot/{link}/capsule{k}"), link);
            e["cylinders"] = json!([{
                "pose": pose(&mid),
                "size": vector([2.0 * r, 2.0 * r, d.norm()]),
                "bottom_scale": 1.0,
                "top_scale": 1.0,
                "color": color,
            }]);
            e["spheres"] = json!([ball(&a), ball(&b)]);
            e
        })
        .collect()
}

/// A `foxglove.SceneUpdate` that adds or replaces `entities`.
pub(in crate::kinds::motion) fn scene_update(entities: Vec<Value>) -> Value {
    json!({"deletions": [], "entities": entities})
}

/// Frame names of the transform tree: `world`, one per body, `tool`.
pub(in crate::kinds::motion) struct TfFrames {
    parents: Vec<String>,
    bodies: Vec<String>,
    tool: String,
}

impl TfFrames {
    /// The frames of `model`'s transform tree.
    pub(in crate::kinds::motion) fn of(model: &RobotModel) -> Self {
        let bodies: Vec<String> = model.bodies().iter().map(|b| b.name.clone()).collect();
        let parents = model
            .bodies()
            .iter()
            .map(|b| b.parent.map_or_else(|| "world".to_string(), |p| bodies[p].clone()))
            .collect();
        // A link that is itself called `tool` keeps its name; the tool frame yields.
        let mut tool = "tool".to_string();
        while bodies.contains(&tool) {
            tool.push('_');
        }
        Self { parents, bodies, tool }
    }
}

/// What a scene shows besides the robot's motion.
pub(super) struct Scene<'a> {
    pub(super) urdf: Option<&'a str>,
    pub(super) geometry: Option<&'a PartGeometry>,
}

impl Scene<'_> {
    /// The static scene at time 0: the robot's description, the part, its tasks and the tool path.
    pub(super) fn write(
        &self,
        mcap: &mut McapBuffer,
        model: &RobotModel,
        tool_path: &[[f64; 3]],
    ) -> Result<(), String> {
        match self.urdf {
            Some(text) => mcap.string("/robot_description", 0, text)?,
            None => mcap.scene_update("/scene/robot", 0, &scene_update(capsule_entities(model)))?,
        }
        if let Some(g) = self.geometry {
            mcap.scene_update("/scene/part", 0, &scene_update(g.obstacles.clone()))?;
            mcap.scene_update("/scene/tasks", 0, &scene_update(g.tasks.clone()))?;
        }
        let mut path = entity("tool_path");
        path["lines"] = json!([{
            "type": 0,
            "pose": pose(&Isometry3::identity()),
            "thickness": 2.0,
            "scale_invariant": true,
            "points": tool_path.iter().map(|&p| vector(p)).collect::<Vec<_>>(),
            "color": rgba(0.1, 0.7, 0.3, 1.0),
            "colors": [],
            "indices": [],
        }]);
        mcap.scene_update("/scene/tool_path", 0, &scene_update(vec![path]))
    }
}

/// Every body frame relative to its parent (the root relative to `world`, with
/// the base mounting) and the tool relative to the flange: composed, they are
/// the FK of the model.
pub(in crate::kinds::motion) fn transforms(model: &RobotModel, frames: &TfFrames, stamp: u64, q: &[f64]) -> TfMessage {
    let mut world_from_link = Vec::with_capacity(frames.bodies.len());
    links_into(model, q, &mut world_from_link);
    let mut tf = TfMessage::default();
    let mut push = |parent: &str, child: &str, iso: &Isometry3<f64>| {
        let (t, r) = (iso.translation.vector, iso.rotation);
        tf.push(stamp, parent, child, [t.x, t.y, t.z], [r.i, r.j, r.k, r.w]);
    };
    for (i, b) in model.bodies().iter().enumerate() {
        let local = match b.parent {
            Some(p) => world_from_link[p].inverse() * world_from_link[i],
            None => world_from_link[i],
        };
        push(&frames.parents[i], &frames.bodies[i], &local);
    }
    push(&frames.bodies[model.flange().0], &frames.tool, model.flange_from_tool());
    tf
}
