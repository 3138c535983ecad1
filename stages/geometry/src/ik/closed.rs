//! The analytic solvers' entry points: closed-form IK of a 6R model, wrist centres, wrist-centre IK.

use nalgebra::{Isometry3, Point3};
use std::f64::consts::PI;

use super::finish::{spherical_placeholder, Tally};
use super::select::Solver;
use super::turns::Solutions;
use super::types::{ArmSolution, IkSolution, Unreachable, UnreachableCause};
use crate::model::RobotModel;

/// Wrist centre (world) of the arm when its tool is at `world_from_tool`; `None` without a spherical wrist.
pub fn wrist_centre(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Option<Point3<f64>> {
    let cf = model.closed_form.as_ref()?.spherical()?;
    Some(world_from_tool * (model.flange_from_tool.inverse() * cf.wrist_in_flange))
}

/// Wrist centre expressed in the tool frame (constant per model and tool).
pub fn wrist_centre_in_tool(model: &RobotModel) -> Option<Point3<f64>> {
    let cf = model.closed_form.as_ref()?.spherical()?;
    Some(model.flange_from_tool.inverse() * cf.wrist_in_flange)
}

/// Analytic IK of a 6R model (see module docs); `Unreachable` with `NoConvergence` if the model has none.
pub fn solve_closed_form(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Result<Vec<IkSolution>, Unreachable> {
    closed_form_solutions(model, world_from_tool).map(Solutions::into_vec)
}

/// [`solve_closed_form`] with the whole-turn copies enumerated on demand.
pub(crate) fn closed_form_solutions(
    model: &RobotModel,
    world_from_tool: &Isometry3<f64>,
) -> Result<Solutions, Unreachable> {
    let no_closed_form = Unreachable {
        by_m: f64::INFINITY,
        cause: UnreachableCause::NoConvergence,
    };
    let Some(cf) = model.closed_form.as_ref() else {
        return Err(no_closed_form);
    };
    let base_from_flange = model.world_from_base.inverse() * world_from_tool * model.flange_from_tool.inverse();
    let mut tally = Tally::new();
    match &cf.solver {
        Solver::Spherical(arm) => {
            let pw = base_from_flange * arm.wrist_in_flange;
            let arms = arm.arm(&pw).map_err(|by_m| Unreachable {
                by_m,
                cause: UnreachableCause::OutOfReach,
            })?;
            let target_rot = base_from_flange.rotation.to_rotation_matrix();
            let mut cands = Vec::with_capacity(8);
            for a in &arms {
                for wr in arm.wrist(a, &target_rot) {
                    let q = vec![a[0], a[1], a[2], wr[0], wr[1], wr[2]];
                    cands.push((q, Some(spherical_placeholder())));
                }
            }
            tally.miss = 0.0;
            tally.add(model, world_from_tool, cands, None);
        }
        Solver::Chain(c) if c.redundant.is_none() => match c.candidates(&base_from_flange, None) {
            Ok(cands) => {
                let cands = cands.into_iter().map(|(q, b)| (q, Some(b))).collect();
                tally.add(model, world_from_tool, cands, None);
            }
            Err(m) => tally.miss = m,
        },
        Solver::Chain(_) => return Err(no_closed_form),
    }
    tally.finish()
}

/// Wrist-centre IK: joints 1-3 placing the wrist centre at `world_wrist` (limits of J1-J3 applied, multi-turn copies included).
pub fn solve_wrist_centre(model: &RobotModel, world_wrist: &Point3<f64>) -> Result<Vec<ArmSolution>, Unreachable> {
    let Some(cf) = model.closed_form.as_ref().and_then(|c| c.spherical()) else {
        return Err(Unreachable {
            by_m: f64::INFINITY,
            cause: UnreachableCause::NoConvergence,
        });
    };
    let pw = model.world_from_base.inverse() * world_wrist;
    let arms = cf.arm(&pw).map_err(|by_m| Unreachable {
        by_m,
        cause: UnreachableCause::OutOfReach,
    })?;
    let mut out: Vec<ArmSolution> = Vec::new();
    let mut worst: Option<(usize, f64)> = None;
    for arm in arms {
        let mut opts: Vec<Vec<f64>> = Vec::new();
        let mut ok = true;
        for (j, v) in arm.iter().enumerate() {
            let [lo, hi] = model.joints[j].limits;
            let o: Vec<f64> = (-3i32..=3)
                .map(|k| v + 2.0 * PI * k as f64)
                .filter(|c| *c >= lo - 1e-9 && *c <= hi + 1e-9)
                .collect();
            if o.is_empty() {
                let viol = (-3i32..=3)
                    .map(|k| v + 2.0 * PI * k as f64)
                    .map(|c| (lo - c).max(c - hi))
                    .fold(f64::INFINITY, f64::min);
                if worst.is_none_or(|(_, b)| viol < b) {
                    worst = Some((j, viol));
                }
                ok = false;
                break;
            }
            opts.push(o);
        }
        if !ok {
            continue;
        }
        for a in &opts[0] {
            for b in &opts[1] {
                for c in &opts[2] {
                    let q = [*a, *b, *c, 0.0, 0.0, 0.0];
                    let (shoulder, elbow) = cf.arm_labels(&q);
                    out.push(ArmSolution {
                        joints: [*a, *b, *c],
                        shoulder,
                        elbow,
                    });
                }
            }
        }
    }
    if out.is_empty() {
        let (joint, by_rad) = worst.unwrap_or((0, 0.0));
        return Err(Unreachable {
            by_m: 0.0,
            cause: UnreachableCause::JointLimits { joint, by_rad },
        });
    }
    Ok(out)
}
