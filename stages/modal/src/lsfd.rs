//! Least-squares frequency-domain residues (LSFD) for given poles: each FRF
//! is fitted as sum_r [A_r / (i w - lambda_r) + conj(A_r) / (i w - conj(lambda_r))]
//! times (i w)^p for its kind (p = 0 receptance, 1 mobility, 2 accelerance),
//! plus real lower and upper residual terms. One real least-squares design
//! matrix serves all channels. `refine_poles` then minimises the same
//! residual over the poles themselves (variable projection, Levenberg-
//! Marquardt): the maximum-likelihood estimate under output noise, which
//! removes the small damping bias of the linearised LSCF at low SNR. Also the
//! synthesized FRFs, their fit error, normalised real mode shapes and the
//! modal assurance criterion (MAC).

use nalgebra::DMatrix;
use serde::Serialize;

use crate::error::{ModalError, Result};
use crate::frf::{FrfChannel, FrfData, C64};
use crate::recording::{ChannelId, PointId};
use crate::sidecar::Sidecar;

/// Residues, shapes and the synthesized FRFs of an LSFD fit.
#[derive(Debug, Clone, PartialEq)]
pub struct LsfdResult {
    /// Poles used, continuous time, positive imaginary part.
    pub poles: Vec<C64>,
    /// `residues[r][c]`: residue of mode r at FRF channel c (in receptance form).
    pub residues: Vec<Vec<C64>>,
    /// Channels in the order of the residues.
    pub channels: Vec<(ChannelId, ChannelId)>,
    /// The FRFs synthesized from the model on the fitted lines.
    pub synthesized: FrfData,
    /// Relative fit error per channel: ||H - H_model|| / ||H|| over the band.
    pub fit_error: Vec<f64>,
    /// Relative fit error over all channels.
    pub total_fit_error: f64,
}

/// A mode shape at one point, for drawing it on the structure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PointShape {
    /// The point.
    pub point: PointId,
    /// Its position from the sidecar, metres.
    pub position_m: Option<[f64; 3]>,
    /// Displacement of the normalised real shape, structure frame.
    pub displacement: [f64; 3],
}

/// One row of `mode_shapes.parquet`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeShapeRow {
    /// Mode number, 1-based.
    pub mode: usize,
    /// Response channel name.
    pub channel: String,
    /// Reference channel name.
    pub reference: String,
    /// Real part of the residue.
    pub residue_re: f64,
    /// Imaginary part of the residue.
    pub residue_im: f64,
    /// Real normalised shape component (largest magnitude = 1).
    pub shape: f64,
}

/// Lines of `frfs` inside the band (0 Hz excluded: the residual terms are singular there).
fn band_lines(frfs: &FrfData, band_hz: (f64, f64)) -> Vec<usize> {
    (0..frfs.freq_hz.len())
        .filter(|&k| frfs.freq_hz[k] > 0.0 && frfs.freq_hz[k] >= band_hz.0 && frfs.freq_hz[k] <= band_hz.1)
        .collect()
}

/// Real design matrix (real parts stacked over imaginary parts) and its column norms.
fn design(freq_hz: &[f64], idx: &[usize], poles: &[C64], power: i32) -> (DMatrix<f64>, Vec<f64>) {
    let nm = poles.len();
    let ncol = 2 * nm + 2;
    let nl = idx.len();
    let mut a = DMatrix::<f64>::zeros(2 * nl, ncol);
    let mut cols = vec![C64::new(0.0, 0.0); ncol];
    for (row, &k) in idx.iter().enumerate() {
        let f = freq_hz[k];
        for (r, &lam) in poles.iter().enumerate() {
            let (re_col, im_col) = basis(f, lam, power);
            cols[2 * r] = re_col;
            cols[2 * r + 1] = im_col;
        }
        let iw = C64::new(0.0, 2.0 * std::f64::consts::PI * f);
        cols[2 * nm] = iw.powi(power - 2);
        cols[2 * nm + 1] = iw.powi(power);
        for (c, v) in cols.iter().enumerate() {
            a[(row, c)] = v.re;
            a[(nl + row, c)] = v.im;
        }
    }
    // Column scaling keeps the residual columns (w^-2 .. w^2) comparable.
    let norms: Vec<f64> = (0..ncol).map(|c| a.column(c).norm().max(f64::MIN_POSITIVE)).collect();
    for (c, n) in norms.iter().enumerate() {
        a.column_mut(c).scale_mut(1.0 / n);
    }
    (a, norms)
}

/// Measured FRFs on the band lines, real parts over imaginary parts, one column per channel.
fn measured(frfs: &FrfData, idx: &[usize]) -> DMatrix<f64> {
    let nl = idx.len();
    let mut b = DMatrix::<f64>::zeros(2 * nl, frfs.channels.len());
    for (c, ch) in frfs.channels.iter().enumerate() {
        for (row, &k) in idx.iter().enumerate() {
            b[(row, c)] = ch.h[k].re;
            b[(nl + row, c)] = ch.h[k].im;
        }
    }
    b
}

/// Residual B - A x of the linear fit for fixed poles (normal equations; A is well scaled).
fn projection_residual(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let ata = a.tr_mul(a);
    let atb = a.tr_mul(b);
    let x = ata.cholesky()?.solve(&atb);
    Some(b - a * x)
}

/// Refines poles by minimising the LSFD residual over them (Levenberg-Marquardt,
/// forward-difference Jacobian). Poles that would leave the stable half-plane
/// or move more than 2 % in frequency keep their starting value.
///
/// # Performance
/// Each iteration costs 2 x modes + 1 linear fits of all channels.
pub fn refine_poles(frfs: &FrfData, poles: &[C64], band_hz: (f64, f64), max_iter: usize) -> Result<Vec<C64>> {
    frfs.validate()?;
    let idx = band_lines(frfs, band_hz);
    let nm = poles.len();
    if nm == 0 || idx.len() < 2 * nm + 2 {
        return Ok(poles.to_vec());
    }
    let p = frfs.kind.power_of_iw();
    let b = measured(frfs, &idx);
    let scale: Vec<f64> = poles.iter().map(|l| l.norm()).collect();
    let to_poles = |theta: &[f64]| -> Vec<C64> {
        (0..nm)
            .map(|r| C64::new(theta[2 * r], theta[2 * r + 1]) * scale[r])
            .collect()
    };
    let residual = |theta: &[f64]| -> Option<DMatrix<f64>> {
        let (a, _) = design(&frfs.freq_hz, &idx, &to_poles(theta), p);
        projection_residual(&a, &b)
    };
    let mut theta: Vec<f64> = poles
        .iter()
        .zip(&scale)
        .flat_map(|(l, s)| [l.re / s, l.im / s])
        .collect();
    let Some(mut r0) = residual(&theta) else {
        return Ok(poles.to_vec());
    };
    let mut cost = r0.norm_squared();
    let mut mu = 1e-3;
    let np = 2 * nm;
    for _ in 0..max_iter {
        let mut jac: Vec<DMatrix<f64>> = Vec::with_capacity(np);
        for k in 0..np {
            let h = 1e-7 * theta[k].abs().max(1e-3);
            let mut t = theta.clone();
            t[k] += h;
            let Some(rk) = residual(&t) else {
                return Ok(poles.to_vec());
            };
            jac.push((rk - &r0) / h);
        }
        let jtj = nalgebra::DMatrix::from_fn(np, np, |i, j| jac[i].dot(&jac[j]));
        let jtr = nalgebra::DVector::from_fn(np, |i, _| jac[i].dot(&r0));
        let mut improved = false;
        for _ in 0..8 {
            let mut lhs = jtj.clone();
            for i in 0..np {
                lhs[(i, i)] += mu * jtj[(i, i)].max(f64::MIN_POSITIVE);
            }
            let Some(step) = lhs.lu().solve(&(-&jtr)) else {
                break;
            };
            let cand: Vec<f64> = theta.iter().zip(step.iter()).map(|(t, s)| t + s).collect();
            if let Some(rc) = residual(&cand) {
                let c = rc.norm_squared();
                if c < cost {
                    let rel = (cost - c) / cost;
                    theta = cand;
                    r0 = rc;
                    cost = c;
                    mu = (mu / 3.0).max(1e-9);
                    improved = rel > 1e-12;
                    break;
                }
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    Ok(to_poles(&theta)
        .into_iter()
        .zip(poles)
        .map(|(new, old)| {
            if new.re < 0.0 && new.im > 0.0 && (new.norm() - old.norm()).abs() <= 0.02 * old.norm() {
                new
            } else {
                *old
            }
        })
        .collect())
}

fn basis(freq_hz: f64, lambda: C64, power: i32) -> (C64, C64) {
    let iw = C64::new(0.0, 2.0 * std::f64::consts::PI * freq_hz);
    let k = iw.powi(power);
    let b = C64::new(1.0, 0.0) / (iw - lambda);
    let bc = C64::new(1.0, 0.0) / (iw - lambda.conj());
    ((b + bc) * k, (b - bc) * C64::new(0.0, 1.0) * k)
}

/// Fits residues for `poles` to every channel of `frfs` on the lines inside `band_hz`.
///
/// # Performance
/// One QR of a (2 lines) x (2 modes + 2) matrix, then one back-substitution per channel.
pub fn lsfd(frfs: &FrfData, poles: &[C64], band_hz: (f64, f64)) -> Result<LsfdResult> {
    frfs.validate()?;
    let idx = band_lines(frfs, band_hz);
    let nm = poles.len();
    let ncol = 2 * nm + 2;
    if idx.len() < ncol {
        return Err(ModalError::InvalidParameter {
            name: "band_hz".into(),
            reason: format!("{} lines for {} unknowns", idx.len(), ncol),
        });
    }
    let nl = idx.len();
    let nch = frfs.channels.len();
    let (a, norms) = design(&frfs.freq_hz, &idx, poles, frfs.kind.power_of_iw());
    let b = measured(frfs, &idx);
    let x = a
        .clone()
        .svd(true, true)
        .solve(&b, 1e-12)
        .map_err(|_| ModalError::Singular { stage: "lsfd".into() })?;
    let fitted = &a * &x;
    let mut residues = vec![vec![C64::new(0.0, 0.0); nch]; nm];
    let mut fit_error = Vec::with_capacity(nch);
    let (mut num, mut den) = (0.0, 0.0);
    let mut synth_channels = Vec::with_capacity(nch);
    for (c, ch) in frfs.channels.iter().enumerate() {
        for (r, res) in residues.iter_mut().enumerate() {
            res[c] = C64::new(x[(2 * r, c)] / norms[2 * r], x[(2 * r + 1, c)] / norms[2 * r + 1]);
        }
        let e = (0..2 * nl).map(|i| (b[(i, c)] - fitted[(i, c)]).powi(2)).sum::<f64>();
        let s = (0..2 * nl).map(|i| b[(i, c)].powi(2)).sum::<f64>();
        num += e;
        den += s;
        fit_error.push(if s > 0.0 { (e / s).sqrt() } else { 0.0 });
        synth_channels.push(FrfChannel {
            response: ch.response.clone(),
            reference: ch.reference.clone(),
            h: (0..nl).map(|i| C64::new(fitted[(i, c)], fitted[(nl + i, c)])).collect(),
            coherence: None,
        });
    }
    Ok(LsfdResult {
        poles: poles.to_vec(),
        residues,
        channels: frfs
            .channels
            .iter()
            .map(|c| (c.response.clone(), c.reference.clone()))
            .collect(),
        synthesized: FrfData {
            freq_hz: idx.iter().map(|&k| frfs.freq_hz[k]).collect(),
            kind: frfs.kind,
            channels: synth_channels,
            added_decay_per_s: 0.0,
            force_autospectrum: None,
        },
        fit_error,
        total_fit_error: if den > 0.0 { (num / den).sqrt() } else { 0.0 },
    })
}

impl LsfdResult {
    /// Real shape of mode `r`: residues rotated to their dominant phase, largest magnitude = 1.
    pub fn real_shape(&self, r: usize) -> Vec<f64> {
        real_normalised(&self.residues[r])
    }

    /// Rows of `mode_shapes.parquet`.
    pub fn shape_rows(&self) -> Vec<ModeShapeRow> {
        let mut rows = Vec::new();
        for (r, res) in self.residues.iter().enumerate() {
            let shape = real_normalised(res);
            for (c, (resp, refr)) in self.channels.iter().enumerate() {
                rows.push(ModeShapeRow {
                    mode: r + 1,
                    channel: resp.to_string(),
                    reference: refr.to_string(),
                    residue_re: res[c].re,
                    residue_im: res[c].im,
                    shape: shape[c],
                });
            }
        }
        rows
    }

    /// Mode `r` in space from the FRFs of one reference: per measured point
    /// its position (sidecar, `None` if not listed) and the real shape's
    /// displacement vector, the sum of each channel's component along its
    /// sensing direction (orthogonal axes assumed).
    pub fn shape_vectors(&self, r: usize, reference: &ChannelId, sidecar: &Sidecar) -> Vec<PointShape> {
        let idx: Vec<usize> = (0..self.channels.len())
            .filter(|&c| &self.channels[c].1 == reference)
            .collect();
        let shape = real_normalised(&idx.iter().map(|&c| self.residues[r][c]).collect::<Vec<_>>());
        let mut out: Vec<PointShape> = Vec::new();
        for (&c, v) in idx.iter().zip(shape) {
            let resp = &self.channels[c].0;
            let d = sidecar.direction(resp);
            let i = match out.iter().position(|p| p.point == resp.point) {
                Some(i) => i,
                None => {
                    out.push(PointShape {
                        point: resp.point.clone(),
                        position_m: sidecar.position_m(&resp.point),
                        displacement: [0.0; 3],
                    });
                    out.len() - 1
                }
            };
            for (k, dk) in d.iter().enumerate() {
                out[i].displacement[k] += v * dk;
            }
        }
        out
    }

    /// MAC matrix between the identified modes.
    pub fn auto_mac(&self) -> Vec<Vec<f64>> {
        self.residues
            .iter()
            .map(|a| self.residues.iter().map(|b| mac(a, b)).collect())
            .collect()
    }
}

/// Real shape from complex components: rotated by the phase that maximises
/// the real part's energy, scaled so the largest magnitude is 1.
pub fn real_normalised(v: &[C64]) -> Vec<f64> {
    // Principal direction of the points in the complex plane.
    let s2: C64 = v.iter().map(|c| c * c).sum();
    let rot = C64::from_polar(1.0, -0.5 * s2.arg());
    let re: Vec<f64> = v.iter().map(|c| (c * rot).re).collect();
    let (imax, _) = re.iter().enumerate().fold(
        (0, 0.0f64),
        |(bi, bv), (i, x)| {
            if x.abs() > bv {
                (i, x.abs())
            } else {
                (bi, bv)
            }
        },
    );
    let d = re.get(imax).copied().unwrap_or(1.0);
    if d == 0.0 {
        re
    } else {
        re.iter().map(|x| x / d).collect()
    }
}

/// Modal assurance criterion |a^H b|^2 / ((a^H a)(b^H b)).
pub fn mac(a: &[C64], b: &[C64]) -> f64 {
    let ab: C64 = a.iter().zip(b).map(|(x, y)| x.conj() * y).sum();
    let aa: f64 = a.iter().map(|x| x.norm_sqr()).sum();
    let bb: f64 = b.iter().map(|x| x.norm_sqr()).sum();
    if aa == 0.0 || bb == 0.0 {
        0.0
    } else {
        ab.norm_sqr() / (aa * bb)
    }
}

/// MAC of real vectors.
pub fn mac_real(a: &[f64], b: &[f64]) -> f64 {
    let ab: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let aa: f64 = a.iter().map(|x| x * x).sum();
    let bb: f64 = b.iter().map(|x| x * x).sum();
    if aa == 0.0 || bb == 0.0 {
        0.0
    } else {
        ab * ab / (aa * bb)
    }
}
