//! Movement costs: redundancy-aware, collision-free motions between tasks.
pub mod dijkstra;
pub mod law;
pub mod nelder_mead;
pub mod redundancy;
