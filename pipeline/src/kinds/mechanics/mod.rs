//! Kinds of the mechanics family (`spindle-mechanics`).

mod deburr_forces;

use crate::registry::StageKind;

/// The mechanics kinds.
pub static KINDS: &[&dyn StageKind] = &[&deburr_forces::DeburrForces];
