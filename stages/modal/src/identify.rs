//! The `modal_fit` stage in one call: choose the band (the hammer's usable
//! bandwidth unless given), run pLSCF over the model orders, cluster the
//! stable poles into physical modes (`clusters`), refit narrow bands where
//! kept clusters overlap (close modes resolve better on their own lines),
//! refine the poles by maximum likelihood on all FRFs, fit LSFD residues,
//! and report modes with their stability and local fit error, every
//! cluster with why it was kept or dropped, and the MAC between the modes.

use serde::{Deserialize, Serialize};

use crate::clusters::{cluster_poles, ClusterVerdict, PoleCluster, SelectionParams};
use crate::error::{ModalError, Result};
use crate::frf::FrfData;
use crate::lscf::{self, FrfMatrix, SelectedPole, StabilityTolerances, StabilizationDiagram};
use crate::lsfd::{self, LsfdResult};

/// Parameters of `modal_fit`: band, model orders, stability and automatic pole selection, outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct ModalFitParams {
    /// Fitted band [lo, hi] in Hz; omit to use the hammer's usable band (time data) or the whole axis (measured FRFs).
    #[cfg_attr(feature = "schema", schemars(with = "Option<[f64; 2]>"))]
    pub band_hz: Option<(f64, f64)>,
    /// Usable band of the hammer: where the force spectrum is within this many dB of its peak.
    pub force_drop_db: f64,
    /// Lowest model order of the stabilization diagram.
    pub min_order: usize,
    /// Highest model order.
    pub max_order: usize,
    /// Stability tolerances between orders (keys of the same table).
    #[serde(flatten)]
    pub stability: StabilityTolerances,
    /// Automatic pole selection (keys of the same table).
    #[serde(flatten)]
    pub selection: SelectionParams,
    /// Levenberg-Marquardt iterations refining the selected poles on all FRFs (0: LSCF poles as they are).
    pub refine_iterations: usize,
    /// Also write `<recording>/frf.uff` (dataset 58, measured FRFs) and `<recording>/modes.uff` (dataset 55, mode shapes).
    pub uff: bool,
    /// Write the FRFs as binary UFF 58b instead of ASCII 58.
    pub uff_binary: bool,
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
            uff: false,
            uff_binary: false,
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
    /// Every cluster of stable poles (full band and narrow-band refits), increasing frequency.
    pub clusters: Vec<PoleCluster>,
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
    let mut clusters = cluster_poles(&diagram, &h, &params.selection);
    trim_band(frfs, params, &mut clusters);
    for group in overlapping_groups(&clusters) {
        refit_band(frfs, params, &mut clusters, &group);
    }
    clusters.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
    let mut modes: Vec<SelectedPole> = clusters
        .iter()
        .filter(|c| c.verdict == ClusterVerdict::Kept)
        .map(PoleCluster::selected)
        .collect();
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
        clusters,
        lsfd,
    })
}

/// Neighbouring modes closer than this many times the sum of their half
/// half-power bandwidths (zeta f) overlap: a third mode may hide between them.
const OVERLAP: f64 = 3.0;

/// Kept clusters (indices, increasing frequency) in runs whose neighbours overlap.
fn overlapping_groups(clusters: &[PoleCluster]) -> Vec<Vec<usize>> {
    let mut kept: Vec<usize> = (0..clusters.len())
        .filter(|&i| clusters[i].verdict == ClusterVerdict::Kept)
        .collect();
    kept.sort_by(|&a, &b| clusters[a].freq_hz.total_cmp(&clusters[b].freq_hz));
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for w in kept.windows(2) {
        let (a, b) = (&clusters[w[0]], &clusters[w[1]]);
        if b.freq_hz - a.freq_hz < OVERLAP * (a.zeta * a.freq_hz + b.zeta * b.freq_hz) {
            match groups.last_mut() {
                Some(g) if g.last() == Some(&w[0]) => g.push(w[1]),
                _ => groups.push(vec![w[0], w[1]]),
            }
        }
    }
    groups
}

/// Refit on the band below the modes' reach: above the highest kept mode
/// the usable band holds only noise, which costs the full-band model orders
/// that weak and close modes need. The trimmed fit's clusters replace the
/// full band's below its top when it keeps at least as many.
fn trim_band(frfs: &FrfData, params: &ModalFitParams, clusters: &mut Vec<PoleCluster>) {
    let kept: Vec<&PoleCluster> = clusters.iter().filter(|c| c.verdict == ClusterVerdict::Kept).collect();
    let Some(outer) = kept.first().map(|c| c.band_hz) else {
        return;
    };
    let df = frfs.freq_hz.get(1).copied().unwrap_or(0.0) - frfs.freq_hz.first().copied().unwrap_or(0.0);
    let reach = kept
        .iter()
        .map(|c| c.freq_hz + (6.0 * c.zeta * c.freq_hz).max(0.2 * c.freq_hz).max(30.0 * df))
        .fold(0.0f64, f64::max);
    if reach >= 0.8 * outer.1 {
        return;
    }
    let Some(trimmed) = refit_clusters(frfs, params, (outer.0, reach)) else {
        return;
    };
    let top = reach * (1.0 - params.selection.edge_rel);
    let count = |cs: &[&PoleCluster]| cs.iter().filter(|c| c.freq_hz <= top).count();
    let new_kept: Vec<&PoleCluster> = trimmed.iter().filter(|c| c.verdict == ClusterVerdict::Kept).collect();
    if count(&new_kept) < count(&kept) {
        return;
    }
    for c in clusters
        .iter_mut()
        .filter(|c| c.freq_hz <= top && c.verdict == ClusterVerdict::Kept)
    {
        c.verdict = ClusterVerdict::Refitted;
    }
    clusters.retain(|c| c.freq_hz > top || c.verdict != ClusterVerdict::TooFewOrders);
    clusters.extend(trimmed);
}

/// pLSCF and clustering on `band` (orders capped by its lines); `None` when it cannot be computed.
fn refit_clusters(frfs: &FrfData, params: &ModalFitParams, band: (f64, f64)) -> Option<Vec<PoleCluster>> {
    let h = FrfMatrix::from_frfs(frfs, band).ok()?;
    let max_order = params.max_order.min(h.freq_hz.len() / 2);
    if max_order < params.min_order + params.selection.min_stable_orders {
        return None;
    }
    let diagram = lscf::lscf(
        &h,
        params.min_order,
        max_order,
        frfs.added_decay_per_s,
        &params.stability,
    )
    .ok()?;
    Some(cluster_poles(&diagram, &h, &params.selection))
}

/// Narrow-band pLSCF around a group of overlapping clusters: a full-band
/// fit blends close modes until its order is high enough, so the clusters
/// the narrow band keeps inside the group's span replace the group.
fn refit_band(frfs: &FrfData, params: &ModalFitParams, clusters: &mut Vec<PoleCluster>, group: &[usize]) {
    let (first, last) = (&clusters[group[0]], &clusters[group[group.len() - 1]]);
    let outer = first.band_hz;
    let df = frfs.freq_hz.get(1).copied().unwrap_or(0.0) - frfs.freq_hz.first().copied().unwrap_or(0.0);
    let pad = (6.0 * first.zeta * first.freq_hz)
        .max(6.0 * last.zeta * last.freq_hz)
        .max(30.0 * df);
    // From the fit's lower edge: the real-coefficient basis stays well
    // conditioned only when the lines reach down towards 0 Hz.
    let lo = outer.0;
    let hi = (last.freq_hz + pad).min(outer.1);
    let span = (
        first.freq_hz * (1.0 - 2.0 * first.zeta),
        last.freq_hz * (1.0 + 2.0 * last.zeta),
    );
    let Some(refit) = refit_clusters(frfs, params, (lo, hi)) else {
        return;
    };
    let narrow: Vec<PoleCluster> = refit
        .into_iter()
        .filter(|c| c.freq_hz >= span.0 && c.freq_hz <= span.1)
        .collect();
    if !narrow.iter().any(|c| c.verdict == ClusterVerdict::Kept) {
        return;
    }
    for &g in group {
        clusters[g].verdict = ClusterVerdict::Refitted;
    }
    clusters.extend(narrow);
}

/// One row of `pole_clusters.parquet`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClusterRow {
    /// Cluster number, 1-based in increasing frequency.
    pub cluster: usize,
    /// Band the cluster was found in, Hz.
    pub band_hz: (f64, f64),
    /// Representative frequency, Hz.
    pub freq_hz: f64,
    /// Representative damping ratio.
    pub zeta: f64,
    /// Member poles (one per order).
    pub n_poles: usize,
    /// Lowest order with a member.
    pub first_order: usize,
    /// Highest order with a member.
    pub last_order: usize,
    /// Fraction of the orders from its first on with a member.
    pub stability: f64,
    /// Mean MAC of the members with the cluster's shape.
    pub mac_mean: f64,
    /// Enhanced FRF over CMIF at its peak; `None` when not checked or without a peak.
    pub indicator: Option<f64>,
    /// The mode it became, if kept.
    pub mode: Option<usize>,
    /// Why it was kept or dropped.
    pub reason: String,
}

/// One row of `mac.parquet`: MAC between two identified modes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MacRow {
    /// First mode, 1-based.
    pub mode_a: usize,
    /// Second mode, 1-based.
    pub mode_b: usize,
    /// |phi_a^H phi_b|^2 / ((phi_a^H phi_a)(phi_b^H phi_b)) over the LSFD residues.
    pub mac: f64,
}

impl ModalFit {
    /// Rows of `pole_clusters.parquet`, increasing frequency.
    pub fn cluster_rows(&self, params: &SelectionParams) -> Vec<ClusterRow> {
        let mut mode = 0;
        self.clusters
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let kept = c.verdict == ClusterVerdict::Kept;
                mode += usize::from(kept);
                ClusterRow {
                    cluster: i + 1,
                    band_hz: c.band_hz,
                    freq_hz: c.freq_hz,
                    zeta: c.zeta,
                    n_poles: c.n_poles,
                    first_order: c.orders.0,
                    last_order: c.orders.1,
                    stability: c.stability,
                    mac_mean: c.mac_mean,
                    indicator: (!c.indicator.is_nan()).then_some(c.indicator),
                    mode: kept.then_some(mode),
                    reason: c.verdict.reason(c, params),
                }
            })
            .collect()
    }

    /// Rows of `mac.parquet`: every ordered pair of modes.
    pub fn mac_rows(&self) -> Vec<MacRow> {
        let m = self.lsfd.auto_mac();
        let mut rows = Vec::new();
        for (a, row) in m.iter().enumerate() {
            for (b, &v) in row.iter().enumerate() {
                rows.push(MacRow {
                    mode_a: a + 1,
                    mode_b: b + 1,
                    mac: v,
                });
            }
        }
        rows
    }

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
