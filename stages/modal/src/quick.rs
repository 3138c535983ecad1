//! Quick single-mode estimates for a first look (thesis 5.2.2 before LSCF):
//! peak picking on the summed FRF magnitude, half-power bandwidth damping
//! zeta = (f2 - f1) / (2 f_n), and the circle fit (Kennedy-Pancu) on the
//! mobility of the channel with the largest peak, where damping follows from
//! the angles theta_a, theta_b subtended at the circle's centre by points
//! below and above resonance: eta = (w_a^2 - w_b^2) / (w_n^2 (tan(theta_a/2)
//! + tan(theta_b/2))), zeta = eta / 2.

use serde::{Deserialize, Serialize};

use crate::frf::{FrfData, FrfKind, C64};

/// A quick estimate of one mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuickMode {
    /// Frequency of the peak, Hz (parabolic interpolation between lines).
    pub freq_hz: f64,
    /// Half-power damping ratio (`None` when the peak's -3 dB points are not resolved).
    pub zeta_half_power: Option<f64>,
    /// Circle-fit natural frequency, Hz.
    pub circle_freq_hz: Option<f64>,
    /// Circle-fit damping ratio.
    pub circle_zeta: Option<f64>,
}

/// Peaks of the summed |H| in `band_hz` that stand `min_prominence_db` above
/// the lower of their neighbouring minima, with half-power and circle-fit damping.
pub fn peak_pick(frfs: &FrfData, band_hz: (f64, f64), min_prominence_db: f64) -> Vec<QuickMode> {
    let f = &frfs.freq_hz;
    let n = f.len();
    let sum: Vec<f64> = (0..n)
        .map(|k| frfs.channels.iter().map(|c| c.h[k].norm()).sum())
        .collect();
    let inside = |k: usize| f[k] >= band_hz.0 && f[k] <= band_hz.1 && f[k] > 0.0;
    let mob = frfs.converted(FrfKind::Mobility);
    let mut out = Vec::new();
    for k in 1..n.saturating_sub(1) {
        if !(inside(k) && sum[k] > sum[k - 1] && sum[k] >= sum[k + 1]) {
            continue;
        }
        let left_min = (0..k)
            .rev()
            .take_while(|&j| inside(j) && sum[j] <= sum[k])
            .map(|j| sum[j])
            .fold(f64::INFINITY, f64::min);
        let right_min = (k + 1..n)
            .take_while(|&j| inside(j) && sum[j] <= sum[k])
            .map(|j| sum[j])
            .fold(f64::INFINITY, f64::min);
        let base = left_min.max(right_min);
        if !base.is_finite() || 20.0 * (sum[k] / base).log10() < min_prominence_db {
            continue;
        }
        let (y0, y1, y2) = (sum[k - 1], sum[k], sum[k + 1]);
        let den = y0 - 2.0 * y1 + y2;
        let shift = if den != 0.0 {
            (0.5 * (y0 - y2) / den).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        let df = f[k + 1] - f[k];
        let fp = f[k] + shift * df;
        let best = (0..frfs.channels.len())
            .max_by(|&a, &b| frfs.channels[a].h[k].norm().total_cmp(&frfs.channels[b].h[k].norm()))
            .unwrap_or(0);
        let (cf, cz) = circle_fit(f, &mob.channels.get(best).map(|c| c.h.clone()).unwrap_or_default(), k).unzip();
        out.push(QuickMode {
            freq_hz: fp,
            zeta_half_power: half_power(f, &sum, k),
            circle_freq_hz: cf,
            circle_zeta: cz,
        });
    }
    out
}

/// Half-power damping of the peak at line `k` of magnitude `mag`.
pub fn half_power(f: &[f64], mag: &[f64], k: usize) -> Option<f64> {
    let level = mag[k] / std::f64::consts::SQRT_2;
    let lo = (0..k).rev().find(|&j| mag[j] < level)?;
    let hi = (k + 1..mag.len()).find(|&j| mag[j] < level)?;
    let interp = |a: usize, b: usize| f[a] + (level - mag[a]) / (mag[b] - mag[a]) * (f[b] - f[a]);
    let f1 = interp(lo, lo + 1);
    let f2 = interp(hi - 1, hi);
    Some((f2 - f1) / (f2 + f1))
}

/// Circle fit of a mobility FRF around line `k`: natural frequency and damping.
pub fn circle_fit(f: &[f64], mobility: &[C64], k: usize) -> Option<(f64, f64)> {
    if mobility.len() != f.len() || k < 3 || k + 3 >= f.len() {
        return None;
    }
    let peak = mobility[k].norm();
    let mut lo = k;
    while lo > 0 && k - lo < 8 && (mobility[lo - 1].norm() > 0.5 * peak || k - lo < 2) {
        lo -= 1;
    }
    let mut hi = k;
    while hi + 1 < f.len() && hi - k < 8 && (mobility[hi + 1].norm() > 0.5 * peak || hi - k < 2) {
        hi += 1;
    }
    let pts: Vec<C64> = mobility[lo..=hi].to_vec();
    let (centre, _radius) = kasa_circle(&pts)?;
    let ang: Vec<f64> = pts.iter().map(|p| (p - centre).arg()).collect();
    // Resonance where the angle sweeps fastest per unit omega^2.
    let mut best = (0, 0.0f64);
    for i in 0..pts.len() - 1 {
        let da = wrap(ang[i + 1] - ang[i]).abs();
        let dw2 = (f[lo + i + 1].powi(2) - f[lo + i].powi(2)).abs();
        let rate = da / dw2;
        if rate > best.1 {
            best = (i, rate);
        }
    }
    let i = best.0;
    let fr = ((f[lo + i].powi(2) + f[lo + i + 1].powi(2)) / 2.0).sqrt();
    let ar = ang[i] + 0.5 * wrap(ang[i + 1] - ang[i]);
    let mut etas = Vec::new();
    for b in 0..=i {
        for a in i + 1..pts.len() {
            let tb = wrap(ang[b] - ar).abs();
            let ta = wrap(ang[a] - ar).abs();
            let (fa, fb) = (f[lo + a], f[lo + b]);
            let den = fr * fr * ((ta / 2.0).tan() + (tb / 2.0).tan());
            if den > 0.0 && ta > 0.05 && tb > 0.05 && ta < 3.0 && tb < 3.0 {
                etas.push((fa * fa - fb * fb) / den);
            }
        }
    }
    if etas.is_empty() {
        return None;
    }
    etas.sort_by(f64::total_cmp);
    Some((fr, 0.5 * etas[etas.len() / 2]))
}

fn wrap(a: f64) -> f64 {
    let tau = 2.0 * std::f64::consts::PI;
    (a + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI
}

/// Algebraic (Kasa) least-squares circle through points of the complex plane.
fn kasa_circle(p: &[C64]) -> Option<(C64, f64)> {
    if p.len() < 3 {
        return None;
    }
    let a = nalgebra::DMatrix::from_fn(p.len(), 3, |i, j| match j {
        0 => p[i].re,
        1 => p[i].im,
        _ => 1.0,
    });
    let b = nalgebra::DVector::from_fn(p.len(), |i, _| -(p[i].norm_sqr()));
    let x = a.svd(true, true).solve(&b, 1e-14).ok()?;
    let c = C64::new(-x[0] / 2.0, -x[1] / 2.0);
    let r2 = c.norm_sqr() - x[2];
    (r2 > 0.0).then(|| (c, r2.sqrt()))
}
