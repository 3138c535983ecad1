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

mod error;
mod resolve;

pub use error::{CatalogError, CatalogErrors};
pub use resolve::{PartObstacle, ResolvedPart, ResolvedTask, BASE_EMBED_TOLERANCE_M};
use serde::{Deserialize, Serialize};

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

/// Parses one part from its TOML text.
pub fn parse_part(toml_text: &str) -> Result<Part, CatalogError> {
    toml::from_str(toml_text).map_err(|e| CatalogError::Toml(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use spindle_geometry::obstacle::Obstacle as Geometry;
    use spindle_geometry::stl::TriangleMesh;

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
