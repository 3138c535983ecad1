//! Motion laws and sampled joint trajectories (thesis 3.3.2 eq. 10-11, 3.6.1
//! eq. 20-21, 3.6.2).
//!
//! A move between two joint vectors is timed by its slowest joint. The cubic
//! law `q(s) = q_A + dq (3 s^2 - 2 s^3)` with zero end velocities peaks at 1.5x
//! its mean speed, so its time is `T = c_v |dq| / qdot_max` with `c_v = 1.5`
//! (eq. 10). The trapezoidal law adds an acceleration limit and is time-optimal
//! for a rest-to-rest move under both limits. Every other joint is slowed to
//! the slowest joint's time. Moves through via points either stop at each
//! (every segment under the law: never faster than the direct move) or run
//! on one clamped cubic spline (zero velocity at both ends), uniformly
//! time-scaled until the fastest joint just reaches its speed limit (3.6.2),
//! whose peak-to-mean speed ratio can fall below the cubic law's 1.5.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Velocity coefficient of the cubic law (eq. 10): peak speed / mean speed.
pub const CUBIC_VELOCITY_COEFFICIENT: f64 = 1.5;

/// Which rest-to-rest law times a joint move.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize, JsonSchema, Default)]
#[serde(rename_all = "snake_case")]
pub enum MotionLaw {
    /// Cubic polynomial with zero end velocities (eq. 20-21), `c_v = 1.5`.
    #[default]
    Cubic,
    /// Trapezoidal velocity profile with per-joint speed and acceleration limits.
    Trapezoidal,
}

/// Speed and acceleration limits of the joints, rad/s and rad/s^2.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLimits {
    /// Maximum speed per joint, rad/s.
    pub qdot_max_rad_s: Vec<f64>,
    /// Maximum acceleration per joint, rad/s^2 (used by the trapezoidal law).
    pub qddot_max_rad_s2: Vec<f64>,
}

/// Time one joint needs for a rest-to-rest move of `dq_rad` under `law`.
pub fn joint_time_s(law: MotionLaw, dq_rad: f64, qdot_max: f64, qddot_max: f64) -> f64 {
    let dq = dq_rad.abs();
    match law {
        MotionLaw::Cubic => CUBIC_VELOCITY_COEFFICIENT * dq / qdot_max,
        MotionLaw::Trapezoidal => {
            if dq * qddot_max >= qdot_max * qdot_max {
                dq / qdot_max + qdot_max / qddot_max
            } else {
                2.0 * (dq / qddot_max).sqrt()
            }
        }
    }
}

/// Time of a rest-to-rest move over joints `joints` (indices), slowest joint
/// (eq. 10 with `joints = 0..3`, the full move with `0..n`).
pub fn move_time_s(
    law: MotionLaw,
    limits: &JointLimits,
    q_from: &[f64],
    q_to: &[f64],
    joints: std::ops::Range<usize>,
) -> f64 {
    joints
        .map(|j| {
            joint_time_s(
                law,
                q_to[j] - q_from[j],
                limits.qdot_max_rad_s[j],
                limits.qddot_max_rad_s2[j],
            )
        })
        .fold(0.0, f64::max)
}

/// One piece of one joint's profile between two knots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Piece {
    /// Cubic Hermite from `q0` to `q1` with end velocities `v0`, `v1` (rad/s).
    Hermite {
        /// Start position, rad.
        q0: f64,
        /// End position, rad.
        q1: f64,
        /// Start velocity, rad/s.
        v0: f64,
        /// End velocity, rad/s.
        v1: f64,
    },
    /// Rest-to-rest trapezoid from `q0` to `q1` with cruise speed `v_rad_s`.
    Trapezoid {
        /// Start position, rad.
        q0: f64,
        /// End position, rad.
        q1: f64,
        /// Cruise speed magnitude, rad/s.
        v_rad_s: f64,
    },
}

impl Piece {
    fn eval(&self, tau_s: f64, h_s: f64) -> f64 {
        match *self {
            Piece::Hermite { q0, q1, v0, v1 } => {
                if h_s <= 0.0 {
                    return q1;
                }
                let s = (tau_s / h_s).clamp(0.0, 1.0);
                let s2 = s * s;
                let s3 = s2 * s;
                (2.0 * s3 - 3.0 * s2 + 1.0) * q0
                    + (s3 - 2.0 * s2 + s) * h_s * v0
                    + (-2.0 * s3 + 3.0 * s2) * q1
                    + (s3 - s2) * h_s * v1
            }
            Piece::Trapezoid { q0, q1, v_rad_s } => {
                let dq = q1 - q0;
                if h_s <= 0.0 || dq == 0.0 || v_rad_s <= 0.0 {
                    return if tau_s >= h_s { q1 } else { q0 };
                }
                let sign = dq.signum();
                let dist = dq.abs();
                // Ramp time from the cruise speed: dist = v (h - t_a).
                let t_a = (h_s - dist / v_rad_s).clamp(0.0, h_s / 2.0);
                let a = if t_a > 0.0 { v_rad_s / t_a } else { f64::INFINITY };
                let t = tau_s.clamp(0.0, h_s);
                let x = if t < t_a {
                    0.5 * a * t * t
                } else if t <= h_s - t_a {
                    0.5 * v_rad_s * t_a + v_rad_s * (t - t_a)
                } else {
                    let r = h_s - t;
                    dist - 0.5 * a * r * r
                };
                q0 + sign * x.min(dist)
            }
        }
    }

    /// Where the speed vanishes inside the piece (normalised time in (0, 1)):
    /// the ends of its monotone stretches. A trapezoid is monotone.
    fn turning_points(&self, h_s: f64) -> [Option<f64>; 2] {
        let Piece::Hermite { q0, q1, v0, v1 } = *self else {
            return [None, None];
        };
        if h_s <= 0.0 {
            return [None, None];
        }
        // qdot(s) h = a s^2 + b s + c, as in `peak_speed`.
        let a = 6.0 * (q0 - q1) + 3.0 * h_s * (v0 + v1);
        let b = 6.0 * (q1 - q0) - h_s * (4.0 * v0 + 2.0 * v1);
        let c = h_s * v0;
        let inside = |s: f64| (s > 0.0 && s < 1.0).then_some(s);
        if a == 0.0 {
            return [if b == 0.0 { None } else { inside(-c / b) }, None];
        }
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            return [None, None];
        }
        let r = disc.sqrt();
        [inside((-b - r) / (2.0 * a)), inside((-b + r) / (2.0 * a))]
    }

    /// Total variation of the position over local times `[tau0, tau1]`: the
    /// path length the joint travels (sum of the monotone stretches' spans).
    fn variation(&self, tau0: f64, tau1: f64, h_s: f64) -> f64 {
        let (q_a, q_b) = (self.eval(tau0, h_s), self.eval(tau1, h_s));
        let mut total = 0.0;
        let mut prev = q_a;
        // At most two turning points: sorted in place, no allocation (the
        // certified checks call this a dozen times per configuration).
        let mut turns = [0.0; 2];
        let mut n = 0;
        for t in self.turning_points(h_s).into_iter().flatten().map(|s| s * h_s) {
            if t > tau0 && t < tau1 {
                turns[n] = t;
                n += 1;
            }
        }
        if n == 2 && turns[1].total_cmp(&turns[0]).is_lt() {
            turns.swap(0, 1);
        }
        for &t in &turns[..n] {
            let q = self.eval(t, h_s);
            total += (q - prev).abs();
            prev = q;
        }
        total + (q_b - prev).abs()
    }

    /// Smallest and largest position of the piece.
    fn range(&self, h_s: f64) -> (f64, f64) {
        let ends = [self.eval(0.0, h_s), self.eval(h_s, h_s)];
        self.turning_points(h_s)
            .into_iter()
            .flatten()
            .map(|s| self.eval(s * h_s, h_s))
            .chain(ends)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| (lo.min(q), hi.max(q)))
    }

    fn peak_speed(&self, h_s: f64) -> f64 {
        match *self {
            Piece::Hermite { q0, q1, v0, v1 } => {
                if h_s <= 0.0 {
                    return 0.0;
                }
                // qdot(s) h = a s^2 + b s + c, a quadratic in s in [0, 1].
                let a = 6.0 * (q0 - q1) + 3.0 * h_s * (v0 + v1);
                let b = 6.0 * (q1 - q0) - h_s * (4.0 * v0 + 2.0 * v1);
                let c = h_s * v0;
                let f = |s: f64| ((a * s + b) * s + c).abs() / h_s;
                let mut best = f(0.0).max(f(1.0));
                if a != 0.0 {
                    let s = -b / (2.0 * a);
                    if (0.0..=1.0).contains(&s) {
                        best = best.max(f(s));
                    }
                }
                best
            }
            Piece::Trapezoid { v_rad_s, .. } => v_rad_s,
        }
    }
}

/// One joint's profile: pieces between its own knot times.
#[derive(Debug, Clone, PartialEq)]
pub struct JointProfile {
    /// Knot times, s, from 0 to the duration (at least two).
    pub knots_s: Vec<f64>,
    /// `pieces[k]` runs between knots `k` and `k + 1`.
    pub pieces: Vec<Piece>,
}

impl JointProfile {
    fn eval(&self, t_s: f64) -> f64 {
        let n = self.pieces.len();
        let t = t_s.clamp(0.0, self.knots_s[n]);
        let k = self.knots_s[1..n].partition_point(|&x| x <= t);
        self.pieces[k].eval(t - self.knots_s[k], self.knots_s[k + 1] - self.knots_s[k])
    }

    fn peak_speed(&self) -> f64 {
        self.pieces
            .iter()
            .enumerate()
            .map(|(k, p)| p.peak_speed(self.knots_s[k + 1] - self.knots_s[k]))
            .fold(0.0, f64::max)
    }

    /// Path length of the joint between times `t0 <= t1` (total variation).
    fn variation(&self, t0: f64, t1: f64) -> f64 {
        let n = self.pieces.len();
        let end = self.knots_s[n];
        let (t0, t1) = (t0.clamp(0.0, end), t1.clamp(0.0, end));
        let first = self.knots_s[1..n].partition_point(|&x| x <= t0);
        let mut total = 0.0;
        for k in first..n {
            let (a, b) = (self.knots_s[k], self.knots_s[k + 1]);
            if a >= t1 {
                break;
            }
            total += self.pieces[k].variation(t0.max(a) - a, t1.min(b) - a, b - a);
        }
        total
    }
}

/// A joint trajectory: one profile per joint, all of the same duration.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Profiles, one per joint.
    pub joints: Vec<JointProfile>,
}

impl Trajectory {
    /// Total duration, s.
    pub fn duration_s(&self) -> f64 {
        self.joints.first().map_or(0.0, |j| *j.knots_s.last().unwrap_or(&0.0))
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Joint positions at time `t_s` (clamped to the duration), written into `out`.
    pub fn eval_into(&self, t_s: f64, out: &mut [f64]) {
        for (o, j) in out.iter_mut().zip(&self.joints) {
            *o = j.eval(t_s);
        }
    }

    /// Joint positions at time `t_s`.
    pub fn eval(&self, t_s: f64) -> Vec<f64> {
        let mut q = vec![0.0; self.dof()];
        self.eval_into(t_s, &mut q);
        q
    }

    /// Largest ratio of joint speed to its limit over the whole trajectory.
    pub fn peak_speed_ratio(&self, qdot_max_rad_s: &[f64]) -> f64 {
        self.joints
            .iter()
            .zip(qdot_max_rad_s)
            .map(|(j, v)| j.peak_speed() / v)
            .fold(0.0, f64::max)
    }

    /// Path length of each joint between times `t0 <= t1` (total
    /// variation: what a joint-motion bound needs on a curved joint path),
    /// written into `out`.
    pub fn variation_into(&self, t0: f64, t1: f64, out: &mut [f64]) {
        for (o, j) in out.iter_mut().zip(&self.joints) {
            *o = j.variation(t0, t1);
        }
    }

    /// Peak speed of each joint over the whole trajectory, rad/s.
    pub fn peak_speeds(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.peak_speed()).collect()
    }

    /// Whether every joint stays within `[q_min - tol, q_max + tol]` over
    /// the whole trajectory (every piece's extremes, not samples).
    pub fn within(&self, q_min: &[f64], q_max: &[f64], tol: f64) -> bool {
        self.joints.iter().enumerate().all(|(j, p)| {
            p.pieces.iter().enumerate().all(|(k, piece)| {
                let (lo, hi) = piece.range(p.knots_s[k + 1] - p.knots_s[k]);
                lo >= q_min[j] - tol && hi <= q_max[j] + tol
            })
        })
    }

    /// Samples `(t_s, q)` at a fixed period, always including both ends.
    pub fn sample(&self, period_s: f64) -> Vec<(f64, Vec<f64>)> {
        let d = self.duration_s();
        let n = ((d / period_s).ceil() as usize).max(1);
        (0..=n)
            .map(|i| {
                let t = d * i as f64 / n as f64;
                (t, self.eval(t))
            })
            .collect()
    }

    /// Sample count such that no joint moves more than `max_step_rad` between
    /// consecutive samples (a bound from the peak speeds).
    pub fn samples_for_step(&self, max_step_rad: f64) -> usize {
        let worst = self.joints.iter().map(|j| j.peak_speed()).fold(0.0, f64::max);
        ((worst * self.duration_s() / max_step_rad).ceil() as usize).max(1)
    }

    /// Makes this trajectory equal to `other`, reusing its buffers (a
    /// search keeping its last blocked motion copies one per blocked check).
    pub fn copy_from(&mut self, other: &Trajectory) {
        self.joints.truncate(other.joints.len());
        for (j, o) in self.joints.iter_mut().zip(&other.joints) {
            j.knots_s.clear();
            j.knots_s.extend_from_slice(&o.knots_s);
            j.pieces.clear();
            j.pieces.extend_from_slice(&o.pieces);
        }
        let have = self.joints.len();
        self.joints.extend_from_slice(&other.joints[have..]);
    }

    /// This trajectory followed by `next`, which must start where this one ends.
    pub fn then(mut self, next: &Trajectory) -> Trajectory {
        let d = self.duration_s();
        for (j, n) in self.joints.iter_mut().zip(&next.joints) {
            j.knots_s.extend(n.knots_s[1..].iter().map(|t| t + d));
            j.pieces.extend_from_slice(&n.pieces);
        }
        self
    }
}

/// Rest-to-rest profile of one joint under `law` lasting `duration_s`.
pub fn law_profile(law: MotionLaw, q0: f64, q1: f64, duration_s: f64, qddot_max: f64) -> JointProfile {
    JointProfile {
        knots_s: vec![0.0, duration_s],
        pieces: vec![law_piece(law, q0, q1, duration_s, qddot_max)],
    }
}

/// The one piece of [`law_profile`].
fn law_piece(law: MotionLaw, q0: f64, q1: f64, duration_s: f64, qddot_max: f64) -> Piece {
    match law {
        MotionLaw::Cubic => Piece::Hermite {
            q0,
            q1,
            v0: 0.0,
            v1: 0.0,
        },
        MotionLaw::Trapezoidal => Piece::Trapezoid {
            q0,
            q1,
            v_rad_s: trapezoid_cruise((q1 - q0).abs(), duration_s, qddot_max),
        },
    }
}

/// Profile of one joint stopping at every waypoint, with given segment times.
pub fn stop_and_go_profile(law: MotionLaw, q: &[f64], seg_s: &[f64], qddot_max: f64) -> JointProfile {
    let mut knots = Vec::with_capacity(seg_s.len() + 1);
    knots.push(0.0);
    let mut pieces = Vec::with_capacity(seg_s.len());
    for (k, h) in seg_s.iter().enumerate() {
        knots.push(knots[k] + h);
        pieces.push(law_piece(law, q[k], q[k + 1], *h, qddot_max));
    }
    JointProfile { knots_s: knots, pieces }
}

/// Moves through `waypoints` stopping at each, every segment a rest-to-rest
/// move under `law` timed by its slowest joint (the direct move's law, per
/// segment): never faster than the direct move between the same ends.
pub fn stop_at_waypoints(law: MotionLaw, limits: &JointLimits, waypoints: &[Vec<f64>]) -> Trajectory {
    let dof = waypoints[0].len();
    let seg: Vec<f64> = waypoints
        .windows(2)
        .map(|w| move_time_s(law, limits, &w[0], &w[1], 0..dof))
        .collect();
    Trajectory {
        joints: (0..dof)
            .map(|j| {
                let q: Vec<f64> = waypoints.iter().map(|w| w[j]).collect();
                stop_and_go_profile(law, &q, &seg, limits.qddot_max_rad_s2[j])
            })
            .collect(),
    }
}

/// Rest-to-rest move from `q_from` to `q_to`, timed by its slowest joint.
pub fn point_to_point(law: MotionLaw, limits: &JointLimits, q_from: &[f64], q_to: &[f64]) -> Trajectory {
    let n = q_from.len();
    let t = move_time_s(law, limits, q_from, q_to, 0..n);
    Trajectory {
        joints: (0..n)
            .map(|j| law_profile(law, q_from[j], q_to[j], t, limits.qddot_max_rad_s2[j]))
            .collect(),
    }
}

/// Cruise speed that covers `dist` in `t` with acceleration `a` (the slower,
/// synchronised joints of a trapezoidal move).
fn trapezoid_cruise(dist: f64, t: f64, a: f64) -> f64 {
    if dist == 0.0 || t <= 0.0 {
        return 0.0;
    }
    let disc = (a * t).powi(2) - 4.0 * a * dist;
    if disc <= 0.0 {
        a * t / 2.0
    } else {
        (a * t - disc.sqrt()) / 2.0
    }
}

/// Clamped cubic spline through `waypoints` (zero velocity at both ends),
/// uniformly time-scaled so that the fastest joint just reaches its limit
/// (3.6.2). With two waypoints this is exactly the cubic law.
pub fn spline_through(limits: &JointLimits, waypoints: &[Vec<f64>]) -> Trajectory {
    let n_seg = waypoints.len() - 1;
    let dof = waypoints[0].len();
    // Initial segment durations: the cubic-law time of each segment; a floor
    // keeps repeated via points from producing zero-length segments.
    let mut h: Vec<f64> = (0..n_seg)
        .map(|k| move_time_s(MotionLaw::Cubic, limits, &waypoints[k], &waypoints[k + 1], 0..dof).max(1e-6))
        .collect();
    let traj = spline_profiles(waypoints, &h);
    let ratio = traj.peak_speed_ratio(&limits.qdot_max_rad_s);
    if ratio > 0.0 {
        // Uniform time scaling by `ratio` divides every speed by `ratio`.
        for hk in h.iter_mut() {
            *hk *= ratio;
        }
        return spline_profiles(waypoints, &h);
    }
    traj
}

fn spline_profiles(waypoints: &[Vec<f64>], h: &[f64]) -> Trajectory {
    let mut knots = vec![0.0];
    for hk in h {
        knots.push(knots.last().unwrap() + hk);
    }
    let dof = waypoints[0].len();
    let joints = (0..dof)
        .map(|j| {
            let q: Vec<f64> = waypoints.iter().map(|w| w[j]).collect();
            let v = clamped_velocities(&q, h);
            JointProfile {
                knots_s: knots.clone(),
                pieces: (0..h.len())
                    .map(|k| Piece::Hermite {
                        q0: q[k],
                        q1: q[k + 1],
                        v0: v[k],
                        v1: v[k + 1],
                    })
                    .collect(),
            }
        })
        .collect();
    Trajectory { joints }
}

/// Knot velocities of the C2 cubic spline through `q` with durations `h` and
/// zero end velocities (tridiagonal system, Thomas algorithm).
fn clamped_velocities(q: &[f64], h: &[f64]) -> Vec<f64> {
    let n = q.len();
    let mut v = vec![0.0; n];
    if n <= 2 {
        return v;
    }
    let m = n - 2;
    // Continuity of acceleration at interior knot i (1..n-1):
    // h_i v_{i-1} + 2 (h_{i-1} + h_i) v_i + h_{i-1} v_{i+1}
    //   = 3 [h_{i-1} (q_{i+1}-q_i)/h_i + h_i (q_i - q_{i-1})/h_{i-1}]
    let mut a = vec![0.0; m];
    let mut b = vec![0.0; m];
    let mut c = vec![0.0; m];
    let mut d = vec![0.0; m];
    for r in 0..m {
        let i = r + 1;
        a[r] = h[i];
        b[r] = 2.0 * (h[i - 1] + h[i]);
        c[r] = h[i - 1];
        d[r] = 3.0 * (h[i - 1] * (q[i + 1] - q[i]) / h[i] + h[i] * (q[i] - q[i - 1]) / h[i - 1]);
    }
    for r in 1..m {
        let w = a[r] / b[r - 1];
        b[r] -= w * c[r - 1];
        d[r] -= w * d[r - 1];
    }
    v[m] = d[m - 1] / b[m - 1];
    for r in (0..m - 1).rev() {
        v[r + 1] = (d[r] - c[r] * v[r + 2]) / b[r];
    }
    v
}

#[cfg(test)]
mod tests;
