//! A part as the `sequence` stage reads it: named tasks, the cost of every
//! task pair (or why it has no feasible motion), constraints by task index
//! and an optional reference order. [`sequence_part`] presolves it (drops the
//! tasks no tour can visit, with the constraints that name them, and
//! renumbers the rest), solves it and evaluates the reference order over the
//! same costs and constraints; every step that changes the problem leaves a
//! note for the part's row-level errors. The configuration-level part (the
//! GTSP) is [`crate::part_gtsp`].

use std::collections::{BTreeMap, BTreeSet};

use thiserror::Error;

use crate::matrix::CostMatrix;
use crate::presolve::{self, Renumbering};
use crate::problem::{Cluster, Ends, Problem};
use crate::{solve, SequenceError, Solution, SolveOptions};

/// A part's pairwise costs as read from its rows, over every task they name.
#[derive(Debug, Clone, Default)]
pub struct PairCosts {
    /// Task ids, sorted; node id k is `tasks[k]`.
    pub tasks: Vec<String>,
    /// Row-major `n x n`; `None` on the diagonal and for infeasible pairs.
    pub cost: Vec<Option<f64>>,
    /// Why each infeasible pair is infeasible, keyed `(min, max)`.
    pub why: BTreeMap<(usize, usize), String>,
}

impl PairCosts {
    /// Whether the pair u-v has a feasible motion.
    pub fn feasible(&self, u: usize, v: usize) -> bool {
        !self.why.contains_key(&(u.min(v), u.max(v)))
    }

    /// What the cost rows of task `v` give as reasons: the parts naming the
    /// task itself when there are any (`task X unreachable: ...`), else all, at most three.
    pub fn reasons(&self, v: usize) -> String {
        let mut all: Vec<&str> = Vec::new();
        for (&(a, c), why) in &self.why {
            if a == v || c == v {
                for part in why.split("; ") {
                    if !all.contains(&part) {
                        all.push(part);
                    }
                }
            }
        }
        let own = format!("task {} ", self.tasks[v]);
        let mine: Vec<&str> = all.iter().copied().filter(|r| r.starts_with(&own)).collect();
        let shown = if mine.is_empty() { all } else { mine };
        let mut s = shown.iter().take(3).copied().collect::<Vec<_>>().join("; ");
        if shown.len() > 3 {
            s.push_str(&format!("; and {} more", shown.len() - 3));
        }
        s
    }
}

/// The constraints of a part over the node ids of all its tasks.
#[derive(Debug, Clone, Default)]
pub struct PartConstraints {
    /// Cluster name -> its tasks (clusters nest when one contains another).
    pub clusters: BTreeMap<String, Vec<usize>>,
    /// Tool of a cluster, by cluster name.
    pub tools: BTreeMap<String, String>,
    /// Connections that must be in the tour.
    pub forced: Vec<(usize, usize)>,
    /// Connections that must not be in the tour.
    pub forbidden: Vec<(usize, usize)>,
    /// Fixed first task (an open path, or a closed tour through it when it is also the end).
    pub start: Option<usize>,
    /// Fixed last task.
    pub end: Option<usize>,
}

/// One row of a reference order: its position, task and where the row is (for messages).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceRow {
    /// Position in the order (sorted, each once).
    pub position: i64,
    /// Task id.
    pub task: String,
    /// Where the row is, e.g. `file: data row 3`.
    pub at: String,
    /// The row's data-row number in its table (1-based), for error rows.
    pub row: Option<u64>,
}

/// A given task order (e.g. the operator's intuitive one) and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// The part's rows, in any order.
    pub rows: Vec<ReferenceRow>,
    /// The table the rows came from, for notes.
    pub origin: String,
}

/// Why a part cannot be sequenced; the message is the one line for its error row.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PartError {
    /// No task pair of the part has a feasible motion.
    #[error("no two tasks of the part have a feasible motion between them: {reasons}")]
    NoFeasiblePair {
        /// The cost rows' reasons.
        reasons: String,
    },
    /// A forced connection joins a pair without a feasible motion.
    #[error("forced connection {a}-{b} has no feasible motion: {why}")]
    ForcedInfeasible {
        /// One task.
        a: String,
        /// The other task.
        b: String,
        /// The cost rows' reason.
        why: String,
    },
    /// A tool names a cluster the part does not have.
    #[error("{origin}: a tool is given for cluster '{cluster}', which the part does not have")]
    ToolWithoutCluster {
        /// The constraints table.
        origin: String,
        /// The cluster named.
        cluster: String,
    },
    /// The costs do not make a valid matrix.
    #[error("{origin}: {error}")]
    Costs {
        /// The costs table.
        origin: String,
        /// What is wrong.
        error: SequenceError,
    },
    /// A reference order names a task twice, a position twice, an unknown task or misses one.
    #[error("{message}")]
    Reference {
        /// The one-line message (it names the table and row).
        message: String,
        /// The offending row's data-row number, when one row is at fault.
        row: Option<u64>,
        /// The offending column, when one row is at fault.
        field: Option<&'static str>,
    },
    /// The solver found no tour: its reason, the tasks the costs leave tight, and the notes so far.
    #[error("{0}")]
    NoTour(String),
    /// The configuration-level search found no valid tour ([`crate::part_gtsp`]).
    #[error("{0}")]
    Configurations(String),
}

/// A part's sequencing problem with the names behind its node ids.
#[derive(Debug, Clone)]
pub struct PartProblem {
    /// The sequenced tasks (dropped ones left out), by node id.
    pub tasks: Vec<String>,
    /// The problem over them.
    pub problem: Problem,
    /// Names of `problem.clusters`.
    pub cluster_names: Vec<String>,
    /// Pairs forbidden because the costs found no feasible motion.
    infeasible: BTreeSet<(usize, usize)>,
    /// Why each infeasible pair is infeasible.
    why: BTreeMap<(usize, usize), String>,
    /// Tasks left out because no tour can visit them.
    pub dropped: BTreeSet<String>,
}

/// A sequenced part.
#[derive(Debug, Clone)]
pub struct PartTour {
    /// The solver's solution over the kept tasks.
    pub solution: Solution,
    /// Visited task ids, in order.
    pub tasks: Vec<String>,
    /// Innermost cluster of each visited task, in order.
    pub clusters: Vec<Option<String>>,
    /// Tasks dropped by the presolve.
    pub dropped: usize,
    /// Motion time of the reference order, when given and feasible.
    pub reference_s: Option<f64>,
}

/// Everything the stage read of one part with task-level costs.
#[derive(Debug, Clone)]
pub struct PartInput<'a> {
    /// Costs of every task pair.
    pub pairs: &'a PairCosts,
    /// Constraints over the tasks of `pairs`.
    pub constraints: PartConstraints,
    /// Time of one tool change, paid on every leg between clusters of different tools.
    pub tool_change_s: f64,
    /// The costs table, for messages.
    pub costs_origin: &'a str,
    /// The constraints table, for messages.
    pub constraints_origin: &'a str,
    /// A reference order to evaluate.
    pub reference: Option<&'a Reference>,
}

/// Presolves, solves and evaluates a part; appends row-level notes to `notes`.
pub fn sequence_part(input: PartInput, opts: &SolveOptions, notes: &mut Vec<String>) -> Result<PartTour, PartError> {
    let reference = input.reference;
    let built = PartProblem::build(input, notes)?;
    let names: Vec<&str> = built.tasks.iter().map(String::as_str).collect();
    let order = reference
        .map(|r| reference_order(r, &names, &built.dropped, notes).map(|o| (o, r)))
        .transpose()?;
    let s = solve(&built.problem, opts).map_err(|e| {
        let also = if notes.is_empty() {
            String::new()
        } else {
            format!("; {}", notes.join("; "))
        };
        PartError::NoTour(format!("{e}{}{}{also}", built.bottlenecks(), built.legend()))
    })?;
    let reference_s = order.and_then(|(order, r)| match built.evaluate(&order) {
        Ok(t) => Some(t),
        Err(e) => {
            notes.push(format!("{}: the reference order has no time: {e}", r.origin));
            None
        }
    });
    let clusters = built.task_clusters();
    Ok(PartTour {
        tasks: s.tour.iter().map(|&v| built.tasks[v].clone()).collect(),
        clusters: s.tour.iter().map(|&v| clusters[v].clone()).collect(),
        dropped: built.dropped.len(),
        reference_s,
        solution: s,
    })
}

impl PartProblem {
    /// The part's problem over the tasks that have a feasible pair, plus row-level notes
    /// (dropped tasks and the constraints removed with them).
    pub fn build(input: PartInput, notes: &mut Vec<String>) -> Result<Self, PartError> {
        let PartInput {
            pairs,
            constraints: c,
            tool_change_s,
            costs_origin,
            constraints_origin,
            ..
        } = input;
        let all = &pairs.tasks;
        let n = all.len();
        let walled = presolve::walled_in(n, |u, v| pairs.feasible(u, v));
        if !walled.is_empty() && walled.len() == n {
            return Err(PartError::NoFeasiblePair {
                reasons: pairs.reasons(0),
            });
        }
        let closed = c.start.is_none() && c.end.is_none();
        let one_move = if closed {
            presolve::one_move_left(n, |u, v| pairs.feasible(u, v), &walled)
        } else {
            Vec::new()
        };
        let walled: Vec<usize> = {
            let mut all_dropped: Vec<usize> = walled.iter().chain(one_move.iter().map(|d| &d.0)).copied().collect();
            all_dropped.sort_unstable();
            all_dropped
        };
        let renumbering = Renumbering::dropping(n, &walled);
        let (kept, id) = (&renumbering.kept, &renumbering.id);
        for &v in &walled {
            let left: Vec<&str> = c
                .clusters
                .iter()
                .filter(|(_, m)| m.contains(&v))
                .map(|(name, _)| name.as_str())
                .collect();
            let leaves = if left.is_empty() {
                String::new()
            } else {
                format!(" (it leaves cluster {})", left.join(", "))
            };
            let why = match one_move.iter().find(|d| d.0 == v) {
                Some(&(_, to)) => format!(
                    "a closed tour needs two feasible moves at every task, and it has one left (to {})",
                    all[to]
                ),
                None => "no feasible motion to any other task".into(),
            };
            notes.push(format!(
                "task {} dropped from the sequence{leaves}: {why}: {}",
                all[v],
                pairs.reasons(v)
            ));
        }
        let mut problem_forced = Vec::new();
        for &(a, z) in &c.forced {
            match (id[a], id[z]) {
                (Some(x), Some(y)) => {
                    if let Some(w) = pairs.why.get(&(a.min(z), a.max(z))) {
                        return Err(PartError::ForcedInfeasible {
                            a: all[a].clone(),
                            b: all[z].clone(),
                            why: w.clone(),
                        });
                    }
                    problem_forced.push((x, y));
                }
                _ => {
                    let gone = if id[a].is_none() { &all[a] } else { &all[z] };
                    notes.push(format!(
                        "forced connection {}-{} removed: task {gone} is dropped",
                        all[a], all[z]
                    ));
                }
            }
        }
        let mut end_of = |slot: Option<usize>, what: &str| match slot {
            Some(v) if id[v].is_none() => {
                notes.push(format!(
                    "{what} task {} is dropped; the part is sequenced without a fixed {what}",
                    all[v]
                ));
                None
            }
            other => other.and_then(|v| id[v]),
        };
        let (start, end) = (end_of(c.start, "start"), end_of(c.end, "end"));
        let m = kept.len();
        // Forbidden pairs never enter a tour; any finite cost keeps the matrix valid,
        // and one above every feasible tour keeps the solver's bounds uninfluenced.
        let above_all = pairs.cost.iter().flatten().sum::<f64>() + 1.0;
        let matrix =
            CostMatrix::from_fn(m, |i, j| pairs.cost[kept[i] * n + kept[j]].unwrap_or(above_all)).map_err(|error| {
                PartError::Costs {
                    origin: costs_origin.to_string(),
                    error,
                }
            })?;
        let mut problem = Problem::new(matrix);
        let why: BTreeMap<(usize, usize), String> = pairs
            .why
            .iter()
            .filter_map(|(&(a, z), w)| Some((renumbering.pair((a, z))?, w.clone())))
            .collect();
        problem.forbidden = why.keys().copied().collect();
        problem
            .forbidden
            .extend(c.forbidden.iter().filter_map(|&(a, z)| renumbering.pair((a, z))));
        problem.forced = problem_forced;
        if start.is_some() || end.is_some() {
            problem.ends = Ends::Path { start, end };
        }
        if let Some(name) = c.tools.keys().find(|name| !c.clusters.contains_key(*name)) {
            return Err(PartError::ToolWithoutCluster {
                origin: constraints_origin.to_string(),
                cluster: name.clone(),
            });
        }
        Ok(Self {
            tasks: kept.iter().map(|&v| all[v].clone()).collect(),
            problem,
            cluster_names: Vec::new(),
            infeasible: why.keys().copied().collect(),
            why,
            dropped: walled.iter().map(|&v| all[v].clone()).collect(),
        }
        .with_clusters(c, &renumbering, tool_change_s))
    }

    /// Adds the kept clusters (and their tools) to the problem.
    fn with_clusters(mut self, c: PartConstraints, renumbering: &Renumbering, tool_change_s: f64) -> Self {
        let tool_ids: BTreeMap<&str, u32> = c
            .tools
            .values()
            .map(String::as_str)
            .collect::<BTreeSet<_>>()
            .into_iter()
            .zip(0..)
            .collect();
        self.problem.tool_change_cost = tool_change_s;
        for (name, nodes) in &c.clusters {
            let nodes = renumbering.nodes(nodes);
            if nodes.is_empty() {
                continue;
            }
            let tool = c.tools.get(name).map(|t| tool_ids[t.as_str()]);
            self.problem.clusters.push(Cluster { nodes, tool });
            self.cluster_names.push(name.clone());
        }
        self
    }

    /// Tasks the costs leave with at most two feasible neighbours: where an
    /// infeasible tour usually comes from when the constraints alone are consistent.
    pub fn bottlenecks(&self) -> String {
        if self.infeasible.is_empty() {
            return String::new();
        }
        let n = self.tasks.len();
        let mut tight = Vec::new();
        for v in 0..n {
            let ok: Vec<&str> = (0..n)
                .filter(|&u| u != v && !self.infeasible.contains(&(u.min(v), u.max(v))))
                .map(|u| self.tasks[u].as_str())
                .collect();
            if ok.len() <= 2 {
                tight.push(format!("{} only to {}", self.tasks[v], ok.join(", ")));
            }
        }
        let mut s = format!(
            "; {} of {} task pairs have no feasible motion in the costs",
            self.infeasible.len(),
            n * (n - 1) / 2
        );
        if !tight.is_empty() {
            s.push_str(&format!(" (feasible moves: {})", tight.join("; ")));
        }
        s
    }

    /// The names behind node and cluster ids, for solver messages.
    pub fn legend(&self) -> String {
        let nodes: Vec<String> = self
            .tasks
            .iter()
            .enumerate()
            .map(|(i, t)| format!("{i} = {t}"))
            .collect();
        let mut s = format!(" (nodes: {}", nodes.join(", "));
        if !self.cluster_names.is_empty() {
            let clusters: Vec<String> = self
                .cluster_names
                .iter()
                .enumerate()
                .map(|(k, c)| format!("#{k} = {c}"))
                .collect();
            s.push_str(&format!("; clusters: {}", clusters.join(", ")));
        }
        s.push(')');
        s
    }

    /// The innermost cluster of each task (smallest containing cluster).
    pub fn task_clusters(&self) -> Vec<Option<String>> {
        let mut best: Vec<Option<(usize, &str)>> = vec![None; self.tasks.len()];
        for (c, name) in self.problem.clusters.iter().zip(&self.cluster_names) {
            for &v in &c.nodes {
                if best[v].is_none_or(|(size, _)| c.nodes.len() < size) {
                    best[v] = Some((c.nodes.len(), name));
                }
            }
        }
        best.into_iter().map(|b| b.map(|(_, n)| n.to_string())).collect()
    }

    /// Motion time of a given order under the part's costs and constraints,
    /// or why it has none (an infeasible move, a broken constraint).
    pub fn evaluate(&self, order: &[usize]) -> Result<f64, String> {
        let n = order.len();
        let legs = if self.problem.is_closed() {
            n
        } else {
            n.saturating_sub(1)
        };
        for k in 0..legs {
            let (a, b) = (order[k], order[(k + 1) % n]);
            if let Some(w) = self.why.get(&(a.min(b), a.max(b))) {
                return Err(format!(
                    "it moves {} -> {}, which has no feasible motion: {w}",
                    self.tasks[a], self.tasks[b]
                ));
            }
        }
        let legs = self
            .problem
            .check_sequence(order)
            .map_err(|e| format!("{e}{}", self.legend()))?;
        Ok(legs.iter().sum())
    }
}

/// A reference order as indices into `tasks`; tasks in `dropped` are left out with a note.
pub(crate) fn reference_order(
    r: &Reference,
    tasks: &[&str],
    dropped: &BTreeSet<String>,
    notes: &mut Vec<String>,
) -> Result<Vec<usize>, PartError> {
    let index: BTreeMap<&str, usize> = tasks.iter().enumerate().map(|(k, &t)| (t, k)).collect();
    let mut by_position: Vec<(i64, usize)> = r.rows.iter().enumerate().map(|(i, row)| (row.position, i)).collect();
    by_position.sort_unstable();
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    let (mut order, mut skipped) = (Vec::new(), Vec::new());
    let at = |i: usize| r.rows[i].at.as_str();
    let bad_row = |message: String, i: usize, field: &'static str| PartError::Reference {
        message,
        row: r.rows[i].row,
        field: Some(field),
    };
    for (k, &(p, i)) in by_position.iter().enumerate() {
        if k > 0 && by_position[k - 1].0 == p {
            return Err(bad_row(
                format!(
                    "{}: position {p} is given twice (also {})",
                    at(i),
                    at(by_position[k - 1].1)
                ),
                i,
                "position",
            ));
        }
        let t = r.rows[i].task.as_str();
        if let Some(&first) = seen.get(t) {
            return Err(bad_row(
                format!("{}: task '{t}' is listed twice (also {})", at(i), at(first)),
                i,
                "task",
            ));
        }
        seen.insert(t, i);
        match index.get(t) {
            Some(&v) => order.push(v),
            None if dropped.contains(t) => skipped.push(t),
            None => {
                return Err(bad_row(
                    format!("{}: task '{t}' has no cost rows in this part", at(i)),
                    i,
                    "task",
                ))
            }
        }
    }
    let missing: Vec<&str> = tasks.iter().copied().filter(|t| !seen.contains_key(t)).collect();
    if !missing.is_empty() {
        return Err(PartError::Reference {
            message: format!(
                "{}: the part's reference order misses task {}",
                r.origin,
                missing.join(", ")
            ),
            row: None,
            field: Some("task"),
        });
    }
    if !skipped.is_empty() {
        notes.push(format!(
            "{}: the reference order is evaluated without the dropped task {}",
            r.origin,
            skipped.join(", ")
        ));
    }
    Ok(order)
}
