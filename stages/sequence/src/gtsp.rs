//! Configuration-consistent sequencing: the generalized TSP (E-GTSP). Each
//! task is a set of candidate configurations (tool angle x IK branch, or a
//! GTSPLIB cluster); the tour visits every task once in exactly one of its
//! configurations, and leg costs are those between the chosen configurations.
//!
//! The thesis costs a pair of tasks with the best angles at both ends chosen
//! independently (ch. 3-4), so a tour may arrive at a task in one
//! configuration and be costed as leaving it in another;
//! [`configuration_gap`] measures how much that underestimates the
//! executable cycle.
//!
//! Heuristic: start from the best tour of the independent-choice relaxation,
//! then iterated local search over the task order with exact
//! configuration choices (Karapetyan & Gutin's "cluster optimisation" DP over
//! a fixed order, on windows and on the whole tour), task reinsertion at the
//! best position and configuration, and 2-opt; kicks alternate a segment
//! swap with the removal and best reinsertion of a few random tasks (GLNS,
//! Smith & Imeson 2017); after a stall, a third of the tasks of the best tour
//! are removed and reinserted.

use std::time::Instant;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::budget::Cap;
use crate::error::SequenceError;
use crate::heuristic::Limits;
use crate::matrix::CostMatrix;
use crate::problem::Problem;
use crate::{solve_within, SolveOptions, StopRule};

/// A GTSP instance: costs between configurations and the configurations of each task.
#[derive(Debug, Clone, PartialEq)]
pub struct GtspProblem {
    costs: CostMatrix,
    sets: Vec<Vec<usize>>,
}

impl GtspProblem {
    /// Validates disjoint, non-empty sets of configuration ids within the matrix.
    pub fn new(costs: CostMatrix, sets: Vec<Vec<usize>>) -> Result<Self, SequenceError> {
        let mut owner = vec![usize::MAX; costs.n()];
        if sets.len() < 2 {
            return Err(SequenceError::BadSet {
                set: 0,
                message: format!("a tour needs at least two tasks, got {}", sets.len()),
            });
        }
        for (k, s) in sets.iter().enumerate() {
            if s.is_empty() {
                return Err(SequenceError::BadSet {
                    set: k,
                    message: "has no configurations".into(),
                });
            }
            for &v in s {
                if v >= costs.n() {
                    return Err(SequenceError::UnknownNode {
                        constraint: format!("GTSP set #{k}"),
                        id: v,
                        n: costs.n(),
                    });
                }
                if owner[v] != usize::MAX {
                    return Err(SequenceError::BadSet {
                        set: k,
                        message: format!("configuration {v} is also in set #{}", owner[v]),
                    });
                }
                owner[v] = k;
            }
        }
        Ok(Self { costs, sets })
    }

    /// Costs between configurations.
    pub fn costs(&self) -> &CostMatrix {
        &self.costs
    }

    /// Configurations of each task.
    pub fn sets(&self) -> &[Vec<usize>] {
        &self.sets
    }

    /// Task-level costs of the thesis: for each pair of tasks, the cheapest pair of configurations chosen independently.
    pub fn independent_choice_costs(&self) -> CostMatrix {
        let m = self.sets.len();
        let mut data = vec![0.0; m * m];
        for a in 0..m {
            for b in (a + 1)..m {
                let mut best = f64::INFINITY;
                for &u in &self.sets[a] {
                    for &v in &self.sets[b] {
                        best = best.min(self.costs.get(u, v));
                    }
                }
                data[a * m + b] = best;
                data[b * m + a] = best;
            }
        }
        CostMatrix::from_flat(m, data).expect("minima of a validated matrix are valid costs")
    }

    /// Best configurations for a fixed cyclic task order (exact DP) and the resulting length.
    ///
    /// # Performance
    /// O(min |set| * sum of |set_i| |set_i+1|).
    pub fn best_configurations(&self, order: &[usize]) -> (Vec<usize>, f64) {
        let d = Dist { c: &self.costs };
        cluster_optimisation(&d, &self.sets, order)
    }
}

/// A configuration-consistent tour.
#[derive(Debug, Clone, PartialEq)]
pub struct GtspSolution {
    /// Task (set) indices in visiting order; closed tour.
    pub order: Vec<usize>,
    /// Chosen configuration at each position of `order`.
    pub configurations: Vec<usize>,
    /// Leg costs in order; the last leg returns to the first task.
    pub legs: Vec<f64>,
    /// Sum of `legs`.
    pub length: f64,
    /// Kicks performed.
    pub iterations: u64,
    /// Which stop rule ended the search (`Proven` only for three tasks or fewer, where the
    /// configuration DP over the one cyclic order is exact).
    pub stop_rule: StopRule,
    /// Seconds from the start of the search until the returned tour was found.
    pub best_found_at_s: f64,
}

/// How much independent per-pair configuration choices underestimate the executable cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigurationGap {
    /// Task order of the thesis method (TSP on the independent-choice costs).
    pub thesis_order: Vec<usize>,
    /// Cycle length the thesis method reports for it.
    pub thesis_length: f64,
    /// Length of that order when executed with one configuration per task (best such choice).
    pub executable_length: f64,
    /// Best configuration-consistent tour found by [`solve_gtsp`] (seeded with the thesis order).
    pub consistent: GtspSolution,
    /// `executable_length - thesis_length`: the underestimate.
    pub underestimate: f64,
    /// `underestimate / executable_length`.
    pub underestimate_rel: f64,
}

/// Cost lookups; loops read `d(row, varying column)` so that a set's configurations, usually
/// contiguous ids, are read from one cache-friendly stretch of a row.
struct Dist<'a> {
    c: &'a CostMatrix,
}

impl Dist<'_> {
    #[inline]
    fn d(&self, a: usize, b: usize) -> f64 {
        self.c.get(a, b)
    }
}

fn cluster_optimisation(d: &Dist, sets: &[Vec<usize>], order: &[usize]) -> (Vec<usize>, f64) {
    let m = order.len();
    let shift = (0..m).min_by_key(|&i| sets[order[i]].len()).unwrap_or(0);
    let rot: Vec<usize> = (0..m).map(|k| order[(shift + k) % m]).collect();
    let mut best_total = f64::INFINITY;
    let mut best_nodes = Vec::new();
    let mut cost: Vec<f64> = Vec::new();
    let mut back: Vec<Vec<usize>> = vec![Vec::new(); m];
    for &s in &sets[rot[0]] {
        cost.clear();
        cost.push(0.0);
        let mut prev_nodes: &[usize] = std::slice::from_ref(&s);
        for k in 1..m {
            let nodes = &sets[rot[k]];
            let mut next = vec![f64::INFINITY; nodes.len()];
            back[k] = vec![0; nodes.len()];
            for (j, &v) in nodes.iter().enumerate() {
                for (i, &u) in prev_nodes.iter().enumerate() {
                    let c = cost[i] + d.d(v, u);
                    if c < next[j] {
                        next[j] = c;
                        back[k][j] = i;
                    }
                }
            }
            cost = next;
            prev_nodes = nodes;
        }
        let (j_best, total) = prev_nodes
            .iter()
            .enumerate()
            .map(|(j, &u)| (j, cost[j] + d.d(u, s)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((0, f64::INFINITY));
        if total < best_total {
            best_total = total;
            let mut nodes = vec![0; m];
            let mut j = j_best;
            for k in (1..m).rev() {
                nodes[k] = sets[rot[k]][j];
                j = back[k][j];
            }
            nodes[0] = s;
            best_nodes = nodes;
        }
    }
    let mut out = vec![0; m];
    for k in 0..m {
        out[(shift + k) % m] = best_nodes[k];
    }
    (out, best_total)
}

/// Threshold accepting: a kicked tour within this fraction of the best becomes the current one.
const ACCEPT_WORSE: f64 = 0.002;
/// Kicks without a new best after which the search restarts from the best tour, strongly perturbed.
const STALL_KICKS: u64 = 300;

/// Local-search state: order of tasks and chosen configuration per position.
struct State<'a> {
    d: &'a Dist<'a>,
    sets: &'a [Vec<usize>],
    order: Vec<usize>,
    nodes: Vec<usize>,
    eps: f64,
    /// Tasks whose neighbourhood changed since their last reinsertion attempt.
    dirty_move: Vec<bool>,
    /// Tasks whose neighbourhood changed since their last windowed configuration DP.
    dirty_window: Vec<bool>,
    /// Tasks whose neighbourhood changed since the last 2-opt pass.
    dirty_flip: Vec<bool>,
}

impl State<'_> {
    fn length(&self) -> f64 {
        let m = self.order.len();
        (0..m).map(|i| self.d.d(self.nodes[i], self.nodes[(i + 1) % m])).sum()
    }

    /// Best position and configuration to insert task `s` into the current (partial) tour.
    fn best_insertion(&self, s: usize) -> (usize, usize, f64) {
        let m = self.order.len();
        let mut best = (0, self.sets[s][0], f64::INFINITY);
        for i in 0..m {
            let (a, b) = (self.nodes[i], self.nodes[(i + 1) % m]);
            let dab = self.d.d(a, b);
            for &v in &self.sets[s] {
                let delta = self.d.d(a, v) + self.d.d(b, v) - dab;
                if delta < best.2 {
                    best = (i + 1, v, delta);
                }
            }
        }
        best
    }

    fn remove(&mut self, i: usize) -> (usize, usize) {
        (self.order.remove(i), self.nodes.remove(i))
    }

    /// Marks the task at position `i` (mod m) and its two tour neighbours for re-examination.
    fn touch(&mut self, i: usize) {
        let m = self.order.len();
        for p in [i + m - 1, i, i + 1] {
            let t = self.order[p % m];
            self.dirty_move[t] = true;
            self.dirty_window[t] = true;
            self.dirty_flip[t] = true;
        }
    }

    fn reinsertion_pass(&mut self) -> bool {
        let mut improved = false;
        let m = self.order.len();
        for k in 0..self.sets.len() {
            if !self.dirty_move[k] {
                continue;
            }
            self.dirty_move[k] = false;
            let Some(i) = self.order.iter().position(|&s| s == k) else {
                continue;
            };
            let (a, x, b) = (self.nodes[(i + m - 1) % m], self.nodes[i], self.nodes[(i + 1) % m]);
            let saved = self.d.d(a, x) + self.d.d(x, b) - self.d.d(a, b);
            let (s, _) = self.remove(i);
            let (pos, v, delta) = self.best_insertion(s);
            if delta < saved - self.eps {
                self.touch(i % (m - 1));
                self.order.insert(pos, s);
                self.nodes.insert(pos, v);
                self.touch(pos);
                improved = true;
            } else {
                self.order.insert(i, s);
                self.nodes.insert(i, x);
            }
        }
        improved
    }

    fn two_opt_pass(&mut self) -> bool {
        let m = self.order.len();
        let mut improved = false;
        let flagged = std::mem::replace(&mut self.dirty_flip, vec![false; self.sets.len()]);
        for i in 0..m.saturating_sub(2) {
            for j in (i + 2)..m {
                if (i == 0 && j == m - 1) || !(flagged[self.order[i + 1]] || flagged[self.order[j]]) {
                    continue;
                }
                let (a, b) = (self.nodes[i], self.nodes[i + 1]);
                let (c, e) = (self.nodes[j], self.nodes[(j + 1) % m]);
                if self.d.d(a, c) + self.d.d(b, e) < self.d.d(a, b) + self.d.d(c, e) - self.eps {
                    self.order[i + 1..=j].reverse();
                    self.nodes[i + 1..=j].reverse();
                    self.touch(i + 1);
                    self.touch(j);
                    improved = true;
                }
            }
        }
        improved
    }

    /// Exact configuration choice on windows of `w` consecutive tasks with fixed neighbours.
    fn window_pass(&mut self, w: usize) -> bool {
        let m = self.order.len();
        if m < w + 2 {
            let before = self.length();
            let (nodes, total) = cluster_optimisation(self.d, self.sets, &self.order);
            if total < before - self.eps {
                self.nodes = nodes;
                return true;
            }
            return false;
        }
        let mut improved = false;
        for centre in 0..m {
            if !self.dirty_window[self.order[centre]] {
                continue;
            }
            let start = (centre + m - w.div_ceil(2)) % m;
            for k in 1..=w {
                self.dirty_window[self.order[(start + k) % m]] = false;
            }
            let left = self.nodes[start];
            let right = self.nodes[(start + w + 1) % m];
            let idx: Vec<usize> = (1..=w).map(|k| (start + k) % m).collect();
            let current: f64 = {
                let mut c = self.d.d(left, self.nodes[idx[0]]);
                for k in 1..w {
                    c += self.d.d(self.nodes[idx[k - 1]], self.nodes[idx[k]]);
                }
                c + self.d.d(self.nodes[idx[w - 1]], right)
            };
            let mut cost: Vec<f64> = vec![0.0];
            let mut prev: Vec<usize> = vec![left];
            let mut back: Vec<Vec<usize>> = Vec::with_capacity(w);
            for &p in &idx {
                let cand = &self.sets[self.order[p]];
                let mut next = vec![f64::INFINITY; cand.len()];
                let mut bk = vec![0; cand.len()];
                for (j, &v) in cand.iter().enumerate() {
                    for (i, &u) in prev.iter().enumerate() {
                        let c = cost[i] + self.d.d(v, u);
                        if c < next[j] {
                            next[j] = c;
                            bk[j] = i;
                        }
                    }
                }
                back.push(bk);
                cost = next;
                prev = cand.clone();
            }
            let (mut j, total) = prev
                .iter()
                .enumerate()
                .map(|(j, &u)| (j, cost[j] + self.d.d(u, right)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((0, f64::INFINITY));
            if total < current - self.eps {
                for k in (0..w).rev() {
                    self.nodes[idx[k]] = self.sets[self.order[idx[k]]][j];
                    self.dirty_move[self.order[idx[k]]] = true;
                    j = back[k][j];
                }
                improved = true;
            }
        }
        improved
    }

    fn local_search(&mut self) {
        loop {
            let a = self.reinsertion_pass();
            let b = self.two_opt_pass();
            let c = self.window_pass(6);
            if !(a || b || c) {
                break;
            }
        }
    }
}

/// Solves a GTSP instance with the iterated local search until `max_iterations` kicks or
/// `stall_iterations` kicks in a row without a better tour; `time_limit_s` is an outer cap
/// only (reported as `StopRule::TimeLimit` when it fires), so results do not depend on load.
///
/// # Performance
/// One kick costs O(m^2 |set|) for reinsertion plus O(m |set|^2) for the windowed DP.
pub fn solve_gtsp(problem: &GtspProblem, opts: &SolveOptions) -> Result<GtspSolution, SequenceError> {
    check_limit(opts)?;
    let started = Instant::now();
    solve_gtsp_from(problem, opts, None, &Cap::new(started, opts.time_limit_s), started)
}

fn check_limit(opts: &SolveOptions) -> Result<(), SequenceError> {
    if !(opts.time_limit_s.is_finite() && opts.time_limit_s > 0.0) {
        return Err(SequenceError::BadParameter {
            name: "time_limit_s",
            message: format!("{} is not positive", opts.time_limit_s),
        });
    }
    Ok(())
}

fn solve_gtsp_from(
    problem: &GtspProblem,
    opts: &SolveOptions,
    initial: Option<&[usize]>,
    cap: &Cap,
    started: Instant,
) -> Result<GtspSolution, SequenceError> {
    let limits = Limits {
        max_iterations: opts.max_iterations.unwrap_or(u64::MAX),
        stall: opts.stall_iterations.max(1),
        cap,
    };
    let d = Dist { c: &problem.costs };
    let sets = &problem.sets;
    let m = sets.len();
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let order = match initial {
        Some(o) => o.to_vec(),
        None => relaxed_order(problem, opts, cap)?,
    };
    let (nodes, _) = cluster_optimisation(&d, sets, &order);
    let max_c = problem.costs.as_slice().iter().copied().fold(0.0, f64::max);
    let eps = 1e-9 * max_c.max(1.0);
    let mut st = State {
        d: &d,
        sets,
        order,
        nodes,
        eps,
        dirty_move: vec![true; m],
        dirty_window: vec![true; m],
        dirty_flip: vec![true; m],
    };
    st.local_search();
    let (nodes, _) = cluster_optimisation(&d, sets, &st.order);
    st.nodes = nodes;
    let mut cur = st.length();
    let mut best = (st.order.clone(), st.nodes.clone(), cur);
    let mut iterations = 0;
    let mut since_best = 0;
    let mut since_better = 0;
    let mut best_at = Instant::now();
    let stop_rule = loop {
        if m <= 3 {
            break StopRule::Proven;
        }
        if let Some(rule) = limits.reached(iterations, since_better) {
            break rule;
        }
        iterations += 1;
        since_best += 1;
        since_better += 1;
        let saved = (st.order.clone(), st.nodes.clone());
        if iterations % 2 == 0 && m >= 8 {
            let i = rng.random_range(0..m);
            let span = 30.min(m - 2);
            let o1 = rng.random_range(1..span);
            let o2 = rng.random_range(o1 + 1..=span);
            let idx: Vec<usize> = (1..=o2).map(|k| (i + k) % m).collect();
            let perm: Vec<usize> = idx[o1..].iter().chain(idx[..o1].iter()).copied().collect();
            let (o, n): (Vec<usize>, Vec<usize>) = perm.iter().map(|&p| (st.order[p], st.nodes[p])).unzip();
            for (k, &p) in idx.iter().enumerate() {
                st.order[p] = o[k];
                st.nodes[p] = n[k];
            }
            for p in [i, i + 1, i + o2 - o1, i + o2 - o1 + 1, i + o2, i + o2 + 1] {
                st.touch(p % m);
            }
        } else {
            let restart = since_best >= STALL_KICKS;
            let k = if restart {
                m / 3
            } else {
                rng.random_range(2..=(m / 8).max(2))
            };
            if restart {
                since_best = 0;
                st.order.clone_from(&best.0);
                st.nodes.clone_from(&best.1);
                cur = f64::INFINITY;
            }
            let mut removed = Vec::with_capacity(k);
            for _ in 0..k.min(m - 2) {
                let i = rng.random_range(0..st.order.len());
                st.touch(i);
                removed.push(st.remove(i).0);
            }
            removed.shuffle(&mut rng);
            for s in removed {
                let (pos, v, _) = st.best_insertion(s);
                st.order.insert(pos, s);
                st.nodes.insert(pos, v);
                st.touch(pos);
            }
        }
        st.local_search();
        let len = st.length();
        if len <= cur + eps || len < best.2 * (1.0 + ACCEPT_WORSE) {
            cur = len;
            if len < best.2 - eps {
                best = (st.order.clone(), st.nodes.clone(), cur);
                since_best = 0;
                since_better = 0;
                best_at = Instant::now();
            }
        } else {
            st.order = saved.0;
            st.nodes = saved.1;
        }
    };
    // The cap may also have fired in the relaxation that gave the start order.
    let stop_rule = if cap.fired() && stop_rule != StopRule::Proven {
        StopRule::TimeLimit
    } else {
        stop_rule
    };
    let (order, mut configurations, best_len) = best;
    let (polished, total) = cluster_optimisation(&d, sets, &order);
    if total < best_len - eps {
        configurations = polished;
    }
    let legs: Vec<f64> = (0..m)
        .map(|i| d.d(configurations[i], configurations[(i + 1) % m]))
        .collect();
    let length = legs.iter().sum();
    Ok(GtspSolution {
        order,
        configurations,
        legs,
        length,
        iterations,
        stop_rule,
        best_found_at_s: best_at.saturating_duration_since(started).as_secs_f64(),
    })
}

/// Start order: the best tour of the independent-choice relaxation, under the same cap.
fn relaxed_order(problem: &GtspProblem, opts: &SolveOptions, cap: &Cap) -> Result<Vec<usize>, SequenceError> {
    opts.check()?;
    let relaxed = Problem::new(problem.independent_choice_costs());
    Ok(solve_within(&relaxed, opts, cap, Instant::now())?.tour)
}

/// Compares the thesis method (independent configuration choice per pair) with executable, consistent tours.
///
/// The task-level TSP and the GTSP search seeded with its order run by their work budgets
/// under one cap of `time_limit_s`.
pub fn configuration_gap(problem: &GtspProblem, opts: &SolveOptions) -> Result<ConfigurationGap, SequenceError> {
    check_limit(opts)?;
    opts.check()?;
    let started = Instant::now();
    let cap = Cap::new(started, opts.time_limit_s);
    let relaxed = Problem::new(problem.independent_choice_costs());
    let thesis = solve_within(&relaxed, opts, &cap, started)?;
    let (_, executable_length) = problem.best_configurations(&thesis.tour);
    let consistent = solve_gtsp_from(problem, opts, Some(&thesis.tour), &cap, Instant::now())?;
    let underestimate = executable_length - thesis.length;
    let underestimate_rel = if executable_length > 0.0 {
        underestimate / executable_length
    } else {
        0.0
    };
    Ok(ConfigurationGap {
        thesis_order: thesis.tour,
        thesis_length: thesis.length,
        executable_length,
        consistent,
        underestimate,
        underestimate_rel,
    })
}
