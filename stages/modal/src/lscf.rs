//! Poly-reference least-squares complex-frequency estimator (pLSCF; Guillaume
//! et al. 2003, Peeters et al. 2004) over a range of model orders, and the
//! stabilization diagram. Right matrix-fraction model in the z-domain,
//! H_o(w) = B_o(W) A(W)^-1 with W = exp(i w dt), dt = 1 / (2 f_max), real
//! matrix coefficients, unit weighting. The reduced normal equations
//! M = sum_o (T_o - S_o^T R^-1 S_o) are Toeplitz in the basis lags, so they
//! are built once from 2N+1 lag sums; with R = L L^T and G_o = L^-1 S_o the
//! matrix of every order n is a leading block of T minus a running sum of
//! outer products of the rows of G_o. All orders up to N therefore cost about
//! as much as order N alone. Poles are the eigenvalues of the block companion
//! matrix, lambda = ln(z) / dt.

use nalgebra::linalg::balancing::balance_parlett_reinsch;
use nalgebra::linalg::Schur;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::{ModalError, Result};
use crate::frf::{FrfData, C64};

/// One pole of one model order in the stabilization diagram.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StabilizationPole {
    /// Model order (denominator degree).
    pub order: usize,
    /// Continuous-time pole, 1/s (exponential-window decay removed).
    pub lambda_re: f64,
    /// Imaginary part of the pole, rad/s.
    pub lambda_im: f64,
    /// Undamped natural frequency |lambda| / 2 pi, Hz.
    pub freq_hz: f64,
    /// Damping ratio -Re(lambda) / |lambda|.
    pub zeta: f64,
    /// Stability against the previous order.
    pub status: PoleStatus,
}

impl StabilizationPole {
    /// The pole as a complex number.
    pub fn lambda(&self) -> C64 {
        C64::new(self.lambda_re, self.lambda_im)
    }
}

/// Stability class of a pole relative to the previous model order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PoleStatus {
    /// No pole of the previous order within the frequency tolerance.
    New,
    /// Frequency stable, damping not.
    Frequency,
    /// Frequency and damping stable.
    Stable,
}

/// Tolerances that define a stable pole.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct StabilityTolerances {
    /// Relative frequency change allowed between consecutive orders for a stable pole.
    pub freq_rel: f64,
    /// Relative damping change allowed between consecutive orders for a stable pole.
    pub zeta_rel: f64,
}

impl Default for StabilityTolerances {
    fn default() -> Self {
        StabilityTolerances {
            freq_rel: 0.005,
            zeta_rel: 0.05,
        }
    }
}

/// All poles of all orders of one LSCF run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StabilizationDiagram {
    /// Fitted band, Hz.
    pub band_hz: (f64, f64),
    /// Model orders computed, increasing.
    pub orders: Vec<usize>,
    /// Poles with positive imaginary part and positive damping, all orders.
    pub poles: Vec<StabilizationPole>,
    /// Shape of each pole over the outputs (x references), parallel to `poles`.
    #[serde(skip)]
    pub shapes: Vec<Vec<C64>>,
    /// Number of references (1: common-denominator LSCF).
    pub n_references: usize,
}

/// The FRFs of a fit arranged as outputs x references on the fitted lines.
#[derive(Debug, Clone)]
pub struct FrfMatrix {
    /// Fitted frequency lines, Hz.
    pub freq_hz: Vec<f64>,
    /// Number of references (columns).
    pub n_references: usize,
    /// `rows[o][i][f]`: output o, reference i, line f.
    pub rows: Vec<Vec<Vec<C64>>>,
}

impl FrfMatrix {
    /// Arranges FRFs for pLSCF: a full outputs x references grid when every
    /// response has every reference and there are no more references than
    /// responses; otherwise every FRF is its own output with one reference
    /// (roving hammer, by reciprocity).
    pub fn from_frfs(frfs: &FrfData, band_hz: (f64, f64)) -> Result<FrfMatrix> {
        frfs.validate()?;
        let idx: Vec<usize> = (0..frfs.freq_hz.len())
            .filter(|&k| frfs.freq_hz[k] >= band_hz.0 && frfs.freq_hz[k] <= band_hz.1 && frfs.freq_hz[k] > 0.0)
            .collect();
        if idx.len() < 8 {
            return Err(ModalError::InvalidParameter {
                name: "band_hz".into(),
                reason: format!("{:?} holds only {} lines", band_hz, idx.len()),
            });
        }
        if frfs.channels.is_empty() {
            return Err(ModalError::InvalidParameter {
                name: "frfs".into(),
                reason: "no FRF channels".into(),
            });
        }
        let mut refs: Vec<_> = frfs.channels.iter().map(|c| c.reference.clone()).collect();
        refs.sort();
        refs.dedup();
        let mut resps: Vec<_> = frfs.channels.iter().map(|c| c.response.clone()).collect();
        resps.sort();
        resps.dedup();
        let cut = |h: &[C64]| idx.iter().map(|&k| h[k]).collect::<Vec<C64>>();
        let grid = refs.len() > 1 && refs.len() <= resps.len() && frfs.channels.len() == refs.len() * resps.len();
        let rows = if grid {
            resps
                .iter()
                .map(|o| {
                    refs.iter()
                        .map(|r| {
                            let c = frfs.channels.iter().find(|c| &c.response == o && &c.reference == r);
                            c.map(|c| cut(&c.h)).ok_or_else(|| ModalError::MissingColumn {
                                column: format!("{o}/{r}"),
                            })
                        })
                        .collect::<Result<Vec<_>>>()
                })
                .collect::<Result<Vec<_>>>()?
        } else {
            frfs.channels.iter().map(|c| vec![cut(&c.h)]).collect()
        };
        Ok(FrfMatrix {
            freq_hz: idx.iter().map(|&k| frfs.freq_hz[k]).collect(),
            n_references: if grid { refs.len() } else { 1 },
            rows,
        })
    }
}

/// Eigenvalues of a companion matrix; `None` when the QR iteration does not
/// converge. nalgebra's `complex_eigenvalues` iterates without bound and was
/// seen to cycle forever on one order of a 40 dB synthetic test, so the
/// iteration is capped, and a failed matrix is retried once balanced (a
/// similarity, same eigenvalues); an order whose poles cannot be computed is
/// left out of the diagram like one whose normal equations are singular.
fn companion_eigenvalues(comp: DMatrix<f64>) -> Option<DVector<C64>> {
    let max_niter = 100 * comp.nrows().max(1);
    if let Some(s) = Schur::try_new(comp.clone(), f64::EPSILON, max_niter) {
        return Some(s.complex_eigenvalues());
    }
    let mut balanced = comp;
    balance_parlett_reinsch(&mut balanced);
    Schur::try_new(balanced, f64::EPSILON, max_niter).map(|s| s.complex_eigenvalues())
}

/// Runs pLSCF for orders `min_order..=max_order` (capped below the number of lines) and classifies every pole.
/// `added_decay_per_s` (exponential window) is removed from the poles.
///
/// # Performance
/// Lag sums cost lines x outputs x references x N; then per order one
/// (n m)-square solve and one eigenvalue problem. 33 FRFs of 240 lines up to
/// order 80 take a few tens of milliseconds.
pub fn lscf(
    h: &FrfMatrix,
    min_order: usize,
    max_order: usize,
    added_decay_per_s: f64,
    tol: &StabilityTolerances,
) -> Result<StabilizationDiagram> {
    if min_order < 1 || max_order < min_order {
        return Err(ModalError::InvalidParameter {
            name: "orders".into(),
            reason: format!("{min_order}..={max_order} is not a valid range"),
        });
    }
    let m = h.n_references;
    // A real basis of degree n needs more than n lines; cap rather than fail on short bands.
    let nmax = max_order.min(h.freq_hz.len().saturating_sub(1));
    if nmax < min_order {
        return Err(ModalError::InvalidParameter {
            name: "orders".into(),
            reason: format!(
                "{} lines support orders up to {nmax}, below min_order {min_order}",
                h.freq_hz.len()
            ),
        });
    }
    let f_hi = *h.freq_hz.last().expect("FrfMatrix has lines");
    let dt = 1.0 / (2.0 * f_hi);
    // Each output is scaled to unit RMS, so a mode that is weak in most
    // channels weighs as much in the fit as one that is strong everywhere.
    let scales: Vec<f64> = h
        .rows
        .iter()
        .map(|row| {
            let (s, c) = row
                .iter()
                .flatten()
                .fold((0.0, 0usize), |(s, c), v| (s + v.norm_sqr(), c + 1));
            let rms = (s / c.max(1) as f64).sqrt();
            if rms > 0.0 {
                1.0 / rms
            } else {
                1.0
            }
        })
        .collect();
    let n_out = h.rows.len();
    let lags = nmax + 1;
    let mut r = vec![C64::new(0.0, 0.0); lags];
    let mut s_pos = vec![vec![vec![C64::new(0.0, 0.0); lags]; m]; n_out];
    let mut s_neg = vec![vec![vec![C64::new(0.0, 0.0); lags]; m]; n_out];
    let mut t = vec![vec![C64::new(0.0, 0.0); m * m]; lags];
    let mut pw = vec![C64::new(0.0, 0.0); lags];
    let mut q = vec![C64::new(0.0, 0.0); m * m];
    for (f, &freq) in h.freq_hz.iter().enumerate() {
        let w = C64::from_polar(1.0, 2.0 * std::f64::consts::PI * freq * dt);
        let mut p = C64::new(1.0, 0.0);
        for v in pw.iter_mut() {
            *v = p;
            p *= w;
        }
        q.iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
        for (o, &scale) in scales.iter().enumerate() {
            for a in 0..m {
                let ha = h.rows[o][a][f] * scale;
                for d in 0..lags {
                    s_pos[o][a][d] += pw[d] * ha;
                    s_neg[o][a][d] += pw[d].conj() * ha;
                }
                for b in 0..m {
                    q[a * m + b] += ha.conj() * h.rows[o][b][f] * scale;
                }
            }
        }
        for d in 0..lags {
            r[d] += pw[d];
            for ab in 0..m * m {
                t[d][ab] += pw[d] * q[ab];
            }
        }
    }
    let nb = nmax + 1;
    let rmat = DMatrix::from_fn(nb, nb, |j, k| r[j.abs_diff(k)].re);
    let chol = rmat.cholesky().ok_or(ModalError::Singular {
        stage: "lscf basis (too few lines for the order)".into(),
    })?;
    let l = chol.l();
    let tmat = DMatrix::from_fn(nb * m, nb * m, |row, col| {
        let (j, a) = (row / m, row % m);
        let (k, b) = (col / m, col % m);
        if k >= j {
            t[k - j][a * m + b].re
        } else {
            t[j - k][b * m + a].conj().re
        }
    });
    let g: Vec<DMatrix<f64>> = (0..n_out)
        .map(|o| {
            let s = DMatrix::from_fn(nb, nb * m, |j, col| {
                let (k, i) = (col / m, col % m);
                -if k >= j {
                    s_pos[o][i][k - j].re
                } else {
                    s_neg[o][i][j - k].re
                }
            });
            l.solve_lower_triangular(&s)
                .expect("Cholesky factor has a positive diagonal")
        })
        .collect();
    let mut p = DMatrix::<f64>::zeros(nb * m, nb * m);
    let mut orders = Vec::new();
    let mut poles: Vec<StabilizationPole> = Vec::new();
    let mut shapes: Vec<Vec<C64>> = Vec::new();
    let mut previous: Vec<StabilizationPole> = Vec::new();
    for n in 0..=nmax {
        for go in &g {
            let row = go.row(n);
            p.ger(1.0, &row.transpose(), &row.transpose(), 1.0);
        }
        if n < min_order {
            continue;
        }
        let size = (n + 1) * m;
        let mn = tmat.view((0, 0), (size, size)) - p.view((0, 0), (size, size));
        let na = n * m;
        let maa = mn.view((0, 0), (na, na)).into_owned();
        let mab = mn.view((0, na), (na, m)).into_owned();
        let Some(alpha) = maa.lu().solve(&(-mab)) else {
            continue;
        };
        let mut comp = DMatrix::<f64>::zeros(na, na);
        for i in 0..na.saturating_sub(m) {
            comp[(i, i + m)] = 1.0;
        }
        for j in 0..n {
            for a in 0..m {
                for b in 0..m {
                    comp[(na - m + a, j * m + b)] = -alpha[(j * m + a, b)];
                }
            }
        }
        let Some(eig) = companion_eigenvalues(comp) else {
            continue;
        };
        // Numerator coefficients beta_o = -R_n^-1 S_o [alpha; I] give each pole's
        // shape B_o(z) over the outputs (up to a factor common to all outputs).
        let mut theta = DMatrix::<f64>::zeros(size, m);
        theta.view_mut((0, 0), (na, m)).copy_from(&alpha);
        for a in 0..m {
            theta[(na + a, a)] = 1.0;
        }
        let l_n = l.view((0, 0), (n + 1, n + 1)).into_owned();
        let betas: Vec<DMatrix<f64>> = g
            .iter()
            .map(|go| {
                let gt = go.view((0, 0), (n + 1, size)) * &theta;
                -l_n.tr_solve_lower_triangular(&gt)
                    .expect("Cholesky factor has a positive diagonal")
            })
            .collect();
        let mut current: Vec<(StabilizationPole, Vec<C64>)> = eig
            .iter()
            .filter(|z| z.norm() > 0.0)
            .filter_map(|z| {
                let lam = z.ln() / dt + C64::new(added_decay_per_s, 0.0);
                (lam.im > 0.0 && lam.re < 0.0).then_some((*z, lam))
            })
            .map(|(z, lam)| {
                let mut shape = Vec::with_capacity(n_out * m);
                for (beta, scale) in betas.iter().zip(&scales) {
                    for a in 0..m {
                        let mut v = C64::new(0.0, 0.0);
                        for j in (0..=n).rev() {
                            v = v * z + beta[(j, a)];
                        }
                        shape.push(v / *scale);
                    }
                }
                (
                    StabilizationPole {
                        order: n,
                        lambda_re: lam.re,
                        lambda_im: lam.im,
                        freq_hz: lam.norm() / (2.0 * std::f64::consts::PI),
                        zeta: -lam.re / lam.norm(),
                        status: PoleStatus::New,
                    },
                    shape,
                )
            })
            .collect();
        current.sort_by(|a, b| a.0.freq_hz.total_cmp(&b.0.freq_hz));
        for (c, _) in &mut current {
            let near = previous
                .iter()
                .min_by(|a, b| (a.freq_hz - c.freq_hz).abs().total_cmp(&(b.freq_hz - c.freq_hz).abs()));
            if let Some(pr) = near {
                if (pr.freq_hz - c.freq_hz).abs() <= tol.freq_rel * c.freq_hz {
                    c.status = if (pr.zeta - c.zeta).abs() <= tol.zeta_rel * c.zeta {
                        PoleStatus::Stable
                    } else {
                        PoleStatus::Frequency
                    };
                }
            }
        }
        orders.push(n);
        previous = current.iter().map(|(p, _)| *p).collect();
        for (p, shape) in current {
            poles.push(p);
            shapes.push(shape);
        }
    }
    Ok(StabilizationDiagram {
        band_hz: (h.freq_hz[0], f_hi),
        orders,
        poles,
        shapes,
        n_references: m,
    })
}

/// A physical pole chosen from the stabilization diagram.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SelectedPole {
    /// Natural frequency, Hz.
    pub freq_hz: f64,
    /// Damping ratio.
    pub zeta: f64,
    /// Fraction of the orders, from the pole's first stable appearance on, in which it is stable.
    pub stability: f64,
    /// Number of orders in which the pole is stable.
    pub n_stable: usize,
}

impl SelectedPole {
    /// The continuous-time pole with positive imaginary part.
    pub fn lambda(&self) -> C64 {
        let w = 2.0 * std::f64::consts::PI * self.freq_hz;
        C64::new(-self.zeta * w, w * (1.0 - self.zeta * self.zeta).max(0.0).sqrt())
    }

    /// The pole with frequency and damping taken from `lambda`, stability kept.
    pub fn with_lambda(&self, lambda: C64) -> SelectedPole {
        SelectedPole {
            freq_hz: lambda.norm() / (2.0 * std::f64::consts::PI),
            zeta: -lambda.re / lambda.norm(),
            ..*self
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sorted real parts and |imaginary| parts of the eigenvalues.
    fn roots(comp: DMatrix<f64>) -> Vec<(f64, f64)> {
        let mut r: Vec<(f64, f64)> = companion_eigenvalues(comp)
            .expect("converges")
            .iter()
            .map(|z| (z.re, z.im.abs()))
            .collect();
        r.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        r
    }

    #[test]
    fn companion_eigenvalues_are_the_polynomial_roots() {
        // z^3 - 6 z^2 + 11 z - 6 = (z - 1)(z - 2)(z - 3), in the layout lscf builds.
        let comp = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 6.0, -11.0, 6.0]);
        for ((re, im), want) in roots(comp).into_iter().zip([1.0, 2.0, 3.0]) {
            assert!((re - want).abs() < 1e-9 && im < 1e-9, "{re} {im} vs {want}");
        }
        // z^2 + 2 z + 5: -1 +- 2i.
        let comp = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -5.0, -2.0]);
        for (re, im) in roots(comp) {
            assert!((re + 1.0).abs() < 1e-12 && (im - 2.0).abs() < 1e-12, "{re} {im}");
        }
    }
}
