//! `sequence`: the best task order of every part (thesis ch. 4, eq. 25-33),
//! one item per part.
//!
//! Costs come from `movement_costs` (the `costs` table), from a
//! `task_costs` table or from `configuration_costs` (the `config_costs`
//! table; exactly one of the three is wired). A part's tasks are
//! the tasks named in its cost rows, indexed in sorted id order; every
//! unordered pair needs exactly one row. A pair with `feasible = false`
//! becomes a forbidden connection (eq. 30). Constraints come from the part
//! catalog (task clusters, forced/forbidden connections, homes) and/or a
//! `sequence_constraints` table: clusters (eq. 31-33, nested when one
//! cluster contains another), forced (eq. 29) and forbidden connections,
//! fixed start/end tasks (the safe homes of Test 5: an open path, or a closed
//! tour through the home when start = end) and the tools of clusters (kind
//! `tool`: a leg between clusters of different tools pays `tool_change_s`,
//! and its `leg_time_s` includes it). Catalog homes are used when the
//! costs have rows for them (first home = start, last = end); otherwise the
//! part is sequenced without them and a row-level error says so. The
//! catalog is either form `movement_costs` reads (per-part TOML files or the
//! catalog Parquet tables).
//!
//! Legs of a `costs` or `task_costs` table cost their `time_s`: the
//! compliance option's `penalty_s` has already chosen each pair's end
//! configurations, and the tour minimises the time the robot actually moves.
//! Over `config_costs` the tour itself chooses the configurations, so there
//! the penalty enters its objective (below).
//!
//! A task without a single feasible pair (unreachable, or walled in) is
//! dropped from its part's problem and the rest is sequenced: a row-level
//! error names the task and the reason its cost rows give. So is, in a
//! closed tour, a task left with a single feasible move (repeatedly, while
//! more than three tasks remain): no closed tour can pass through it. The
//! dropped task leaves its clusters; a forced connection or a fixed start/end with it is
//! removed, each with a row-level error. A part whose remaining data or
//! constraints admit no tour fails alone with the solver's reason; the others
//! complete.
//!
//! Time spent in the tasks themselves (thesis 3.7: a grinding path at the
//! task, the catalog's `path.duration_s`) comes from the catalog when it is
//! wired, else from the `task_reach` table (its `task_duration_s`, written by
//! `movement_costs` from the same catalog: the data path for a pipeline that
//! sequences the costs without the catalog's constraints); when both are
//! wired they must agree. Every task is visited once, so task time adds the
//! same amount to every tour and leaves the optimal order unchanged; the
//! tours' cumulative times and the summary's cycle time include it, and the
//! summary splits the cycle into motion and task time.
//!
//! A `reference_orders` table (input `reference`) gives a part's order as an
//! operator would choose it (the intuitive order of thesis 4.3, Figure 49):
//! it is evaluated over the same costs, constraints and task times into the
//! summary's `reference_cycle_time_s`. A reference that takes an infeasible
//! move or breaks a constraint gets no time and a row-level error saying why;
//! one that names an unknown task, or misses one, fails its part.
//!
//! When a part's cost rows name configurations (`config_costs`, or
//! `task_costs` with `config_a`, `config_b`: tool angle x IK branch), the
//! part is sequenced configuration-consistently (the generalized TSP of
//! issue 5, beyond the thesis): one configuration per task, legs costed
//! between the chosen ones, and the lower bound that of the task-level TSP
//! over the cheapest collision-free configuration pairs (a relaxation). A
//! leg with `feasible = false` (its move collides) is never taken: a task
//! with no collision-free leg at all is dropped like an unreachable one, and
//! a part whose search finds no tour without a colliding leg fails. Every
//! configuration pair of every two tasks needs its row, so that a missing
//! leg is an error rather than a silent collision. The search minimises
//! `time_s + penalty_s` (`config_costs`: the compliance option's `weigh`
//! penalty, 0 otherwise); the tours and the summary report the movement
//! time. The relaxation's tour is what the thesis method reports (each leg
//! picks its configurations on its own); the summary gives its time and the
//! time of its order executed with one configuration per task (empty when
//! every such execution collides), so the two methods compare on every such
//! part.
//!
//! Each part stops by the solver's rules (a proof, `stall_iterations` kicks
//! without a better tour, `max_iterations` kicks, the `time_limit_s` cap)
//! and its summary's `stop_rule` says which fired. Results are
//! deterministic: the solver is seeded from the stage seed and budgets every
//! phase by counted work; only a part whose solve hits the `time_limit_s`
//! cap (`stop_rule = time_limit`) depends on machine speed.
//!
//! This adapter decodes a part's rows ([`super::decode`]), calls
//! `spindle_sequence::part::sequence_part` (or `part_gtsp::sequence_configurations`
//! for configuration-level costs) and encodes the result ([`super::encode`]).

use super::decode::{catalog_origin, has_configurations, load_catalog, Part};
use super::encode::{method_name, Sequenced};
use crate::data::{group_rows, take_rows, Fingerprint, InputData, TableInput};
use crate::error::{ErrorKind, StageError, StageResult};
use crate::registry::{
    check_params_as, params_from, schema_of, DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage,
    StageKind,
};
use arrow::array::RecordBatch;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use spindle_sequence::part::{sequence_part, PartError, PartInput};
use spindle_sequence::part_gtsp::sequence_configurations;
use spindle_sequence::{solve, CostMatrix, ExactMode, Problem, SolveOptions};
use std::collections::BTreeMap;

/// The `sequence` kind.
pub struct Sequence;

/// Stage default of `max_iterations`: bounds each part's local search (the
/// crate leaves kicks unbounded and ends it by the stall rule).
const DEFAULT_MAX_ITERATIONS: u64 = 2000;

/// When to search exactly (the crate's `ExactMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Exact {
    /// Exact up to `exact_max_nodes`, heuristic beyond.
    Auto,
    /// Always branch-and-bound, until the time limit.
    Always,
    /// Heuristic only, with the root lower bound.
    Never,
}

/// Parameters: the solver's budget and policy, per part.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Wall-clock budget of one part's solve [s].
    pub time_limit_s: f64,
    /// Cap on heuristic kicks per part, so that tours do not depend on machine speed.
    pub max_iterations: u64,
    /// Stop rule: a part's local search ends after this many kicks in a row without a better tour.
    pub stall_iterations: u64,
    /// Exact search policy: auto (exact up to exact_max_nodes), always, never.
    pub exact: Exact,
    /// Largest part (tasks, plus one for an open path) searched exactly under `auto`.
    pub exact_max_nodes: usize,
    /// Largest part solved by dynamic programming (at most 16).
    pub dp_max_nodes: usize,
    /// Time of one tool change [s], paid on every leg between clusters that
    /// the constraints table gives different tools (kind `tool`).
    pub tool_change_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        let d = SolveOptions::default();
        let exact = match d.exact {
            ExactMode::Auto => Exact::Auto,
            ExactMode::Always => Exact::Always,
            ExactMode::Never => Exact::Never,
        };
        Self {
            time_limit_s: d.time_limit_s,
            max_iterations: d.max_iterations.unwrap_or(DEFAULT_MAX_ITERATIONS),
            stall_iterations: d.stall_iterations,
            exact,
            exact_max_nodes: d.exact_max_nodes,
            dp_max_nodes: d.dp_max_nodes,
            tool_change_s: 0.0,
        }
    }
}

impl Params {
    fn solve_options(&self, seed: u64) -> SolveOptions {
        SolveOptions {
            time_limit_s: self.time_limit_s,
            seed,
            max_iterations: Some(self.max_iterations),
            stall_iterations: self.stall_iterations,
            exact: match self.exact {
                Exact::Auto => ExactMode::Auto,
                Exact::Always => ExactMode::Always,
                Exact::Never => ExactMode::Never,
            },
            exact_max_nodes: self.exact_max_nodes,
            dp_max_nodes: self.dp_max_nodes,
            ..SolveOptions::default()
        }
    }
}

static INPUTS: &[InputSpec] = &[
    InputSpec {
        name: "costs",
        data: DataKind::Table("costs"),
        optional: true,
        doc: "movement times from movement_costs (or wire task_costs or config_costs instead)",
        shard: crate::registry::Sharding::PerItem,
    },
    InputSpec {
        name: "task_costs",
        data: DataKind::Table("task_costs"),
        optional: true,
        doc: "movement time of every unordered task pair of each part (or wire costs or config_costs instead)",
        shard: crate::registry::Sharding::PerItem,
    },
    InputSpec {
        name: "config_costs",
        data: DataKind::Table("config_costs"),
        optional: true,
        doc: "legs between every two task configurations from configuration_costs: sequenced configuration-consistently, colliding legs never taken",
        shard: crate::registry::Sharding::PerItem,
    },
    InputSpec {
        name: "parts",
        data: DataKind::Catalog,
        optional: true,
        doc: "part catalog (TOML files or catalog tables): task clusters, forced/forbidden connections, homes",
        shard: crate::registry::Sharding::PerItem,
    },
    InputSpec {
        name: "constraints",
        data: DataKind::Table("sequence_constraints"),
        optional: true,
        doc: "clusters, forced/forbidden connections and start/end tasks per part",
        shard: crate::registry::Sharding::PerItem,
    },
    InputSpec {
        name: "task_reach",
        data: DataKind::Table("task_reach"),
        optional: true,
        doc: "time spent in each task (task_duration_s), from movement_costs, when the catalog is not wired",
        shard: crate::registry::Sharding::PerItem,
    },
    InputSpec {
        name: "reference",
        data: DataKind::Table("reference_orders"),
        optional: true,
        doc: "a given task order per part (e.g. the intuitive one), evaluated over the same costs",
        shard: crate::registry::Sharding::PerItem,
    },
];

impl StageKind for Sequence {
    fn name(&self) -> &'static str {
        "sequence"
    }
    fn summary(&self) -> &'static str {
        "best task order per part with clusters, forced/forbidden connections and homes, proven optimal when small (thesis ch. 4)"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        INPUTS
    }
    fn outputs(&self) -> &'static [&'static str] {
        &["tours", "tour_summary"]
    }
    fn reads_part_ranges(&self) -> bool {
        true
    }
    fn params_schema(&self) -> serde_json::Value {
        schema_of::<Params>()
    }
    fn check_params(&self, raw: &toml::Table) -> StageResult<serde_json::Value> {
        let canonical = check_params_as::<Params>(raw)?;
        let params: Params = params_from(&canonical)?;
        // The crate's own parameter checks run first in every solve; a
        // one-node problem runs them at plan time, so `validate` reports them.
        let one = CostMatrix::from_flat(1, vec![0.0]).map_err(|e| StageError::internal(e.to_string()))?;
        let mut problem = Problem::new(one);
        problem.tool_change_cost = params.tool_change_s;
        solve(&problem, &params.solve_options(0)).map_err(|e| StageError::params(e.to_string()))?;
        Ok(canonical)
    }
    fn prepare(&self, ctx: &PrepareContext) -> StageResult<Box<dyn PreparedStage>> {
        let params: Params = params_from(ctx.params)?;
        let wired: Vec<&str> = ["costs", "task_costs", "config_costs"]
            .into_iter()
            .filter(|n| ctx.inputs.contains_key(*n))
            .collect();
        let costs: &TableInput = match wired[..] {
            [name] => ctx.inputs[name].table(name)?,
            _ => {
                return Err(StageError::params(
                    "wire exactly one of the inputs 'costs' (from movement_costs), 'task_costs' and 'config_costs' (from configuration_costs)",
                )
                .field("inputs"))
            }
        };
        let table = |name: &str| ctx.inputs.get(name).map(|d: &InputData| d.table(name)).transpose();
        let constraints = table("constraints")?;
        let reach = table("task_reach")?;
        let reference = table("reference")?;
        let mut parts: BTreeMap<String, Part> = BTreeMap::new();
        for (id, rows) in part_rows(costs)? {
            parts.entry(id).or_default().costs = Some(rows);
        }
        if let Some(c) = constraints {
            for (id, rows) in part_rows(c)? {
                parts.entry(id).or_default().constraints = Some(rows);
            }
        }
        if let Some(r) = reference {
            for (id, rows) in part_rows(r)? {
                parts.entry(id).or_default().reference = Some(rows);
            }
        }
        // Reach rows only add durations to parts that have costs; a part without costs has no tour.
        if let Some(r) = reach {
            for (id, rows) in part_rows(r)? {
                if let Some(part) = parts.get_mut(&id) {
                    part.task_reach = Some(rows);
                }
            }
        }
        let catalog = match ctx.inputs.get("parts") {
            Some(c) => Some(load_catalog(c, &parts.keys().map(String::as_str).collect())?),
            None => None,
        };
        if let Some(catalog) = &catalog {
            let origin = catalog_origin(ctx);
            for (id, part) in parts.iter_mut() {
                part.catalog = Some(catalog.get(id).cloned().unwrap_or_else(|| {
                    Err(StageError::input(format!("part '{id}' is not in the catalog {origin}")).file(&origin))
                }));
            }
        }
        let mut items = Vec::with_capacity(parts.len());
        for (id, part) in &parts {
            let mut fp = Fingerprint::new();
            if let Some(entry) = &part.catalog {
                fp = match entry {
                    Ok(e) => fp.bytes(b"catalog").bytes(e.hash.as_bytes()),
                    Err(e) => fp.bytes(b"catalog error").bytes(e.message.as_bytes()),
                };
            }
            for (tag, rows) in [
                (b"costs".as_slice(), &part.costs),
                (b"constraints".as_slice(), &part.constraints),
                (b"task_reach".as_slice(), &part.task_reach),
                (b"reference".as_slice(), &part.reference),
            ] {
                fp = fp.bytes(tag);
                if let Some((_, b)) = rows {
                    fp = fp.batch(b)?;
                }
            }
            items.push(Item {
                id: id.clone(),
                fingerprint: fp.finish(),
            });
        }
        Ok(Box::new(Prepared {
            items,
            parts: parts.into_values().collect(),
            options: params.solve_options(ctx.seed),
            tool_change_s: params.tool_change_s,
            costs_origin: costs.origin.clone(),
            constraints_origin: constraints.map(|c| c.origin.clone()).unwrap_or_default(),
            reach_origin: reach.map(|c| c.origin.clone()).unwrap_or_default(),
            reference_origin: reference.map(|c| c.origin.clone()).unwrap_or_default(),
        }))
    }
}

/// A part's rows of a table: their row numbers in the table's file (for
/// messages) and the rows.
type PartRows = (Vec<u32>, RecordBatch);

/// Each part's rows of a table, by part id.
fn part_rows(table: &TableInput) -> StageResult<Vec<(String, PartRows)>> {
    let offset = u32::try_from(table.first_row)
        .map_err(|_| StageError::input(format!("{}: over 2^32 rows", table.origin)).file(&table.origin))?;
    let mut out = Vec::new();
    for (id, rows) in group_rows(&table.batch, "part", "part")? {
        let b = take_rows(&table.batch, &rows)?;
        out.push((id, (rows.into_iter().map(|r| r + offset).collect(), b)));
    }
    Ok(out)
}

/// The prepared stage: one item per part.
pub(super) struct Prepared {
    pub(super) items: Vec<Item>,
    pub(super) parts: Vec<Part>,
    pub(super) options: SolveOptions,
    pub(super) tool_change_s: f64,
    pub(super) costs_origin: String,
    pub(super) constraints_origin: String,
    pub(super) reach_origin: String,
    pub(super) reference_origin: String,
}

impl PreparedStage for Prepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> StageResult<ItemOutput> {
        let id = self.items[index].id.as_str();
        let part = &self.parts[index];
        let Some((rows, b)) = &part.costs else {
            let origin = if part.constraints.is_some() {
                &self.constraints_origin
            } else {
                &self.reference_origin
            };
            return Err(StageError::input(format!(
                "{origin}: the part has constraints or a reference order but no cost rows"
            ))
            .file(origin)
            .field("part"));
        };
        if has_configurations(b)? {
            return self.run_gtsp(id, part, rows, b);
        }
        let pairs = self.read_costs(rows, b)?;
        let (constraints, mut notes) = self.read_constraints(part, &pairs.tasks)?;
        let times = self.task_times(part)?;
        let reference = self.reference(part)?;
        let input = PartInput {
            pairs: &pairs,
            constraints,
            tool_change_s: self.tool_change_s,
            costs_origin: &self.costs_origin,
            constraints_origin: &self.constraints_origin,
            reference: reference.as_ref(),
        };
        let mut found = Vec::new();
        let t = sequence_part(input, &self.options, &mut found).map_err(|e| self.part_error(e))?;
        notes.extend(found.into_iter().map(|n| self.note(n)));
        let s = &t.solution;
        let tour = Sequenced {
            tasks: t.tasks.iter().map(String::as_str).collect(),
            clusters: t.clusters.clone(),
            configurations: vec![None; t.tasks.len()],
            legs: &s.legs,
            closed: s.closed,
            length: s.length,
            lower_bound: s.lower_bound,
            optimal: s.optimal,
            method: method_name(s.method),
            stop_rule: s.stop_rule,
            task_times: &times,
            dropped: t.dropped,
            reference_s: t.reference_s,
            independent: None,
        };
        tour.output(id, notes)
    }
}

impl Prepared {
    /// Configuration-consistent sequencing (GTSP, `spindle_sequence::part_gtsp`). The GTSP
    /// solver takes no clusters, connections or ends, so a part with any is rejected rather
    /// than solved without them.
    fn run_gtsp(&self, id: &str, part: &Part, rows: &[u32], b: &RecordBatch) -> StageResult<ItemOutput> {
        let constrained = part.constraints.is_some()
            || part.catalog.as_ref().is_some_and(|c| {
                c.as_ref().is_ok_and(|e| {
                    !e.part.connections.is_empty()
                        || !e.part.homes.is_empty()
                        || e.part.tasks.iter().any(|t| t.cluster.is_some())
                })
            });
        if constrained {
            return Err(StageError::input(format!(
                "{}: the costs name configurations, and configuration-consistent sequencing takes no clusters, connections or ends; drop the configurations or the constraints",
                self.costs_origin
            ))
            .file(&self.costs_origin)
            .field("config_a"));
        }
        let legs = self.read_config_legs(rows, b)?;
        let task_times = self.task_times(part)?;
        let reference = self.reference(part)?;
        let mut notes = Vec::new();
        let t = sequence_configurations(&legs, &self.costs_origin, reference.as_ref(), &self.options, &mut notes)
            .map_err(|e| self.part_error(e))?;
        let notes = notes.into_iter().map(|n| self.note(n)).collect();
        let tour = Sequenced {
            tasks: t.tasks.iter().map(String::as_str).collect(),
            clusters: vec![None; t.tasks.len()],
            configurations: t.configurations.iter().map(|&c| Some(c)).collect(),
            legs: &t.legs,
            closed: true,
            length: t.length,
            lower_bound: t.lower_bound,
            optimal: t.optimal,
            method: "gtsp_heuristic",
            stop_rule: t.stop_rule,
            task_times: &task_times,
            dropped: t.dropped,
            reference_s: t.reference_s,
            independent: Some((t.thesis_s, t.thesis_executed_s)),
        };
        tour.output(id, notes)
    }
    /// The crate's reason a part has no tour, typed: bad reference or
    /// constraint rows are input errors in their table; the rest are the
    /// costs' verdict (no tour exists over them).
    fn part_error(&self, e: PartError) -> StageError {
        let message = e.to_string();
        match e {
            PartError::Reference { row, field, .. } => {
                let mut error = StageError::input(message).file(&self.reference_origin);
                if let Some(row) = row {
                    error = error.row(row);
                }
                if let Some(field) = field {
                    error = error.field(field);
                }
                error
            }
            PartError::ToolWithoutCluster { origin, .. } => StageError::input(message).file(origin).field("a"),
            PartError::Costs { origin, .. } => StageError::input(message).file(origin),
            _ => StageError::new(ErrorKind::Compute, message).file(&self.costs_origin),
        }
    }

    /// A row-level note of the crate (a dropped task, a reference without
    /// time): a computed verdict about the costs, or about the reference
    /// order when the note starts with its table.
    fn note(&self, note: String) -> StageError {
        let file = if !self.reference_origin.is_empty() && note.starts_with(&self.reference_origin) {
            &self.reference_origin
        } else {
            &self.costs_origin
        };
        StageError::new(ErrorKind::Compute, note).file(file)
    }
}
