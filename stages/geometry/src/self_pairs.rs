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

/// The rule: two capsules are checked against each other unless their bodies touch through a
/// joint, move as one rigid group (fixed joints), or already meet at the zero configuration
/// (clamped to the limits; they overlap by design). `capsules` may be any capsules on the
/// model's bodies (the planner's adds the tool's); the pairs index into it, `i < j`.
pub fn pairs_among(model: &PlainModel, capsules: &[LinkCapsule]) -> Vec<(usize, usize)> {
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
    let adjacent = |a: usize, b: usize| {
        a == b
            || model
                .adjacent
                .iter()
                .any(|&(p, c)| (p == a && c == b) || (p == b && c == a))
    };
    // Bodies joined by fixed joints move as one: compare their nearest moving ancestors.
    let rigid_root = |mut k: usize| {
        while model.bodies[k].joint().is_none() {
            match model.bodies[k].parent {
                Some(p) => k = p,
                None => break,
            }
        }
        k
    };
    let mut out = Vec::new();
    for i in 0..caps.len() {
        for j in (i + 1)..caps.len() {
            let (li, lj) = (capsules[i].link.0, capsules[j].link.0);
            let (ri, rj) = (rigid_root(li), rigid_root(lj));
            if adjacent(li, lj) || adjacent(ri, rj) || ri == rj {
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
