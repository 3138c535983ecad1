//! Decoding a part's rows for the `sequence` kind ([`super::tours`]): the
//! cost, constraint, reach and reference rows of one part and its catalog
//! entry, into the typed inputs of `spindle_sequence::part` and
//! `spindle_sequence::part_gtsp`. Every error names the table and data row,
//! in its message for people and in the typed error's file, row and field.

use super::tours::Prepared;
use crate::data::{f64_col, i64_col, str_col, InputData};
use crate::error::{StageError, StageResult};
use crate::io::catalog;
use crate::registry::PrepareContext;
use arrow::array::{Array, BooleanArray, RecordBatch, StringArray};
use spindle_motion::catalog::{ConnectionKind, Part as CatalogPart};
use spindle_sequence::part::{PairCosts, PartConstraints, Reference, ReferenceRow};
use spindle_sequence::part_gtsp::ConfigLegs;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Component, Path};

/// One part's inputs: cost, constraint, reach and reference rows (their row
/// numbers in the input table, and the rows) and its catalog entry when a
/// catalog is wired.
#[derive(Default)]
pub(super) struct Part {
    pub(super) costs: Option<(Vec<u32>, RecordBatch)>,
    pub(super) constraints: Option<(Vec<u32>, RecordBatch)>,
    pub(super) task_reach: Option<(Vec<u32>, RecordBatch)>,
    pub(super) reference: Option<(Vec<u32>, RecordBatch)>,
    pub(super) catalog: Option<StageResult<CatalogEntry>>,
}

/// A parsed catalog part and where it came from.
#[derive(Clone)]
pub(super) struct CatalogEntry {
    pub(super) origin: String,
    pub(super) part: CatalogPart,
    pub(super) hash: blake3::Hash,
}

pub(super) fn catalog_origin(ctx: &PrepareContext) -> String {
    match ctx.inputs.get("parts") {
        Some(InputData::Path { path, .. }) => path.display().to_string(),
        _ => "input 'parts'".into(),
    }
}

/// A catalog's entries by part id; a part that cannot be read fails only that part.
pub(super) type Catalog = BTreeMap<String, StageResult<CatalogEntry>>;

/// Reads the catalog entries of the parts `ids` (TOML files or Parquet
/// tables). The engine prepares a stage once per range of parts, so when
/// each of them has a file `<id>.toml` in the catalog folder declaring that
/// id, only those files are read: each part is parsed once per run, not the
/// whole catalog once per range (quadratic in parts). Any other layout (a
/// part without such a file, a file that does not parse or declares another
/// id, Parquet tables) is read whole. The two agree unless a second file
/// declares the same id (the whole read takes the last file in path order).
pub(super) fn load_catalog(data: &InputData, ids: &BTreeSet<&str>) -> StageResult<Catalog> {
    if let InputData::Path { path, format } = data {
        if format == "toml" && path.is_dir() && !ids.is_empty() {
            if let Some(named) = load_named(path, ids)? {
                return Ok(named);
            }
        }
    }
    Ok(catalog::load(data, "parts")?.into_iter().map(entry).collect())
}

/// The parts `ids` from their files `<dir>/<id>.toml`; `None` unless each
/// such file exists and declares its id.
fn load_named(dir: &Path, ids: &BTreeSet<&str>) -> StageResult<Option<Catalog>> {
    let mut found = Catalog::new();
    for &id in ids {
        // Only plain, visible file names: the whole-folder read skips hidden files.
        let components: Vec<Component> = Path::new(id).components().collect();
        let plain = !id.starts_with('.') && matches!(components[..], [Component::Normal(_)]);
        let file = dir.join(format!("{id}.toml"));
        if !plain || !file.is_file() {
            return Ok(None);
        }
        let data = InputData::Path {
            path: file,
            format: "toml".into(),
        };
        match catalog::load(&data, "parts")?.pop().map(entry) {
            Some((declared, Ok(e))) if declared == id => found.insert(declared, Ok(e)),
            _ => return Ok(None),
        };
    }
    Ok(Some(found))
}

/// A loaded entry as the sequence kind keeps it.
fn entry(e: catalog::CatalogEntry) -> (String, StageResult<CatalogEntry>) {
    let entry = e.part.map(|p| CatalogEntry {
        origin: p.origin,
        part: p.part,
        hash: p.fingerprint,
    });
    (e.id, entry)
}

/// Bad input in a catalog part: the part file, and the field when one is at fault.
fn bad_entry(origin: &str, field: &str, message: String) -> StageError {
    StageError::input(message).file(origin).field(field)
}

impl Prepared {
    pub(super) fn row_at(&self, origin: &str, rows: &[u32], i: usize) -> String {
        format!("{origin}: data row {}", rows[i] + 1)
    }

    /// Bad input at the part's row `i` of table `origin`, in column `field`:
    /// the message reads `origin: data row N: message`.
    pub(super) fn bad_row(&self, origin: &str, rows: &[u32], i: usize, field: &str, message: String) -> StageError {
        StageError::input(format!("{}: {message}", self.row_at(origin, rows, i)))
            .file(origin)
            .row(u64::from(rows[i]) + 1)
            .field(field)
    }

    /// Reads a part's cost rows: every unordered pair once, a finite time for each feasible one.
    pub(super) fn read_costs(&self, rows: &[u32], b: &RecordBatch) -> StageResult<PairCosts> {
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
            let bad = |field: &str, message: String| self.bad_row(&self.costs_origin, rows, i, field, message);
            let (a, c) = (index[ta.value(i)], index[tb.value(i)]);
            if a == c {
                return Err(bad("task_b", format!("task_a and task_b are both '{}'", ta.value(i))));
            }
            let key = (a.min(c), a.max(c));
            if let Some(&first) = seen.get(&key) {
                return Err(bad(
                    "task_b",
                    format!(
                        "pair {}-{} is given twice (also {})",
                        ta.value(i),
                        tb.value(i),
                        self.row_at(&self.costs_origin, rows, first)
                    ),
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
                    return Err(bad(
                        "time_s",
                        format!("column 'time_s' is {shown}, expected a finite non-negative time for a feasible pair"),
                    ));
                }
            }
        }
        for a in 0..n {
            for c in (a + 1)..n {
                if !seen.contains_key(&(a, c)) {
                    return Err(StageError::input(format!(
                        "{}: no row for the task pair {}-{}",
                        self.costs_origin, tasks[a], tasks[c]
                    ))
                    .file(&self.costs_origin));
                }
            }
        }
        Ok(PairCosts { tasks, cost, why })
    }

    /// Reads the constraints table's and the catalog's constraints of a part,
    /// plus row-level notes (catalog homes without costs).
    pub(super) fn read_constraints(
        &self,
        part: &Part,
        tasks: &[String],
    ) -> StageResult<(PartConstraints, Vec<StageError>)> {
        let index: BTreeMap<&str, usize> = tasks.iter().enumerate().map(|(i, t)| (t.as_str(), i)).collect();
        let mut c = PartConstraints::default();
        if let Some((rows, cb)) = &part.constraints {
            let (kind, ca, cbb) = (str_col(cb, "kind")?, str_col(cb, "a")?, str_col(cb, "b")?);
            for i in 0..cb.num_rows() {
                let bad =
                    |field: &str, message: String| self.bad_row(&self.constraints_origin, rows, i, field, message);
                let task = |name: &str, field: &str| {
                    index
                        .get(name)
                        .copied()
                        .ok_or_else(|| bad(field, format!("task '{name}' has no cost rows in this part")))
                };
                let second = || {
                    cbb.is_valid(i).then(|| cbb.value(i)).ok_or_else(|| {
                        bad(
                            "b",
                            format!("column 'b' is empty, required by kind '{}'", kind.value(i)),
                        )
                    })
                };
                if kind.value(i) == "tool" {
                    let (cluster, tool) = (ca.value(i), second()?);
                    if let Some(prev) = c.tools.insert(cluster.to_string(), tool.to_string()) {
                        if prev != tool {
                            return Err(bad(
                                "b",
                                format!("cluster '{cluster}' has two tools, '{prev}' and '{tool}'"),
                            ));
                        }
                    }
                    continue;
                }
                let a = task(ca.value(i), "a")?;
                match kind.value(i) {
                    "cluster" => c.clusters.entry(second()?.to_string()).or_default().push(a),
                    "forced" => c.forced.push((a, task(second()?, "b")?)),
                    "forbidden" => c.forbidden.push((a, task(second()?, "b")?)),
                    "start" | "end" => {
                        let slot = if kind.value(i) == "start" {
                            &mut c.start
                        } else {
                            &mut c.end
                        };
                        if let Some(prev) = slot.replace(a) {
                            return Err(bad(
                                "a",
                                format!(
                                    "a second {} task '{}' (already '{}')",
                                    kind.value(i),
                                    ca.value(i),
                                    tasks[prev]
                                ),
                            ));
                        }
                    }
                    other => {
                        return Err(bad(
                            "kind",
                            format!(
                                "column 'kind' is '{other}', expected cluster, forced, forbidden, start, end or tool"
                            ),
                        ))
                    }
                }
            }
        }
        let mut notes = Vec::new();
        if let Some(entry) = &part.catalog {
            let entry = entry.as_ref().map_err(Clone::clone)?;
            let origin = &entry.origin;
            let task = |name: &str, what: &str, field: &str| {
                index.get(name).copied().ok_or_else(|| {
                    bad_entry(
                        origin,
                        field,
                        format!("{origin}: {what} names task '{name}', which has no cost rows"),
                    )
                })
            };
            for t in &entry.part.tasks {
                if let Some(cl) = &t.cluster {
                    c.clusters
                        .entry(cl.clone())
                        .or_default()
                        .push(task(&t.id.0, "the task list", "tasks")?);
                }
            }
            for conn in &entry.part.connections {
                let what = format!("connection {}-{}", conn.a.0, conn.b.0);
                let pair = (
                    task(&conn.a.0, &what, "connections")?,
                    task(&conn.b.0, &what, "connections")?,
                );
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
                            return Err(bad_entry(
                                origin,
                                "homes",
                                format!("{origin}: the catalog's homes and the constraints table both fix the ends"),
                            ));
                        }
                        (c.start, c.end) = (Some(a), Some(z));
                    }
                    _ => notes.push(bad_entry(
                        origin,
                        "homes",
                        format!(
                            "{origin}: homes {} have no cost rows; the part is sequenced without them",
                            homes.join(", ")
                        ),
                    )),
                }
            }
        }
        Ok((c, notes))
    }

    /// Time spent in each task by task id: the catalog's `path.duration_s`
    /// when the catalog is wired, else `task_reach`'s `task_duration_s`; both
    /// wired must agree. Tasks named by neither take no time.
    pub(super) fn task_times(&self, part: &Part) -> StageResult<BTreeMap<String, f64>> {
        let mut times = BTreeMap::new();
        let mut catalog_origin = None;
        if let Some(entry) = &part.catalog {
            let entry = entry.as_ref().map_err(Clone::clone)?;
            for t in &entry.part.tasks {
                let d = t.path.as_ref().map_or(0.0, |p| p.duration_s);
                if !(d.is_finite() && d >= 0.0) {
                    return Err(bad_entry(
                        &entry.origin,
                        "path.duration_s",
                        format!(
                            "{}: task '{}': path.duration_s is {d}, expected a finite non-negative time",
                            entry.origin, t.id.0
                        ),
                    ));
                }
                times.insert(t.id.0.clone(), d);
            }
            catalog_origin = Some(entry.origin.as_str());
        }
        if let Some((rows, b)) = &part.task_reach {
            let (task, duration) = (str_col(b, "task")?, f64_col(b, "task_duration_s")?);
            for i in 0..b.num_rows() {
                let bad = |message: String| self.bad_row(&self.reach_origin, rows, i, "task_duration_s", message);
                let d = duration.value(i);
                if !(d.is_finite() && d >= 0.0) {
                    return Err(bad(format!(
                        "column 'task_duration_s' is {d}, expected a finite non-negative time"
                    )));
                }
                match (catalog_origin, times.get(task.value(i))) {
                    (Some(origin), Some(&c)) if (c - d).abs() > 1e-9 => {
                        return Err(bad(format!(
                            "task_duration_s of task '{}' is {d} s, the catalog {origin} gives {c} s",
                            task.value(i)
                        )))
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

    /// The part's reference rows, `None` without any.
    pub(super) fn reference(&self, part: &Part) -> StageResult<Option<Reference>> {
        let Some((rows, b)) = &part.reference else {
            return Ok(None);
        };
        let (position, task) = (i64_col(b, "position")?, str_col(b, "task")?);
        Ok(Some(Reference {
            rows: (0..b.num_rows())
                .map(|i| ReferenceRow {
                    position: position.value(i),
                    task: task.value(i).to_string(),
                    at: self.row_at(&self.reference_origin, rows, i),
                    row: Some(u64::from(rows[i]) + 1),
                })
                .collect(),
            origin: self.reference_origin.clone(),
        }))
    }

    /// Reads a configuration part's rows: every configuration pair of every
    /// two tasks once; `feasible = false` marks a colliding leg.
    pub(super) fn read_config_legs(&self, rows: &[u32], b: &RecordBatch) -> StageResult<ConfigLegs> {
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
            let bad = |field: &str, message: String| self.bad_row(&self.costs_origin, rows, i, field, message);
            if ca.is_null(i) || cb.is_null(i) {
                return Err(bad(
                    if ca.is_null(i) { "config_a" } else { "config_b" },
                    "config_a and config_b must both be given when any row of the part names configurations".into(),
                ));
            }
            if ta.value(i) == tb.value(i) {
                return Err(bad("task_b", format!("task_a and task_b are both '{}'", ta.value(i))));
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
            let bad = |field: &str, message: String| self.bad_row(&self.costs_origin, rows, i, field, message);
            let (u, v) = (index[&(ta.value(i), ca.value(i))], index[&(tb.value(i), cb.value(i))]);
            if seen[u * n + v] {
                return Err(bad("config_b", "configuration pair given twice".into()));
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
                return Err(bad(
                    "time_s",
                    "column 'time_s' is not a finite non-negative time for a feasible leg".into(),
                ));
            };
            let p = match penalty.filter(|p| p.is_valid(i)).map(|p| p.value(i)) {
                Some(p) if !(p.is_finite() && p >= 0.0) => {
                    return Err(bad(
                        "penalty_s",
                        format!("column 'penalty_s' is {p}, expected a finite non-negative time"),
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
                    return Err(StageError::input(format!(
                        "{}: no row for {} (configuration {}) - {} (configuration {})",
                        self.costs_origin, nodes[u].0, nodes[u].1, nodes[v].0, nodes[v].1
                    ))
                    .file(&self.costs_origin));
                }
            }
        }
        Ok(ConfigLegs {
            nodes: nodes.into_iter().map(|(t, c)| (t.to_string(), c)).collect(),
            free,
            penalised,
        })
    }
}

/// The `feasible` column of a cost table.
fn bool_col(b: &RecordBatch) -> Result<&BooleanArray, String> {
    b.column_by_name("feasible")
        .and_then(|c| c.as_any().downcast_ref::<BooleanArray>())
        .ok_or_else(|| "column 'feasible' missing or not a bool column".to_string())
}

/// Whether a part's cost rows name configurations (`config_a` / `config_b`).
pub(super) fn has_configurations(b: &RecordBatch) -> Result<bool, String> {
    let mut any = false;
    for name in ["config_a", "config_b"] {
        if b.column_by_name(name).is_some() {
            any |= i64_col(b, name)?.null_count() < b.num_rows();
        }
    }
    Ok(any)
}

#[cfg(test)]
mod tests;
