//! The sample clock of a recording from its printed time stamps: the rate
//! is the least-squares slope of time over sample index in each block (not
//! one time step, which an export's rounding distorts), blocks whose rates
//! agree within [`RATE_REL_TOL`] share one rate (their joint slope), and a
//! stamp may sit off its block's fitted line by up to half the printed
//! resolution (the rounding of the export). Stamps that go backwards, jump
//! by more than a step or stray further are errors naming the channel and
//! row.

use std::ops::Range;

use crate::error::{ModalError, Result};

/// Relative rate difference under which blocks and files count as one sample rate.
pub const RATE_REL_TOL: f64 = 1e-4;

/// The clock fitted to the time stamps of one recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// Resolution of the printed stamps, s (10^-decimals of the finest stamp).
    pub resolution_s: f64,
    /// Per sample: stamp minus its block's fitted line, s.
    pub residual_s: Vec<f64>,
}

impl Timing {
    /// Largest |residual| over `range`, s.
    pub fn jitter_s(&self, range: Range<usize>) -> f64 {
        self.residual_s
            .get(range)
            .unwrap_or(&[])
            .iter()
            .fold(0.0f64, |m, r| m.max(r.abs()))
    }
}

/// Resolution of one printed number: 10^-(digits after the point), scaled by its exponent.
pub fn printed_resolution(text: &str) -> f64 {
    let t = text.trim();
    let (mantissa, exp) = match t.find(['e', 'E']) {
        Some(i) => (&t[..i], t[i + 1..].parse::<i32>().unwrap_or(0)),
        None => (t, 0),
    };
    let decimals = mantissa.split_once('.').map_or(0, |(_, d)| d.len()) as i32;
    10f64.powi(exp - decimals)
}

/// Least-squares slope and intercept of `t` over 0, 1, 2, ...
fn line_fit(t: &[f64]) -> (f64, f64) {
    let n = t.len() as f64;
    let ibar = (n - 1.0) / 2.0;
    let tbar = t.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, &v) in t.iter().enumerate() {
        let di = i as f64 - ibar;
        sxy += di * (v - tbar);
        sxx += di * di;
    }
    let slope = sxy / sxx;
    (slope, tbar - slope * ibar)
}

/// Fits the sample rate of `time` (blocks `segments`, each its own clock
/// start). `channel` names the time column in errors; `row_of(i)` gives the
/// source row of sample `i`. Returns the common rate and the clock report.
pub fn fit_sample_rate(
    channel: &str,
    time: &[f64],
    resolution_s: f64,
    segments: &[Range<usize>],
    row_of: impl Fn(usize) -> usize,
) -> Result<(f64, Timing)> {
    let mut slopes: Vec<(usize, f64)> = Vec::new();
    for (b, s) in segments.iter().enumerate() {
        let t = &time[s.clone()];
        for i in 1..t.len() {
            if t[i] <= t[i - 1] {
                return Err(ModalError::NonMonotonicTime {
                    channel: channel.to_string(),
                    row: row_of(s.start + i),
                    time_s: t[i],
                    prev_s: t[i - 1],
                });
            }
        }
        if t.len() < 2 {
            continue;
        }
        let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_by(f64::total_cmp);
        let typical = steps[steps.len() / 2];
        for i in 1..t.len() {
            let step = t[i] - t[i - 1];
            if step > 1.5 * typical + resolution_s {
                return Err(ModalError::TimeGap {
                    channel: channel.to_string(),
                    row: row_of(s.start + i),
                    step_s: step,
                    expected_s: typical,
                });
            }
        }
        slopes.push((b, line_fit(t).0));
    }
    let Some(&(b0, first)) = slopes.first() else {
        return Err(ModalError::UnequalLength {
            channel: channel.to_string(),
            len: time.len().min(1),
            expected: 2,
        });
    };
    for &(b, s) in &slopes[1..] {
        if (s - first).abs() > RATE_REL_TOL * first {
            return Err(ModalError::SampleRateMismatch {
                channel: format!("{channel} of blow {}", b + 1),
                rate_hz: 1.0 / s,
                expected_hz: 1.0 / first,
                expected_from: format!("blow {}", b0 + 1),
            });
        }
    }
    // Joint slope: blocks weighted by their sum of squared index deviations.
    let (mut num, mut den) = (0.0, 0.0);
    for s in segments.iter().filter(|s| s.len() >= 2) {
        let n = s.len() as f64;
        let sxx = n * (n * n - 1.0) / 12.0;
        num += line_fit(&time[s.clone()]).0 * sxx;
        den += sxx;
    }
    let dt = num / den;
    let mut residual_s = vec![0.0; time.len()];
    for s in segments.iter().filter(|s| s.len() >= 2) {
        // Rounding moves a stamp by at most half the resolution; the fitted
        // line itself is uncertain by up to about 3 x 2 / sqrt(n) rounding
        // standard deviations (res / sqrt(12)) at the block's ends.
        let n = s.len() as f64;
        let tol = (resolution_s * (0.5 + 6.0 / (12.0 * n).sqrt())).max(1e-6 * dt);
        let (slope, intercept) = line_fit(&time[s.clone()]);
        for (k, i) in s.clone().enumerate() {
            let r = time[i] - (intercept + slope * k as f64);
            if r.abs() > tol + 4.0 * f64::EPSILON * time[i].abs() {
                return Err(ModalError::IrregularTime {
                    channel: channel.to_string(),
                    row: row_of(i),
                    off_s: r,
                    resolution_s,
                });
            }
            residual_s[i] = r;
        }
    }
    Ok((
        1.0 / dt,
        Timing {
            resolution_s,
            residual_s,
        },
    ))
}

/// Whether two rates are one rate of one test.
pub fn same_rate(a: f64, b: f64) -> bool {
    (a - b).abs() <= RATE_REL_TOL * a.abs().max(b.abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stamps(fs: f64, n: usize, decimals: usize) -> (Vec<f64>, f64) {
        let text: Vec<String> = (0..n).map(|i| format!("{:.*}", decimals, i as f64 / fs)).collect();
        let res = text.iter().map(|t| printed_resolution(t)).fold(f64::INFINITY, f64::min);
        (text.iter().map(|t| t.parse().unwrap()).collect(), res)
    }

    #[test]
    fn resolution_of_fixed_and_scientific_stamps() {
        assert_eq!(printed_resolution("0.000039"), 1e-6);
        assert_eq!(printed_resolution("12"), 1.0);
        assert!((printed_resolution("3.90625e-05") - 1e-10).abs() < 1e-22);
    }

    #[test]
    fn rounded_stamps_give_the_true_rate() {
        for decimals in [6usize, 9, 12] {
            let (t, res) = stamps(25_600.0, 5000, decimals);
            let (fs, timing) = fit_sample_rate("time_s", &t, res, &[0..t.len()], |i| i + 2).unwrap();
            assert!(
                (fs - 25_600.0).abs() < 1e-3 * 10f64.powi(9 - decimals as i32),
                "{decimals}: {fs}"
            );
            assert!(timing.jitter_s(0..t.len()) <= 0.55 * res);
        }
    }

    #[test]
    fn backwards_and_gaps_name_the_row() {
        let (mut t, res) = stamps(1000.0, 100, 6);
        t[40] = t[38];
        let e = fit_sample_rate("time_s", &t, res, &[0..100], |i| i + 2).unwrap_err();
        assert!(matches!(e, ModalError::NonMonotonicTime { row: 42, .. }), "{e}");
        let (mut t, res) = stamps(1000.0, 100, 6);
        t.remove(50);
        let e = fit_sample_rate("time_s", &t, res, &[0..99], |i| i + 2).unwrap_err();
        assert!(matches!(e, ModalError::TimeGap { row: 52, .. }), "{e}");
    }

    #[test]
    fn blocks_of_different_rates_are_an_error_and_close_ones_are_one() {
        let (a, res) = stamps(1000.0, 200, 9);
        let (b, _) = stamps(1000.05, 200, 9);
        let mut t = a.clone();
        t.extend(&b);
        let (fs, _) = fit_sample_rate("time_s", &t, res, &[0..200, 200..400], |i| i).unwrap();
        assert!((fs - 1000.025).abs() < 1e-3, "{fs}");
        let (c, _) = stamps(1001.0, 200, 9);
        let mut t = a;
        t.extend(&c);
        let e = fit_sample_rate("time_s", &t, res, &[0..200, 200..400], |i| i).unwrap_err();
        assert!(
            e.to_string().contains("blow 2") && e.to_string().contains("blow 1"),
            "{e}"
        );
    }
}
