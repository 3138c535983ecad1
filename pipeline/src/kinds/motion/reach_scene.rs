//! The `scene` option of `movement_costs` (`scene = true`): per part a side
//! file `scene/<part>.mcap` that Foxglove's 3D panel shows as it is, written
//! as the `trajectories` scene is (same topics, frames and entity ids).
//!
//! There is no tour yet, so the timeline visits the part's tasks one per
//! second in catalog order, the robot standing in each reachable task's
//! reach configuration: the configuration at that task of its fastest
//! feasible move in `costs` (the tool angle and IK branch the cost matrix
//! uses there), else of a move the planner flagged (a direct move that
//! collides: its ends are free, its motion is not). At time 0: the URDF on `/robot_description` when the robot
//! came from one, else the collision capsules on `/scene/robot`; the
//! workpiece and fixture on `/scene/part`; on `/scene/tasks` an arrow along
//! each task's spindle axis ending at its contact point, green when
//! reachable, red when not, labelled with the task id (and for an unreachable
//! task the body and obstacle of its closest contact and the depth), the
//! same facts as entity metadata. At each visit: the joint state on
//! `/joint_states`, the tool pose by FK on `/tool_pose`, every link frame on
//! `/tf`, and on `/scene/reach` a marker at the task with its tool angle,
//! branch and move. A reachable task whose moves all lack a configuration
//! has no visit; its metadata says so.

use super::trajectories::{
    capsule_entities, entity, pose, rgba, role_name, scene_update, transforms, vector, TfFrames,
};
use crate::data::{input, InputData};
use crate::mcapio::{JointState, McapBuffer, PoseStamped};
use crate::registry::PrepareContext;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use serde_json::{json, Value};
use spindle_geometry::fk::fk_tool;
use spindle_geometry::{Obstacle as Geometry, RobotModel};
use spindle_motion::catalog::{ObstacleRole, ResolvedPart, ResolvedTask};
use spindle_motion::costs::{PartCosts, TaskReport};
use spindle_motion::scene::mounted;
use std::collections::BTreeMap;

/// Time between two task visits of the timeline [ns].
const VISIT_NS: u64 = 1_000_000_000;

/// The scene option of one `movement_costs` stage.
pub(super) struct ReachScene {
    /// The URDF text for Foxglove's URDF layer, when the robot came from one.
    urdf: Option<String>,
}

/// The configuration a task is shown in: its end of its fastest feasible
/// move, else of a move the planner flagged (`reason` says why).
struct Reach<'a> {
    q: &'a [f64],
    theta_rad: f64,
    branch: &'a str,
    other: &'a str,
    time_s: f64,
    reason: Option<&'a str>,
}

impl Reach<'_> {
    /// Feasible moves first, then the faster (infinite for a flagged move).
    fn rank(&self) -> (bool, f64) {
        (self.reason.is_some(), self.time_s)
    }
}

impl ReachScene {
    /// The option of a stage: None when off; reads the URDF text of a URDF robot.
    pub(super) fn prepare(ctx: &PrepareContext, on: bool) -> Result<Option<Self>, String> {
        if !on {
            return Ok(None);
        }
        // The URDF's bytes are in the robot's fingerprint already, so the cache key covers them.
        let urdf = match input(ctx.inputs, "robot")? {
            InputData::Path { path, format } if format == "urdf" => {
                Some(std::fs::read_to_string(path).map_err(|e| format!("robot model {}: {e}", path.display()))?)
            }
            _ => None,
        };
        Ok(Some(Self { urdf }))
    }

    /// The scene file of one part (name under the stage's folder, bytes),
    /// with `model` mounted as the part says (its base and tool).
    pub(super) fn file(
        &self,
        costs: &PartCosts,
        part: &ResolvedPart,
        model: &RobotModel,
    ) -> Result<(String, Vec<u8>), String> {
        let mounted = mounted(model, part).map_err(|e| format!("part {}: {e}", part.id.0))?;
        let robot = &mounted;
        let reach = reach_configurations(costs);
        let reports: BTreeMap<&str, &TaskReport> = costs.tasks.iter().map(|t| (t.task.as_str(), t)).collect();
        let mut mcap = McapBuffer::in_memory()?;
        match &self.urdf {
            Some(text) => mcap.string("/robot_description", 0, text)?,
            None => mcap.scene_update("/scene/robot", 0, &scene_update(capsule_entities(robot)))?,
        }
        mcap.scene_update("/scene/part", 0, &scene_update(obstacle_entities(part)))?;
        let tasks = part
            .tasks
            .iter()
            .map(|t| task_entity(t, reports.get(t.id.0.as_str()).copied(), reach.get(t.id.0.as_str())))
            .collect();
        mcap.scene_update("/scene/tasks", 0, &scene_update(tasks))?;
        let names: Vec<String> = robot.joints().iter().map(|j| j.name.clone()).collect();
        let frames = TfFrames::of(robot);
        let visits = part
            .tasks
            .iter()
            .filter_map(|t| reach.get(t.id.0.as_str()).map(|r| (t, r)));
        for (k, (task, r)) in visits.enumerate() {
            let stamp = k as u64 * VISIT_NS;
            let tool = fk_tool(robot, r.q).map_err(|e| format!("task {}: tool pose: {e}", task.id.0))?;
            let (p, o) = (tool.translation.vector, tool.rotation);
            mcap.joint_state(
                "/joint_states",
                &JointState::new(stamp, "base", names.clone(), r.q.to_vec(), Vec::new()),
            )?;
            mcap.pose_stamped(
                "/tool_pose",
                &PoseStamped::new(stamp, "world", [p.x, p.y, p.z], [o.i, o.j, o.k, o.w]),
            )?;
            mcap.tf("/tf", &transforms(robot, &frames, stamp, r.q))?;
            mcap.scene_update("/scene/reach", stamp, &scene_update(vec![visit_entity(task, r, stamp)]))?;
        }
        Ok((format!("scene/{}.mcap", part.id.0), mcap.finish()?))
    }
}

/// Each task's end of its fastest feasible move, else of its first flagged
/// move with a configuration (the first row on a tie, so the choice follows
/// the table's order), by task id. A flagged move's ends are collision-free
/// configurations at the tasks; only the motion between them is not.
fn reach_configurations(costs: &PartCosts) -> BTreeMap<&str, Reach<'_>> {
    let mut best: BTreeMap<&str, Reach<'_>> = BTreeMap::new();
    for row in &costs.rows {
        let feasible = row.feasible && row.time_s.is_finite();
        let reason = (!feasible).then(|| row.reason.as_deref().unwrap_or("infeasible"));
        let ends = [
            (
                &row.task_a,
                &row.joints_a_rad,
                row.theta_a_rad,
                &row.branch_a,
                &row.task_b,
            ),
            (
                &row.task_b,
                &row.joints_b_rad,
                row.theta_b_rad,
                &row.branch_b,
                &row.task_a,
            ),
        ];
        for (task, q, theta_rad, branch, other) in ends {
            let reach = Reach {
                q,
                theta_rad,
                branch,
                other,
                time_s: if feasible { row.time_s } else { f64::INFINITY },
                reason,
            };
            if q.is_empty() || best.get(task.as_str()).is_some_and(|b| b.rank() <= reach.rank()) {
                continue;
            }
            best.insert(task, reach);
        }
    }
    best
}

/// A foxglove key-value list.
fn metadata(pairs: &[(&str, String)]) -> Value {
    pairs.iter().map(|(k, v)| json!({"key": k, "value": v})).collect()
}

/// Arrow along the task's spindle axis, its tip at the contact point, with its label.
fn task_entity(task: &ResolvedTask, report: Option<&TaskReport>, reach: Option<&Reach<'_>>) -> Value {
    // Foxglove's arrows point along their +x: rotate x onto the tool's z (spindle) axis.
    let x_to_z = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2);
    let (shaft_m, head_m) = (0.04, 0.01);
    let axis = task.world_from_tool.rotation * Vector3::z();
    let tail = Point3::from(task.world_from_tool.translation.vector - axis * (shaft_m + head_m));
    let arrow = Isometry3::from_parts(tail.coords.into(), task.world_from_tool.rotation * x_to_z);
    let label_at = Isometry3::from_parts((tail.coords - axis * 0.01).into(), UnitQuaternion::identity());
    let reachable = report.is_some_and(|r| r.reachable);
    let mut facts = vec![("reachable", reachable.to_string())];
    let mut label = task.id.0.clone();
    if let Some(r) = report {
        facts.push((
            "feasible_thetas",
            format!("{} of {}", r.feasible_thetas, r.thetas_tried),
        ));
        if let Some(reason) = &r.reason {
            facts.push(("reason", reason.clone()));
            label = format!("{label}: unreachable");
        }
        if let Some(c) = &r.contact {
            let depth_mm = -c.distance_m * 1e3;
            facts.extend([
                ("contact_body", c.body.clone()),
                ("contact_obstacle", c.obstacle.clone()),
                ("penetration_mm", format!("{depth_mm:.3}")),
            ]);
            label = format!("{label} ({} in {}, {depth_mm:.1} mm)", c.body, c.obstacle);
        }
    }
    match reach {
        Some(r) => facts.extend(reach_facts(r)),
        None if reachable => facts.push(("configuration", "none: no move from this task has one".into())),
        None => {}
    }
    let color = if reachable {
        rgba(0.15, 0.65, 0.3, 1.0)
    } else {
        rgba(0.85, 0.15, 0.1, 1.0)
    };
    let mut e = entity(&format!("task/{}", task.id.0));
    e["metadata"] = metadata(&facts);
    e["arrows"] = json!([{
        "pose": pose(&arrow),
        "shaft_length": shaft_m,
        "shaft_diameter": 0.003,
        "head_length": head_m,
        "head_diameter": 0.008,
        "color": color,
    }]);
    e["texts"] = json!([{
        "pose": pose(&label_at),
        "billboard": true,
        "font_size": 14.0,
        "scale_invariant": true,
        "color": rgba(0.1, 0.1, 0.1, 1.0),
        "text": label,
    }]);
    e
}

/// The tool angle, branch and move that chose a task's configuration.
fn reach_facts(r: &Reach<'_>) -> Vec<(&'static str, String)> {
    let mut facts = vec![
        ("theta_deg", format!("{:.3}", r.theta_rad.to_degrees())),
        ("branch", r.branch.to_string()),
    ];
    match r.reason {
        None => facts.extend([
            ("fastest_move_to", r.other.to_string()),
            ("fastest_move_s", format!("{:.4}", r.time_s)),
        ]),
        Some(reason) => facts.extend([
            ("flagged_move_to", r.other.to_string()),
            ("flagged", reason.to_string()),
        ]),
    }
    facts
}

/// One line of what the robot stands in at a task.
fn reach_line(task: &ResolvedTask, r: &Reach<'_>) -> String {
    let head = format!("{}: theta {:.1} deg, {}", task.id.0, r.theta_rad.to_degrees(), r.branch);
    match r.reason {
        None => format!("{head}; fastest move to {} in {:.3} s", r.other, r.time_s),
        Some(reason) => format!("{head}; no feasible move (to {}: {reason})", r.other),
    }
}

/// The marker of a visit: a sphere at the contact point and what the robot stands in.
fn visit_entity(task: &ResolvedTask, r: &Reach<'_>, stamp: u64) -> Value {
    let at = task.world_from_tool.translation.vector;
    let mut e = entity("reach");
    e["timestamp"] = json!({"sec": stamp / VISIT_NS, "nsec": stamp % VISIT_NS});
    let mut facts = vec![("task", task.id.0.clone())];
    facts.extend(reach_facts(r));
    e["metadata"] = metadata(&facts);
    e["spheres"] = json!([{
        "pose": pose(&Isometry3::translation(at.x, at.y, at.z)),
        "size": vector([0.02; 3]),
        "color": rgba(0.95, 0.8, 0.1, 0.8),
    }]);
    e["texts"] = json!([{
        "pose": pose(&Isometry3::translation(at.x, at.y, at.z + 0.03)),
        "billboard": true,
        "font_size": 16.0,
        "scale_invariant": true,
        "color": rgba(0.1, 0.1, 0.1, 1.0),
        "text": reach_line(task, r),
    }]);
    e
}

/// The part's obstacles from their resolved shapes: boxes as cubes, meshes as
/// triangle lists, half-spaces as a 2 m slab 10 mm thick on their inside.
fn obstacle_entities(part: &ResolvedPart) -> Vec<Value> {
    let mut out = Vec::new();
    for o in &part.obstacles {
        let color = match o.role {
            ObstacleRole::Workpiece => rgba(0.55, 0.62, 0.72, 1.0),
            ObstacleRole::Fixture => rgba(0.62, 0.52, 0.42, 0.6),
        };
        let mut e = entity(&format!("{}/{}", role_name(o.role), o.id));
        match &o.shape {
            Geometry::Mesh(m) => {
                e["triangles"] = json!([{
                    "pose": pose(&Isometry3::identity()),
                    "points": m.mesh.vertices().iter().map(|p| vector([p.x, p.y, p.z])).collect::<Vec<_>>(),
                    "color": color,
                    "colors": [],
                    "indices": m.mesh.triangles().iter().flatten().collect::<Vec<_>>(),
                }]);
            }
            Geometry::HalfSpace(half) => {
                let (n, lambda) = (half.plane.normal(), half.plane.lambda_m);
                // Inside is n . x + lambda >= 0.
                let centre = Point3::from(-n * lambda) + n * 0.005;
                let rotation = UnitQuaternion::rotation_between(&Vector3::z(), &n)
                    .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
                let frame = Isometry3::from_parts(centre.coords.into(), rotation);
                e["cubes"] = json!([{"pose": pose(&frame), "size": vector([2.0, 2.0, 0.01]), "color": color}]);
            }
            Geometry::Box(obb) => {
                let size = obb.half_extents_m * 2.0;
                e["cubes"] = json!([{
                    "pose": pose(&obb.world_from_box()),
                    "size": vector([size.x, size.y, size.z]),
                    "color": color,
                }]);
            }
            // A convex region that is not a box has no primitive of its own.
            Geometry::Planes(_) => continue,
        }
        out.push(e);
    }
    out
}
