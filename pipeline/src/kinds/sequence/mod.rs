//! Kinds of the sequence family (`spindle-sequence`).

mod decode;
mod encode;
mod tours;

use crate::registry::StageKind;

/// The sequence kinds.
pub static KINDS: &[&dyn StageKind] = &[&tours::Sequence];
