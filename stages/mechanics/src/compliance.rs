//! Cartesian compliance of a serial arm and the Mozzi (instantaneous screw)
//! axis of its small deflection, thesis 5.3 (eq. 36-47).
//!
//! Joint deflections dq = K^-1 J^T W for a wrench W at a reference point, so
//! the small displacement of the end link is dx = J K^-1 J^T W (eq. 47), with
//! only the selected joints compliant (joints 1-3 by default, as in the
//! thesis). The displacement (translation d_P of the reference point,
//! rotation vector dtheta) is a twist; its Mozzi axis has the direction of
//! dtheta, passes through P + (dtheta x d_P) / |dtheta|^2 (eq. 43-44) and
//! translates by (dtheta . d_P) / |dtheta| along itself (eq. 40). A rotation
//! that is negligible against the translation is reported as a pure
//! translation instead of an axis at infinity.
//!
//! Works on a plain 6 x n geometric Jacobian in the world frame: rows 0-2 the
//! linear velocity of the reference point, rows 3-5 the angular velocity.

use nalgebra::{DVector, Matrix6xX, Point3, Unit, Vector3, Vector6};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Parameters of the compliance computation (`compliance` stage).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ComplianceParams {
    /// Compliant joints, 1-based (thesis: joints 1-3; the wrist is rigid).
    pub compliant_joints: Vec<usize>,
    /// Length \[m\] that makes the Jacobian's linear rows commensurate with its
    /// angular rows for the condition number, and sets the scale of the
    /// pure-translation test.
    pub characteristic_length_m: f64,
    /// Above this condition number of the scaled Jacobian the configuration
    /// is singular and no axis is reported.
    pub max_condition: f64,
    /// The rotation counts as zero when |dtheta| * characteristic_length_m is
    /// below this fraction of the translation.
    pub min_rotation_ratio: f64,
}

impl Default for ComplianceParams {
    fn default() -> Self {
        Self {
            compliant_joints: vec![1, 2, 3],
            characteristic_length_m: 0.5,
            max_condition: 1e6,
            min_rotation_ratio: 1e-9,
        }
    }
}

/// Errors of the compliance computation, naming the input at fault.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ComplianceError {
    /// The stiffness list does not have one entry per joint.
    #[error("stiffness_n_m_per_rad has {got} entries for a {joints}-joint jacobian")]
    StiffnessLength {
        /// Entries given.
        got: usize,
        /// Jacobian columns.
        joints: usize,
    },
    /// A compliant joint index is 0 or beyond the arm.
    #[error("compliant_joints: joint {joint} does not exist (arm has {joints} joints, 1-based)")]
    NoSuchJoint {
        /// Offending 1-based index.
        joint: usize,
        /// Number of joints.
        joints: usize,
    },
    /// A compliant joint has a non-positive or non-finite stiffness.
    #[error("stiffness_n_m_per_rad[{joint}] of compliant joint {joint_1based} must be finite and > 0 (got {value})", joint_1based = joint + 1)]
    BadStiffness {
        /// 0-based joint index.
        joint: usize,
        /// Its stiffness.
        value: f64,
    },
    /// A numeric input is NaN or infinite.
    #[error("{field} is not finite")]
    NotFinite {
        /// Offending input.
        field: &'static str,
    },
    /// A task load is invalid (negative or non-finite force, non-positive
    /// radius, contact direction without an x-y component).
    #[error("load field {field} is invalid")]
    BadLoad {
        /// Offending field.
        field: &'static str,
    },
    /// A parameter is out of range.
    #[error("parameter {field} must be > 0 (got {value})")]
    BadParameter {
        /// Offending parameter.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The configuration is singular: its axis would be meaningless.
    #[error("singular configuration: jacobian condition number {condition:.3e} exceeds max_condition {limit:.3e}")]
    Singular {
        /// Condition number of the scaled Jacobian.
        condition: f64,
        /// The limit it exceeds.
        limit: f64,
    },
}

/// A force and moment applied at a point, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrench {
    /// Force \[N\].
    pub force_n: Vector3<f64>,
    /// Pure moment \[N m\] added to the force's own moment.
    pub moment_n_m: Vector3<f64>,
    /// Point of application of the force \[m\].
    pub point_m: Point3<f64>,
}

impl Wrench {
    /// A pure force applied at a point.
    pub fn force_at(force_n: Vector3<f64>, point_m: Point3<f64>) -> Self {
        Self {
            force_n,
            moment_n_m: Vector3::zeros(),
            point_m,
        }
    }

    /// Moment of the wrench about `about_m`.
    pub fn moment_about(&self, about_m: &Point3<f64>) -> Vector3<f64> {
        self.moment_n_m + (self.point_m - about_m).cross(&self.force_n)
    }
}

/// The Mozzi (screw) axis of a small rigid displacement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScrewAxis {
    /// A rotation about, and translation along, a line.
    Screw {
        /// Unit direction of the axis (that of the rotation vector).
        direction: Unit<Vector3<f64>>,
        /// The point of the axis closest to the point the axis was asked
        /// about (the force's point of application in [`deflection`]) \[m\].
        point_m: Point3<f64>,
        /// Rotation about the axis \[rad\], > 0.
        rotation_rad: f64,
        /// Translation along the axis \[m\] (eq. 40), signed along `direction`.
        translation_m: f64,
    },
    /// No rotation: a pure translation (axis at infinity).
    Translation {
        /// Unit direction of the translation.
        direction: Unit<Vector3<f64>>,
        /// Its length \[m\].
        distance_m: f64,
    },
    /// No displacement at all.
    Rest,
}

impl ScrewAxis {
    /// Pitch \[m/rad\] = translation per unit rotation; `None` unless a screw.
    pub fn pitch_m_per_rad(&self) -> Option<f64> {
        match self {
            ScrewAxis::Screw {
                rotation_rad,
                translation_m,
                ..
            } => Some(translation_m / rotation_rad),
            _ => None,
        }
    }
}

/// The Mozzi axis of the small displacement with rotation `rotation_rad` and
/// translation `translation_m` of the point `point_m` (eq. 40-44); the axis
/// point returned is the one closest to `point_m`. `length_m` and
/// `min_rotation_ratio` decide when the rotation is negligible.
pub fn mozzi_axis(
    rotation_rad: &Vector3<f64>,
    translation_m: &Vector3<f64>,
    point_m: &Point3<f64>,
    length_m: f64,
    min_rotation_ratio: f64,
) -> ScrewAxis {
    let w = rotation_rad.norm();
    let d = translation_m.norm();
    if w * length_m <= min_rotation_ratio * d || w == 0.0 {
        return match Unit::try_new(*translation_m, 0.0) {
            Some(direction) => ScrewAxis::Translation {
                direction,
                distance_m: d,
            },
            None => ScrewAxis::Rest,
        };
    }
    let direction = Unit::new_unchecked(rotation_rad / w);
    ScrewAxis::Screw {
        direction,
        point_m: point_m + rotation_rad.cross(translation_m) / (w * w),
        rotation_rad: w,
        translation_m: direction.dot(translation_m),
    }
}

/// Joint stiffnesses of an arm, one per Jacobian column \[N m/rad\].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointStiffness {
    /// Stiffness of each joint \[N m/rad\]; only the compliant ones are used.
    pub stiffness_n_m_per_rad: Vec<f64>,
}

/// The small deflection of the end link under a wrench.
#[derive(Debug, Clone, PartialEq)]
pub struct Deflection {
    /// Joint deflections dq = K^-1 J^T W \[rad\] (zero for rigid joints).
    pub joint_deflection_rad: Vec<f64>,
    /// Translation of the Jacobian's reference point \[m\].
    pub reference_translation_m: Vector3<f64>,
    /// Rotation vector of the end link \[rad\].
    pub rotation_rad: Vector3<f64>,
    /// Displacement of the force's point of application dO_t \[m\].
    pub application_displacement_m: Vector3<f64>,
    /// The Mozzi axis, its point closest to the force's point of application.
    pub axis: ScrewAxis,
    /// Condition number of the Jacobian, linear rows divided by
    /// `characteristic_length_m`.
    pub jacobian_condition: f64,
}

/// Condition number (largest over smallest singular value) of the Jacobian
/// with its linear rows divided by `length_m`; infinite when rank deficient.
pub fn scaled_condition(jacobian: &Matrix6xX<f64>, length_m: f64) -> f64 {
    let mut scaled = jacobian.clone();
    for r in 0..3 {
        scaled.row_mut(r).scale_mut(1.0 / length_m);
    }
    let sv = scaled.singular_values();
    let max = sv.max();
    let min = sv.min();
    if min <= max * f64::EPSILON || min == 0.0 {
        f64::INFINITY
    } else {
        max / min
    }
}

fn check_params(params: &ComplianceParams) -> Result<(), ComplianceError> {
    for (field, value) in [
        ("characteristic_length_m", params.characteristic_length_m),
        ("max_condition", params.max_condition),
        ("min_rotation_ratio", params.min_rotation_ratio),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(ComplianceError::BadParameter { field, value });
        }
    }
    Ok(())
}

/// 0-based indices of the compliant joints, checked against the arm.
fn compliant_indices(
    params: &ComplianceParams,
    stiffness: &JointStiffness,
    joints: usize,
) -> Result<Vec<usize>, ComplianceError> {
    if stiffness.stiffness_n_m_per_rad.len() != joints {
        return Err(ComplianceError::StiffnessLength {
            got: stiffness.stiffness_n_m_per_rad.len(),
            joints,
        });
    }
    let mut out = Vec::with_capacity(params.compliant_joints.len());
    for &j in &params.compliant_joints {
        if j == 0 || j > joints {
            return Err(ComplianceError::NoSuchJoint { joint: j, joints });
        }
        let value = stiffness.stiffness_n_m_per_rad[j - 1];
        if !(value.is_finite() && value > 0.0) {
            return Err(ComplianceError::BadStiffness { joint: j - 1, value });
        }
        if !out.contains(&(j - 1)) {
            out.push(j - 1);
        }
    }
    Ok(out)
}

/// Cartesian compliance matrix J K^-1 J^T \[m/N, rad/(N m)\] of eq. 47 at the
/// Jacobian's reference point, only the compliant joints contributing.
pub fn cartesian_compliance(
    jacobian: &Matrix6xX<f64>,
    stiffness: &JointStiffness,
    params: &ComplianceParams,
) -> Result<nalgebra::Matrix6<f64>, ComplianceError> {
    let joints = compliant_indices(params, stiffness, jacobian.ncols())?;
    let mut c = nalgebra::Matrix6::zeros();
    for j in joints {
        let col: Vector6<f64> = jacobian.fixed_view::<6, 1>(0, j).into_owned();
        c += col * col.transpose() / stiffness.stiffness_n_m_per_rad[j];
    }
    Ok(c)
}

/// Deflection of the end link and its Mozzi axis under `wrench` (eq. 36-47).
/// `jacobian` is the 6 x n geometric Jacobian of `reference_point_m` in the
/// world frame. Refuses singular configurations (condition number above
/// `params.max_condition`).
///
/// # Performance
/// One SVD of the 6 x n Jacobian plus O(n) work.
pub fn deflection(
    jacobian: &Matrix6xX<f64>,
    reference_point_m: &Point3<f64>,
    stiffness: &JointStiffness,
    wrench: &Wrench,
    params: &ComplianceParams,
) -> Result<Deflection, ComplianceError> {
    check_params(params)?;
    if jacobian.iter().any(|x| !x.is_finite()) {
        return Err(ComplianceError::NotFinite { field: "jacobian" });
    }
    for (field, ok) in [
        ("reference_point_m", reference_point_m.iter().all(|x| x.is_finite())),
        ("force_n", wrench.force_n.iter().all(|x| x.is_finite())),
        ("moment_n_m", wrench.moment_n_m.iter().all(|x| x.is_finite())),
        ("point_m", wrench.point_m.iter().all(|x| x.is_finite())),
    ] {
        if !ok {
            return Err(ComplianceError::NotFinite { field });
        }
    }
    let joints = compliant_indices(params, stiffness, jacobian.ncols())?;
    let condition = scaled_condition(jacobian, params.characteristic_length_m);
    if condition > params.max_condition {
        return Err(ComplianceError::Singular {
            condition,
            limit: params.max_condition,
        });
    }
    let mut w = DVector::zeros(6);
    w.fixed_rows_mut::<3>(0).copy_from(&wrench.force_n);
    w.fixed_rows_mut::<3>(3)
        .copy_from(&wrench.moment_about(reference_point_m));
    let mut dq = DVector::zeros(jacobian.ncols());
    for j in joints {
        dq[j] = jacobian.column(j).dot(&w) / stiffness.stiffness_n_m_per_rad[j];
    }
    let dx = jacobian * &dq;
    let reference_translation_m = Vector3::new(dx[0], dx[1], dx[2]);
    let rotation_rad = Vector3::new(dx[3], dx[4], dx[5]);
    let application_displacement_m =
        reference_translation_m + rotation_rad.cross(&(wrench.point_m - reference_point_m));
    let axis = mozzi_axis(
        &rotation_rad,
        &application_displacement_m,
        &wrench.point_m,
        params.characteristic_length_m,
        params.min_rotation_ratio,
    );
    Ok(Deflection {
        joint_deflection_rad: dq.iter().copied().collect(),
        reference_translation_m,
        rotation_rad,
        application_displacement_m,
        axis,
        jacobian_condition: condition,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Jacobian of a planar RRR arm in the x-y plane (joint axes along z)
    /// at the end point, for hand-checkable cases.
    fn planar_rrr(q: [f64; 3], a: [f64; 3]) -> (Matrix6xX<f64>, Point3<f64>, Vec<Point3<f64>>) {
        let mut p = Point3::origin();
        let mut th = 0.0;
        let mut joints = Vec::new();
        for i in 0..3 {
            joints.push(p);
            th += q[i];
            p += Vector3::new(th.cos(), th.sin(), 0.0) * a[i];
        }
        let z = Vector3::z();
        let mut j = Matrix6xX::zeros(3);
        for (i, pj) in joints.iter().enumerate() {
            let lin = z.cross(&(p - pj));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        (j, p, joints)
    }

    #[test]
    fn eq_47_single_compliant_joint_rotates_about_its_axis() {
        let (j, p, joints) = planar_rrr([0.3, -0.8, 0.4], [0.5, 0.4, 0.2]);
        let params = ComplianceParams {
            compliant_joints: vec![2],
            ..Default::default()
        };
        let k = JointStiffness {
            stiffness_n_m_per_rad: vec![1e4, 2e3, 5e3],
        };
        let w = Wrench::force_at(Vector3::new(10.0, -20.0, 0.0), p);
        let d = deflection(&j, &p, &k, &w, &params).unwrap();
        // dq2 = (r x F)_z / k2 about joint 2.
        let r = p - joints[1];
        let expect = r.cross(&w.force_n).z / 2e3;
        assert!((d.joint_deflection_rad[1] - expect).abs() < 1e-15);
        match d.axis {
            ScrewAxis::Screw {
                direction,
                point_m,
                translation_m,
                ..
            } => {
                assert!((direction.into_inner().cross(&Vector3::z())).norm() < 1e-12);
                assert!(translation_m.abs() < 1e-15);
                // The axis passes through joint 2.
                let off = point_m - joints[1];
                assert!(off.cross(&direction).norm() < 1e-12, "{off}");
            }
            other => panic!("expected a screw, got {other:?}"),
        }
    }

    #[test]
    fn eq_47_matches_compliance_matrix_product() {
        let (j, p, _) = planar_rrr([0.1, 0.9, -0.5], [0.5, 0.4, 0.2]);
        let k = JointStiffness {
            stiffness_n_m_per_rad: vec![1.3e4, 9.7e3, 1.0e4],
        };
        let params = ComplianceParams::default();
        let w = Wrench {
            force_n: Vector3::new(3.0, 4.0, 0.0),
            moment_n_m: Vector3::new(0.0, 0.0, 2.0),
            point_m: p,
        };
        let c = cartesian_compliance(&j, &k, &params).unwrap();
        let dx = c * Vector6::new(3.0, 4.0, 0.0, 0.0, 0.0, 2.0);
        let d = deflection(&j, &p, &k, &w, &params).unwrap();
        assert!((d.reference_translation_m - dx.fixed_rows::<3>(0)).norm() < 1e-15);
        assert!((d.rotation_rad - dx.fixed_rows::<3>(3)).norm() < 1e-15);
        // Symmetric positive semidefinite.
        assert!((c - c.transpose()).norm() < 1e-18);
        assert!(c.symmetric_eigenvalues().min() > -1e-18);
    }

    #[test]
    fn pure_translation_is_not_an_axis_at_infinity() {
        let v = Vector3::new(1e-4, 0.0, 0.0);
        let axis = mozzi_axis(&Vector3::new(0.0, 0.0, 1e-20), &v, &Point3::origin(), 0.5, 1e-9);
        assert!(matches!(axis, ScrewAxis::Translation { distance_m, .. } if (distance_m - 1e-4).abs() < 1e-18));
        let rest = mozzi_axis(&Vector3::zeros(), &Vector3::zeros(), &Point3::origin(), 0.5, 1e-9);
        assert_eq!(rest, ScrewAxis::Rest);
        assert_eq!(rest.pitch_m_per_rad(), None);
    }

    #[test]
    fn bad_input_names_the_field() {
        let (j, p, _) = planar_rrr([0.1, 0.9, -0.5], [0.5, 0.4, 0.2]);
        let w = Wrench::force_at(Vector3::x(), p);
        let params = ComplianceParams::default();
        let k = |v: Vec<f64>| JointStiffness {
            stiffness_n_m_per_rad: v,
        };
        assert_eq!(
            deflection(&j, &p, &k(vec![1.0, 0.0, 1.0]), &w, &params),
            Err(ComplianceError::BadStiffness { joint: 1, value: 0.0 })
        );
        assert_eq!(
            deflection(&j, &p, &k(vec![1.0, 1.0]), &w, &params),
            Err(ComplianceError::StiffnessLength { got: 2, joints: 3 })
        );
        let p4 = ComplianceParams {
            compliant_joints: vec![4],
            ..Default::default()
        };
        assert_eq!(
            deflection(&j, &p, &k(vec![1.0; 3]), &w, &p4),
            Err(ComplianceError::NoSuchJoint { joint: 4, joints: 3 })
        );
        let nan = Wrench::force_at(Vector3::new(f64::NAN, 0.0, 0.0), p);
        assert_eq!(
            deflection(&j, &p, &k(vec![1.0; 3]), &nan, &params),
            Err(ComplianceError::NotFinite { field: "force_n" })
        );
        // A planar arm's 6 x 3 Jacobian is full column rank here; a
        // stretched arm with coincident joints is singular.
        let (js, ps, _) = planar_rrr([0.0, 0.0, 0.0], [0.5, 0.0, 0.2]);
        let err = deflection(&js, &ps, &k(vec![1.0; 3]), &w, &params).unwrap_err();
        assert!(matches!(err, ComplianceError::Singular { .. }), "{err:?}");
        assert!(err.to_string().contains("condition"));
    }

    proptest! {
        #[test]
        fn eq_43_axis_recovers_a_known_screw(
            ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0,
            ux in -1.0f64..1.0, uy in -1.0f64..1.0, uz in 0.1f64..1.0,
            theta in 1e-6f64..1e-2, pitch in -0.5f64..0.5,
            px in -1.0f64..1.0, py in -1.0f64..1.0, pz in -1.0f64..1.0,
        ) {
            let a = Point3::new(ax, ay, az);
            let u = Unit::new_normalize(Vector3::new(ux, uy, uz));
            let p = Point3::new(px, py, pz);
            // Small screw motion about the line (a, u): v_P = h theta u + theta u x (P - a).
            let rot = u.into_inner() * theta;
            let v = u.into_inner() * (pitch * theta) + rot.cross(&(p - a));
            match mozzi_axis(&rot, &v, &p, 0.5, 1e-9) {
                ScrewAxis::Screw { direction, point_m, rotation_rad, translation_m } => {
                    prop_assert!((direction.into_inner() - u.into_inner()).norm() < 1e-9);
                    prop_assert!(((point_m - a).cross(&u)).norm() < 1e-9);
                    // Closest point to P: (M - P) is normal to the axis.
                    prop_assert!((point_m - p).dot(&u).abs() < 1e-9);
                    prop_assert!((rotation_rad - theta).abs() < 1e-15);
                    prop_assert!((translation_m - pitch * theta).abs() < 1e-12);
                }
                other => prop_assert!(false, "expected a screw, got {:?}", other),
            }
        }
    }
}
