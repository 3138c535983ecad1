//! Kinds of the mechanics family (`spindle-mechanics`).

mod compliance;
mod deburr_forces;
mod underactuated;

use crate::registry::StageKind;

/// The mechanics kinds.
pub static KINDS: &[&dyn StageKind] = &[
    &deburr_forces::DeburrForces,
    &compliance::Compliance,
    &underactuated::Underactuated,
];
