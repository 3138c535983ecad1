//! Encoding a sequenced part as the `tours` and `tour_summary` rows of the
//! `sequence` kind ([`super::tours`]).

use crate::error::{StageError, StageResult};
use crate::kinds::batch;
use crate::registry::ItemOutput;
use arrow::array::{ArrayRef, BooleanArray, Float64Array, Int64Array, StringArray};
use spindle_sequence::{Method, StopRule};
use std::collections::BTreeMap;
use std::sync::Arc;

/// A solved sequence, ready to become rows.
pub(super) struct Sequenced<'a> {
    pub(super) tasks: Vec<&'a str>,
    pub(super) clusters: Vec<Option<String>>,
    pub(super) configurations: Vec<Option<i64>>,
    /// Leg costs in order (n legs when closed, n - 1 when open).
    pub(super) legs: &'a [f64],
    pub(super) closed: bool,
    /// Motion time: the sum of the legs.
    pub(super) length: f64,
    /// Proven lower bound on the motion time.
    pub(super) lower_bound: f64,
    pub(super) optimal: bool,
    pub(super) method: &'static str,
    /// Which stop rule ended the part's solve.
    pub(super) stop_rule: StopRule,
    /// Time spent in each task, by task id (absent: none).
    pub(super) task_times: &'a BTreeMap<String, f64>,
    pub(super) dropped: usize,
    /// Motion time of the reference order, when given and feasible.
    pub(super) reference_s: Option<f64>,
    /// Configuration parts: motion time of the thesis-style tour, and of its
    /// order executed consistently (none when that must collide).
    pub(super) independent: Option<(f64, Option<f64>)>,
}

impl Sequenced<'_> {
    pub(super) fn output(self, id: &str, notes: Vec<StageError>) -> StageResult<ItemOutput> {
        let n = self.tasks.len();
        let legs = self.legs;
        let arriving: Vec<f64> = (0..n)
            .map(|p| match (p, self.closed) {
                (0, true) => legs[n - 1],
                (0, false) => 0.0,
                _ => legs[p - 1],
            })
            .collect();
        let in_task: Vec<f64> = self
            .tasks
            .iter()
            .map(|t| self.task_times.get(*t).copied().unwrap_or(0.0))
            .collect();
        let cumulative: Vec<f64> = (0..n)
            .map(|p| legs[..p].iter().zip(&in_task).fold(0.0, |at, (l, t)| at + l + t))
            .collect();
        let task_time: f64 = in_task.iter().sum();
        let cycle = self.length + task_time;
        let lower_bound = self.lower_bound + task_time;
        let gap = if cycle > 0.0 {
            (cycle - lower_bound) / cycle
        } else {
            0.0
        };
        let with_tasks = |motion: f64| motion + task_time;
        let tours: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from(vec![id; n])),
            Arc::new(Int64Array::from((0..n as i64).collect::<Vec<_>>())),
            Arc::new(StringArray::from(self.tasks)),
            Arc::new(StringArray::from(self.clusters)),
            Arc::new(Int64Array::from(self.configurations)),
            Arc::new(Float64Array::from(arriving)),
            Arc::new(Float64Array::from(in_task)),
            Arc::new(Float64Array::from(cumulative)),
        ];
        let summary: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from(vec![id])),
            Arc::new(Float64Array::from(vec![cycle])),
            Arc::new(Float64Array::from(vec![self.length])),
            Arc::new(Float64Array::from(vec![task_time])),
            Arc::new(Float64Array::from(vec![lower_bound])),
            Arc::new(Float64Array::from(vec![gap])),
            Arc::new(BooleanArray::from(vec![self.optimal])),
            Arc::new(StringArray::from(vec![self.method])),
            Arc::new(StringArray::from(vec![self.stop_rule.name()])),
            Arc::new(Int64Array::from(vec![n as i64])),
            Arc::new(Int64Array::from(vec![self.dropped as i64])),
            Arc::new(Float64Array::from(vec![self.reference_s.map(with_tasks)])),
            Arc::new(Float64Array::from(vec![self.independent.map(|i| with_tasks(i.0))])),
            Arc::new(Float64Array::from(vec![self
                .independent
                .and_then(|i| i.1)
                .map(with_tasks)])),
        ];
        Ok(ItemOutput {
            tables: vec![batch("tours", tours)?, batch("tour_summary", summary)?],
            errors: notes,
            files: Vec::new(),
        })
    }
}

/// The `method` column's name of a solver method.
pub(super) fn method_name(m: Method) -> &'static str {
    match m {
        Method::Trivial => "trivial",
        Method::DynamicProgramming => "dynamic_programming",
        Method::BranchAndBound => "branch_and_bound",
        Method::BranchAndCut => "branch_and_cut",
        Method::Heuristic => "heuristic",
    }
}
