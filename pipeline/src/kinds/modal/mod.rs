//! Kinds of the modal family (`spindle-modal`).

use crate::registry::StageKind;

/// The modal kinds.
pub static KINDS: &[&dyn StageKind] = &[];
