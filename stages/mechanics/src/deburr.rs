//! Deburring force model of thesis 2.3 (eq. 1-7): a flat grinding wheel of
//! radius R removes a burr of width b and height h at feed speed v_a, with
//! specific removal energy u and spindle speed w. Integrating the elementary
//! torque dC = b v_a u / w dr and force dF = dC / r from r = R - h to R gives
//!
//! C = b v_a u h / w (eq. 5), F = (b v_a u / w) ln(1 / (1 - h/R)) (eq. 6),
//! R_eq = C / F = h / ln(1 / (1 - h/R)) (eq. 7).
//!
//! Inputs are in the units engineers write (mm, mm/s, W s/mm^3), named in the
//! fields; [`Burr::to_si`] is the one place they become SI. Outputs are SI.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::TaskId;

/// Metres per millimetre.
const M_PER_MM: f64 = 1e-3;
/// J/m^3 per W s/mm^3.
const J_M3_PER_WS_MM3: f64 = 1e9;

/// Parameters of the `deburr_forces` stage: defaults for the process values a
/// burr row may leave out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeburrParams {
    /// Specific removal energy u \[W s/mm^3\] used when a burr gives none; the
    /// thesis gives no value, 20 W s/mm^3 is a mid value for grinding steel.
    pub specific_energy_ws_mm3: f64,
    /// Spindle speed w \[rad/s\] used when a burr gives none (6000 rpm).
    pub spindle_speed_rad_s: f64,
}

impl Default for DeburrParams {
    fn default() -> Self {
        Self {
            specific_energy_ws_mm3: 20.0,
            spindle_speed_rad_s: 6000.0 * std::f64::consts::TAU / 60.0,
        }
    }
}

/// One burr to remove, one input row of the `deburr_forces` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Burr {
    /// Task this burr belongs to.
    pub task_id: TaskId,
    /// Burr width b \[mm\].
    pub width_mm: f64,
    /// Burr height h \[mm\]; must be below the wheel radius.
    pub height_mm: f64,
    /// Grinding wheel radius R \[mm\].
    pub wheel_radius_mm: f64,
    /// Feed speed v_a of the wheel centre relative to the part \[mm/s\].
    pub feed_speed_mm_s: f64,
    /// Specific removal energy u \[W s/mm^3\]; `None` takes the stage default.
    #[serde(default)]
    pub specific_energy_ws_mm3: Option<f64>,
    /// Spindle speed w \[rad/s\]; `None` takes the stage default.
    #[serde(default)]
    pub spindle_speed_rad_s: Option<f64>,
}

/// A validated burr in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BurrSi {
    /// Burr width b \[m\].
    pub width_m: f64,
    /// Burr height h \[m\].
    pub height_m: f64,
    /// Wheel radius R \[m\].
    pub wheel_radius_m: f64,
    /// Feed speed v_a \[m/s\].
    pub feed_speed_m_s: f64,
    /// Specific removal energy u \[J/m^3\].
    pub specific_energy_j_m3: f64,
    /// Spindle speed w \[rad/s\].
    pub spindle_speed_rad_s: f64,
}

/// What is wrong with one field of a burr.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum BurrFieldError {
    /// The value is NaN or infinite.
    #[error("{field} is not finite ({value})")]
    NotFinite {
        /// Offending field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The value is negative where only values >= 0 make sense.
    #[error("{field} is negative ({value})")]
    Negative {
        /// Offending field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The value must be strictly positive.
    #[error("{field} must be > 0 (got {value})")]
    NotPositive {
        /// Offending field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The burr reaches the wheel centre: eq. 6 diverges.
    #[error("height_mm ({height_mm}) must be below wheel_radius_mm ({wheel_radius_mm})")]
    HeightNotBelowRadius {
        /// Burr height \[mm\].
        height_mm: f64,
        /// Wheel radius \[mm\].
        wheel_radius_mm: f64,
    },
}

impl BurrFieldError {
    /// The input field at fault (the radius when the burr reaches the wheel centre's height).
    pub fn field(&self) -> &'static str {
        match self {
            Self::NotFinite { field, .. } | Self::Negative { field, .. } | Self::NotPositive { field, .. } => field,
            Self::HeightNotBelowRadius { .. } => "height_mm",
        }
    }
}

/// A burr that failed validation, with its task.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("burr of task {task_id}: {kind}")]
pub struct BurrError {
    /// Task of the rejected burr.
    pub task_id: TaskId,
    /// The field at fault.
    pub kind: BurrFieldError,
}

/// Force, torque and equivalent radius of one burr: one output row of the
/// `deburr_forces` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeburrForceRow {
    /// Task the burr belongs to.
    pub task_id: TaskId,
    /// Total deburring force F \[N\] (eq. 6), tangent to the wheel.
    pub force_n: f64,
    /// Spindle torque C \[N m\] (eq. 5).
    pub torque_n_m: f64,
    /// Equivalent radius R_eq = C / F \[m\] (eq. 7).
    pub equivalent_radius_m: f64,
}

fn finite(field: &'static str, value: f64) -> Result<f64, BurrFieldError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(BurrFieldError::NotFinite { field, value })
    }
}

fn non_negative(field: &'static str, value: f64) -> Result<f64, BurrFieldError> {
    if finite(field, value)? < 0.0 {
        Err(BurrFieldError::Negative { field, value })
    } else {
        Ok(value)
    }
}

fn positive(field: &'static str, value: f64) -> Result<f64, BurrFieldError> {
    if finite(field, value)? <= 0.0 {
        Err(BurrFieldError::NotPositive { field, value })
    } else {
        Ok(value)
    }
}

impl Burr {
    /// Validates the burr and converts it to SI, taking u and w from `params`
    /// where the burr leaves them out.
    pub fn to_si(&self, params: &DeburrParams) -> Result<BurrSi, BurrError> {
        self.to_si_inner(params).map_err(|kind| BurrError {
            task_id: self.task_id.clone(),
            kind,
        })
    }

    fn to_si_inner(&self, params: &DeburrParams) -> Result<BurrSi, BurrFieldError> {
        let width_mm = non_negative("width_mm", self.width_mm)?;
        let height_mm = non_negative("height_mm", self.height_mm)?;
        let wheel_radius_mm = positive("wheel_radius_mm", self.wheel_radius_mm)?;
        let feed_speed_mm_s = non_negative("feed_speed_mm_s", self.feed_speed_mm_s)?;
        let u = non_negative(
            "specific_energy_ws_mm3",
            self.specific_energy_ws_mm3.unwrap_or(params.specific_energy_ws_mm3),
        )?;
        let w = positive(
            "spindle_speed_rad_s",
            self.spindle_speed_rad_s.unwrap_or(params.spindle_speed_rad_s),
        )?;
        if height_mm >= wheel_radius_mm {
            return Err(BurrFieldError::HeightNotBelowRadius {
                height_mm,
                wheel_radius_mm,
            });
        }
        Ok(BurrSi {
            width_m: width_mm * M_PER_MM,
            height_m: height_mm * M_PER_MM,
            wheel_radius_m: wheel_radius_mm * M_PER_MM,
            feed_speed_m_s: feed_speed_mm_s * M_PER_MM,
            specific_energy_j_m3: u * J_M3_PER_WS_MM3,
            spindle_speed_rad_s: w,
        })
    }
}

/// Force, torque and equivalent radius of a validated SI burr (eq. 5-7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeburrForce {
    /// F \[N\].
    pub force_n: f64,
    /// C \[N m\].
    pub torque_n_m: f64,
    /// R_eq \[m\].
    pub equivalent_radius_m: f64,
}

impl BurrSi {
    /// Evaluates eq. 5-7. `ln(1/(1-x))` is computed as `-ln_1p(-x)` so that
    /// low burrs keep full precision; a zero-height burr has R_eq = R (the
    /// limit of eq. 7).
    pub fn force(&self) -> DeburrForce {
        let scale = self.width_m * self.feed_speed_m_s * self.specific_energy_j_m3 / self.spindle_speed_rad_s;
        let ratio = self.height_m / self.wheel_radius_m;
        let log_term = -(-ratio).ln_1p();
        let equivalent_radius_m = if self.height_m == 0.0 {
            self.wheel_radius_m
        } else {
            self.height_m / log_term
        };
        DeburrForce {
            force_n: scale * log_term,
            torque_n_m: scale * self.height_m,
            equivalent_radius_m,
        }
    }
}

/// Computes one output row of `deburr_forces` for a burr.
pub fn deburr_force(burr: &Burr, params: &DeburrParams) -> Result<DeburrForceRow, BurrError> {
    let f = burr.to_si(params)?.force();
    Ok(DeburrForceRow {
        task_id: burr.task_id.clone(),
        force_n: f.force_n,
        torque_n_m: f.torque_n_m,
        equivalent_radius_m: f.equivalent_radius_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn burr(height_mm: f64, wheel_radius_mm: f64) -> Burr {
        Burr {
            task_id: TaskId("t1".into()),
            width_mm: 2.0,
            height_mm,
            wheel_radius_mm,
            feed_speed_mm_s: 10.0,
            specific_energy_ws_mm3: Some(30.0),
            spindle_speed_rad_s: Some(600.0),
        }
    }

    #[test]
    fn eq_5_6_units_in_si() {
        // b v_a u / w = 2e-3 m * 1e-2 m/s * 3e10 J/m^3 / 600 rad/s = 1000 N.
        let row = deburr_force(&burr(1.0, 50.0), &DeburrParams::default()).unwrap();
        let scale: f64 = 2e-3 * 1e-2 * 3e10 / 600.0;
        assert!((scale - 1000.0).abs() < 1e-9);
        assert!((row.torque_n_m - scale * 1e-3).abs() < 1e-12);
        assert!((row.force_n - scale * (1.0 / (1.0 - 0.02_f64)).ln()).abs() < 1e-9);
        assert!((row.equivalent_radius_m - row.torque_n_m / row.force_n).abs() < 1e-15);
    }

    #[test]
    fn figure_10_equivalent_radius_in_upper_half_of_burr() {
        let r = 50.0;
        for h in [0.01, 0.5, 5.0, 25.0, 40.0, 49.0, 49.99] {
            let f = burr(h, r).to_si(&DeburrParams::default()).unwrap().force();
            let r_eq_mm = f.equivalent_radius_m / M_PER_MM;
            assert!(r_eq_mm > r - h && r_eq_mm < r, "h={h}: R_eq={r_eq_mm}");
            // Thesis: F always acts in the upper half of the burr, the half
            // towards its tip at r = R - h (the burr grows from the rim inwards).
            assert!(r_eq_mm <= r - h / 2.0 + 1e-9, "h={h}: R_eq={r_eq_mm}");
        }
    }

    #[test]
    fn eq_7_equivalent_radius_tends_to_mid_burr_for_low_burrs() {
        let r = 50.0;
        for h in [1e-2, 1e-4, 1e-6] {
            let f = burr(h, r).to_si(&DeburrParams::default()).unwrap().force();
            let r_eq_mm = f.equivalent_radius_m / M_PER_MM;
            // R_eq = R - h/2 - h^2/(12 R) + O(h^3).
            assert!((r_eq_mm - (r - h / 2.0)).abs() <= h * h / (12.0 * r) * 1.01 + 1e-12);
        }
        let zero = burr(0.0, r).to_si(&DeburrParams::default()).unwrap().force();
        assert_eq!(zero.force_n, 0.0);
        assert_eq!(zero.equivalent_radius_m, r * M_PER_MM);
    }

    #[test]
    fn figure_9_force_unbounded_as_burr_reaches_centre() {
        let r = 50.0;
        let mut last = 0.0;
        for gap in [1.0, 1e-2, 1e-4, 1e-8] {
            let f = burr(r - gap, r).to_si(&DeburrParams::default()).unwrap().force();
            assert!(f.force_n > last);
            last = f.force_n;
        }
        // ln(R / gap) with R/gap = 5e9: F grows like the log of 1/gap.
        assert!(last > 1000.0 * 22.0);
    }

    #[test]
    fn rejects_bad_fields_naming_them() {
        let p = DeburrParams::default();
        let err = |b: Burr| b.to_si(&p).unwrap_err().kind;
        assert_eq!(
            err(burr(50.0, 50.0)),
            BurrFieldError::HeightNotBelowRadius {
                height_mm: 50.0,
                wheel_radius_mm: 50.0
            }
        );
        assert!(matches!(
            err(burr(60.0, 50.0)),
            BurrFieldError::HeightNotBelowRadius { .. }
        ));
        assert!(matches!(
            err(burr(-1.0, 50.0)),
            BurrFieldError::Negative { field: "height_mm", .. }
        ));
        assert!(matches!(
            err(burr(f64::NAN, 50.0)),
            BurrFieldError::NotFinite { field: "height_mm", .. }
        ));
        assert!(matches!(
            err(burr(1.0, f64::INFINITY)),
            BurrFieldError::NotFinite {
                field: "wheel_radius_mm",
                ..
            }
        ));
        assert!(matches!(
            err(burr(1.0, 0.0)),
            BurrFieldError::NotPositive {
                field: "wheel_radius_mm",
                ..
            }
        ));
        let mut b = burr(1.0, 50.0);
        b.width_mm = -2.0;
        assert!(matches!(err(b), BurrFieldError::Negative { field: "width_mm", .. }));
        let mut b = burr(1.0, 50.0);
        b.feed_speed_mm_s = f64::NEG_INFINITY;
        assert!(matches!(
            err(b),
            BurrFieldError::NotFinite {
                field: "feed_speed_mm_s",
                ..
            }
        ));
        let mut b = burr(1.0, 50.0);
        b.specific_energy_ws_mm3 = Some(-3.0);
        assert!(matches!(
            err(b),
            BurrFieldError::Negative {
                field: "specific_energy_ws_mm3",
                ..
            }
        ));
        let mut b = burr(1.0, 50.0);
        b.spindle_speed_rad_s = Some(0.0);
        assert!(matches!(
            err(b),
            BurrFieldError::NotPositive {
                field: "spindle_speed_rad_s",
                ..
            }
        ));
        let msg = burr(-1.0, 50.0).to_si(&p).unwrap_err().to_string();
        assert!(msg.contains("t1") && msg.contains("height_mm"), "{msg}");
    }

    #[test]
    fn params_fill_missing_values_and_reject_unknown_keys() {
        let mut b = burr(1.0, 50.0);
        b.specific_energy_ws_mm3 = None;
        b.spindle_speed_rad_s = None;
        let p = DeburrParams {
            specific_energy_ws_mm3: 30.0,
            spindle_speed_rad_s: 600.0,
        };
        assert_eq!(b.to_si(&p).unwrap(), burr(1.0, 50.0).to_si(&p).unwrap());
        let parsed: Result<DeburrParams, _> = serde_json::from_str(r#"{"specific_energy_ws_mm3": 1.0, "oops": 2}"#);
        assert!(parsed.is_err());
        let parsed: DeburrParams = serde_json::from_str(r#"{"specific_energy_ws_mm3": 1.0}"#).unwrap();
        assert_eq!(parsed.spindle_speed_rad_s, DeburrParams::default().spindle_speed_rad_s);
    }

    proptest! {
        #[test]
        fn eq_5_7_invariants(
            width_mm in 0.01f64..20.0,
            frac in 1e-9f64..0.999_999,
            wheel_radius_mm in 1.0f64..200.0,
            feed in 0.1f64..100.0,
            u in 0.1f64..100.0,
            w in 10.0f64..2000.0,
        ) {
            let b = Burr {
                task_id: TaskId("p".into()),
                width_mm,
                height_mm: frac * wheel_radius_mm,
                wheel_radius_mm,
                feed_speed_mm_s: feed,
                specific_energy_ws_mm3: Some(u),
                spindle_speed_rad_s: Some(w),
            };
            let si = b.to_si(&DeburrParams::default()).unwrap();
            let f = si.force();
            prop_assert!(f.force_n > 0.0 && f.torque_n_m > 0.0);
            // C = F R_eq exactly as eq. 7 defines R_eq.
            prop_assert!((f.force_n * f.equivalent_radius_m - f.torque_n_m).abs() <= 1e-12 * f.torque_n_m);
            // R - h < R_eq < R and the force is at least C / R (every grain pushes at r <= R).
            prop_assert!(f.equivalent_radius_m > si.wheel_radius_m - si.height_m);
            prop_assert!(f.equivalent_radius_m < si.wheel_radius_m);
            prop_assert!(f.force_n >= f.torque_n_m / si.wheel_radius_m);
            // Linear in b, v_a and u.
            let mut b2 = b.clone();
            b2.width_mm *= 2.0;
            let f2 = b2.to_si(&DeburrParams::default()).unwrap().force();
            prop_assert!((f2.force_n - 2.0 * f.force_n).abs() <= 1e-12 * f2.force_n);
        }
    }
}
