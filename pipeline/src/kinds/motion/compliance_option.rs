//! The `compliance` option of `movement_costs` (beyond the thesis, which
//! suggests it at the end of 5.3.2): every configuration the planner
//! considers at a task is scored by the arm's deflection normal to the task
//! surface under the task's deburring force, dx = J K^-1 J^T F (eq. 47, with
//! `spindle-mechanics`), and the policy rejects it (`limit`), adds time for
//! it (`weigh`) or only reports it (`ignore`).
//!
//! The load of a task is fixed in the task frame (tool angle 0): the force F
//! of eq. 6 at R_eq (eq. 7) along the task's x axis, opposing a wheel turning
//! about +z, and the outward surface normal -z (the tool z points into the
//! face). Turning the tool about its axis leaves this world-frame wrench as
//! it is and changes only the arm configuration, which is what the choice of
//! angle trades.

use nalgebra::{Matrix6xX, Unit, Vector3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use spindle_geometry::RobotModel;
use spindle_mechanics::compliance::cartesian_compliance;
use spindle_mechanics::robot::{tool_deflection, ComplianceStageParams};
use spindle_mechanics::tasks::{deburr_wrench, DeflectionPolicy, Spin};
use spindle_mechanics::{ComplianceParams, JointStiffness, Wrench};
use spindle_motion::catalog::ResolvedPart;
use spindle_motion::penalty::ConfigPenalty;
use std::collections::BTreeMap;

/// What the normal deflection does to the choice of configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CompliancePolicy {
    /// Report the deflections of the chosen configurations only (the thesis' choice).
    Ignore,
    /// Reject configurations whose |normal deflection| exceeds `max_normal_mm`.
    Limit,
    /// Add `s_per_mm` seconds per mm of |normal deflection| of a configuration.
    Weigh,
}

/// `compliance = { policy = ..., ... }` of a `movement_costs` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ComplianceOption {
    /// ignore: report the normal deflections (costs unchanged); limit: configurations whose |normal deflection| exceeds max_normal_mm are never used (a task none of whose configurations passes is unreachable); weigh: a configuration costs s_per_mm seconds per mm of |normal deflection|, half on each move into or out of it.
    pub policy: CompliancePolicy,
    /// limit: largest admissible |normal deflection| [mm].
    pub max_normal_mm: Option<f64>,
    /// weigh: seconds per mm of |normal deflection|.
    pub s_per_mm: Option<f64>,
    /// Deburring force F [N] of tasks the `forces` input has no row for (eq. 6); without it such a task fails its part.
    pub force_n: Option<f64>,
    /// Equivalent radius R_eq [mm] going with force_n (eq. 7).
    pub equivalent_radius_mm: Option<f64>,
    /// Joint stiffness [N m/rad], one per joint; empty = the Viper s650's Table 13 values; a wired `stiffness` table overrides the joints it has.
    pub stiffness_n_m_per_rad: Option<Vec<f64>>,
    /// Compliant joints, 1-based (default: 1, 2, 3 as in thesis 5.3.2).
    #[serde(default = "default_compliant_joints")]
    pub compliant_joints: Vec<usize>,
}

fn default_compliant_joints() -> Vec<usize> {
    ComplianceParams::default().compliant_joints
}

impl ComplianceOption {
    /// Every check that needs neither robot nor data; the first problem as one line.
    pub fn check(&self) -> Result<(), String> {
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("compliance.{field} must be finite and > 0 (got {v})"))
            }
        };
        let (max, per) = (("max_normal_mm", self.max_normal_mm), ("s_per_mm", self.s_per_mm));
        let (name, needed, unused) = match self.policy {
            CompliancePolicy::Ignore => ("ignore", None, vec![max, per]),
            CompliancePolicy::Limit => ("limit", Some(max), vec![per]),
            CompliancePolicy::Weigh => ("weigh", Some(per), vec![max]),
        };
        if let Some((field, _)) = unused.iter().find(|(_, v)| v.is_some()) {
            return Err(format!("compliance.{field} is not used by policy '{name}'"));
        }
        match needed {
            Some((field, None)) => return Err(format!("compliance: policy '{name}' needs {field}")),
            Some((field, Some(v))) if self.policy == CompliancePolicy::Limit => positive(field, v)?,
            Some((field, Some(v))) if !(v.is_finite() && v >= 0.0) => {
                return Err(format!("compliance.{field} must be finite and >= 0 (got {v})"))
            }
            _ => {}
        }
        match (self.force_n, self.equivalent_radius_mm) {
            (Some(f), Some(r)) => {
                positive("force_n", f)?;
                positive("equivalent_radius_mm", r)?;
            }
            (None, None) => {}
            _ => return Err("compliance: give both force_n and equivalent_radius_mm, or neither".into()),
        }
        if let Some(k) = &self.stiffness_n_m_per_rad {
            if k.is_empty() {
                return Err(
                    "compliance.stiffness_n_m_per_rad: give one value per joint, or leave it out for Table 13".into(),
                );
            }
            for (i, v) in k.iter().enumerate() {
                positive(&format!("stiffness_n_m_per_rad[{i}]"), *v)?;
            }
        }
        if self.compliant_joints.is_empty() {
            return Err("compliance.compliant_joints: name at least one joint (1-based)".into());
        }
        Ok(())
    }

    /// The policy in SI.
    pub fn policy(&self) -> DeflectionPolicy {
        match self.policy {
            CompliancePolicy::Ignore => DeflectionPolicy::Ignore,
            CompliancePolicy::Limit => DeflectionPolicy::Limit {
                max_normal_m: self.max_normal_mm.unwrap_or_default() * 1e-3,
            },
            CompliancePolicy::Weigh => DeflectionPolicy::Weigh {
                s_per_m: self.s_per_mm.unwrap_or_default() * 1e3,
            },
        }
    }

    /// The compliance parameters: the compliant joints, default thresholds.
    pub fn params(&self) -> ComplianceParams {
        ComplianceParams {
            compliant_joints: self.compliant_joints.clone(),
            ..ComplianceParams::default()
        }
    }

    /// The joint stiffness before any measured override.
    pub fn stiffness(&self) -> JointStiffness {
        ComplianceStageParams {
            stiffness_n_m_per_rad: self.stiffness_n_m_per_rad.clone(),
            ..ComplianceStageParams::default()
        }
        .stiffness()
    }

    /// Checks a stiffness against a `dof`-joint robot and the compliant joints.
    pub fn check_stiffness(&self, k: &JointStiffness, dof: usize) -> Result<(), String> {
        if k.stiffness_n_m_per_rad.len() != dof {
            return Err(format!(
                "compliance: {} joint stiffness values for a {dof}-joint robot{}",
                k.stiffness_n_m_per_rad.len(),
                if self.stiffness_n_m_per_rad.is_none() {
                    " (the default is the Viper s650's Table 13); give stiffness_n_m_per_rad"
                } else {
                    ""
                }
            ));
        }
        cartesian_compliance(&Matrix6xX::zeros(dof), k, &self.params())
            .map(|_| ())
            .map_err(|e| format!("compliance: {e}"))
    }
}

/// The option applied to one part: each task's load and the policy.
pub struct CompliancePenalty {
    policy: DeflectionPolicy,
    stiffness: JointStiffness,
    params: ComplianceParams,
    /// Per task: the deburring wrench and the outward surface normal (world).
    loads: Vec<(Wrench, Unit<Vector3<f64>>)>,
}

impl CompliancePenalty {
    /// The loads of `part`'s tasks: F and R_eq from `forces` (by task id) or
    /// else the option's `force_n` / `equivalent_radius_mm`.
    pub fn new(
        part: &ResolvedPart,
        option: &ComplianceOption,
        stiffness: &JointStiffness,
        forces: &BTreeMap<String, (f64, f64)>,
    ) -> Result<Self, String> {
        let fallback = option.force_n.zip(option.equivalent_radius_mm.map(|r| r * 1e-3));
        let mut loads = Vec::with_capacity(part.tasks.len());
        for t in &part.tasks {
            let (f, r) = forces.get(&t.id.0).copied().or(fallback).ok_or_else(|| {
                format!(
                    "part {}: task {}: no deburring force; wire a forces table with a row for it, or give compliance.force_n and equivalent_radius_mm",
                    part.id.0, t.id.0
                )
            })?;
            let wrench = deburr_wrench(&t.world_from_tool, f, r, &Vector3::x(), Spin::PositiveZ)
                .map_err(|e| format!("part {}: task {}: {e}", part.id.0, t.id.0))?;
            loads.push((wrench, Unit::new_normalize(t.world_from_tool.rotation * -Vector3::z())));
        }
        Ok(Self {
            policy: option.policy(),
            stiffness: stiffness.clone(),
            params: option.params(),
            loads,
        })
    }

    /// Deflection [m] normal to task `task`'s surface at configuration `q` of
    /// `model` (mounted for the part); `None` when it cannot be computed (a
    /// singular configuration).
    pub fn normal_deflection_m(&self, model: &RobotModel, task: usize, q: &[f64]) -> Option<f64> {
        let (wrench, normal) = &self.loads[task];
        tool_deflection(model, q, &self.stiffness, wrench, normal, &self.params)
            .ok()
            .map(|d| d.normal_deflection_m)
    }

    /// Whether the policy steers the planner (`limit`, `weigh`) or only reports.
    pub fn steers(&self) -> bool {
        self.policy != DeflectionPolicy::Ignore
    }
}

impl ConfigPenalty for CompliancePenalty {
    fn penalty_s(&self, model: &RobotModel, task: usize, q: &[f64]) -> Option<f64> {
        self.policy.penalty_s(self.normal_deflection_m(model, task, q))
    }
}
