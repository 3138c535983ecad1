//! Stage kinds: one module per kind, grouped by stage family, adapting the
//! typed stage-crate APIs to tables. Each module turns its inputs into items,
//! calls the stage crate and turns results into batches of the tables
//! defined in `schemas/`.

mod mechanics;
pub(crate) mod modal;
mod motion;
mod sequence;

use crate::registry::StageKind;
use arrow::array::{ArrayRef, RecordBatch};
use std::sync::Arc;

/// Every registered stage kind, in listing order.
pub fn all() -> Vec<&'static dyn StageKind> {
    motion::KINDS
        .iter()
        .chain(sequence::KINDS)
        .chain(modal::KINDS)
        .chain(mechanics::KINDS)
        .copied()
        .collect()
}

/// Builds a batch of the named table from its columns, in definition order.
pub fn batch(table: &str, columns: Vec<ArrayRef>) -> Result<RecordBatch, String> {
    let def = spindle_schemas::table(table).ok_or_else(|| format!("internal: unknown table '{table}'"))?;
    RecordBatch::try_new(Arc::new(def.arrow_schema()), columns).map_err(|e| format!("table {table}: {e}"))
}
