//! Modal analysis of impact-hammer tests (thesis 5.1-5.2, Tables 12-14):
//! ingest, FRFs, modal identification, joint stiffness. Pure computation:
//! parsers take `&str`/`&[u8]`, nothing here touches files.
//!
//! # API for the pipeline
//!
//! - Ingest: [`csv::parse_csv_recording`] (CSV text + optional
//!   [`sidecar::Sidecar`] from TOML) -> [`recording::Recording`]; an MCAP
//!   reader fills the same struct. [`uff::parse_uff`] reads UFF 58 (ASCII and
//!   58b); [`frf_text::parse_frf_text`] reads plain-text FRF exports.
//!   [`recording::check_same_sample_rate`] checks the files of one test.
//! - Stage `frf`: [`frf::compute_frfs`]`(&Recording, &FrfParams)` ->
//!   [`frf::FrfResult`] (FRFs with coherence + one [`blows::BlowReport`] per
//!   blow); rows for `frf.parquet` by [`frf::FrfData::rows`].
//! - Stage `modal_fit`: [`identify::identify`]`(&FrfData, &ModalFitParams)`
//!   -> [`identify::ModalFit`] (stabilization diagram, modes, LSFD residues);
//!   rows by [`identify::ModalFit::mode_rows`] and
//!   [`lsfd::LsfdResult::shape_rows`]. Plots: [`plot::stabilization_svg`],
//!   [`plot::frf_comparison_svg`]. UFF output: [`uff::write_uff58`],
//!   [`uff::write_uff55`].
//! - Stage `joint_stiffness`: [`stiffness::joint_stiffness`]`(&[SelectedPole], &[JointSpec])`.
//! - Whole config: [`ModalParams`] (serde, `deny_unknown_fields`, thesis defaults).
//! - Synthetic data: [`synth::synthesize`]`(&HammerTestSpec, seed)`.

pub mod blows;
pub mod csv;
pub mod error;
pub mod frf;
pub mod frf_text;
pub mod identify;
pub mod lscf;
pub mod lsfd;
pub mod plot;
pub mod quick;
pub mod recording;
pub mod sidecar;
pub mod stiffness;
pub mod synth;
pub mod uff;

use serde::{Deserialize, Serialize};

pub use error::{ModalError, Result};
pub use frf::{compute_frfs, FrfData, FrfKind, FrfParams, C64};
pub use identify::{identify, ModalFit, ModalFitParams};
pub use recording::{Axis, ChannelId, PointId, Recording};

/// Parameters of the three modal stages, as read from a pipeline file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModalParams {
    /// `frf` stage.
    pub frf: FrfParams,
    /// `modal_fit` stage.
    pub fit: ModalFitParams,
    /// `joint_stiffness` stage: joints, inertias and the modes they dominate.
    pub joints: Vec<stiffness::JointSpec>,
}
