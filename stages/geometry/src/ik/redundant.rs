//! 7-axis arms: the redundant joint (first or last) sampled on a grid over
//! its limits, every branch of the remaining 6R chain per sample. Where the
//! pose is reachable only for part of the joint's range, the grid is
//! refined: a sample at each end of a reachable stretch that falls between
//! grid points, at a reachable island found between two unreachable ones
//! (the miss of the subproblems minimised there), and at the values of a
//! redundant first joint that put the wrist centre in its zero plane with
//! the ends of the stretch around them (a stretched elbow is reachable
//! only there), so that poses near the edge of the workspace are not lost
//! between samples.

use nalgebra::Isometry3;
use std::f64::consts::PI;

use super::chain::golden_min;
use super::closed::{closed_form_solutions, solve_closed_form};
use super::finish::Tally;
use super::select::{ChainSolver, Solver};
use super::turns::Solutions;
use super::types::{IkSolution, Unreachable};
use crate::model::RobotModel;

/// The redundant joint of a 7-axis arm and its grid values over the limits (spacing at most the step).
pub fn redundant_grid(model: &RobotModel) -> Option<(usize, Vec<f64>)> {
    let cf = model.closed_form.as_ref()?;
    let Solver::Chain(c) = &cf.solver else { return None };
    let (j, _, _) = c.redundant?;
    let [lo, hi] = model.joints[j].limits;
    let n = ((hi - lo) / cf.step_rad).ceil().max(1.0) as usize;
    Some((j, (0..=n).map(|k| lo + (hi - lo) * k as f64 / n as f64).collect()))
}

/// Every branch at each given value of the redundant joint of a 7-axis arm (one sample = one value);
/// for other models the same as [`solve_closed_form`].
pub fn solve_samples(
    model: &RobotModel,
    world_from_tool: &Isometry3<f64>,
    values: &[f64],
) -> Result<Vec<IkSolution>, Unreachable> {
    let Some((c, j)) = chain_of(model) else {
        return solve_closed_form(model, world_from_tool);
    };
    let base_from_flange = base_from_flange(model, world_from_tool);
    let mut tally = Tally::new();
    for &t in values {
        add(
            &mut tally,
            model,
            world_from_tool,
            c.candidates(&base_from_flange, Some(t)),
            j,
        );
    }
    tally.finish().map(Solutions::into_vec)
}

/// [`solve_samples`] over the model's grid ([`redundant_grid`]), refined where the pose is
/// reachable for part of the joint's range only (module docs).
pub(crate) fn solve_grid(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Result<Solutions, Unreachable> {
    let (Some((c, j)), Some((_, grid))) = (chain_of(model), redundant_grid(model)) else {
        return closed_form_solutions(model, world_from_tool);
    };
    let bff = base_from_flange(model, world_from_tool);
    let miss = |t: f64| c.candidates(&bff, Some(t)).err();
    let results: Vec<_> = grid.iter().map(|t| c.candidates(&bff, Some(*t))).collect();
    let mut extra = Vec::new();
    let reach: Vec<Option<f64>> = results.iter().map(|r| r.as_ref().err().copied()).collect();
    for k in 0..grid.len() {
        let next = (k + 1 < grid.len()).then(|| reach[k + 1]);
        match (reach[k], next) {
            // A reachable stretch ends between two grid points: a sample at its end.
            (None, Some(Some(_))) => extra.push(edge(&miss, grid[k], grid[k + 1])),
            (Some(_), Some(None)) => extra.push(edge(&miss, grid[k + 1], grid[k])),
            _ => {}
        }
        // Unreachable here and at both neighbours but closest to reach: look for an island.
        let Some(m) = reach[k] else { continue };
        let lo = k.saturating_sub(1);
        let hi = (k + 1).min(grid.len() - 1);
        let neighbours_miss = [reach[lo], reach[hi]];
        if neighbours_miss.iter().any(|n| n.is_none_or(|n| n < m)) {
            continue;
        }
        if let Some(t) = island(&miss, grid[lo], grid[hi]) {
            extra.push(t);
            extra.push(edge(&miss, t, grid[lo]));
            extra.push(edge(&miss, t, grid[hi]));
        }
    }
    let [lo, hi] = model.joints[j].limits;
    for a in c.anchors(&bff) {
        for t in [a - 2.0 * PI, a, a + 2.0 * PI] {
            if t < lo || t > hi || miss(t).is_some() {
                continue;
            }
            let k = grid.partition_point(|g| *g <= t).clamp(1, grid.len() - 1);
            let (a, b) = (edge(&miss, t, grid[k - 1]), edge(&miss, t, grid[k]));
            extra.extend([t, a, b]);
            // An island: the elbow branches may each reach only part of it.
            if b - a < grid[k] - grid[k - 1] {
                extra.extend((1..8).map(|i| a + (b - a) * i as f64 / 8.0));
            }
        }
    }
    let mut tally = Tally::new();
    for r in results {
        add(&mut tally, model, world_from_tool, r, j);
    }
    // Labels carry the sample in millidegrees: one sample per label value.
    let label = |t: f64| (t.to_degrees() * 1000.0).round() as i64;
    let mut taken: std::collections::BTreeSet<i64> = grid.iter().map(|t| label(*t)).collect();
    extra.sort_by(f64::total_cmp);
    extra.retain(|t| taken.insert(label(*t)));
    for t in extra {
        add(&mut tally, model, world_from_tool, c.candidates(&bff, Some(t)), j);
    }
    tally.finish()
}

fn chain_of(model: &RobotModel) -> Option<(&ChainSolver, usize)> {
    let Some(Solver::Chain(c)) = model.closed_form.as_ref().map(|c| &c.solver) else {
        return None;
    };
    c.redundant.map(|(j, _, _)| (c, j))
}

fn base_from_flange(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Isometry3<f64> {
    model.world_from_base.inverse() * world_from_tool * model.flange_from_tool.inverse()
}

type Candidates = Result<Vec<(Vec<f64>, super::types::Branch)>, f64>;

fn add(tally: &mut Tally, model: &RobotModel, target: &Isometry3<f64>, result: Candidates, joint: usize) {
    match result {
        Ok(cands) => {
            let cands = cands.into_iter().map(|(q, b)| (q, Some(b))).collect();
            tally.add(model, target, cands, Some(joint));
        }
        Err(m) => tally.miss = tally.miss.min(m),
    }
}

/// The last reachable value going from `inside` (reachable) towards `outside` (bisection to 1e-4 of the gap).
fn edge(miss: &dyn Fn(f64) -> Option<f64>, mut inside: f64, mut outside: f64) -> f64 {
    for _ in 0..14 {
        let m = 0.5 * (inside + outside);
        if miss(m).is_none() {
            inside = m;
        } else {
            outside = m;
        }
    }
    inside
}

/// A reachable value in [a, b] found by golden-section minimisation of the miss, if any.
fn island(miss: &dyn Fn(f64) -> Option<f64>, a: f64, b: f64) -> Option<f64> {
    // Reachable values count as a miss of -1: the search ends on one if the valley holds it.
    let (x, _) = golden_min(&|x| Some(miss(x).unwrap_or(-1.0)), a, b, 24);
    miss(x).is_none().then_some(x)
}
