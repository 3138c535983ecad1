//! Blow handling of impact tests (thesis 5.2.1): trigger detection with
//! pre-trigger in continuous records, double-hit and overload/clipping
//! checks that reject a blow with its reason, DC removal from the
//! pre-trigger samples, and the force and exponential windows. The
//! exponential window w(t) = exp(-t/tau) shifts every pole by -1/tau; the
//! FRFs carry that decay rate so identification can remove it.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::error::{ModalError, Result};
use crate::recording::Recording;

/// Parameters of blow detection, checks and windows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct BlowParams {
    /// Trigger level as a fraction of the largest |force| of the record.
    pub trigger_fraction: f64,
    /// Samples kept before the trigger [s].
    pub pretrigger_s: f64,
    /// Block length per blow in samples, for continuous records.
    pub block_len: usize,
    /// A second force peak above this fraction of the first one is a double hit (blow rejected).
    pub double_hit_fraction: f64,
    /// Samples in a row at a channel's extreme value that count as clipping (blow rejected).
    pub clip_run: usize,
    /// Force window: force kept until this long after the trigger [s]; omit for none.
    pub force_window_s: Option<f64>,
    /// Exponential window's value at the end of the block; omit for none (its damping is removed in `modal_fit`).
    pub exponential_end: Option<f64>,
}

impl Default for BlowParams {
    fn default() -> Self {
        BlowParams {
            trigger_fraction: 0.1,
            pretrigger_s: 0.01,
            block_len: 2048,
            double_hit_fraction: 0.1,
            clip_run: 3,
            force_window_s: Some(0.02),
            exponential_end: None,
        }
    }
}

/// Why a blow was not used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum BlowRejection {
    /// A second impact followed the first one.
    DoubleHit {
        /// Time of the second peak after the trigger, seconds.
        second_peak_after_s: f64,
        /// Its height relative to the first peak.
        ratio: f64,
    },
    /// A channel sat at its extreme value (overload or ADC clipping).
    Clipped {
        /// The clipped channel.
        channel: String,
        /// Samples in a row at the extreme.
        run: usize,
    },
    /// The block is shorter than the others of the recording.
    Short {
        /// Its length in samples.
        len: usize,
    },
}

/// What happened to one blow.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlowReport {
    /// 1-based blow number in the recording.
    pub blow: usize,
    /// First sample of the block.
    pub start_sample: usize,
    /// Sample where the force crossed the trigger level.
    pub trigger_sample: usize,
    /// Largest force of the blow, N.
    pub peak_force_n: f64,
    /// `None` when the blow was used, else why not.
    pub rejection: Option<BlowRejection>,
    /// Largest deviation of the block's time stamps from the fitted sample clock, s (`None` without stamps).
    pub time_jitter_s: Option<f64>,
    /// Printed resolution of the time stamps, s (`None` without stamps).
    pub time_resolution_s: Option<f64>,
}

/// Finds blows in a continuous force record: each block starts
/// `pretrigger_s` before a trigger crossing and is `block_len` long.
pub fn detect_blows(force: &[f64], sample_rate_hz: f64, params: &BlowParams) -> Vec<Range<usize>> {
    let peak = force.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if peak == 0.0 || params.block_len == 0 {
        return Vec::new();
    }
    let level = params.trigger_fraction * peak;
    let pre = (params.pretrigger_s * sample_rate_hz).round() as usize;
    let mut blows = Vec::new();
    let mut i = 0;
    while i < force.len() {
        if force[i].abs() >= level {
            let start = i.saturating_sub(pre);
            let end = (start + params.block_len).min(force.len());
            if end - start == params.block_len {
                blows.push(start..end);
            }
            i = end;
        } else {
            i += 1;
        }
    }
    blows
}

/// The blocks of a recording: its own segmentation, else trigger detection.
pub fn blow_ranges(rec: &Recording, params: &BlowParams) -> Result<Vec<Range<usize>>> {
    let ranges = match &rec.blows {
        Some(b) => b.clone(),
        None => detect_blows(&rec.force.samples, rec.sample_rate_hz, params),
    };
    if ranges.is_empty() {
        return Err(ModalError::NoBlows {
            channel: format!("{}:{}", rec.name, rec.force.name),
            reason: "no trigger crossing with a full block after it".into(),
        });
    }
    Ok(ranges)
}

/// Checks one blow for double hits and clipping.
pub fn inspect_blow(rec: &Recording, blow: usize, range: Range<usize>, params: &BlowParams) -> BlowReport {
    let f = &rec.force.samples[range.clone()];
    let pre = ((params.pretrigger_s * rec.sample_rate_hz).round() as usize).min(f.len());
    let offset = if pre >= 4 { mean(&f[..pre]) } else { 0.0 };
    let (peak_idx, peak) = f.iter().enumerate().fold((0, 0.0f64), |(bi, bv), (i, v)| {
        let a = (v - offset).abs();
        if a > bv {
            (i, a)
        } else {
            (bi, bv)
        }
    });
    let level = params.trigger_fraction * peak;
    let trigger = f.iter().position(|v| (v - offset).abs() >= level).unwrap_or(peak_idx);
    let mut report = BlowReport {
        blow,
        start_sample: range.start,
        trigger_sample: range.start + trigger,
        peak_force_n: peak,
        rejection: None,
        time_jitter_s: rec.timing.as_ref().map(|t| t.jitter_s(range.clone())),
        time_resolution_s: rec.timing.as_ref().map(|t| t.resolution_s),
    };
    if let Some(run) = clip_run(f, params.clip_run) {
        report.rejection = Some(BlowRejection::Clipped {
            channel: rec.force.name.clone(),
            run,
        });
        return report;
    }
    for r in &rec.responses {
        if let Some(run) = clip_run(&r.channel.samples[range.clone()], params.clip_run) {
            report.rejection = Some(BlowRejection::Clipped {
                channel: r.id.to_string(),
                run,
            });
            return report;
        }
    }
    // The first pulse ends where the force falls back below the trigger level.
    let sign = (f[peak_idx] - offset).signum();
    let end = (peak_idx..f.len())
        .find(|&i| (f[i] - offset) * sign < level)
        .unwrap_or(f.len());
    let mut best = (0, 0.0f64);
    for (i, v) in f.iter().enumerate().skip(end) {
        let a = (v - offset) * sign;
        if a > best.1 {
            best = (i, a);
        }
    }
    if best.1 > params.double_hit_fraction * peak {
        report.rejection = Some(BlowRejection::DoubleHit {
            second_peak_after_s: (best.0 - trigger) as f64 / rec.sample_rate_hz,
            ratio: best.1 / peak,
        });
    }
    report
}

/// Longest run of samples at the channel's extreme value, if at least `min_run`.
fn clip_run(x: &[f64], min_run: usize) -> Option<usize> {
    if min_run < 2 || x.is_empty() {
        return None;
    }
    // Plain comparisons (not f64::max) so the scans vectorise; samples are finite here.
    let (mut min, mut max) = (x[0], x[0]);
    for &v in x {
        min = if v < min { v } else { min };
        max = if v > max { v } else { max };
    }
    let peak = max.abs().max(min.abs());
    let mut longest = 0;
    // Only an extreme near the channel's peak can be a rail (runs of exact zeros are not clipping).
    for extreme in [max, min] {
        if extreme.abs() < 0.5 * peak || extreme == 0.0 {
            continue;
        }
        let tol = 1e-9 * extreme.abs();
        // Fast path: a run needs at least `min_run` samples at the extreme in total.
        if x.iter().filter(|&&v| (v - extreme).abs() <= tol).count() < min_run {
            continue;
        }
        let mut run = 0usize;
        for &v in x {
            run = (run + 1) * usize::from((v - extreme).abs() <= tol);
            longest = longest.max(run);
        }
    }
    (longest >= min_run).then_some(longest)
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Removes the pre-trigger mean of a block (DC offset of the transducer).
pub fn remove_dc(block: &mut [f64], pretrigger_len: usize) {
    let n = pretrigger_len.min(block.len());
    if n >= 4 {
        let m = mean(&block[..n]);
        block.iter_mut().for_each(|v| *v -= m);
    }
}

/// Force window: keeps `keep` samples, then a half-cosine taper of `taper` samples, then zero.
pub fn apply_force_window(block: &mut [f64], keep: usize, taper: usize) {
    for (i, v) in block.iter_mut().enumerate() {
        if i >= keep + taper {
            *v = 0.0;
        } else if i >= keep {
            let x = (i - keep) as f64 / taper as f64;
            *v *= 0.5 * (1.0 + (std::f64::consts::PI * x).cos());
        }
    }
}

/// Decay rate 1/tau (1/s) of an exponential window that ends at `end_value` after `len` samples.
pub fn exponential_decay_rate(len: usize, sample_rate_hz: f64, end_value: f64) -> f64 {
    let duration_s = (len.max(2) - 1) as f64 / sample_rate_hz;
    (1.0 / end_value).ln() / duration_s
}

/// Multiplies a block by exp(-rate t), t from the block's first sample.
pub fn apply_exponential_window(block: &mut [f64], sample_rate_hz: f64, rate_per_s: f64) {
    let step = (-rate_per_s / sample_rate_hz).exp();
    let mut w = 1.0;
    for v in block.iter_mut() {
        *v *= w;
        w *= step;
    }
}
