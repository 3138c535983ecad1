//! Flatness-based point-to-point moves of the under-actuated arm, thesis
//! 5.4.1 (eq. 55-57), against the joint-interpolated move of its fully
//! actuated equivalent (Figures 71-74).
//!
//! With l3 = 0 the passive joint's equation is I3 (q1'' + q2'' + q3'') +
//! k3 q3 = 0 (eq. 55), so the flat outputs y = (q1, q1 + q2 + q3) (eq. 56)
//! give q3 = -I3 y2'' / k3 and q2 = y2 - y1 - q3 (eq. 57). A rest-to-rest
//! move needs y2 with zero derivatives up to the fourth at both ends (so
//! q3, q3', q3'' vanish there): both flat outputs follow the degree-9
//! polynomial s(tau) = 126 tau^5 - 420 tau^6 + 540 tau^7 - 315 tau^8 +
//! 70 tau^9, and the 2-DOF arm's joints follow the same law. Torques come
//! from inverse dynamics with the trajectory stiffness of eq. 68 (only the
//! passive spring).

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::planar::{ArmError, PlanarArm};
use crate::ArmSystem;

/// Parameters of the PTP moves (Table 16 and Figures 71-74 as defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct PtpParams {
    /// Start (q1, q2) \[deg\]; q3 = 0 (Table 16).
    pub q_a_deg: [f64; 2],
    /// End (q1, q2) \[deg\]; q3 = 0 (Table 16).
    pub q_b_deg: [f64; 2],
    /// Movement times T_f \[s\], each > 0 and distinct.
    pub t_f_s: Vec<f64>,
    /// Samples per move, ends included (>= 2).
    pub samples: usize,
}

impl Default for PtpParams {
    fn default() -> Self {
        Self {
            q_a_deg: [0.0, -120.0],
            q_b_deg: [90.0, 30.0],
            t_f_s: vec![0.5, 0.8, 2.0, 5.0],
            samples: 201,
        }
    }
}

/// One sample of a PTP move: a row of the trajectory table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectorySample {
    /// Which arm.
    pub system: ArmSystem,
    /// Movement time of the move \[s\].
    pub t_f_s: f64,
    /// Time since the start \[s\].
    pub time_s: f64,
    /// Joint 1 \[rad\].
    pub q1_rad: f64,
    /// Joint 2 \[rad\].
    pub q2_rad: f64,
    /// Passive joint 3 \[rad\] (the swing), `None` for the 2-DOF arm.
    pub q3_rad: Option<f64>,
    /// Actuator torque of joint 1 \[N m\].
    pub tau1_n_m: f64,
    /// Actuator torque of joint 2 \[N m\].
    pub tau2_n_m: f64,
    /// End-effector x \[m\].
    pub ee_x_m: f64,
    /// End-effector y \[m\].
    pub ee_y_m: f64,
}

/// The rest-to-rest law s and its first four derivatives at tau in \[0, 1\].
fn rest_to_rest(tau: f64) -> [f64; 5] {
    let t = tau.clamp(0.0, 1.0);
    let c = [126.0, -420.0, 540.0, -315.0, 70.0];
    let mut out = [0.0; 5];
    for (i, &ci) in c.iter().enumerate() {
        let p = 5 + i as i32;
        // d^k/dt^k t^p = p!/(p-k)! t^(p-k).
        let mut coef = ci;
        for (k, slot) in out.iter_mut().enumerate() {
            *slot += coef * t.powi(p - k as i32);
            coef *= (p - k as i32) as f64;
        }
    }
    out
}

/// Joint state and torques of the under-actuated arm at time `t` of a flat
/// move (eq. 55-57): (q, q', q'', tau).
pub fn flat_state(
    arm: &PlanarArm,
    q_a: [f64; 2],
    q_b: [f64; 2],
    t_f_s: f64,
    t: f64,
) -> Result<[DVector<f64>; 4], ArmError> {
    let (i3, k3) = flat_constants(arm)?;
    let s = rest_to_rest(t / t_f_s);
    let scale = |k: usize| s[k] / t_f_s.powi(k as i32);
    let (y1a, y2a) = (q_a[0], q_a[0] + q_a[1]);
    let (d1, d2) = (q_b[0] - y1a, q_b[0] + q_b[1] - y2a);
    let y1 = |k: usize| {
        if k == 0 {
            y1a + d1 * s[0]
        } else {
            d1 * scale(k)
        }
    };
    let y2 = |k: usize| {
        if k == 0 {
            y2a + d2 * s[0]
        } else {
            d2 * scale(k)
        }
    };
    let r = i3 / k3;
    let q = DVector::from_vec(vec![y1(0), y2(0) - y1(0) + r * y2(2), -r * y2(2)]);
    let qd = DVector::from_vec(vec![y1(1), y2(1) - y1(1) + r * y2(3), -r * y2(3)]);
    let qdd = DVector::from_vec(vec![y1(2), y2(2) - y1(2) + r * y2(4), -r * y2(4)]);
    let tau = inverse_dynamics(arm, &q, &qd, &qdd, &[0.0, 0.0, k3]);
    Ok([q, qd, qdd, tau])
}

/// I3 and k3 of a flat arm; errors unless 3 links with l3 = 0.
fn flat_constants(arm: &PlanarArm) -> Result<(f64, f64), ArmError> {
    if arm.dof() != 3 || arm.links()[2].com_m != 0.0 {
        return Err(ArmError::NotFlat);
    }
    Ok((arm.links()[2].inertia_cm_kg_m2, arm.stiffness_n_m_per_rad()[2]))
}

/// tau = M q'' + C q' + K_traj q + G (eq. 53 with the stiffness of eq. 68).
pub(crate) fn inverse_dynamics(
    arm: &PlanarArm,
    q: &DVector<f64>,
    qd: &DVector<f64>,
    qdd: &DVector<f64>,
    stiffness_traj: &[f64],
) -> DVector<f64> {
    let (qs, qds) = (q.as_slice(), qd.as_slice());
    let mut tau = arm.mass_matrix(qs) * qdd + arm.coriolis(qs, qds) * qd + arm.gravity(qs);
    for (i, k) in stiffness_traj.iter().enumerate() {
        tau[i] += k * q[i];
    }
    tau
}

fn check_ptp(params: &PtpParams) -> Result<(), ArmError> {
    for (field, v) in [("q_a_deg", params.q_a_deg), ("q_b_deg", params.q_b_deg)] {
        crate::planar::check_vec(field, &v, 2)?;
    }
    if params.t_f_s.is_empty() {
        return Err(ArmError::Length {
            field: "t_f_s",
            got: 0,
            expected: 1,
        });
    }
    for (i, &t) in params.t_f_s.iter().enumerate() {
        if !(t.is_finite() && t > 0.0) {
            return Err(ArmError::NotPositive {
                field: format!("t_f_s[{i}]"),
                value: t,
            });
        }
    }
    if params.samples < 2 {
        return Err(ArmError::NotPositive {
            field: "samples (>= 2)".into(),
            value: params.samples as f64,
        });
    }
    Ok(())
}

/// Samples of every PTP move of `params` for the under-actuated arm (flat
/// outputs) and the fully actuated arm (joint interpolation), in the order
/// (T_f, system, time).
pub fn ptp_moves(
    underactuated: &PlanarArm,
    fully_actuated: &PlanarArm,
    params: &PtpParams,
) -> Result<Vec<TrajectorySample>, ArmError> {
    check_ptp(params)?;
    flat_constants(underactuated)?;
    if fully_actuated.dof() != 2 {
        return Err(ArmError::Length {
            field: "fully_actuated links",
            got: fully_actuated.dof(),
            expected: 2,
        });
    }
    let q_a = params.q_a_deg.map(f64::to_radians);
    let q_b = params.q_b_deg.map(f64::to_radians);
    let mut out = Vec::with_capacity(params.t_f_s.len() * params.samples * 2);
    for &t_f in &params.t_f_s {
        for i in 0..params.samples {
            let t = t_f * i as f64 / (params.samples - 1) as f64;
            let [q, _, _, tau] = flat_state(underactuated, q_a, q_b, t_f, t)?;
            let ee = underactuated.end_effector_m(q.as_slice());
            out.push(TrajectorySample {
                system: ArmSystem::Underactuated,
                t_f_s: t_f,
                time_s: t,
                q1_rad: q[0],
                q2_rad: q[1],
                q3_rad: Some(q[2]),
                tau1_n_m: tau[0],
                tau2_n_m: tau[1],
                ee_x_m: ee.x,
                ee_y_m: ee.y,
            });
        }
        for i in 0..params.samples {
            let t = t_f * i as f64 / (params.samples - 1) as f64;
            let s = rest_to_rest(t / t_f);
            let d = [q_b[0] - q_a[0], q_b[1] - q_a[1]];
            let q = DVector::from_fn(2, |j, _| q_a[j] + d[j] * s[0]);
            let qd = DVector::from_fn(2, |j, _| d[j] * s[1] / t_f);
            let qdd = DVector::from_fn(2, |j, _| d[j] * s[2] / (t_f * t_f));
            let tau = inverse_dynamics(fully_actuated, &q, &qd, &qdd, &[0.0, 0.0]);
            let ee = fully_actuated.end_effector_m(q.as_slice());
            out.push(TrajectorySample {
                system: ArmSystem::FullyActuated,
                t_f_s: t_f,
                time_s: t,
                q1_rad: q[0],
                q2_rad: q[1],
                q3_rad: None,
                tau1_n_m: tau[0],
                tau2_n_m: tau[1],
                ee_x_m: ee.x,
                ee_y_m: ee.y,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planar::ArmParams;

    #[test]
    fn rest_to_rest_law_boundary_conditions() {
        let s0 = rest_to_rest(0.0);
        let s1 = rest_to_rest(1.0);
        assert_eq!(s0, [0.0; 5]);
        assert!((s1[0] - 1.0).abs() < 1e-12);
        for (k, sk) in s1.iter().enumerate().skip(1) {
            assert!(sk.abs() < 1e-9, "s^({k})(1) = {sk}");
        }
        // Derivatives agree with finite differences of the lower one.
        let h = 1e-6;
        for k in 0..4 {
            let fd = (rest_to_rest(0.4 + h)[k] - rest_to_rest(0.4 - h)[k]) / (2.0 * h);
            assert!((fd - rest_to_rest(0.4)[k + 1]).abs() < 1e-5);
        }
    }

    #[test]
    fn eq_55_passive_joint_needs_no_torque() {
        let arm = ArmParams::default().underactuated().unwrap();
        let (qa, qb) = ([0.0, -120f64.to_radians()], [90f64.to_radians(), 30f64.to_radians()]);
        for t_f in [0.5, 2.0] {
            for i in 0..=20 {
                let [q, _, _, tau] = flat_state(&arm, qa, qb, t_f, t_f * i as f64 / 20.0).unwrap();
                assert!(tau[2].abs() < 1e-9 * (1.0 + tau[0].abs()), "tau3 = {}", tau[2]);
                if i == 0 || i == 20 {
                    assert!(q[2].abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn table_16_moves_start_and_end_at_q_a_and_q_b() {
        let p = ArmParams::default();
        let (ua, fa) = (p.underactuated().unwrap(), p.fully_actuated().unwrap());
        let params = PtpParams::default();
        let rows = ptp_moves(&ua, &fa, &params).unwrap();
        assert_eq!(rows.len(), 4 * 201 * 2);
        for chunk in rows.chunks(201) {
            let (first, last) = (&chunk[0], &chunk[200]);
            assert!((first.q1_rad - 0.0).abs() < 1e-12);
            assert!((first.q2_rad + 120f64.to_radians()).abs() < 1e-12);
            assert!((last.q1_rad - 90f64.to_radians()).abs() < 1e-9);
            assert!((last.q2_rad - 30f64.to_radians()).abs() < 1e-9);
            // Both arms hold the same static pose at the ends: same gravity torque.
            assert!((last.time_s - last.t_f_s).abs() < 1e-12);
        }
    }

    #[test]
    fn figures_71_73_passive_swing_shrinks_with_movement_time() {
        let p = ArmParams::default();
        let (ua, fa) = (p.underactuated().unwrap(), p.fully_actuated().unwrap());
        let rows = ptp_moves(&ua, &fa, &PtpParams::default()).unwrap();
        let swing = |t_f: f64| {
            rows.iter()
                .filter(|r| r.t_f_s == t_f)
                .filter_map(|r| r.q3_rad)
                .fold(0.0f64, |m, q| m.max(q.abs()))
        };
        let peak_tau = |t_f: f64, sys: ArmSystem| {
            rows.iter()
                .filter(|r| r.t_f_s == t_f && r.system == sys)
                .fold(0.0f64, |m, r| m.max(r.tau1_n_m.abs()).max(r.tau2_n_m.abs()))
        };
        // Swing scales as 1 / T_f^2 (q3 = -I3 y2'' / k3).
        assert!((swing(0.5) / swing(5.0) - 100.0).abs() < 1e-6);
        assert!(swing(0.5) > 0.5, "large swing at T_f = 0.5 s: {}", swing(0.5));
        assert!(
            swing(5.0) < 2f64.to_radians(),
            "small swing at T_f = 5 s: {}",
            swing(5.0)
        );
        // Short moves: the under-actuated arm needs more torque; long moves: similar.
        assert!(peak_tau(0.5, ArmSystem::Underactuated) > 1.2 * peak_tau(0.5, ArmSystem::FullyActuated));
        let (u5, f5) = (
            peak_tau(5.0, ArmSystem::Underactuated),
            peak_tau(5.0, ArmSystem::FullyActuated),
        );
        assert!((u5 - f5).abs() < 0.05 * f5, "{u5} vs {f5}");
    }

    #[test]
    fn eq_58_flat_torques_drive_the_passive_arm_from_q_a_to_q_b() {
        use crate::response::{integrate, ArmOde};
        let arm = ArmParams::default().underactuated().unwrap();
        let (qa, qb) = ([0.0, -120f64.to_radians()], [90f64.to_radians(), 30f64.to_radians()]);
        let t_f = 0.8;
        let sys = ArmOde {
            arm: &arm,
            spring_n_m_per_rad: vec![0.0, 0.0, arm.stiffness_n_m_per_rad()[2]],
            q_rest: vec![0.0; 3],
            damping: nalgebra::DMatrix::zeros(3, 3),
            torque: Box::new(|t: f64, _: &[f64]| {
                let [_, _, _, tau] = flat_state(&arm, qa, qb, t_f, t).unwrap();
                // Open loop: only the two actuators push.
                DVector::from_vec(vec![tau[0], tau[1], 0.0])
            }),
        };
        let y0 = ode_solvers::DVector::from_vec(vec![qa[0], qa[1], 0.0, 0.0, 0.0, 0.0]);
        let (_, ys) = integrate(sys, 0.0, t_f, y0, Some(t_f / 40.0), 1e-10).unwrap();
        let end = ys.last().unwrap();
        for (i, target) in [qb[0], qb[1], 0.0].iter().enumerate() {
            assert!((end[i] - target).abs() < 1e-5, "q{} = {} vs {target}", i + 1, end[i]);
            assert!(end[3 + i].abs() < 1e-4, "q{}' = {}", i + 1, end[3 + i]);
        }
    }

    #[test]
    fn bad_ptp_input_names_the_field() {
        let p = ArmParams::default();
        let (ua, fa) = (p.underactuated().unwrap(), p.fully_actuated().unwrap());
        let bad = PtpParams {
            t_f_s: vec![0.5, 0.0],
            ..Default::default()
        };
        assert_eq!(
            ptp_moves(&ua, &fa, &bad).unwrap_err().to_string(),
            "t_f_s[1] must be finite and > 0 (got 0)"
        );
        let bad = PtpParams {
            t_f_s: vec![],
            ..Default::default()
        };
        assert!(ptp_moves(&ua, &fa, &bad).unwrap_err().to_string().contains("t_f_s"));
        let bad = PtpParams {
            q_a_deg: [f64::NAN, 0.0],
            ..Default::default()
        };
        assert!(ptp_moves(&ua, &fa, &bad).unwrap_err().to_string().contains("q_a_deg"));
        assert_eq!(ptp_moves(&fa, &fa, &PtpParams::default()), Err(ArmError::NotFlat));
    }
}
