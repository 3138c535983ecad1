//! `trajectories`: assembles each part's full cycle along its tour from the
//! pair motions chosen by `movement_costs` (thesis 3.6.1, 4.3), one item per
//! part. A leg from task i to task j uses the motion of the pair (i, j), or
//! that of (j, i) played backwards. During a task's own time (the tours'
//! `task_time_s`, its grinding path of thesis 3.7) the robot holds still in
//! the configuration it arrived in: the catalog gives a path as tool-tip
//! waypoints, not joints, and the pair motions start and end at the task
//! pose. The first task's time comes before the first leg; an open path
//! holds at its last task after the last leg.
//!
//! Outputs: `cycles` (part; cycle time = legs + tasks, time in the pair
//! motions, time in the tasks) and a side file `cycle/<part>.mcap` with the
//! whole cycle as ROS 2 `sensor_msgs/msg/JointState` on `/joint_states` and,
//! for every joint state at the same stamp, the tool pose by forward
//! kinematics as `geometry_msgs/msg/PoseStamped` on `/tool_pose` (frame
//! `world`). The tool and the robot's base are the part's (catalog `tool` and
//! `base`, as `movement_costs` planned with them) when the optional `parts`
//! catalog is wired, else the robot model's own.
//!
//! With `scene = true` (the default) the same file is a scene that
//! Foxglove's 3D panel shows as it is: every link frame of the model by FK
//! on `/tf` (`tf2_msgs/msg/TFMessage`, frames `world`, the model's link
//! names and `tool`) at every joint-state stamp, the URDF on
//! `/robot_description` when the robot came from one, else the model's
//! collision capsules on `/scene/robot`; with the catalog wired, the
//! workpiece and fixture geometry on `/scene/part` (boxes as cubes, meshes
//! as triangle lists, half-spaces as a 2 m slab), the task frames on
//! `/scene/tasks` (an arrow along each task's spindle axis, ending at the
//! contact point, and its id) and the tool path on `/scene/tool_path` (a
//! line strip), each a `foxglove.SceneUpdate` in JSON at time 0.

mod scene;

use crate::data::{f64_col, group_rows, i64_col, input, str_col, take_rows, Fingerprint, InputData};
use crate::error::{StageError, StageResult};
use crate::io::catalog::{self, SourcedPart};
use crate::kinds::batch;
use crate::mcapio::{JointState, McapBuffer, PoseStamped};
use crate::registry::{
    check_params_as, params_from, DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage, StageKind,
};
use crate::robots;
use arrow::array::{Array, ArrayRef, Float64Array, Int64Array, ListArray, RecordBatch, StringArray};
pub(super) use scene::{capsule_entities, entity, pose, rgba, role_name, scene_update, transforms, vector, TfFrames};
use scene::{part_geometry, PartGeometry, Scene};
use serde::{Deserialize, Serialize};
use spindle_geometry::fk::fk_tool;
use spindle_geometry::RobotModel;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The `trajectories` kind.
pub struct Trajectories;

/// Parameters of `trajectories`.
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrajectoriesParams {
    /// Also write the scene for Foxglove's 3D panel into each cycle MCAP: link
    /// transforms on `/tf`, the URDF or the collision capsules, the part's
    /// geometry, task frames and tool path as `foxglove.SceneUpdate`.
    #[serde(default = "yes")]
    pub scene: bool,
}

fn yes() -> bool {
    true
}

static INPUTS: &[InputSpec] = &[
    InputSpec {
        name: "tours",
        data: DataKind::Table("tours"),
        optional: false,
        doc: "task order per part, from a sequence stage",
        shard: crate::registry::Sharding::PerItem,
    },
    InputSpec {
        name: "motions",
        data: DataKind::Table("motion_samples"),
        optional: false,
        doc: "pair motions, from a movement_costs stage",
        shard: crate::registry::Sharding::PerItem,
    },
    InputSpec {
        name: "robot",
        data: DataKind::Robot,
        optional: false,
        doc: "robot model (joint names, forward kinematics of the tool pose)",
        shard: crate::registry::Sharding::Whole,
    },
    InputSpec {
        name: "parts",
        data: DataKind::Catalog,
        optional: true,
        doc: "part catalog (TOML files or catalog tables): each part's tool and base for the tool pose (default: the robot model's), its obstacles and tasks for the scene",
        shard: crate::registry::Sharding::PerItem,
    },
];

impl StageKind for Trajectories {
    fn name(&self) -> &'static str {
        "trajectories"
    }
    fn summary(&self) -> &'static str {
        "full-cycle joint trajectory and tool pose of each part along its tour, as ROS 2 JointState and PoseStamped MCAP with the scene for Foxglove's 3D panel, and a cycle table (thesis 3.6.1, 4.3)"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        INPUTS
    }
    fn outputs(&self) -> &'static [&'static str] {
        &["cycles"]
    }
    fn params_schema(&self) -> serde_json::Value {
        crate::registry::schema_of::<TrajectoriesParams>()
    }
    fn check_params(&self, raw: &toml::Table) -> StageResult<serde_json::Value> {
        check_params_as::<TrajectoriesParams>(raw)
    }
    fn prepare(&self, ctx: &PrepareContext) -> StageResult<Box<dyn PreparedStage>> {
        let params: TrajectoriesParams = params_from(ctx.params)?;
        let tours = input(ctx.inputs, "tours")?.table("tours")?;
        let motions = input(ctx.inputs, "motions")?.table("motions")?;
        let robot_input = input(ctx.inputs, "robot")?;
        let robot = robots::load_input(robot_input, "robot")?;
        // The URDF text for Foxglove's URDF layer; its bytes are in the robot's fingerprint already.
        let urdf = match robot_input {
            InputData::Path { path, format } if params.scene && format == "urdf" => {
                Some(std::fs::read_to_string(path).map_err(|e| {
                    StageError::io(format!("robot model {}: {e}", path.display())).file(path.display().to_string())
                })?)
            }
            _ => None,
        };
        let catalog: Option<BTreeMap<String, StageResult<SourcedPart>>> = ctx
            .inputs
            .get("parts")
            .map(|d| catalog::load(d, "parts"))
            .transpose()?
            .map(|entries| entries.into_iter().map(|e| (e.id, e.part)).collect());
        let catalog_file = match ctx.inputs.get("parts") {
            Some(InputData::Path { path, .. }) => Some(path.display().to_string()),
            _ => None,
        };
        let names: Vec<String> = robot.model.joints().iter().map(|j| j.name.clone()).collect();
        let motion_groups: BTreeMap<String, Vec<u32>> =
            group_rows(&motions.batch, "part", "part")?.into_iter().collect();
        let mut items = Vec::new();
        let mut parts = Vec::new();
        for (part, tour_rows) in group_rows(&tours.batch, "part", "part")? {
            let tour = take_rows(&tours.batch, &tour_rows)?;
            let sample_rows = motion_groups.get(&part).cloned().unwrap_or_default();
            let samples = take_rows(&motions.batch, &sample_rows)?;
            let mut fingerprint = Fingerprint::new()
                .bytes(robot.fingerprint.as_bytes())
                .batch(&tour)?
                .batch(&samples)?;
            let mut geometry = None;
            let model = match &catalog {
                None => Ok(robot.model.clone()),
                Some(catalog) => match catalog.get(&part) {
                    Some(Ok(entry)) => {
                        fingerprint = fingerprint.bytes(entry.fingerprint.as_bytes());
                        let scene = if params.scene {
                            part_geometry(&robot.model, entry).map(Some)
                        } else {
                            Ok(None)
                        };
                        match scene {
                            Ok(Some((g, meshes_fp))) => {
                                fingerprint = fingerprint.bytes(meshes_fp.as_bytes());
                                geometry = Some(g);
                                mounted(&robot.model, entry)
                            }
                            Ok(None) => mounted(&robot.model, entry),
                            Err(e) => Err(e),
                        }
                    }
                    Some(Err(e)) => Err(e.clone()),
                    None => {
                        let e = StageError::input(format!("part '{part}' is not in the catalog of input 'parts'"));
                        Err(match &catalog_file {
                            Some(f) => e.file(f),
                            None => e,
                        })
                    }
                },
            };
            if let Err(e) = &model {
                fingerprint = fingerprint.bytes(e.message.as_bytes());
            }
            items.push(Item {
                id: part.clone(),
                fingerprint: fingerprint.finish(),
            });
            parts.push(PartCycle {
                part,
                tour,
                tour_rows,
                samples,
                sample_rows,
                model,
                geometry,
            });
        }
        Ok(Box::new(Prepared {
            items,
            parts,
            tours_origin: tours.origin.clone(),
            motions_origin: motions.origin.clone(),
            names,
            scene: params.scene,
            urdf,
        }))
    }
}

/// The robot as the part mounts it: the part's base and tool, as the planner used them.
fn mounted(robot: &RobotModel, entry: &SourcedPart) -> StageResult<RobotModel> {
    // Only the mounting matters here; obstacles (and their mesh files) are movement_costs' business.
    let bad = |e: &dyn std::fmt::Display| StageError::input(format!("{}: {e}", entry.origin)).file(&entry.origin);
    let mut mount = entry.part.clone();
    mount.obstacles.clear();
    let resolved = mount.validate(robot.name(), &|_| None).map_err(|e| bad(&e))?;
    spindle_motion::scene::mounted(robot, &resolved).map_err(|e| bad(&e))
}

/// One part's tour, its pair motions (each with its row numbers in the
/// input table), the robot that executes them and the part's scene.
struct PartCycle {
    part: String,
    tour: RecordBatch,
    tour_rows: Vec<u32>,
    samples: RecordBatch,
    sample_rows: Vec<u32>,
    model: StageResult<RobotModel>,
    geometry: Option<PartGeometry>,
}

struct Prepared {
    items: Vec<Item>,
    parts: Vec<PartCycle>,
    /// The tours and motions tables, for errors.
    tours_origin: String,
    motions_origin: String,
    names: Vec<String>,
    scene: bool,
    urdf: Option<String>,
}

/// One pair motion: sample times and joint positions.
type Motion = (Vec<f64>, Vec<Vec<f64>>);

/// Bad input at the part's row `i` of table `origin`, in column `field`.
fn bad_row(origin: &str, rows: &[u32], i: usize, field: &str, message: String) -> StageError {
    let row = u64::from(rows[i]) + 1;
    StageError::input(format!("{origin}: data row {row}: {message}"))
        .file(origin)
        .row(row)
        .field(field)
}

/// A part's motion samples by (task_a, task_b); every sample has a finite
/// time and one position per joint of the robot.
fn motions_by_pair(
    samples: &RecordBatch,
    rows: &[u32],
    origin: &str,
    joints: usize,
) -> StageResult<BTreeMap<(String, String), Motion>> {
    let a = str_col(samples, "task_a")?;
    let b = str_col(samples, "task_b")?;
    let t = f64_col(samples, "time_s")?;
    let q = samples
        .column_by_name("positions_rad")
        .and_then(|c| c.as_any().downcast_ref::<ListArray>())
        .ok_or("column 'positions_rad' missing or not a list")?;
    let mut out: BTreeMap<(String, String), Motion> = BTreeMap::new();
    for i in 0..samples.num_rows() {
        let values = q.value(i);
        let values = values
            .as_any()
            .downcast_ref::<Float64Array>()
            .ok_or("positions_rad is not a list of float64")?;
        if !(t.is_valid(i) && t.value(i).is_finite() && t.value(i) >= 0.0) {
            let shown = t.is_valid(i).then(|| t.value(i).to_string()).unwrap_or("empty".into());
            return Err(bad_row(
                origin,
                rows,
                i,
                "time_s",
                format!("column 'time_s' is {shown}, expected a finite non-negative time"),
            ));
        }
        if values.len() != joints || values.null_count() > 0 {
            return Err(bad_row(
                origin,
                rows,
                i,
                "positions_rad",
                format!(
                    "column 'positions_rad' has {} value(s) ({} empty), expected one per joint of the robot ({joints})",
                    values.len(),
                    values.null_count()
                ),
            ));
        }
        let entry = out.entry((a.value(i).to_string(), b.value(i).to_string())).or_default();
        entry.0.push(t.value(i));
        entry.1.push(values.values().to_vec());
    }
    Ok(out)
}

/// The cycle as joint states over time, written out once it is complete
/// (the scene's tool path comes first in the file, and the file stays in time order).
struct Cycle {
    /// (stamp [ns], configuration) in time order.
    states: Vec<(u64, Vec<f64>)>,
}

impl Cycle {
    fn state(&mut self, t_s: f64, q: &[f64]) {
        self.states.push(((t_s * 1e9).round() as u64, q.to_vec()));
    }

    /// Holds the last configuration until `t_s` (the end of a task's own time).
    fn hold_until(&mut self, t_s: f64) {
        if let Some(q) = self.states.last().map(|s| s.1.clone()) {
            self.state(t_s, &q);
        }
    }

    /// The MCAP file: with a scene, its static entities at time 0 first; then
    /// each joint state with its tool pose (and the link transforms) at the same stamp.
    fn mcap(&self, model: &RobotModel, names: &[String], scene: Option<Scene>) -> StageResult<Vec<u8>> {
        let mut tools = Vec::with_capacity(self.states.len());
        for (stamp, q) in &self.states {
            tools.push(fk_tool(model, q).map_err(|e| format!("tool pose at {} s: {e}", *stamp as f64 * 1e-9))?);
        }
        let mut mcap = McapBuffer::in_memory()?;
        let frames = scene.as_ref().map(|_| TfFrames::of(model));
        if let Some(scene) = scene {
            let path: Vec<[f64; 3]> = tools
                .iter()
                .map(|t| [t.translation.x, t.translation.y, t.translation.z])
                .collect();
            scene.write(&mut mcap, model, &path)?;
        }
        for ((stamp, q), tool) in self.states.iter().zip(&tools) {
            let (p, r) = (tool.translation.vector, tool.rotation);
            mcap.joint_state(
                "/joint_states",
                &JointState::new(*stamp, "base", names.to_vec(), q.clone(), Vec::new()),
            )?;
            mcap.pose_stamped(
                "/tool_pose",
                &PoseStamped::new(*stamp, "world", [p.x, p.y, p.z], [r.i, r.j, r.k, r.w]),
            )?;
            if let Some(frames) = &frames {
                mcap.tf("/tf", &transforms(model, frames, *stamp, q))?;
            }
        }
        Ok(mcap.finish()?)
    }
}

impl PreparedStage for Prepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> StageResult<ItemOutput> {
        let PartCycle {
            part,
            tour,
            tour_rows,
            samples,
            sample_rows,
            model,
            geometry,
        } = &self.parts[index];
        let model = model.as_ref().map_err(Clone::clone)?;
        let pairs = motions_by_pair(samples, sample_rows, &self.motions_origin, self.names.len())?;
        let position = i64_col(tour, "position")?;
        let task = str_col(tour, "task")?;
        let leg = f64_col(tour, "leg_time_s")?;
        let in_task = f64_col(tour, "task_time_s")?;
        // (position, task, leg reaching it, time in it, row in the tour's rows)
        let mut order: Vec<(i64, String, f64, f64, usize)> = Vec::with_capacity(tour.num_rows());
        for i in 0..tour.num_rows() {
            for (name, col) in [("leg_time_s", leg), ("task_time_s", in_task)] {
                if !(col.is_valid(i) && col.value(i).is_finite() && col.value(i) >= 0.0) {
                    let shown = col
                        .is_valid(i)
                        .then(|| col.value(i).to_string())
                        .unwrap_or("empty".into());
                    return Err(bad_row(
                        &self.tours_origin,
                        tour_rows,
                        i,
                        name,
                        format!("column '{name}' is {shown}, expected a finite non-negative time"),
                    ));
                }
            }
            order.push((
                position.value(i),
                task.value(i).to_string(),
                leg.value(i),
                in_task.value(i),
                i,
            ));
        }
        order.sort_by_key(|o| o.0);
        let task_time_s: f64 = order.iter().map(|o| o.3).sum();
        let cycle_time_s: f64 = order.iter().map(|o| o.2).sum::<f64>() + task_time_s;
        // Position 0 carries the closing leg of a closed tour (zero for an open path).
        let closed = order.first().is_some_and(|o| o.2 > 0.0) && order.len() > 1;
        let mut legs: Vec<(&str, &str)> = order.windows(2).map(|w| (w[0].1.as_str(), w[1].1.as_str())).collect();
        if closed {
            legs.push((order[order.len() - 1].1.as_str(), order[0].1.as_str()));
        }

        let mut cycle = Cycle { states: Vec::new() };
        let (mut clock_s, mut motion_time_s, mut missing) = (0.0_f64, 0.0_f64, 0_i64);
        let mut first_missing = None;
        for (k, (from, to)) in legs.iter().enumerate() {
            let forward = pairs.get(&(from.to_string(), to.to_string()));
            let backward = pairs.get(&(to.to_string(), from.to_string()));
            let motion = forward
                .map(|(t, q)| (t, q, false))
                .or_else(|| backward.map(|(t, q)| (t, q, true)));
            let arrival = &order[(k + 1) % order.len()];
            // A closed tour's last leg returns to the first task, whose time came first.
            let arrival_task_s = if closed && k + 1 == legs.len() { 0.0 } else { arrival.3 };
            if k == 0 && order[0].3 > 0.0 {
                // Still at the first task for its time; the leg's first sample ends the hold.
                if let Some((_, positions, reversed)) = motion {
                    if let Some(q) = if reversed { positions.last() } else { positions.first() } {
                        cycle.state(0.0, q);
                    }
                }
                clock_s += order[0].3;
            }
            let Some((times, positions, reversed)) = motion else {
                missing += 1;
                first_missing.get_or_insert(arrival.4);
                clock_s += arrival.2 + arrival_task_s;
                continue;
            };
            let duration = times.last().copied().unwrap_or(0.0);
            for s in 0..times.len() {
                let (t, q) = if reversed {
                    let r = times.len() - 1 - s;
                    (duration - times[r], &positions[r])
                } else {
                    (times[s], &positions[s])
                };
                cycle.state(clock_s + t, q);
            }
            motion_time_s += duration;
            clock_s += duration.max(arrival.2);
            if arrival_task_s > 0.0 {
                clock_s += arrival_task_s;
                cycle.hold_until(clock_s);
            }
        }
        let mut files = Vec::new();
        if !cycle.states.is_empty() {
            let scene = self.scene.then(|| Scene {
                urdf: self.urdf.as_deref(),
                geometry: geometry.as_ref(),
            });
            files.push((format!("cycle/{part}.mcap"), cycle.mcap(model, &self.names, scene)?));
        }
        let columns: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from(vec![part.as_str()])),
            Arc::new(Float64Array::from(vec![cycle_time_s])),
            Arc::new(Float64Array::from(vec![motion_time_s])),
            Arc::new(Float64Array::from(vec![task_time_s])),
            Arc::new(Int64Array::from(vec![legs.len() as i64])),
            Arc::new(Int64Array::from(vec![missing])),
        ];
        // The row of the first task reached by a leg without motion: its tour row names the pair the motions lack.
        let errors = match first_missing {
            Some(i) => vec![
                StageError::input(format!("{missing} of {} legs have no recorded motion", legs.len()))
                    .file(&self.tours_origin)
                    .row(u64::from(tour_rows[i]) + 1)
                    .field("task"),
            ],
            None => Vec::new(),
        };
        Ok(ItemOutput {
            tables: vec![batch("cycles", columns)?],
            errors,
            files,
        })
    }
}
