//! `joint_stiffness`: k = (2 pi f)^2 I for each joint from the mode it
//! dominates (thesis 5.2.2, Table 13), one item per recording of a `modes`
//! table. A joint whose mode was not identified is a row-level error; the
//! other joints are still computed.

use super::params::{validate, StiffnessStageParams};
use crate::data::{f64_col, group_rows, i64_col, input, take_rows, Fingerprint};
use crate::kinds::batch;
use crate::registry::{
    check_params_as, params_from, schema_of, DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage,
    StageKind,
};
use arrow::array::{ArrayRef, Float64Array, Int64Array, RecordBatch, StringArray};
use spindle_modal::lscf::SelectedPole;
use spindle_modal::stiffness::{joint_stiffness, JointSpec};
use std::sync::Arc;

/// The `joint_stiffness` kind.
pub struct JointStiffness;

static INPUTS: &[InputSpec] = &[InputSpec {
    name: "modes",
    data: DataKind::Table("modes"),
    optional: false,
    doc: "identified modes (the `modes` table of a `modal_fit` stage)",
    shard: crate::registry::Sharding::PerItem,
}];

impl StageKind for JointStiffness {
    fn name(&self) -> &'static str {
        "joint_stiffness"
    }
    fn summary(&self) -> &'static str {
        "joint stiffness k = (2 pi f)^2 I and compliance from the dominated modes (thesis 5.2.2, Table 13)"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        INPUTS
    }
    fn outputs(&self) -> &'static [&'static str] {
        &["stiffness"]
    }
    fn params_schema(&self) -> serde_json::Value {
        schema_of::<StiffnessStageParams>()
    }
    fn check_params(&self, raw: &toml::Table) -> crate::error::StageResult<serde_json::Value> {
        let canonical = check_params_as::<StiffnessStageParams>(raw)?;
        let p: StiffnessStageParams = params_from(&canonical)?;
        validate(None, None, &p.to_crate())?;
        Ok(canonical)
    }
    fn prepare(&self, ctx: &PrepareContext) -> crate::error::StageResult<Box<dyn PreparedStage>> {
        let p: StiffnessStageParams = params_from(ctx.params)?;
        let table = input(ctx.inputs, "modes")?.table("modes")?;
        Ok(Box::new(prepare_batch(&table.batch, p.to_crate())?))
    }
    fn cheap_to_replicate(&self) -> bool {
        true
    }
}

/// The `joint_stiffness` stage over a `modes` batch (also used by `spindle modal`).
pub struct StiffnessPrepared {
    items: Vec<Item>,
    groups: Vec<RecordBatch>,
    joints: Vec<JointSpec>,
}

/// Groups a `modes` batch into one item per recording.
pub fn prepare_batch(modes: &RecordBatch, joints: Vec<JointSpec>) -> Result<StiffnessPrepared, String> {
    let mut items = Vec::new();
    let mut groups = Vec::new();
    for (recording, rows) in group_rows(modes, "recording", "recording")? {
        let rows = take_rows(modes, &rows)?;
        items.push(Item {
            id: recording,
            fingerprint: Fingerprint::new().batch(&rows)?.finish(),
        });
        groups.push(rows);
    }
    Ok(StiffnessPrepared { items, groups, joints })
}

impl PreparedStage for StiffnessPrepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> crate::error::StageResult<ItemOutput> {
        let recording = &self.items[index].id;
        let b = &self.groups[index];
        let (mode, freq, zeta) = (i64_col(b, "mode")?, f64_col(b, "freq_hz")?, f64_col(b, "zeta")?);
        let (stability, stable) = (f64_col(b, "stability")?, i64_col(b, "stable_orders")?);
        let mut poles: Vec<(i64, SelectedPole)> = (0..b.num_rows())
            .map(|i| {
                let pole = SelectedPole {
                    freq_hz: freq.value(i),
                    zeta: zeta.value(i),
                    stability: stability.value(i),
                    n_stable: stable.value(i).max(0) as usize,
                };
                (mode.value(i), pole)
            })
            .collect();
        poles.sort_by_key(|(m, _)| *m);
        let numbered = poles.iter().enumerate().all(|(i, (m, _))| *m == i as i64 + 1);
        if !numbered {
            return Err(format!("recording '{recording}': modes are not numbered 1..{}", poles.len()).into());
        }
        let poles: Vec<SelectedPole> = poles.into_iter().map(|(_, p)| p).collect();
        let rows = joint_stiffness(&poles, &self.joints);
        let errors = self
            .joints
            .iter()
            .filter(|j| j.mode == 0 || j.mode > poles.len())
            .map(|j| {
                format!(
                    "recording '{recording}': joint {} needs mode {}, but {} modes were identified",
                    j.joint,
                    j.mode,
                    poles.len()
                )
                .into()
            })
            .collect();
        let n = rows.len();
        let columns: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from(vec![recording.as_str(); n])),
            Arc::new(Int64Array::from_iter_values(rows.iter().map(|r| i64::from(r.joint)))),
            Arc::new(Int64Array::from_iter_values(rows.iter().map(|r| r.mode as i64))),
            Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.freq_hz))),
            Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.zeta))),
            Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.inertia_kg_m2))),
            Arc::new(Float64Array::from_iter_values(
                rows.iter().map(|r| r.stiffness_n_m_per_rad),
            )),
            Arc::new(Float64Array::from_iter_values(
                rows.iter().map(|r| r.compliance_rad_per_n_m),
            )),
        ];
        Ok(ItemOutput {
            tables: vec![batch("stiffness", columns)?],
            errors,
            files: Vec::new(),
        })
    }
}
