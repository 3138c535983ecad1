//! Reading and writing the engine's structured inputs: the forms a stage
//! input takes on disk, decoded into the typed data of the stage crates
//! (and encoded back), so the stage adapters in `kinds/` only decode, call
//! the stage and encode.

pub(crate) mod catalog;
pub(crate) mod mechanics;
