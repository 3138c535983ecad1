//! Parameters of the modal kinds as pipeline-file tables: documented mirrors
//! of the `spindle-modal` parameter structs (which carry no JSON Schema),
//! defaulting to the crate's own defaults and checked by its
//! `ModalParams::validate`, so there is one source of truth for values and
//! ranges.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use spindle_modal::blows::BlowParams;
use spindle_modal::clusters::SelectionParams;
use spindle_modal::frf::Estimator;
use spindle_modal::lscf::StabilityTolerances;
use spindle_modal::stiffness::{JointSpec, TABLE_13};
use spindle_modal::{FrfParams, ModalFitParams, ModalParams};

/// FRF estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub enum EstimatorName {
    /// Sfx / Sff: unbiased by output noise (the hammer-test default).
    H1,
    /// Sxx / Sxf: unbiased by input noise.
    H2,
    /// Geometric mean of H1 and H2 in magnitude, phase of H1.
    Hv,
}

/// Parameters of `frf`: estimator, blow detection, checks and windows.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct FrfStageParams {
    /// FRF estimator averaged over the accepted blows.
    pub estimator: EstimatorName,
    /// Trigger level as a fraction of the largest |force| of the record.
    pub trigger_fraction: f64,
    /// Samples kept before the trigger [s].
    pub pretrigger_s: f64,
    /// Block length per blow in samples, for continuous records.
    pub block_len: usize,
    /// A second force peak above this fraction of the first one is a double hit (blow rejected).
    pub double_hit_fraction: f64,
    /// Samples in a row at a channel's extreme value that count as clipping (blow rejected).
    pub clip_run: usize,
    /// Force window: force kept until this long after the trigger [s]; omit for none.
    pub force_window_s: Option<f64>,
    /// Exponential window's value at the end of the block; omit for none (its damping is removed in `modal_fit`).
    pub exponential_end: Option<f64>,
}

impl Default for FrfStageParams {
    fn default() -> Self {
        Self::from(&FrfParams::default())
    }
}

impl From<&FrfParams> for FrfStageParams {
    fn from(p: &FrfParams) -> Self {
        let b = &p.blows;
        Self {
            estimator: match p.estimator {
                Estimator::H1 => EstimatorName::H1,
                Estimator::H2 => EstimatorName::H2,
                Estimator::Hv => EstimatorName::Hv,
            },
            trigger_fraction: b.trigger_fraction,
            pretrigger_s: b.pretrigger_s,
            block_len: b.block_len,
            double_hit_fraction: b.double_hit_fraction,
            clip_run: b.clip_run,
            force_window_s: b.force_window_s,
            exponential_end: b.exponential_end,
        }
    }
}

impl FrfStageParams {
    /// The crate's parameters.
    pub fn to_crate(&self) -> FrfParams {
        FrfParams {
            estimator: match self.estimator {
                EstimatorName::H1 => Estimator::H1,
                EstimatorName::H2 => Estimator::H2,
                EstimatorName::Hv => Estimator::Hv,
            },
            blows: BlowParams {
                trigger_fraction: self.trigger_fraction,
                pretrigger_s: self.pretrigger_s,
                block_len: self.block_len,
                double_hit_fraction: self.double_hit_fraction,
                clip_run: self.clip_run,
                force_window_s: self.force_window_s,
                exponential_end: self.exponential_end,
            },
        }
    }
}

/// Parameters of `modal_fit`: band, model orders, stability and automatic pole selection, outputs.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct FitStageParams {
    /// Fitted band [lo, hi] in Hz; omit to use the hammer's usable band (time data) or the whole axis (measured FRFs).
    pub band_hz: Option<[f64; 2]>,
    /// Usable band of the hammer: where the force spectrum is within this many dB of its peak.
    pub force_drop_db: f64,
    /// Lowest model order of the stabilization diagram.
    pub min_order: usize,
    /// Highest model order.
    pub max_order: usize,
    /// Relative frequency change allowed between consecutive orders for a stable pole.
    pub freq_rel: f64,
    /// Relative damping change allowed between consecutive orders for a stable pole.
    pub zeta_rel: f64,
    /// Pole clustering: relative frequency difference that counts as one unit of distance.
    pub cluster_rel: f64,
    /// Pole clustering: relative damping difference that counts as one unit of distance.
    pub cluster_zeta_rel: f64,
    /// Pole clustering: 1 - MAC that counts as one unit of distance.
    pub cluster_mac: f64,
    /// A smaller cluster within this relative frequency of a kept one and with MAC above `duplicate_mac` is its duplicate.
    pub duplicate_rel: f64,
    /// MAC above which two clusters are one mode.
    pub duplicate_mac: f64,
    /// A physical pole is stable in at least this many orders.
    pub min_stable_orders: usize,
    /// ... and in at least this fraction of the orders from its first stable appearance on.
    pub min_persistence: f64,
    /// Largest damping ratio accepted as physical.
    pub zeta_max: f64,
    /// Poles within this relative distance of a band edge are discarded.
    pub edge_rel: f64,
    /// Levenberg-Marquardt iterations refining the selected poles on all FRFs (0: LSCF poles as they are).
    pub refine_iterations: usize,
    /// Also write `<recording>/frf.uff` (dataset 58, measured FRFs) and `<recording>/modes.uff` (dataset 55, mode shapes).
    pub uff: bool,
    /// Write the FRFs as binary UFF 58b instead of ASCII 58.
    pub uff_binary: bool,
}

impl Default for FitStageParams {
    fn default() -> Self {
        Self::from(&ModalFitParams::default())
    }
}

impl From<&ModalFitParams> for FitStageParams {
    fn from(f: &ModalFitParams) -> Self {
        Self {
            band_hz: f.band_hz.map(|(a, b)| [a, b]),
            force_drop_db: f.force_drop_db,
            min_order: f.min_order,
            max_order: f.max_order,
            freq_rel: f.stability.freq_rel,
            zeta_rel: f.stability.zeta_rel,
            cluster_rel: f.selection.cluster_rel,
            cluster_zeta_rel: f.selection.cluster_zeta_rel,
            cluster_mac: f.selection.cluster_mac,
            duplicate_rel: f.selection.duplicate_rel,
            duplicate_mac: f.selection.duplicate_mac,
            min_stable_orders: f.selection.min_stable_orders,
            min_persistence: f.selection.min_persistence,
            zeta_max: f.selection.zeta_max,
            edge_rel: f.selection.edge_rel,
            refine_iterations: f.refine_iterations,
            uff: false,
            uff_binary: false,
        }
    }
}

impl FitStageParams {
    /// The crate's parameters.
    pub fn to_crate(&self) -> ModalFitParams {
        ModalFitParams {
            band_hz: self.band_hz.map(|[a, b]| (a, b)),
            force_drop_db: self.force_drop_db,
            min_order: self.min_order,
            max_order: self.max_order,
            stability: StabilityTolerances {
                freq_rel: self.freq_rel,
                zeta_rel: self.zeta_rel,
            },
            selection: SelectionParams {
                cluster_rel: self.cluster_rel,
                cluster_zeta_rel: self.cluster_zeta_rel,
                cluster_mac: self.cluster_mac,
                duplicate_rel: self.duplicate_rel,
                duplicate_mac: self.duplicate_mac,
                min_stable_orders: self.min_stable_orders,
                min_persistence: self.min_persistence,
                zeta_max: self.zeta_max,
                edge_rel: self.edge_rel,
            },
            refine_iterations: self.refine_iterations,
        }
    }
}

/// One joint of the stiffness table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Joint {
    /// Joint number, 1-based.
    pub joint: u32,
    /// Inertia about the joint axis in the test configuration [kg m^2].
    pub inertia_kg_m2: f64,
    /// The identified mode (1-based, increasing frequency) this joint dominates.
    pub mode: usize,
}

/// Parameters of `joint_stiffness`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct StiffnessStageParams {
    /// Joints with their inertias and modes; default: thesis Table 13 (Viper s650).
    pub joints: Vec<Joint>,
}

impl Default for StiffnessStageParams {
    fn default() -> Self {
        Self {
            joints: table_13_joints(),
        }
    }
}

/// Table 13's joints, each tied to the rank of its frequency among the table's modes.
pub fn table_13_joints() -> Vec<Joint> {
    TABLE_13
        .iter()
        .map(|row| Joint {
            joint: row.joint,
            inertia_kg_m2: row.inertia_kg_m2,
            mode: 1 + TABLE_13.iter().filter(|o| o.freq_hz < row.freq_hz).count(),
        })
        .collect()
}

impl StiffnessStageParams {
    /// The crate's joint specs.
    pub fn to_crate(&self) -> Vec<JointSpec> {
        self.joints
            .iter()
            .map(|j| JointSpec {
                joint: j.joint,
                inertia_kg_m2: j.inertia_kg_m2,
                mode: j.mode,
            })
            .collect()
    }
}

/// Checks parameters with the crate's own ranges, all problems in one line.
pub fn validate(frf: Option<&FrfParams>, fit: Option<&ModalFitParams>, joints: &[JointSpec]) -> Result<(), String> {
    let all = ModalParams {
        frf: frf.cloned().unwrap_or_default(),
        fit: fit.cloned().unwrap_or_default(),
        joints: joints.to_vec(),
    };
    let errors: Vec<String> = all.validate().iter().map(|e| e.to_string()).collect();
    if errors.is_empty() {
        Ok(())
    } else {
        Err(errors.join("; "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_13_joints_follow_the_frequency_order() {
        let modes: Vec<(u32, usize)> = table_13_joints().iter().map(|j| (j.joint, j.mode)).collect();
        assert_eq!(
            modes,
            vec![(1, 1), (2, 2), (3, 3), (4, 5), (5, 4)],
            "joint 4 at 92.5 Hz, joint 5 at 88.0 Hz"
        );
    }

    #[test]
    fn stage_defaults_are_the_crate_defaults() {
        assert_eq!(FrfStageParams::default().to_crate(), FrfParams::default());
        assert_eq!(FitStageParams::default().to_crate(), ModalFitParams::default());
    }

    #[test]
    fn validation_names_every_bad_parameter() {
        let mut fit = FitStageParams::default();
        fit.min_order = 90;
        fit.zeta_max = -1.0;
        let err = validate(None, Some(&fit.to_crate()), &[]).unwrap_err();
        assert!(
            err.contains("fit.min_order") && err.contains("fit.selection.zeta_max"),
            "{err}"
        );
    }
}
