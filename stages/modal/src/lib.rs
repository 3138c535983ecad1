//! Modal analysis of impact-hammer tests (thesis 5.1-5.2, Tables 12-14):
//! ingest, FRFs, modal identification, joint stiffness. Pure computation:
//! parsers take `&str`/`&[u8]`, nothing here touches files.
//!
//! # API for the pipeline
//!
//! Ingest (each returns typed errors naming the channel, row or line):
//! - [`csv::parse_csv_recording`]`(name, &str, Option<&Sidecar>) -> Recording`
//!   (columns `blow`?, `time_s`, `force_n`|`force_v`, `acc_<point>_<axis>[_v|_g]`);
//!   [`sidecar::Sidecar::from_toml`] for the sensor sidecar. An MCAP reader
//!   fills [`recording::Recording`] directly and calls
//!   [`recording::Recording::into_physical`] for volts.
//! - [`uff::parse_uff`]`(&[u8]) -> Vec<UffDataset>` (58 and 58b), then
//!   [`uff::frfs_from_uff58`] (FRFs) or [`uff::recording_from_uff58`] (time data).
//! - [`frf_text::parse_frf_text`]`(&[u8]) -> TextFrf` and
//!   [`frf_text::frf_data_from_text`] for plain-text FRF exports.
//! - [`recording::check_same_sample_rate`] across the files of one test.
//!
//! Stage `frf`: [`frf::compute_frfs`]`(&Recording, &FrfParams) -> FrfResult`
//! (averaged FRFs with coherence, one [`blows::BlowReport`] per blow with the
//! rejection reason); table rows by [`frf::FrfData::rows`]; views by
//! [`frf::FrfData::converted`].
//!
//! Stage `modal_fit`: [`identify::identify`]`(&FrfData, &ModalFitParams) -> ModalFit`
//! (stabilization diagram, physical poles chosen automatically, LSFD
//! residues, synthesized FRFs); rows by [`identify::ModalFit::mode_rows`] and
//! [`lsfd::LsfdResult::shape_rows`]; plots [`plot::stabilization_svg`] and
//! [`plot::frf_comparison_svg`] (SVG `String`s); UFF output
//! [`uff::write_frfs_uff58`] and [`uff::write_uff55`]; quick look
//! [`quick::peak_pick`].
//!
//! Stage `joint_stiffness`: [`stiffness::joint_stiffness`]`(&[SelectedPole], &[JointSpec]) -> Vec<StiffnessRow>`.
//!
//! Configuration: [`ModalParams`] (serde, `deny_unknown_fields`, thesis
//! defaults: H1, 2048-sample blocks, 10 ms pre-trigger, 20 ms force window,
//! orders 2-80). Synthetic tests: [`synth::synthesize`]`(&HammerTestSpec, seed)`.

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
