//! Mechanics stages of spindle: deburring forces (thesis 2.3), arm compliance
//! and the Mozzi axis (5.3), compliance-aware tool angles (beyond the
//! thesis), natural frequencies from link inertias (the Table 14 idea), and
//! under-actuated vs fully actuated planar arms (5.4, App. A.2). Pure
//! computation: typed inputs in, row structs out, SVG plots as strings.
//!
//! # Public API for the pipeline
//!
//! `deburr_forces` (one call per burr row; params [`DeburrParams`]):
//! - [`deburr::deburr_force`]`(&Burr, &DeburrParams) -> Result<DeburrForceRow, BurrError>`;
//!   [`Burr`] is in mm, mm/s, W s/mm^3, rad/s; the row is SI (F \[N\], C \[N m\], R_eq \[m\]).
//!
//! `compliance` (per part; params [`robot::ComplianceStageParams`]):
//! - [`robot::run_compliance`]`(&RobotModel, &\[ComplianceTask\], &ComplianceStageParams)
//!   -> Vec<Result<ComplianceRow, RobotComplianceError>>`; a [`robot::ComplianceTask`] is a
//!   configuration plus the task's `force_n` / `equivalent_radius_m` from `deburr_forces`.
//! - Lower level: [`robot::tool_deflection`], [`compliance::deflection`]`(&Matrix6xX, &ref_point,
//!   &JointStiffness, &Wrench, &ComplianceParams) -> Result<Deflection, ComplianceError>`,
//!   [`compliance::mozzi_axis`], [`compliance::cartesian_compliance`], [`tasks::deburr_wrench`].
//!
//! Compliance-aware tool angles (for the movement-cost / sequencing stages):
//! - [`robot::score_tool_angles`]`(&model, &world_from_task, &thetas, &stiffness, &wrench,
//!   &surface_normal, &params) -> Vec<(Configuration, AngleScore)>` (does IK), or
//!   [`robot::score_configurations`] over the caller's own IK solutions;
//! - [`tasks::DeflectionPolicy`]` {ignore | limit{max_normal_m} | weigh{s_per_m}}` with
//!   `penalty_s(Option<normal_m>) -> Option<f64>` (None = inadmissible angle).
//!
//! `underactuated` (one run; params [`underactuated::UnderactuatedParams`], Tables 15-17 defaults):
//! - [`underactuated::run`]`(&UnderactuatedParams) -> Result<UnderactuatedOutput, ArmError>` with
//!   rows [`underactuated::NaturalFrequencyRow`] (Figure 75), [`flatness::TrajectorySample`]
//!   (Figures 71-74), [`response::ResponseRow`] (Figures 76-77), [`response::PeakReductionRow`].
//! - Plots: [`plots`]`::{natural_frequencies_svg, response_svg, trajectory_svg,
//!   end_effector_paths_svg, mozzi_svg}` return `Result<String, PlotError>`;
//!   [`robot::mozzi_scene`] builds the scene of a Mozzi figure.
//!
//! Natural frequencies of a real arm from its link inertias:
//! - [`inertial::urdf_inertials`]`(xml) -> Vec<LinkInertial>`, [`inertial::mass_matrix`],
//!   [`inertial::predict_modes`]`(&model, &q, &inertials, &stiffness, &compliant_joints) -> Vec<Mode>`;
//!   over plain matrices: [`modes::natural_modes`]`(&M, &K)`.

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
    deflection, mozzi_axis, ComplianceError, ComplianceParams, Deflection, JointStiffness, ScrewAxis, Wrench,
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
