//! Tables of the engine itself.

use crate::ColType::Utf8;
use crate::{col, Role, TableDef};

/// The engine's tables.
pub static TABLES: &[TableDef] = &[TableDef {
    name: "errors",
    version: 1,
    role: Role::Output,
    doc: "one row per failed item (part, recording or input row) of a run",
    columns: &[
        col("stage", Utf8, "id of the stage that failed"),
        col("part", Utf8, "id of the part (or recording) that failed"),
        col("message", Utf8, "why it failed, one line"),
    ],
}];
