//! A configuration-level part as the `sequence` stage reads it: every task a
//! set of configurations (tool angle x IK branch) and the leg between every
//! two configurations of different tasks, collision-free or not.
//! [`sequence_configurations`] sequences it configuration-consistently (the
//! generalized TSP): one configuration per task, colliding legs never taken,
//! and the lower bound that of the task-level TSP over the cheapest
//! collision-free configuration pairs (the thesis' independent choice, a
//! relaxation). A task without a single collision-free leg is dropped with a
//! note; a search that cannot avoid colliding legs fails its part.

use std::collections::BTreeSet;

use crate::gtsp::{solve_gtsp, GtspProblem};
use crate::matrix::CostMatrix;
use crate::part::{reference_order, PartError, Reference};
use crate::presolve::{self, SetRelaxation};
use crate::problem::Problem;
use crate::{solve, SolveOptions, StopRule};

/// A part's configuration-level legs as read from its rows.
#[derive(Debug, Clone, Default)]
pub struct ConfigLegs {
    /// (task, configuration) of every node, sorted.
    pub nodes: Vec<(String, i64)>,
    /// Row-major over nodes: (time_s, time_s + penalty_s) of a collision-free
    /// leg; `None` for a colliding leg, inside a task and on the diagonal.
    pub free: Vec<Option<(f64, f64)>>,
    /// Whether any leg carries a penalty (then the tour's objective is not its time).
    pub penalised: bool,
}

impl ConfigLegs {
    /// The collision-free leg u-v: (time, time + penalty).
    pub fn leg(&self, u: usize, v: usize) -> Option<(f64, f64)> {
        self.free[u * self.nodes.len() + v]
    }

    /// The largest objective (time + penalty) of a collision-free leg between `nodes`.
    fn widest(&self, nodes: &[usize]) -> f64 {
        nodes
            .iter()
            .flat_map(|&u| nodes.iter().filter_map(move |&v| self.leg(u, v)))
            .fold(0.0, |w, l| w.max(l.1))
    }

    fn node(&self, u: usize) -> String {
        format!("{} (configuration {})", self.nodes[u].0, self.nodes[u].1)
    }
}

/// A configuration-consistent tour of a part.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigurationTour {
    /// Visited task ids, in order (a closed tour).
    pub tasks: Vec<String>,
    /// The configuration chosen at each visited task.
    pub configurations: Vec<i64>,
    /// Movement time of each leg, the last one back to the first task.
    pub legs: Vec<f64>,
    /// Sum of `legs`.
    pub length: f64,
    /// Proven lower bound on the movement time of every consistent tour.
    pub lower_bound: f64,
    /// Whether the bound meets the tour.
    pub optimal: bool,
    /// Which stop rule ended the search.
    pub stop_rule: StopRule,
    /// Tasks dropped (no collision-free leg at all).
    pub dropped: usize,
    /// Movement time of the reference order executed with one configuration per task.
    pub reference_s: Option<f64>,
    /// Movement time of the thesis-style tour (each leg at its own best configurations).
    pub thesis_s: f64,
    /// Movement time of that tour's order executed consistently (none when it must collide).
    pub thesis_executed_s: Option<f64>,
}

/// The task-level relaxation of a configuration part: for every two tasks the
/// collision-free configuration pair that is cheapest by a key, as a TSP whose
/// task pairs without one are forbidden connections.
struct Relaxation {
    problem: Problem,
    /// Movement time of each task pair's chosen configuration pair, row-major.
    time: Vec<f64>,
}

impl Relaxation {
    fn new(legs: &ConfigLegs, sets: &[Vec<usize>], key: impl Fn((f64, f64)) -> f64) -> Result<Self, PartError> {
        let r = SetRelaxation::new(sets, |u, v| legs.leg(u, v), key)
            .map_err(|e| PartError::Configurations(e.to_string()))?;
        let time = r.chosen.iter().map(|l| l.map_or(f64::INFINITY, |l| l.0)).collect();
        Ok(Self {
            problem: r.problem,
            time,
        })
    }

    /// Movement time of a closed task order under the relaxation's choices.
    fn time_of(&self, order: &[usize]) -> f64 {
        let m = self.problem.costs.n();
        (0..order.len())
            .map(|k| self.time[order[k] * m + order[(k + 1) % order.len()]])
            .sum()
    }
}

/// Sequences a configuration part consistently; appends row-level notes to `notes`.
///
/// The search minimises time + penalty; the tour reports movement time.
pub fn sequence_configurations(
    legs: &ConfigLegs,
    costs_origin: &str,
    reference: Option<&Reference>,
    opts: &SolveOptions,
    notes: &mut Vec<String>,
) -> Result<ConfigurationTour, PartError> {
    let fail = PartError::Configurations;
    let all: Vec<&str> = legs
        .nodes
        .iter()
        .map(|n| n.0.as_str())
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let of_task = |t: &str| -> Vec<usize> { (0..legs.nodes.len()).filter(|&u| legs.nodes[u].0 == t).collect() };
    let (mut tasks, mut dropped) = (Vec::new(), BTreeSet::new());
    for &t in &all {
        let mine = of_task(t);
        let reaches = mine
            .iter()
            .any(|&u| (0..legs.nodes.len()).any(|v| legs.leg(u, v).is_some()));
        if reaches {
            tasks.push(t);
        } else {
            notes.push(format!(
                "task {t} dropped from the sequence: none of its {} configurations has a collision-free leg to any other task",
                mine.len()
            ));
            dropped.insert(t.to_string());
        }
    }
    if tasks.len() < 2 {
        return Err(fail(format!(
            "{costs_origin}: fewer than two tasks have a collision-free leg between them; {}",
            notes.join("; ")
        )));
    }
    // Node ids of the sequenced tasks' configurations, set by set.
    let sets: Vec<Vec<usize>> = tasks.iter().map(|t| of_task(t)).collect();
    let legend = || {
        let names: Vec<String> = tasks.iter().enumerate().map(|(k, t)| format!("{k} = {t}")).collect();
        format!(" (tasks: {})", names.join(", "))
    };
    // The thesis method: each leg at its own best collision-free configuration pair.
    let relaxed = Relaxation::new(legs, &sets, |l| l.1)?;
    let thesis = solve(&relaxed.problem, opts).map_err(|e| {
        fail(format!(
            "no tour over the collision-free legs even with each leg choosing its own configurations: {e}{}",
            legend()
        ))
    })?;
    // The consistent search runs on the configurations some collision-free tour can use.
    let usable = presolve::tour_capable(&sets, |u, v| legs.leg(u, v).is_some());
    if let Some(k) = usable.iter().position(Vec::is_empty) {
        return Err(fail(format!(
            "no collision-free configuration-consistent tour visits task {}: none of its {} configurations has collision-free legs to two other tasks that can be continued",
            tasks[k],
            sets[k].len()
        )));
    }
    let kept: Vec<usize> = usable.iter().flatten().copied().collect();
    let mut local = vec![usize::MAX; legs.nodes.len()];
    for (k, &u) in kept.iter().enumerate() {
        local[u] = k;
    }
    let local_sets: Vec<Vec<usize>> = usable.iter().map(|s| s.iter().map(|&u| local[u]).collect()).collect();
    // A colliding leg costs more than any tour of collision-free legs, so the search
    // avoids it whenever it can; a tour that still takes one is rejected below.
    let colliding = tasks.len() as f64 * legs.widest(&kept) + 1.0;
    let m = kept.len();
    let matrix = CostMatrix::from_fn(m, |i, j| legs.leg(kept[i], kept[j]).map_or(colliding, |l| l.1))
        .map_err(|e| fail(format!("{costs_origin}: {e}")))?;
    let problem = GtspProblem::new(matrix, local_sets).map_err(|e| fail(format!("{costs_origin}: {e}")))?;
    // Its bound holds for the time of every consistent tour when the legs cost their time.
    let bound = if legs.penalised {
        let by_time = Relaxation::new(legs, &sets, |l| l.0)?;
        solve(&by_time.problem, opts)
            .map_err(|e| fail(format!("task-level bound: {e}")))?
            .lower_bound
    } else {
        thesis.lower_bound
    };
    let s = solve_gtsp(&problem, opts).map_err(|e| fail(e.to_string()))?;
    let chosen: Vec<usize> = s.configurations.iter().map(|&v| kept[v]).collect();
    let n = chosen.len();
    let mut times = Vec::with_capacity(n);
    for k in 0..n {
        let (u, v) = (chosen[k], chosen[(k + 1) % n]);
        match legs.leg(u, v) {
            Some(l) => times.push(l.0),
            None => {
                return Err(fail(format!(
                    "no collision-free configuration-consistent tour found: the best tour the search found moves {} -> {}, which collides{}",
                    legs.node(u),
                    legs.node(v),
                    if notes.is_empty() { String::new() } else { format!("; {}", notes.join("; ")) }
                )))
            }
        }
    }
    // A task order executed with one configuration per task: its time, or none when it must collide.
    let executed = |order: &[usize]| {
        let (nodes, objective) = problem.best_configurations(order);
        (objective < colliding).then(|| {
            (0..nodes.len())
                .map(|k| {
                    legs.leg(kept[nodes[k]], kept[nodes[(k + 1) % nodes.len()]])
                        .map_or(0.0, |l| l.0)
                })
                .sum::<f64>()
        })
    };
    // None when that order must collide somewhere: a result (the summary's empty cell), not a failure.
    let thesis_executed_s = executed(&thesis.tour);
    let order = reference
        .map(|r| reference_order(r, &tasks, &dropped, notes).map(|o| (o, r)))
        .transpose()?;
    let reference_s = order.and_then(|(order, r)| {
        let t = executed(&order);
        if t.is_none() {
            notes.push(format!(
                "{}: the reference order has no time: it has no collision-free execution with one configuration per task",
                r.origin
            ));
        }
        t
    });
    let length: f64 = times.iter().sum();
    let lower_bound = bound.min(length);
    let optimal = lower_bound >= length * (1.0 - 1e-12);
    Ok(ConfigurationTour {
        tasks: s.order.iter().map(|&t| tasks[t].to_string()).collect(),
        configurations: chosen.iter().map(|&u| legs.nodes[u].1).collect(),
        legs: times,
        length,
        lower_bound,
        optimal,
        stop_rule: if optimal { StopRule::Proven } else { s.stop_rule },
        dropped: dropped.len(),
        reference_s,
        thesis_s: relaxed.time_of(&thesis.tour),
        thesis_executed_s,
    })
}
