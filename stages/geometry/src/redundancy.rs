//! Redundant task poses (thesis ch. 3): a task fixes the tool position and
//! spindle axis; the rotation theta about the tool z axis is free. The tool
//! target is `world_from_tool = world_from_task * Rz(theta)`.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Tool target of a task frame rotated by `theta_rad` about its z (spindle) axis.
pub fn tool_target(world_from_task: &Isometry3<f64>, theta_rad: f64) -> Isometry3<f64> {
    world_from_task
        * Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta_rad),
        )
}

/// Angles `centre + k * step` for k = -n..=n (a window of +-n steps about the last optimum, thesis Table 2).
pub fn window(centre_rad: f64, step_rad: f64, n: usize) -> Vec<f64> {
    let n = n as i64;
    (-n..=n).map(|k| centre_rad + k as f64 * step_rad).collect()
}

/// Angles from `start` to `end` (inclusive when it falls on the grid) by `step` (> 0).
pub fn sweep(start_rad: f64, end_rad: f64, step_rad: f64) -> Vec<f64> {
    if step_rad.is_nan() || step_rad <= 0.0 || start_rad.is_nan() || end_rad.is_nan() || end_rad < start_rad {
        return vec![start_rad];
    }
    let n = ((end_rad - start_rad) / step_rad + 1e-9).floor() as usize;
    (0..=n).map(|k| start_rad + k as f64 * step_rad).collect()
}

/// Task frame from a position (mm) and Cardan angles (deg) read as R = Rz(z) Ry(y) Rx(x) (fixed axes x, then y, then z).
pub fn task_from_mm_cardan_deg(position_mm: [f64; 3], cardan_xyz_deg: [f64; 3]) -> Isometry3<f64> {
    crate::model::pose_from_mm_rpy_deg(position_mm, cardan_xyz_deg)
}
