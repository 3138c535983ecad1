//! Mechanics stages of spindle: deburring forces (thesis 2.3), arm compliance
//! and the Mozzi axis (5.3), under-actuated vs fully actuated planar arms
//! (5.4, App. A.2). Pure computation: typed inputs in, row structs out.
//!
//! # Public API for the pipeline
//!
//! - `deburr_forces`: [`deburr::deburr_force`]`(&Burr, &DeburrParams) ->
//!   Result<DeburrForceRow, BurrError>`, one call per input row.

pub mod compliance;
pub mod deburr;
pub mod flatness;
pub mod inertial;
pub mod modes;
pub mod planar;
pub mod plots;
pub mod response;
pub mod robot;
pub mod tasks;
pub mod underactuated;

use serde::{Deserialize, Serialize};

pub use compliance::{
    deflection, mozzi_axis, ComplianceError, ComplianceParams, Deflection, JointStiffness,
    ScrewAxis, Wrench,
};
pub use deburr::{deburr_force, Burr, BurrError, BurrFieldError, DeburrForceRow, DeburrParams};

/// Identifier of a task (a grinding/deburring spot of a part).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct TaskId(pub String);

impl std::fmt::Display for TaskId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Which of the two planar arms of thesis 5.4 a row describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmSystem {
    /// 3-DOF arm, joint 3 passive with a spring.
    Underactuated,
    /// 2-DOF arm, joint 3 locked.
    FullyActuated,
}

impl ArmSystem {
    /// Name used in tables.
    pub fn as_str(self) -> &'static str {
        match self {
            ArmSystem::Underactuated => "underactuated",
            ArmSystem::FullyActuated => "fully_actuated",
        }
    }
}
