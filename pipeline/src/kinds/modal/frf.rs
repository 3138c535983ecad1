//! `frf`: FRFs with coherence from hammer-test recordings (thesis 5.2.1), one
//! item per recording file. Time data (CSV, MCAP, UFF 58 time series) goes
//! through blow detection, windows and H1/H2/Hv averaging; measured FRFs
//! (UFF 58 FRFs, text exports) pass through as rows so `modal_fit` fits them
//! too. Every blow's fate goes to the `blows` table, every response
//! channel's position and direction (sensor sidecar) to `sensors`. All time-data files of
//! one input form one test and must share one sample rate: a file that
//! disagrees with the first one fails on its own.

use super::ingest::{self, Format, Loaded};
use super::params::validate;
use crate::data::{input, Fingerprint, InputData};
use crate::kinds::batch;
use crate::registry::{
    check_params_as, params_from, schema_of, DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage,
    StageKind,
};
use arrow::array::{ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray};
use spindle_modal::blows::{BlowRejection, BlowReport};
use spindle_modal::sidecar::{sensor_rows, SensorRow};
use spindle_modal::timing::{same_rate, RATE_REL_TOL};
use spindle_modal::ChannelId;
use spindle_modal::{compute_frfs, FrfData, FrfKind, FrfParams};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The `frf` kind.
pub struct Frf;

static INPUTS: &[InputSpec] = &[InputSpec {
    name: "recordings",
    data: DataKind::Recordings,
    optional: false,
    doc:
        "a recording file or a folder of them: CSV (+ <stem>.toml sidecar), MCAP, UFF 58, text FRF exports; .gz allowed",
    shard: crate::registry::Sharding::PerItem,
}];

impl StageKind for Frf {
    fn name(&self) -> &'static str {
        "frf"
    }
    fn summary(&self) -> &'static str {
        "FRFs (H1/H2/Hv) with coherence averaged over blows; measured FRFs passed through (thesis 5.2.1)"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        INPUTS
    }
    fn outputs(&self) -> &'static [&'static str] {
        &["frf", "blows", "sensors"]
    }
    fn params_schema(&self) -> serde_json::Value {
        schema_of::<FrfParams>()
    }
    fn check_params(&self, raw: &toml::Table) -> crate::error::StageResult<serde_json::Value> {
        let canonical = check_params_as::<FrfParams>(raw)?;
        let p: FrfParams = params_from(&canonical)?;
        validate(Some(&p), None, &[])?;
        Ok(canonical)
    }
    fn prepare(&self, ctx: &PrepareContext) -> crate::error::StageResult<Box<dyn PreparedStage>> {
        let p: FrfParams = params_from(ctx.params)?;
        let InputData::Path { path, format } = input(ctx.inputs, "recordings")? else {
            return Err("input 'recordings' must be a file or folder of recordings".into());
        };
        let files = ingest::recording_files(path, ingest::format_named(format))?;
        let test = if path.is_dir() {
            dir_name(path)
        } else {
            ingest::stem(path)
        };
        Ok(Box::new(prepare_files(&files, &test, p)?))
    }
    fn cheap_to_replicate(&self) -> bool {
        true
    }
}

fn dir_name(path: &Path) -> String {
    path.canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "measured".into())
}

/// One recording file to turn into FRF rows.
struct Job {
    path: PathBuf,
    /// Recording name in the tables.
    recording: String,
    /// Sample rate every time-data file of the test must have, and the file that set it.
    expected_rate: Option<(f64, String)>,
}

/// The `frf` stage over a list of files, ready to run (also used by `spindle modal`).
pub struct FrfPrepared {
    items: Vec<Item>,
    jobs: Vec<Job>,
    params: FrfParams,
}

/// Builds the items of `files`; text FRF exports (one FRF per file) are
/// grouped into the one test `test`, every other file is its own recording.
pub fn prepare_files(files: &[PathBuf], test: &str, params: FrfParams) -> Result<FrfPrepared, String> {
    let mut items = Vec::new();
    let mut jobs = Vec::new();
    let mut expected: Option<(f64, String)> = None;
    let mut seen = std::collections::BTreeMap::new();
    for path in files {
        let bytes = ingest::read_bytes(path)?;
        let is_text = ingest::format_of(path) == Some(Format::Text);
        let recording = if is_text { test.to_string() } else { ingest::stem(path) };
        let id = if is_text {
            format!("{test}/{}", ingest::stem(path))
        } else {
            recording.clone()
        };
        if let Some(other) = seen.insert(id.clone(), path.display().to_string()) {
            return Err(format!(
                "{}: recording '{id}' also comes from {other}; give the files distinct names",
                path.display()
            ));
        }
        if expected.is_none() {
            expected = ingest::stated_sample_rate(path, &bytes).map(|r| (r, path.display().to_string()));
        }
        let mut fp = Fingerprint::new().bytes(recording.as_bytes()).bytes(&bytes);
        let side = ingest::sidecar_path(path);
        if ingest::format_of(path).is_some_and(Format::has_sidecar) && side.is_file() {
            fp = fp.path(&side)?;
        }
        if let Some((r, _)) = &expected {
            fp = fp.bytes(&r.to_le_bytes());
        }
        items.push(Item {
            id,
            fingerprint: fp.finish(),
        });
        jobs.push(Job {
            path: path.clone(),
            recording,
            expected_rate: expected.clone(),
        });
    }
    Ok(FrfPrepared { items, jobs, params })
}

impl PreparedStage for FrfPrepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> crate::error::StageResult<ItemOutput> {
        let job = &self.jobs[index];
        let bytes = ingest::read_bytes(&job.path)?;
        let origin = job.path.display();
        let sidecar = if ingest::format_of(&job.path).is_some_and(Format::has_sidecar) {
            ingest::read_sidecar(&job.path)?
        } else {
            None
        };
        let (frfs, blows, rate, channels) = match ingest::load(&job.path, &job.recording, &bytes)? {
            Loaded::Time(rec) => {
                if let Some((rate, first)) = &job.expected_rate {
                    if !same_rate(rec.sample_rate_hz, *rate) {
                        return Err(format!(
                            "{origin}: sample rate {} Hz differs from {rate} Hz of {first} by more than {RATE_REL_TOL:e} (the files of one test share one rate)",
                            rec.sample_rate_hz
                        )
                        .into());
                    }
                }
                let r = compute_frfs(&rec, &self.params).map_err(|e| format!("{origin}: {e}"))?;
                let channels = rec
                    .responses
                    .iter()
                    .map(|r| (r.id.clone(), r.channel.sensitivity_mv_per_unit))
                    .collect();
                (r.frfs, r.blows, rec.sample_rate_hz, channels)
            }
            Loaded::Measured(frfs) => {
                let mut channels: Vec<(ChannelId, Option<f64>)> = Vec::new();
                for c in &frfs.channels {
                    if !channels.iter().any(|(id, _)| id == &c.response) {
                        channels.push((c.response.clone(), None));
                    }
                }
                (frfs, Vec::new(), f64::NAN, channels)
            }
        };
        let sensors = sensor_rows(&channels, sidecar.as_ref());
        Ok(ItemOutput {
            tables: vec![
                frf_batch(&job.recording, &frfs)?,
                blows_batch(&job.recording, rate, &blows)?,
                sensors_batch(&job.recording, &sensors)?,
            ],
            errors: Vec::new(),
            files: Vec::new(),
        })
    }
}

/// The name of an FRF kind in the `frf_kind` column.
pub fn kind_name(kind: FrfKind) -> &'static str {
    match kind {
        FrfKind::Receptance => "receptance",
        FrfKind::Mobility => "mobility",
        FrfKind::Accelerance => "accelerance",
    }
}

/// Rows of the `frf` table for one recording's FRFs.
pub fn frf_batch(recording: &str, frfs: &FrfData) -> Result<RecordBatch, String> {
    let rows = frfs.rows(recording);
    let lines = frfs.freq_hz.len();
    let n = rows.len();
    let psd: Vec<Option<f64>> = (0..n)
        .map(|i| frfs.force_autospectrum.as_ref().map(|s| s[i % lines]))
        .collect();
    let columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from(vec![recording; n])),
        Arc::new(StringArray::from_iter_values(rows.iter().map(|r| r.channel.as_str()))),
        Arc::new(StringArray::from_iter_values(rows.iter().map(|r| r.reference.as_str()))),
        Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.freq_hz))),
        Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.real))),
        Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.imag))),
        Arc::new(Float64Array::from_iter(
            rows.iter().map(|r| (!r.coherence.is_nan()).then_some(r.coherence)),
        )),
        Arc::new(StringArray::from(vec![kind_name(frfs.kind); n])),
        Arc::new(Float64Array::from(psd)),
        Arc::new(Float64Array::from(vec![frfs.added_decay_per_s; n])),
    ];
    batch("frf", columns)
}

fn rejection_text(r: &BlowRejection) -> String {
    match r {
        BlowRejection::DoubleHit {
            second_peak_after_s,
            ratio,
        } => {
            format!(
                "double hit: second peak {:.1} ms after the trigger at {:.0} % of the first",
                second_peak_after_s * 1e3,
                ratio * 100.0
            )
        }
        BlowRejection::Clipped { channel, run } => {
            format!("clipped: channel {channel} at its extreme for {run} samples")
        }
        BlowRejection::Short { len } => format!("short block: {len} samples"),
    }
}

/// Rows of the `blows` table.
pub fn blows_batch(recording: &str, sample_rate_hz: f64, blows: &[BlowReport]) -> Result<RecordBatch, String> {
    let n = blows.len();
    let columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from(vec![recording; n])),
        Arc::new(Int64Array::from_iter_values(blows.iter().map(|b| b.blow as i64))),
        Arc::new(Int64Array::from_iter_values(
            blows.iter().map(|b| b.start_sample as i64),
        )),
        Arc::new(Int64Array::from_iter_values(
            blows.iter().map(|b| b.trigger_sample as i64),
        )),
        Arc::new(Float64Array::from_iter_values(blows.iter().map(|b| b.peak_force_n))),
        Arc::new(BooleanArray::from(
            blows.iter().map(|b| b.rejection.is_none()).collect::<Vec<_>>(),
        )),
        Arc::new(StringArray::from(
            blows
                .iter()
                .map(|b| b.rejection.as_ref().map(rejection_text))
                .collect::<Vec<_>>(),
        )),
        Arc::new(Float64Array::from(vec![sample_rate_hz; n])),
        Arc::new(Float64Array::from_iter(blows.iter().map(|b| b.time_jitter_s))),
        Arc::new(Float64Array::from_iter(blows.iter().map(|b| b.time_resolution_s))),
    ];
    batch("blows", columns)
}

/// Rows of the `sensors` table.
pub fn sensors_batch(recording: &str, rows: &[SensorRow]) -> Result<RecordBatch, String> {
    let n = rows.len();
    let pos = |k: usize| Float64Array::from_iter(rows.iter().map(|r| r.position_m.map(|p| p[k])));
    let dir = |k: usize| Float64Array::from_iter_values(rows.iter().map(|r| r.direction[k]));
    let columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from(vec![recording; n])),
        Arc::new(StringArray::from_iter_values(
            rows.iter().map(|r| r.channel.to_string()),
        )),
        Arc::new(StringArray::from_iter_values(
            rows.iter().map(|r| r.channel.point.to_string()),
        )),
        Arc::new(pos(0)),
        Arc::new(pos(1)),
        Arc::new(pos(2)),
        Arc::new(dir(0)),
        Arc::new(dir(1)),
        Arc::new(dir(2)),
        Arc::new(Float64Array::from_iter(rows.iter().map(|r| r.sensitivity_mv_per_unit))),
    ];
    batch("sensors", columns)
}
