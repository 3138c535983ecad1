//! Per-task compliance: the deburring force of a task as a wrench on the
//! tool, the deflection normal to the task surface, the compliance table row,
//! and the compliance-aware choice of the redundant tool angle (beyond the
//! thesis, which suggests it at the end of 5.3.2 but does not do it).
//!
//! The grinding wheel turns about the tool z axis (the spindle); the burr
//! pushes on the wheel at the equivalent radius R_eq (eq. 7) against the
//! wheel's surface speed with the force F of eq. 6. The spindle torque C is
//! internal to the tool, so the arm carries only F at the contact point.
//! Rotating the tool about its axis (the redundant angle theta) leaves that
//! world-frame wrench unchanged and changes only the arm configuration, so
//! each candidate theta (with its inverse-kinematics solution) is scored by
//! the deflection normal to the surface it would give.

use nalgebra::{Isometry3, Matrix6xX, Point3, Unit, Vector3};
use serde::{Deserialize, Serialize};

use crate::compliance::{deflection, ComplianceError, ComplianceParams, Deflection, JointStiffness, ScrewAxis, Wrench};
use crate::TaskId;

/// Sense of the wheel's rotation about the tool z axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Spin {
    /// Counter-clockwise seen from +z (right-handed about +z).
    PositiveZ,
    /// Clockwise seen from +z.
    NegativeZ,
}

/// The deburring force of a task as a wrench on the tool, world frame:
/// magnitude `force_n` at `equivalent_radius_m` from the spindle axis in the
/// tool-frame direction `contact_dir_tool` (projected on the tool x-y plane),
/// opposing the wheel's surface speed.
pub fn deburr_wrench(
    world_from_tool: &Isometry3<f64>,
    force_n: f64,
    equivalent_radius_m: f64,
    contact_dir_tool: &Vector3<f64>,
    spin: Spin,
) -> Result<Wrench, ComplianceError> {
    for (field, ok) in [
        ("force_n", force_n.is_finite() && force_n >= 0.0),
        (
            "equivalent_radius_m",
            equivalent_radius_m.is_finite() && equivalent_radius_m > 0.0,
        ),
        ("contact_dir_tool", contact_dir_tool.iter().all(|x| x.is_finite())),
    ] {
        if !ok {
            return Err(ComplianceError::BadLoad { field });
        }
    }
    let radial = Unit::try_new(Vector3::new(contact_dir_tool.x, contact_dir_tool.y, 0.0), 1e-12).ok_or(
        ComplianceError::NotFinite {
            field: "contact_dir_tool (no x-y component)",
        },
    )?;
    let surface_speed = Vector3::z().cross(&radial);
    let sign = match spin {
        Spin::PositiveZ => -1.0,
        Spin::NegativeZ => 1.0,
    };
    let point_tool = Point3::from(radial.into_inner() * equivalent_radius_m);
    Ok(Wrench::force_at(
        world_from_tool.rotation * (surface_speed * (sign * force_n)),
        world_from_tool * point_tool,
    ))
}

/// One configuration's compliance under a task's load: a row of
/// `compliance.parquet`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComplianceRow {
    /// Task.
    pub task_id: TaskId,
    /// Redundant tool angle of this configuration \[rad\].
    pub theta_rad: f64,
    /// Index of the inverse-kinematics solution (0 when given directly).
    pub solution: usize,
    /// Displacement dO_t of the force's point of application \[m\], world x.
    pub dx_m: f64,
    /// dO_t, world y \[m\].
    pub dy_m: f64,
    /// dO_t, world z \[m\].
    pub dz_m: f64,
    /// Component of dO_t along the surface normal \[m\] (positive = away from
    /// the surface, i.e. the tool backs off).
    pub normal_deflection_m: f64,
    /// |dO_t| \[m\].
    pub deflection_m: f64,
    /// Rotation of the end link \[rad\].
    pub rotation_rad: f64,
    /// "screw", "translation" or "rest".
    pub axis_kind: String,
    /// Axis (or translation) direction, world x; NaN at rest.
    pub axis_dir_x: f64,
    /// Axis direction, world y.
    pub axis_dir_y: f64,
    /// Axis direction, world z.
    pub axis_dir_z: f64,
    /// Point of the axis closest to the force's point of application, world
    /// x \[m\]; NaN unless a screw.
    pub axis_point_x_m: f64,
    /// Axis point, world y \[m\].
    pub axis_point_y_m: f64,
    /// Axis point, world z \[m\].
    pub axis_point_z_m: f64,
    /// Translation along the axis \[m\] (eq. 40); NaN unless a screw.
    pub axis_translation_m: f64,
    /// Pitch \[m/rad\]; NaN unless a screw.
    pub pitch_m_per_rad: f64,
    /// Condition number of the scaled Jacobian.
    pub jacobian_condition: f64,
}

/// Deflection of a configuration under a load, with its normal component.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskDeflection {
    /// The full result.
    pub deflection: Deflection,
    /// dO_t . n \[m\].
    pub normal_deflection_m: f64,
}

/// Deflection and its component along `surface_normal` (eq. 47 + 36-46).
pub fn task_deflection(
    jacobian: &Matrix6xX<f64>,
    reference_point_m: &Point3<f64>,
    stiffness: &JointStiffness,
    wrench: &Wrench,
    surface_normal: &Unit<Vector3<f64>>,
    params: &ComplianceParams,
) -> Result<TaskDeflection, ComplianceError> {
    let d = deflection(jacobian, reference_point_m, stiffness, wrench, params)?;
    let normal_deflection_m = d.application_displacement_m.dot(surface_normal);
    Ok(TaskDeflection {
        deflection: d,
        normal_deflection_m,
    })
}

impl ComplianceRow {
    /// The table row of a task deflection.
    pub fn new(task_id: TaskId, theta_rad: f64, solution: usize, t: &TaskDeflection) -> Self {
        let d = &t.deflection;
        let nan3 = [f64::NAN; 3];
        let (kind, dir, point, along, pitch) = match d.axis {
            ScrewAxis::Screw {
                direction,
                point_m,
                translation_m,
                ..
            } => (
                "screw",
                [direction.x, direction.y, direction.z],
                [point_m.x, point_m.y, point_m.z],
                translation_m,
                d.axis.pitch_m_per_rad().unwrap_or(f64::NAN),
            ),
            ScrewAxis::Translation { direction, .. } => (
                "translation",
                [direction.x, direction.y, direction.z],
                nan3,
                f64::NAN,
                f64::NAN,
            ),
            ScrewAxis::Rest => ("rest", nan3, nan3, f64::NAN, f64::NAN),
        };
        let u = d.application_displacement_m;
        Self {
            task_id,
            theta_rad,
            solution,
            dx_m: u.x,
            dy_m: u.y,
            dz_m: u.z,
            normal_deflection_m: t.normal_deflection_m,
            deflection_m: u.norm(),
            rotation_rad: d.rotation_rad.norm(),
            axis_kind: kind.to_string(),
            axis_dir_x: dir[0],
            axis_dir_y: dir[1],
            axis_dir_z: dir[2],
            axis_point_x_m: point[0],
            axis_point_y_m: point[1],
            axis_point_z_m: point[2],
            axis_translation_m: along,
            pitch_m_per_rad: pitch,
            jacobian_condition: d.jacobian_condition,
        }
    }
}

/// How the movement-cost and sequencing stages treat the normal deflection
/// when choosing a task's tool angle.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "mode", rename_all = "snake_case")]
pub enum DeflectionPolicy {
    /// Ignore compliance (the thesis).
    #[default]
    Ignore,
    /// Reject tool angles whose |normal deflection| exceeds the limit.
    Limit {
        /// Largest admissible |dO_t . n| \[m\].
        max_normal_m: f64,
    },
    /// Add weight * |normal deflection| to the movement time.
    Weigh {
        /// Seconds of movement time one metre of normal deflection costs.
        s_per_m: f64,
    },
}

impl DeflectionPolicy {
    /// Extra cost \[s\] of a tool angle with this normal deflection, or `None`
    /// when the angle is inadmissible. A configuration whose compliance could
    /// not be computed (singular) is inadmissible under `Limit` and `Weigh`.
    pub fn penalty_s(&self, normal_deflection_m: Option<f64>) -> Option<f64> {
        match (self, normal_deflection_m) {
            (DeflectionPolicy::Ignore, _) => Some(0.0),
            (_, None) => None,
            (DeflectionPolicy::Limit { max_normal_m }, Some(d)) => (d.abs() <= *max_normal_m).then_some(0.0),
            (DeflectionPolicy::Weigh { s_per_m }, Some(d)) => Some(s_per_m * d.abs()),
        }
    }
}

/// A candidate configuration for a task: its tool angle, IK solution index
/// and Jacobian at the tool point.
#[derive(Debug, Clone, PartialEq)]
pub struct AngleCandidate {
    /// Redundant tool angle \[rad\].
    pub theta_rad: f64,
    /// IK solution index.
    pub solution: usize,
    /// 6 x n geometric Jacobian of `tool_point_m`, world frame.
    pub jacobian: Matrix6xX<f64>,
    /// The tool point \[m\].
    pub tool_point_m: Point3<f64>,
}

/// Score of one candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct AngleScore {
    /// Redundant tool angle \[rad\].
    pub theta_rad: f64,
    /// IK solution index.
    pub solution: usize,
    /// Normal deflection \[m\], or the reason it could not be computed.
    pub normal_deflection_m: Result<f64, ComplianceError>,
}

/// Scores each candidate configuration of a task by the deflection normal to
/// the surface under the task's (world-frame, angle-independent) wrench.
///
/// # Performance
/// One 6 x n SVD per candidate.
pub fn score_angles(
    candidates: &[AngleCandidate],
    stiffness: &JointStiffness,
    wrench: &Wrench,
    surface_normal: &Unit<Vector3<f64>>,
    params: &ComplianceParams,
) -> Vec<AngleScore> {
    candidates
        .iter()
        .map(|c| AngleScore {
            theta_rad: c.theta_rad,
            solution: c.solution,
            normal_deflection_m: task_deflection(
                &c.jacobian,
                &c.tool_point_m,
                stiffness,
                wrench,
                surface_normal,
                params,
            )
            .map(|t| t.normal_deflection_m),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn eq_6_force_is_tangential_at_the_equivalent_radius() {
        let world_from_tool = Isometry3::from_parts(
            Translation3::new(0.4, 0.1, 0.3),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
        );
        let w = deburr_wrench(&world_from_tool, 20.0, 0.049, &Vector3::x(), Spin::PositiveZ).unwrap();
        let tool_z = world_from_tool.rotation * Vector3::z();
        let r = w.point_m - Point3::from(world_from_tool.translation.vector);
        assert!((r.norm() - 0.049).abs() < 1e-15);
        assert!((w.force_n.norm() - 20.0).abs() < 1e-12);
        assert!(w.force_n.dot(&tool_z).abs() < 1e-12 && w.force_n.dot(&r).abs() < 1e-12);
        // The burr brakes the wheel: its moment about the spindle opposes the spin.
        assert!(r.cross(&w.force_n).dot(&tool_z) < 0.0);
        assert!((r.cross(&w.force_n).dot(&tool_z) + 20.0 * 0.049).abs() < 1e-12);
        let back = deburr_wrench(&world_from_tool, 20.0, 0.049, &Vector3::x(), Spin::NegativeZ).unwrap();
        assert!((back.force_n + w.force_n).norm() < 1e-12);
        assert!(deburr_wrench(&world_from_tool, 20.0, 0.049, &Vector3::z(), Spin::PositiveZ).is_err());
        assert!(deburr_wrench(&world_from_tool, f64::NAN, 0.049, &Vector3::x(), Spin::PositiveZ).is_err());
    }

    #[test]
    fn deflection_policy_limits_or_weighs() {
        assert_eq!(DeflectionPolicy::Ignore.penalty_s(None), Some(0.0));
        let limit = DeflectionPolicy::Limit { max_normal_m: 1e-4 };
        assert_eq!(limit.penalty_s(Some(-5e-5)), Some(0.0));
        assert_eq!(limit.penalty_s(Some(2e-4)), None);
        assert_eq!(limit.penalty_s(None), None);
        let weigh = DeflectionPolicy::Weigh { s_per_m: 1000.0 };
        assert_eq!(weigh.penalty_s(Some(-2e-4)), Some(0.2));
        let parsed: DeflectionPolicy = serde_json::from_str(r#"{"mode": "limit", "max_normal_m": 0.0001}"#).unwrap();
        assert_eq!(parsed, limit);
        assert!(serde_json::from_str::<DeflectionPolicy>(r#"{"mode": "limit", "max": 1}"#).is_err());
    }
}
