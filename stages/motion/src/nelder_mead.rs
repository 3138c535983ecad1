//! Nelder-Mead simplex minimisation (Lagarias et al. 1998, the method behind
//! MATLAB's `fminsearch` used in thesis 3.6.3), deterministic.

/// Options of the simplex search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NelderMeadOptions {
    /// Stop when the simplex's value spread falls below this.
    pub f_tol: f64,
    /// Stop when the simplex's extent falls below this.
    pub x_tol: f64,
    /// Maximum number of function evaluations.
    pub max_evals: usize,
    /// Stop after this many evaluations in a row without a value below the
    /// best so far (`None`: no such rule).
    pub stall_evals: Option<usize>,
}

impl Default for NelderMeadOptions {
    fn default() -> Self {
        Self {
            f_tol: 1e-6,
            x_tol: 1e-5,
            max_evals: 200,
            stall_evals: None,
        }
    }
}

/// Result of a minimisation.
#[derive(Debug, Clone, PartialEq)]
pub struct Minimum {
    /// Best point found.
    pub x: Vec<f64>,
    /// Function value there.
    pub f: f64,
    /// Function evaluations used.
    pub evals: usize,
}

/// Minimises `f` from `x0` with per-coordinate initial steps `steps`.
pub fn minimize<F: FnMut(&[f64]) -> f64>(mut f: F, x0: &[f64], steps: &[f64], opts: &NelderMeadOptions) -> Minimum {
    let f0 = f(x0);
    simplex_search(f, x0, f0, 1, steps, opts)
}

/// [`minimize`] from `x0` whose value `f0` is already known, so `f` is not
/// called there.
pub fn minimize_from<F: FnMut(&[f64]) -> f64>(
    f: F,
    x0: &[f64],
    f0: f64,
    steps: &[f64],
    opts: &NelderMeadOptions,
) -> Minimum {
    simplex_search(f, x0, f0, 0, steps, opts)
}

/// `f` with the evaluation count and the count since the last new best.
struct Counted<F> {
    f: F,
    evals: usize,
    best: f64,
    since_best: usize,
}

impl<F: FnMut(&[f64]) -> f64> Counted<F> {
    fn call(&mut self, x: &[f64]) -> f64 {
        let v = (self.f)(x);
        self.evals += 1;
        if v < self.best {
            self.best = v;
            self.since_best = 0;
        } else {
            self.since_best += 1;
        }
        v
    }
}

fn simplex_search<F: FnMut(&[f64]) -> f64>(
    f: F,
    x0: &[f64],
    f0: f64,
    evals: usize,
    steps: &[f64],
    opts: &NelderMeadOptions,
) -> Minimum {
    let n = x0.len();
    let mut f = Counted {
        f,
        evals,
        best: f0,
        since_best: 0,
    };
    let mut simplex: Vec<Vec<f64>> = vec![x0.to_vec()];
    for i in 0..n {
        let mut x = x0.to_vec();
        x[i] += steps[i];
        simplex.push(x);
    }
    let mut values: Vec<f64> = std::iter::once(f0)
        .chain(simplex[1..].iter().map(|x| f.call(x)))
        .collect();
    let stalled = |f: &Counted<F>| opts.stall_evals.is_some_and(|s| f.since_best >= s);
    let (alpha, gamma, rho, sigma) = (1.0, 2.0, 0.5, 0.5);
    while f.evals < opts.max_evals && !stalled(&f) {
        let mut order: Vec<usize> = (0..=n).collect();
        order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
        simplex = order.iter().map(|&i| simplex[i].clone()).collect();
        values = order.iter().map(|&i| values[i]).collect();
        let spread = values[n] - values[0];
        let extent = simplex
            .iter()
            .skip(1)
            .flat_map(|x| x.iter().zip(&simplex[0]).map(|(a, b)| (a - b).abs()))
            .fold(0.0, f64::max);
        if spread.abs() <= opts.f_tol && extent <= opts.x_tol {
            break;
        }
        let centroid: Vec<f64> = (0..n)
            .map(|j| simplex[..n].iter().map(|x| x[j]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            (0..n)
                .map(|j| centroid[j] + t * (simplex[n][j] - centroid[j]))
                .collect()
        };
        let xr = along(-alpha);
        let fr = f.call(&xr);
        if fr < values[0] {
            let xe = along(-gamma);
            let fe = f.call(&xe);
            if fe < fr {
                simplex[n] = xe;
                values[n] = fe;
            } else {
                simplex[n] = xr;
                values[n] = fr;
            }
            continue;
        }
        if fr < values[n - 1] {
            simplex[n] = xr;
            values[n] = fr;
            continue;
        }
        let (xc, fc) = if fr < values[n] {
            let xc = along(-rho);
            let fc = f.call(&xc);
            (xc, fc)
        } else {
            let xc = along(rho);
            let fc = f.call(&xc);
            (xc, fc)
        };
        if fc < values[n].min(fr) {
            simplex[n] = xc;
            values[n] = fc;
            continue;
        }
        for i in 1..=n {
            for j in 0..n {
                simplex[i][j] = simplex[0][j] + sigma * (simplex[i][j] - simplex[0][j]);
            }
            values[i] = f.call(&simplex[i]);
        }
    }
    let best = (0..=n).min_by(|&a, &b| values[a].total_cmp(&values[b])).unwrap_or(0);
    Minimum {
        x: simplex[best].clone(),
        f: values[best],
        evals: f.evals,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_rosenbrock_minimum() {
        let opts = NelderMeadOptions {
            max_evals: 2000,
            f_tol: 1e-12,
            x_tol: 1e-8,
            ..Default::default()
        };
        let m = minimize(
            |x| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2),
            &[-1.2, 1.0],
            &[0.1, 0.1],
            &opts,
        );
        assert!((m.x[0] - 1.0).abs() < 1e-3 && (m.x[1] - 1.0).abs() < 1e-3, "{m:?}");
    }

    #[test]
    fn respects_the_evaluation_budget() {
        let mut count = 0;
        let opts = NelderMeadOptions {
            max_evals: 30,
            ..Default::default()
        };
        let m = minimize(
            |x| {
                count += 1;
                x[0].sin() + x[1] * x[1]
            },
            &[0.0, 1.0],
            &[0.5, 0.5],
            &opts,
        );
        assert!(count <= 30 + 2 && m.evals == count);
    }

    #[test]
    fn a_known_start_value_is_not_evaluated_again() {
        let x0 = [0.3, -0.2];
        let bowl = |x: &[f64]| (x[0] - 1.0).powi(2) + (x[1] + 0.5).powi(2);
        let mut at_start = 0;
        let m = minimize_from(
            |x| {
                if x == x0 {
                    at_start += 1;
                }
                bowl(x)
            },
            &x0,
            bowl(&x0),
            &[0.1, 0.1],
            &NelderMeadOptions::default(),
        );
        assert_eq!(at_start, 0);
        assert!((m.x[0] - 1.0).abs() < 1e-2 && (m.x[1] + 0.5).abs() < 1e-2, "{m:?}");
    }

    #[test]
    fn the_stall_rule_stops_a_search_that_finds_nothing_better() {
        let opts = NelderMeadOptions {
            max_evals: 200,
            f_tol: 0.0,
            x_tol: 0.0,
            stall_evals: Some(6),
        };
        // The start is the minimum: no evaluation improves on it.
        let m = minimize_from(|x| x[0].abs() + x[1].abs(), &[0.0, 0.0], 0.0, &[0.5, 0.5], &opts);
        // A shrink step (two evaluations) may finish after the sixth.
        assert!((6..=8).contains(&m.evals), "{m:?}");
        assert_eq!(m.x, vec![0.0, 0.0]);
        // Without the rule the same search runs to its budget.
        let unlimited = NelderMeadOptions {
            stall_evals: None,
            ..opts
        };
        let m = minimize_from(|x| x[0].abs() + x[1].abs(), &[0.0, 0.0], 0.0, &[0.5, 0.5], &unlimited);
        assert!(m.evals >= 200, "{m:?}");
    }
}
