//! Kinds of the motion family (`spindle-motion`).

mod catalog_tables;
mod compliance_option;
mod configuration_costs;
mod families;
mod movement_costs;
mod reach_scene;
mod trajectories;

use crate::registry::StageKind;

/// The motion kinds.
pub static KINDS: &[&dyn StageKind] = &[
    &movement_costs::MovementCosts,
    &configuration_costs::ConfigurationCosts,
    &trajectories::Trajectories,
    &catalog_tables::CatalogTables,
];
