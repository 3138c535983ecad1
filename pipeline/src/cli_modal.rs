//! `spindle modal`: the modal stages (thesis 5.2) run directly on recording
//! files, without a pipeline file: frf -> modal_fit (-> joint_stiffness when
//! the config lists joints), tables and plots written into one folder; and
//! `spindle modal convert`, which writes a recording as MCAP so a lab can
//! record straight into spindle's format.
//!
//! All or nothing: every problem of every file is printed, one line each,
//! and nothing is written unless all recordings went through (exit 1).

use crate::kinds::modal::ingest::{self, Format, Loaded};
use crate::kinds::modal::params::validate;
use crate::kinds::modal::{frf, joint_stiffness, modal_fit};
use crate::registry::{ItemOutput, PreparedStage};
use crate::tableio;
use arrow::array::RecordBatch;
use clap::{Args, Subcommand};
use rayon::prelude::*;
use serde_json::json;
use spindle_modal::ModalParams;
use std::path::{Path, PathBuf};

/// Arguments of `spindle modal`.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct ModalArgs {
    #[command(subcommand)]
    command: Option<ModalCommand>,
    /// Recording files or folders: CSV (+ <stem>.toml sidecar), MCAP, UFF 58, text FRF exports (.gz allowed).
    files: Vec<PathBuf>,
    /// Modal parameters (TOML with [frf], [fit], [[joints]] tables as spindle-modal's ModalParams).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Output folder for the tables (Parquet) and plots (SVG).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the results as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Also write UFF 58 FRFs and UFF 55 mode shapes per recording.
    #[arg(long)]
    uff: bool,
    /// Write the UFF 58 FRFs in binary (58b) form.
    #[arg(long, requires = "uff")]
    uff_binary: bool,
}

#[derive(Subcommand, Debug)]
enum ModalCommand {
    /// Converts a time-data recording (CSV + sidecar, UFF 58 time series) to MCAP.
    Convert {
        /// The recording to read.
        input: PathBuf,
        /// The MCAP file to write.
        output: PathBuf,
    },
}

/// Runs `spindle modal`; `Err` holds one line per problem (exit code 1).
pub fn run(args: &ModalArgs) -> Result<(), Vec<String>> {
    match &args.command {
        Some(ModalCommand::Convert { input, output }) => convert(input, output).map_err(|e| vec![e]),
        None => fit(args),
    }
}

fn convert(input: &Path, output: &Path) -> Result<(), String> {
    if ingest::format_of(input).is_none() {
        return Err(format!(
            "{}: not a recording file (.csv, .mcap, .uff, .unv)",
            input.display()
        ));
    }
    let bytes = ingest::read_bytes(input)?;
    match ingest::load(input, &ingest::stem(input), &bytes)? {
        Loaded::Time(rec) => {
            ingest::write_mcap(&rec, output)?;
            eprintln!(
                "wrote {}: {} channels, {} blows, {} Hz",
                output.display(),
                rec.responses.len() + 1,
                rec.blows.as_ref().map_or(1, Vec::len),
                rec.sample_rate_hz
            );
            Ok(())
        }
        Loaded::Measured(_) => Err(format!(
            "{}: holds FRFs, not time data; nothing to convert",
            input.display()
        )),
    }
}

fn load_config(path: Option<&Path>) -> Result<ModalParams, String> {
    let Some(path) = path else {
        return Ok(ModalParams::default());
    };
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let params: ModalParams =
        toml::from_str(&text).map_err(|e| format!("{}: {}", path.display(), e.message().trim().replace('\n', " ")))?;
    validate(Some(&params.frf), Some(&params.fit), &params.joints).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(params)
}

/// The test name of text FRF exports: one file's stem, or the folder holding them all.
fn text_test_name(files: &[PathBuf]) -> String {
    let text: Vec<&PathBuf> = files
        .iter()
        .filter(|f| ingest::format_of(f) == Some(Format::Text))
        .collect();
    match text.as_slice() {
        [] => "measured".into(),
        [one] => ingest::stem(one),
        many => {
            let abs: Vec<PathBuf> = many
                .iter()
                .map(|p| p.canonicalize().unwrap_or_else(|_| p.to_path_buf()))
                .collect();
            let mut common = abs[0].parent().map(Path::to_path_buf).unwrap_or_default();
            while !abs.iter().all(|p| p.starts_with(&common)) {
                if !common.pop() {
                    break;
                }
            }
            common
                .file_name()
                .map_or_else(|| "measured".into(), |n| n.to_string_lossy().into_owned())
        }
    }
}

/// Runs every item of a prepared stage in parallel, in item order.
fn run_all(stage: &dyn PreparedStage) -> Vec<crate::error::StageResult<ItemOutput>> {
    (0..stage.items().len())
        .into_par_iter()
        .map(|i| stage.run_item(i))
        .collect()
}

fn split(results: Vec<crate::error::StageResult<ItemOutput>>) -> Result<Vec<ItemOutput>, Vec<String>> {
    let mut ok = Vec::new();
    let mut errors = Vec::new();
    for r in results {
        match r {
            Ok(o) if o.errors.is_empty() => ok.push(o),
            Ok(o) => errors.extend(o.errors.into_iter().map(String::from)),
            Err(e) => errors.push(e.into()),
        }
    }
    if errors.is_empty() {
        Ok(ok)
    } else {
        Err(errors)
    }
}

fn concat(name: &str, outputs: &[ItemOutput], table: usize) -> Result<RecordBatch, String> {
    let def = spindle_schemas::table(name).ok_or_else(|| format!("internal: unknown table '{name}'"))?;
    let schema = std::sync::Arc::new(def.arrow_schema());
    arrow::compute::concat_batches(&schema, outputs.iter().map(|o| &o.tables[table])).map_err(|e| e.to_string())
}

fn fit(args: &ModalArgs) -> Result<(), Vec<String>> {
    let out = args
        .out
        .as_ref()
        .ok_or_else(|| vec!["--out DIR is required".to_string()])?;
    if args.files.is_empty() {
        return Err(vec!["give at least one recording file or folder".into()]);
    }
    let params = load_config(args.config.as_deref()).map_err(|e| vec![e])?;
    let mut files = Vec::new();
    let mut errors = Vec::new();
    for f in &args.files {
        match ingest::recording_files(f, None) {
            Ok(mut found) => files.append(&mut found),
            Err(e) => errors.push(e),
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let frf_stage = frf::prepare_files(&files, &text_test_name(&files), params.frf.clone()).map_err(|e| vec![e])?;
    let frf_out = split(run_all(&frf_stage))?;
    let frf_table = concat("frf", &frf_out, 0).map_err(|e| vec![e])?;
    let blows_table = concat("blows", &frf_out, 1).map_err(|e| vec![e])?;
    let sensors_table = concat("sensors", &frf_out, 2).map_err(|e| vec![e])?;

    let mut fit_params = params.fit.clone();
    fit_params.uff |= args.uff;
    fit_params.uff_binary |= args.uff_binary;
    let fit_stage =
        modal_fit::prepare_batch("frf", &frf_table, Some(&sensors_table), &fit_params).map_err(|e| vec![e])?;
    let fits: Vec<Result<modal_fit::FitOutput, String>> = (0..fit_stage.items().len())
        .into_par_iter()
        .map(|i| fit_stage.fit_item(i))
        .collect();
    let (fits, errors): (Vec<_>, Vec<_>) = fits.into_iter().partition(Result::is_ok);
    if !errors.is_empty() {
        return Err(errors.into_iter().filter_map(Result::err).collect());
    }
    let fits: Vec<modal_fit::FitOutput> = fits.into_iter().filter_map(Result::ok).collect();
    let fit_out: Vec<ItemOutput> = fits.iter().map(|f| f.output.clone()).collect();
    let modes_table = concat("modes", &fit_out, 0).map_err(|e| vec![e])?;
    let shapes_table = concat("mode_shapes", &fit_out, 1).map_err(|e| vec![e])?;
    let clusters_table = concat("pole_clusters", &fit_out, 2).map_err(|e| vec![e])?;
    let mac_table = concat("mac", &fit_out, 3).map_err(|e| vec![e])?;
    let stiffness = if params.joints.is_empty() {
        None
    } else {
        let stage = joint_stiffness::prepare_batch(&modes_table, params.joints.clone()).map_err(|e| vec![e])?;
        let outs = split(run_all(&stage))?;
        Some(concat("stiffness", &outs, 0).map_err(|e| vec![e])?)
    };

    let mut tables = vec![
        ("frf", frf_table),
        ("blows", blows_table.clone()),
        ("modes", modes_table),
        ("mode_shapes", shapes_table),
        ("sensors", sensors_table),
        ("pole_clusters", clusters_table),
        ("mac", mac_table),
    ];
    if let Some(s) = &stiffness {
        tables.push(("stiffness", s.clone()));
    }
    let mut written = Vec::new();
    for (name, batch) in &tables {
        let def = spindle_schemas::table(name).ok_or_else(|| vec![format!("internal: unknown table '{name}'")])?;
        let dest = out.join(format!("{name}.parquet"));
        tableio::write_table(&dest, def, std::slice::from_ref(batch)).map_err(|e| vec![e])?;
        written.push(dest.display().to_string());
    }
    for f in &fit_out {
        for (name, bytes) in &f.files {
            let dest = out.join(name);
            tableio::write_atomic(&dest, bytes).map_err(|e| vec![e])?;
            written.push(dest.display().to_string());
        }
    }

    if args.json {
        let modes: Vec<serde_json::Value> = fits
            .iter()
            .flat_map(|f| {
                let recording = &f.recording;
                f.fit
                    .mode_rows(recording, &f.frfs)
                    .into_iter()
                    .zip(&f.fit.modes)
                    .map(|(r, m)| {
                        json!({
                            "recording": r.recording, "mode": r.mode, "freq_hz": r.freq_hz, "zeta": r.zeta,
                            "stability": r.stability, "stable_orders": m.n_stable, "fit_error": r.fit_error,
                        })
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        let recordings: Vec<serde_json::Value> = fits
            .iter()
            .map(|f| {
                json!({
                    "recording": f.recording,
                    "channels": f.frfs.channels.len(),
                    "band_hz": [f.fit.band_hz.0, f.fit.band_hz.1],
                    "total_fit_error": f.fit.lsfd.total_fit_error,
                })
            })
            .collect();
        let stiffness_json = stiffness.as_ref().map(batch_json).unwrap_or_default();
        let doc = json!({
            "recordings": recordings,
            "modes": modes,
            "stiffness": stiffness_json,
            "blows": batch_json(&blows_table),
            "outputs": written,
        });
        println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
    } else {
        for f in &fits {
            println!("{}: {} modes", f.recording, f.fit.modes.len());
            for (i, m) in f.fit.modes.iter().enumerate() {
                println!(
                    "  mode {}  {:10.4} Hz  zeta {:.4}  stability {:.2}",
                    i + 1,
                    m.freq_hz,
                    m.zeta,
                    m.stability
                );
            }
        }
        for b in batch_json(&blows_table) {
            if let Some(reason) = b["rejection"].as_str() {
                eprintln!(
                    "note: {} blow {} rejected: {reason}",
                    b["recording"].as_str().unwrap_or_default(),
                    b["blow"]
                );
            }
        }
        eprintln!("wrote {} files to {}", written.len(), out.display());
    }
    Ok(())
}

/// Rows of a batch as JSON objects (column name -> value).
fn batch_json(batch: &RecordBatch) -> Vec<serde_json::Value> {
    let mut buf = Vec::new();
    {
        let mut w = arrow::json::ArrayWriter::new(&mut buf);
        if w.write(batch).and_then(|_| w.finish()).is_err() {
            return Vec::new();
        }
    }
    serde_json::from_slice(&buf).unwrap_or_default()
}
