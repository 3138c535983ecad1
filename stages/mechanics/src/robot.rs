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
mod tests;
