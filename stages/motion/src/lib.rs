//! Movement costs: redundancy-aware, collision-free motions between tasks.
