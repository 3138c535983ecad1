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
//! Each part stops by the solver's rules (a proof, `time_limit_s`,
//! `stall_iterations` kicks without a better tour, `max_iterations` kicks)
//! and its summary's `stop_rule` says which fired. Results are
//! deterministic: the solver is seeded from the stage seed, and the kick
//! counts of the stall and iteration rules do not depend on time; only a
//! search that hits `time_limit_s` depends on machine speed.

use crate::data::{f64_col, group_rows, i64_col, str_col, take_rows, Fingerprint, InputData, TableInput};
use crate::kinds::batch;
use crate::kinds::motion::catalog;
use crate::registry::{
    check_params_as, params_from, schema_of, DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage,
    StageKind,
};
use arrow::array::{Array, ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use spindle_motion::catalog::{ConnectionKind, Part as CatalogPart};
use spindle_sequence::presolve::{self, Renumbering, SetRelaxation};
use spindle_sequence::{
    solve, solve_gtsp, Cluster, CostMatrix, Ends, ExactMode, GtspProblem, Method, Problem, SolveOptions, StopRule,
};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

/// The `sequence` kind.
pub struct Sequence;

/// Stage default of `max_iterations`: the crate leaves kicks unbounded, which
/// would make a part's tour depend on machine speed and load.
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
    fn params_schema(&self) -> serde_json::Value {
        schema_of::<Params>()
    }
    fn check_params(&self, raw: &toml::Table) -> crate::error::StageResult<serde_json::Value> {
        let canonical = check_params_as::<Params>(raw)?;
        let params: Params = params_from(&canonical)?;
        // The crate's own parameter checks run first in every solve; a
        // one-node problem runs them at plan time, so `validate` reports them.
        let one = CostMatrix::from_flat(1, vec![0.0]).map_err(|e| e.to_string())?;
        let mut problem = Problem::new(one);
        problem.tool_change_cost = params.tool_change_s;
        solve(&problem, &params.solve_options(0)).map_err(|e| e.to_string())?;
        Ok(canonical)
    }
    fn prepare(&self, ctx: &PrepareContext) -> crate::error::StageResult<Box<dyn PreparedStage>> {
        let params: Params = params_from(ctx.params)?;
        let wired: Vec<&str> = ["costs", "task_costs", "config_costs"]
            .into_iter()
            .filter(|n| ctx.inputs.contains_key(*n))
            .collect();
        let costs: &TableInput = match wired[..] {
            [name] => ctx.inputs[name].table(name)?,
            _ => {
                return Err(
                    "wire exactly one of the inputs 'costs' (from movement_costs), 'task_costs' and 'config_costs' (from configuration_costs)"
                        .into(),
                )
            }
        };
        let table = |name: &str| ctx.inputs.get(name).map(|d: &InputData| d.table(name)).transpose();
        let constraints = table("constraints")?;
        let reach = table("task_reach")?;
        let reference = table("reference")?;
        let catalog = ctx.inputs.get("parts").map(load_catalog).transpose()?;
        let mut parts: BTreeMap<String, Part> = BTreeMap::new();
        for (id, rows) in group_rows(&costs.batch, "part", "part")? {
            let b = take_rows(&costs.batch, &rows)?;
            parts.entry(id).or_default().costs = Some((rows, b));
        }
        if let Some(c) = constraints {
            for (id, rows) in group_rows(&c.batch, "part", "part")? {
                let b = take_rows(&c.batch, &rows)?;
                parts.entry(id).or_default().constraints = Some((rows, b));
            }
        }
        if let Some(r) = reference {
            for (id, rows) in group_rows(&r.batch, "part", "part")? {
                let b = take_rows(&r.batch, &rows)?;
                parts.entry(id).or_default().reference = Some((rows, b));
            }
        }
        // Reach rows only add durations to parts that have costs; a part without costs has no tour.
        if let Some(r) = reach {
            for (id, rows) in group_rows(&r.batch, "part", "part")? {
                if let Some(part) = parts.get_mut(&id) {
                    part.task_reach = Some((rows.clone(), take_rows(&r.batch, &rows)?));
                }
            }
        }
        if let Some(catalog) = &catalog {
            for (id, part) in parts.iter_mut() {
                part.catalog = Some(
                    catalog
                        .get(id)
                        .cloned()
                        .unwrap_or_else(|| Err(format!("part '{id}' is not in the catalog {}", catalog_origin(ctx)))),
                );
            }
        }
        let mut items = Vec::with_capacity(parts.len());
        for (id, part) in &parts {
            let mut fp = Fingerprint::new();
            if let Some(entry) = &part.catalog {
                fp = match entry {
                    Ok(e) => fp.bytes(b"catalog").bytes(e.hash.as_bytes()),
                    Err(e) => fp.bytes(b"catalog error").bytes(e.as_bytes()),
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

/// One part's inputs: cost, constraint, reach and reference rows (their row
/// numbers in the input table, and the rows) and its catalog entry when a
/// catalog is wired.
#[derive(Default)]
struct Part {
    costs: Option<(Vec<u32>, RecordBatch)>,
    constraints: Option<(Vec<u32>, RecordBatch)>,
    task_reach: Option<(Vec<u32>, RecordBatch)>,
    reference: Option<(Vec<u32>, RecordBatch)>,
    catalog: Option<Result<CatalogEntry, String>>,
}

/// A parsed catalog part and where it came from.
#[derive(Clone)]
struct CatalogEntry {
    origin: String,
    part: CatalogPart,
    hash: blake3::Hash,
}

fn catalog_origin(ctx: &PrepareContext) -> String {
    match ctx.inputs.get("parts") {
        Some(InputData::Path { path, .. }) => path.display().to_string(),
        _ => "input 'parts'".into(),
    }
}

/// Reads a catalog (TOML files or Parquet tables) keyed by part id; a part
/// that cannot be read fails only that part.
fn load_catalog(data: &InputData) -> Result<BTreeMap<String, Result<CatalogEntry, String>>, String> {
    Ok(catalog::load(data, "parts")?
        .into_iter()
        .map(|e| {
            let entry = e.part.map_err(String::from).map(|p| CatalogEntry {
                origin: p.origin,
                part: p.part,
                hash: p.fingerprint,
            });
            (e.id, entry)
        })
        .collect())
}

struct Prepared {
    items: Vec<Item>,
    parts: Vec<Part>,
    options: SolveOptions,
    tool_change_s: f64,
    costs_origin: String,
    constraints_origin: String,
    reach_origin: String,
    reference_origin: String,
}

/// A part's sequencing problem with the names behind its node ids.
struct Built {
    /// The sequenced tasks (dropped ones left out), by node id.
    tasks: Vec<String>,
    problem: Problem,
    cluster_names: Vec<String>,
    /// Pairs forbidden because the costs found no feasible motion.
    infeasible: BTreeSet<(usize, usize)>,
    /// Why each infeasible pair is infeasible.
    why: BTreeMap<(usize, usize), String>,
    /// Tasks left out because none of their pairs is feasible.
    dropped: BTreeSet<String>,
}

impl Built {
    /// Tasks the costs leave with at most two feasible neighbours: where an
    /// infeasible tour usually comes from when the constraints alone are consistent.
    fn bottlenecks(&self) -> String {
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
    fn legend(&self) -> String {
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
    fn task_clusters(&self) -> Vec<Option<String>> {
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
    fn evaluate(&self, order: &[usize]) -> Result<f64, String> {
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

/// A part's pairwise costs as read from its rows, over every task they name.
struct PairCosts {
    tasks: Vec<String>,
    /// Row-major `n x n`; `None` on the diagonal and for infeasible pairs.
    cost: Vec<Option<f64>>,
    /// Why each infeasible pair is infeasible, keyed `(min, max)`.
    why: BTreeMap<(usize, usize), String>,
}

impl PairCosts {
    /// Whether the pair u-v has a feasible motion.
    fn feasible(&self, u: usize, v: usize) -> bool {
        !self.why.contains_key(&(u.min(v), u.max(v)))
    }

    /// What the cost rows of task `v` give as reasons: the parts naming the
    /// task itself when there are any (`task X unreachable: ...`), else all, at most three.
    fn reasons(&self, v: usize) -> String {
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
#[derive(Default)]
struct Constraints {
    clusters: BTreeMap<String, Vec<usize>>,
    /// Tool of a cluster, by cluster name.
    tools: BTreeMap<String, String>,
    forced: Vec<(usize, usize)>,
    forbidden: Vec<(usize, usize)>,
    start: Option<usize>,
    end: Option<usize>,
}

impl Prepared {
    fn row_at(&self, origin: &str, rows: &[u32], i: usize) -> String {
        format!("{origin}: data row {}", rows[i] + 1)
    }

    /// Reads a part's cost rows: every unordered pair once, a finite time for each feasible one.
    fn read_costs(&self, rows: &[u32], b: &RecordBatch) -> Result<PairCosts, String> {
        let (ta, tb) = (str_col(b, "task_a")?, str_col(b, "task_b")?);
        let time = f64_col(b, "time_s")?;
        let feasible = bool_col(b)?;
        let tasks: Vec<String> = (0..b.num_rows())
            .flat_map(|i| [ta.value(i), tb.value(i)])
            .collect::<BTreeSet<_>>()
            .into_iter()
            .map(str::to_string)
            .collect();
        let index: BTreeMap<&str, usize> = tasks.iter().enumerate().map(|(i, t)| (t.as_str(), i)).collect();
        let n = tasks.len();
        let mut cost: Vec<Option<f64>> = vec![None; n * n];
        let mut seen: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        let reason = b
            .column_by_name("reason")
            .and_then(|c| c.as_any().downcast_ref::<StringArray>());
        let mut why: BTreeMap<(usize, usize), String> = BTreeMap::new();
        for i in 0..b.num_rows() {
            let at = || self.row_at(&self.costs_origin, rows, i);
            let (a, c) = (index[ta.value(i)], index[tb.value(i)]);
            if a == c {
                return Err(format!("{}: task_a and task_b are both '{}'", at(), ta.value(i)));
            }
            let key = (a.min(c), a.max(c));
            if let Some(&first) = seen.get(&key) {
                return Err(format!(
                    "{}: pair {}-{} is given twice (also {})",
                    at(),
                    ta.value(i),
                    tb.value(i),
                    self.row_at(&self.costs_origin, rows, first)
                ));
            }
            seen.insert(key, i);
            if feasible.is_valid(i) && !feasible.value(i) {
                let stated = reason.filter(|r| r.is_valid(i)).map(|r| r.value(i).to_string());
                why.insert(key, stated.unwrap_or_else(|| format!("{}: feasible = false", at())));
                continue;
            }
            let t = time.is_valid(i).then(|| time.value(i));
            match t {
                Some(t) if t.is_finite() && t >= 0.0 => {
                    cost[a * n + c] = Some(t);
                    cost[c * n + a] = Some(t);
                }
                _ => {
                    let shown = t.map_or("empty".to_string(), |t| t.to_string());
                    return Err(format!(
                        "{}: column 'time_s' is {shown}, expected a finite non-negative time for a feasible pair",
                        at()
                    ));
                }
            }
        }
        for a in 0..n {
            for c in (a + 1)..n {
                if !seen.contains_key(&(a, c)) {
                    return Err(format!(
                        "{}: no row for the task pair {}-{}",
                        self.costs_origin, tasks[a], tasks[c]
                    ));
                }
            }
        }
        Ok(PairCosts { tasks, cost, why })
    }

    /// Reads the constraints table's and the catalog's constraints of a part,
    /// plus row-level notes (catalog homes without costs).
    fn read_constraints(&self, part: &Part, tasks: &[String]) -> Result<(Constraints, Vec<String>), String> {
        let index: BTreeMap<&str, usize> = tasks.iter().enumerate().map(|(i, t)| (t.as_str(), i)).collect();
        let mut c = Constraints::default();
        if let Some((rows, cb)) = &part.constraints {
            let (kind, ca, cbb) = (str_col(cb, "kind")?, str_col(cb, "a")?, str_col(cb, "b")?);
            for i in 0..cb.num_rows() {
                let at = || self.row_at(&self.constraints_origin, rows, i);
                let task = |name: &str| {
                    index
                        .get(name)
                        .copied()
                        .ok_or_else(|| format!("{}: task '{name}' has no cost rows in this part", at()))
                };
                let second = || {
                    cbb.is_valid(i)
                        .then(|| cbb.value(i))
                        .ok_or_else(|| format!("{}: column 'b' is empty, required by kind '{}'", at(), kind.value(i)))
                };
                if kind.value(i) == "tool" {
                    let (cluster, tool) = (ca.value(i), second()?);
                    if let Some(prev) = c.tools.insert(cluster.to_string(), tool.to_string()) {
                        if prev != tool {
                            return Err(format!(
                                "{}: cluster '{cluster}' has two tools, '{prev}' and '{tool}'",
                                at()
                            ));
                        }
                    }
                    continue;
                }
                let a = task(ca.value(i))?;
                match kind.value(i) {
                    "cluster" => c.clusters.entry(second()?.to_string()).or_default().push(a),
                    "forced" => c.forced.push((a, task(second()?)?)),
                    "forbidden" => c.forbidden.push((a, task(second()?)?)),
                    "start" | "end" => {
                        let slot = if kind.value(i) == "start" {
                            &mut c.start
                        } else {
                            &mut c.end
                        };
                        if let Some(prev) = slot.replace(a) {
                            return Err(format!(
                                "{}: a second {} task '{}' (already '{}')",
                                at(),
                                kind.value(i),
                                ca.value(i),
                                tasks[prev]
                            ));
                        }
                    }
                    other => {
                        return Err(format!(
                            "{}: column 'kind' is '{other}', expected cluster, forced, forbidden, start, end or tool",
                            at()
                        ))
                    }
                }
            }
        }
        let mut notes = Vec::new();
        if let Some(entry) = &part.catalog {
            let entry = entry.as_ref().map_err(Clone::clone)?;
            let origin = &entry.origin;
            let task = |name: &str, what: &str| {
                index
                    .get(name)
                    .copied()
                    .ok_or_else(|| format!("{origin}: {what} names task '{name}', which has no cost rows"))
            };
            for t in &entry.part.tasks {
                if let Some(cl) = &t.cluster {
                    c.clusters
                        .entry(cl.clone())
                        .or_default()
                        .push(task(&t.id.0, "the task list")?);
                }
            }
            for conn in &entry.part.connections {
                let what = format!("connection {}-{}", conn.a.0, conn.b.0);
                let pair = (task(&conn.a.0, &what)?, task(&conn.b.0, &what)?);
                match conn.kind {
                    ConnectionKind::Forced => c.forced.push(pair),
                    ConnectionKind::Forbidden => c.forbidden.push(pair),
                }
            }
            let homes: Vec<&str> = entry.part.homes.iter().map(|h| h.id.as_str()).collect();
            if let (Some(first), Some(last)) = (homes.first(), homes.last()) {
                match (index.get(first), index.get(last)) {
                    (Some(&a), Some(&z)) => {
                        if c.start.is_some() || c.end.is_some() {
                            return Err(format!(
                                "{origin}: the catalog's homes and the constraints table both fix the ends"
                            ));
                        }
                        (c.start, c.end) = (Some(a), Some(z));
                    }
                    _ => notes.push(format!(
                        "{origin}: homes {} have no cost rows; the part is sequenced without them",
                        homes.join(", ")
                    )),
                }
            }
        }
        Ok((c, notes))
    }

    /// The part's problem over the tasks that have a feasible pair, plus
    /// row-level notes (catalog homes without costs, dropped tasks and the
    /// constraints removed with them).
    fn build(&self, part: &Part) -> Result<(Built, Vec<String>), String> {
        let Some((rows, b)) = &part.costs else {
            return Err(format!(
                "{}: the part has constraints or a reference order but no cost rows",
                if part.constraints.is_some() {
                    &self.constraints_origin
                } else {
                    &self.reference_origin
                }
            ));
        };
        let pairs = self.read_costs(rows, b)?;
        let (c, mut notes) = self.read_constraints(part, &pairs.tasks)?;
        let all = &pairs.tasks;
        let n = all.len();
        let walled = presolve::walled_in(n, |u, v| pairs.feasible(u, v));
        if !walled.is_empty() && walled.len() == n {
            return Err(format!(
                "no two tasks of the part have a feasible motion between them: {}",
                pairs.reasons(0)
            ));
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
                        return Err(format!(
                            "forced connection {}-{} has no feasible motion: {w}",
                            all[a], all[z]
                        ));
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
        let matrix = CostMatrix::from_fn(m, |i, j| pairs.cost[kept[i] * n + kept[j]].unwrap_or(above_all))
            .map_err(|e| format!("{}: {e}", self.costs_origin))?;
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
            return Err(format!(
                "{}: a tool is given for cluster '{name}', which the part does not have",
                self.constraints_origin
            ));
        }
        let tool_ids: BTreeMap<&str, u32> = c
            .tools
            .values()
            .map(String::as_str)
            .collect::<BTreeSet<_>>()
            .into_iter()
            .zip(0..)
            .collect();
        problem.tool_change_cost = self.tool_change_s;
        let mut cluster_names = Vec::new();
        for (name, nodes) in c.clusters {
            let nodes = renumbering.nodes(&nodes);
            if nodes.is_empty() {
                continue;
            }
            let tool = c.tools.get(&name).map(|t| tool_ids[t.as_str()]);
            problem.clusters.push(Cluster { nodes, tool });
            cluster_names.push(name);
        }
        Ok((
            Built {
                tasks: kept.iter().map(|&v| all[v].clone()).collect(),
                problem,
                cluster_names,
                infeasible: why.keys().copied().collect(),
                why,
                dropped: walled.iter().map(|&v| all[v].clone()).collect(),
            },
            notes,
        ))
    }

    /// Time spent in each task by task id: the catalog's `path.duration_s`
    /// when the catalog is wired, else `task_reach`'s `task_duration_s`; both
    /// wired must agree. Tasks named by neither take no time.
    fn task_times(&self, part: &Part) -> Result<BTreeMap<String, f64>, String> {
        let mut times = BTreeMap::new();
        let mut catalog_origin = None;
        if let Some(entry) = &part.catalog {
            let entry = entry.as_ref().map_err(Clone::clone)?;
            for t in &entry.part.tasks {
                let d = t.path.as_ref().map_or(0.0, |p| p.duration_s);
                if !(d.is_finite() && d >= 0.0) {
                    return Err(format!(
                        "{}: task '{}': path.duration_s is {d}, expected a finite non-negative time",
                        entry.origin, t.id.0
                    ));
                }
                times.insert(t.id.0.clone(), d);
            }
            catalog_origin = Some(entry.origin.as_str());
        }
        if let Some((rows, b)) = &part.task_reach {
            let (task, duration) = (str_col(b, "task")?, f64_col(b, "task_duration_s")?);
            for i in 0..b.num_rows() {
                let at = || self.row_at(&self.reach_origin, rows, i);
                let d = duration.value(i);
                if !(d.is_finite() && d >= 0.0) {
                    return Err(format!(
                        "{}: column 'task_duration_s' is {d}, expected a finite non-negative time",
                        at()
                    ));
                }
                match (catalog_origin, times.get(task.value(i))) {
                    (Some(origin), Some(&c)) if (c - d).abs() > 1e-9 => {
                        return Err(format!(
                            "{}: task_duration_s of task '{}' is {d} s, the catalog {origin} gives {c} s",
                            at(),
                            task.value(i)
                        ))
                    }
                    (Some(_), _) => {}
                    (None, _) => {
                        times.insert(task.value(i).to_string(), d);
                    }
                }
            }
        }
        Ok(times)
    }

    /// The part's reference order as indices into `tasks`, `None` without
    /// reference rows; tasks in `dropped` are left out with a note.
    fn reference_order(
        &self,
        part: &Part,
        tasks: &[&str],
        dropped: &BTreeSet<String>,
        notes: &mut Vec<String>,
    ) -> Result<Option<Vec<usize>>, String> {
        let Some((rows, b)) = &part.reference else {
            return Ok(None);
        };
        let (position, task) = (i64_col(b, "position")?, str_col(b, "task")?);
        let at = |i: usize| self.row_at(&self.reference_origin, rows, i);
        let index: BTreeMap<&str, usize> = tasks.iter().enumerate().map(|(k, &t)| (t, k)).collect();
        let mut by_position: Vec<(i64, usize)> = (0..b.num_rows()).map(|i| (position.value(i), i)).collect();
        by_position.sort_unstable();
        let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
        let (mut order, mut skipped) = (Vec::new(), Vec::new());
        for (k, &(p, i)) in by_position.iter().enumerate() {
            if k > 0 && by_position[k - 1].0 == p {
                return Err(format!(
                    "{}: position {p} is given twice (also {})",
                    at(i),
                    at(by_position[k - 1].1)
                ));
            }
            let t = task.value(i);
            if let Some(&first) = seen.get(t) {
                return Err(format!("{}: task '{t}' is listed twice (also {})", at(i), at(first)));
            }
            seen.insert(t, i);
            match index.get(t) {
                Some(&v) => order.push(v),
                None if dropped.contains(t) => skipped.push(t),
                None => return Err(format!("{}: task '{t}' has no cost rows in this part", at(i))),
            }
        }
        let missing: Vec<&str> = tasks.iter().copied().filter(|t| !seen.contains_key(t)).collect();
        if !missing.is_empty() {
            return Err(format!(
                "{}: the part's reference order misses task {}",
                self.reference_origin,
                missing.join(", ")
            ));
        }
        if !skipped.is_empty() {
            notes.push(format!(
                "{}: the reference order is evaluated without the dropped task {}",
                self.reference_origin,
                skipped.join(", ")
            ));
        }
        Ok(Some(order))
    }
}

/// The `feasible` column of a cost table.
fn bool_col(b: &RecordBatch) -> Result<&BooleanArray, String> {
    b.column_by_name("feasible")
        .and_then(|c| c.as_any().downcast_ref::<BooleanArray>())
        .ok_or_else(|| "column 'feasible' missing or not a bool column".to_string())
}

fn method_name(m: Method) -> &'static str {
    match m {
        Method::Trivial => "trivial",
        Method::DynamicProgramming => "dynamic_programming",
        Method::BranchAndBound => "branch_and_bound",
        Method::BranchAndCut => "branch_and_cut",
        Method::Heuristic => "heuristic",
    }
}

impl PreparedStage for Prepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> crate::error::StageResult<ItemOutput> {
        let id = self.items[index].id.as_str();
        let part = &self.parts[index];
        if let Some((rows, b)) = &part.costs {
            if has_configurations(b)? {
                return Ok(self.run_gtsp(id, part, rows, b)?);
            }
        }
        let (built, mut notes) = self.build(part)?;
        let times = self.task_times(part)?;
        let names: Vec<&str> = built.tasks.iter().map(String::as_str).collect();
        let reference = self.reference_order(part, &names, &built.dropped, &mut notes)?;
        let s = solve(&built.problem, &self.options).map_err(|e| {
            let also = if notes.is_empty() {
                String::new()
            } else {
                format!("; {}", notes.join("; "))
            };
            format!("{e}{}{}{also}", built.bottlenecks(), built.legend())
        })?;
        let reference_s = reference.and_then(|order| match built.evaluate(&order) {
            Ok(t) => Some(t),
            Err(e) => {
                notes.push(format!(
                    "{}: the reference order has no time: {e}",
                    self.reference_origin
                ));
                None
            }
        });
        let clusters = built.task_clusters();
        let tour = Sequenced {
            tasks: s.tour.iter().map(|&v| names[v]).collect(),
            clusters: s.tour.iter().map(|&v| clusters[v].clone()).collect(),
            configurations: vec![None; s.tour.len()],
            legs: &s.legs,
            closed: s.closed,
            length: s.length,
            lower_bound: s.lower_bound,
            optimal: s.optimal,
            method: method_name(s.method),
            stop_rule: s.stop_rule,
            task_times: &times,
            dropped: built.dropped.len(),
            reference_s,
            independent: None,
        };
        Ok(tour.output(id, notes)?)
    }
}

/// Whether a part's cost rows name configurations (`config_a` / `config_b`).
fn has_configurations(b: &RecordBatch) -> Result<bool, String> {
    let mut any = false;
    for name in ["config_a", "config_b"] {
        if b.column_by_name(name).is_some() {
            any |= i64_col(b, name)?.null_count() < b.num_rows();
        }
    }
    Ok(any)
}

/// A part's configuration-level legs as read from its rows.
struct ConfigLegs<'a> {
    /// (task, configuration) of every node, sorted.
    nodes: Vec<(&'a str, i64)>,
    /// Row-major over nodes: (time_s, time_s + penalty_s) of a collision-free
    /// leg; `None` for a colliding leg, inside a task and on the diagonal.
    free: Vec<Option<(f64, f64)>>,
    /// Whether any leg carries a penalty (then the tour's objective is not its time).
    penalised: bool,
}

impl ConfigLegs<'_> {
    fn leg(&self, u: usize, v: usize) -> Option<(f64, f64)> {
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

/// The task-level relaxation of a configuration part: for every two tasks the
/// collision-free configuration pair that is cheapest by a key, as a TSP whose
/// task pairs without one are forbidden connections.
struct Relaxation {
    problem: Problem,
    /// Movement time of each task pair's chosen configuration pair, row-major.
    time: Vec<f64>,
}

impl Relaxation {
    fn new(legs: &ConfigLegs, sets: &[Vec<usize>], key: impl Fn((f64, f64)) -> f64) -> Result<Self, String> {
        let r = SetRelaxation::new(sets, |u, v| legs.leg(u, v), key).map_err(|e| e.to_string())?;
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

impl Prepared {
    /// Reads a configuration part's rows: every configuration pair of every
    /// two tasks once; `feasible = false` marks a colliding leg.
    fn read_config_legs<'b>(&self, rows: &[u32], b: &'b RecordBatch) -> Result<ConfigLegs<'b>, String> {
        let (ta, tb) = (str_col(b, "task_a")?, str_col(b, "task_b")?);
        let (ca, cb) = (i64_col(b, "config_a")?, i64_col(b, "config_b")?);
        let time = f64_col(b, "time_s")?;
        let feasible = bool_col(b)?;
        let penalty = match b.column_by_name("penalty_s") {
            Some(_) => Some(f64_col(b, "penalty_s")?),
            None => None,
        };
        let mut nodes: BTreeSet<(&str, i64)> = BTreeSet::new();
        for i in 0..b.num_rows() {
            let at = || self.row_at(&self.costs_origin, rows, i);
            if ca.is_null(i) || cb.is_null(i) {
                return Err(format!(
                    "{}: config_a and config_b must both be given when any row of the part names configurations",
                    at()
                ));
            }
            if ta.value(i) == tb.value(i) {
                return Err(format!("{}: task_a and task_b are both '{}'", at(), ta.value(i)));
            }
            nodes.insert((ta.value(i), ca.value(i)));
            nodes.insert((tb.value(i), cb.value(i)));
        }
        let nodes: Vec<(&str, i64)> = nodes.into_iter().collect();
        let index: BTreeMap<(&str, i64), usize> = nodes.iter().enumerate().map(|(k, &n)| (n, k)).collect();
        let n = nodes.len();
        let mut seen = vec![false; n * n];
        let mut free: Vec<Option<(f64, f64)>> = vec![None; n * n];
        let mut penalised = false;
        for i in 0..b.num_rows() {
            let at = || self.row_at(&self.costs_origin, rows, i);
            let (u, v) = (index[&(ta.value(i), ca.value(i))], index[&(tb.value(i), cb.value(i))]);
            if seen[u * n + v] {
                return Err(format!("{}: configuration pair given twice", at()));
            }
            seen[u * n + v] = true;
            seen[v * n + u] = true;
            if feasible.is_valid(i) && !feasible.value(i) {
                continue;
            }
            let t = time
                .is_valid(i)
                .then(|| time.value(i))
                .filter(|t| t.is_finite() && *t >= 0.0);
            let Some(t) = t else {
                return Err(format!(
                    "{}: column 'time_s' is not a finite non-negative time for a feasible leg",
                    at()
                ));
            };
            let p = match penalty.filter(|p| p.is_valid(i)).map(|p| p.value(i)) {
                Some(p) if !(p.is_finite() && p >= 0.0) => {
                    return Err(format!(
                        "{}: column 'penalty_s' is {p}, expected a finite non-negative time",
                        at()
                    ))
                }
                p => p.unwrap_or(0.0),
            };
            penalised |= p > 0.0;
            free[u * n + v] = Some((t, t + p));
            free[v * n + u] = Some((t, t + p));
        }
        for u in 0..n {
            for v in (u + 1)..n {
                if nodes[u].0 != nodes[v].0 && !seen[u * n + v] {
                    return Err(format!(
                        "{}: no row for {} (configuration {}) - {} (configuration {})",
                        self.costs_origin, nodes[u].0, nodes[u].1, nodes[v].0, nodes[v].1
                    ));
                }
            }
        }
        Ok(ConfigLegs { nodes, free, penalised })
    }

    /// Configuration-consistent sequencing (GTSP): each task is the set of its
    /// configurations, the tour picks one per task and pays the legs between
    /// the chosen ones. Colliding legs are never taken: a task without a
    /// single collision-free leg is dropped (noted), and a tour that cannot
    /// avoid them fails its part. The GTSP solver takes no clusters,
    /// connections or ends, so a part with any is rejected rather than solved
    /// without them.
    fn run_gtsp(&self, id: &str, part: &Part, rows: &[u32], b: &RecordBatch) -> Result<ItemOutput, String> {
        let constrained = part.constraints.is_some()
            || part.catalog.as_ref().is_some_and(|c| {
                c.as_ref().is_ok_and(|e| {
                    !e.part.connections.is_empty()
                        || !e.part.homes.is_empty()
                        || e.part.tasks.iter().any(|t| t.cluster.is_some())
                })
            });
        if constrained {
            return Err(format!(
                "{}: the costs name configurations, and configuration-consistent sequencing takes no clusters, connections or ends; drop the configurations or the constraints",
                self.costs_origin
            ));
        }
        let legs = self.read_config_legs(rows, b)?;
        let all: Vec<&str> = legs
            .nodes
            .iter()
            .map(|n| n.0)
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect();
        let of_task = |t: &str| -> Vec<usize> { (0..legs.nodes.len()).filter(|&u| legs.nodes[u].0 == t).collect() };
        let mut notes = Vec::new();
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
            return Err(format!(
                "{}: fewer than two tasks have a collision-free leg between them; {}",
                self.costs_origin,
                notes.join("; ")
            ));
        }
        // Node ids of the sequenced tasks' configurations, set by set.
        let sets: Vec<Vec<usize>> = tasks.iter().map(|t| of_task(t)).collect();
        let legend = || {
            let names: Vec<String> = tasks.iter().enumerate().map(|(k, t)| format!("{k} = {t}")).collect();
            format!(" (tasks: {})", names.join(", "))
        };
        // The thesis method: each leg at its own best collision-free configuration pair.
        let relaxed = Relaxation::new(&legs, &sets, |l| l.1)?;
        let thesis = solve(&relaxed.problem, &self.options).map_err(|e| {
            format!(
                "no tour over the collision-free legs even with each leg choosing its own configurations: {e}{}",
                legend()
            )
        })?;
        // The consistent search runs on the configurations some collision-free tour can use.
        let usable = presolve::tour_capable(&sets, |u, v| legs.leg(u, v).is_some());
        if let Some(k) = usable.iter().position(Vec::is_empty) {
            return Err(format!(
                "no collision-free configuration-consistent tour visits task {}: none of its {} configurations has collision-free legs to two other tasks that can be continued",
                tasks[k],
                sets[k].len()
            ));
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
            .map_err(|e| format!("{}: {e}", self.costs_origin))?;
        let problem = GtspProblem::new(matrix, local_sets).map_err(|e| format!("{}: {e}", self.costs_origin))?;
        // Its bound holds for the time of every consistent tour when the legs cost their time.
        let bound = if legs.penalised {
            let by_time = Relaxation::new(&legs, &sets, |l| l.0)?;
            solve(&by_time.problem, &self.options)
                .map_err(|e| format!("task-level bound: {e}"))?
                .lower_bound
        } else {
            thesis.lower_bound
        };
        let s = solve_gtsp(&problem, &self.options).map_err(|e| e.to_string())?;
        let chosen: Vec<usize> = s.configurations.iter().map(|&v| kept[v]).collect();
        let n = chosen.len();
        let mut times = Vec::with_capacity(n);
        for k in 0..n {
            let (u, v) = (chosen[k], chosen[(k + 1) % n]);
            match legs.leg(u, v) {
                Some(l) => times.push(l.0),
                None => {
                    return Err(format!(
                        "no collision-free configuration-consistent tour found: the best tour the search found moves {} -> {}, which collides{}",
                        legs.node(u),
                        legs.node(v),
                        if notes.is_empty() { String::new() } else { format!("; {}", notes.join("; ")) }
                    ))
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
        let thesis_executed = executed(&thesis.tour);
        let task_times = self.task_times(part)?;
        let reference = self.reference_order(part, &tasks, &dropped, &mut notes)?;
        let reference_s = reference.and_then(|order| {
            let t = executed(&order);
            if t.is_none() {
                notes.push(format!(
                    "{}: the reference order has no time: it has no collision-free execution with one configuration per task",
                    self.reference_origin
                ));
            }
            t
        });
        let length: f64 = times.iter().sum();
        let lower_bound = bound.min(length);
        let optimal = lower_bound >= length * (1.0 - 1e-12);
        let tour = Sequenced {
            tasks: s.order.iter().map(|&t| tasks[t]).collect(),
            clusters: vec![None; n],
            configurations: chosen.iter().map(|&u| Some(legs.nodes[u].1)).collect(),
            legs: &times,
            closed: true,
            length,
            lower_bound,
            optimal,
            method: "gtsp_heuristic",
            stop_rule: if optimal { StopRule::Proven } else { s.stop_rule },
            task_times: &task_times,
            dropped: dropped.len(),
            reference_s,
            independent: Some((relaxed.time_of(&thesis.tour), thesis_executed)),
        };
        tour.output(id, notes)
    }
}

/// A solved sequence, ready to become rows.
struct Sequenced<'a> {
    tasks: Vec<&'a str>,
    clusters: Vec<Option<String>>,
    configurations: Vec<Option<i64>>,
    /// Leg costs in order (n legs when closed, n - 1 when open).
    legs: &'a [f64],
    closed: bool,
    /// Motion time: the sum of the legs.
    length: f64,
    /// Proven lower bound on the motion time.
    lower_bound: f64,
    optimal: bool,
    method: &'static str,
    /// Which stop rule ended the part's solve.
    stop_rule: StopRule,
    /// Time spent in each task, by task id (absent: none).
    task_times: &'a BTreeMap<String, f64>,
    dropped: usize,
    /// Motion time of the reference order, when given and feasible.
    reference_s: Option<f64>,
    /// Configuration parts: motion time of the thesis-style tour, and of its
    /// order executed consistently (none when that must collide).
    independent: Option<(f64, Option<f64>)>,
}

impl Sequenced<'_> {
    fn output(self, id: &str, notes: Vec<String>) -> Result<ItemOutput, String> {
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
            errors: notes.into_iter().map(Into::into).collect(),
            files: Vec::new(),
        })
    }
}
