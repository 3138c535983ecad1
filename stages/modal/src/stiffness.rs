//! Joint stiffness from modal frequencies (thesis 5.2.2): for a configuration
//! whose mode is dominated by one joint, k = (2 pi f)^2 I with I the inertia
//! seen by that joint (a given table or a robot model's inertias). Includes
//! Table 13 of the thesis as printed.

use serde::{Deserialize, Serialize};

use crate::lscf::SelectedPole;

/// k = (2 pi f)^2 I, N m/rad.
pub fn joint_stiffness_n_m_per_rad(freq_hz: f64, inertia_kg_m2: f64) -> f64 {
    (2.0 * std::f64::consts::PI * freq_hz).powi(2) * inertia_kg_m2
}

/// I = k / (2 pi f)^2, kg m^2: the inertia implied by a stiffness.
pub fn implied_inertia_kg_m2(freq_hz: f64, stiffness_n_m_per_rad: f64) -> f64 {
    stiffness_n_m_per_rad / (2.0 * std::f64::consts::PI * freq_hz).powi(2)
}

/// One joint of the stiffness table: its inertia and the mode it dominates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "schema", schemars(rename = "Joint"))]
pub struct JointSpec {
    /// Joint number, 1-based.
    pub joint: u32,
    /// Inertia about the joint axis in the test configuration [kg m^2].
    pub inertia_kg_m2: f64,
    /// The identified mode (1-based, increasing frequency) this joint dominates.
    pub mode: usize,
}

/// One row of `stiffness.parquet`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StiffnessRow {
    /// Joint number.
    pub joint: u32,
    /// Mode number used.
    pub mode: usize,
    /// Natural frequency of that mode, Hz.
    pub freq_hz: f64,
    /// Its damping ratio.
    pub zeta: f64,
    /// Inertia, kg m^2.
    pub inertia_kg_m2: f64,
    /// Stiffness, N m/rad.
    pub stiffness_n_m_per_rad: f64,
    /// Compliance 1/k, rad/(N m).
    pub compliance_rad_per_n_m: f64,
}

/// Stiffness of each joint from the identified modes; joints whose mode
/// number does not exist are left out (the caller reports them).
pub fn joint_stiffness(modes: &[SelectedPole], joints: &[JointSpec]) -> Vec<StiffnessRow> {
    joints
        .iter()
        .filter_map(|j| {
            let m = modes.get(j.mode.checked_sub(1)?)?;
            let k = joint_stiffness_n_m_per_rad(m.freq_hz, j.inertia_kg_m2);
            Some(StiffnessRow {
                joint: j.joint,
                mode: j.mode,
                freq_hz: m.freq_hz,
                zeta: m.zeta,
                inertia_kg_m2: j.inertia_kg_m2,
                stiffness_n_m_per_rad: k,
                compliance_rad_per_n_m: 1.0 / k,
            })
        })
        .collect()
}

/// A row of thesis Table 13 as printed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Table13Row {
    /// Joint.
    pub joint: u32,
    /// Identified frequency, Hz.
    pub freq_hz: f64,
    /// Damping ratio, %.
    pub zeta_percent: f64,
    /// Inertia, kg m^2 (rounded as printed).
    pub inertia_kg_m2: f64,
    /// Stiffness, N m/rad (as printed).
    pub stiffness_n_m_per_rad: f64,
}

/// Thesis Table 13 (Viper s650 joint stiffness identification).
pub const TABLE_13: [Table13Row; 5] = [
    Table13Row {
        joint: 1,
        freq_hz: 13.0,
        zeta_percent: 2.3,
        inertia_kg_m2: 1.990,
        stiffness_n_m_per_rad: 12913.0,
    },
    Table13Row {
        joint: 2,
        freq_hz: 17.5,
        zeta_percent: 1.9,
        inertia_kg_m2: 0.809,
        stiffness_n_m_per_rad: 9738.0,
    },
    Table13Row {
        joint: 3,
        freq_hz: 33.5,
        zeta_percent: 2.7,
        inertia_kg_m2: 0.229,
        stiffness_n_m_per_rad: 10240.0,
    },
    Table13Row {
        joint: 4,
        freq_hz: 92.5,
        zeta_percent: 2.7,
        inertia_kg_m2: 0.005,
        stiffness_n_m_per_rad: 1706.0,
    },
    Table13Row {
        joint: 5,
        freq_hz: 88.0,
        zeta_percent: 9.4,
        inertia_kg_m2: 0.001,
        stiffness_n_m_per_rad: 336.0,
    },
];
