//! Redundancy search over the tool-axis angles theta_A, theta_B (thesis 3.3.2,
//! Tables 1-2): a coarse-to-fine grid, then a continuous local refinement.
//!
//! Step 1 always covers the whole turn [-180, 180] deg (Table 1); step k >= 2
//! uses a window of +-`window_multipliers[k]` x dtheta_k around the previous
//! step's optimum (Table 2: x3 for step 2, x4 after). Within a step the grid is
//! searched best-first on a lower bound (`PairObjective::lower_bound`) and only
//! the most promising combinations are verified exactly
//! (`PairObjective::evaluate`), which returns the same optimum as verifying
//! every combination; a step's centre, the previous step's optimum, is not
//! verified again. The refinement is Nelder-Mead on (theta_A, theta_B) from
//! the grid optimum, accepted only when it improves the verified time; it
//! stops at its evaluation budget or after `refine_stall_evals` evaluations
//! in a row that found nothing cheaper.

use crate::nelder_mead::{self, NelderMeadOptions};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BinaryHeap;

/// An exact evaluation of one (theta_A, theta_B) combination.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate<D> {
    /// Movement time, s.
    pub time_s: f64,
    /// Half the sum of the two end configurations' penalties, s (0 without a penalty).
    pub penalty_s: f64,
    /// IK branch chosen at A.
    pub branch_a: String,
    /// IK branch chosen at B.
    pub branch_b: String,
    /// Method-specific detail (path, via points).
    pub detail: D,
}

impl<D> Candidate<D> {
    /// What the search minimises: movement time plus penalty, s.
    pub fn cost_s(&self) -> f64 {
        self.time_s + self.penalty_s
    }
}

/// What a method provides to the redundancy search.
pub trait PairObjective {
    /// Method-specific detail of a candidate.
    type Detail: Clone;
    /// A lower bound on `evaluate`'s cost (infinite when surely infeasible).
    fn lower_bound(&mut self, theta_a_rad: f64, theta_b_rad: f64) -> f64;
    /// The exact, verified result, or `None` when no feasible motion cheaper
    /// than `bound_s` exists (the caller already has one of cost `bound_s`);
    /// the cost is [`Candidate::cost_s`].
    fn evaluate(&mut self, theta_a_rad: f64, theta_b_rad: f64, bound_s: f64) -> Option<Candidate<Self::Detail>>;
}

/// Redundancy-search parameters (defaults: thesis Table 2).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RedundancyParams {
    /// Grid steps dtheta, deg, coarse to fine.
    pub steps_deg: Vec<f64>,
    /// Window half-width as a multiple of dtheta per step (entry 0 unused:
    /// step 1 covers the whole turn); missing entries repeat the last one.
    pub window_multipliers: Vec<f64>,
    /// Run the continuous refinement after the grid.
    pub refine: bool,
    /// Function-evaluation budget of the refinement.
    pub refine_max_evals: usize,
    /// Stop the refinement after this many evaluations in a row that do not
    /// improve the verified time (0: only the budget stops it).
    pub refine_stall_evals: usize,
}

impl Default for RedundancyParams {
    fn default() -> Self {
        Self {
            steps_deg: vec![60.0, 45.0, 30.0, 20.0, 10.0, 5.0, 2.0, 1.0],
            window_multipliers: vec![3.0, 3.0, 4.0],
            refine: true,
            refine_max_evals: 40,
            refine_stall_evals: 12,
        }
    }
}

/// Best combination after one grid step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepBest {
    /// dtheta of the step, deg.
    pub step_deg: f64,
    /// Bounds of theta_A searched, deg.
    pub bounds_a_deg: (f64, f64),
    /// Bounds of theta_B searched, deg.
    pub bounds_b_deg: (f64, f64),
    /// Optimum theta_A, rad.
    pub theta_a_rad: f64,
    /// Optimum theta_B, rad.
    pub theta_b_rad: f64,
    /// Movement time of the step's optimum (the lowest cost), s (infinite when nothing was feasible).
    pub time_s: f64,
    /// Combinations on the grid.
    pub combinations: usize,
    /// Combinations verified exactly.
    pub verified: usize,
}

/// Outcome of the search: the grid optimum, the refined optimum, the history.
#[derive(Debug, Clone)]
pub struct RedundancyResult<D> {
    /// Per-step optimum (Table 2 / Table 4 rows).
    pub steps: Vec<StepBest>,
    /// Best on the grid, with its angles.
    pub coarse: Option<(f64, f64, Candidate<D>)>,
    /// Best after refinement (equal to `coarse` when refinement did not help).
    pub best: Option<(f64, f64, Candidate<D>)>,
}

fn grid(center_deg: f64, half_deg: f64, step_deg: f64) -> Vec<f64> {
    let n = (half_deg / step_deg + 1e-9).floor() as i64;
    (-n..=n).map(|k| center_deg + k as f64 * step_deg).collect()
}

#[derive(PartialEq)]
struct Item(f64, bool, usize, usize);
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        // Min-heap on time; exact items before bounds of equal value; then
        // the grid order for determinism.
        o.0.total_cmp(&self.0)
            .then_with(|| self.1.cmp(&o.1))
            .then_with(|| o.2.cmp(&self.2))
            .then_with(|| o.3.cmp(&self.3))
    }
}

/// Runs the coarse-to-fine search and the refinement on `obj`.
pub fn search<O: PairObjective>(obj: &mut O, params: &RedundancyParams) -> RedundancyResult<O::Detail> {
    let mut steps = Vec::new();
    let (mut ca, mut cb) = (0.0f64, 0.0f64);
    let mut best: Option<(f64, f64, Candidate<O::Detail>)> = None;
    let mut previous: Option<(f64, f64, Candidate<O::Detail>)> = None;
    for (k, &step) in params.steps_deg.iter().enumerate() {
        let (ga, gb) = if k == 0 {
            (grid(0.0, 180.0, step), grid(0.0, 180.0, step))
        } else {
            let m = *params
                .window_multipliers
                .get(k)
                .or(params.window_multipliers.last())
                .unwrap_or(&4.0);
            (grid(ca, m * step, step), grid(cb, m * step, step))
        };
        // A window's centre is the previous step's optimum: its candidate is
        // known, so it is not verified again and its cost bounds the step.
        let centre = previous.take().map(|s| ((ga.len() / 2, gb.len() / 2), s));
        let mut heap = BinaryHeap::new();
        for (i, &a) in ga.iter().enumerate() {
            for (j, &b) in gb.iter().enumerate() {
                if centre.as_ref().is_some_and(|(ij, _)| *ij == (i, j)) {
                    continue;
                }
                let lb = obj.lower_bound(a.to_radians(), b.to_radians());
                if lb.is_finite() {
                    heap.push(Item(lb, false, i, j));
                }
            }
        }
        let mut verified = 0;
        let mut incumbent = f64::INFINITY;
        let mut step_best: Option<(f64, f64, Candidate<O::Detail>)> = None;
        let mut exact: std::collections::HashMap<(usize, usize), (f64, f64, Candidate<O::Detail>)> =
            std::collections::HashMap::new();
        if let Some((ij, seed)) = centre {
            incumbent = seed.2.cost_s();
            heap.push(Item(incumbent, true, ij.0, ij.1));
            exact.insert(ij, seed);
        }
        while let Some(Item(_, is_exact, i, j)) = heap.pop() {
            if is_exact {
                step_best = Some(exact.remove(&(i, j)).expect("exact item has a candidate"));
                break;
            }
            verified += 1;
            let (a, b) = (ga[i].to_radians(), gb[j].to_radians());
            if let Some(c) = obj.evaluate(a, b, incumbent) {
                incumbent = incumbent.min(c.cost_s());
                heap.push(Item(c.cost_s(), true, i, j));
                exact.insert((i, j), (a, b, c));
            }
        }
        steps.push(StepBest {
            step_deg: step,
            bounds_a_deg: (ga[0], *ga.last().unwrap_or(&ga[0])),
            bounds_b_deg: (gb[0], *gb.last().unwrap_or(&gb[0])),
            theta_a_rad: step_best.as_ref().map_or(ca.to_radians(), |s| s.0),
            theta_b_rad: step_best.as_ref().map_or(cb.to_radians(), |s| s.1),
            time_s: step_best.as_ref().map_or(f64::INFINITY, |s| s.2.time_s),
            combinations: ga.len() * gb.len(),
            verified,
        });
        if let Some(sb) = step_best {
            ca = sb.0.to_degrees();
            cb = sb.1.to_degrees();
            previous = Some(sb.clone());
            if best.as_ref().is_none_or(|b| sb.2.cost_s() < b.2.cost_s()) {
                best = Some(sb);
            }
        }
    }
    let coarse = best.clone();
    if params.refine {
        if let Some((a0, b0, c0)) = &best {
            let step = params.steps_deg.last().copied().unwrap_or(1.0).to_radians() / 2.0;
            let incumbent = c0.cost_s();
            let mut found: Option<(f64, f64, Candidate<O::Detail>)> = None;
            let mut best_t = incumbent;
            let opts = NelderMeadOptions {
                max_evals: params.refine_max_evals,
                f_tol: 1e-7,
                x_tol: 1e-4,
                stall_evals: (params.refine_stall_evals > 0).then_some(params.refine_stall_evals),
            };
            // The grid optimum's cost is known: evaluating it again could only
            // report "nothing cheaper" and give the simplex an infinite vertex.
            nelder_mead::minimize_from(
                |x| {
                    let lb = obj.lower_bound(x[0], x[1]);
                    if lb >= best_t {
                        // Cannot improve: the bound steers the simplex without a
                        // costly verification.
                        return lb;
                    }
                    match obj.evaluate(x[0], x[1], best_t) {
                        Some(c) => {
                            let t = c.cost_s();
                            if t < best_t {
                                best_t = t;
                                found = Some((x[0], x[1], c));
                            }
                            t
                        }
                        None => f64::INFINITY,
                    }
                },
                &[*a0, *b0],
                incumbent,
                &[step, step],
                &opts,
            );
            if let Some(f) = found {
                best = Some(f);
            }
        }
    }
    RedundancyResult { steps, coarse, best }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Default)]
    struct Bowl {
        /// The angles of every exact evaluation, in order.
        calls: Vec<(f64, f64)>,
    }
    impl PairObjective for Bowl {
        type Detail = ();
        fn lower_bound(&mut self, a: f64, b: f64) -> f64 {
            0.9 * self.exact(a, b)
        }
        fn evaluate(&mut self, a: f64, b: f64, _bound: f64) -> Option<Candidate<()>> {
            self.calls.push((a, b));
            Some(Candidate {
                time_s: self.exact(a, b),
                penalty_s: 0.0,
                branch_a: String::new(),
                branch_b: String::new(),
                detail: (),
            })
        }
    }
    impl Bowl {
        fn exact(&self, a: f64, b: f64) -> f64 {
            1.0 + (a + 14.2f64.to_radians()).powi(2) + (b - 23.3f64.to_radians()).powi(2)
        }
    }

    #[test]
    fn table_2_redundancy_schedule_bounds() {
        let mut o = Bowl::default();
        let r = search(
            &mut o,
            &RedundancyParams {
                refine: false,
                ..Default::default()
            },
        );
        let bounds: Vec<_> = r.steps.iter().map(|s| (s.step_deg, s.bounds_a_deg)).collect();
        assert_eq!(bounds[0], (60.0, (-180.0, 180.0)));
        assert_eq!(bounds[1], (45.0, (-135.0, 135.0)));
        assert_eq!(r.steps[2].combinations, 81);
        let (a, b, _) = r.best.unwrap();
        assert!((a.to_degrees() + 14.0).abs() < 1e-9 && (b.to_degrees() - 23.0).abs() < 1e-9);
        // Best-first verification needs far fewer exact evaluations than the grid.
        let total: usize = r.steps.iter().map(|s| s.combinations).sum();
        assert!(o.calls.len() < total / 2, "{} of {}", o.calls.len(), total);
    }

    #[test]
    fn refinement_improves_on_the_grid() {
        let mut o = Bowl::default();
        let p = RedundancyParams {
            steps_deg: vec![30.0, 5.0],
            ..Default::default()
        };
        let r = search(&mut o, &p);
        let coarse = r.coarse.unwrap().2.time_s;
        let best = r.best.unwrap();
        assert!(best.2.time_s <= coarse);
        assert!((best.0.to_degrees() + 14.2).abs() < 0.5, "{}", best.0.to_degrees());
    }

    #[test]
    fn a_step_does_not_verify_the_previous_optimum_again() {
        let mut o = Bowl::default();
        let p = RedundancyParams {
            refine: false,
            ..Default::default()
        };
        let r = search(&mut o, &p);
        // The calls of step k follow those of the steps before it.
        let mut start = 0;
        for (k, step) in r.steps.iter().enumerate() {
            let calls = &o.calls[start..start + step.verified];
            start += step.verified;
            if k > 0 {
                let centre = (r.steps[k - 1].theta_a_rad, r.steps[k - 1].theta_b_rad);
                let again = |&(a, b): &(f64, f64)| (a - centre.0).abs() < 1e-9 && (b - centre.1).abs() < 1e-9;
                assert!(!calls.iter().any(again), "step {k} verified its centre {centre:?}");
            }
        }
        assert_eq!(start, o.calls.len());
        // Each step keeps or improves on the one before it.
        assert!(r.steps.windows(2).all(|w| w[1].time_s <= w[0].time_s));
        let (a, b, _) = r.best.unwrap();
        assert!((a.to_degrees() + 14.0).abs() < 1e-9 && (b.to_degrees() - 23.0).abs() < 1e-9);
    }
}
