//! `compliance`: deflection of the arm at the tool under each task's
//! deburring force, dx = J K^-1 J^T F (eq. 47), its component normal to the
//! task surface and its Mozzi axis (eq. 36-46), thesis 5.3; one item per
//! part of the `configurations` table.
//!
//! The force of a configuration row is its own `force_n` /
//! `equivalent_radius_m`, or else the task's row of the wired
//! `deburr_forces` table (the largest F when a task has several burrs: the
//! worst case for the deflection). A row that cannot be assessed (no force,
//! wrong joint count, a singular configuration, reported with its condition
//! number) is recorded in the error table with its row; the part's other
//! rows are still computed.
//!
//! The joint stiffness is the `stiffness_n_m_per_rad` parameter (default: the
//! Viper s650's Table 13), with the joints of a wired `stiffness` table (the
//! `joint_stiffness` stage, thesis 5.2.2) taking their measured values.

use crate::data::{f64_col, group_rows, input, str_col, take_rows, Fingerprint};
use crate::error::{StageError, StageResult};
use crate::io::mechanics::{measured_stiffness, TaskForces};
use crate::kinds::batch;
use crate::registry::{
    params_from, parse_params, schema_of, DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage,
    StageKind,
};
use crate::robots::{load_input, LoadedRobot};
use arrow::array::{Array, ArrayRef, Float64Array, Int64Array, RecordBatch, StringArray};
use nalgebra::{Matrix6xX, Vector3};
use spindle_geometry::fk;
use spindle_mechanics::compliance::cartesian_compliance;
use spindle_mechanics::robot::{task_compliance, ComplianceStageParams, ComplianceTask};
use spindle_mechanics::tasks::{deburr_wrench, Spin};
use spindle_mechanics::{ComplianceParams, JointStiffness, TaskId};
use std::collections::BTreeMap;
use std::sync::Arc;

/// The `compliance` kind.
pub struct Compliance;

/// Every parameter check that does not need the robot; the first problem as one line.
fn check(p: &ComplianceStageParams) -> Result<(), String> {
    if let Some(k) = &p.stiffness_n_m_per_rad {
        if k.is_empty() {
            return Err("stiffness_n_m_per_rad: give one value per joint, or leave it out for Table 13".into());
        }
        if let Some((i, v)) = k.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v > 0.0)) {
            return Err(format!("stiffness_n_m_per_rad[{i}] must be finite and > 0 (got {v})"));
        }
    }
    if p.compliant_joints.is_empty() {
        return Err("compliant_joints: name at least one joint (1-based)".into());
    }
    for (field, v) in [
        ("characteristic_length_m", p.characteristic_length_m),
        ("max_condition", p.max_condition),
        ("min_rotation_ratio", p.min_rotation_ratio),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("{field} must be finite and > 0 (got {v})"));
        }
    }
    let k = p.stiffness();
    check_against(p, &k, k.stiffness_n_m_per_rad.len())
}

/// Checks the stiffness and compliant joints against a `joints`-joint arm.
fn check_against(p: &ComplianceStageParams, k: &JointStiffness, joints: usize) -> Result<(), String> {
    let hint = if p.stiffness_n_m_per_rad.is_none() {
        " (the default is the Viper s650's Table 13)"
    } else {
        ""
    };
    cartesian_compliance(&Matrix6xX::zeros(joints), k, &p.compliance())
        .map(|_| ())
        .map_err(|e| format!("{e}{hint}"))
}

static INPUTS: &[InputSpec] = &[
    InputSpec {
        name: "robot",
        data: DataKind::Robot,
        optional: false,
        doc: "a TOML or URDF model file, or a shipped model { model = \"viper_s650\" }",
        shard: crate::registry::Sharding::Whole,
    },
    InputSpec {
        name: "configurations",
        data: DataKind::Table("configurations"),
        optional: false,
        doc: "joint configuration of each task (and optionally its force and surface normal)",
        shard: crate::registry::Sharding::PerItem,
    },
    InputSpec {
        name: "stiffness",
        data: DataKind::Table("stiffness"),
        optional: true,
        doc: "measured joint stiffness (the joint_stiffness stage); overrides stiffness_n_m_per_rad for the joints it has",
        shard: crate::registry::Sharding::Whole,
    },
    InputSpec {
        name: "forces",
        data: DataKind::Table("deburr_forces"),
        optional: true,
        doc: "deburring force F and R_eq per (part, task), for configuration rows without their own",
        shard: crate::registry::Sharding::PerItem,
    },
];

impl StageKind for Compliance {
    fn name(&self) -> &'static str {
        "compliance"
    }
    fn summary(&self) -> &'static str {
        "deflection at the tool under each task's deburring force and its Mozzi axis (thesis 5.3, eq. 36-47)"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        INPUTS
    }
    fn outputs(&self) -> &'static [&'static str] {
        &["compliance"]
    }
    fn params_schema(&self) -> serde_json::Value {
        schema_of::<ComplianceStageParams>()
    }
    fn check_params(&self, raw: &toml::Table) -> StageResult<serde_json::Value> {
        let p: ComplianceStageParams = parse_params(raw)?;
        check(&p)?;
        serde_json::to_value(&p).map_err(|e| StageError::internal(e.to_string()))
    }
    fn prepare(&self, ctx: &PrepareContext) -> StageResult<Box<dyn PreparedStage>> {
        let p: ComplianceStageParams = params_from(ctx.params)?;
        let LoadedRobot {
            model,
            fingerprint: robot_hash,
        } = load_input(input(ctx.inputs, "robot")?, "robot")?;
        let mut stiffness = p.stiffness();
        if let Some(t) = ctx.inputs.get("stiffness") {
            measured_stiffness(t.table("stiffness")?, model.dof(), &mut stiffness)?;
        }
        check_against(&p, &stiffness, model.dof()).map_err(|e| format!("robot {}: {e}", model.name()))?;
        let table = input(ctx.inputs, "configurations")?.table("configurations")?;
        let forces = match ctx.inputs.get("forces") {
            Some(f) => Some(TaskForces::new(f.table("forces")?)?),
            None => None,
        };
        let mut items = Vec::new();
        let mut parts = Vec::new();
        for (part, rows) in group_rows(&table.batch, "part", "task")? {
            let rows_batch = take_rows(&table.batch, &rows)?;
            let k_bytes: Vec<u8> = stiffness
                .stiffness_n_m_per_rad
                .iter()
                .flat_map(|k| k.to_le_bytes())
                .collect();
            let mut fp = Fingerprint::new()
                .bytes(robot_hash.as_bytes())
                .bytes(&k_bytes)
                .batch(&rows_batch)?;
            let part_forces = match &forces {
                Some(f) => {
                    let (batch, by_task) = f.of_part(&part)?;
                    fp = fp.batch(&batch)?;
                    by_task
                }
                None => BTreeMap::new(),
            };
            items.push(Item {
                id: part.clone(),
                fingerprint: fp.finish(),
            });
            parts.push(Part {
                id: part,
                rows,
                batch: rows_batch,
                forces: part_forces,
            });
        }
        Ok(Box::new(Prepared {
            items,
            parts,
            model,
            stiffness,
            params: p.compliance(),
            origin: table.origin.clone(),
        }))
    }
}

struct Part {
    id: String,
    /// Row numbers in the input table.
    rows: Vec<u32>,
    batch: RecordBatch,
    /// Largest (F, R_eq) per task from `deburr_forces`.
    forces: BTreeMap<String, (f64, f64)>,
}

struct Prepared {
    items: Vec<Item>,
    parts: Vec<Part>,
    model: spindle_geometry::RobotModel,
    stiffness: JointStiffness,
    params: ComplianceParams,
    origin: String,
}

/// The configuration table's columns of one part.
struct Columns<'a> {
    task: &'a StringArray,
    theta: &'a Float64Array,
    q: Vec<(&'static str, &'a Float64Array)>,
    force: &'a Float64Array,
    radius: &'a Float64Array,
    contact: [&'a Float64Array; 2],
    spin: &'a StringArray,
    normal: [&'a Float64Array; 3],
}

impl<'a> Columns<'a> {
    fn of(b: &'a RecordBatch) -> Result<Self, String> {
        let mut q = Vec::new();
        for name in ["q1_rad", "q2_rad", "q3_rad", "q4_rad", "q5_rad", "q6_rad", "q7_rad"] {
            q.push((name, f64_col(b, name)?));
        }
        Ok(Self {
            task: str_col(b, "task")?,
            theta: f64_col(b, "theta_rad")?,
            q,
            force: f64_col(b, "force_n")?,
            radius: f64_col(b, "equivalent_radius_m")?,
            contact: [f64_col(b, "contact_dir_x")?, f64_col(b, "contact_dir_y")?],
            spin: str_col(b, "spin")?,
            normal: [
                f64_col(b, "normal_x")?,
                f64_col(b, "normal_y")?,
                f64_col(b, "normal_z")?,
            ],
        })
    }
}

fn value(col: &Float64Array, i: usize) -> Option<f64> {
    (!col.is_null(i)).then(|| col.value(i))
}

/// A finite value of a column, or an error naming it.
fn finite_or(col: &Float64Array, i: usize, name: &str, default: f64) -> Result<f64, String> {
    match value(col, i) {
        None => Ok(default),
        Some(v) if v.is_finite() => Ok(v),
        Some(v) => Err(format!("column '{name}' is {v}, expected a finite number")),
    }
}

impl Prepared {
    /// The stage-crate task of configuration row `i` of `part`.
    fn task(&self, part: &Part, c: &Columns, i: usize) -> Result<ComplianceTask, String> {
        let task = c.task.value(i);
        let mut joints = Vec::with_capacity(7);
        for (name, col) in &c.q {
            match value(col, i) {
                Some(v) if v.is_finite() => joints.push(v),
                Some(v) => return Err(format!("column '{name}' is {v}, expected a finite number")),
                None => {}
            }
        }
        if joints.len() != self.model.dof() {
            return Err(format!(
                "{} joint values for robot {} with {} joints (q7_rad only for 7-axis robots)",
                joints.len(),
                self.model.name(),
                self.model.dof()
            ));
        }
        let (force_n, equivalent_radius_m) = match (value(c.force, i), value(c.radius, i)) {
            (Some(f), Some(r)) => (f, r),
            (None, None) => *part.forces.get(task).ok_or_else(|| {
                format!(
                    "no force: give force_n and equivalent_radius_m, or wire a deburr_forces table with a row for part '{}' task '{task}'",
                    part.id
                )
            })?,
            _ => return Err("give both force_n and equivalent_radius_m, or neither".into()),
        };
        let spin = match (!c.spin.is_null(i)).then(|| c.spin.value(i)) {
            None | Some("positive_z") => Spin::PositiveZ,
            Some("negative_z") => Spin::NegativeZ,
            Some(other) => return Err(format!("column 'spin' is '{other}', expected positive_z or negative_z")),
        };
        let normal = match c.normal.map(|col| value(col, i)) {
            [None, None, None] => [0.0, 0.0, -1.0],
            [Some(x), Some(y), Some(z)] => [x, y, z],
            _ => return Err("give all of normal_x, normal_y, normal_z, or none".into()),
        };
        Ok(ComplianceTask {
            task_id: TaskId(task.to_string()),
            theta_rad: finite_or(c.theta, i, "theta_rad", 0.0)?,
            joints_rad: joints,
            force_n,
            equivalent_radius_m,
            contact_dir_tool: [
                finite_or(c.contact[0], i, "contact_dir_x", 1.0)?,
                finite_or(c.contact[1], i, "contact_dir_y", 0.0)?,
                0.0,
            ],
            spin,
            surface_normal_tool: normal,
        })
    }
}

/// Output columns, filled row by row.
#[derive(Default)]
struct Rows {
    task: Vec<String>,
    row: Vec<i64>,
    f: Vec<Vec<f64>>,
    kind: Vec<String>,
    o: Vec<Vec<Option<f64>>>,
    condition: Vec<f64>,
}

/// Number of plain float columns between `row` and `axis_kind`, and of optional ones after it.
const FLOATS: usize = 15;
const OPTIONALS: usize = 8;

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl PreparedStage for Prepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> StageResult<ItemOutput> {
        let part = &self.parts[index];
        let c = Columns::of(&part.batch)?;
        let mut out = Rows {
            f: vec![Vec::new(); FLOATS],
            o: vec![Vec::new(); OPTIONALS],
            ..Default::default()
        };
        let mut errors = Vec::new();
        for i in 0..part.batch.num_rows() {
            let row = part.rows[i] as i64;
            let at = format!(
                "{}: data row {} (part '{}', task '{}')",
                self.origin,
                row + 1,
                part.id,
                c.task.value(i)
            );
            let result = self.task(part, &c, i).and_then(|t| {
                let r = task_compliance(&self.model, &t, &self.stiffness, &self.params).map_err(|e| e.to_string())?;
                let tool = fk::fk_tool(&self.model, &t.joints_rad).map_err(|e| e.to_string())?;
                let w = deburr_wrench(
                    &tool,
                    t.force_n,
                    t.equivalent_radius_m,
                    &Vector3::from(t.contact_dir_tool),
                    t.spin,
                )
                .map_err(|e| e.to_string())?;
                Ok((t, r, w))
            });
            let (t, r, w) = match result {
                Ok(x) => x,
                Err(e) => {
                    errors.push(
                        StageError::input(format!("{at}: {e}"))
                            .file(&self.origin)
                            .row(row as u64 + 1),
                    );
                    continue;
                }
            };
            out.task.push(t.task_id.0);
            out.row.push(row);
            let floats = [
                r.theta_rad,
                t.force_n,
                t.equivalent_radius_m,
                w.force_n.x,
                w.force_n.y,
                w.force_n.z,
                w.point_m.x,
                w.point_m.y,
                w.point_m.z,
                r.dx_m,
                r.dy_m,
                r.dz_m,
                r.deflection_m,
                r.normal_deflection_m,
                r.rotation_rad,
            ];
            for (col, v) in out.f.iter_mut().zip(floats) {
                col.push(v);
            }
            out.kind.push(r.axis_kind);
            let optionals = [
                r.axis_dir_x,
                r.axis_dir_y,
                r.axis_dir_z,
                r.axis_point_x_m,
                r.axis_point_y_m,
                r.axis_point_z_m,
                r.axis_translation_m,
                r.pitch_m_per_rad,
            ];
            for (col, v) in out.o.iter_mut().zip(optionals) {
                col.push(finite(v));
            }
            out.condition.push(r.jacobian_condition);
        }
        let n = out.task.len();
        let mut columns: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from(vec![part.id.as_str(); n])),
            Arc::new(StringArray::from(out.task)),
            Arc::new(Int64Array::from(out.row)),
        ];
        columns.extend(out.f.into_iter().map(|v| Arc::new(Float64Array::from(v)) as ArrayRef));
        columns.push(Arc::new(StringArray::from(out.kind)));
        columns.extend(out.o.into_iter().map(|v| Arc::new(Float64Array::from(v)) as ArrayRef));
        columns.push(Arc::new(Float64Array::from(out.condition)));
        Ok(ItemOutput {
            tables: vec![batch("compliance", columns)?],
            errors,
            files: Vec::new(),
        })
    }
}
