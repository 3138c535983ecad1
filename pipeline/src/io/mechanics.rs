//! The mechanics tables other stages read: a measured joint stiffness
//! table and a `deburr_forces` table, decoded for the compliance
//! computation (the `compliance` kind and the `movement_costs` option).

use crate::data::{f64_col, i64_col, str_col, take_rows, TableInput};
use crate::error::{StageError, StageResult};
use arrow::array::RecordBatch;
use spindle_mechanics::JointStiffness;
use std::collections::BTreeMap;

/// Overrides `stiffness` with the joints of a `joint_stiffness` table: one
/// row per joint (a joint measured in several recordings is ambiguous).
pub(crate) fn measured_stiffness(table: &TableInput, dof: usize, stiffness: &mut JointStiffness) -> StageResult<()> {
    let b = &table.batch;
    let (recording, joint, k) = (
        str_col(b, "recording")?,
        i64_col(b, "joint")?,
        f64_col(b, "stiffness_n_m_per_rad")?,
    );
    if stiffness.stiffness_n_m_per_rad.len() != dof {
        return Err(StageError::params(format!(
            "stiffness_n_m_per_rad has {} entries for a {dof}-joint robot; give one per joint (joints the stiffness table leaves out keep them)",
            stiffness.stiffness_n_m_per_rad.len()
        ))
        .field("stiffness_n_m_per_rad"));
    }
    let mut seen: BTreeMap<i64, &str> = BTreeMap::new();
    for i in 0..b.num_rows() {
        let (j, rec) = (joint.value(i), recording.value(i));
        if j < 1 || j as usize > dof {
            return Err(StageError::input(format!(
                "{}: row {}: joint {j} does not exist (robot has {dof} joints, 1-based)",
                table.origin,
                i + 1
            ))
            .file(&table.origin)
            .row(i as u64 + 1)
            .field("joint"));
        }
        if let Some(first) = seen.insert(j, rec) {
            return Err(StageError::input(format!(
                "{}: joint {j} has stiffness rows from recordings '{first}' and '{rec}'; wire the stiffness of one test configuration",
                table.origin
            ))
            .file(&table.origin)
            .row(i as u64 + 1)
            .field("recording"));
        }
        let v = k.value(i);
        if !(v.is_finite() && v > 0.0) {
            return Err(StageError::input(format!(
                "{}: row {}: stiffness_n_m_per_rad is {v}, expected finite and > 0",
                table.origin,
                i + 1
            ))
            .file(&table.origin)
            .row(i as u64 + 1)
            .field("stiffness_n_m_per_rad"));
        }
        stiffness.stiffness_n_m_per_rad[j as usize - 1] = v;
    }
    Ok(())
}

/// The wired `deburr_forces` table, indexed by part (also read by the
/// `movement_costs` compliance option).
pub(crate) struct TaskForces {
    batch: RecordBatch,
    rows_of_part: BTreeMap<String, Vec<u32>>,
}

impl TaskForces {
    /// Indexes the rows of a `deburr_forces` table by part.
    pub(crate) fn new(table: &TableInput) -> Result<Self, String> {
        let parts = str_col(&table.batch, "part")?;
        let mut rows_of_part: BTreeMap<String, Vec<u32>> = BTreeMap::new();
        for i in 0..table.batch.num_rows() {
            rows_of_part
                .entry(parts.value(i).to_string())
                .or_default()
                .push(i as u32);
        }
        Ok(Self {
            batch: table.batch.clone(),
            rows_of_part,
        })
    }

    /// The part's force rows (for the fingerprint) and the largest (F, R_eq) per task.
    pub(crate) fn of_part(&self, part: &str) -> Result<(RecordBatch, BTreeMap<String, (f64, f64)>), String> {
        let rows = self.rows_of_part.get(part).map_or(&[][..], Vec::as_slice);
        let batch = take_rows(&self.batch, rows)?;
        let task = str_col(&batch, "task")?;
        let force = f64_col(&batch, "force_n")?;
        let radius = f64_col(&batch, "equivalent_radius_m")?;
        let mut by_task: BTreeMap<String, (f64, f64)> = BTreeMap::new();
        for i in 0..batch.num_rows() {
            let (f, r) = (force.value(i), radius.value(i));
            let entry = by_task.entry(task.value(i).to_string()).or_insert((f, r));
            if f > entry.0 {
                *entry = (f, r);
            }
        }
        Ok((batch, by_task))
    }
}
