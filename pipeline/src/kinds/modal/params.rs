//! Parameters of the modal kinds as pipeline-file tables: `frf` and
//! `modal_fit` take `spindle-modal`'s own `FrfParams` and `ModalFitParams`
//! (flat tables, JSON Schema derived in the crate), so there is one source
//! of truth for keys, defaults and docs; ranges are checked by the crate's
//! `ModalParams::validate`.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use spindle_modal::stiffness::{JointSpec, TABLE_13};
use spindle_modal::{FrfParams, ModalFitParams, ModalParams};

/// Parameters of `joint_stiffness`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct StiffnessStageParams {
    /// Joints with their inertias and modes; default: thesis Table 13 (Viper s650).
    pub joints: Vec<JointSpec>,
}

impl Default for StiffnessStageParams {
    fn default() -> Self {
        Self {
            joints: table_13_joints(),
        }
    }
}

/// Table 13's joints, each tied to the rank of its frequency among the table's modes.
pub fn table_13_joints() -> Vec<JointSpec> {
    TABLE_13
        .iter()
        .map(|row| JointSpec {
            joint: row.joint,
            inertia_kg_m2: row.inertia_kg_m2,
            mode: 1 + TABLE_13.iter().filter(|o| o.freq_hz < row.freq_hz).count(),
        })
        .collect()
}

impl StiffnessStageParams {
    /// The crate's joint specs.
    pub fn to_crate(&self) -> Vec<JointSpec> {
        self.joints.clone()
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
    fn stage_tables_are_flat_and_strict() {
        let frf: FrfParams = serde_json::from_value(serde_json::json!({"estimator": "H2", "block_len": 1024})).unwrap();
        assert_eq!(
            (frf.estimator, frf.blows.block_len),
            (spindle_modal::frf::Estimator::H2, 1024)
        );
        let fit: ModalFitParams = serde_json::from_value(
            serde_json::json!({"band_hz": [1.0, 90.0], "zeta_rel": 0.1, "edge_rel": 0.02, "uff": true}),
        )
        .unwrap();
        assert_eq!(
            (fit.band_hz, fit.stability.zeta_rel, fit.selection.edge_rel, fit.uff),
            (Some((1.0, 90.0)), 0.1, 0.02, true)
        );
        let err = serde_json::from_value::<ModalFitParams>(serde_json::json!({"max_ordr": 3})).unwrap_err();
        assert!(err.to_string().contains("max_ordr"), "{err}");
    }

    #[test]
    fn validation_names_every_bad_parameter() {
        let mut fit = ModalFitParams::default();
        fit.min_order = 90;
        fit.selection.zeta_max = -1.0;
        let err = validate(None, Some(&fit), &[]).unwrap_err();
        assert!(err.contains("fit.min_order") && err.contains("fit.zeta_max"), "{err}");
    }
}
