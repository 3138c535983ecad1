//! Kinds of the motion family (`spindle-motion`).

use crate::registry::StageKind;

/// The motion kinds.
pub static KINDS: &[&dyn StageKind] = &[];
