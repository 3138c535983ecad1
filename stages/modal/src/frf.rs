//! FRF estimation from the blows of a recording (thesis 5.2.1): per blow the
//! force and responses are DC-corrected and windowed, transformed with
//! realfft, and the auto/cross spectra averaged over the accepted blows give
//! H1 = Sfx/Sff, H2 = Sxx/Sxf and Hv (magnitude sqrt(|H1||H2|), phase of H1)
//! with the ordinary coherence Sfx Sxf / (Sff Sxx). Channels run in parallel
//! (rayon), never inside one transform. Also the accelerance / mobility /
//! receptance views (A = i w V = -w^2 R).

use std::sync::Arc;

use nalgebra::Complex;
use rayon::prelude::*;
use realfft::{RealFftPlanner, RealToComplex};
use serde::{Deserialize, Serialize};

use crate::blows::{self, BlowParams, BlowRejection, BlowReport};
use crate::error::{ModalError, Result};
use crate::recording::{ChannelId, Recording};

/// Complex double used for spectra and FRFs.
pub type C64 = Complex<f64>;

/// Which motion quantity the FRF relates to force.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrfKind {
    /// Displacement / force, m/N.
    Receptance,
    /// Velocity / force, (m/s)/N.
    Mobility,
    /// Acceleration / force, (m/s^2)/N.
    Accelerance,
}

impl FrfKind {
    /// Power of (i w) that turns receptance into this kind.
    pub fn power_of_iw(self) -> i32 {
        match self {
            FrfKind::Receptance => 0,
            FrfKind::Mobility => 1,
            FrfKind::Accelerance => 2,
        }
    }
}

/// FRF estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub enum Estimator {
    /// Sfx / Sff: unbiased by output noise (the hammer-test default).
    H1,
    /// Sxx / Sxf: unbiased by input noise.
    H2,
    /// Geometric mean of H1 and H2 in magnitude, phase of H1.
    Hv,
}

/// Parameters of `frf`: estimator, blow detection, checks and windows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct FrfParams {
    /// FRF estimator averaged over the accepted blows.
    pub estimator: Estimator,
    /// Blow detection, checks and windows (keys of the same table).
    #[serde(flatten)]
    pub blows: BlowParams,
}

impl Default for FrfParams {
    fn default() -> Self {
        FrfParams {
            estimator: Estimator::H1,
            blows: BlowParams::default(),
        }
    }
}

/// One FRF between a reference and a response channel.
#[derive(Debug, Clone, PartialEq)]
pub struct FrfChannel {
    /// Response channel.
    pub response: ChannelId,
    /// Reference (excitation) point and direction.
    pub reference: ChannelId,
    /// FRF values at `FrfData::freq_hz`.
    pub h: Vec<C64>,
    /// Ordinary coherence at each line (absent for measured FRF imports without it).
    pub coherence: Option<Vec<f64>>,
}

/// A set of FRFs on one frequency axis.
#[derive(Debug, Clone, PartialEq)]
pub struct FrfData {
    /// Frequency lines, Hz, increasing.
    pub freq_hz: Vec<f64>,
    /// Quantity of the FRFs.
    pub kind: FrfKind,
    /// The FRFs.
    pub channels: Vec<FrfChannel>,
    /// Decay rate (1/s) an exponential window added to every pole; 0 without one.
    pub added_decay_per_s: f64,
    /// Averaged force autospectrum, N^2 per line (time-data FRFs only).
    pub force_autospectrum: Option<Vec<f64>>,
}

/// One row of `frf.parquet`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrfRow {
    /// Recording name.
    pub recording: String,
    /// Response channel name.
    pub channel: String,
    /// Reference channel name.
    pub reference: String,
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// Real part of the FRF.
    pub real: f64,
    /// Imaginary part of the FRF.
    pub imag: f64,
    /// Coherence (NaN when unknown).
    pub coherence: f64,
}

/// FRFs of a recording together with what happened to each blow.
#[derive(Debug, Clone, PartialEq)]
pub struct FrfResult {
    /// The averaged FRFs.
    pub frfs: FrfData,
    /// One report per blow, accepted or rejected.
    pub blows: Vec<BlowReport>,
}

impl FrfData {
    /// Checks that every channel has one value per frequency line.
    pub fn validate(&self) -> Result<()> {
        let n = self.freq_hz.len();
        for c in &self.channels {
            if c.h.len() != n || c.coherence.as_ref().is_some_and(|g| g.len() != n) {
                return Err(ModalError::FrfShape {
                    channel: c.response.to_string(),
                    len: c.h.len(),
                    expected: n,
                });
            }
            if let Some(i) = c.h.iter().position(|v| !(v.re.is_finite() && v.im.is_finite())) {
                return Err(ModalError::NonFinite {
                    channel: c.response.to_string(),
                    index: i,
                });
            }
        }
        if self.freq_hz.windows(2).any(|w| w[1] <= w[0]) {
            return Err(ModalError::InvalidParameter {
                name: "freq_hz".into(),
                reason: "frequency axis is not increasing".into(),
            });
        }
        Ok(())
    }

    /// The same FRFs as another kind (A = i w V = -w^2 R); the 0 Hz line becomes 0 where undefined.
    pub fn converted(&self, to: FrfKind) -> FrfData {
        let p = to.power_of_iw() - self.kind.power_of_iw();
        let factors: Vec<C64> = self
            .freq_hz
            .iter()
            .map(|&f| {
                let iw = C64::new(0.0, 2.0 * std::f64::consts::PI * f);
                if f == 0.0 && p < 0 {
                    C64::new(0.0, 0.0)
                } else {
                    iw.powi(p)
                }
            })
            .collect();
        let mut out = self.clone();
        out.kind = to;
        for c in &mut out.channels {
            c.h.iter_mut().zip(&factors).for_each(|(h, k)| *h *= k);
        }
        out
    }

    /// Band where the force autospectrum is within `drop_db` of its maximum
    /// (the hammer's usable bandwidth), skipping the 0 Hz line; `None` without a force spectrum.
    pub fn usable_band_hz(&self, drop_db: f64) -> Option<(f64, f64)> {
        let s = self.force_autospectrum.as_ref()?;
        let max = s.iter().skip(1).cloned().fold(0.0, f64::max);
        let limit = max * 10f64.powf(-drop_db / 10.0);
        let first = (1..s.len()).find(|&i| s[i] >= limit)?;
        let last = (first..s.len()).take_while(|&i| s[i] >= limit).last()?;
        Some((self.freq_hz[first], self.freq_hz[last]))
    }

    /// Rows of `frf.parquet` for this recording.
    pub fn rows(&self, recording: &str) -> Vec<FrfRow> {
        let mut rows = Vec::with_capacity(self.channels.len() * self.freq_hz.len());
        for c in &self.channels {
            let channel = c.response.to_string();
            let reference = c.reference.to_string();
            for (i, (&f, h)) in self.freq_hz.iter().zip(&c.h).enumerate() {
                rows.push(FrfRow {
                    recording: recording.to_string(),
                    channel: channel.clone(),
                    reference: reference.clone(),
                    freq_hz: f,
                    real: h.re,
                    imag: h.im,
                    coherence: c.coherence.as_ref().map_or(f64::NAN, |g| g[i]),
                });
            }
        }
        rows
    }
}

/// Estimates the FRFs of a recording (SI units) averaged over its accepted blows.
///
/// # Performance
/// One real FFT per channel and blow; channels in parallel. 33 channels x 3
/// blows x 2048 samples take about a millisecond.
pub fn compute_frfs(rec: &Recording, params: &FrfParams) -> Result<FrfResult> {
    rec.validate()?;
    let bp = &params.blows;
    if let Some(e) = bp.exponential_end {
        if !(e > 0.0 && e <= 1.0) {
            return Err(ModalError::InvalidParameter {
                name: "blows.exponential_end".into(),
                reason: format!("{e} is not in (0, 1]"),
            });
        }
    }
    let ranges = blows::blow_ranges(rec, bp)?;
    let n = ranges[0].len();
    let mut reports: Vec<BlowReport> = ranges
        .iter()
        .enumerate()
        .map(|(i, r)| blows::inspect_blow(rec, i + 1, r.clone(), bp))
        .collect();
    for (rep, r) in reports.iter_mut().zip(&ranges) {
        if r.len() != n && rep.rejection.is_none() {
            rep.rejection = Some(BlowRejection::Short { len: r.len() });
        }
    }
    let accepted: Vec<(usize, std::ops::Range<usize>)> = reports
        .iter()
        .zip(&ranges)
        .filter(|(rep, _)| rep.rejection.is_none())
        .map(|(rep, r)| (rep.trigger_sample - rep.start_sample, r.clone()))
        .collect();
    if accepted.is_empty() {
        return Err(ModalError::NoBlows {
            channel: format!("{}:{}", rec.name, rec.force.name),
            reason: format!("all {} blows rejected", reports.len()),
        });
    }
    let fs = rec.sample_rate_hz;
    let pre = (bp.pretrigger_s * fs).round() as usize;
    let decay = bp
        .exponential_end
        .map_or(0.0, |e| blows::exponential_decay_rate(n, fs, e));
    let fft: Arc<dyn RealToComplex<f64>> = RealFftPlanner::<f64>::new().plan_fft_forward(n);
    let nf = n / 2 + 1;

    let prepare = |x: &[f64], trigger: usize, is_force: bool, out: &mut Vec<f64>| {
        out.clear();
        out.extend_from_slice(x);
        blows::remove_dc(out, pre.min(trigger));
        if is_force {
            if let Some(w) = bp.force_window_s {
                let keep = trigger + (w * fs).round() as usize;
                blows::apply_force_window(out, keep, (keep / 10).max(2));
            }
        }
        if decay > 0.0 {
            blows::apply_exponential_window(out, fs, decay);
        }
    };
    let force_spectra: Vec<Vec<C64>> = accepted
        .iter()
        .map(|(trig, r)| {
            let mut buf = Vec::with_capacity(n);
            prepare(&rec.force.samples[r.clone()], *trig, true, &mut buf);
            let mut out = fft.make_output_vec();
            fft.process(&mut buf, &mut out)
                .expect("buffer lengths come from the plan");
            out
        })
        .collect();
    let mut sff = vec![0.0; nf];
    for fspec in &force_spectra {
        sff.iter_mut().zip(fspec).for_each(|(s, f)| *s += f.norm_sqr());
    }
    if sff.iter().all(|&v| v == 0.0) {
        return Err(ModalError::AllZeroForce {
            channel: rec.force.name.clone(),
        });
    }
    let channels: Vec<FrfChannel> = rec
        .responses
        .par_iter()
        .map(|resp| {
            let mut sfx = vec![C64::new(0.0, 0.0); nf];
            let mut sxx = vec![0.0; nf];
            let mut buf = Vec::with_capacity(n);
            let mut x = fft.make_output_vec();
            let mut scratch = fft.make_scratch_vec();
            for ((trig, r), fspec) in accepted.iter().zip(&force_spectra) {
                prepare(&resp.channel.samples[r.clone()], *trig, false, &mut buf);
                fft.process_with_scratch(&mut buf, &mut x, &mut scratch)
                    .expect("buffer lengths come from the plan");
                for k in 0..nf {
                    sfx[k] += fspec[k].conj() * x[k];
                    sxx[k] += x[k].norm_sqr();
                }
            }
            let mut h = Vec::with_capacity(nf);
            let mut coh = Vec::with_capacity(nf);
            for k in 0..nf {
                let h1 = if sff[k] > 0.0 {
                    sfx[k] / sff[k]
                } else {
                    C64::new(0.0, 0.0)
                };
                let cross = sfx[k].norm_sqr();
                let h2 = if cross > 0.0 {
                    sfx[k] * (sxx[k] / cross)
                } else {
                    C64::new(0.0, 0.0)
                };
                let g = if sff[k] * sxx[k] > 0.0 {
                    (cross / (sff[k] * sxx[k])).min(1.0)
                } else {
                    0.0
                };
                h.push(match params.estimator {
                    Estimator::H1 => h1,
                    Estimator::H2 => h2,
                    Estimator::Hv => {
                        let m = (h1.norm() * h2.norm()).sqrt();
                        if h1.norm() > 0.0 {
                            h1 * (m / h1.norm())
                        } else {
                            h1
                        }
                    }
                });
                coh.push(g);
            }
            FrfChannel {
                response: resp.id.clone(),
                reference: rec.reference.clone(),
                h,
                coherence: Some(coh),
            }
        })
        .collect();
    let df = fs / n as f64;
    let scale = 1.0 / accepted.len() as f64;
    Ok(FrfResult {
        frfs: FrfData {
            freq_hz: (0..nf).map(|k| k as f64 * df).collect(),
            kind: FrfKind::Accelerance,
            channels,
            added_decay_per_s: decay,
            force_autospectrum: Some(sff.iter().map(|s| s * scale).collect()),
        },
        blows: reports,
    })
}
