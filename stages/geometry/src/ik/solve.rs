//! [`solve`]: every IK solution of a tool pose, by the solver the model derived.

use nalgebra::Isometry3;

use super::closed::closed_form_solutions;
use super::numeric::{solve_numeric, NumericIkParams};
use super::redundant;
use super::select::Solver;
use super::turns::Solutions;
use super::types::{IkSolution, Unreachable};
use crate::model::RobotModel;

/// All IK solutions of a tool pose (see the module docs for the solver kinds), each its own
/// [`IkSolution`]: [`solve_lazy`] built out.
///
/// # Performance
/// Closed forms: up to 8 geometric branches, each checked by one FK, then multi-turn copies
/// (a few microseconds per pose); 7-axis arms: that per grid sample of the redundant joint.
pub fn solve(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Result<Vec<IkSolution>, Unreachable> {
    solve_lazy(model, world_from_tool).map(Solutions::into_vec)
}

/// All IK solutions of a tool pose as [`solve`] finds them, the whole-turn copies of each
/// geometric solution enumerated on demand ([`Solutions::for_each`]) rather than built.
pub fn solve_lazy(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Result<Solutions, Unreachable> {
    match model.closed_form.as_ref().map(|c| &c.solver) {
        Some(Solver::Chain(c)) if c.redundant.is_some() => redundant::solve_grid(model, world_from_tool),
        Some(_) => closed_form_solutions(model, world_from_tool),
        None => {
            solve_numeric(model, world_from_tool, None, &NumericIkParams::default()).map(|v| Solutions::from_vec(&v))
        }
    }
}
