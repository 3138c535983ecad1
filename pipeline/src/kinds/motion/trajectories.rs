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

use super::catalog::{self, SourcedPart};
use crate::data::{f64_col, group_rows, i64_col, input, str_col, take_rows, Fingerprint};
use crate::kinds::batch;
use crate::mcapio::{JointState, McapBuffer, PoseStamped};
use crate::registry::{DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage, StageKind};
use crate::robots;
use arrow::array::{Array, ArrayRef, Float64Array, Int64Array, ListArray, RecordBatch, StringArray};
use spindle_geometry::fk::fk_tool;
use spindle_geometry::RobotModel;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The `trajectories` kind.
pub struct Trajectories;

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
        doc: "part catalog (TOML files or catalog tables): each part's tool and base for the tool pose (default: the robot model's)",
        shard: crate::registry::Sharding::PerItem,
    },
];

impl StageKind for Trajectories {
    fn name(&self) -> &'static str {
        "trajectories"
    }
    fn summary(&self) -> &'static str {
        "full-cycle joint trajectory and tool pose of each part along its tour, as ROS 2 JointState and PoseStamped MCAP and a cycle table (thesis 3.6.1, 4.3)"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        INPUTS
    }
    fn outputs(&self) -> &'static [&'static str] {
        &["cycles"]
    }
    fn params_schema(&self) -> serde_json::Value {
        serde_json::json!({"type": "object", "properties": {}, "additionalProperties": false})
    }
    fn check_params(&self, raw: &toml::Table) -> Result<serde_json::Value, String> {
        match raw.keys().next() {
            Some(k) => Err(format!("unknown field `{k}`, kind 'trajectories' takes no parameters")),
            None => Ok(serde_json::json!({})),
        }
    }
    fn prepare(&self, ctx: &PrepareContext) -> Result<Box<dyn PreparedStage>, String> {
        let tours = input(ctx.inputs, "tours")?.table("tours")?;
        let motions = input(ctx.inputs, "motions")?.table("motions")?;
        let robot = robots::load_input(input(ctx.inputs, "robot")?, "robot")?;
        let catalog: Option<BTreeMap<String, Result<SourcedPart, String>>> = ctx
            .inputs
            .get("parts")
            .map(|d| catalog::load(d, "parts"))
            .transpose()?
            .map(|entries| entries.into_iter().map(|e| (e.id, e.part)).collect());
        let names: Vec<String> = robot.model.joints().iter().map(|j| j.name.clone()).collect();
        let motion_groups: BTreeMap<String, Vec<u32>> =
            group_rows(&motions.batch, "part", "part")?.into_iter().collect();
        let mut items = Vec::new();
        let mut parts = Vec::new();
        for (part, rows) in group_rows(&tours.batch, "part", "part")? {
            let tour = take_rows(&tours.batch, &rows)?;
            let samples = take_rows(&motions.batch, motion_groups.get(&part).map_or(&[][..], Vec::as_slice))?;
            let mut fingerprint = Fingerprint::new()
                .bytes(robot.fingerprint.as_bytes())
                .batch(&tour)?
                .batch(&samples)?;
            let model = match &catalog {
                None => Ok(robot.model.clone()),
                Some(catalog) => match catalog.get(&part) {
                    Some(Ok(entry)) => {
                        fingerprint = fingerprint.bytes(entry.fingerprint.as_bytes());
                        mounted(&robot.model, entry)
                    }
                    Some(Err(e)) => Err(e.clone()),
                    None => Err(format!("part '{part}' is not in the catalog of input 'parts'")),
                },
            };
            if let Err(e) = &model {
                fingerprint = fingerprint.bytes(e.as_bytes());
            }
            items.push(Item {
                id: part.clone(),
                fingerprint: fingerprint.finish(),
            });
            parts.push(PartCycle {
                part,
                tour,
                samples,
                model,
            });
        }
        Ok(Box::new(Prepared { items, parts, names }))
    }
}

/// The robot as the part mounts it: the part's base and tool, as the planner used them.
fn mounted(robot: &RobotModel, entry: &SourcedPart) -> Result<RobotModel, String> {
    // Only the mounting matters here; obstacles (and their mesh files) are movement_costs' business.
    let mut mount = entry.part.clone();
    mount.obstacles.clear();
    let resolved = mount
        .validate(robot.name(), &|_| None)
        .map_err(|e| format!("{}: {e}", entry.origin))?;
    spindle_motion::scene::mounted(robot, &resolved).map_err(|e| format!("{}: {e}", entry.origin))
}

/// One part's tour, its pair motions and the robot that executes them.
struct PartCycle {
    part: String,
    tour: RecordBatch,
    samples: RecordBatch,
    model: Result<RobotModel, String>,
}

struct Prepared {
    items: Vec<Item>,
    parts: Vec<PartCycle>,
    names: Vec<String>,
}

/// One pair motion: sample times and joint positions.
type Motion = (Vec<f64>, Vec<Vec<f64>>);

fn motions_by_pair(samples: &RecordBatch) -> Result<BTreeMap<(String, String), Motion>, String> {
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
        let entry = out.entry((a.value(i).to_string(), b.value(i).to_string())).or_default();
        entry.0.push(t.value(i));
        entry.1.push(values.values().to_vec());
    }
    Ok(out)
}

/// The cycle's MCAP: each joint state with its tool pose at the same stamp.
struct CycleMcap<'a> {
    mcap: McapBuffer,
    model: &'a RobotModel,
    names: &'a [String],
    /// The last configuration written.
    last: Option<Vec<f64>>,
}

impl CycleMcap<'_> {
    fn state(&mut self, t_s: f64, q: &[f64]) -> Result<(), String> {
        let stamp = (t_s * 1e9).round() as u64;
        let tool = fk_tool(self.model, q).map_err(|e| format!("tool pose at {t_s} s: {e}"))?;
        let (p, r) = (tool.translation.vector, tool.rotation);
        self.mcap.joint_state(
            "/joint_states",
            &JointState::new(stamp, "base", self.names.to_vec(), q.to_vec(), Vec::new()),
        )?;
        self.mcap.pose_stamped(
            "/tool_pose",
            &PoseStamped::new(stamp, "world", [p.x, p.y, p.z], [r.i, r.j, r.k, r.w]),
        )?;
        self.last = Some(q.to_vec());
        Ok(())
    }

    /// Holds the last configuration until `t_s` (the end of a task's own time).
    fn hold_until(&mut self, t_s: f64) -> Result<(), String> {
        match self.last.clone() {
            Some(q) => self.state(t_s, &q),
            None => Ok(()),
        }
    }
}

impl PreparedStage for Prepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> Result<ItemOutput, String> {
        let PartCycle {
            part,
            tour,
            samples,
            model,
        } = &self.parts[index];
        let model = model.as_ref().map_err(Clone::clone)?;
        let pairs = motions_by_pair(samples)?;
        let position = i64_col(tour, "position")?;
        let task = str_col(tour, "task")?;
        let leg = f64_col(tour, "leg_time_s")?;
        let in_task = f64_col(tour, "task_time_s")?;
        // (position, task, leg reaching it, time in it)
        let mut order: Vec<(i64, String, f64, f64)> = (0..tour.num_rows())
            .map(|i| {
                (
                    position.value(i),
                    task.value(i).to_string(),
                    leg.value(i),
                    in_task.value(i),
                )
            })
            .collect();
        order.sort_by_key(|o| o.0);
        let task_time_s: f64 = order.iter().map(|o| o.3).sum();
        let cycle_time_s: f64 = order.iter().map(|o| o.2).sum::<f64>() + task_time_s;
        // Position 0 carries the closing leg of a closed tour (zero for an open path).
        let closed = order.first().is_some_and(|o| o.2 > 0.0) && order.len() > 1;
        let mut legs: Vec<(&str, &str)> = order.windows(2).map(|w| (w[0].1.as_str(), w[1].1.as_str())).collect();
        if closed {
            legs.push((order[order.len() - 1].1.as_str(), order[0].1.as_str()));
        }

        let mut cycle = CycleMcap {
            mcap: McapBuffer::in_memory()?,
            model,
            names: &self.names,
            last: None,
        };
        let (mut clock_s, mut motion_time_s, mut missing) = (0.0_f64, 0.0_f64, 0_i64);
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
                        cycle.state(0.0, q)?;
                    }
                }
                clock_s += order[0].3;
            }
            let Some((times, positions, reversed)) = motion else {
                missing += 1;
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
                cycle.state(clock_s + t, q)?;
            }
            motion_time_s += duration;
            clock_s += duration.max(arrival.2);
            if arrival_task_s > 0.0 {
                clock_s += arrival_task_s;
                cycle.hold_until(clock_s)?;
            }
        }
        let mut files = Vec::new();
        if cycle.last.is_some() {
            files.push((format!("cycle/{part}.mcap"), cycle.mcap.finish()?));
        }
        let columns: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from(vec![part.as_str()])),
            Arc::new(Float64Array::from(vec![cycle_time_s])),
            Arc::new(Float64Array::from(vec![motion_time_s])),
            Arc::new(Float64Array::from(vec![task_time_s])),
            Arc::new(Int64Array::from(vec![legs.len() as i64])),
            Arc::new(Int64Array::from(vec![missing])),
        ];
        let errors = if missing > 0 {
            vec![format!("{missing} of {} legs have no recorded motion", legs.len())]
        } else {
            Vec::new()
        };
        Ok(ItemOutput {
            tables: vec![batch("cycles", columns)?],
            errors,
            files,
        })
    }
}
