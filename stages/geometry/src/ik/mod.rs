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

mod chain;
mod finish;
mod numeric;
mod redundant;
mod select;
mod spherical;
mod subproblems;
mod turns;

use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::model::RobotModel;
use finish::{spherical_placeholder, Tally};
pub use numeric::{solve_numeric, NumericIkParams};
pub use redundant::{redundant_grid, solve_samples};
pub(crate) use select::carry_settings;
pub(crate) use select::ClosedForm;
use select::Solver;
pub use select::{branch_of, solver};
pub use turns::Solutions;

/// Default grid step of the redundant joint of a 7-axis arm (rad; 10 degrees).
pub const DEFAULT_REDUNDANT_STEP_RAD: f64 = PI / 18.0;

/// Shoulder flag: wrist centre in front of or behind the first axis (other kinds: the `+`/`-` root of the shoulder subproblem).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Shoulder {
    /// Wrist centre on the arm's forward side of axis 1.
    Front,
    /// Wrist centre behind axis 1 (the arm reaches over backwards).
    Back,
}

/// Elbow flag, relative to the line shoulder -> wrist centre (other kinds: the root of the elbow subproblem 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Elbow {
    /// Elbow above the shoulder-wrist line.
    Up,
    /// Elbow below it.
    Down,
}

/// Wrist flag: sign of the angle between axes 4 and 6 about axis 5 (other kinds: the root of the wrist subproblem).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Wrist {
    /// The side that positive q5 reaches from the model's zero wrist.
    NoFlip,
    /// The other side.
    Flip,
}

/// The singularity of a pose whose solutions form a continuous family (one representative is returned).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Singularity {
    /// Two wrist axes aligned: only the sum of their angles is fixed.
    Wrist,
    /// The wrist centre (or the point the shoulder places) on the first axis: q1 is free.
    Shoulder,
}

/// How a model's IK is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum SolverKind {
    /// Closed form, 6R with axes 2 || 3 and a spherical wrist.
    SphericalWrist,
    /// Closed form, 6R with two intersecting consecutive axes at one end and three meeting at the other.
    IntersectingAxes,
    /// Closed form, 6R with three parallel axes and two intersecting ones (UR type).
    ThreeParallel,
    /// 1-D search with root bracketing over q1, 6R with a spherical wrist.
    Search1d,
    /// Damped least squares from seeded restarts (last resort, no branch labels).
    Numeric,
}

impl SolverKind {
    /// Short name used in branch labels and the CLI.
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::SphericalWrist => "spherical_wrist",
            SolverKind::IntersectingAxes => "intersecting_axes",
            SolverKind::ThreeParallel => "three_parallel",
            SolverKind::Search1d => "search_1d",
            SolverKind::Numeric => "numeric",
        }
    }
}

/// A sample of the redundant joint of a 7-axis arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct RedundantSample {
    /// Joint index (0-based).
    pub joint: u8,
    /// Its value in millidegrees (rounded; the joint value itself is in the solution).
    pub millideg: i32,
}

/// Configuration label; follow it along a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Branch {
    /// Shoulder flag.
    pub shoulder: Shoulder,
    /// Elbow flag.
    pub elbow: Elbow,
    /// Wrist flag.
    pub wrist: Wrist,
    /// Whole turns k of each solved joint (the redundant joint skipped) relative to the 2 pi window
    /// centred on its range: k = floor((q - mid + pi) / 2 pi), mid = (min + max) / 2.
    pub turns: [i8; 6],
    /// The solver that produced it.
    pub kind: SolverKind,
    /// Ordinal of the q1 root of a 1-D search (0 for the closed forms).
    pub root: u8,
    /// The redundant joint's sample (7-axis arms).
    pub redundant: Option<RedundantSample>,
    /// Set when the pose is singular and this is one representative of a family.
    pub singular: Option<Singularity>,
}

impl std::fmt::Display for Branch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let sign = |minus: bool| if minus { '-' } else { '+' };
        if self.kind == SolverKind::SphericalWrist {
            let s = match self.shoulder {
                Shoulder::Front => "front",
                Shoulder::Back => "back",
            };
            let e = match self.elbow {
                Elbow::Up => "up",
                Elbow::Down => "down",
            };
            let w = match self.wrist {
                Wrist::NoFlip => "noflip",
                Wrist::Flip => "flip",
            };
            write!(f, "{s}/{e}/{w}")?;
        } else {
            write!(f, "{}:", self.kind.name())?;
            if let Some(r) = self.redundant {
                write!(f, "q{}={:.3}/", r.joint + 1, r.millideg as f64 / 1000.0)?;
            }
            if self.kind == SolverKind::Search1d {
                write!(f, "r{}/", self.root)?;
            }
            write!(
                f,
                "s{}/e{}/w{}",
                sign(self.shoulder == Shoulder::Back),
                sign(self.elbow == Elbow::Down),
                sign(self.wrist == Wrist::Flip)
            )?;
        }
        let skip = self.redundant.map(|r| r.joint as usize);
        for (i, k) in self.turns.iter().enumerate() {
            let joint = if skip.is_some_and(|s| i >= s) { i + 1 } else { i };
            if *k != 0 {
                write!(f, "/j{}{:+}", joint + 1, k)?;
            }
        }
        match self.singular {
            Some(Singularity::Wrist) => write!(f, "/singular-wrist"),
            Some(Singularity::Shoulder) => write!(f, "/singular-shoulder"),
            None => Ok(()),
        }
    }
}

/// One IK solution.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IkSolution {
    /// Joint values (rad), inside the limits.
    pub joints: Vec<f64>,
    /// Branch label; `None` for numeric solutions.
    pub branch: Option<Branch>,
}

/// Why a pose has no solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum UnreachableCause {
    /// The wrist centre (or TCP) is outside the workspace.
    OutOfReach,
    /// Geometric solutions exist, but each violates a joint limit; the smallest violation.
    JointLimits {
        /// Joint index whose limit is violated.
        joint: usize,
        /// Smallest violation over the geometric solutions (rad).
        by_rad: f64,
    },
    /// Numeric IK did not converge from any restart.
    NoConvergence,
}

/// A pose out of reach: the distance by which it misses (m) and the cause.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Unreachable {
    /// Distance out of reach (m) (0 for joint-limit causes).
    pub by_m: f64,
    /// Cause.
    pub cause: UnreachableCause,
}

/// Solution of the first three joints for a wrist-centre target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArmSolution {
    /// q1, q2, q3 (rad).
    pub joints: [f64; 3],
    /// Shoulder flag.
    pub shoulder: Shoulder,
    /// Elbow flag.
    pub elbow: Elbow,
}

/// The solver kind of a model and, for 7-axis arms, its redundant joint grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SolverInfo {
    /// Kind of the (6R) solver.
    pub kind: SolverKind,
    /// True when the 6R chain is solved read from the flange (spherical shoulder).
    pub reversed: bool,
    /// Redundant joint (0-based) of a 7-axis arm.
    pub redundant_joint: Option<usize>,
    /// Grid step of the redundant joint (rad).
    pub redundant_step_rad: Option<f64>,
}

impl std::fmt::Display for SolverInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let how = match self.kind {
            SolverKind::Search1d => "1-D search with root bracketing",
            SolverKind::Numeric => "numeric, last resort",
            _ => "closed form",
        };
        write!(f, "{} ({how}", self.kind.name())?;
        if self.reversed {
            write!(f, ", solved from the flange")?;
        }
        if let (Some(j), Some(s)) = (self.redundant_joint, self.redundant_step_rad) {
            write!(f, ", joint {} sampled every {:.3} deg", j + 1, s.to_degrees())?;
        }
        write!(f, ")")
    }
}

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

/// Analytic IK of a 6R model (see module docs); `Unreachable` with `NoConvergence` if the model has none.
pub fn solve_closed_form(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Result<Vec<IkSolution>, Unreachable> {
    closed_form_solutions(model, world_from_tool).map(Solutions::into_vec)
}

/// [`solve_closed_form`] with the whole-turn copies enumerated on demand.
fn closed_form_solutions(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Result<Solutions, Unreachable> {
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
