//! `deburr_forces`: grinding force, spindle torque and equivalent radius of
//! every burr (thesis 2.3, eq. 1-7), one item per part.
//!
//! A burr row that fails validation (h >= R, a negative value, NaN) is
//! recorded in the error table with its row number and field; the part's
//! other burrs are still computed.

use crate::data::{f64_col, group_rows, input, str_col, take_rows, Fingerprint};
use crate::error::{StageError, StageResult};
use crate::kinds::batch;
use crate::registry::{
    check_params_as, params_from, schema_of, DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage,
    StageKind,
};
use arrow::array::{Array, ArrayRef, Float64Array, Int64Array, RecordBatch, StringArray};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use spindle_mechanics::{deburr_force, Burr, DeburrParams, TaskId};
use std::sync::Arc;

/// The `deburr_forces` kind.
pub struct DeburrForces;

/// Parameters: process values used where a burr row leaves them empty.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Specific removal energy u [W s/mm^3] for rows without one.
    pub specific_energy_ws_mm3: f64,
    /// Spindle speed w [rad/s] for rows without one.
    pub spindle_speed_rad_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        let d = DeburrParams::default();
        Self {
            specific_energy_ws_mm3: d.specific_energy_ws_mm3,
            spindle_speed_rad_s: d.spindle_speed_rad_s,
        }
    }
}

static INPUTS: &[InputSpec] = &[InputSpec {
    name: "burrs",
    data: DataKind::Table("burrs"),
    optional: false,
    doc: "burr and wheel parameters, one row per burr",
    shard: crate::registry::Sharding::PerItem,
}];

impl StageKind for DeburrForces {
    fn name(&self) -> &'static str {
        "deburr_forces"
    }
    fn summary(&self) -> &'static str {
        "deburring force F, spindle torque C and equivalent radius R_eq per burr (thesis 2.3, eq. 1-7)"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        INPUTS
    }
    fn outputs(&self) -> &'static [&'static str] {
        &["deburr_forces"]
    }
    fn params_schema(&self) -> serde_json::Value {
        schema_of::<Params>()
    }
    fn check_params(&self, raw: &toml::Table) -> StageResult<serde_json::Value> {
        check_params_as::<Params>(raw)
    }
    fn prepare(&self, ctx: &PrepareContext) -> StageResult<Box<dyn PreparedStage>> {
        let p: Params = params_from(ctx.params)?;
        let table = input(ctx.inputs, "burrs")?.table("burrs")?;
        let mut items = Vec::new();
        let mut parts = Vec::new();
        for (part, rows) in group_rows(&table.batch, "part", "task")? {
            let rows_batch = take_rows(&table.batch, &rows)?;
            let fingerprint = Fingerprint::new().batch(&rows_batch)?.finish();
            items.push(Item {
                id: part.clone(),
                fingerprint,
            });
            parts.push(Part {
                id: part,
                rows,
                batch: rows_batch,
            });
        }
        let params = DeburrParams {
            specific_energy_ws_mm3: p.specific_energy_ws_mm3,
            spindle_speed_rad_s: p.spindle_speed_rad_s,
        };
        Ok(Box::new(Prepared {
            items,
            parts,
            params,
            origin: table.origin.clone(),
        }))
    }
    fn cheap_to_replicate(&self) -> bool {
        true
    }
}

struct Part {
    id: String,
    /// Row numbers in the input table.
    rows: Vec<u32>,
    batch: RecordBatch,
}

struct Prepared {
    items: Vec<Item>,
    parts: Vec<Part>,
    params: DeburrParams,
    origin: String,
}

fn optional(col: &Float64Array, i: usize) -> Option<f64> {
    (!col.is_null(i)).then(|| col.value(i))
}

impl PreparedStage for Prepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> StageResult<ItemOutput> {
        let part = &self.parts[index];
        let b = &part.batch;
        let task = str_col(b, "task")?;
        let width = f64_col(b, "width_mm")?;
        let height = f64_col(b, "height_mm")?;
        let radius = f64_col(b, "wheel_radius_mm")?;
        let feed = f64_col(b, "feed_speed_mm_s")?;
        let energy = f64_col(b, "specific_energy_ws_mm3")?;
        let spindle = f64_col(b, "spindle_speed_rad_s")?;
        let (mut tasks, mut rows, mut force, mut torque, mut radius_eq) = (vec![], vec![], vec![], vec![], vec![]);
        let mut errors = Vec::new();
        for i in 0..b.num_rows() {
            let burr = Burr {
                task_id: TaskId(task.value(i).to_string()),
                width_mm: width.value(i),
                height_mm: height.value(i),
                wheel_radius_mm: radius.value(i),
                feed_speed_mm_s: feed.value(i),
                specific_energy_ws_mm3: optional(energy, i),
                spindle_speed_rad_s: optional(spindle, i),
            };
            let row = part.rows[i] as i64;
            match deburr_force(&burr, &self.params) {
                Ok(r) => {
                    tasks.push(r.task_id.0);
                    rows.push(row);
                    force.push(r.force_n);
                    torque.push(r.torque_n_m);
                    radius_eq.push(r.equivalent_radius_m);
                }
                Err(e) => errors.push(
                    StageError::input(format!("{}: data row {}: {e}", self.origin, row + 1))
                        .file(&self.origin)
                        .row(row as u64 + 1)
                        .field(e.kind.field()),
                ),
            }
        }
        let n = tasks.len();
        let columns: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from(vec![part.id.as_str(); n])),
            Arc::new(StringArray::from(tasks)),
            Arc::new(Int64Array::from(rows)),
            Arc::new(Float64Array::from(force)),
            Arc::new(Float64Array::from(torque)),
            Arc::new(Float64Array::from(radius_eq)),
        ];
        Ok(ItemOutput {
            tables: vec![batch("deburr_forces", columns)?],
            errors,
            files: Vec::new(),
        })
    }
}
