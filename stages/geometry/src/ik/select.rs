//! Which solver a model gets: the spherical-wrist closed form when it
//! applies (it also places wrist centres), else the first 6R chain kind
//! that fits the joint screws, for 7R arms with the first or last joint
//! fixed, preferring closed forms to the search and the chain as it is to
//! the chain read from the flange. Also the branch label of a configuration.

use nalgebra::{Isometry3, Point3, Vector3};

use super::chain::{screw, Chain6, Geo6, Kind6};
use super::spherical::{self, SphericalArm};
use super::subproblems;
use super::types::{Branch, Elbow, RedundantSample, Shoulder, SolverKind, Wrist, DEFAULT_REDUNDANT_STEP_RAD};
use crate::plain::PlainModel;

/// The analytic 6R solver of a model, on the joints it does not fix.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ChainSolver {
    chain: Chain6,
    pub(crate) kind: Kind6,
    pub(crate) reversed: bool,
    base_from_flange0: Isometry3<f64>,
    /// The fixed (redundant) joint of a 7R arm: index, axis, point.
    pub(crate) redundant: Option<(usize, Vector3<f64>, Point3<f64>)>,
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
    pub(crate) solver: Solver,
    pub(crate) step_rad: f64,
}

impl ClosedForm {
    pub(crate) fn derive(model: &PlainModel) -> Option<ClosedForm> {
        let solver = match SphericalArm::derive(model) {
            Some(arm) => Solver::Spherical(arm),
            None => Solver::Chain(derive_chain(model)?),
        };
        Some(ClosedForm {
            solver,
            step_rad: DEFAULT_REDUNDANT_STEP_RAD,
        })
    }

    pub(crate) fn spherical(&self) -> Option<&SphericalArm> {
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

fn derive_chain(model: &PlainModel) -> Option<ChainSolver> {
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

pub(crate) fn kind_of(kind: &Kind6) -> SolverKind {
    match kind {
        Kind6::Intersecting { .. } => SolverKind::IntersectingAxes,
        Kind6::ThreeParallel { .. } => SolverKind::ThreeParallel,
        Kind6::Search { .. } => SolverKind::Search1d,
    }
}

impl ChainSolver {
    /// Values of the redundant joint that put the far spherical point (wrist centre, or the
    /// shoulder seen from the flange) in the plane the next joint moves the arm in: near a
    /// stretched elbow the pose is reachable in a narrow band around these only.
    pub(crate) fn anchors(&self, base_from_flange: &Isometry3<f64>) -> Vec<f64> {
        let (Some((j, w, r)), Kind6::Intersecting { c, .. } | Kind6::Search { c }) = (self.redundant, self.kind) else {
            return Vec::new();
        };
        let full = base_from_flange * self.base_from_flange0.inverse();
        // Read from the flange the redundant joint turns about -w and the target is inverted.
        let (w, target) = match (j == 0, self.reversed) {
            (true, false) => (w, full),
            (false, true) => (-w, full.inverse()),
            _ => return Vec::new(),
        };
        let Some(towards) = (target * c - r).try_normalize(1e-12) else {
            return Vec::new();
        };
        subproblems::sp4(&towards, &w, &self.chain.w[0], 0.0)
            .map_or_else(|_| Vec::new(), |roots| roots.each().map(|(t, _)| t).collect())
    }

    /// Geometric solutions (full joint vectors, angles in (-pi, pi], redundant joint = `t`) with labels.
    pub(crate) fn candidates(
        &self,
        base_from_flange: &Isometry3<f64>,
        t: Option<f64>,
    ) -> Result<Vec<(Vec<f64>, Branch)>, f64> {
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
