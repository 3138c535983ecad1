//! The `underactuated` stage, thesis 5.4: natural frequencies of both planar
//! arms as functions of q2 (eq. 54, Figure 75), flat PTP moves (Figures
//! 71-74), forced responses and the peak reduction of the active modes
//! (Figures 76-77). Defaults are Tables 15-17.

use serde::{Deserialize, Serialize};

use crate::flatness::{ptp_moves, PtpParams, TrajectorySample};
use crate::modes::natural_modes;
use crate::planar::{ArmError, ArmParams, PlanarArm};
use crate::response::{active_peak_reduction, sweep, PeakReductionRow, ResponseRow, SweepParams};
use crate::ArmSystem;

/// Parameters of the `underactuated` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct UnderactuatedParams {
    /// The arm (Table 17).
    pub arm: ArmParams,
    /// First q2 of the Figure 75 curve \[deg\].
    pub q2_start_deg: f64,
    /// Last q2 of the Figure 75 curve \[deg\].
    pub q2_stop_deg: f64,
    /// Points of the Figure 75 curve (>= 2).
    pub q2_points: usize,
    /// Point-to-point moves (Table 16).
    pub ptp: PtpParams,
    /// Frequency sweep of Figures 76-77.
    pub sweep: SweepParams,
    /// q2 of the sweeps' rest configurations \[deg\] (q1 = q3 = 0), distinct:
    /// Figure 76 is 0, Figure 77 is 90.
    pub response_q2_deg: Vec<f64>,
}

impl Default for UnderactuatedParams {
    fn default() -> Self {
        Self {
            arm: ArmParams::default(),
            q2_start_deg: -180.0,
            q2_stop_deg: 180.0,
            q2_points: 73,
            ptp: PtpParams::default(),
            sweep: SweepParams::default(),
            response_q2_deg: vec![0.0, 90.0],
        }
    }
}

/// One natural frequency at one q2: a row of the natural-frequency table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NaturalFrequencyRow {
    /// Which arm.
    pub system: ArmSystem,
    /// Joint 2 angle \[rad\].
    pub q2_rad: f64,
    /// Mode number, 1 = lowest.
    pub mode: usize,
    /// Natural frequency \[Hz\].
    pub freq_hz: f64,
}

/// Everything the stage computes, as table rows.
#[derive(Debug, Clone, PartialEq)]
pub struct UnderactuatedOutput {
    /// Figure 75.
    pub natural_frequencies: Vec<NaturalFrequencyRow>,
    /// Figures 71-74.
    pub trajectories: Vec<TrajectorySample>,
    /// Figures 76-77.
    pub responses: Vec<ResponseRow>,
    /// Peak reduction of the active modes, per rest configuration.
    pub peak_reductions: Vec<PeakReductionRow>,
}

/// Natural frequencies \[Hz\] of `arm` at q = (0, q2, 0...) from eq. 54.
pub fn natural_frequencies_hz(arm: &PlanarArm, q2_rad: f64) -> Result<Vec<f64>, ArmError> {
    let mut q = vec![0.0; arm.dof()];
    q[1] = q2_rad;
    let modes = natural_modes(&arm.mass_matrix(&q), &arm.stiffness_matrix())?;
    Ok(modes.iter().map(|m| m.freq_hz).collect())
}

/// Figure 75 rows for both arms over `q2_rad`.
pub fn natural_frequency_curve(arm: &ArmParams, q2_rad: &[f64]) -> Result<Vec<NaturalFrequencyRow>, ArmError> {
    let systems = [
        (ArmSystem::Underactuated, arm.underactuated()?),
        (ArmSystem::FullyActuated, arm.fully_actuated()?),
    ];
    let mut out = Vec::new();
    for (system, a) in &systems {
        for &q2 in q2_rad {
            for (i, f) in natural_frequencies_hz(a, q2)?.into_iter().enumerate() {
                out.push(NaturalFrequencyRow {
                    system: *system,
                    q2_rad: q2,
                    mode: i + 1,
                    freq_hz: f,
                });
            }
        }
    }
    Ok(out)
}

/// The passive-mode estimate sqrt(k3 / I3) of eq. 62 \[Hz\].
pub fn passive_mode_estimate_hz(arm: &ArmParams) -> Result<f64, ArmError> {
    let ua = arm.underactuated()?;
    Ok((ua.stiffness_n_m_per_rad()[2] / ua.links()[2].inertia_cm_kg_m2).sqrt() / std::f64::consts::TAU)
}

/// Runs the whole stage.
pub fn run(params: &UnderactuatedParams) -> Result<UnderactuatedOutput, ArmError> {
    if params.q2_points < 2 {
        return Err(ArmError::NotPositive {
            field: "q2_points (>= 2)".into(),
            value: params.q2_points as f64,
        });
    }
    for (field, v) in [
        ("q2_start_deg", params.q2_start_deg),
        ("q2_stop_deg", params.q2_stop_deg),
    ] {
        if !v.is_finite() {
            return Err(ArmError::NotFinite { field });
        }
    }
    if params.response_q2_deg.iter().any(|v| !v.is_finite()) {
        return Err(ArmError::NotFinite {
            field: "response_q2_deg",
        });
    }
    let ua = params.arm.underactuated()?;
    let fa = params.arm.fully_actuated()?;
    let q2: Vec<f64> = (0..params.q2_points)
        .map(|i| {
            let t = i as f64 / (params.q2_points - 1) as f64;
            (params.q2_start_deg + (params.q2_stop_deg - params.q2_start_deg) * t).to_radians()
        })
        .collect();
    let natural_frequencies = natural_frequency_curve(&params.arm, &q2)?;
    let trajectories = ptp_moves(&ua, &fa, &params.ptp)?;
    let mut responses = Vec::new();
    let mut peak_reductions = Vec::new();
    for &q2_deg in &params.response_q2_deg {
        let q2 = q2_deg.to_radians();
        let r_ua = sweep(ArmSystem::Underactuated, &ua, &[0.0, q2, 0.0], &params.sweep)?;
        let r_fa = sweep(ArmSystem::FullyActuated, &fa, &[0.0, q2], &params.sweep)?;
        peak_reductions.extend(active_peak_reduction(
            &r_ua,
            &r_fa,
            &natural_frequencies_hz(&ua, q2)?,
            &natural_frequencies_hz(&fa, q2)?,
        ));
        responses.extend(r_ua);
        responses.extend(r_fa);
    }
    Ok(UnderactuatedOutput {
        natural_frequencies,
        trajectories,
        responses,
        peak_reductions,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figure_75_passive_mode_and_raised_active_modes() {
        let p = ArmParams::default();
        let est = passive_mode_estimate_hz(&p).unwrap();
        // sqrt(2 / 0.04) / 2 pi = 1.125 Hz.
        assert!((est - 50f64.sqrt() / std::f64::consts::TAU).abs() < 1e-12);
        let q2: Vec<f64> = (0..37).map(|i| (-180.0 + 10.0 * i as f64).to_radians()).collect();
        let rows = natural_frequency_curve(&p, &q2).unwrap();
        for &q in &q2 {
            let f = |sys: ArmSystem| -> Vec<f64> {
                rows.iter()
                    .filter(|r| r.system == sys && r.q2_rad == q)
                    .map(|r| r.freq_hz)
                    .collect()
            };
            let (ua, fa) = (f(ArmSystem::Underactuated), f(ArmSystem::FullyActuated));
            assert_eq!((ua.len(), fa.len()), (3, 2));
            // eq. 62: the passive mode is nearly configuration independent.
            assert!((ua[0] - est).abs() < 0.01 * est, "q2 = {q}: {} vs {est}", ua[0]);
            // The two active modes of the under-actuated arm are higher.
            assert!(ua[1] > fa[0] && ua[2] > fa[1], "q2 = {q}: {ua:?} vs {fa:?}");
        }
    }

    #[test]
    fn figures_76_77_active_peaks_lowered_by_the_passive_joint() {
        let params = UnderactuatedParams {
            q2_points: 2,
            ptp: PtpParams {
                t_f_s: vec![2.0],
                samples: 3,
                ..Default::default()
            },
            sweep: SweepParams {
                points: 12,
                ..Default::default()
            },
            ..Default::default()
        };
        let out = run(&params).unwrap();
        assert_eq!(out.peak_reductions.len(), 12);
        for r in &out.peak_reductions {
            // The end effector's peaks drop at both active modes in both
            // configurations; at q2 = 0 the joints' peaks drop too.
            if r.joint == 0 || r.q2_rad == 0.0 {
                assert!(r.reduction > 0.25, "{r:?}");
            }
            assert!(r.peak_underactuated > 0.0 && r.peak_fully_actuated > 0.0);
        }
    }

    #[test]
    fn bad_stage_parameters_name_the_field() {
        let mut p = UnderactuatedParams {
            q2_points: 1,
            ..Default::default()
        };
        assert!(run(&p).unwrap_err().to_string().contains("q2_points"));
        p.q2_points = 5;
        p.arm.stiffness_n_m_per_rad[0] = 0.0;
        assert!(run(&p).unwrap_err().to_string().contains("stiffness_n_m_per_rad[0]"));
        let parsed: Result<UnderactuatedParams, _> = serde_json::from_str(r#"{"sweep": {"pointz": 3}}"#);
        assert!(parsed.is_err());
    }
}
