//! `trajectories`: assembles each part's full cycle along its tour from the
//! pair motions chosen by `movement_costs` (thesis 3.6.1, 4.3), one item per
//! part. A leg from task i to task j uses the motion of the pair (i, j), or
//! that of (j, i) played backwards; the robot holds still at each task for
//! the rest of the tour's leg time (the task's own path).
//!
//! Outputs: `cycles` (part, cycle, motion and task time) and a side file
//! `cycle/<part>.mcap` with the whole cycle as ROS 2
//! `sensor_msgs/msg/JointState` on `/joint_states`.

use crate::data::{f64_col, group_rows, i64_col, input, str_col, take_rows, Fingerprint};
use crate::kinds::batch;
use crate::mcapio::{JointState, McapBuffer};
use crate::registry::{DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage, StageKind};
use crate::robots;
use arrow::array::{Array, ArrayRef, Float64Array, Int64Array, ListArray, RecordBatch, StringArray};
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
    },
    InputSpec {
        name: "motions",
        data: DataKind::Table("motion_samples"),
        optional: false,
        doc: "pair motions, from a movement_costs stage",
    },
    InputSpec {
        name: "robot",
        data: DataKind::Robot,
        optional: false,
        doc: "robot model (for joint names)",
    },
];

impl StageKind for Trajectories {
    fn name(&self) -> &'static str {
        "trajectories"
    }
    fn summary(&self) -> &'static str {
        "full-cycle joint trajectory of each part along its tour, as ROS 2 JointState MCAP and a cycle table (thesis 3.6.1, 4.3)"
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
        let names: Vec<String> = robot.model.joints().iter().map(|j| j.name.clone()).collect();
        let motion_groups: BTreeMap<String, Vec<u32>> =
            group_rows(&motions.batch, "part", "part")?.into_iter().collect();
        let mut items = Vec::new();
        let mut parts = Vec::new();
        for (part, rows) in group_rows(&tours.batch, "part", "part")? {
            let tour = take_rows(&tours.batch, &rows)?;
            let samples = take_rows(&motions.batch, motion_groups.get(&part).map_or(&[][..], Vec::as_slice))?;
            let fingerprint = Fingerprint::new()
                .bytes(robot.fingerprint.as_bytes())
                .batch(&tour)?
                .batch(&samples)?
                .finish();
            items.push(Item {
                id: part.clone(),
                fingerprint,
            });
            parts.push((part, tour, samples));
        }
        Ok(Box::new(Prepared { items, parts, names }))
    }
}

struct Prepared {
    items: Vec<Item>,
    parts: Vec<(String, RecordBatch, RecordBatch)>,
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

impl PreparedStage for Prepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> Result<ItemOutput, String> {
        let (part, tour, samples) = &self.parts[index];
        let pairs = motions_by_pair(samples)?;
        let position = i64_col(tour, "position")?;
        let task = str_col(tour, "task")?;
        let leg = f64_col(tour, "leg_time_s")?;
        let mut order: Vec<(i64, String, f64)> = (0..tour.num_rows())
            .map(|i| (position.value(i), task.value(i).to_string(), leg.value(i)))
            .collect();
        order.sort_by_key(|o| o.0);
        let cycle_time_s: f64 = order.iter().map(|o| o.2).sum();
        // Position 0 carries the closing leg of a closed tour (zero for an open path).
        let closed = order.first().is_some_and(|o| o.2 > 0.0) && order.len() > 1;
        let mut legs: Vec<(&str, &str)> = order.windows(2).map(|w| (w[0].1.as_str(), w[1].1.as_str())).collect();
        if closed {
            legs.push((order[order.len() - 1].1.as_str(), order[0].1.as_str()));
        }

        let mut mcap = McapBuffer::in_memory()?;
        let (mut clock_s, mut motion_time_s, mut missing) = (0.0_f64, 0.0_f64, 0_i64);
        let mut last_positions: Option<Vec<f64>> = None;
        for (k, (from, to)) in legs.iter().enumerate() {
            let forward = pairs.get(&(from.to_string(), to.to_string()));
            let backward = pairs.get(&(to.to_string(), from.to_string()));
            let Some((times, positions, reversed)) = forward
                .map(|(t, q)| (t, q, false))
                .or_else(|| backward.map(|(t, q)| (t, q, true)))
            else {
                missing += 1;
                continue;
            };
            let duration = times.last().copied().unwrap_or(0.0);
            let leg_time = order[(k + 1) % order.len()].2;
            for s in 0..times.len() {
                let (t, q) = if reversed {
                    let r = times.len() - 1 - s;
                    (duration - times[r], &positions[r])
                } else {
                    (times[s], &positions[s])
                };
                let stamp = ((clock_s + t) * 1e9).round() as u64;
                mcap.joint_state(
                    "/joint_states",
                    &JointState::new(stamp, "base", self.names.clone(), q.clone(), Vec::new()),
                )?;
                last_positions = Some(q.clone());
            }
            motion_time_s += duration;
            clock_s += duration.max(leg_time);
        }
        let mut files = Vec::new();
        if last_positions.is_some() {
            files.push((format!("cycle/{part}.mcap"), mcap.finish()?));
        }
        let columns: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from(vec![part.as_str()])),
            Arc::new(Float64Array::from(vec![cycle_time_s])),
            Arc::new(Float64Array::from(vec![motion_time_s])),
            Arc::new(Float64Array::from(vec![(cycle_time_s - motion_time_s).max(0.0)])),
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
