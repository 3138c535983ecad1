//! The self-collision rule: which capsule pairs of a robot are checked
//! against each other. Derived once per model from the plain model (so the
//! collision checks and the motion planners share one rule, see
//! [`crate::model::RobotModel::self_collision_pairs`]).

use crate::capsule::{capsule_capsule, Capsule};
use crate::fk::fk_unchecked;
use crate::plain::{LinkCapsule, PlainModel};

/// Capsule pairs checked for self-collision (indices into [`PlainModel::capsules`]).
pub(crate) fn derive_self_pairs(model: &PlainModel) -> Vec<(usize, usize)> {
    pairs_among(model, &model.capsules)
}

/// Joints from this index on are the wrist: a body they move is on the wrist side.
pub const FIRST_WRIST_JOINT: usize = 3;

/// Bodies fewer than this many actuated joints apart are not checked against each other: the
/// capsules over-approximate the links, so bodies joined through one or two joints (the upper
/// arm and the forearm, the forearm and the flange) meet there by design.
pub const MIN_JOINTS_APART: usize = 3;

/// Actuated joints on the tree path between two bodies.
fn joints_apart(model: &PlainModel, a: usize, b: usize) -> usize {
    let to_root = |mut k: usize| {
        let mut path = vec![k];
        while let Some(p) = model.bodies[k].parent {
            path.push(p);
            k = p;
        }
        path
    };
    let (pa, pb) = (to_root(a), to_root(b));
    let common = pa.iter().find(|k| pb.contains(k)).copied().unwrap_or(0);
    let count = |path: &[usize]| {
        path.iter()
            .take_while(|&&k| k != common)
            .filter(|&&k| model.bodies[k].joint().is_some())
            .count()
    };
    count(&pa) + count(&pb)
}

/// The rule: a capsule on the wrist side (its body moved by a joint from [`FIRST_WRIST_JOINT`]
/// on: wrist links, flange, tool) is checked against a capsule on the arm side (base and the
/// links the first three joints move) when their bodies are at least [`MIN_JOINTS_APART`]
/// actuated joints apart and the two are apart at the zero configuration (clamped to the
/// limits; capsules that overlap there overlap by design). Arm against arm and wrist against
/// wrist are not checked: their joints' limits keep them apart, and their capsules meet near the
/// joints. `capsules` may be any capsules on the model's bodies (the planner's add the tool's);
/// the pairs index into it, `i < j`.
pub fn pairs_among(model: &PlainModel, capsules: &[LinkCapsule]) -> Vec<(usize, usize)> {
    let mut wrist_side = vec![false; model.bodies.len()];
    for (k, b) in model.bodies.iter().enumerate() {
        let own = b.joint().is_some_and(|j| j >= FIRST_WRIST_JOINT);
        wrist_side[k] = own || b.parent.is_some_and(|p| wrist_side[p]);
    }
    let q: Vec<f64> = model
        .joints
        .iter()
        .map(|j| 0.0f64.clamp(j.limits[0], j.limits[1]))
        .collect();
    let fk = fk_unchecked(model, &q);
    let caps: Vec<Capsule> = capsules
        .iter()
        .map(|c| c.capsule.transformed(&fk.world_from_link[c.link.0]))
        .collect();
    let mut out = Vec::new();
    for i in 0..caps.len() {
        for j in (i + 1)..caps.len() {
            let (li, lj) = (capsules[i].link.0, capsules[j].link.0);
            if wrist_side[li] == wrist_side[lj] || joints_apart(model, li, lj) < MIN_JOINTS_APART {
                continue;
            }
            let (d, _, _) = capsule_capsule(&caps[i], &caps[j]);
            if d > 0.0 {
                out.push((i, j));
            }
        }
    }
    out
}
