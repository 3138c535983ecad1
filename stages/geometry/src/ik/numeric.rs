//! Numeric IK (damped least squares with Levenberg-Marquardt damping,
//! seeded random restarts): the last resort for chains no closed form or
//! search covers. Its solutions carry no branch label (`numeric`).

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use super::types::{IkSolution, Unreachable, UnreachableCause};
use crate::fk::{fk_unchecked, jacobian_at};
use crate::plain::PlainModel;

/// Parameters of the numeric IK.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct NumericIkParams {
    /// Seed of the random restarts.
    pub seed: u64,
    /// Number of starts (the first is the initial guess when one is given).
    pub restarts: usize,
    /// Iterations per start.
    pub max_iters: usize,
    /// Position tolerance (m).
    pub tol_m: f64,
    /// Orientation tolerance (rad).
    pub tol_rad: f64,
}

impl Default for NumericIkParams {
    fn default() -> Self {
        NumericIkParams {
            seed: 0,
            restarts: 24,
            max_iters: 300,
            tol_m: 1e-10,
            tol_rad: 1e-10,
        }
    }
}

pub(crate) fn twist_error(target: &Isometry3<f64>, current: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr: UnitQuaternion<f64> = target.rotation * current.rotation.inverse();
    let w = dr.scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, w.x, w.y, w.z)
}

/// Numeric IK by damped least squares (Levenberg-Marquardt damping) from `initial` and seeded random starts.
///
/// Returns every distinct converged solution (limits enforced by clamping), in the order found.
///
/// # Performance
/// About `restarts x iterations` FK + Jacobian evaluations (~1 us each); tens of milliseconds worst case.
pub fn solve_numeric(
    model: &PlainModel,
    world_from_tool: &Isometry3<f64>,
    initial: Option<&[f64]>,
    params: &NumericIkParams,
) -> Result<Vec<IkSolution>, Unreachable> {
    let n = model.dof();
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut found: Vec<Vec<f64>> = Vec::new();
    let mut best_residual = f64::INFINITY;
    let clamp = |q: &mut [f64]| {
        for (v, j) in q.iter_mut().zip(&model.joints) {
            *v = v.clamp(j.limits[0], j.limits[1]);
        }
    };
    for start in 0..params.restarts.max(1) {
        let mut q: Vec<f64> = match (start, initial) {
            (0, Some(init)) if init.len() == n => init.to_vec(),
            _ => model
                .joints
                .iter()
                .map(|j| {
                    let (lo, hi) = (j.limits[0].max(-2.0 * PI), j.limits[1].min(2.0 * PI));
                    rng.random_range(lo..=hi.max(lo))
                })
                .collect(),
        };
        clamp(&mut q);
        let mut lambda = 1e-2;
        let mut f = fk_unchecked(model, &q);
        let mut e = twist_error(world_from_tool, &f.world_from_tool);
        let mut cost = e.norm_squared();
        for _ in 0..params.max_iters {
            if e.fixed_rows::<3>(0).norm() < params.tol_m && e.fixed_rows::<3>(3).norm() < params.tol_rad {
                break;
            }
            let tcp = Point3::from(f.world_from_tool.translation.vector);
            let jac = jacobian_at(model, &f, model.flange, &tcp);
            let jjt = &jac * jac.transpose();
            let mut accepted = false;
            for _ in 0..8 {
                let damped = jjt + nalgebra::Matrix6::identity() * (lambda * lambda);
                let Some(chol) = damped.cholesky() else {
                    lambda *= 4.0;
                    continue;
                };
                let dq = jac.transpose() * chol.solve(&e);
                let mut trial: Vec<f64> = q.iter().zip(dq.iter()).map(|(a, b)| a + b).collect();
                clamp(&mut trial);
                let ft = fk_unchecked(model, &trial);
                let et = twist_error(world_from_tool, &ft.world_from_tool);
                let ct = et.norm_squared();
                if ct < cost {
                    q = trial;
                    f = ft;
                    e = et;
                    cost = ct;
                    lambda = (lambda * 0.3).max(1e-9);
                    accepted = true;
                    break;
                }
                lambda *= 4.0;
            }
            if !accepted {
                break;
            }
        }
        let ep = e.fixed_rows::<3>(0).norm();
        best_residual = best_residual.min(ep);
        let converged =
            ep < params.tol_m.max(1e-9) * 10.0 && e.fixed_rows::<3>(3).norm() < params.tol_rad.max(1e-9) * 10.0;
        if converged
            && !found
                .iter()
                .any(|s| s.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-6))
        {
            found.push(q);
        }
    }
    if found.is_empty() {
        return Err(Unreachable {
            by_m: best_residual,
            cause: UnreachableCause::NoConvergence,
        });
    }
    Ok(found
        .into_iter()
        .map(|joints| IkSolution { branch: None, joints })
        .collect())
}
