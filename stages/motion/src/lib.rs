//! Movement costs: redundancy-aware, collision-free motions between tasks.
pub mod adaptive;
pub mod catalog;
pub mod collision;
pub mod costs;
pub mod dijkstra;
pub mod generator;
pub mod law;
pub mod methods;
pub mod nelder_mead;
pub mod params;
pub mod redundancy;
pub mod repulsion;
pub mod roadmap;
pub mod scene;
