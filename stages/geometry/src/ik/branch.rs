//! What a model's IK is ([`solver`], the redundant grid step) and the branch label of a configuration ([`branch_of`]).

use super::select::{kind_of, Solver};
use super::subproblems;
use super::turns::turns_of;
use super::types::{Branch, SolverInfo, SolverKind};
use crate::fk::fk_unchecked;
use crate::model::RobotModel;

impl RobotModel {
    /// The same robot with another grid step (rad, > 0) for the redundant joint of a 7-axis arm.
    pub fn with_redundant_step(&self, step_rad: f64) -> RobotModel {
        let mut m = self.clone();
        if let Some(cf) = m.closed_form.as_mut() {
            if step_rad.is_finite() && step_rad > 0.0 {
                cf.step_rad = step_rad;
            }
        }
        m
    }
}

/// How `model`'s IK is solved.
pub fn solver(model: &RobotModel) -> SolverInfo {
    let Some(cf) = model.closed_form.as_ref() else {
        return SolverInfo {
            kind: SolverKind::Numeric,
            reversed: false,
            redundant_joint: None,
            redundant_step_rad: None,
        };
    };
    match &cf.solver {
        Solver::Spherical(_) => SolverInfo {
            kind: SolverKind::SphericalWrist,
            reversed: false,
            redundant_joint: None,
            redundant_step_rad: None,
        },
        Solver::Chain(c) => SolverInfo {
            kind: kind_of(&c.kind),
            reversed: c.reversed,
            redundant_joint: c.redundant.map(|(j, _, _)| j),
            redundant_step_rad: c.redundant.map(|_| cf.step_rad),
        },
    }
}

/// Branch label of a configuration; `None` for numeric-only models.
///
/// The spherical-wrist kind labels from the configuration's geometry; the other kinds solve the
/// configuration's own pose and take the label of the solution that equals it (mod 2 pi).
pub fn branch_of(model: &RobotModel, q: &[f64]) -> Option<Branch> {
    let cf = model.closed_form.as_ref()?;
    if q.len() != model.dof() || q.iter().any(|v| !v.is_finite()) {
        return None;
    }
    match &cf.solver {
        Solver::Spherical(arm) => {
            let (shoulder, elbow, wrist, singular) = arm.labels(q);
            Some(Branch {
                shoulder,
                elbow,
                wrist,
                turns: turns_of(model, q, None),
                kind: SolverKind::SphericalWrist,
                root: 0,
                redundant: None,
                singular,
            })
        }
        Solver::Chain(c) => {
            let base_from_flange = model.world_from_base.inverse() * fk_unchecked(model, q).world_from_flange;
            let t = c.redundant.map(|(j, _, _)| q[j]);
            let cands = c.candidates(&base_from_flange, t).ok()?;
            let near = |a: &[f64]| a.iter().zip(q).all(|(x, y)| subproblems::wrap(x - y).abs() < 1e-6);
            cands.into_iter().find(|(g, _)| near(g)).map(|(_, mut b)| {
                b.turns = turns_of(model, q, c.redundant.map(|(j, _, _)| j));
                b
            })
        }
    }
}
