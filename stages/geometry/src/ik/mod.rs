//! Inverse kinematics: every solution branch, analytic wherever the
//! geometry allows (Paden-Kahan subproblems 1-4 in the decomposition of
//! IK-Geo, Elias and Wen 2022). The solver kind is chosen once per model from
//! its joint screws (DH or URDF alike) and reported ([`solver`]):
//!
//! - [`SolverKind::SphericalWrist`]: 6R, axes 2 || 3, wrist axes 4-6 meet
//!   (Viper, KUKA KR, ABB, FANUC) (`ik/spherical.rs`); also solves wrist-centre
//!   targets for the graph method ([`solve_wrist_centre`]).
//! - [`SolverKind::IntersectingAxes`]: 6R with axes 1, 2 meeting and a
//!   spherical wrist, or the same read from the flange (a spherical shoulder
//!   with axes 5, 6 meeting) (`ik/chain.rs`).
//! - [`SolverKind::ThreeParallel`]: 6R with axes 2-4 parallel and axes 5, 6
//!   meeting (UR type), or the same read from the flange.
//! - [`SolverKind::Search1d`]: 6R with a spherical wrist (or shoulder) and a
//!   general arm: a 1-D search over q1 with root bracketing.
//! - 7R arms: the first or last joint is the redundant parameter (whichever
//!   leaves a 6R chain of the kinds above: q1 for the KUKA iiwa, q7 for the
//!   Panda), sampled on a grid over its limits (step [`DEFAULT_REDUNDANT_STEP_RAD`],
//!   or [`RobotModel::with_redundant_step`]); [`solve`] returns every
//!   branch of every sample, so the redundancy search treats the samples as
//!   it treats the tool angle.
//! - [`SolverKind::Numeric`]: damped least squares, the last resort
//!   ([`solve_numeric`]); its solutions are labelled `numeric`.
//!
//! Each geometric solution is checked by FK (and polished by a few Newton
//! steps when it misses by more than 1e-10), then copied by whole turns
//! within the joint limits (multi-turn joints) (`ik/finish.rs`). Where a
//! pose of a 7R arm is reachable for part of the redundant joint's range
//! only, the grid is refined there (`ik/redundant.rs`).
//! An unreachable pose is a typed [`Unreachable`] with the distance by which
//! it is out of reach.
//!
//! Layering (crate docs): the solver modules `chain`, `subproblems`,
//! `spherical`, `select`, `turns`, `numeric` and `types` see only the plain
//! model, so [`crate::model::RobotModel`] can derive its solver from them;
//! the entry points (`solve`, `closed`, `redundant`, `branch`, `finish`)
//! take the robot model with that solver.

mod branch;
mod chain;
mod closed;
mod finish;
mod numeric;
mod redundant;
pub(crate) mod select;
mod solve;
mod spherical;
mod subproblems;
mod turns;
mod types;

pub use branch::{branch_of, solver};
pub use closed::{solve_closed_form, solve_wrist_centre, wrist_centre, wrist_centre_in_tool};
pub use numeric::{solve_numeric, NumericIkParams};
pub use redundant::{redundant_grid, solve_samples};
pub use solve::{solve, solve_lazy};
pub use turns::Solutions;
pub use types::{
    ArmSolution, Branch, Elbow, IkSolution, RedundantSample, Shoulder, Singularity, SolverInfo, SolverKind,
    Unreachable, UnreachableCause, Wrist, DEFAULT_REDUNDANT_STEP_RAD,
};
