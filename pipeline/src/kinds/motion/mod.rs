//! Kinds of the motion family (`spindle-motion`).

mod movement_costs;

use crate::registry::StageKind;

/// The motion kinds.
pub static KINDS: &[&dyn StageKind] = &[&movement_costs::MovementCosts];
