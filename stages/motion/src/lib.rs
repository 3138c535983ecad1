//! Movement costs: redundancy-aware, collision-free motions between tasks.
pub mod catalog;
pub mod collision;
pub mod dijkstra;
pub mod generator;
pub mod law;
pub mod nelder_mead;
pub mod redundancy;
