//! The part catalog as people write it: one TOML document per part.
//!
//! A part names its robot and holds obstacles (workpiece boxes and fixtures),
//! tasks (tool poses on the workpiece), clusters, forced/forbidden
//! connections and safe home positions. Human units at this edge: positions in
//! mm, angles in degrees; [`Part::validate`] turns the raw document into SI
//! ([`ResolvedPart`]) and collects every problem of the part. Machines
//! write the same catalog as Parquet tables (`catalog_parts`,
//! `catalog_obstacles`, `catalog_tasks`, `catalog_connections`,
//! `catalog_homes`, defined in `spindle-schemas`), whose columns map one to
//! one onto the fields below; the pipeline builds these types from them.
//!
//! Conventions:
//! - Plane obstacles follow thesis eq. 63: a plane `(a, b, c, lambda_mm)` with
//!   unit normal `(a, b, c)` pointing into the obstacle; a point is inside
//!   when `a x + b y + c z + lambda >= 0` for every plane of the obstacle.
//! - `rpy_deg = [x, y, z]` are Cardan angles about the fixed axes:
//!   `R = Rz(z) Ry(y) Rx(x)` (thesis 3.4 read as in `seed-cases.md`).
//! - A task's pose is the tool frame at the contact point; its z axis is the
//!   redundant spindle axis (the tool is free to turn about it).
//!
//! Example:
//! ```toml
//! id = "test1"
//! robot = "viper_s650"
//! family = "test-cells"   # optional: variants of one part share pair results (`crate::family`)
//! tool = { xyz_mm = [0, 0, 100] }
//! [[obstacles]]
//! id = "workpiece"
//! role = "workpiece"
//! shape = { kind = "box", center_mm = [450, 50, 26.9], half_extents_mm = [82, 117, 28.5] }
//! [[obstacles]]
//! id = "table"
//! role = "fixture"
//! shape = { kind = "half_space", plane = [0, 0, -1, 1.6] }
//! [[tasks]]
//! id = "A"
//! position_mm = [490, 167.5, 18.4]
//! rpy_deg = [0, 90, -90]
//! ```

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use spindle_geometry::exact::ExactMesh;
use spindle_geometry::obstacle::{ConvexPlanes, HalfSpace, MeshObstacle, Obb, Obstacle as Geometry, Plane};
use spindle_geometry::stl::TriangleMesh;
use std::collections::HashSet;

/// Id of a part within a catalog.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Deserialize, Serialize)]
#[serde(transparent)]
pub struct PartId(pub String);

/// Id of a task within a part.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Deserialize, Serialize)]
#[serde(transparent)]
pub struct TaskId(pub String);

/// One part: robot, obstacles, tasks and sequencing constraints.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Part {
    /// Part id (unique in the catalog).
    pub id: PartId,
    /// Robot model name (must match the robot given to the stage).
    pub robot: String,
    /// Family of variants the part belongs to (see [`crate::family`]); parts
    /// without one are grouped by the engine.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub family: Option<String>,
    /// World pose of the robot base (default: identity).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<PoseSpec>,
    /// Tool mounted for this part (default: the robot model's tool).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tool: Option<PartTool>,
    /// Obstacles: workpiece bodies and fixtures.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// Tasks (at least two for a cost matrix).
    #[serde(default)]
    pub tasks: Vec<Task>,
    /// Forced and forbidden connections between tasks (for the sequencer).
    #[serde(default)]
    pub connections: Vec<Connection>,
    /// Safe home positions (joint vectors), deg.
    #[serde(default)]
    pub homes: Vec<Home>,
}

/// The tool of a part: flange -> tool centre point (tool z = spindle axis).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PartTool {
    /// Flange -> TCP translation, mm (flange frame).
    pub xyz_mm: [f64; 3],
    /// Flange -> TCP rotation, Cardan `[x, y, z]`, deg (`R = Rz Ry Rx`).
    #[serde(default)]
    pub rpy_deg: [f64; 3],
}

/// A pose given by position and orientation.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Position, mm.
    pub position_mm: [f64; 3],
    /// Cardan angles `[x, y, z]`, deg (`R = Rz Ry Rx`); exclusive with `rotation`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rpy_deg: Option<[f64; 3]>,
    /// Rotation matrix, row-major rows; exclusive with `rpy_deg`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<[[f64; 3]; 3]>,
}

/// What an obstacle is to the planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleRole {
    /// Part of the workpiece: enclosed by the graph method's safe volume, and
    /// the body the tool touches at tasks.
    #[default]
    Workpiece,
    /// Anything else (table, clamps, walls).
    Fixture,
}

/// One obstacle of a part.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Obstacle id (for reports).
    pub id: String,
    /// Workpiece or fixture.
    #[serde(default)]
    pub role: ObstacleRole,
    /// Geometry.
    pub shape: Shape,
    /// Robot bodies (0 = base, i = after joint i) not checked against this
    /// obstacle: a fixture that encloses, say, the shoulder column by design.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub exempt_links: Vec<usize>,
}

/// Obstacle geometry.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// Oriented box by centre, half extents and rotation.
    Box {
        /// Centre, mm.
        center_mm: [f64; 3],
        /// Half extents along the box axes, mm.
        half_extents_mm: [f64; 3],
        /// Cardan angles of the box axes, deg (default: axis-aligned).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rpy_deg: Option<[f64; 3]>,
    },
    /// Convex region bounded by planes `[a, b, c, lambda_mm]` (eq. 63).
    Planes {
        /// The planes; inside when every `a x + b y + c z + lambda >= 0`.
        planes: Vec<[f64; 4]>,
    },
    /// A single half-space `[a, b, c, lambda_mm]`.
    HalfSpace {
        /// The plane; inside when `a x + b y + c z + lambda >= 0`.
        plane: [f64; 4],
    },
    /// A triangle mesh, referenced by path relative to the part file (the
    /// pipeline loads it). A closed mesh is a solid, an open one a surface;
    /// the planner tests the exact triangles behind the mesh's box.
    Mesh {
        /// Relative path of the STL file.
        path: String,
        /// Scale to metres of the file's units (default 1e-3: STL in mm).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        scale_to_m: Option<f64>,
    },
}

/// One task: a tool pose at the contact point.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// Task id (unique within the part).
    pub id: TaskId,
    /// Position of the tool tip, mm.
    pub position_mm: [f64; 3],
    /// Cardan angles, deg; exclusive with `rotation`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rpy_deg: Option<[f64; 3]>,
    /// Rotation matrix rows; exclusive with `rpy_deg`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<[[f64; 3]; 3]>,
    /// Cluster name (tasks of a cluster are done in one sub-path, eq. 31).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cluster: Option<String>,
    /// Optional machining path executed at the task, with its own duration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<TaskPath>,
}

/// A machining path executed at a task.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TaskPath {
    /// Duration of the path, s (added to the cycle by the sequencer).
    pub duration_s: f64,
    /// Further tool-tip positions along the path, mm (the task pose is the start).
    #[serde(default)]
    pub waypoints_mm: Vec<[f64; 3]>,
}

/// Kind of an explicit connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ConnectionKind {
    /// The two tasks must be consecutive (eq. 29).
    Forced,
    /// The two tasks must not be consecutive (eq. 30).
    Forbidden,
}

/// An explicit connection between two tasks.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Connection {
    /// First task.
    pub a: TaskId,
    /// Second task.
    pub b: TaskId,
    /// Forced or forbidden.
    pub kind: ConnectionKind,
}

/// A safe home position.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Home {
    /// Home id.
    pub id: String,
    /// Joint vector, deg.
    pub joints_deg: Vec<f64>,
}

/// Problems with a part's data, each naming the element at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CatalogError {
    /// The TOML did not parse or did not match the schema.
    #[error("part TOML: {0}")]
    Toml(String),
    /// The part names a robot other than the one given.
    #[error("part {part}: unknown robot {robot:?} (have {known:?})")]
    UnknownRobot {
        /// Part id.
        part: String,
        /// Robot named by the part.
        robot: String,
        /// Robot available.
        known: String,
    },
    /// The part has no task.
    #[error("part {part}: no tasks")]
    EmptyPart {
        /// Part id.
        part: String,
    },
    /// Two tasks share an id.
    #[error("part {part}: duplicate task id {task}")]
    DuplicateTask {
        /// Part id.
        part: String,
        /// Repeated id.
        task: String,
    },
    /// A pose has a non-finite number.
    #[error("part {part}: {element}: non-finite value in field {field}")]
    NonFinite {
        /// Part id.
        part: String,
        /// Element (task or obstacle id).
        element: String,
        /// Field name.
        field: String,
    },
    /// A rotation matrix is not orthonormal with determinant +1.
    #[error("part {part}: {element}: rotation is not orthonormal (error {error:.2e})")]
    NotOrthonormal {
        /// Part id.
        part: String,
        /// Element.
        element: String,
        /// Frobenius norm of R^T R - I plus |det R - 1|.
        error: f64,
    },
    /// Both or neither of `rpy_deg` and `rotation` were given.
    #[error("part {part}: {element}: give exactly one of rpy_deg and rotation")]
    AmbiguousRotation {
        /// Part id.
        part: String,
        /// Element.
        element: String,
    },
    /// Two tasks have the same pose (a start equal to an end).
    #[error("part {part}: tasks {a} and {b} have the same pose")]
    CoincidentTasks {
        /// Part id.
        part: String,
        /// First task.
        a: String,
        /// Second task.
        b: String,
    },
    /// An obstacle contains the robot base.
    #[error("part {part}: obstacle {obstacle} encloses the robot base")]
    BaseInsideObstacle {
        /// Part id.
        part: String,
        /// Obstacle id.
        obstacle: String,
    },
    /// A plane, box or mesh description is degenerate.
    #[error("part {part}: obstacle {obstacle}: {reason}")]
    BadObstacle {
        /// Part id.
        part: String,
        /// Obstacle id.
        obstacle: String,
        /// What is wrong.
        reason: String,
    },
    /// A connection names an unknown task.
    #[error("part {part}: connection {a}-{b} names an unknown task")]
    BadConnection {
        /// Part id.
        part: String,
        /// First task.
        a: String,
        /// Second task.
        b: String,
    },
    /// A mesh obstacle was not supplied by the caller.
    #[error("part {part}: obstacle {obstacle}: mesh {path} not loaded")]
    MeshMissing {
        /// Part id.
        part: String,
        /// Obstacle id.
        obstacle: String,
        /// Path in the part file.
        path: String,
    },
}

/// Several problems of one part, all reported at once.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
pub struct CatalogErrors(pub Vec<CatalogError>);

/// Parses one part from its TOML text.
pub fn parse_part(toml_text: &str) -> Result<Part, CatalogError> {
    toml::from_str(toml_text).map_err(|e| CatalogError::Toml(e.to_string()))
}

/// An obstacle in SI: its geometry is the collision stack's own
/// ([`spindle_geometry::Obstacle`]: box, half-space, plane set or mesh).
#[derive(Debug, Clone)]
pub struct PartObstacle {
    /// Obstacle id.
    pub id: String,
    /// Workpiece or fixture.
    pub role: ObstacleRole,
    /// Geometry, world frame, metres.
    pub shape: Geometry,
    /// Robot bodies not checked against this obstacle.
    pub exempt_links: Vec<usize>,
}

/// A task in SI.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedTask {
    /// Task id.
    pub id: TaskId,
    /// World pose of the tool frame at the contact point.
    pub world_from_tool: Isometry3<f64>,
    /// Cluster name.
    pub cluster: Option<String>,
    /// Duration of the task's own path, s (0 without a path).
    pub task_duration_s: f64,
}

/// A validated part in SI, ready for the planners.
#[derive(Debug, Clone)]
pub struct ResolvedPart {
    /// Part id.
    pub id: PartId,
    /// World pose of the robot base.
    pub world_from_base: Isometry3<f64>,
    /// Flange -> TCP of the part's tool, when the part overrides the robot's.
    pub flange_from_tool: Option<Isometry3<f64>>,
    /// Obstacles.
    pub obstacles: Vec<PartObstacle>,
    /// Tasks.
    pub tasks: Vec<ResolvedTask>,
    /// Explicit connections, as task indices.
    pub connections: Vec<(usize, usize, ConnectionKind)>,
    /// Homes, rad.
    pub homes: Vec<(String, Vec<f64>)>,
}

/// How deep the base origin may sit inside an obstacle before the obstacle
/// counts as enclosing the base: a base plate on a table (Test 1's plane 7 is
/// 1.6 mm above the base origin) is normal, a body around the base is not.
pub const BASE_EMBED_TOLERANCE_M: f64 = 0.01;

fn rpy_rotation(rpy_deg: [f64; 3]) -> Rotation3<f64> {
    let [x, y, z] = rpy_deg.map(f64::to_radians);
    Rotation3::from_axis_angle(&Vector3::z_axis(), z)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), y)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), x)
}

/// Pose from position (mm) and exactly one of Cardan angles or matrix rows.
fn pose(
    part: &str,
    element: &str,
    position_mm: [f64; 3],
    rpy_deg: Option<[f64; 3]>,
    rotation: Option<[[f64; 3]; 3]>,
    errs: &mut Vec<CatalogError>,
) -> Option<Isometry3<f64>> {
    let nonfinite = |field: &str| CatalogError::NonFinite {
        part: part.into(),
        element: element.into(),
        field: field.into(),
    };
    if position_mm.iter().any(|v| !v.is_finite()) {
        errs.push(nonfinite("position_mm"));
        return None;
    }
    let rot = match (rpy_deg, rotation) {
        (Some(r), None) => {
            if r.iter().any(|v| !v.is_finite()) {
                errs.push(nonfinite("rpy_deg"));
                return None;
            }
            rpy_rotation(r)
        }
        (None, Some(m)) => {
            if m.iter().flatten().any(|v| !v.is_finite()) {
                errs.push(nonfinite("rotation"));
                return None;
            }
            let r = Matrix3::from_fn(|i, j| m[i][j]);
            let err = (r.transpose() * r - Matrix3::identity()).norm() + (r.determinant() - 1.0).abs();
            // Printed matrices such as the thesis' sqrt(2)/2 entries carry a few
            // digits: accept rounding, reject anything that is not a rotation.
            if err > 1e-3 {
                errs.push(CatalogError::NotOrthonormal {
                    part: part.into(),
                    element: element.into(),
                    error: err,
                });
                return None;
            }
            // Re-orthonormalise so downstream IK sees an exact rotation.
            Rotation3::from_matrix(&r)
        }
        _ => {
            errs.push(CatalogError::AmbiguousRotation {
                part: part.into(),
                element: element.into(),
            });
            return None;
        }
    };
    let p = Vector3::from(position_mm) * 1e-3;
    Some(Isometry3::from_parts(
        Translation3::from(p),
        UnitQuaternion::from_rotation_matrix(&rot),
    ))
}

impl Part {
    /// Validates the part against `robot_name` and converts it to SI.
    ///
    /// `meshes` supplies every mesh obstacle (metres, world frame) by its
    /// path; the pipeline reads the files. All problems are returned together.
    pub fn validate(
        &self,
        robot_name: &str,
        meshes: &dyn Fn(&str) -> Option<TriangleMesh>,
    ) -> Result<ResolvedPart, CatalogErrors> {
        let part = self.id.0.as_str();
        let mut errs = Vec::new();
        if self.robot != robot_name {
            errs.push(CatalogError::UnknownRobot {
                part: part.into(),
                robot: self.robot.clone(),
                known: robot_name.into(),
            });
        }
        if self.tasks.is_empty() {
            errs.push(CatalogError::EmptyPart { part: part.into() });
        }
        let world_from_base = match &self.base {
            None => Isometry3::identity(),
            Some(b) => {
                pose(part, "base", b.position_mm, b.rpy_deg, b.rotation, &mut errs).unwrap_or_else(Isometry3::identity)
            }
        };
        let flange_from_tool = self
            .tool
            .as_ref()
            .and_then(|t| pose(part, "tool", t.xyz_mm, Some(t.rpy_deg), None, &mut errs));
        let mut seen = HashSet::new();
        let mut tasks = Vec::new();
        for t in &self.tasks {
            if !seen.insert(t.id.0.clone()) {
                errs.push(CatalogError::DuplicateTask {
                    part: part.into(),
                    task: t.id.0.clone(),
                });
            }
            let d = t.path.as_ref().map_or(0.0, |p| p.duration_s);
            if !d.is_finite() || d < 0.0 {
                errs.push(CatalogError::NonFinite {
                    part: part.into(),
                    element: t.id.0.clone(),
                    field: "path.duration_s".into(),
                });
            }
            if let Some(p) = pose(part, &t.id.0, t.position_mm, t.rpy_deg, t.rotation, &mut errs) {
                tasks.push(ResolvedTask {
                    id: t.id.clone(),
                    world_from_tool: p,
                    cluster: t.cluster.clone(),
                    task_duration_s: d,
                });
            }
        }
        for i in 0..tasks.len() {
            for j in i + 1..tasks.len() {
                let (a, b) = (&tasks[i].world_from_tool, &tasks[j].world_from_tool);
                if (a.translation.vector - b.translation.vector).norm() < 1e-6
                    && a.rotation.angle_to(&b.rotation) < 1e-6
                {
                    errs.push(CatalogError::CoincidentTasks {
                        part: part.into(),
                        a: tasks[i].id.0.clone(),
                        b: tasks[j].id.0.clone(),
                    });
                }
            }
        }
        let mut obstacles = Vec::new();
        for o in &self.obstacles {
            let bad = |reason: &str| CatalogError::BadObstacle {
                part: part.into(),
                obstacle: o.id.clone(),
                reason: reason.into(),
            };
            let shape = match &o.shape {
                Shape::Box {
                    center_mm,
                    half_extents_mm,
                    rpy_deg,
                } => {
                    let nums = center_mm.iter().chain(half_extents_mm).chain(rpy_deg.iter().flatten());
                    if nums.clone().any(|v| !v.is_finite()) {
                        errs.push(bad("non-finite value"));
                        continue;
                    }
                    if half_extents_mm.iter().any(|&h| h <= 0.0) {
                        errs.push(bad("half extents must be positive"));
                        continue;
                    }
                    let rot = rpy_rotation(rpy_deg.unwrap_or([0.0; 3]));
                    match Obb::new(
                        Point3::from(Vector3::from(*center_mm) * 1e-3),
                        Vector3::from(*half_extents_mm) * 1e-3,
                        UnitQuaternion::from_rotation_matrix(&rot),
                    ) {
                        Ok(b) => Geometry::Box(b),
                        Err(e) => {
                            errs.push(bad(&e.to_string()));
                            continue;
                        }
                    }
                }
                Shape::Planes { planes } => {
                    if planes.is_empty() {
                        errs.push(bad("no planes"));
                        continue;
                    }
                    match si_planes(planes) {
                        // Three orthogonal pairs of opposite planes are a box (exact distances).
                        Ok(ps) => match <&[Plane; 6]>::try_from(&ps.planes[..])
                            .ok()
                            .and_then(|six| Obb::from_planes(six).ok())
                        {
                            Some(b) => Geometry::Box(b),
                            None => Geometry::Planes(ps),
                        },
                        Err(_) => {
                            errs.push(bad("plane normal is zero or non-finite"));
                            continue;
                        }
                    }
                }
                Shape::HalfSpace { plane } => match si_planes(&[*plane]) {
                    Ok(ps) => Geometry::HalfSpace(HalfSpace { plane: ps.planes[0] }),
                    Err(_) => {
                        errs.push(bad("plane normal is zero or non-finite"));
                        continue;
                    }
                },
                Shape::Mesh { path, .. } => {
                    let Some(mesh) = meshes(path) else {
                        errs.push(CatalogError::MeshMissing {
                            part: part.into(),
                            obstacle: o.id.clone(),
                            path: path.clone(),
                        });
                        continue;
                    };
                    match ExactMesh::new(mesh.vertices, mesh.triangles).map(MeshObstacle::new) {
                        Ok(Some(m)) => Geometry::Mesh(m),
                        Ok(None) => {
                            errs.push(bad(&format!("mesh {path} has no vertices")));
                            continue;
                        }
                        Err(e) => {
                            errs.push(bad(&format!("mesh {path}: {e}")));
                            continue;
                        }
                    }
                }
            };
            if shape.depth_m(&Point3::from(world_from_base.translation.vector)) > BASE_EMBED_TOLERANCE_M {
                errs.push(CatalogError::BaseInsideObstacle {
                    part: part.into(),
                    obstacle: o.id.clone(),
                });
            }
            obstacles.push(PartObstacle {
                id: o.id.clone(),
                role: o.role,
                shape,
                exempt_links: o.exempt_links.clone(),
            });
        }
        let index = |id: &TaskId| tasks.iter().position(|t| &t.id == id);
        let mut connections = Vec::new();
        for c in &self.connections {
            match (index(&c.a), index(&c.b)) {
                (Some(a), Some(b)) if a != b => connections.push((a, b, c.kind)),
                _ => errs.push(CatalogError::BadConnection {
                    part: part.into(),
                    a: c.a.0.clone(),
                    b: c.b.0.clone(),
                }),
            }
        }
        let homes = self
            .homes
            .iter()
            .map(|h| (h.id.clone(), h.joints_deg.iter().map(|d| d.to_radians()).collect()))
            .collect();
        if errs.is_empty() {
            Ok(ResolvedPart {
                id: self.id.clone(),
                world_from_base,
                flange_from_tool,
                obstacles,
                tasks,
                connections,
                homes,
            })
        } else {
            Err(CatalogErrors(errs))
        }
    }
}

/// Planes `[a, b, c, lambda_mm]` in metres with unit normals.
fn si_planes(planes: &[[f64; 4]]) -> Result<ConvexPlanes, spindle_geometry::ObstacleError> {
    let si: Vec<Plane> = planes
        .iter()
        .map(|p| Plane::new(p[0], p[1], p[2], p[3] * 1e-3))
        .collect();
    ConvexPlanes::new(&si)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEST1: &str = r#"
id = "t1"
robot = "viper"
[[obstacles]]
id = "wp"
shape = { kind = "planes", planes = [[1,0,0,-368],[-1,0,0,532],[0,1,0,67],[0,-1,0,167],[0,0,1,1.6],[0,0,-1,55.4]] }
[[obstacles]]
id = "table"
role = "fixture"
shape = { kind = "half_space", plane = [0, 0, -1, 1.6] }
[[tasks]]
id = "A"
position_mm = [490, 167.5, 18.4]
rpy_deg = [0, 90, -90]
[[tasks]]
id = "B"
position_mm = [410, -67.5, 48.4]
rpy_deg = [0, 90, 90]
"#;

    fn no_mesh(_: &str) -> Option<TriangleMesh> {
        None
    }

    #[test]
    fn table_3_planes_become_the_test_1_box() {
        let p = parse_part(TEST1).unwrap().validate("viper", &no_mesh).unwrap();
        let Geometry::Box(obb) = &p.obstacles[0].shape else {
            panic!("Table 3's planes are a box")
        };
        let c = obb.centre.coords;
        assert!((c - Vector3::new(0.450, 0.050, 0.0269)).norm() < 1e-12, "{c}");
        let mut h: Vec<f64> = obb.half_extents_m.iter().copied().collect();
        h.sort_by(f64::total_cmp);
        assert!((h[0] - 0.0285).abs() < 1e-12 && (h[1] - 0.082).abs() < 1e-12 && (h[2] - 0.117).abs() < 1e-12);
        // Tool z at A points along -y, into the face y = 167 (seed-cases.md).
        let z = p.tasks[0].world_from_tool.rotation * Vector3::z();
        assert!((z - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12, "{z}");
    }

    #[test]
    fn bad_input_is_reported_per_field() {
        let text = TEST1
            .replace("robot = \"viper\"", "robot = \"puma\"")
            .replace("[410, -67.5, 48.4]", "[490, 167.5, 18.4]")
            .replace("rpy_deg = [0, 90, 90]", "rpy_deg = [0, 90, -90]");
        let e = parse_part(&text).unwrap().validate("viper", &no_mesh).unwrap_err();
        assert!(e.0.iter().any(|e| matches!(e, CatalogError::UnknownRobot { .. })));
        assert!(e.0.iter().any(|e| matches!(e, CatalogError::CoincidentTasks { .. })));
        let text = TEST1.replace("id = \"B\"", "id = \"A\"");
        let e = parse_part(&text).unwrap().validate("viper", &no_mesh).unwrap_err();
        assert!(matches!(&e.0[0], CatalogError::DuplicateTask { task, .. } if task == "A"));
        let text = TEST1.replace("rpy_deg = [0, 90, 90]", "rotation = [[1,0,0],[0,2,0],[0,0,1]]");
        let e = parse_part(&text).unwrap().validate("viper", &no_mesh).unwrap_err();
        assert!(matches!(&e.0[0], CatalogError::NotOrthonormal { element, .. } if element == "B"));
        let text = TEST1.replace("position_mm = [490, 167.5, 18.4]", "position_mm = [nan, 167.5, 18.4]");
        let e = parse_part(&text).unwrap().validate("viper", &no_mesh).unwrap_err();
        assert!(matches!(&e.0[0], CatalogError::NonFinite { field, .. } if field == "position_mm"));
        let text = TEST1.replace("plane = [0, 0, -1, 1.6]", "plane = [0, 0, 1, 100]");
        let e = parse_part(&text).unwrap().validate("viper", &no_mesh).unwrap_err();
        assert!(matches!(&e.0[0], CatalogError::BaseInsideObstacle { obstacle, .. } if obstacle == "table"));
        let e = parse_part("id = \"x\"\nrobot = \"viper\"\n")
            .unwrap()
            .validate("viper", &no_mesh)
            .unwrap_err();
        assert!(matches!(&e.0[0], CatalogError::EmptyPart { .. }));
        assert!(parse_part(
            &TEST1
                .replace("cluster", "x")
                .replace("[[tasks]]\nid = \"A\"", "[[tasks]]\nid = \"A\"\ncolour = 3")
        )
        .is_err());
    }
}
