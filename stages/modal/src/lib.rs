//! Modal analysis of impact-hammer tests (thesis 5.1-5.2, Tables 12-14):
//! ingest, FRFs, modal identification, joint stiffness. Pure computation:
//! parsers take `&str`/`&[u8]`, nothing here touches files.
//!
//! # API for the pipeline
//!
//! Ingest (each returns typed errors naming the channel, row or line):
//! - [`csv::parse_csv_recording`]`(name, &str, Option<&Sidecar>) -> Recording`
//!   (columns `blow`?, `time_s`, `force_n`|`force_v`, `acc_<point>_<axis>[_v|_g]`;
//!   sample rate fitted over all time stamps by [`timing::fit_sample_rate`]);
//! - [`tdms::recording_from_tdms`]`(name, &[u8], Option<&Sidecar>)` (NI TDMS) and
//!   [`lab::parse_lvm`]`(name, &str, Option<&Sidecar>)` (LabVIEW LVM);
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
//! (stabilization diagram, pole clusters of [`clusters::cluster_poles`] with
//! why each was kept or dropped, LSFD residues, synthesized FRFs); rows by
//! [`identify::ModalFit::mode_rows`], [`identify::ModalFit::cluster_rows`],
//! [`identify::ModalFit::mac_rows`] and [`lsfd::LsfdResult::shape_rows`]
//! (positions: [`sidecar::sensor_rows`]); plots [`plot::stabilization_svg`] and
//! [`plot::frf_comparison_svg`] (SVG `String`s, PNG by [`plot::png_from_svg`]); UFF output
//! [`uff::write_frfs_uff58`] and [`uff::write_uff55`]; quick look
//! [`quick::peak_pick`].
//!
//! Stage `joint_stiffness`: [`stiffness::joint_stiffness`]`(&[SelectedPole], &[JointSpec]) -> Vec<StiffnessRow>`.
//!
//! Configuration: [`ModalParams`] (serde, `deny_unknown_fields`, thesis
//! defaults: H1, 2048-sample blocks, 10 ms pre-trigger, 20 ms force window,
//! orders 2-80). Synthetic tests: [`synth::synthesize`]`(&HammerTestSpec, seed)`.

pub mod blows;
pub mod clusters;
pub mod csv;
pub mod error;
pub mod frf;
pub mod frf_text;
pub mod identify;
pub mod lab;
pub mod lscf;
pub mod lsfd;
pub mod plot;
pub mod quick;
pub mod recording;
pub mod sidecar;
pub mod stiffness;
pub mod synth;
pub mod tdms;
pub mod timing;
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

impl ModalParams {
    /// Every out-of-range parameter at once (empty when the config is usable).
    pub fn validate(&self) -> Vec<ModalError> {
        let mut errors = Vec::new();
        let mut check = |ok: bool, name: &str, reason: String| {
            if !ok {
                errors.push(ModalError::InvalidParameter {
                    name: name.to_string(),
                    reason,
                });
            }
        };
        let b = &self.frf.blows;
        check(
            b.trigger_fraction > 0.0 && b.trigger_fraction <= 1.0,
            "frf.trigger_fraction",
            format!("{} is not in (0, 1]", b.trigger_fraction),
        );
        check(
            b.pretrigger_s >= 0.0,
            "frf.pretrigger_s",
            format!("{} s is negative", b.pretrigger_s),
        );
        check(
            b.block_len >= 16,
            "frf.block_len",
            format!("{} samples is too short", b.block_len),
        );
        check(
            b.double_hit_fraction > 0.0 && b.double_hit_fraction <= 1.0,
            "frf.double_hit_fraction",
            format!("{} is not in (0, 1]", b.double_hit_fraction),
        );
        check(
            b.clip_run >= 2,
            "frf.clip_run",
            format!("{} samples cannot show a plateau", b.clip_run),
        );
        if let Some(w) = b.force_window_s {
            check(w > 0.0, "frf.force_window_s", format!("{w} s is not positive"));
        }
        if let Some(e) = b.exponential_end {
            check(
                e > 0.0 && e <= 1.0,
                "frf.exponential_end",
                format!("{e} is not in (0, 1]"),
            );
        }
        let f = &self.fit;
        if let Some((lo, hi)) = f.band_hz {
            check(
                lo >= 0.0 && hi > lo,
                "fit.band_hz",
                format!("({lo}, {hi}) is not an increasing band"),
            );
        }
        check(
            f.force_drop_db > 0.0,
            "fit.force_drop_db",
            format!("{} dB is not positive", f.force_drop_db),
        );
        check(
            f.min_order >= 1 && f.min_order <= f.max_order,
            "fit.min_order",
            format!("{}..={} is not a range of orders", f.min_order, f.max_order),
        );
        check(
            f.max_order <= 400,
            "fit.max_order",
            format!("{} is above 400", f.max_order),
        );
        check(
            f.stability.freq_rel > 0.0 && f.stability.zeta_rel > 0.0,
            "fit.freq_rel, fit.zeta_rel",
            "tolerances must be positive".into(),
        );
        check(
            f.selection.cluster_rel > 0.0,
            "fit.cluster_rel",
            format!("{} is not positive", f.selection.cluster_rel),
        );
        check(
            (0.0..=1.0).contains(&f.selection.min_persistence),
            "fit.min_persistence",
            format!("{} is not in [0, 1]", f.selection.min_persistence),
        );
        check(
            f.selection.cluster_zeta_rel > 0.0 && f.selection.cluster_mac > 0.0,
            "fit.cluster_zeta_rel, fit.cluster_mac",
            "both must be positive".into(),
        );
        check(
            f.selection.duplicate_rel > 0.0 && f.selection.duplicate_mac > 0.0 && f.selection.duplicate_mac <= 1.0,
            "fit.duplicate_rel, fit.duplicate_mac",
            "duplicate_rel must be positive and duplicate_mac in (0, 1]".into(),
        );
        check(
            f.selection.zeta_max > 0.0,
            "fit.zeta_max",
            format!("{} is not positive", f.selection.zeta_max),
        );
        for (i, j) in self.joints.iter().enumerate() {
            check(
                j.inertia_kg_m2 > 0.0 && j.inertia_kg_m2.is_finite(),
                &format!("joints[{i}].inertia_kg_m2"),
                format!("{} kg m^2 is not positive", j.inertia_kg_m2),
            );
            check(
                j.mode >= 1,
                &format!("joints[{i}].mode"),
                "modes are numbered from 1".into(),
            );
        }
        errors
    }
}
