//! The table definitions, one module per stage family.

mod engine;
mod mechanics;
mod modal;
mod motion;
mod sequence;

use crate::TableDef;

/// Every table spindle knows, inputs and outputs, family by family.
pub fn all() -> impl Iterator<Item = &'static TableDef> {
    engine::TABLES
        .iter()
        .chain(mechanics::TABLES)
        .chain(motion::TABLES)
        .chain(sequence::TABLES)
        .chain(modal::TABLES)
}
