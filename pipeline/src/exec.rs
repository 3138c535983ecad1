//! The executor: runs a plan's stages in dependency order, fanning each
//! stage's items out over a rayon pool, with failure isolation, the result
//! cache, sharding, streamed atomic outputs, the error table and the run
//! manifest.
//!
//! Memory stays bounded by the items in flight: items start in item-id
//! order, each computed item goes to the cache on disk as soon as it is
//! done and on to the output writers in item-id order (`ordered`: a bounded
//! reorder buffer, spilling to the cache what waits past its bound), and
//! the writers stream Parquet row groups to temporary files renamed into
//! place when the stage completes. The output bytes do not depend on
//! scheduling, the range size or the reorder bound; a stage that fails or
//! a run that is killed leaves the previous outputs in place and keeps its
//! finished items in the cache.

mod ordered;
mod parts;
mod record;
mod shard;

use crate::cache::Cache;
use crate::data::{InputData, TableInput};
use crate::error::{StageError, StageResult};
use crate::plan::{self, InputRef, Plan, PlannedStage, Scope};
use crate::progress::{Mode, StageProgress};
use crate::registry::{DataKind, ItemOutput, PrepareContext};
use crate::tableio::{self, TableWriter};
use arrow::array::RecordBatch;
use ordered::{stream_items, Weighed};
pub use parts::CHUNK_ROWS;
use parts::{read_in_ranges_only, stage_inputs, table_def, StageInputs};
pub use record::manifest_name;
use record::{write_errors, write_manifest, ErrorRow};
use serde::Serialize;
use shard::check_shard_out_dir;
pub use shard::{shard_manifests, Shard, SHARD_COUNT_VAR, SHARD_LIST_VAR};
use std::collections::{BTreeMap, BTreeSet};
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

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
    /// Rows of a stage's per-part inputs read at a time by kinds that read
    /// part ranges (default [`CHUNK_ROWS`]); the outputs do not depend on it.
    pub chunk_rows: Option<usize>,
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
    /// Ranges of parts its table inputs were read in, when its kind reads
    /// part ranges and its tables allowed it (absent: read whole).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub part_ranges: Option<usize>,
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
                // A Parquet table that only kinds reading part ranges read
                // is checked here a batch at a time and read by the stages
                // themselves, so that it is never held whole.
                (DataKind::Table(table), Some(path), _)
                    if source.format == "parquet" && read_in_ranges_only(plan, source_name, data) =>
                {
                    tableio::check_parquet_rows(path, table_def(table)).map(|()| InputData::Path {
                        path: path.clone(),
                        format: source.format.clone(),
                    })
                }
                (DataKind::Table(table), Some(path), _) => {
                    tableio::read_input_table(path, &source.format, table_def(table)).map(|batch| {
                        InputData::Table(TableInput {
                            origin: path.display().to_string(),
                            batch,
                            first_row: 0,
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
    // Tables and side files of a killed run (out_dir/<stem>/shard=K/,
    // <stage>/motions/) and files a kind keeps in the cache (pairs/<stage>/).
    tableio::sweep_stale_temporaries(&plan.out_dir, 3);
    tableio::sweep_stale_temporaries(cache.root(), 2);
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
            part_ranges: None,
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
    let errors_file = write_errors(plan, opts.shard, errors).map_err(|e| vec![e])?;
    let manifest_file = write_manifest(
        plan,
        opts,
        &reports,
        error_count,
        started_unix_s,
        started.elapsed().as_secs_f64(),
    )
    .map_err(|e| vec![e])?;
    // The error table goes into place before the manifest that counts it.
    tableio::persist_all(vec![errors_file, manifest_file]).map_err(|e| vec![e])?;
    Ok(RunSummary {
        stages: reports,
        errors: error_count,
    })
}

fn check_writable(out_dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(out_dir).map_err(|e| format!("out_dir {}: cannot create: {e}", out_dir.display()))?;
    // A file is created, written and removed: what every output does, without a sync.
    let probe = out_dir.join(format!(".spindle-write-probe-{}", tableio::process_tag()));
    std::fs::write(&probe, b"ok").map_err(|e| format!("out_dir {}: not writable: {e}", out_dir.display()))?;
    std::fs::remove_file(&probe).map_err(|e| format!("out_dir {}: {e}", out_dir.display()))
}

/// The whole tables of the stages a shard computes in full, by (stage id, table).
pub(super) type FullTables = BTreeMap<(String, &'static str), RecordBatch>;

/// How an item's result reaches the writers.
enum Done {
    /// Computed and stored in the cache; the result itself while the
    /// reorder buffer holds it (`None`: spilled, reloaded from the cache).
    Computed(Option<StageResult<ItemOutput>>),
    /// In the cache from an earlier run.
    Cached,
    /// Computed, but the cache could not store it: kept in memory.
    Unstored(StageResult<ItemOutput>),
}

impl Weighed for Done {
    fn weight(&self) -> usize {
        match self {
            Done::Computed(Some(Ok(out))) | Done::Unstored(Ok(out)) => {
                out.tables.iter().map(RecordBatch::get_array_memory_size).sum::<usize>()
                    + out.files.iter().map(|(_, b)| b.len()).sum::<usize>()
            }
            _ => 0,
        }
    }

    fn spill(&mut self) -> bool {
        match self {
            Done::Computed(held) => {
                *held = None;
                true
            }
            _ => false,
        }
    }
}

/// Bytes of results completed out of item order that a stage holds for
/// the writers: about this much per row of `--chunk-rows`.
const REORDER_BYTES_PER_ROW: usize = 256;

fn reorder_budget(opts: &RunOptions) -> usize {
    opts.chunk_rows
        .unwrap_or(CHUNK_ROWS)
        .saturating_mul(REORDER_BYTES_PER_ROW)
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
    let StageInputs {
        whole: given,
        names,
        mut scans,
    } = stage_inputs(plan, stage, scope, opts, sources, full_tables, failed_stages)?;
    let ranges = if scans.is_empty() {
        vec![Vec::new()]
    } else {
        parts::plan_ranges(&scans, opts.chunk_rows.unwrap_or(CHUNK_ROWS))
    };
    let ranged_parts = (!scans.is_empty()).then(|| parts::part_count(&scans));
    report.part_ranges = (!scans.is_empty()).then_some(ranges.len());
    let kind = stage.kind.name();
    // The output schemas are part of the key: a kind that changes what it
    // writes recomputes instead of serving entries of the old shape.
    let kind_and_outputs = stage
        .outputs
        .iter()
        .fold(kind.to_string(), |k, o| format!("{k}|{}@{}", o.def.name, o.def.version));
    let mut progress: Option<StageProgress> = None;
    let mut writers: Vec<TableWriter> = Vec::new();
    // A stage computed in full keeps every item's rows for the later stages
    // of this shard; the outputs, errors and side files take its own items.
    let mut whole: Vec<Vec<RecordBatch>> = vec![Vec::new(); stage.outputs.len()];
    let mut counters: BTreeMap<String, u64> = BTreeMap::new();
    let mut last_id: Option<String> = None;
    // Side files and finished tables wait to be synced together.
    let mut side_files = Vec::new();
    for counts in &ranges {
        let mut inputs = given.clone();
        for ((name, scan), &n) in names.iter().zip(scans.iter_mut()).zip(counts) {
            inputs.insert(name.clone(), InputData::Table(scan.take(n)?));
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
        // Ranges come in ascending part order, so the outputs are in item
        // order as when the kind sees its tables whole.
        if let (Some(last), Some(&first)) = (&last_id, selected.first()) {
            if prepared.items()[first].id <= *last {
                return Err(StageError::internal(format!(
                    "internal: item '{}' comes after '{last}' in a later range of parts",
                    prepared.items()[first].id
                )));
            }
        }
        if let Some(&i) = selected.last() {
            last_id = Some(prepared.items()[i].id.clone());
        }
        report.items += selected.iter().filter(|&&i| owned(i)).count();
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
        let progress = progress.get_or_insert_with(|| {
            StageProgress::start(mode, &stage.id, ranged_parts.unwrap_or(selected.len()) as u64)
        });
        if writers.is_empty() {
            for output in &stage.outputs {
                let path = table_path(&plan.out_dir, &output.stem, opts.shard);
                report
                    .outputs
                    .push(path.strip_prefix(&plan.out_dir).unwrap_or(&path).display().to_string());
                writers.push(TableWriter::create(&path, output.def)?);
            }
        }
        let compute = |pos: usize| -> Done {
            let (i, key) = (selected[pos], &keys[pos]);
            if !opts.force && cache.contains(kind, key) {
                return Done::Cached;
            }
            let result = run_guarded(|| prepared.run_item(i));
            match cache.store(kind, key, &result, opts.force) {
                Ok(()) => Done::Computed(Some(result)),
                Err(_) => Done::Unstored(result),
            }
        };
        let mut write = |pos: usize, done: Done| -> StageResult<()> {
            let (i, key) = (selected[pos], &keys[pos]);
            let id = &prepared.items()[i].id;
            let own = owned(i);
            let result = match done {
                Done::Computed(held) => {
                    report.computed += 1;
                    held.or_else(|| cache.load(kind, key))
                        .unwrap_or_else(|| Err(StageError::io("result lost from the cache")))
                }
                Done::Cached => {
                    report.cached += 1;
                    match cache.load(kind, key) {
                        Some(r) => r,
                        // An unreadable or altered entry is recomputed and stored again.
                        None => {
                            let r = run_guarded(|| prepared.run_item(i));
                            let _ = cache.store(kind, key, &r, true);
                            r
                        }
                    }
                }
                Done::Unstored(r) => {
                    report.computed += 1;
                    r
                }
            };
            let out = match result {
                Ok(out) => out,
                Err(error) => {
                    if own {
                        report.failed += 1;
                        errors.push(ErrorRow::new(&stage.id, id, error));
                    }
                    return Ok(());
                }
            };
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
                return Ok(());
            }
            for (w, t) in writers.iter_mut().zip(&out.tables) {
                w.write(t)?;
            }
            for (index, (name, bytes)) in out.files.iter().enumerate() {
                let rel = Path::new(&stage.id).join(name);
                if rel.components().any(|c| !matches!(c, std::path::Component::Normal(_))) {
                    return Err(StageError::internal(format!(
                        "internal: item '{id}' side file '{name}' is not a relative path"
                    )));
                }
                let stored = cache.file_path(kind, key, index);
                if let Some(p) = tableio::link_pending(&plan.out_dir.join(&rel), &stored, bytes)? {
                    side_files.push(p.close());
                }
                if side_files.len() >= SIDE_FILES_PENDING {
                    tableio::persist_all(std::mem::take(&mut side_files))?;
                }
                report.outputs.push(rel.display().to_string());
            }
            if !out.errors.is_empty() {
                report.failed += 1;
            }
            for error in out.errors {
                errors.push(ErrorRow::new(&stage.id, id, error));
            }
            Ok(())
        };
        stream_items(
            pool,
            selected.len(),
            reorder_budget(opts),
            |pos| {
                let done = compute(pos);
                progress.inc();
                done
            },
            &mut write,
        )?;
        for (k, v) in prepared.counters() {
            *counters.entry(k.to_string()).or_default() += v;
        }
    }
    for w in writers {
        side_files.push(w.close()?);
    }
    tableio::persist_all(side_files)?;
    if scope.is_full() {
        for (output, batches) in stage.outputs.iter().zip(whole) {
            let schema = Arc::new(output.def.arrow_schema());
            let batch = arrow::compute::concat_batches(&schema, &batches).map_err(|e| e.to_string())?;
            full_tables.insert((stage.id.clone(), output.def.name), batch);
        }
    }
    report.counters = counters;
    if let Some(progress) = progress {
        progress.finish(&format!(
            "{} items: {} computed, {} cached, {} failed",
            report.items, report.computed, report.cached, report.failed
        ));
    }
    Ok(())
}

/// Side files written before they are synced and renamed together.
const SIDE_FILES_PENDING: usize = 64;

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
