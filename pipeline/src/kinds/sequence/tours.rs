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
//! Results are deterministic: the solver is seeded from the stage seed and
//! its heuristic capped by `max_iterations`; only a branch-and-bound that
//! hits `time_limit_s` without a proof depends on machine speed.

use crate::data::{
    collect_files, f64_col, group_rows, str_col, take_rows, Fingerprint, InputData, TableInput,
};
use crate::kinds::batch;
use crate::registry::{
    check_params_as, params_from, schema_of, DataKind, InputSpec, Item, ItemOutput, PrepareContext,
    PreparedStage, StageKind,
};
use arrow::array::{
    Array, ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use spindle_motion::catalog::{parse_part, ConnectionKind, Part as CatalogPart};
use spindle_sequence::{
    solve, Cluster, CostMatrix, Ends, ExactMode, Method, Problem, SolveOptions,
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
        check_params_as::<Params>(raw)
    }
    fn prepare(&self, ctx: &PrepareContext) -> Result<Box<dyn PreparedStage>, String> {
        let params: Params = params_from(ctx.params)?;
        let costs: &TableInput =
            match (ctx.inputs.get("costs"), ctx.inputs.get("task_costs")) {
                (Some(c), None) => c.table("costs")?,
                (None, Some(c)) => c.table("task_costs")?,
                _ => return Err(
                    "wire exactly one of the inputs 'costs' (from movement_costs) and 'task_costs'"
                        .into(),
                ),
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
                part.catalog = Some(catalog.get(id).cloned().unwrap_or_else(|| {
                    Err(format!(
                        "part '{id}' is not in the catalog {}",
                        catalog_origin(ctx)
                    ))
                }));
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
fn load_catalog(
    data: &InputData,
) -> Result<BTreeMap<String, Result<CatalogEntry, String>>, String> {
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
                    return Err(format!(
                        "{origin}: part id '{id}' is also used by {}",
                        other.origin
                    ));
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
}

impl Built {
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
        best.into_iter()
            .map(|b| b.map(|(_, n)| n.to_string()))
            .collect()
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
        let feasible = b
            .column_by_name("feasible")
            .and_then(|c| c.as_any().downcast_ref::<BooleanArray>())
            .ok_or("column 'feasible' missing or not a bool column")?;
        let tasks: Vec<String> = (0..b.num_rows())
            .flat_map(|i| [ta.value(i), tb.value(i)])
            .collect::<BTreeSet<_>>()
            .into_iter()
            .map(str::to_string)
            .collect();
        let index: BTreeMap<&str, usize> = tasks
            .iter()
            .enumerate()
            .map(|(i, t)| (t.as_str(), i))
            .collect();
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
                return Err(format!(
                    "{}: task_a and task_b are both '{}'",
                    at(),
                    ta.value(i)
                ));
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
                let stated = reason
                    .filter(|r| r.is_valid(i))
                    .map(|r| r.value(i).to_string());
                why.insert(
                    key,
                    stated.unwrap_or_else(|| format!("{}: feasible = false", at())),
                );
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
                    index.get(name).copied().ok_or_else(|| {
                        format!("{}: task '{name}' has no cost rows in this part", at())
                    })
                };
                let a = task(ca.value(i))?;
                let second = || {
                    cbb.is_valid(i).then(|| cbb.value(i)).ok_or_else(|| {
                        format!(
                            "{}: column 'b' is empty, required by kind '{}'",
                            at(),
                            kind.value(i)
                        )
                    })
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
                index.get(name).copied().ok_or_else(|| {
                    format!("{origin}: {what} names task '{name}', which has no cost rows")
                })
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
            },
            notes,
        ))
    }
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
        let (built, notes) = self.build(&self.parts[index])?;
        let s =
            solve(&built.problem, &self.options).map_err(|e| format!("{e}{}", built.legend()))?;
        let n = s.tour.len();
        let arriving: Vec<f64> = (0..n)
            .map(|p| match (p, s.closed) {
                (0, true) => s.legs[n - 1],
                (0, false) => 0.0,
                _ => s.legs[p - 1],
            })
            .collect();
        let cumulative: Vec<f64> = (0..n).map(|p| s.legs[..p].iter().sum()).collect();
        let clusters = built.task_clusters();
        let tours: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from(vec![id; n])),
            Arc::new(Int64Array::from((0..n as i64).collect::<Vec<_>>())),
            Arc::new(StringArray::from(
                s.tour
                    .iter()
                    .map(|&v| built.tasks[v].as_str())
                    .collect::<Vec<_>>(),
            )),
            Arc::new(StringArray::from(
                s.tour
                    .iter()
                    .map(|&v| clusters[v].clone())
                    .collect::<Vec<_>>(),
            )),
            Arc::new(Int64Array::from(vec![None::<i64>; n])),
            Arc::new(Float64Array::from(arriving)),
            Arc::new(Float64Array::from(cumulative)),
        ];
        let summary: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from(vec![id])),
            Arc::new(Float64Array::from(vec![s.length])),
            Arc::new(Float64Array::from(vec![s.lower_bound])),
            Arc::new(Float64Array::from(vec![s.gap])),
            Arc::new(BooleanArray::from(vec![s.optimal])),
            Arc::new(StringArray::from(vec![method_name(s.method)])),
            Arc::new(Int64Array::from(vec![n as i64])),
        ];
        Ok(ItemOutput {
            tables: vec![batch("tours", tours)?, batch("tour_summary", summary)?],
            errors: notes,
            files: Vec::new(),
        })
    }
}
