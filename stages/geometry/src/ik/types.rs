//! The result and label types of the IK solvers (branches, solutions, why a pose is unreachable, solver kinds).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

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
