//! Repulsion from the nearest collision point (thesis 3.5, eq. 12-19, Table 6).
//!
//! For each joint i of the set I, the obstacle point O_b is expressed in the
//! frame that turns with joint i (origin on its axis, z = the axis, x along
//! the link): `delta_theta_i = atan(d_i / |x|)` (or `|y|` for links that spread
//! over the y-z plane, Table 6 joints 3 and 5), capped by the corrective
//! function of eq. 16, signed by `s_i = -sgn(x y)`, scaled by the joint-limit
//! factor `g_i` (eq. 17-18) and by the compensation `f_s` (eq. 19):
//! `dq_i = s_i delta_theta_i g_i f_s`, `q_s = q_0 + dq` (eq. 12-13).
//! The anthropomorphic special cases of 3.5.1 are applied when enabled:
//! no joint-3 motion for an object behind the arm, `s_4` signed by `q_5`, no
//! joint-4/5 motion for an object behind the wrist.

use nalgebra::{Isometry3, Point3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Repulsion parameters of one joint.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RepulsionJoint {
    /// Target distance increase d_i, m (0 locks the joint).
    pub d_m: f64,
    /// Cap delta_theta_max of eq. 16, rad.
    pub dtheta_max_rad: f64,
    /// Use the y coordinate in eq. 15 (links spreading over the y-z plane).
    pub use_y: bool,
}

/// Repulsion parameters of the arm (joint 6 is never moved, 3.5.1).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RepulsionParams {
    /// One entry per moved joint, from joint 1.
    pub joints: Vec<RepulsionJoint>,
    /// Apply the special cases of 3.5.1 for joints 2-3 and 4-5.
    pub anthropomorphic_cases: bool,
}

impl RepulsionParams {
    /// Table 6 (KUKA KR180 R2500): joints 1-5, dtheta_max = 4 deg, y for 3 and 5,
    /// with a common distance `d_m`.
    pub fn table_6(d_m: f64) -> Self {
        let j = |use_y| RepulsionJoint {
            d_m,
            dtheta_max_rad: 4f64.to_radians(),
            use_y,
        };
        Self {
            joints: vec![j(false), j(false), j(true), j(false), j(true)],
            anthropomorphic_cases: true,
        }
    }

    /// The same parameters with every d_i replaced by `d_m` (the Nelder-Mead
    /// variable of 3.6.3), keeping locked joints locked.
    pub fn with_distance(&self, d_m: f64) -> Self {
        let mut p = self.clone();
        for j in &mut p.joints {
            if j.d_m != 0.0 {
                j.d_m = d_m;
            }
        }
        p
    }
}

/// Eq. 16: the corrected amplitude (angles in rad, the formula in deg).
pub fn corrected_amplitude(dtheta_rad: f64, dtheta_max_rad: f64) -> f64 {
    if dtheta_rad <= dtheta_max_rad {
        dtheta_rad
    } else {
        let (t, m) = (dtheta_rad.to_degrees(), dtheta_max_rad.to_degrees());
        (m * (90.0 - t) / (90.0 - m)).max(0.0).to_radians()
    }
}

/// Eq. 17-18: joint-limit scaling in [0, 2].
pub fn limit_scaling(q0: f64, q_min: f64, q_max: f64, s: f64) -> f64 {
    let qm = (q_min + q_max) / 2.0;
    let k = ((q0 - qm) / (q_max - qm)).clamp(-1.0, 1.0);
    // |k| sgn(q0 - qm) = k: moving towards the nearer stop shrinks the step,
    // moving away from it enlarges it.
    if s >= 0.0 {
        1.0 - k
    } else {
        1.0 + k
    }
}

/// Eq. 12-19: the safe configuration `q_s = q_0 + dq` moving away from `obstacle_point`.
///
/// `joint_frames[i]` is the world pose of the frame turning with joint i
/// (z = its axis); `q_min`, `q_max` are the position limits, rad.
pub fn repulse(
    q0: &[f64],
    joint_frames: &[Isometry3<f64>],
    obstacle_point: &Point3<f64>,
    q_min: &[f64],
    q_max: &[f64],
    params: &RepulsionParams,
) -> Vec<f64> {
    let n = params.joints.len().min(joint_frames.len()).min(q0.len());
    let local: Vec<Point3<f64>> = joint_frames[..n]
        .iter()
        .map(|f| f.inverse_transform_point(obstacle_point))
        .collect();
    let mut s = vec![0.0; n];
    let mut amp = vec![0.0; n];
    for i in 0..n {
        let j = &params.joints[i];
        let (x, y) = (local[i].x, local[i].y);
        let lever = if j.use_y { y.abs() } else { x.abs() };
        if j.d_m <= 0.0 || lever < 1e-12 {
            continue;
        }
        amp[i] = corrected_amplitude((j.d_m / lever).atan(), j.dtheta_max_rad);
        s[i] = -(x * y).signum();
    }
    if params.anthropomorphic_cases && n >= 5 {
        // 3.5.1: an object behind the arm needs no joint-3 motion.
        let y2 = local[1].y;
        if (y2 < 0.0 && q0[2] >= 0.0) || (y2 > 0.0 && q0[2] <= 0.0) {
            amp[2] = 0.0;
        }
        s[3] = -(local[3].x * local[3].y * q0[4]).signum();
        // An object behind the wrist centre: wrist rotations are worthless.
        if local[4].y < 0.0 {
            amp[3] = 0.0;
            amp[4] = 0.0;
        }
    }
    let moved: Vec<usize> = (0..n).filter(|&i| amp[i] > 0.0 && s[i] != 0.0).collect();
    let g: Vec<f64> = (0..n).map(|i| limit_scaling(q0[i], q_min[i], q_max[i], s[i])).collect();
    let sum_g: f64 = moved.iter().map(|&i| g[i]).sum();
    let count = moved.len() as f64;
    let f_s = if sum_g >= count || sum_g <= 0.0 {
        1.0
    } else {
        count / sum_g
    };
    let mut q = q0.to_vec();
    for &i in &moved {
        q[i] = (q0[i] + s[i] * amp[i] * g[i] * f_s).clamp(q_min[i], q_max[i]);
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn eq_16_caps_large_rotations_and_vanishes_at_90_deg() {
        let m = 4f64.to_radians();
        assert_eq!(corrected_amplitude(2f64.to_radians(), m), 2f64.to_radians());
        assert!((corrected_amplitude(4.0001f64.to_radians(), m) - m).abs() < 1e-5);
        assert!(corrected_amplitude(90f64.to_radians(), m).abs() < 1e-12);
    }

    #[test]
    fn eq_17_scaling_is_zero_at_the_stop_and_two_leaving_it() {
        let (lo, hi) = (-125f64.to_radians(), 150f64.to_radians());
        assert!((limit_scaling(hi, lo, hi, 1.0)).abs() < 1e-12);
        assert!((limit_scaling(hi, lo, hi, -1.0) - 2.0).abs() < 1e-12);
        assert!((limit_scaling((lo + hi) / 2.0, lo, hi, 1.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn eq_15_rotation_increases_the_lateral_distance() {
        // A link along x turning about z; the point in the first quadrant.
        let frames = [Isometry3::identity()];
        let p = Point3::new(1.0, 0.2, 0.0);
        let params = RepulsionParams {
            joints: vec![RepulsionJoint {
                d_m: 0.01,
                dtheta_max_rad: 0.1,
                use_y: false,
            }],
            anthropomorphic_cases: false,
        };
        let q = repulse(&[0.0], &frames, &p, &[-3.0], &[3.0], &params);
        // Turning the frame by q moves the point to y' = -x sin q + y cos q.
        let rotated = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), q[0]).inverse() * p;
        assert!(rotated.y.abs() - p.y.abs() >= 0.0099, "{q:?} {rotated}");
    }
}
