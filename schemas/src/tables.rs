//! The table definitions, grouped by the stage family that owns them.

use crate::ColType::{Float64, Int64, Utf8};
use crate::{col, opt, Role, TableDef};

/// Every table spindle knows, inputs and outputs.
pub static TABLES: &[TableDef] = &[
    TableDef {
        name: "errors",
        version: 1,
        role: Role::Output,
        doc: "one row per failed item (part, recording or input row) of a run",
        columns: &[
            col("stage", Utf8, "id of the stage that failed"),
            col("part", Utf8, "id of the part (or recording) that failed"),
            col("message", Utf8, "why it failed, one line"),
        ],
    },
    TableDef {
        name: "burrs",
        version: 1,
        role: Role::Input,
        doc: "one row per burr to remove (thesis 2.3); rows are grouped into parts by `part`",
        columns: &[
            opt("part", Utf8, "part id; rows without one form a part named after their task"),
            col("task", Utf8, "task id the burr belongs to"),
            col("burr_width_mm", Float64, "b: burr width [mm]"),
            col("burr_height_mm", Float64, "h: burr height [mm], below the wheel radius"),
            col("wheel_radius_mm", Float64, "R: grinding wheel radius [mm]"),
            col("feed_mm_s", Float64, "v_a: feed speed along the edge [mm/s]"),
            col("specific_energy_j_mm3", Float64, "u: specific removal energy [J/mm^3 = Ws/mm^3]"),
            col("spindle_rad_s", Float64, "w: spindle speed [rad/s]"),
        ],
    },
    TableDef {
        name: "deburr_forces",
        version: 1,
        role: Role::Output,
        doc: "one row per burr: grinding force, spindle torque and equivalent radius (eq. 1-7)",
        columns: &[
            col("part", Utf8, "part id"),
            col("task", Utf8, "task id"),
            col("row", Int64, "0-based row of the burr in its input table"),
            col("force_n", Float64, "F: normal grinding force [N]"),
            col("torque_nm", Float64, "C: spindle torque [N m]"),
            col("equivalent_radius_m", Float64, "R_eq = C / F: radius at which F acts [m]"),
        ],
    },
];

