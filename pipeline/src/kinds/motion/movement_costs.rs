//! `movement_costs`: for every part of a catalog, the movement time between
//! every two of its tasks, with the redundant tool angle chosen at both ends
//! and collisions avoided (thesis ch. 3; the planners live in
//! `spindle-motion`). One item per part of the catalog: a folder of
//! per-part TOML files, or of catalog Parquet tables (`format = "parquet"`,
//! see `catalog`).
//!
//! Outputs: `costs` (one row per unordered task pair), `via_points`,
//! `task_reach` (per-task reachability), `motion_samples` (each pair's best
//! motion, for the `trajectories` stage), and per part a side file
//! `motions/<part>.mcap` with each pair's best motion as ROS 2
//! `sensor_msgs/msg/JointState` on topic `/<task_a>__<task_b>/joint_states`
//! (set `motions = false` to skip it).

use super::catalog;
use crate::data::{input, Fingerprint};
use crate::kinds::batch;
use crate::mcapio::{self, JointState};
use crate::registry::{parse_params, DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage, StageKind};
use crate::robots::{self, LoadedRobot};
use arrow::array::{ArrayRef, BooleanArray, Float64Array, Float64Builder, Int64Array, ListBuilder, StringArray};
use nalgebra::Point3;
use spindle_motion::catalog::Part;
use spindle_motion::costs::{movement_costs_with_meshes, PartCosts};
use spindle_motion::params::MotionParams;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The `movement_costs` kind.
pub struct MovementCosts;

static INPUTS: &[InputSpec] = &[
    InputSpec {
        name: "parts",
        data: DataKind::Catalog,
        optional: false,
        doc: "a folder of per-part TOML files, or of catalog Parquet tables (format = \"parquet\")",
    },
    InputSpec {
        name: "robot",
        data: DataKind::Robot,
        optional: false,
        doc: "robot model (shipped name, TOML model or URDF)",
    },
];

/// Keys of the stage entry that belong to the adapter, not to the planner.
const MOTIONS_KEY: &str = "motions";

impl StageKind for MovementCosts {
    fn name(&self) -> &'static str {
        "movement_costs"
    }
    fn summary(&self) -> &'static str {
        "pairwise collision-free movement times between the tasks of each part, redundant tool angle chosen at both ends (thesis ch. 3)"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        INPUTS
    }
    fn outputs(&self) -> &'static [&'static str] {
        &["costs", "via_points", "task_reach", "motion_samples"]
    }
    fn params_schema(&self) -> serde_json::Value {
        serde_json::json!({
            "type": "object",
            "description": "spindle_motion::params::MotionParams (method = direct | graph | adaptive | prm; law; redundancy = { steps_deg, window_multipliers, refine }; tool; graph; adaptive; prm; check_step_deg; safety_margin_mm; self_collision; trajectory_period_s) plus `motions` (bool, default true: write motions/<part>.mcap)",
            "properties": {
                "method": {"enum": ["direct", "graph", "adaptive", "prm"], "default": "graph", "description": "planner"},
                "law": {"enum": ["cubic", "trapezoidal"], "default": "cubic", "description": "motion law timing each joint move"},
                "motions": {"type": "boolean", "default": true, "description": "write each pair's best motion as MCAP JointState"},
            },
        })
    }
    fn check_params(&self, raw: &toml::Table) -> Result<serde_json::Value, String> {
        let mut planner = raw.clone();
        if let Some(v) = planner.remove(MOTIONS_KEY) {
            if !v.is_bool() {
                return Err(format!("'{MOTIONS_KEY}' must be true or false"));
            }
        }
        parse_params::<MotionParams>(&planner)?;
        serde_json::to_value(raw).map_err(|e| e.to_string())
    }
    fn prepare(&self, ctx: &PrepareContext) -> Result<Box<dyn PreparedStage>, String> {
        let mut raw: toml::Table = serde_json::from_value(ctx.params.clone()).map_err(|e| e.to_string())?;
        let write_motions = raw.remove(MOTIONS_KEY).and_then(|v| v.as_bool()).unwrap_or(true);
        let params: MotionParams = parse_params(&raw)?;
        let robot = robots::load_input(input(ctx.inputs, "robot")?, "robot")?;
        let entries = catalog::load(input(ctx.inputs, "parts")?, "parts")?;
        let mut items = Vec::with_capacity(entries.len());
        let mut parts = Vec::with_capacity(entries.len());
        for entry in entries {
            let loaded = entry
                .part
                .and_then(|p| catalog::load_meshes(&p).map(|(meshes, fp)| (p.part, meshes, fp)));
            let fingerprint = match &loaded {
                Ok((_, _, fp)) => Fingerprint::new()
                    .bytes(robot.fingerprint.as_bytes())
                    .bytes(fp.as_bytes())
                    .finish(),
                Err(e) => Fingerprint::new().bytes(e.as_bytes()).finish(),
            };
            items.push(Item {
                id: entry.id,
                fingerprint,
            });
            parts.push(loaded);
        }
        Ok(Box::new(Prepared {
            items,
            parts,
            robot,
            params,
            write_motions,
            seed: ctx.seed,
        }))
    }
}

type LoadedPart = Result<(Part, BTreeMap<String, Vec<Point3<f64>>>, blake3::Hash), String>;

struct Prepared {
    items: Vec<Item>,
    parts: Vec<LoadedPart>,
    robot: LoadedRobot,
    params: MotionParams,
    write_motions: bool,
    seed: u64,
}

impl PreparedStage for Prepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> Result<ItemOutput, String> {
        let (part, meshes, _) = self.parts[index].as_ref().map_err(Clone::clone)?;
        let lookup = |path: &str| meshes.get(path).cloned();
        let costs = movement_costs_with_meshes(part, &lookup, &self.robot.model, &self.params, self.seed)
            .map_err(|e| e.to_string().replace('\n', "; "))?;
        let mut files = Vec::new();
        if self.write_motions && !costs.motions.is_empty() {
            files.push((
                format!("motions/{}.mcap", part.id.0),
                motions_mcap(&costs, &self.robot)?,
            ));
        }
        // Unreachable tasks are results (task_reach, infeasible pairs), not failures.
        Ok(ItemOutput {
            tables: tables(&costs)?,
            errors: Vec::new(),
            files,
        })
    }
}

fn motions_mcap(costs: &PartCosts, robot: &LoadedRobot) -> Result<Vec<u8>, String> {
    let names: Vec<String> = robot.model.joints().iter().map(|j| j.name.clone()).collect();
    let mut file = mcapio::McapBuffer::in_memory()?;
    for m in &costs.motions {
        let topic = format!("/{}__{}/joint_states", m.task_a, m.task_b);
        for (k, (t, q)) in m.time_s.iter().zip(&m.positions_rad).enumerate() {
            let velocity = match (k.checked_sub(1), m.time_s.get(k + 1)) {
                (Some(p), Some(tn)) => q
                    .iter()
                    .zip(&m.positions_rad[p])
                    .zip(&m.positions_rad[k + 1])
                    .map(|((_, a), b)| (b - a) / (tn - m.time_s[p]))
                    .collect(),
                _ => vec![0.0; q.len()],
            };
            let state = JointState::new((t * 1e9).round() as u64, "base", names.clone(), q.clone(), velocity);
            file.joint_state(&topic, &state)?;
        }
    }
    file.finish()
}

fn tables(c: &PartCosts) -> Result<Vec<arrow::array::RecordBatch>, String> {
    let part = |n: usize| -> ArrayRef { Arc::new(StringArray::from(vec![c.part_id.as_str(); n])) };
    let r = &c.rows;
    let costs = batch(
        "costs",
        vec![
            part(r.len()),
            Arc::new(StringArray::from_iter_values(r.iter().map(|x| x.task_a.as_str()))),
            Arc::new(StringArray::from_iter_values(r.iter().map(|x| x.task_b.as_str()))),
            Arc::new(Float64Array::from_iter(
                r.iter().map(|x| x.time_s.is_finite().then_some(x.time_s)),
            )),
            Arc::new(Float64Array::from_iter_values(r.iter().map(|x| x.theta_a_rad))),
            Arc::new(Float64Array::from_iter_values(r.iter().map(|x| x.theta_b_rad))),
            Arc::new(StringArray::from_iter_values(r.iter().map(|x| x.branch_a.as_str()))),
            Arc::new(StringArray::from_iter_values(r.iter().map(|x| x.branch_b.as_str()))),
            Arc::new(StringArray::from_iter_values(r.iter().map(|x| x.method.as_str()))),
            Arc::new(Int64Array::from_iter_values(r.iter().map(|x| i64::from(x.via_count)))),
            Arc::new(BooleanArray::from_iter(r.iter().map(|x| Some(x.feasible)))),
            Arc::new(StringArray::from_iter(r.iter().map(|x| x.reason.as_deref()))),
            Arc::new(Float64Array::from_iter(
                r.iter().map(|x| x.coarse_time_s.is_finite().then_some(x.coarse_time_s)),
            )),
            Arc::new(Float64Array::from_iter_values(r.iter().map(|x| x.coarse_theta_a_rad))),
            Arc::new(Float64Array::from_iter_values(r.iter().map(|x| x.coarse_theta_b_rad))),
        ],
    )?;
    let v = &c.via_points;
    let mut joints = ListBuilder::new(Float64Builder::new()).with_field(arrow::datatypes::Field::new(
        "item",
        arrow::datatypes::DataType::Float64,
        false,
    ));
    for x in v {
        joints.values().append_slice(&x.joints_rad);
        joints.append(true);
    }
    let via = batch(
        "via_points",
        vec![
            part(v.len()),
            Arc::new(StringArray::from_iter_values(v.iter().map(|x| x.task_a.as_str()))),
            Arc::new(StringArray::from_iter_values(v.iter().map(|x| x.task_b.as_str()))),
            Arc::new(Int64Array::from_iter_values(v.iter().map(|x| i64::from(x.index)))),
            Arc::new(joints.finish()),
            Arc::new(Float64Array::from_iter_values(v.iter().map(|x| x.wrist_m[0]))),
            Arc::new(Float64Array::from_iter_values(v.iter().map(|x| x.wrist_m[1]))),
            Arc::new(Float64Array::from_iter_values(v.iter().map(|x| x.wrist_m[2]))),
        ],
    )?;
    let t = &c.tasks;
    let reach = batch(
        "task_reach",
        vec![
            part(t.len()),
            Arc::new(StringArray::from_iter_values(t.iter().map(|x| x.task.as_str()))),
            Arc::new(BooleanArray::from_iter(t.iter().map(|x| Some(x.reachable)))),
            Arc::new(Int64Array::from_iter_values(
                t.iter().map(|x| i64::from(x.feasible_thetas)),
            )),
            Arc::new(Int64Array::from_iter_values(
                t.iter().map(|x| i64::from(x.thetas_tried)),
            )),
            Arc::new(StringArray::from_iter(t.iter().map(|x| x.reason.as_deref()))),
            Arc::new(Float64Array::from_iter_values(t.iter().map(|x| x.task_duration_s))),
        ],
    )?;
    let m = &c.motions;
    let (mut a, mut b, mut index, mut time) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut positions = ListBuilder::new(Float64Builder::new()).with_field(arrow::datatypes::Field::new(
        "item",
        arrow::datatypes::DataType::Float64,
        false,
    ));
    for motion in m {
        for (k, (t, q)) in motion.time_s.iter().zip(&motion.positions_rad).enumerate() {
            a.push(motion.task_a.as_str());
            b.push(motion.task_b.as_str());
            index.push(k as i64);
            time.push(*t);
            positions.values().append_slice(q);
            positions.append(true);
        }
    }
    let samples = batch(
        "motion_samples",
        vec![
            part(a.len()),
            Arc::new(StringArray::from(a)),
            Arc::new(StringArray::from(b)),
            Arc::new(Int64Array::from(index)),
            Arc::new(Float64Array::from(time)),
            Arc::new(positions.finish()),
        ],
    )?;
    Ok(vec![costs, via, reach, samples])
}
