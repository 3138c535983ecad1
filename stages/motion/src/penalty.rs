//! A caller-supplied cost on task configurations (beyond the thesis: the end
//! of 5.3.2 suggests choosing the redundant angle for stiffness as well as
//! time). The planners add half of each end's penalty to a pair's movement
//! time, so that over a tour every task's penalty counts once; a
//! configuration the penalty rejects is never used.

use spindle_geometry::model::RobotModel;

/// Extra cost of a configuration at a task, or its rejection.
pub trait ConfigPenalty: Send + Sync {
    /// Extra cost in s of configuration `q` at task `task` (index in part task order), `None` when inadmissible.
    ///
    /// `model` is the scene's mounted robot model (part base and tool
    /// applied), so a Jacobian computed on it belongs to exactly `q`.
    fn penalty_s(&self, model: &RobotModel, task: usize, q: &[f64]) -> Option<f64>;
}
