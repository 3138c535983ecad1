//! `sequence`: the best task order of every part (thesis ch. 4, eq. 25-33),
//! one item per part.
//!
//! Costs come from `movement_costs` (the `costs` table) or from a
//! `task_costs` table (exactly one of the two is wired). A part's tasks are
//! the tasks named in its cost rows, indexed in sorted id order; every
//! unordered pair needs exactly one row. A pair with `feasible = false`
//! becomes a forbidden connection (eq. 30). Constraints come from the part
//! catalog (task clusters, forced/forbidden connections, homes) and/or a
//! `sequence_constraints` table: clusters (eq. 31-33, nested when one
//! cluster contains another), forced (eq. 29) and forbidden connections, and
//! fixed start/end tasks (the safe homes of Test 5: an open path, or a closed
//! tour through the home when start = end). Catalog homes are used when the
//! costs have rows for them (first home = start, last = end); otherwise the
//! part is sequenced without them and a row-level error says so. A part whose
//! data or constraints admit no tour fails alone with the solver's reason;
//! the others complete.
//!
//! When a part's `task_costs` rows name configurations (`config_a`,
//! `config_b`: tool angle x IK branch), the part is sequenced
//! configuration-consistently (the generalized TSP of issue 5, beyond the
//! thesis): one configuration per task, legs costed between the chosen ones,
//! and the lower bound that of the task-level TSP over the cheapest
//! configuration pairs (a relaxation).
//!
//! Results are deterministic: the solver is seeded from the stage seed and
//! its heuristic capped by `max_iterations`; only a branch-and-bound that
//! hits `time_limit_s` without a proof depends on machine speed.

use crate::data::{
    collect_files, f64_col, group_rows, i64_col, str_col, take_rows, Fingerprint, InputData, TableInput,
};
use crate::kinds::batch;
use crate::registry::{
    check_params_as, params_from, schema_of, DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage,
    StageKind,
};
use arrow::array::{Array, ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use spindle_motion::catalog::{parse_part, ConnectionKind, Part as CatalogPart};
use spindle_sequence::{
    solve, solve_gtsp, Cluster, CostMatrix, Ends, ExactMode, GtspProblem, Method, Problem, SolveOptions,
};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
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
    /// Exact search policy: auto (exact up to exact_max_nodes), always, never.
    pub exact: Exact,
    /// Largest part (tasks, plus one for an open path) searched exactly under `auto`.
    pub exact_max_nodes: usize,
    /// Largest part solved by dynamic programming (at most 16).
    pub dp_max_nodes: usize,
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
            exact,
            exact_max_nodes: d.exact_max_nodes,
            dp_max_nodes: d.dp_max_nodes,
        }
    }
}

impl Params {
    fn solve_options(&self, seed: u64) -> SolveOptions {
        SolveOptions {
            time_limit_s: self.time_limit_s,
            seed,
            max_iterations: Some(self.max_iterations),
            exact: match self.exact {
                Exact::Auto => ExactMode::Auto,
                Exact::Always => ExactMode::Always,
                Exact::Never => ExactMode::Never,
            },
            exact_max_nodes: self.exact_max_nodes,
            dp_max_nodes: self.dp_max_nodes,
        }
    }
}

static INPUTS: &[InputSpec] = &[
    InputSpec {
        name: "costs",
        data: DataKind::Table("costs"),
        optional: true,
        doc: "movement times from movement_costs (or wire task_costs instead)",
    },
    InputSpec {
        name: "task_costs",
        data: DataKind::Table("task_costs"),
        optional: true,
        doc: "movement time of every unordered task pair of each part (or wire costs instead)",
    },
    InputSpec {
        name: "parts",
        data: DataKind::Catalog,
        optional: true,
        doc: "part catalog (per-part TOML): task clusters, forced/forbidden connections, homes",
    },
    InputSpec {
        name: "constraints",
        data: DataKind::Table("sequence_constraints"),
        optional: true,
        doc: "clusters, forced/forbidden connections and start/end tasks per part",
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
    fn check_params(&self, raw: &toml::Table) -> Result<serde_json::Value, String> {
        let canonical = check_params_as::<Params>(raw)?;
        let params: Params = params_from(&canonical)?;
        // The crate's own parameter checks run first in every solve; a
        // one-node problem runs them at plan time, so `validate` reports them.
        let one = CostMatrix::from_flat(1, vec![0.0]).map_err(|e| e.to_string())?;
        solve(&Problem::new(one), &params.solve_options(0)).map_err(|e| e.to_string())?;
        Ok(canonical)
    }
    fn prepare(&self, ctx: &PrepareContext) -> Result<Box<dyn PreparedStage>, String> {
        let params: Params = params_from(ctx.params)?;
        let costs: &TableInput = match (ctx.inputs.get("costs"), ctx.inputs.get("task_costs")) {
            (Some(c), None) => c.table("costs")?,
            (None, Some(c)) => c.table("task_costs")?,
            _ => return Err("wire exactly one of the inputs 'costs' (from movement_costs) and 'task_costs'".into()),
        };
        let constraints = ctx
            .inputs
            .get("constraints")
            .map(|d: &InputData| d.table("constraints"))
            .transpose()?;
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
            costs_origin: costs.origin.clone(),
            constraints_origin: constraints.map(|c| c.origin.clone()).unwrap_or_default(),
        }))
    }
}

/// One part's inputs: cost and constraint rows (their row numbers in the
/// input table, and the rows) and its catalog entry when a catalog is wired.
#[derive(Default)]
struct Part {
    costs: Option<(Vec<u32>, RecordBatch)>,
    constraints: Option<(Vec<u32>, RecordBatch)>,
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

/// Reads every per-part TOML file of a catalog, keyed by part id; a file that
/// does not parse is keyed by its file stem and fails only that part.
fn load_catalog(data: &InputData) -> Result<BTreeMap<String, Result<CatalogEntry, String>>, String> {
    let InputData::Path { path, format } = data else {
        return Err("input 'parts' is not a catalog".into());
    };
    if format != "toml" {
        return Err(format!(
            "{}: catalog format '{format}' is not supported by sequence; use a folder of per-part TOML files",
            path.display()
        ));
    }
    let mut files = Vec::new();
    if path.is_file() {
        files.push(path.clone());
    } else {
        collect_files(path, &mut files).map_err(|e| format!("{}: {e}", path.display()))?;
        files.retain(|f| f.extension().is_some_and(|e| e == "toml"));
        files.sort();
    }
    let mut entries = BTreeMap::new();
    for file in files {
        let origin = file.display().to_string();
        let stem = || {
            file.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        match read_part(&file) {
            Ok((part, hash)) => {
                let id = part.id.0.clone();
                if let Some(Ok(other)) = entries.get(&id) {
                    let other: &CatalogEntry = other;
                    return Err(format!("{origin}: part id '{id}' is also used by {}", other.origin));
                }
                entries.insert(id, Ok(CatalogEntry { origin, part, hash }));
            }
            Err(e) => {
                entries.insert(stem(), Err(e));
            }
        }
    }
    Ok(entries)
}

fn read_part(file: &Path) -> Result<(CatalogPart, blake3::Hash), String> {
    let origin = file.display().to_string();
    let text = std::fs::read_to_string(file).map_err(|e| format!("{origin}: {e}"))?;
    let part = parse_part(&text).map_err(|e| format!("{origin}: {e}"))?;
    Ok((part, blake3::hash(text.as_bytes())))
}

struct Prepared {
    items: Vec<Item>,
    parts: Vec<Part>,
    options: SolveOptions,
    costs_origin: String,
    constraints_origin: String,
}

/// A part's sequencing problem with the names behind its node ids.
struct Built {
    tasks: Vec<String>,
    problem: Problem,
    cluster_names: Vec<String>,
    /// Pairs forbidden because the costs found no feasible motion.
    infeasible: BTreeSet<(usize, usize)>,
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
}

impl Prepared {
    fn row_at(&self, origin: &str, rows: &[u32], i: usize) -> String {
        format!("{origin}: data row {}", rows[i] + 1)
    }

    /// The part's problem, plus row-level notes (catalog homes without costs).
    fn build(&self, part: &Part) -> Result<(Built, Vec<String>), String> {
        let Some((rows, b)) = &part.costs else {
            return Err(format!(
                "{}: the part has constraints but no cost rows",
                self.constraints_origin
            ));
        };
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
        let mut forbidden = Vec::new();
        let reason = b
            .column_by_name("reason")
            .and_then(|c| c.as_any().downcast_ref::<StringArray>());
        // Why each infeasible pair is infeasible, for the messages below.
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
                forbidden.push(key);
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
        // Forbidden pairs never enter a tour; any finite cost keeps the matrix valid,
        // and one above every feasible tour keeps the solver's bounds uninfluenced.
        let above_all = cost.iter().flatten().sum::<f64>() + 1.0;
        let matrix = CostMatrix::from_fn(n, |a, c| cost[a * n + c].unwrap_or(above_all))
            .map_err(|e| format!("{}: {e}", self.costs_origin))?;
        let mut problem = Problem::new(matrix);
        problem.forbidden = forbidden;
        let mut clusters: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        let (mut start, mut end) = (None, None);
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
                let a = task(ca.value(i))?;
                let second = || {
                    cbb.is_valid(i)
                        .then(|| cbb.value(i))
                        .ok_or_else(|| format!("{}: column 'b' is empty, required by kind '{}'", at(), kind.value(i)))
                };
                match kind.value(i) {
                    "cluster" => clusters.entry(second()?.to_string()).or_default().push(a),
                    "forced" => problem.forced.push((a, task(second()?)?)),
                    "forbidden" => problem.forbidden.push((a, task(second()?)?)),
                    "start" | "end" => {
                        let slot = if kind.value(i) == "start" { &mut start } else { &mut end };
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
                            "{}: column 'kind' is '{other}', expected cluster, forced, forbidden, start or end",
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
                if let Some(c) = &t.cluster {
                    clusters
                        .entry(c.clone())
                        .or_default()
                        .push(task(&t.id.0, "the task list")?);
                }
            }
            for c in &entry.part.connections {
                let what = format!("connection {}-{}", c.a.0, c.b.0);
                let pair = (task(&c.a.0, &what)?, task(&c.b.0, &what)?);
                match c.kind {
                    ConnectionKind::Forced => problem.forced.push(pair),
                    ConnectionKind::Forbidden => problem.forbidden.push(pair),
                }
            }
            let homes: Vec<&str> = entry.part.homes.iter().map(|h| h.id.as_str()).collect();
            if let (Some(first), Some(last)) = (homes.first(), homes.last()) {
                match (index.get(first), index.get(last)) {
                    (Some(&a), Some(&z)) => {
                        if start.is_some() || end.is_some() {
                            return Err(format!(
                                "{origin}: the catalog's homes and the constraints table both fix the ends"
                            ));
                        }
                        (start, end) = (Some(a), Some(z));
                    }
                    _ => notes.push(format!(
                        "{origin}: homes {} have no cost rows; the part is sequenced without them",
                        homes.join(", ")
                    )),
                }
            }
        }
        for &(a, c) in &problem.forced {
            if let Some(w) = why.get(&(a.min(c), a.max(c))) {
                return Err(format!(
                    "forced connection {}-{} has no feasible motion: {w}",
                    tasks[a], tasks[c]
                ));
            }
        }
        for (v, t) in tasks.iter().enumerate() {
            let blocked: Vec<&String> = (0..n)
                .filter(|&u| u != v)
                .filter_map(|u| why.get(&(u.min(v), u.max(v))))
                .collect();
            if n > 1 && blocked.len() == n - 1 {
                return Err(format!(
                    "task {t} has no feasible motion to any other task: {}",
                    blocked[0]
                ));
            }
        }
        if start.is_some() || end.is_some() {
            problem.ends = Ends::Path { start, end };
        }
        let cluster_names: Vec<String> = clusters.keys().cloned().collect();
        problem.clusters = clusters
            .into_values()
            .map(|mut nodes| {
                nodes.sort_unstable();
                nodes.dedup();
                Cluster { nodes, tool: None }
            })
            .collect();
        Ok((
            Built {
                tasks,
                problem,
                cluster_names,
                infeasible: why.into_keys().collect(),
            },
            notes,
        ))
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
        Method::Heuristic => "heuristic",
    }
}

impl PreparedStage for Prepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> Result<ItemOutput, String> {
        let id = self.items[index].id.as_str();
        let part = &self.parts[index];
        if let Some((rows, b)) = &part.costs {
            if has_configurations(b)? {
                return self.run_gtsp(id, part, rows, b);
            }
        }
        let (built, notes) = self.build(part)?;
        let s = solve(&built.problem, &self.options)
            .map_err(|e| format!("{e}{}{}", built.bottlenecks(), built.legend()))?;
        let clusters = built.task_clusters();
        let tour = Sequenced {
            tasks: s.tour.iter().map(|&v| built.tasks[v].as_str()).collect(),
            clusters: s.tour.iter().map(|&v| clusters[v].clone()).collect(),
            configurations: vec![None; s.tour.len()],
            legs: &s.legs,
            closed: s.closed,
            length: s.length,
            lower_bound: s.lower_bound,
            gap: s.gap,
            optimal: s.optimal,
            method: method_name(s.method),
        };
        tour.output(id, notes)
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

impl Prepared {
    /// Configuration-consistent sequencing (GTSP): each task is the set of its
    /// configurations, the tour picks one per task and pays the leg costs
    /// between the chosen ones. The GTSP solver takes no clusters, connections
    /// or ends, so a part with any is rejected rather than solved without them.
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
        let (ta, tb) = (str_col(b, "task_a")?, str_col(b, "task_b")?);
        let (ca, cb) = (i64_col(b, "config_a")?, i64_col(b, "config_b")?);
        let time = f64_col(b, "time_s")?;
        let feasible = bool_col(b)?;
        let mut nodes: BTreeSet<(&str, i64)> = BTreeSet::new();
        for i in 0..b.num_rows() {
            let at = || self.row_at(&self.costs_origin, rows, i);
            if ca.is_null(i) || cb.is_null(i) {
                return Err(format!(
                    "{}: config_a and config_b must both be given when any row of the part names configurations",
                    at()
                ));
            }
            nodes.insert((ta.value(i), ca.value(i)));
            nodes.insert((tb.value(i), cb.value(i)));
        }
        let nodes: Vec<(&str, i64)> = nodes.into_iter().collect();
        let index: BTreeMap<(&str, i64), usize> = nodes.iter().enumerate().map(|(k, &n)| (n, k)).collect();
        let tasks: Vec<&str> = nodes.iter().map(|n| n.0).collect::<BTreeSet<_>>().into_iter().collect();
        let sets: Vec<Vec<usize>> = tasks
            .iter()
            .map(|t| {
                nodes
                    .iter()
                    .enumerate()
                    .filter(|(_, n)| n.0 == *t)
                    .map(|(k, _)| k)
                    .collect()
            })
            .collect();
        let n = nodes.len();
        let mut cost: Vec<Option<f64>> = vec![None; n * n];
        for i in 0..b.num_rows() {
            let at = || self.row_at(&self.costs_origin, rows, i);
            if ta.value(i) == tb.value(i) {
                return Err(format!("{}: task_a and task_b are both '{}'", at(), ta.value(i)));
            }
            if feasible.is_valid(i) && !feasible.value(i) {
                return Err(format!(
                    "{}: an infeasible configuration pair; configuration-consistent sequencing cannot forbid it exactly, so leave the pair out of the costs and give its tasks other configurations",
                    at()
                ));
            }
            let (u, v) = (index[&(ta.value(i), ca.value(i))], index[&(tb.value(i), cb.value(i))]);
            let t = time
                .is_valid(i)
                .then(|| time.value(i))
                .filter(|t| t.is_finite() && *t >= 0.0);
            let Some(t) = t else {
                return Err(format!("{}: column 'time_s' is not a finite non-negative time", at()));
            };
            if cost[u * n + v].is_some() {
                return Err(format!("{}: configuration pair given twice", at()));
            }
            cost[u * n + v] = Some(t);
            cost[v * n + u] = Some(t);
        }
        for u in 0..n {
            for v in (u + 1)..n {
                if nodes[u].0 != nodes[v].0 && cost[u * n + v].is_none() {
                    return Err(format!(
                        "{}: no row for {} (configuration {}) - {} (configuration {})",
                        self.costs_origin, nodes[u].0, nodes[u].1, nodes[v].0, nodes[v].1
                    ));
                }
            }
        }
        // Legs inside one task's set are never taken; any finite value keeps the matrix valid.
        let matrix = CostMatrix::from_fn(n, |u, v| cost[u * n + v].unwrap_or(0.0))
            .map_err(|e| format!("{}: {e}", self.costs_origin))?;
        let problem = GtspProblem::new(matrix, sets).map_err(|e| format!("{}: {e}", self.costs_origin))?;
        let s = solve_gtsp(&problem, &self.options).map_err(|e| e.to_string())?;
        // The TSP over the cheapest connection between every two tasks is a relaxation: its bound holds here.
        let relaxed = solve(&Problem::new(problem.independent_choice_costs()), &self.options)
            .map_err(|e| format!("task-level bound: {e}"))?;
        let lower_bound = relaxed.lower_bound.min(s.length);
        let gap = if s.length > 0.0 {
            (s.length - lower_bound) / s.length
        } else {
            0.0
        };
        let tour = Sequenced {
            tasks: s.order.iter().map(|&t| tasks[t]).collect(),
            clusters: vec![None; s.order.len()],
            configurations: s.configurations.iter().map(|&v| Some(nodes[v].1)).collect(),
            legs: &s.legs,
            closed: true,
            length: s.length,
            lower_bound,
            gap,
            optimal: gap <= 0.0,
            method: "gtsp_heuristic",
        };
        tour.output(id, Vec::new())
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
    length: f64,
    lower_bound: f64,
    gap: f64,
    optimal: bool,
    method: &'static str,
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
        let cumulative: Vec<f64> = (0..n).map(|p| legs[..p].iter().sum()).collect();
        let tours: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from(vec![id; n])),
            Arc::new(Int64Array::from((0..n as i64).collect::<Vec<_>>())),
            Arc::new(StringArray::from(self.tasks)),
            Arc::new(StringArray::from(self.clusters)),
            Arc::new(Int64Array::from(self.configurations)),
            Arc::new(Float64Array::from(arriving)),
            Arc::new(Float64Array::from(cumulative)),
        ];
        let summary: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from(vec![id])),
            Arc::new(Float64Array::from(vec![self.length])),
            Arc::new(Float64Array::from(vec![self.lower_bound])),
            Arc::new(Float64Array::from(vec![self.gap])),
            Arc::new(BooleanArray::from(vec![self.optimal])),
            Arc::new(StringArray::from(vec![self.method])),
            Arc::new(Int64Array::from(vec![n as i64])),
        ];
        Ok(ItemOutput {
            tables: vec![batch("tours", tours)?, batch("tour_summary", summary)?],
            errors: notes,
            files: Vec::new(),
        })
    }
}
