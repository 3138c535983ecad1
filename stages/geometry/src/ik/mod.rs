//! Inverse kinematics: every solution branch, analytic wherever the
//! geometry allows (Paden-Kahan subproblems 1-4 in the decomposition of
//! IK-Geo, Elias and Wen 2022). The solver kind is chosen once per model from
//! its joint screws (DH or URDF alike) and reported ([`solver`]):
//!
//! - [`SolverKind::SphericalWrist`]: 6R, axes 2 || 3, wrist axes 4-6 meet
//!   (Viper, KUKA KR, ABB, FANUC) ([`spherical`]); also solves wrist-centre
//!   targets for the graph method ([`solve_wrist_centre`]).
//! - [`SolverKind::IntersectingAxes`]: 6R with axes 1, 2 meeting and a
//!   spherical wrist, or the same read from the flange (a spherical shoulder
//!   with axes 5, 6 meeting) ([`chain`]).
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
//! Each geometric solution is polished by a few Newton steps, checked by FK,
//! then copied by whole turns within the joint limits (multi-turn joints).
//! An unreachable pose is a typed [`Unreachable`] with the distance by which
//! it is out of reach.

mod chain;
mod numeric;
mod spherical;
mod subproblems;

use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::fk::{fk_unchecked, jacobian_at};
use crate::model::RobotModel;
use chain::{screw, Chain6, Geo6, Kind6};
pub use numeric::{solve_numeric, NumericIkParams};
use spherical::SphericalArm;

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
                write!(f, "q{}={:.2}/", r.joint + 1, r.millideg as f64 / 1000.0)?;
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

/// The analytic 6R solver of a model, on the joints it does not fix.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ChainSolver {
    chain: Chain6,
    kind: Kind6,
    reversed: bool,
    base_from_flange0: Isometry3<f64>,
    /// The fixed (redundant) joint of a 7R arm: index, axis, point.
    redundant: Option<(usize, nalgebra::Vector3<f64>, Point3<f64>)>,
}

/// The IK solver a model derives once (kept in the model).
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Solver {
    Spherical(SphericalArm),
    Chain(ChainSolver),
}

/// The analytic IK of a model, derived once from its zero configuration; `None`: numeric only.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ClosedForm {
    solver: Solver,
    step_rad: f64,
}

impl ClosedForm {
    pub(crate) fn derive(model: &RobotModel) -> Option<ClosedForm> {
        let solver = match SphericalArm::derive(model) {
            Some(arm) => Solver::Spherical(arm),
            None => Solver::Chain(derive_chain(model)?),
        };
        Some(ClosedForm {
            solver,
            step_rad: DEFAULT_REDUNDANT_STEP_RAD,
        })
    }

    fn spherical(&self) -> Option<&SphericalArm> {
        match &self.solver {
            Solver::Spherical(arm) => Some(arm),
            Solver::Chain(_) => None,
        }
    }

    /// True when the model has a wrist centre that joints 1-3 place ([`solve_wrist_centre`]).
    pub(crate) fn has_wrist_centre(&self) -> bool {
        self.spherical().is_some()
    }
}

fn derive_chain(model: &RobotModel) -> Option<ChainSolver> {
    let (w, r, base_from_flange0) = spherical::screws(model)?;
    let n = w.len();
    let sub = |skip: Option<usize>| {
        let idx: Vec<usize> = (0..n).filter(|i| Some(*i) != skip).collect();
        Chain6 {
            w: std::array::from_fn(|j| w[idx[j]]),
            r: std::array::from_fn(|j| r[idx[j]]),
        }
    };
    let fixed: Vec<Option<usize>> = match n {
        6 => vec![None],
        7 => vec![Some(0), Some(6)],
        _ => return None,
    };
    // Prefer closed forms over the search, the chain as it is over reading it backwards.
    let mut best: Option<(u8, ChainSolver)> = None;
    for skip in fixed {
        let chain = sub(skip);
        for reversed in [false, true] {
            let c = if reversed { chain.reversed() } else { chain.clone() };
            let Some(kind) = c.classify() else { continue };
            let rank = u8::from(matches!(kind, Kind6::Search { .. })) * 2 + u8::from(reversed);
            if best.as_ref().is_none_or(|(b, _)| rank < *b) {
                best = Some((
                    rank,
                    ChainSolver {
                        chain: c,
                        kind,
                        reversed,
                        base_from_flange0,
                        redundant: skip.map(|j| (j, w[j], r[j])),
                    },
                ));
            }
        }
    }
    best.map(|(_, s)| s)
}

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

/// Keeps the IK settings of `from` in a model rebuilt from its parts.
pub(crate) fn carry_settings(from: &RobotModel, to: &mut RobotModel) {
    if let (Some(a), Some(b)) = (from.closed_form.as_ref(), to.closed_form.as_mut()) {
        b.step_rad = a.step_rad;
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

fn kind_of(kind: &Kind6) -> SolverKind {
    match kind {
        Kind6::Intersecting { .. } => SolverKind::IntersectingAxes,
        Kind6::ThreeParallel { .. } => SolverKind::ThreeParallel,
        Kind6::Search { .. } => SolverKind::Search1d,
    }
}

/// The redundant joint of a 7-axis arm and its grid values over the limits (spacing at most the step).
pub fn redundant_grid(model: &RobotModel) -> Option<(usize, Vec<f64>)> {
    let cf = model.closed_form.as_ref()?;
    let Solver::Chain(c) = &cf.solver else { return None };
    let (j, _, _) = c.redundant?;
    let [lo, hi] = model.joints[j].limits;
    let n = ((hi - lo) / cf.step_rad).ceil().max(1.0) as usize;
    Some((j, (0..=n).map(|k| lo + (hi - lo) * k as f64 / n as f64).collect()))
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

/// Whole turns of each labelled joint relative to the 2 pi window centred on its range.
fn turns_of(model: &RobotModel, q: &[f64], skip: Option<usize>) -> [i8; 6] {
    let mut turns = [0i8; 6];
    let labelled = (0..q.len()).filter(|i| Some(*i) != skip);
    for (t, i) in turns.iter_mut().zip(labelled) {
        let [lo, hi] = model.joints[i].limits;
        *t = ((q[i] - 0.5 * (lo + hi) + PI) / (2.0 * PI)).floor() as i8;
    }
    turns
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

impl ChainSolver {
    /// Geometric solutions (full joint vectors, angles in (-pi, pi], redundant joint = `t`) with labels.
    fn candidates(&self, base_from_flange: &Isometry3<f64>, t: Option<f64>) -> Result<Vec<(Vec<f64>, Branch)>, f64> {
        let full = base_from_flange * self.base_from_flange0.inverse();
        let h6 = match (self.redundant, t) {
            (Some((0, w, r)), Some(t)) => screw(&w, &r, t).inverse() * full,
            (Some((_, w, r)), Some(t)) => full * screw(&w, &r, t).inverse(),
            _ => full,
        };
        let h = if self.reversed { h6.inverse() } else { h6 };
        let geos = self.chain.solve(&self.kind, &h)?;
        let kind = kind_of(&self.kind);
        let out = geos
            .iter()
            .map(|g| {
                let Geo6 {
                    q,
                    mut shoulder,
                    elbow,
                    mut wrist,
                    root,
                    singular,
                } = *g;
                let mut q6 = q;
                if self.reversed {
                    q6.reverse();
                    std::mem::swap(&mut shoulder, &mut wrist);
                }
                let mut joints = q6.to_vec();
                let redundant = self.redundant.zip(t).map(|((j, _, _), t)| {
                    joints.insert(j, t);
                    RedundantSample {
                        joint: j as u8,
                        millideg: (t.to_degrees() * 1000.0).round() as i32,
                    }
                });
                let branch = Branch {
                    shoulder: if shoulder { Shoulder::Back } else { Shoulder::Front },
                    elbow: if elbow { Elbow::Down } else { Elbow::Up },
                    wrist: if wrist { Wrist::Flip } else { Wrist::NoFlip },
                    turns: [0; 6],
                    kind,
                    root,
                    redundant,
                    singular,
                };
                (joints, branch)
            })
            .collect();
        Ok(out)
    }
}

/// Copies of a geometric solution shifted by whole turns that fit the limits (joint `skip` left
/// as it is); else the smallest violation.
fn expand_turns(model: &RobotModel, base: &[f64], skip: Option<usize>, out: &mut Vec<Vec<f64>>) -> Option<(usize, f64)> {
    let mut options: Vec<Vec<f64>> = Vec::with_capacity(base.len());
    for (j, v) in base.iter().enumerate() {
        let [lo, hi] = model.joints[j].limits;
        let tol = 1e-9;
        if Some(j) == skip {
            options.push(vec![*v]);
            continue;
        }
        let mut opts = Vec::new();
        let mut best_violation = f64::INFINITY;
        for k in -3i32..=3 {
            let c = v + 2.0 * PI * k as f64;
            if c >= lo - tol && c <= hi + tol {
                opts.push(c.clamp(lo, hi));
            } else {
                best_violation = best_violation.min((lo - c).max(c - hi));
            }
        }
        if opts.is_empty() {
            return Some((j, best_violation));
        }
        options.push(opts);
    }
    let mut idx = vec![0usize; options.len()];
    loop {
        out.push(idx.iter().enumerate().map(|(j, i)| options[j][*i]).collect());
        let mut j = 0;
        while j < idx.len() {
            idx[j] += 1;
            if idx[j] < options[j].len() {
                break;
            }
            idx[j] = 0;
            j += 1;
        }
        if j == idx.len() {
            return None;
        }
    }
}

/// A few Newton steps on a geometric solution (joint `frozen` kept): near singular poses the
/// square roots of the subproblems cost half the digits, and nearly parallel axes (URDF round-off)
/// a little more; this restores them (accepted only while the error shrinks).
fn polish(model: &RobotModel, target: &Isometry3<f64>, q: &mut [f64], frozen: Option<usize>) {
    let mut f = fk_unchecked(model, q);
    let mut e = numeric::twist_error(target, &f.world_from_tool);
    for _ in 0..4 {
        let tcp = Point3::from(f.world_from_tool.translation.vector);
        let mut jac = jacobian_at(model, &f, model.flange, &tcp);
        if let Some(j) = frozen {
            jac = jac.remove_column(j);
        }
        // Pseudo-inverse with a cutoff: at a singular pose J loses a rank and plain damping would
        // amplify round-off along the lost direction.
        let Ok(pinv) = jac.pseudo_inverse(1e-9) else {
            return;
        };
        let dq = pinv * e;
        let mut trial = q.to_vec();
        let free = (0..q.len()).filter(|i| Some(*i) != frozen);
        for (i, d) in free.zip(dq.iter()) {
            trial[i] += d;
        }
        let ft = fk_unchecked(model, &trial);
        let et = numeric::twist_error(target, &ft.world_from_tool);
        if et.norm() >= e.norm() {
            return;
        }
        q.copy_from_slice(&trial);
        f = ft;
        e = et;
    }
}

fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation),
    )
}

/// Tally of one solve: solutions, geometric ones found, smallest miss and limit violation.
struct Tally {
    out: Vec<IkSolution>,
    geometric: usize,
    miss: f64,
    limit: Option<(usize, f64)>,
}

impl Tally {
    fn new() -> Self {
        Tally {
            out: Vec::new(),
            geometric: 0,
            miss: f64::INFINITY,
            limit: None,
        }
    }

    /// Checks, polishes and expands geometric candidates into solutions within the limits.
    fn add(&mut self, model: &RobotModel, target: &Isometry3<f64>, cands: Vec<(Vec<f64>, Option<Branch>)>, skip: Option<usize>) {
        let relabel = cands.iter().any(|(_, b)| b.is_some_and(|b| b.kind == SolverKind::SphericalWrist));
        let mut kept: Vec<Vec<f64>> = Vec::with_capacity(cands.len());
        for (mut q, mut branch) in cands {
            let (ep, er) = pose_error(&fk_unchecked(model, &q).world_from_tool, target);
            if ep > 1e-7 || er > 1e-7 {
                continue;
            }
            if ep > 1e-13 || er > 1e-13 {
                polish(model, target, &mut q, skip);
            }
            if kept
                .iter()
                .any(|k| k.iter().zip(&q).all(|(a, b)| subproblems::wrap(a - b).abs() < 1e-9))
            {
                continue;
            }
            self.geometric += 1;
            if relabel {
                // The spherical-wrist labels come from the geometry of the final configuration.
                branch = branch_of(model, &q);
            }
            let mut copies = Vec::new();
            if let Some((j, v)) = expand_turns(model, &q, skip, &mut copies) {
                if self.limit.is_none_or(|(_, b)| v < b) {
                    self.limit = Some((j, v));
                }
            }
            kept.push(q);
            self.out.extend(copies.into_iter().map(|joints| {
                let branch = branch.map(|mut b| {
                    b.turns = turns_of(model, &joints, skip);
                    b
                });
                IkSolution { joints, branch }
            }));
        }
    }

    fn finish(self) -> Result<Vec<IkSolution>, Unreachable> {
        if !self.out.is_empty() {
            return Ok(self.out);
        }
        Err(match (self.geometric, self.limit) {
            (g, Some((joint, by_rad))) if g > 0 => Unreachable {
                by_m: 0.0,
                cause: UnreachableCause::JointLimits { joint, by_rad },
            },
            _ => Unreachable {
                by_m: if self.miss.is_finite() { self.miss } else { 0.0 },
                cause: UnreachableCause::OutOfReach,
            },
        })
    }
}

/// A label the spherical-wrist candidates carry until [`Tally::add`] labels them from their geometry.
fn spherical_placeholder() -> Branch {
    Branch {
        shoulder: Shoulder::Front,
        elbow: Elbow::Up,
        wrist: Wrist::NoFlip,
        turns: [0; 6],
        kind: SolverKind::SphericalWrist,
        root: 0,
        redundant: None,
        singular: None,
    }
}

/// All IK solutions of a tool pose (see the module docs for the solver kinds).
///
/// # Performance
/// Closed forms: up to 8 geometric branches, each checked by one FK, then multi-turn copies
/// (a few microseconds per pose); 7-axis arms: that per grid sample of the redundant joint.
pub fn solve(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Result<Vec<IkSolution>, Unreachable> {
    match model.closed_form.as_ref().map(|c| &c.solver) {
        Some(Solver::Chain(c)) if c.redundant.is_some() => {
            let (_, grid) = redundant_grid(model).unwrap_or_default();
            solve_samples(model, world_from_tool, &grid)
        }
        Some(_) => solve_closed_form(model, world_from_tool),
        None => solve_numeric(model, world_from_tool, None, &NumericIkParams::default()),
    }
}

/// Every branch at each given value of the redundant joint of a 7-axis arm (one sample = one value);
/// for other models the same as [`solve_closed_form`].
pub fn solve_samples(
    model: &RobotModel,
    world_from_tool: &Isometry3<f64>,
    values: &[f64],
) -> Result<Vec<IkSolution>, Unreachable> {
    let Some(Solver::Chain(c)) = model.closed_form.as_ref().map(|c| &c.solver) else {
        return solve_closed_form(model, world_from_tool);
    };
    let Some((j, _, _)) = c.redundant else {
        return solve_closed_form(model, world_from_tool);
    };
    let base_from_flange = model.world_from_base.inverse() * world_from_tool * model.flange_from_tool.inverse();
    let mut tally = Tally::new();
    for &t in values {
        match c.candidates(&base_from_flange, Some(t)) {
            Ok(cands) => {
                let cands = cands.into_iter().map(|(q, b)| (q, Some(b))).collect();
                tally.add(model, world_from_tool, cands, Some(j));
            }
            Err(m) => tally.miss = tally.miss.min(m),
        }
    }
    tally.finish()
}

/// Analytic IK of a 6R model (see module docs); `Unreachable` with `NoConvergence` if the model has none.
pub fn solve_closed_form(model: &RobotModel, world_from_tool: &Isometry3<f64>) -> Result<Vec<IkSolution>, Unreachable> {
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
