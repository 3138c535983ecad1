//! Tables of the movement-cost stage: costs, via points, task reports.

use crate::TableDef;

/// The motion tables.
pub static TABLES: &[TableDef] = &[];
