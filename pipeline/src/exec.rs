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
use crate::plan::{InputRef, Plan, PlannedStage};
use crate::progress::{Mode, StageProgress};
use crate::registry::{DataKind, ItemOutput, PrepareContext};
use crate::tableio::{self, TableWriter};
use arrow::array::{RecordBatch, StringArray};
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

impl Shard {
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
    /// Items of this run (this shard).
    pub items: usize,
    /// Items computed now.
    pub computed: usize,
    /// Items taken from the cache.
    pub cached: usize,
    /// Items that failed, wholly or in some rows.
    pub failed: usize,
    /// Wall time of the stage.
    pub seconds: f64,
    /// Files written (relative to out_dir).
    pub outputs: Vec<String>,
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

struct ErrorRow {
    stage: String,
    part: String,
    message: String,
}

/// Error messages are stored on one line, whatever the library that wrote them.
fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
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
    for stage in &plan.stages {
        let t0 = Instant::now();
        let mut report = StageReport {
            id: stage.id.clone(),
            kind: stage.kind.name().to_string(),
            items: 0,
            computed: 0,
            cached: 0,
            failed: 0,
            seconds: 0.0,
            outputs: Vec::new(),
        };
        let result = run_stage(
            plan,
            stage,
            opts,
            &sources,
            &failed_stages,
            &cache,
            &pool,
            mode,
            &mut report,
            &mut errors,
        );
        if let Err(message) = result {
            failed_stages.insert(stage.id.clone());
            if mode != Mode::Quiet {
                eprintln!("[{}] stage failed: {message}", stage.id);
            }
            errors.push(ErrorRow {
                stage: stage.id.clone(),
                part: "*".into(),
                message: one_line(&message),
            });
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
    let probe = out_dir.join(".spindle-write-probe");
    tableio::write_atomic(&probe, b"ok").map_err(|e| format!("out_dir {}: not writable: {e}", out_dir.display()))?;
    std::fs::remove_file(&probe).map_err(|e| format!("out_dir {}: {e}", out_dir.display()))
}

enum Done {
    Computed,
    Cached,
    /// Computed, but the cache could not store it: kept in memory.
    Unstored(Result<ItemOutput, String>),
}

#[allow(clippy::too_many_arguments)]
fn run_stage(
    plan: &Plan,
    stage: &PlannedStage,
    opts: &RunOptions,
    sources: &BTreeMap<(String, String), InputData>,
    failed_stages: &BTreeSet<String>,
    cache: &Cache,
    pool: &rayon::ThreadPool,
    mode: Mode,
    report: &mut StageReport,
    errors: &mut Vec<ErrorRow>,
) -> Result<(), String> {
    let mut inputs = BTreeMap::new();
    for (name, (r, data)) in &stage.inputs {
        let value = match r {
            InputRef::Source(s) => sources[&(s.clone(), data.describe())].clone(),
            InputRef::Stage { stage: upstream, table } => {
                if failed_stages.contains(upstream) {
                    return Err(format!("skipped: input stage '{upstream}' failed"));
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
                let batches = tableio::read_parquet(&path)?;
                let schema = Arc::new(table.arrow_schema());
                let batch = arrow::compute::concat_batches(&schema, &batches).map_err(|e| e.to_string())?;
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
    };
    let prepared = stage.kind.prepare(&ctx)?;
    let mut selected: Vec<usize> = (0..prepared.items().len())
        .filter(|&i| opts.shard.is_none_or(|s| s.owns(&prepared.items()[i].id)))
        .collect();
    selected.sort_by(|&a, &b| prepared.items()[a].id.cmp(&prepared.items()[b].id));
    report.items = selected.len();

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
                    match cache.store(kind, key, &result) {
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
    for ((&i, key), outcome) in selected.iter().zip(&keys).zip(done) {
        let id = &prepared.items()[i].id;
        let result = match outcome {
            Done::Computed => {
                report.computed += 1;
                cache
                    .load(kind, key)
                    .unwrap_or_else(|| Err("result lost from the cache".into()))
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
                    return Err(format!(
                        "internal: item '{id}' produced {} tables, expected {}",
                        out.tables.len(),
                        writers.len()
                    ));
                }
                for (w, t) in writers.iter_mut().zip(&out.tables) {
                    w.write(t)?;
                }
                for (name, bytes) in &out.files {
                    let rel = Path::new(&stage.id).join(name);
                    if rel.components().any(|c| !matches!(c, std::path::Component::Normal(_))) {
                        return Err(format!(
                            "internal: item '{id}' side file '{name}' is not a relative path"
                        ));
                    }
                    tableio::write_atomic(&plan.out_dir.join(&rel), bytes)?;
                    report.outputs.push(rel.display().to_string());
                }
                if !out.errors.is_empty() {
                    report.failed += 1;
                }
                for message in out.errors {
                    errors.push(ErrorRow {
                        stage: stage.id.clone(),
                        part: id.clone(),
                        message: one_line(&message),
                    });
                }
            }
            Err(message) => {
                report.failed += 1;
                errors.push(ErrorRow {
                    stage: stage.id.clone(),
                    part: id.clone(),
                    message: one_line(&message),
                });
            }
        }
    }
    for w in writers {
        w.finish()?;
    }
    progress.finish(&format!(
        "{} items: {} computed, {} cached, {} failed",
        report.items, report.computed, report.cached, report.failed
    ));
    Ok(())
}

/// Runs an item, turning a panic (a bug) into that item's failure so the
/// rest of the batch completes.
fn run_guarded(f: impl FnOnce() -> Result<ItemOutput, String>) -> Result<ItemOutput, String> {
    match std::panic::catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(format!("internal error (please report): {what}"))
        }
    }
}

fn write_errors(plan: &Plan, shard: Option<Shard>, rows: Vec<ErrorRow>) -> Result<(), String> {
    let def = spindle_schemas::table("errors").expect("errors table");
    let column = |f: &dyn Fn(&ErrorRow) -> &str| -> Arc<StringArray> {
        Arc::new(StringArray::from(rows.iter().map(f).collect::<Vec<_>>()))
    };
    let batch = RecordBatch::try_new(
        Arc::new(def.arrow_schema()),
        vec![column(&|r| &r.stage), column(&|r| &r.part), column(&|r| &r.message)],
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
