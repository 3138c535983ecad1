//! The executor: runs a plan's stages in dependency order, fanning each
//! stage's items out over a rayon pool, with failure isolation, the result
//! cache, sharding, streamed atomic outputs, the error table and the run
//! manifest.
//!
//! Memory stays bounded by the items in flight: each computed item goes to
//! the cache on disk as soon as it is done, and output tables are then
//! streamed from the cache into Parquet row groups in item-id order, which
//! also makes the output bytes independent of scheduling.

use crate::cache::Cache;
use crate::data::{Fingerprint, InputData, TableInput};
use crate::error::{ErrorKind, StageError, StageResult};
use crate::plan::{self, InputRef, Plan, PlannedStage, Scope};
use crate::progress::{Mode, StageProgress};
use crate::registry::{DataKind, ItemOutput, PrepareContext};
use crate::tableio::{self, TableWriter};
use arrow::array::{ArrayRef, Int64Array, RecordBatch, StringArray};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// Shard `index` of `count` (0-based index).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Shard {
    /// 0-based shard index.
    pub index: u32,
    /// Number of shards.
    pub count: u32,
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard '{s}': expected K/N with 0 <= K < N, e.g. 0/4");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let index: u32 = k.trim().parse().map_err(|_| bad())?;
        let count: u32 = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// The environment variable giving the number of shards to `--shard auto`
/// (required with a Kubernetes Indexed Job, optional with Slurm).
pub const SHARD_COUNT_VAR: &str = "SPINDLE_SHARD_COUNT";

/// The environment variable listing the shards to run (`3,17`): the array
/// or completion index then picks from this list, so a job of two tasks
/// reruns shards 3 and 17 of the whole split.
pub const SHARD_LIST_VAR: &str = "SPINDLE_SHARDS";

impl Shard {
    /// Parses `--shard`: `K/N`, or `auto` to take K and N from the
    /// environment of a Slurm job array or a Kubernetes Indexed Job.
    pub fn from_arg(arg: &str, env: impl Fn(&str) -> Option<String>) -> Result<Shard, String> {
        if arg.trim() != "auto" {
            return arg.parse();
        }
        let var = |name: &str| env(name).filter(|v| !v.trim().is_empty());
        let number = |name: &str, value: String| -> Result<u32, String> {
            value
                .trim()
                .parse()
                .map_err(|_| format!("--shard auto: {name}='{value}' is not a whole number"))
        };
        let (index_var, index) = match (var("SLURM_ARRAY_TASK_ID"), var("JOB_COMPLETION_INDEX")) {
            (Some(v), _) => ("SLURM_ARRAY_TASK_ID", v),
            (None, Some(v)) => ("JOB_COMPLETION_INDEX", v),
            (None, None) => {
                return Err(format!(
                    "--shard auto: neither SLURM_ARRAY_TASK_ID (a Slurm job array) nor JOB_COMPLETION_INDEX (a Kubernetes Indexed Job) is set; give --shard K/N, or run inside one of them"
                ))
            }
        };
        let index = number(index_var, index)?;
        let count = match (var(SHARD_COUNT_VAR), var("SLURM_ARRAY_TASK_COUNT")) {
            (Some(v), _) => number(SHARD_COUNT_VAR, v)?,
            (None, Some(v)) if index_var == "SLURM_ARRAY_TASK_ID" => number("SLURM_ARRAY_TASK_COUNT", v)?,
            _ => {
                return Err(format!(
                    "--shard auto: {index_var} is set but not the number of shards; set {SHARD_COUNT_VAR} (the Job's completions)"
                ))
            }
        };
        let index = match var(SHARD_LIST_VAR) {
            None => index,
            Some(list) => {
                let shards: Vec<&str> = list.split(',').map(str::trim).filter(|s| !s.is_empty()).collect();
                let pick = shards.get(index as usize).ok_or_else(|| {
                    format!(
                        "--shard auto: {index_var}={index} but {SHARD_LIST_VAR}='{list}' lists {} shard(s)",
                        shards.len()
                    )
                })?;
                number(SHARD_LIST_VAR, pick.to_string())?
            }
        };
        format!("{index}/{count}")
            .parse()
            .map_err(|e: String| format!("--shard auto (from {index_var}): {e}"))
    }

    /// Whether an item with this stable id belongs to this shard. Hashing the
    /// id alone means adding items never moves the others.
    pub fn owns(&self, id: &str) -> bool {
        let h = blake3::hash(id.as_bytes());
        u64::from_le_bytes(h.as_bytes()[..8].try_into().expect("8 bytes")) % u64::from(self.count)
            == u64::from(self.index)
    }
}

/// Options of `spindle run`.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Worker threads (default: all cores).
    pub jobs: Option<usize>,
    /// Process one shard only.
    pub shard: Option<Shard>,
    /// Ignore the cache.
    pub force: bool,
    /// No progress output.
    pub quiet: bool,
}

/// Per-stage counts, as in the manifest.
#[derive(Debug, Clone, Serialize)]
pub struct StageReport {
    /// Stage id.
    pub id: String,
    /// Stage kind.
    pub kind: String,
    /// Items of this run: this shard's own items when sharded.
    pub items: usize,
    /// Items computed now (when sharded, those of a stage computed in full
    /// count although other shards own them).
    pub computed: usize,
    /// Items taken from the cache.
    pub cached: usize,
    /// Own items that failed, wholly or in some rows.
    pub failed: usize,
    /// Sharded runs: `split` (own items only) or `full` (computed in full
    /// because a later input reads it whole; own items written).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scope: Option<&'static str>,
    /// Wall time of the stage.
    pub seconds: f64,
    /// Files written (relative to out_dir).
    pub outputs: Vec<String>,
    /// The kind's finer-grained counts (movement costs: pairs computed, reused, cached).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub counters: BTreeMap<String, u64>,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Per-stage reports in execution order.
    pub stages: Vec<StageReport>,
    /// Rows written to the error table.
    pub errors: usize,
}

impl RunSummary {
    /// The documented exit code: 0 all good, 2 some items failed.
    pub fn exit_code(&self) -> i32 {
        if self.errors == 0 {
            0
        } else {
            2
        }
    }
}

/// One row of the error table: where in the run, and the typed error
/// (its message stored on one line, whatever the library that wrote it).
struct ErrorRow {
    stage: String,
    part: String,
    error: StageError,
}

impl ErrorRow {
    fn new(stage: &str, part: &str, error: StageError) -> Self {
        Self {
            stage: stage.to_string(),
            part: part.to_string(),
            error: error.one_line(),
        }
    }
}

/// The path of an output table in out_dir (Hive-partitioned when sharded).
pub fn table_path(out_dir: &Path, stem: &str, shard: Option<Shard>) -> PathBuf {
    match shard {
        None => out_dir.join(format!("{stem}.parquet")),
        Some(s) => out_dir
            .join(stem)
            .join(format!("shard={}", s.index))
            .join("part-0.parquet"),
    }
}

/// Checks that the plan's sources load (tables against their schemas)
/// without computing anything. Returns the loaded source inputs.
pub fn load_sources(plan: &Plan) -> Result<BTreeMap<(String, String), InputData>, Vec<String>> {
    let mut loaded = BTreeMap::new();
    let mut errors = Vec::new();
    for stage in &plan.stages {
        for (name, (r, data)) in &stage.inputs {
            let InputRef::Source(source_name) = r else { continue };
            let source = &plan.sources[source_name];
            let key = (source_name.clone(), data.describe());
            if loaded.contains_key(&key) {
                continue;
            }
            let value = match (data, &source.path, &source.model) {
                (_, None, Some(model)) => Ok(InputData::Model(model.clone())),
                (DataKind::Table(table), Some(path), _) => {
                    let def = spindle_schemas::table(table).expect("defined table");
                    tableio::read_input_table(path, &source.format, def).map(|batch| {
                        InputData::Table(TableInput {
                            origin: path.display().to_string(),
                            batch,
                        })
                    })
                }
                (_, Some(path), _) => Ok(InputData::Path {
                    path: path.clone(),
                    format: source.format.clone(),
                }),
                (_, None, None) => Err(format!("source '{source_name}' has neither path nor model")),
            };
            match value {
                Ok(v) => {
                    loaded.insert(key, v);
                }
                Err(e) => errors.push(format!("stage '{}' input '{name}': {e}", stage.id)),
            }
        }
    }
    if errors.is_empty() {
        Ok(loaded)
    } else {
        Err(errors)
    }
}

/// Runs a plan. `Err` means the run could not start (exit code 1); nothing
/// has been written then.
pub fn run(plan: &Plan, opts: &RunOptions) -> Result<RunSummary, Vec<String>> {
    let started = Instant::now();
    let started_unix_s = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let scopes = match opts.shard {
        None => vec![Scope::Split; plan.stages.len()],
        Some(shard) => {
            let scopes = plan::shard_scopes(plan)?;
            check_shard_out_dir(plan, shard).map_err(|e| vec![e])?;
            scopes
        }
    };
    let sources = load_sources(plan)?;
    check_writable(&plan.out_dir).map_err(|e| vec![e])?;
    let cache = Cache::new(&plan.out_dir);
    cache.sweep_temporaries();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.unwrap_or(0))
        .build()
        .map_err(|e| vec![format!("cannot start worker threads: {e}")])?;
    let mode = Mode::detect(opts.quiet);

    let mut errors: Vec<ErrorRow> = Vec::new();
    let mut reports = Vec::new();
    let mut failed_stages: BTreeSet<String> = BTreeSet::new();
    let mut full_tables = FullTables::new();
    for (stage, scope) in plan.stages.iter().zip(&scopes) {
        let t0 = Instant::now();
        let mut report = StageReport {
            id: stage.id.clone(),
            kind: stage.kind.name().to_string(),
            items: 0,
            computed: 0,
            cached: 0,
            failed: 0,
            scope: opts.shard.map(|_| if scope.is_full() { "full" } else { "split" }),
            seconds: 0.0,
            outputs: Vec::new(),
            counters: BTreeMap::new(),
        };
        let result = run_stage(
            plan,
            stage,
            scope,
            opts,
            &sources,
            &mut full_tables,
            &failed_stages,
            &cache,
            &pool,
            mode,
            &mut report,
            &mut errors,
        );
        if let Err(error) = result {
            failed_stages.insert(stage.id.clone());
            if mode != Mode::Quiet {
                eprintln!("[{}] stage failed: {error}", stage.id);
            }
            errors.push(ErrorRow::new(&stage.id, "*", error));
        }
        report.seconds = t0.elapsed().as_secs_f64();
        reports.push(report);
    }

    let error_count = errors.len();
    write_errors(plan, opts.shard, errors).map_err(|e| vec![e])?;
    write_manifest(
        plan,
        opts,
        &reports,
        error_count,
        started_unix_s,
        started.elapsed().as_secs_f64(),
    )
    .map_err(|e| vec![e])?;
    Ok(RunSummary {
        stages: reports,
        errors: error_count,
    })
}

fn check_writable(out_dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(out_dir).map_err(|e| format!("out_dir {}: cannot create: {e}", out_dir.display()))?;
    let probe = out_dir.join(format!(".spindle-write-probe-{}", tableio::process_tag()));
    tableio::write_atomic(&probe, b"ok").map_err(|e| format!("out_dir {}: not writable: {e}", out_dir.display()))?;
    std::fs::remove_file(&probe).map_err(|e| format!("out_dir {}: {e}", out_dir.display()))
}

/// The shard manifests in an out_dir: (file name, shard, its JSON).
pub fn shard_manifests(out_dir: &Path) -> Result<Vec<(String, Shard, serde_json::Value)>, String> {
    let Ok(entries) = std::fs::read_dir(out_dir) else {
        return Ok(Vec::new());
    };
    let mut found = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(shard) = name
            .strip_prefix("manifest-shard-")
            .and_then(|r| r.strip_suffix(".json"))
            .and_then(|r| r.split_once("-of-"))
            .and_then(|(k, n)| format!("{k}/{n}").parse::<Shard>().ok())
        else {
            continue;
        };
        let path = entry.path();
        let json = std::fs::read(&path)
            .map_err(|e| e.to_string())
            .and_then(|b| serde_json::from_slice(&b).map_err(|e| e.to_string()))
            .map_err(|e| format!("{}: unreadable shard manifest: {e}", path.display()))?;
        found.push((name, shard, json));
    }
    found.sort_by_key(|(_, s, _)| (s.count, s.index));
    Ok(found)
}

/// Refuses a sharded run into an out_dir that holds shards of another split
/// (another N) or of another version of the pipeline file: their union
/// would mix runs.
fn check_shard_out_dir(plan: &Plan, shard: Shard) -> Result<(), String> {
    let dir = plan.out_dir.display();
    for (name, other, json) in shard_manifests(&plan.out_dir)? {
        if other.count != shard.count {
            return Err(format!(
                "out_dir {dir} holds shards of a {}-way split ({name}), this run is shard {}/{}: run all shards of one out_dir with one N, or give this split another out_dir",
                other.count, shard.index, shard.count
            ));
        }
        let hash = json["pipeline"]["blake3"].as_str().unwrap_or_default();
        if hash != plan.pipeline_hash {
            return Err(format!(
                "out_dir {dir}: {name} comes from another version of the pipeline file (blake3 {} here, {} in {name}); the shards of one out_dir come from one pipeline file: remove the old manifest-shard-*.json and tables, or use another out_dir",
                short(&plan.pipeline_hash),
                short(hash)
            ));
        }
    }
    let stems = plan
        .stages
        .iter()
        .flat_map(|s| s.outputs.iter().map(|o| o.stem.as_str()))
        .chain(["errors"]);
    for stem in stems {
        let Ok(entries) = std::fs::read_dir(plan.out_dir.join(stem)) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let index = name.strip_prefix("shard=").and_then(|k| k.parse::<u32>().ok());
            if index.is_some_and(|k| k >= shard.count) {
                return Err(format!(
                    "out_dir {dir}: {stem}/{name} is from a split into more than {} shards: run all shards of one out_dir with one N, or give this split another out_dir",
                    shard.count
                ));
            }
        }
    }
    Ok(())
}

fn short(hash: &str) -> &str {
    &hash[..hash.len().min(12)]
}

/// The whole tables of the stages a shard computes in full, by (stage id, table).
type FullTables = BTreeMap<(String, &'static str), RecordBatch>;

enum Done {
    Computed,
    Cached,
    /// Computed, but the cache could not store it: kept in memory.
    Unstored(StageResult<ItemOutput>),
}

#[allow(clippy::too_many_arguments)]
fn run_stage(
    plan: &Plan,
    stage: &PlannedStage,
    scope: &Scope,
    opts: &RunOptions,
    sources: &BTreeMap<(String, String), InputData>,
    full_tables: &mut FullTables,
    failed_stages: &BTreeSet<String>,
    cache: &Cache,
    pool: &rayon::ThreadPool,
    mode: Mode,
    report: &mut StageReport,
    errors: &mut Vec<ErrorRow>,
) -> StageResult<()> {
    let mut inputs = BTreeMap::new();
    for (name, (r, data)) in &stage.inputs {
        let value = match r {
            InputRef::Source(s) => sources[&(s.clone(), data.describe())].clone(),
            InputRef::Stage { stage: upstream, table } => {
                if failed_stages.contains(upstream) {
                    return Err(StageError::new(
                        ErrorKind::Skipped,
                        format!("skipped: input stage '{upstream}' failed"),
                    ));
                }
                let producer = plan
                    .stages
                    .iter()
                    .find(|s| &s.id == upstream)
                    .expect("planned upstream");
                let output = producer
                    .outputs
                    .iter()
                    .find(|o| o.def.name == table.name)
                    .expect("planned output");
                let path = table_path(&plan.out_dir, &output.stem, opts.shard);
                let batch = match full_tables.get(&(upstream.clone(), table.name)) {
                    Some(whole) => whole.clone(),
                    None => {
                        let batches = tableio::read_parquet(&path)?;
                        let schema = Arc::new(table.arrow_schema());
                        arrow::compute::concat_batches(&schema, &batches).map_err(|e| e.to_string())?
                    }
                };
                InputData::Table(TableInput {
                    origin: path.display().to_string(),
                    batch,
                })
            }
        };
        inputs.insert(name.clone(), value);
    }
    let ctx = PrepareContext {
        stage_id: &stage.id,
        params: &stage.params,
        seed: stage.seed,
        inputs: &inputs,
        cache_dir: cache.root(),
        force: opts.force,
    };
    let prepared = stage.kind.prepare(&ctx)?;
    let owned = |i: usize| opts.shard.is_none_or(|s| s.owns(&prepared.items()[i].id));
    let mut selected: Vec<usize> = (0..prepared.items().len())
        .filter(|&i| scope.is_full() || owned(i))
        .collect();
    selected.sort_by(|&a, &b| prepared.items()[a].id.cmp(&prepared.items()[b].id));
    report.items = selected.iter().filter(|&&i| owned(i)).count();

    let kind = stage.kind.name();
    // The output schemas are part of the key: a kind that changes what it
    // writes recomputes instead of serving entries of the old shape.
    let kind_and_outputs = stage
        .outputs
        .iter()
        .fold(kind.to_string(), |k, o| format!("{k}|{}@{}", o.def.name, o.def.version));
    let keys: Vec<String> = selected
        .iter()
        .map(|&i| {
            let item = &prepared.items()[i];
            Cache::key(
                &kind_and_outputs,
                &stage.params,
                stage.seed,
                &item.id,
                &item.fingerprint,
            )
        })
        .collect();
    let progress = StageProgress::start(mode, &stage.id, selected.len() as u64);
    let done: Vec<Done> = pool.install(|| {
        selected
            .par_iter()
            .zip(keys.par_iter())
            .map(|(&i, key)| {
                let outcome = if !opts.force && cache.contains(kind, key) {
                    Done::Cached
                } else {
                    let result = run_guarded(|| prepared.run_item(i));
                    match cache.store(kind, key, &result, opts.force) {
                        Ok(()) => Done::Computed,
                        Err(_) => Done::Unstored(result),
                    }
                };
                progress.inc();
                outcome
            })
            .collect()
    });

    let mut writers = Vec::new();
    for output in &stage.outputs {
        let path = table_path(&plan.out_dir, &output.stem, opts.shard);
        report
            .outputs
            .push(path.strip_prefix(&plan.out_dir).unwrap_or(&path).display().to_string());
        writers.push(TableWriter::create(&path, output.def)?);
    }
    // A stage computed in full keeps every item's rows for the later stages
    // of this shard; the outputs, errors and side files take its own items.
    let mut whole: Vec<Vec<RecordBatch>> = vec![Vec::new(); stage.outputs.len()];
    for ((&i, key), outcome) in selected.iter().zip(&keys).zip(done) {
        let id = &prepared.items()[i].id;
        let own = owned(i);
        let result = match outcome {
            Done::Computed => {
                report.computed += 1;
                cache
                    .load(kind, key)
                    .unwrap_or_else(|| Err(StageError::io("result lost from the cache")))
            }
            Done::Cached => {
                report.cached += 1;
                match cache.load(kind, key) {
                    Some(r) => r,
                    None => run_guarded(|| prepared.run_item(i)),
                }
            }
            Done::Unstored(r) => {
                report.computed += 1;
                r
            }
        };
        match result {
            Ok(out) => {
                if out.tables.len() != writers.len() {
                    return Err(StageError::internal(format!(
                        "internal: item '{id}' produced {} tables, expected {}",
                        out.tables.len(),
                        writers.len()
                    )));
                }
                if scope.is_full() {
                    for (w, t) in whole.iter_mut().zip(&out.tables) {
                        w.push(t.clone());
                    }
                }
                if !own {
                    continue;
                }
                for (w, t) in writers.iter_mut().zip(&out.tables) {
                    w.write(t)?;
                }
                for (name, bytes) in &out.files {
                    let rel = Path::new(&stage.id).join(name);
                    if rel.components().any(|c| !matches!(c, std::path::Component::Normal(_))) {
                        return Err(StageError::internal(format!(
                            "internal: item '{id}' side file '{name}' is not a relative path"
                        )));
                    }
                    tableio::write_atomic(&plan.out_dir.join(&rel), bytes)?;
                    report.outputs.push(rel.display().to_string());
                }
                if !out.errors.is_empty() {
                    report.failed += 1;
                }
                for error in out.errors {
                    errors.push(ErrorRow::new(&stage.id, id, error));
                }
            }
            Err(error) if own => {
                report.failed += 1;
                errors.push(ErrorRow::new(&stage.id, id, error));
            }
            Err(_) => {}
        }
    }
    for w in writers {
        w.finish()?;
    }
    if scope.is_full() {
        for (output, batches) in stage.outputs.iter().zip(whole) {
            let schema = Arc::new(output.def.arrow_schema());
            let batch = arrow::compute::concat_batches(&schema, &batches).map_err(|e| e.to_string())?;
            full_tables.insert((stage.id.clone(), output.def.name), batch);
        }
    }
    report.counters = prepared
        .counters()
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    progress.finish(&format!(
        "{} items: {} computed, {} cached, {} failed",
        report.items, report.computed, report.cached, report.failed
    ));
    Ok(())
}

/// Runs an item, turning a panic (a bug) into that item's failure so the
/// rest of the batch completes.
fn run_guarded(f: impl FnOnce() -> StageResult<ItemOutput>) -> StageResult<ItemOutput> {
    match std::panic::catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(StageError::internal(format!("internal error (please report): {what}")))
        }
    }
}

fn write_errors(plan: &Plan, shard: Option<Shard>, rows: Vec<ErrorRow>) -> Result<(), String> {
    let def = spindle_schemas::table("errors").expect("errors table");
    let column = |f: &dyn Fn(&ErrorRow) -> Option<&str>| -> ArrayRef {
        Arc::new(StringArray::from(rows.iter().map(f).collect::<Vec<_>>()))
    };
    let row_numbers: Vec<Option<i64>> = rows
        .iter()
        .map(|r| r.error.row.map(|n| i64::try_from(n).unwrap_or(i64::MAX)))
        .collect();
    let batch = RecordBatch::try_new(
        Arc::new(def.arrow_schema()),
        vec![
            column(&|r| Some(&r.stage)),
            column(&|r| Some(&r.part)),
            column(&|r| Some(&r.error.message)),
            column(&|r| Some(r.error.kind.name())),
            column(&|r| r.error.file.as_deref()),
            Arc::new(Int64Array::from(row_numbers)),
            column(&|r| r.error.field.as_deref()),
        ],
    )
    .map_err(|e| e.to_string())?;
    tableio::write_table(&table_path(&plan.out_dir, "errors", shard), def, &[batch])
}

#[derive(Serialize)]
struct Manifest<'a> {
    spindle_version: &'static str,
    pipeline: ManifestPipeline<'a>,
    shard: Option<Shard>,
    inputs: BTreeMap<String, ManifestInput>,
    stages: &'a [StageReport],
    errors: usize,
    host: Host,
    started_unix_s: u64,
    seconds: f64,
}

#[derive(Serialize)]
struct ManifestPipeline<'a> {
    name: &'a str,
    file: String,
    blake3: &'a str,
    seed: u64,
}

#[derive(Serialize)]
struct ManifestInput {
    path: Option<String>,
    model: Option<String>,
    format: String,
    blake3: Option<String>,
}

#[derive(Serialize)]
struct Host {
    hostname: String,
    os: &'static str,
    arch: &'static str,
    cpus: usize,
    jobs: usize,
}

/// File name of the run manifest (per shard when sharded).
pub fn manifest_name(shard: Option<Shard>) -> String {
    match shard {
        None => "manifest.json".into(),
        Some(s) => format!("manifest-shard-{}-of-{}.json", s.index, s.count),
    }
}

fn write_manifest(
    plan: &Plan,
    opts: &RunOptions,
    stages: &[StageReport],
    errors: usize,
    started_unix_s: u64,
    seconds: f64,
) -> Result<(), String> {
    let mut inputs = BTreeMap::new();
    for (name, s) in &plan.sources {
        let blake3 = match &s.path {
            Some(p) => Some(Fingerprint::new().path(p)?.finish().to_hex().to_string()),
            None => None,
        };
        inputs.insert(
            name.clone(),
            ManifestInput {
                path: s.path.as_ref().map(|p| p.display().to_string()),
                model: s.model.clone(),
                format: s.format.clone(),
                blake3,
            },
        );
    }
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let manifest = Manifest {
        spindle_version: env!("CARGO_PKG_VERSION"),
        pipeline: ManifestPipeline {
            name: &plan.name,
            file: plan.file.display().to_string(),
            blake3: &plan.pipeline_hash,
            seed: plan.seed,
        },
        shard: opts.shard,
        inputs,
        stages,
        errors,
        host: Host {
            hostname: std::fs::read_to_string("/proc/sys/kernel/hostname")
                .map(|s| s.trim().to_string())
                .unwrap_or_default(),
            os: std::env::consts::OS,
            arch: std::env::consts::ARCH,
            cpus,
            jobs: opts.jobs.unwrap_or(cpus),
        },
        started_unix_s,
        seconds,
    };
    let json = serde_json::to_vec_pretty(&manifest).map_err(|e| e.to_string())?;
    tableio::write_atomic(&plan.out_dir.join(manifest_name(opts.shard)), &json)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn auto(vars: &[(&str, &str)]) -> Result<Shard, String> {
        Shard::from_arg("auto", |k| {
            vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string())
        })
    }

    #[test]
    fn auto_reads_the_engines_variables() {
        let slurm = auto(&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "8")]);
        assert_eq!(slurm, Ok(Shard { index: 3, count: 8 }));
        // A rerun of some array tasks keeps the split of the whole run.
        let rerun = auto(&[
            ("SLURM_ARRAY_TASK_ID", "17"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
            (SHARD_COUNT_VAR, "50"),
        ]);
        assert_eq!(rerun, Ok(Shard { index: 17, count: 50 }));
        let k8s = auto(&[("JOB_COMPLETION_INDEX", "0"), (SHARD_COUNT_VAR, "7")]);
        assert_eq!(k8s, Ok(Shard { index: 0, count: 7 }));
        let listed = auto(&[
            ("JOB_COMPLETION_INDEX", "1"),
            (SHARD_COUNT_VAR, "50"),
            (SHARD_LIST_VAR, "3, 17"),
        ]);
        assert_eq!(listed, Ok(Shard { index: 17, count: 50 }));
        assert_eq!(Shard::from_arg("2/5", |_| None), Ok(Shard { index: 2, count: 5 }));
    }

    #[test]
    fn auto_names_what_is_missing() {
        assert!(auto(&[]).unwrap_err().contains("neither SLURM_ARRAY_TASK_ID"));
        let no_count = auto(&[("JOB_COMPLETION_INDEX", "2")]).unwrap_err();
        assert!(no_count.contains(SHARD_COUNT_VAR), "{no_count}");
        let bad = auto(&[("JOB_COMPLETION_INDEX", "x"), (SHARD_COUNT_VAR, "3")]).unwrap_err();
        assert!(bad.contains("JOB_COMPLETION_INDEX='x' is not a whole number"), "{bad}");
        let beyond = auto(&[("JOB_COMPLETION_INDEX", "3"), (SHARD_COUNT_VAR, "3")]).unwrap_err();
        assert!(beyond.contains("0 <= K < N"), "{beyond}");
        let short_list = auto(&[
            ("JOB_COMPLETION_INDEX", "2"),
            (SHARD_COUNT_VAR, "9"),
            (SHARD_LIST_VAR, "4,5"),
        ])
        .unwrap_err();
        assert!(short_list.contains("lists 2 shard(s)"), "{short_list}");
    }
}
