//! Kinds of the modal family (`spindle-modal`, thesis 5.1-5.2): `frf`,
//! `modal_fit`, `joint_stiffness`, with the file reading they share.

pub mod frf;
pub mod ingest;
pub mod joint_stiffness;
pub mod modal_fit;
pub mod params;

use crate::registry::StageKind;

/// The modal kinds.
pub static KINDS: &[&dyn StageKind] = &[&frf::Frf, &modal_fit::ModalFitKind, &joint_stiffness::JointStiffness];
