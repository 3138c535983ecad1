//! Tables of the engine itself.

use crate::ColType::{Int64, Utf8};
use crate::{col, opt, Role, TableDef};

/// The engine's tables.
pub static TABLES: &[TableDef] = &[TableDef {
    name: "errors",
    // v2: kind, file, row and field of the typed error.
    version: 2,
    role: Role::Output,
    doc: "one row per failed item (part, recording or input row) of a run",
    columns: &[
        col("stage", Utf8, "id of the stage that failed"),
        col("part", Utf8, "id of the part (or recording) that failed"),
        col("message", Utf8, "why it failed, one line"),
        col(
            "kind",
            Utf8,
            "what kind of problem: input, params, io, compute, skipped, internal or other",
        ),
        opt("file", Utf8, "the input file or folder at fault, when one is"),
        opt("row", Int64, "the 1-based data row of that file, when one is"),
        opt("field", Utf8, "the column or field at fault, when one is"),
    ],
}];
