//! Forced response of the planar arms to a unit sinusoidal end-effector
//! force F = sin(w t) swept over frequency, thesis 5.4.2 (Figures 76-77).
//!
//! The arm rests at q0 with its actuators holding the static gravity torque;
//! joints act as springs K = diag(k) about q0 (eq. 69), with modal damping
//! D = M Phi diag(2 zeta w_i) Phi^T M at q0 (the thesis gives no damping; a
//! steady state needs some). The full nonlinear equation
//! M(q) q'' + C(q, q') q' + D q' + K (q - q0) + G(q) - G(q0) = J(q)^T F(t)
//! is integrated with the Dormand-Prince 5(4) method of `ode_solvers`,
//! starting from the periodic solution of the linearised system so that only
//! the nonlinear part of the start-up transient must die out, and the
//! amplitudes are read over whole periods after `settle_s`. The linearised
//! frequency response is exposed too, as a cross-check.

use nalgebra::{DMatrix, DVector, Vector2};
use ode_solvers::dop_shared::OutputType;
use ode_solvers::{Dopri5, System};
use serde::{Deserialize, Serialize};

use crate::modes::natural_modes;
use crate::planar::{ArmError, PlanarArm};
use crate::ArmSystem;

type OdeState = ode_solvers::DVector<f64>;

/// Parameters of the frequency sweep (`underactuated` stage).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct SweepParams {
    /// Lowest forcing frequency \[Hz\].
    pub freq_start_hz: f64,
    /// Highest forcing frequency \[Hz\].
    pub freq_stop_hz: f64,
    /// Evenly spaced frequencies; each natural frequency in the range adds
    /// nine more around itself so the peaks are resolved.
    pub points: usize,
    /// Modal damping ratio of every mode (the thesis gives none; a steady
    /// state needs some).
    pub damping_ratio: f64,
    /// Direction of the end-effector force in the arm's plane \[deg from x\].
    pub force_angle_deg: f64,
    /// Force amplitude \[N\] (thesis: 1).
    pub force_n: f64,
    /// Simulated time before the amplitudes are read \[s\].
    pub settle_s: f64,
    /// Forcing periods over which the amplitudes are read.
    pub window_periods: usize,
    /// Relative tolerance of the Dormand-Prince integrator.
    pub rtol: f64,
}

impl Default for SweepParams {
    fn default() -> Self {
        Self {
            freq_start_hz: 0.25,
            freq_stop_hz: 70.0,
            points: 60,
            damping_ratio: 0.02,
            force_angle_deg: 90.0,
            force_n: 1.0,
            settle_s: 2.0,
            window_periods: 3,
            rtol: 1e-7,
        }
    }
}

/// Steady-state amplitudes at one forcing frequency: a row of the response
/// table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResponseRow {
    /// Which arm.
    pub system: ArmSystem,
    /// Joint 2 angle of the rest configuration \[rad\] (q1 = q3 = 0).
    pub q2_rad: f64,
    /// Forcing frequency \[Hz\].
    pub freq_hz: f64,
    /// Amplitude of joint 1 \[rad\].
    pub amp_q1_rad: f64,
    /// Amplitude of joint 2 \[rad\].
    pub amp_q2_rad: f64,
    /// Amplitude of the passive joint 3 \[rad\]; `None` for the 2-DOF arm.
    pub amp_q3_rad: Option<f64>,
    /// Largest end-effector distance from its rest position \[m\].
    pub ee_amplitude_m: f64,
}

fn check_sweep(p: &SweepParams) -> Result<(), ArmError> {
    let pos = |field: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(ArmError::NotPositive {
                field: field.to_string(),
                value: v,
            })
        }
    };
    pos("freq_start_hz", p.freq_start_hz)?;
    pos("freq_stop_hz", p.freq_stop_hz)?;
    pos("damping_ratio", p.damping_ratio)?;
    pos("force_n", p.force_n)?;
    pos("rtol", p.rtol)?;
    if !(p.settle_s.is_finite() && p.settle_s >= 0.0) {
        return Err(ArmError::Negative {
            field: "settle_s".into(),
            value: p.settle_s,
        });
    }
    if !p.force_angle_deg.is_finite() {
        return Err(ArmError::NotFinite {
            field: "force_angle_deg",
        });
    }
    if p.points == 0 {
        return Err(ArmError::FrequencyRange("points = 0: no frequency to evaluate".into()));
    }
    if p.window_periods == 0 {
        return Err(ArmError::NotPositive {
            field: "window_periods".into(),
            value: 0.0,
        });
    }
    if p.freq_stop_hz < p.freq_start_hz || (p.points > 1 && p.freq_stop_hz == p.freq_start_hz) {
        return Err(ArmError::FrequencyRange(format!(
            "freq_stop_hz ({}) must exceed freq_start_hz ({})",
            p.freq_stop_hz, p.freq_start_hz
        )));
    }
    Ok(())
}

/// The linear model of an arm about q0: mass, damping and stiffness
/// (joint springs plus the gravity-gradient), and the force's joint torques.
pub struct LinearModel {
    /// M(q0).
    pub mass: DMatrix<f64>,
    /// Modal damping D.
    pub damping: DMatrix<f64>,
    /// K + dG/dq at q0.
    pub stiffness: DMatrix<f64>,
    /// Joint torques J(q0)^T f of the unit-amplitude force.
    pub load: DVector<f64>,
    /// End-effector Jacobian at q0.
    pub ee_jacobian: DMatrix<f64>,
}

/// Gravity gradient dG/dq by central differences (G is smooth, h = 1e-6).
fn gravity_gradient(arm: &PlanarArm, q0: &[f64]) -> DMatrix<f64> {
    let n = arm.dof();
    let h = 1e-6;
    let mut out = DMatrix::zeros(n, n);
    for l in 0..n {
        let mut qp = q0.to_vec();
        let mut qm = q0.to_vec();
        qp[l] += h;
        qm[l] -= h;
        out.set_column(l, &((arm.gravity(&qp) - arm.gravity(&qm)) / (2.0 * h)));
    }
    (&out + out.transpose()) * 0.5
}

fn force_vector(p: &SweepParams) -> Vector2<f64> {
    let a = p.force_angle_deg.to_radians();
    Vector2::new(a.cos(), a.sin()) * p.force_n
}

impl LinearModel {
    /// Linearises `arm` about `q0` with modal damping `damping_ratio`.
    pub fn new(arm: &PlanarArm, q0: &[f64], p: &SweepParams) -> Result<Self, ArmError> {
        crate::planar::check_vec("q0", q0, arm.dof())?;
        let mass = arm.mass_matrix(q0);
        let stiffness = arm.stiffness_matrix() + gravity_gradient(arm, q0);
        let modes = natural_modes(&mass, &stiffness)?;
        let n = arm.dof();
        let phi = DMatrix::from_fn(n, n, |r, c| modes[c].shape[r]);
        let two_zeta_w = DMatrix::from_diagonal(&DVector::from_iterator(
            n,
            modes
                .iter()
                .map(|m| 2.0 * p.damping_ratio * m.freq_hz * std::f64::consts::TAU),
        ));
        let damping = &mass * &phi * two_zeta_w * phi.transpose() * &mass;
        let ee_jacobian = arm.end_effector_jacobian(q0);
        let f = force_vector(p);
        let load = ee_jacobian.transpose() * DVector::from_column_slice(f.as_slice());
        Ok(Self {
            mass,
            damping,
            stiffness,
            load,
            ee_jacobian,
        })
    }

    /// Complex joint amplitudes X = (K - w^2 M + i w D)^-1 J^T f, as (Re, Im);
    /// an error when the dynamic stiffness is singular (undamped resonance).
    pub fn solve(&self, freq_hz: f64) -> Result<(DVector<f64>, DVector<f64>), ArmError> {
        let n = self.mass.nrows();
        let w = freq_hz * std::f64::consts::TAU;
        let a = &self.stiffness - &self.mass * (w * w);
        let b = &self.damping * w;
        let mut big = DMatrix::zeros(2 * n, 2 * n);
        big.view_mut((0, 0), (n, n)).copy_from(&a);
        big.view_mut((0, n), (n, n)).copy_from(&(-&b));
        big.view_mut((n, 0), (n, n)).copy_from(&b);
        big.view_mut((n, n), (n, n)).copy_from(&a);
        let mut rhs = DVector::zeros(2 * n);
        rhs.rows_mut(0, n).copy_from(&self.load);
        let x = big.lu().solve(&rhs).ok_or_else(|| {
            ArmError::FrequencyRange(format!(
                "{freq_hz} Hz: dynamic stiffness is singular (undamped resonance)"
            ))
        })?;
        Ok((x.rows(0, n).into_owned(), x.rows(n, n).into_owned()))
    }
}

/// Largest |u cos(wt) - v sin(wt)| over a period: the ellipse's semi-axis.
fn ellipse_semi_major(u: &DVector<f64>, v: &DVector<f64>) -> f64 {
    let (uu, vv, uv) = (u.norm_squared(), v.norm_squared(), u.dot(v));
    ((uu + vv) / 2.0 + (((uu - vv) / 2.0).powi(2) + uv * uv).sqrt()).sqrt()
}

/// Steady-state amplitudes of the linearised arm at `freq_hz`: (joint
/// amplitudes \[rad\], end-effector amplitude \[m\]).
pub fn linear_response(model: &LinearModel, freq_hz: f64) -> Result<(Vec<f64>, f64), ArmError> {
    let (re, im) = model.solve(freq_hz)?;
    let amps = re.iter().zip(im.iter()).map(|(a, b)| a.hypot(*b)).collect();
    let ee = ellipse_semi_major(&(&model.ee_jacobian * &re), &(&model.ee_jacobian * &im));
    Ok((amps, ee))
}

/// Applied joint torques as a function of time and joint angles.
pub(crate) type TorqueFn<'a> = Box<dyn Fn(f64, &[f64]) -> DVector<f64> + 'a>;

/// The arm's equation of motion as a first-order system in (q, q'):
/// M q'' + C q' + D q' + k (q - q_rest) + G(q) = torque(t, q).
pub(crate) struct ArmOde<'a> {
    pub(crate) arm: &'a PlanarArm,
    pub(crate) spring_n_m_per_rad: Vec<f64>,
    pub(crate) q_rest: Vec<f64>,
    pub(crate) damping: DMatrix<f64>,
    pub(crate) torque: TorqueFn<'a>,
}

impl System<f64, OdeState> for ArmOde<'_> {
    fn system(&self, t: f64, y: &OdeState, dy: &mut OdeState) {
        let n = self.arm.dof();
        let q: Vec<f64> = (0..n).map(|i| y[i]).collect();
        let qd = DVector::from_fn(n, |i, _| y[n + i]);
        let spring = DVector::from_fn(n, |i, _| self.spring_n_m_per_rad[i] * (q[i] - self.q_rest[i]));
        let rhs = (self.torque)(t, &q)
            - self.arm.coriolis(&q, qd.as_slice()) * &qd
            - &self.damping * &qd
            - spring
            - self.arm.gravity(&q);
        let qdd = self
            .arm
            .mass_matrix(&q)
            .cholesky()
            .map(|c| c.solve(&rhs))
            .unwrap_or_else(|| DVector::from_element(n, f64::NAN));
        for i in 0..n {
            dy[i] = qd[i];
            dy[n + i] = qdd[i];
        }
    }
}

/// Integrates `\[t0, t1\]`; dense output every `dx` when given. The dense run
/// goes half a step past `t1` and drops the extra sample: ode_solvers 0.6
/// appends an inaccurate sample when the last dense point falls on `t1`.
pub(crate) fn integrate(
    sys: ArmOde<'_>,
    t0: f64,
    t1: f64,
    y0: OdeState,
    dx: Option<f64>,
    rtol: f64,
) -> Result<(Vec<f64>, Vec<OdeState>), ArmError> {
    let out_type = if dx.is_some() {
        OutputType::Dense
    } else {
        OutputType::Sparse
    };
    let atol = 1e-10 * rtol;
    let t_end = dx.map_or(t1, |h| t1 + h / 2.0);
    let mut solver = Dopri5::from_param(
        sys,
        t0,
        t_end,
        dx.unwrap_or(t1 - t0),
        y0,
        rtol,
        atol,
        0.9,
        0.04,
        0.2,
        10.0,
        t_end - t0,
        0.0,
        10_000_000,
        1000,
        out_type,
    );
    solver.integrate().map_err(|e| ArmError::Integration(e.to_string()))?;
    let keep = solver
        .x_out()
        .iter()
        .take_while(|&&t| t <= t1 + 1e-9 * (t1 - t0))
        .count();
    Ok((solver.x_out()[..keep].to_vec(), solver.y_out()[..keep].to_vec()))
}

/// Steady-state amplitudes of the nonlinear arm at `freq_hz` by ODE
/// integration: (joint amplitudes \[rad\], end-effector amplitude \[m\]).
///
/// # Performance
/// About (settle_s + window) * (a few hundred) steps of 7 evaluations of
/// M, C, G and J: a few milliseconds per frequency.
pub fn nonlinear_response(
    arm: &PlanarArm,
    q0: &[f64],
    model: &LinearModel,
    freq_hz: f64,
    p: &SweepParams,
) -> Result<(Vec<f64>, f64), ArmError> {
    let n = arm.dof();
    let w = freq_hz * std::f64::consts::TAU;
    let (re, im) = model.solve(freq_hz)?;
    // The load is f sin(wt) = Im(f e^{iwt}), so the linear periodic solution
    // is q - q0 = Im(X e^{iwt}): Im(X) at t = 0, with velocity w Re(X).
    let mut y0 = OdeState::zeros(2 * n);
    for i in 0..n {
        y0[i] = q0[i] + im[i];
        y0[n + i] = w * re[i];
    }
    let g0 = arm.gravity(q0);
    let force = force_vector(p);
    let make = || ArmOde {
        arm,
        spring_n_m_per_rad: arm.stiffness_n_m_per_rad().to_vec(),
        q_rest: q0.to_vec(),
        damping: model.damping.clone(),
        torque: Box::new(|t: f64, q: &[f64]| {
            let f = force * (w * t).sin();
            arm.end_effector_jacobian(q).transpose() * DVector::from_column_slice(f.as_slice()) + &g0
        }),
    };
    let period = 1.0 / freq_hz;
    let settle = (p.settle_s / period).ceil() * period;
    let y_settled = if settle > 0.0 {
        let (_, ys) = integrate(make(), 0.0, settle, y0, None, p.rtol)?;
        ys.last().cloned().expect("integration returns the end state")
    } else {
        y0
    };
    let window = p.window_periods as f64 * period;
    let (_, ys) = integrate(make(), settle, settle + window, y_settled, Some(period / 64.0), p.rtol)?;
    let mut lo = vec![f64::INFINITY; n];
    let mut hi = vec![f64::NEG_INFINITY; n];
    let ee0 = arm.end_effector_m(q0);
    let mut ee_amp = 0.0f64;
    for y in &ys {
        let q: Vec<f64> = (0..n).map(|i| y[i]).collect();
        for i in 0..n {
            lo[i] = lo[i].min(q[i]);
            hi[i] = hi[i].max(q[i]);
        }
        ee_amp = ee_amp.max((arm.end_effector_m(&q) - ee0).norm());
    }
    let amps: Vec<f64> = lo.iter().zip(&hi).map(|(a, b)| (b - a) / 2.0).collect();
    if amps.iter().any(|a| !a.is_finite()) {
        return Err(ArmError::Integration(format!("non-finite response at {freq_hz} Hz")));
    }
    Ok((amps, ee_amp))
}

/// Frequencies of the sweep: `points` evenly spaced ones plus nine around
/// every natural frequency in range (at f_n (1 + k zeta / 2), k = -4..4),
/// sorted and deduplicated.
pub fn sweep_frequencies(natural_hz: &[f64], p: &SweepParams) -> Result<Vec<f64>, ArmError> {
    check_sweep(p)?;
    let mut f: Vec<f64> = if p.points == 1 {
        vec![p.freq_start_hz]
    } else {
        (0..p.points)
            .map(|i| p.freq_start_hz + (p.freq_stop_hz - p.freq_start_hz) * i as f64 / (p.points - 1) as f64)
            .collect()
    };
    for &fn_hz in natural_hz {
        for k in -4..=4 {
            let fk = fn_hz * (1.0 + k as f64 * p.damping_ratio / 2.0);
            if fk >= p.freq_start_hz && fk <= p.freq_stop_hz {
                f.push(fk);
            }
        }
    }
    f.sort_by(|a, b| a.total_cmp(b));
    f.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs());
    Ok(f)
}

/// Response rows of one arm at rest configuration q0 over the sweep.
pub fn sweep(system: ArmSystem, arm: &PlanarArm, q0: &[f64], p: &SweepParams) -> Result<Vec<ResponseRow>, ArmError> {
    check_sweep(p)?;
    let model = LinearModel::new(arm, q0, p)?;
    let natural: Vec<f64> = natural_modes(&model.mass, &arm.stiffness_matrix())?
        .iter()
        .map(|m| m.freq_hz)
        .collect();
    let freqs = sweep_frequencies(&natural, p)?;
    freqs
        .iter()
        .map(|&f| {
            let (amps, ee) = nonlinear_response(arm, q0, &model, f, p)?;
            Ok(ResponseRow {
                system,
                q2_rad: q0[1],
                freq_hz: f,
                amp_q1_rad: amps[0],
                amp_q2_rad: amps[1],
                amp_q3_rad: amps.get(2).copied(),
                ee_amplitude_m: ee,
            })
        })
        .collect()
}

/// Peak of one quantity near one mode, both arms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeakReductionRow {
    /// Rest configuration's q2 \[rad\].
    pub q2_rad: f64,
    /// Active mode, 1 = lower.
    pub active_mode: usize,
    /// Joint whose amplitude is compared (1 or 2), 0 = end effector.
    pub joint: usize,
    /// Peak of the under-actuated arm.
    pub peak_underactuated: f64,
    /// Its frequency \[Hz\].
    pub freq_underactuated_hz: f64,
    /// Peak of the fully actuated arm.
    pub peak_fully_actuated: f64,
    /// Its frequency \[Hz\].
    pub freq_fully_actuated_hz: f64,
    /// 1 - under-actuated / fully actuated peak (thesis: up to 0.6).
    pub reduction: f64,
}

fn quantity(r: &ResponseRow, joint: usize) -> f64 {
    match joint {
        1 => r.amp_q1_rad,
        2 => r.amp_q2_rad,
        _ => r.ee_amplitude_m,
    }
}

/// Peak reduction of the two active modes: for each, the largest response of
/// each arm within +-10 % of its own natural frequency (and no further than
/// the midpoints to the neighbouring ones), so that the passive mode's tail
/// is not taken for an active peak. `ua_natural_hz` has the passive mode
/// first, then the two active ones; `fa_natural_hz` the two active ones.
pub fn active_peak_reduction(
    ua: &[ResponseRow],
    fa: &[ResponseRow],
    ua_natural_hz: &[f64],
    fa_natural_hz: &[f64],
) -> Vec<PeakReductionRow> {
    let band = |nat: &[f64], i: usize| {
        let lo = if i == 0 { 0.0 } else { (nat[i - 1] + nat[i]) / 2.0 };
        let hi = if i + 1 == nat.len() {
            f64::INFINITY
        } else {
            (nat[i] + nat[i + 1]) / 2.0
        };
        (lo.max(0.9 * nat[i]), hi.min(1.1 * nat[i]))
    };
    let peak = |rows: &[ResponseRow], (lo, hi): (f64, f64), joint: usize| {
        rows.iter()
            .filter(|r| r.freq_hz > lo && r.freq_hz < hi)
            .map(|r| (quantity(r, joint), r.freq_hz))
            .fold((0.0, f64::NAN), |m, x| if x.0 > m.0 { x } else { m })
    };
    let mut out = Vec::new();
    let q2 = ua.first().map(|r| r.q2_rad).unwrap_or(0.0);
    for mode in 0..2 {
        for joint in [1, 2, 0] {
            let (pu, fu) = peak(ua, band(ua_natural_hz, mode + 1), joint);
            let (pf, ff) = peak(fa, band(fa_natural_hz, mode), joint);
            out.push(PeakReductionRow {
                q2_rad: q2,
                active_mode: mode + 1,
                joint,
                peak_underactuated: pu,
                freq_underactuated_hz: fu,
                peak_fully_actuated: pf,
                freq_fully_actuated_hz: ff,
                reduction: 1.0 - pu / pf,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planar::{ArmParams, PlanarLink};

    #[test]
    fn eq_53_energy_conserved_in_free_undamped_motion() {
        // Soft springs so the motion is large and every nonlinear term works.
        let arm = PlanarArm::new(
            ArmParams::default().underactuated().unwrap().links().to_vec(),
            vec![5.0, 3.0, 2.0],
            9.81,
        )
        .unwrap();
        let q_rest = vec![0.0, 0.0, 0.0];
        let energy = |y: &OdeState| {
            let q = [y[0], y[1], y[2]];
            let qd = [y[3], y[4], y[5]];
            let springs: f64 = (0..3).map(|i| 0.5 * arm.stiffness_n_m_per_rad()[i] * q[i] * q[i]).sum();
            arm.kinetic_energy_j(&q, &qd) + arm.gravity_energy_j(&q) + springs
        };
        let sys = ArmOde {
            arm: &arm,
            spring_n_m_per_rad: arm.stiffness_n_m_per_rad().to_vec(),
            q_rest,
            damping: DMatrix::zeros(3, 3),
            torque: Box::new(|_, _| DVector::zeros(3)),
        };
        let y0 = OdeState::from_vec(vec![0.5, -1.0, 0.8, 1.0, -2.0, 3.0]);
        let e0 = energy(&y0);
        let (_, ys) = integrate(sys, 0.0, 3.0, y0, Some(0.05), 1e-11).unwrap();
        let swing = ys.iter().map(|y| y[2].abs()).fold(0.0, f64::max);
        assert!(swing > 0.5, "the passive joint moves: {swing}");
        for y in &ys {
            assert!(
                (energy(y) - e0).abs() < 1e-7 * e0.abs().max(1.0),
                "{} vs {e0}",
                energy(y)
            );
        }
        // A general arm with l3 != 0 conserves it too.
        let links = vec![
            PlanarLink {
                mass_kg: 2.0,
                length_m: 0.6,
                com_m: 0.2,
                inertia_cm_kg_m2: 0.05,
            },
            PlanarLink {
                mass_kg: 0.7,
                length_m: 0.3,
                com_m: 0.1,
                inertia_cm_kg_m2: 0.01,
            },
        ];
        let arm2 = PlanarArm::new(links, vec![1.0, 1.0], 9.81).unwrap();
        let sys = ArmOde {
            arm: &arm2,
            spring_n_m_per_rad: vec![1.0, 1.0],
            q_rest: vec![0.0, 0.0],
            damping: DMatrix::zeros(2, 2),
            torque: Box::new(|_, _| DVector::zeros(2)),
        };
        let e2 = |y: &OdeState| {
            let (q, qd) = ([y[0], y[1]], [y[2], y[3]]);
            arm2.kinetic_energy_j(&q, &qd) + arm2.gravity_energy_j(&q) + 0.5 * (q[0] * q[0] + q[1] * q[1])
        };
        let y0 = OdeState::from_vec(vec![1.0, 2.0, 0.0, -3.0]);
        let e0 = e2(&y0);
        let (_, ys) = integrate(sys, 0.0, 3.0, y0, Some(0.05), 1e-11).unwrap();
        assert!(ys.iter().all(|y| (e2(y) - e0).abs() < 1e-7 * e0.abs().max(1.0)));
    }

    #[test]
    fn ode_response_matches_linear_response_off_the_passive_resonance() {
        let p = ArmParams::default();
        let params = SweepParams::default();
        for (arm, q0) in [
            (p.underactuated().unwrap(), vec![0.0, 0.0, 0.0]),
            (p.fully_actuated().unwrap(), vec![0.0, 90f64.to_radians()]),
        ] {
            let model = LinearModel::new(&arm, &q0, &params).unwrap();
            for f in [4.0, 12.0, 30.0] {
                let (lin, lin_ee) = linear_response(&model, f).unwrap();
                let (ode, ode_ee) = nonlinear_response(&arm, &q0, &model, f, &params).unwrap();
                for i in 0..2 {
                    assert!(
                        (ode[i] - lin[i]).abs() < 0.02 * lin[i],
                        "{f} Hz q{}: {} vs {}",
                        i + 1,
                        ode[i],
                        lin[i]
                    );
                }
                assert!((ode_ee - lin_ee).abs() < 0.02 * lin_ee);
            }
        }
    }

    #[test]
    fn bad_sweep_input_names_the_field() {
        let arm = ArmParams::default().fully_actuated().unwrap();
        let q0 = [0.0, 0.0];
        let run = |p: SweepParams| sweep(ArmSystem::FullyActuated, &arm, &q0, &p).unwrap_err().to_string();
        assert!(run(SweepParams {
            points: 0,
            ..Default::default()
        })
        .contains("points"));
        assert!(run(SweepParams {
            freq_start_hz: 10.0,
            freq_stop_hz: 5.0,
            ..Default::default()
        })
        .contains("freq_stop_hz"));
        assert!(run(SweepParams {
            freq_start_hz: 0.0,
            ..Default::default()
        })
        .contains("freq_start_hz"));
        assert!(run(SweepParams {
            damping_ratio: -0.1,
            ..Default::default()
        })
        .contains("damping_ratio"));
        let bad_q0 = sweep(ArmSystem::FullyActuated, &arm, &[0.0], &SweepParams::default()).unwrap_err();
        assert!(bad_q0.to_string().contains("q0"));
    }
}
