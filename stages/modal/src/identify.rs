//! The `modal_fit` stage in one call: choose the band (the hammer's usable
//! bandwidth unless given), run pLSCF over the model orders, pick the
//! physical poles automatically, refine them by maximum likelihood on all
//! FRFs, fit LSFD residues, and report modes with
//! their stability and local fit error.

use serde::{Deserialize, Serialize};

use crate::error::{ModalError, Result};
use crate::frf::FrfData;
use crate::lscf::{self, FrfMatrix, SelectedPole, SelectionParams, StabilityTolerances, StabilizationDiagram};
use crate::lsfd::{self, LsfdResult};

/// Parameters of the `modal_fit` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModalFitParams {
    /// Fitted band, Hz; `None`: where the force spectrum is within `force_drop_db` of its peak
    /// (FRFs from time data), else the whole axis.
    pub band_hz: Option<(f64, f64)>,
    /// Usable-bandwidth criterion of the hammer spectrum, dB.
    pub force_drop_db: f64,
    /// Lowest model order of the stabilization diagram.
    pub min_order: usize,
    /// Highest model order (thesis-scale tests: 80).
    pub max_order: usize,
    /// Stability tolerances between orders.
    pub stability: StabilityTolerances,
    /// Automatic pole selection.
    pub selection: SelectionParams,
    /// Levenberg-Marquardt iterations refining the selected poles on all FRFs (0: LSCF poles as they are).
    pub refine_iterations: usize,
}

impl Default for ModalFitParams {
    fn default() -> Self {
        ModalFitParams {
            band_hz: None,
            force_drop_db: 20.0,
            min_order: 2,
            max_order: 80,
            stability: StabilityTolerances::default(),
            selection: SelectionParams::default(),
            refine_iterations: 20,
        }
    }
}

/// Result of an identification.
#[derive(Debug, Clone, PartialEq)]
pub struct ModalFit {
    /// Band fitted, Hz.
    pub band_hz: (f64, f64),
    /// The stabilization diagram.
    pub diagram: StabilizationDiagram,
    /// Physical poles, increasing frequency.
    pub modes: Vec<SelectedPole>,
    /// Residues, shapes and synthesized FRFs.
    pub lsfd: LsfdResult,
}

/// One row of `modes.parquet`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeRow {
    /// Recording name.
    pub recording: String,
    /// Mode number, 1-based, increasing frequency.
    pub mode: usize,
    /// Natural frequency, Hz.
    pub freq_hz: f64,
    /// Damping ratio (fraction; exponential window removed).
    pub zeta: f64,
    /// Fraction of model orders in which the pole is stable.
    pub stability: f64,
    /// Relative fit error of the synthesized FRFs around the mode (f (1 +- 3 zeta)).
    pub fit_error: f64,
}

/// Identifies the modes of a set of FRFs without any hint of where they are.
pub fn identify(frfs: &FrfData, params: &ModalFitParams) -> Result<ModalFit> {
    let band_hz = match params.band_hz {
        Some(b) => b,
        None => frfs.usable_band_hz(params.force_drop_db).unwrap_or_else(|| {
            let lo = frfs.freq_hz.iter().copied().find(|&f| f > 0.0).unwrap_or(0.0);
            (lo, frfs.freq_hz.last().copied().unwrap_or(0.0))
        }),
    };
    if !(band_hz.0 >= 0.0 && band_hz.1 > band_hz.0) {
        return Err(ModalError::InvalidParameter {
            name: "band_hz".into(),
            reason: format!("{band_hz:?} is empty"),
        });
    }
    let h = FrfMatrix::from_frfs(frfs, band_hz)?;
    let diagram = lscf::lscf(
        &h,
        params.min_order,
        params.max_order,
        frfs.added_decay_per_s,
        &params.stability,
    )?;
    let mut modes = lscf::select_poles(&diagram, &params.selection);
    // Residues are fitted to the windowed FRFs, so they use the windowed poles.
    let mut poles: Vec<_> = modes.iter().map(|m| m.lambda() - frfs.added_decay_per_s).collect();
    if params.refine_iterations > 0 {
        poles = lsfd::refine_poles(frfs, &poles, band_hz, params.refine_iterations)?;
        for (m, p) in modes.iter_mut().zip(&poles) {
            *m = m.with_lambda(p + frfs.added_decay_per_s);
        }
    }
    let lsfd = lsfd::lsfd(frfs, &poles, band_hz)?;
    Ok(ModalFit {
        band_hz,
        diagram,
        modes,
        lsfd,
    })
}

impl ModalFit {
    /// Rows of `modes.parquet`.
    pub fn mode_rows(&self, recording: &str, frfs: &FrfData) -> Vec<ModeRow> {
        self.modes
            .iter()
            .enumerate()
            .map(|(i, m)| ModeRow {
                recording: recording.to_string(),
                mode: i + 1,
                freq_hz: m.freq_hz,
                zeta: m.zeta,
                stability: m.stability,
                fit_error: self.local_fit_error(frfs, m),
            })
            .collect()
    }

    fn local_fit_error(&self, frfs: &FrfData, m: &SelectedPole) -> f64 {
        let half = (3.0 * m.zeta * m.freq_hz)
            .max(2.0 * (frfs.freq_hz.get(1).copied().unwrap_or(0.0) - frfs.freq_hz.first().copied().unwrap_or(0.0)));
        let synth = &self.lsfd.synthesized;
        let (mut num, mut den) = (0.0, 0.0);
        for (i, &f) in synth.freq_hz.iter().enumerate() {
            if (f - m.freq_hz).abs() > half {
                continue;
            }
            let Some(k) = frfs.freq_hz.iter().position(|&g| g == f) else {
                continue;
            };
            for (sc, mc) in synth.channels.iter().zip(&frfs.channels) {
                num += (mc.h[k] - sc.h[i]).norm_sqr();
                den += mc.h[k].norm_sqr();
            }
        }
        if den > 0.0 {
            (num / den).sqrt()
        } else {
            f64::NAN
        }
    }
}
