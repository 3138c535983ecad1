//! Compliance of a real robot model at its tool (thesis 5.3.2): the
//! geometric Jacobian of the tool point from `spindle-geometry`, the joint
//! stiffness of Table 13 (or a measured set), the deburring wrench of a task,
//! and the compliance row of the `compliance` stage; plus the tool-angle
//! scoring over inverse-kinematics solutions for the movement-cost stages.

use nalgebra::{Isometry3, Point3, Unit, Vector3};
use serde::{Deserialize, Serialize};
use spindle_geometry::{fk, ik, redundancy, ModelError, RobotModel};
use thiserror::Error;

use crate::compliance::{ComplianceError, ComplianceParams, JointStiffness, Wrench};
use crate::plots::MozziScene;
use crate::tasks::{deburr_wrench, task_deflection, AngleScore, ComplianceRow, Spin, TaskDeflection};
use crate::TaskId;

/// Joint stiffness of the Viper s650 identified in Table 13 \[N m/rad\];
/// joint 6 was not identified and is rigid (infinite), so selecting it as
/// compliant is an error.
pub fn viper_s650_table_13_stiffness() -> JointStiffness {
    JointStiffness {
        stiffness_n_m_per_rad: vec![12913.0, 9738.0, 10240.0, 1706.0, 336.0, f64::INFINITY],
    }
}

/// Errors of robot-level compliance.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RobotComplianceError {
    /// Bad joint vector for the model.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The compliance computation refused the input.
    #[error(transparent)]
    Compliance(#[from] ComplianceError),
}

/// Deflection at the tool of `model` in configuration `q` under `wrench`,
/// with its component along `surface_normal` (world frame).
pub fn tool_deflection(
    model: &RobotModel,
    q: &[f64],
    stiffness: &JointStiffness,
    wrench: &Wrench,
    surface_normal: &Unit<Vector3<f64>>,
    params: &ComplianceParams,
) -> Result<TaskDeflection, RobotComplianceError> {
    let jacobian = fk::jacobian(model, q)?;
    let tool = fk::fk_tool(model, q)?;
    Ok(task_deflection(
        &jacobian,
        &Point3::from(tool.translation.vector),
        stiffness,
        wrench,
        surface_normal,
        params,
    )?)
}

/// The scene of a Mozzi-axis figure (Figures 63-69) for `model` at `q`
/// under `wrench`: joint frame origins, the tool point, the force, dO_t and
/// the axis.
pub fn mozzi_scene(
    model: &RobotModel,
    q: &[f64],
    stiffness: &JointStiffness,
    wrench: &Wrench,
    params: &ComplianceParams,
) -> Result<MozziScene, RobotComplianceError> {
    let frames = fk::fk(model, q)?;
    let tool = Point3::from(frames.world_from_tool.translation.vector);
    let mut arm_points_m = vec![Point3::from(model.world_from_base().translation.vector)];
    arm_points_m.extend(
        frames
            .world_from_link
            .iter()
            .map(|f| Point3::from(f.translation.vector)),
    );
    arm_points_m.push(tool);
    arm_points_m.dedup_by(|a, b| (*a - *b).norm() < 1e-9);
    let jacobian = fk::jacobian(model, q)?;
    let d = crate::compliance::deflection(&jacobian, &tool, stiffness, wrench, params)?;
    Ok(MozziScene {
        arm_points_m,
        point_m: wrench.point_m,
        force_n: wrench.force_n,
        displacement_m: d.application_displacement_m,
        axis: d.axis,
    })
}

/// One task of the `compliance` stage: its configuration and its deburring
/// load (from `deburr_forces`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComplianceTask {
    /// Task.
    pub task_id: TaskId,
    /// Redundant tool angle the configuration realises \[rad\] (reported only).
    #[serde(default)]
    pub theta_rad: f64,
    /// Joint angles \[rad\].
    pub joints_rad: Vec<f64>,
    /// Deburring force F \[N\] (eq. 6).
    pub force_n: f64,
    /// Equivalent radius R_eq \[m\] (eq. 7).
    pub equivalent_radius_m: f64,
    /// Direction from the spindle axis to the burr contact, tool frame
    /// (x-y components used); default tool x.
    #[serde(default = "default_contact_dir")]
    pub contact_dir_tool: [f64; 3],
    /// Sense of the wheel's rotation.
    #[serde(default = "default_spin")]
    pub spin: Spin,
    /// Outward surface normal, tool frame; default -z (the wheel's flat face
    /// presses along +z onto the surface, thesis Figure 8).
    #[serde(default = "default_normal")]
    pub surface_normal_tool: [f64; 3],
}

fn default_contact_dir() -> [f64; 3] {
    [1.0, 0.0, 0.0]
}
fn default_spin() -> Spin {
    Spin::PositiveZ
}
fn default_normal() -> [f64; 3] {
    [0.0, 0.0, -1.0]
}

/// Parameters of the `compliance` stage: the joint stiffness and the
/// compliance computation's thresholds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct ComplianceStageParams {
    /// Joint stiffness \[N m/rad\], one finite value > 0 per robot joint (only the compliant joints' values matter); empty = the Viper s650's Table 13 values (12913, 9738, 10240, 1706, 336 N m/rad, joint 6 rigid).
    pub stiffness_n_m_per_rad: Option<Vec<f64>>,
    /// Compliant joints, 1-based (thesis: joints 1-3, the wrist rigid).
    pub compliant_joints: Vec<usize>,
    /// Length \[m\] scaling the Jacobian's linear rows for its condition number and setting the scale of the pure-translation test.
    pub characteristic_length_m: f64,
    /// Configurations whose scaled-Jacobian condition number exceeds this are singular: recorded as row errors, no axis reported.
    pub max_condition: f64,
    /// The rotation counts as zero (a pure translation) when |dtheta| times characteristic_length_m is below this fraction of the translation.
    pub min_rotation_ratio: f64,
}

impl Default for ComplianceStageParams {
    fn default() -> Self {
        let c = ComplianceParams::default();
        Self {
            stiffness_n_m_per_rad: None,
            compliant_joints: c.compliant_joints,
            characteristic_length_m: c.characteristic_length_m,
            max_condition: c.max_condition,
            min_rotation_ratio: c.min_rotation_ratio,
        }
    }
}

impl ComplianceStageParams {
    /// The compliant joints and numerical thresholds.
    pub fn compliance(&self) -> ComplianceParams {
        ComplianceParams {
            compliant_joints: self.compliant_joints.clone(),
            characteristic_length_m: self.characteristic_length_m,
            max_condition: self.max_condition,
            min_rotation_ratio: self.min_rotation_ratio,
        }
    }

    /// The stiffness to use.
    pub fn stiffness(&self) -> JointStiffness {
        match &self.stiffness_n_m_per_rad {
            Some(k) => JointStiffness {
                stiffness_n_m_per_rad: k.clone(),
            },
            None => viper_s650_table_13_stiffness(),
        }
    }
}

/// The `compliance` stage over one part's tasks: one row or one error per
/// task, in order (a failing task does not stop the others).
pub fn run_compliance(
    model: &RobotModel,
    tasks: &[ComplianceTask],
    params: &ComplianceStageParams,
) -> Vec<Result<ComplianceRow, RobotComplianceError>> {
    let (stiffness, compliance) = (params.stiffness(), params.compliance());
    tasks
        .iter()
        .map(|t| task_compliance(model, t, &stiffness, &compliance))
        .collect()
}

/// The compliance row of one task.
pub fn task_compliance(
    model: &RobotModel,
    task: &ComplianceTask,
    stiffness: &JointStiffness,
    params: &ComplianceParams,
) -> Result<ComplianceRow, RobotComplianceError> {
    let world_from_tool = fk::fk_tool(model, &task.joints_rad)?;
    let wrench = deburr_wrench(
        &world_from_tool,
        task.force_n,
        task.equivalent_radius_m,
        &Vector3::from(task.contact_dir_tool),
        task.spin,
    )?;
    let normal = surface_normal(&world_from_tool, &task.surface_normal_tool)?;
    let t = tool_deflection(model, &task.joints_rad, stiffness, &wrench, &normal, params)?;
    Ok(ComplianceRow::new(task.task_id.clone(), task.theta_rad, 0, &t))
}

fn surface_normal(
    world_from_tool: &Isometry3<f64>,
    normal_tool: &[f64; 3],
) -> Result<Unit<Vector3<f64>>, ComplianceError> {
    let n = Vector3::from(*normal_tool);
    if n.iter().any(|x| !x.is_finite()) {
        return Err(ComplianceError::NotFinite {
            field: "surface_normal_tool",
        });
    }
    Unit::try_new(world_from_tool.rotation * n, 1e-12).ok_or(ComplianceError::BadLoad {
        field: "surface_normal_tool (zero vector)",
    })
}

/// A configuration of a task the motion stages consider.
#[derive(Debug, Clone, PartialEq)]
pub struct Configuration {
    /// Redundant tool angle \[rad\].
    pub theta_rad: f64,
    /// IK solution index.
    pub solution: usize,
    /// Joint angles \[rad\].
    pub joints_rad: Vec<f64>,
}

/// Scores given configurations by the deflection normal to the surface under
/// the task's world-frame `wrench` (use [`crate::tasks::DeflectionPolicy`] to
/// turn the score into a limit or a time penalty).
///
/// # Performance
/// One FK, one Jacobian and one 6 x n SVD per configuration (a few us).
pub fn score_configurations(
    model: &RobotModel,
    configurations: &[Configuration],
    stiffness: &JointStiffness,
    wrench: &Wrench,
    surface_normal: &Unit<Vector3<f64>>,
    params: &ComplianceParams,
) -> Vec<Result<AngleScore, ModelError>> {
    configurations
        .iter()
        .map(|c| {
            let jacobian = fk::jacobian(model, &c.joints_rad)?;
            let tool = fk::fk_tool(model, &c.joints_rad)?;
            Ok(AngleScore {
                theta_rad: c.theta_rad,
                solution: c.solution,
                normal_deflection_m: task_deflection(
                    &jacobian,
                    &Point3::from(tool.translation.vector),
                    stiffness,
                    wrench,
                    surface_normal,
                    params,
                )
                .map(|t| t.normal_deflection_m),
            })
        })
        .collect()
}

/// For a task pose and candidate tool angles: every IK solution of the task
/// frame rotated by each theta about its z axis (`redundancy::tool_target`),
/// scored like [`score_configurations`]. Unreachable angles give no entry.
pub fn score_tool_angles(
    model: &RobotModel,
    world_from_task: &Isometry3<f64>,
    thetas_rad: &[f64],
    stiffness: &JointStiffness,
    wrench: &Wrench,
    surface_normal: &Unit<Vector3<f64>>,
    params: &ComplianceParams,
) -> Vec<(Configuration, AngleScore)> {
    let mut out = Vec::new();
    for &theta in thetas_rad {
        let target = redundancy::tool_target(world_from_task, theta);
        let Ok(solutions) = ik::solve(model, &target) else {
            continue;
        };
        let configs: Vec<Configuration> = solutions
            .into_iter()
            .enumerate()
            .map(|(i, s)| Configuration {
                theta_rad: theta,
                solution: i,
                joints_rad: s.joints,
            })
            .collect();
        let scores = score_configurations(model, &configs, stiffness, wrench, surface_normal, params);
        for (c, s) in configs.into_iter().zip(scores) {
            if let Ok(s) = s {
                out.push((c, s));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compliance::{deflection, ScrewAxis};

    fn viper() -> RobotModel {
        RobotModel::shipped("viper_s650").unwrap()
    }

    /// Configuration A/B of 5.3.2 (the thesis prints no joint values): arm in
    /// the x0-z0 plane (q1 = q4 = q6 = 0), elbow up, wrist bent.
    fn q_a() -> Vec<f64> {
        [0.0f64, -60.0, 150.0, 0.0, 40.0, 0.0]
            .iter()
            .map(|d| d.to_radians())
            .collect()
    }

    fn tool_point(model: &RobotModel, q: &[f64]) -> Point3<f64> {
        Point3::from(fk::fk_tool(model, q).unwrap().translation.vector)
    }

    /// Joint axis (origin, unit direction) of joint `j` (0-based), world.
    fn joint_axis(model: &RobotModel, q: &[f64], j: usize) -> (Point3<f64>, Vector3<f64>) {
        // The Jacobian column of a revolute joint at point P is (w x (P - o), w);
        // two points give the axis: o is P - (w x v) / |w|^2 offset along w.
        let p = tool_point(model, q);
        let jac = fk::jacobian(model, q).unwrap();
        let v = Vector3::new(jac[(0, j)], jac[(1, j)], jac[(2, j)]);
        let w = Vector3::new(jac[(3, j)], jac[(4, j)], jac[(5, j)]);
        (p + w.cross(&v) / w.norm_squared(), w.normalize())
    }

    fn axis_of(model: &RobotModel, q: &[f64], force: Vector3<f64>, point: Point3<f64>) -> (ScrewAxis, Vector3<f64>) {
        let jac = fk::jacobian(model, q).unwrap();
        let d = deflection(
            &jac,
            &tool_point(model, q),
            &viper_s650_table_13_stiffness(),
            &Wrench::force_at(force, point),
            &ComplianceParams::default(),
        )
        .unwrap();
        (d.axis, d.application_displacement_m)
    }

    #[test]
    fn figures_63_65_68_in_plane_force_gives_axis_parallel_to_joints_2_3() {
        let m = viper();
        let q = q_a();
        let (_, y_axis) = joint_axis(&m, &q, 1);
        assert!(y_axis.cross(&Vector3::y()).norm() < 1e-12, "joint 2 axis {y_axis}");
        let p = tool_point(&m, &q);
        assert!(p.y.abs() < 1e-12, "configuration A lies in the x0-z0 plane: {p}");
        // Configuration A (force on the arm plane) with x0 and z0 forces, and
        // configuration B (eccentric point, y = 0.1 m) with a z0 force.
        let eccentric = p + Vector3::new(0.0, 0.1, 0.0);
        for (force, point) in [
            (Vector3::new(-50.0, 0.0, 0.0), p),
            (Vector3::new(0.0, 0.0, 80.0), p),
            (Vector3::new(30.0, 0.0, -40.0), p),
            (Vector3::new(0.0, 0.0, 80.0), eccentric),
        ] {
            match axis_of(&m, &q, force, point).0 {
                ScrewAxis::Screw {
                    direction,
                    translation_m,
                    rotation_rad,
                    ..
                } => {
                    assert!(direction.cross(&Vector3::y()).norm() < 1e-9, "{force}: {direction:?}");
                    assert!(
                        translation_m.abs() < 1e-9 * rotation_rad,
                        "no translation along the axis"
                    );
                }
                other => panic!("expected a screw, got {other:?}"),
            }
        }
    }

    #[test]
    fn figure_63_force_through_joint_2_gives_axis_through_joint_3() {
        let m = viper();
        let q = q_a();
        let p = tool_point(&m, &q);
        let (o2, _) = joint_axis(&m, &q, 1);
        let (o3, a3) = joint_axis(&m, &q, 2);
        // A force along the line from joint 2 to the tool has no lever arm about
        // joint 2: only joint 3 complies, so the axis is joint 3's axis.
        let mut along = p - o2;
        along.y = 0.0;
        match axis_of(&m, &q, along.normalize() * 60.0, p).0 {
            ScrewAxis::Screw { direction, point_m, .. } => {
                assert!(direction.cross(&a3).norm() < 1e-9);
                assert!(
                    (point_m - o3).cross(&a3).norm() < 1e-9,
                    "axis misses joint 3 by {}",
                    (point_m - o3).cross(&a3).norm()
                );
            }
            other => panic!("expected a screw, got {other:?}"),
        }
    }

    #[test]
    fn figures_64_67_force_along_y0_gives_the_axis_of_joint_1() {
        let m = viper();
        let q = q_a();
        let p = tool_point(&m, &q);
        for point in [p, p + Vector3::new(0.05, 0.1, -0.02)] {
            match axis_of(&m, &q, Vector3::new(0.0, 70.0, 0.0), point).0 {
                ScrewAxis::Screw {
                    direction,
                    point_m,
                    translation_m,
                    rotation_rad,
                } => {
                    assert!(direction.cross(&Vector3::z()).norm() < 1e-9, "{direction:?}");
                    assert!(
                        point_m.x.abs() < 1e-9 && point_m.y.abs() < 1e-9,
                        "axis through the base: {point_m}"
                    );
                    assert!(translation_m.abs() < 1e-9 * rotation_rad);
                }
                other => panic!("expected a screw, got {other:?}"),
            }
        }
    }

    #[test]
    fn figure_66_eccentric_x0_force_gives_tilted_axis_with_translation() {
        let m = viper();
        let q = q_a();
        let point = tool_point(&m, &q) + Vector3::new(0.0, 0.12, 0.0);
        let force = Vector3::new(-60.0, 0.0, 0.0);
        let (axis, d_ot) = axis_of(&m, &q, force, point);
        match axis {
            ScrewAxis::Screw {
                direction,
                translation_m,
                rotation_rad,
                ..
            } => {
                // Tilted: neither joint 1's axis nor joints 2-3's.
                assert!(direction.cross(&Vector3::z()).norm() > 0.05, "{direction:?}");
                assert!(direction.cross(&Vector3::y()).norm() > 0.05, "{direction:?}");
                // A translation along the axis: pitch above 1 mm/rad.
                assert!(
                    (translation_m / rotation_rad).abs() > 1e-3,
                    "translation {translation_m}"
                );
            }
            other => panic!("expected a screw, got {other:?}"),
        }
        // 5.3.2: dO_t lies in the half-space of F.
        assert!(d_ot.dot(&force) > 0.0);
    }

    #[test]
    fn figure_66_mozzi_scene_plots() {
        let m = viper();
        let q = q_a();
        let point = tool_point(&m, &q) + Vector3::new(0.0, 0.12, 0.0);
        let w = Wrench::force_at(Vector3::new(-60.0, 0.0, 0.0), point);
        let scene = mozzi_scene(
            &m,
            &q,
            &viper_s650_table_13_stiffness(),
            &w,
            &ComplianceParams::default(),
        )
        .unwrap();
        assert!(scene.arm_points_m.len() >= 4);
        assert!((scene.arm_points_m.last().unwrap() - tool_point(&m, &q)).norm() < 1e-12);
        let svg = crate::plots::mozzi_svg(&scene, "Figure 66").unwrap();
        assert!(svg.contains("Mozzi axis") && svg.contains("top view"));
    }

    #[test]
    fn eq_47_matches_finite_difference_of_forward_kinematics() {
        let m = viper();
        let stiffness = viper_s650_table_13_stiffness();
        let params = ComplianceParams {
            compliant_joints: vec![1, 2, 3, 4, 5],
            ..Default::default()
        };
        for q_deg in [
            [0.0, -60.0, 150.0, 0.0, 40.0, 0.0],
            [20.0, -30.0, 100.0, 40.0, -50.0, 10.0],
        ] {
            let q: Vec<f64> = q_deg.iter().map(|d: &f64| d.to_radians()).collect();
            let tool = fk::fk_tool(&m, &q).unwrap();
            let point = tool * Point3::new(0.03, -0.02, 0.01);
            let wrench = Wrench {
                force_n: Vector3::new(40.0, -25.0, 60.0),
                moment_n_m: Vector3::new(0.5, 0.0, -1.0),
                point_m: point,
            };
            let jac = fk::jacobian(&m, &q).unwrap();
            let d = deflection(
                &jac,
                &Point3::from(tool.translation.vector),
                &stiffness,
                &wrench,
                &params,
            )
            .unwrap();
            // Move the joints by the computed joint deflection and follow the
            // point fixed to the tool.
            let eps = 1e-3;
            let qp: Vec<f64> = q
                .iter()
                .zip(&d.joint_deflection_rad)
                .map(|(a, b)| a + eps * b)
                .collect();
            let tool_p = fk::fk_tool(&m, &qp).unwrap();
            let moved = tool_p * (tool.inverse() * point);
            let fd = (moved - point) / eps;
            let err = (fd - d.application_displacement_m).norm();
            assert!(
                err < 1e-3 * d.application_displacement_m.norm() + 1e-12,
                "fd {fd} vs {}",
                d.application_displacement_m
            );
            let rot = (tool_p.rotation * tool.rotation.inverse()).scaled_axis() / eps;
            assert!((rot - d.rotation_rad).norm() < 1e-3 * d.rotation_rad.norm());
        }
    }

    proptest::proptest! {
        #[test]
        fn displacement_lies_in_the_half_space_of_the_force(
            q in proptest::collection::vec(-1.5f64..1.5, 6),
            f in proptest::array::uniform3(-100.0f64..100.0),
            offset in proptest::array::uniform3(-0.1f64..0.1),
        ) {
            let m = viper();
            let point = tool_point(&m, &q) + Vector3::from(offset);
            let force = Vector3::from(f);
            let jac = fk::jacobian(&m, &q).unwrap();
            let params = ComplianceParams { compliant_joints: vec![1, 2, 3, 4, 5], ..Default::default() };
            match deflection(&jac, &tool_point(&m, &q), &viper_s650_table_13_stiffness(), &Wrench::force_at(force, point), &params) {
                Ok(d) => proptest::prop_assert!(d.application_displacement_m.dot(&force) >= -1e-18),
                Err(ComplianceError::Singular { .. }) => {}
                Err(e) => proptest::prop_assert!(false, "{}", e),
            }
        }
    }

    #[test]
    fn singular_configuration_is_refused_with_its_condition_number() {
        let m = viper();
        // Wrist singularity: q5 = 0 aligns joints 4 and 6.
        let mut q = q_a();
        q[4] = 0.0;
        let jac = fk::jacobian(&m, &q).unwrap();
        let err = deflection(
            &jac,
            &tool_point(&m, &q),
            &viper_s650_table_13_stiffness(),
            &Wrench::force_at(Vector3::x(), tool_point(&m, &q)),
            &ComplianceParams::default(),
        );
        match err {
            Err(ComplianceError::Singular { condition, limit }) => assert!(condition > limit),
            other => panic!("expected a singular-configuration error, got {other:?}"),
        }
    }

    #[test]
    fn task_compliance_row_and_tool_angle_scores() {
        let m = viper();
        let q: Vec<f64> = [10.0f64, -50.0, 140.0, 5.0, 40.0, 0.0]
            .iter()
            .map(|d| d.to_radians())
            .collect();
        let task = ComplianceTask {
            task_id: TaskId("t7".into()),
            theta_rad: 0.0,
            joints_rad: q.clone(),
            force_n: 25.0,
            equivalent_radius_m: 0.049,
            contact_dir_tool: default_contact_dir(),
            spin: Spin::PositiveZ,
            surface_normal_tool: default_normal(),
        };
        let row = task_compliance(
            &m,
            &task,
            &viper_s650_table_13_stiffness(),
            &ComplianceParams::default(),
        )
        .unwrap();
        assert_eq!(row.task_id.0, "t7");
        assert_eq!(row.axis_kind, "screw");
        // Bounded by the joints' own compliance: each joint moves the contact
        // point by at most |F| r_j^2 / k_j, r_j its distance from joint j's axis.
        let world_from_tool = fk::fk_tool(&m, &q).unwrap();
        let p_contact = world_from_tool * Point3::new(0.049, 0.0, 0.0);
        let bound: f64 = (0..3)
            .map(|j| {
                let (o, a) = joint_axis(&m, &q, j);
                let r = (p_contact - o).cross(&a).norm();
                25.0 * r * r / viper_s650_table_13_stiffness().stiffness_n_m_per_rad[j]
            })
            .sum();
        assert!(
            row.deflection_m > 0.0 && row.deflection_m <= bound,
            "{} vs bound {bound}",
            row.deflection_m
        );
        assert!(row.normal_deflection_m.abs() <= row.deflection_m);
        // Joint 6 has no identified stiffness: selecting it is an error naming it.
        let all = ComplianceParams {
            compliant_joints: vec![6],
            ..Default::default()
        };
        let err = task_compliance(&m, &task, &viper_s650_table_13_stiffness(), &all).unwrap_err();
        assert!(err.to_string().contains("compliant joint 6"), "{err}");
        let bad = ComplianceTask {
            joints_rad: vec![0.0; 5],
            ..task.clone()
        };
        assert!(matches!(
            task_compliance(&m, &bad, &viper_s650_table_13_stiffness(), &ComplianceParams::default()),
            Err(RobotComplianceError::Model(ModelError::JointCount { .. }))
        ));
        // Scores over the redundant angle: the same wrench, different arms.
        let world_from_task = fk::fk_tool(&m, &q).unwrap();
        let wrench = deburr_wrench(&world_from_task, 25.0, 0.049, &Vector3::x(), Spin::PositiveZ).unwrap();
        let normal = Unit::new_normalize(world_from_task.rotation * -Vector3::z());
        let thetas: Vec<f64> = (0..12).map(|k| (k as f64 * 30.0).to_radians()).collect();
        let scores = score_tool_angles(
            &m,
            &world_from_task,
            &thetas,
            &viper_s650_table_13_stiffness(),
            &wrench,
            &normal,
            &ComplianceParams::default(),
        );
        assert!(scores.len() >= 12);
        let normals: Vec<f64> = scores
            .iter()
            .filter_map(|(_, s)| s.normal_deflection_m.as_ref().ok().copied())
            .collect();
        let (lo, hi) = normals
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x.abs()), b.max(x.abs())));
        assert!(
            hi > 1.5 * lo,
            "the tool angle changes the normal deflection: {lo} .. {hi}"
        );
        // At theta = 0 the IK solution that matches q reproduces the task row.
        let same = scores
            .iter()
            .find(|(c, _)| c.theta_rad == 0.0 && c.joints_rad.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-6))
            .expect("IK finds the original configuration");
        let n0 = *same.1.normal_deflection_m.as_ref().unwrap();
        assert!((n0 - row.normal_deflection_m).abs() < 1e-9 * row.deflection_m.max(1e-12));
    }
}
