//! The spindle engine: pipeline files, planning, execution, caching, table IO.
//!
//! Layers, one way: `config` (raw TOML) -> `plan` (resolved, checked) ->
//! `exec` (items over rayon, cache, outputs). Stage kinds live in `kinds/`
//! and are listed by `registry`; table definitions come from `schemas/`.

pub mod cache;
pub mod cli_modal;
pub mod cli_robot;
pub mod cli_sequence;
pub mod config;
pub mod data;
pub mod describe;
pub mod error;
pub mod exec;
pub mod io;
pub mod kinds;
pub mod mcapio;
pub mod plan;
pub mod progress;
pub mod query;
pub mod registry;
pub mod report;
pub mod robots;
pub mod status;
pub mod tableio;
