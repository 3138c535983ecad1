//! `spindle query`: SQL over a run's output tables with polars.
//!
//! Every table in the output folder is registered under its name: a
//! `<name>.parquet` file, or a Hive-partitioned folder `<name>/shard=K/...`
//! written by sharded runs (all shards read back as one table). polars and
//! arrow-rs meet only through these files.

use polars::prelude::*;
use polars::sql::SQLContext;
use std::path::Path;

/// The pattern, after a table's folder, of the Parquet files its shards wrote.
pub const SHARD_GLOB: &str = "/shard=*/*.parquet";

/// The table folder of a path that [`tables`] gave for a sharded table.
pub fn shard_folder(path: &str) -> Option<&str> {
    path.strip_suffix(SHARD_GLOB)
}

/// The tables found in an output folder: (name, path to scan).
pub fn tables(out_dir: &Path) -> Result<Vec<(String, String)>, String> {
    let entries = std::fs::read_dir(out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    let mut found = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') {
            continue;
        }
        let path = entry.path();
        if path.is_dir() {
            let sharded = std::fs::read_dir(&path)
                .map(|d| {
                    // A folder of shards counts only when some shard wrote Parquet
                    // (a stage with no errors leaves its shard folders without one).
                    d.flatten().any(|e| {
                        e.file_name().to_string_lossy().starts_with("shard=")
                            && std::fs::read_dir(e.path()).is_ok_and(|s| {
                                s.flatten()
                                    .any(|f| f.path().extension().is_some_and(|x| x == "parquet"))
                            })
                    })
                })
                .unwrap_or(false);
            // The shards' Parquet files only: a stage's side files (MCAP,
            // plots) may share the folder when its id is the table's name.
            if sharded {
                found.push((name, format!("{}{SHARD_GLOB}", path.display())));
            }
        } else if let Some(stem) = name.strip_suffix(".parquet") {
            found.push((stem.to_string(), path.display().to_string()));
        }
    }
    found.sort();
    if found.is_empty() {
        return Err(format!(
            "{}: no output tables found (run a pipeline first)",
            out_dir.display()
        ));
    }
    Ok(found)
}

/// Shows whole text cells and up to 100 rows when a result is printed,
/// unless the user set polars' own formatting variables.
pub fn configure_printing() {
    for (key, value) in [("POLARS_FMT_STR_LEN", "400"), ("POLARS_FMT_MAX_ROWS", "100")] {
        if std::env::var_os(key).is_none() {
            std::env::set_var(key, value);
        }
    }
}

/// Runs a SQL query over the tables of `out_dir`.
pub fn run(out_dir: &Path, sql: &str) -> Result<DataFrame, String> {
    let mut ctx = SQLContext::new();
    for (name, path) in tables(out_dir)? {
        let mut args = ScanArgsParquet::default();
        if shard_folder(&path).is_some() {
            args.hive_options = HiveOptions::new_enabled();
        }
        let lf = LazyFrame::scan_parquet(PlRefPath::new(path.as_str()), args).map_err(|e| format!("{path}: {e}"))?;
        ctx.register(&name, lf);
    }
    let lf = ctx.execute(sql).map_err(|e| format!("query: {e}"))?;
    lf.collect().map_err(|e| format!("query: {e}"))
}

/// Writes a result to `.parquet` or `.csv` (by extension), atomically.
pub fn write(df: &mut DataFrame, dest: &Path) -> Result<(), String> {
    let mut file = crate::tableio::AtomicFile::create(dest)?;
    match dest.extension().and_then(|e| e.to_str()) {
        Some("parquet") => {
            ParquetWriter::new(file.writer())
                .finish(df)
                .map_err(|e| format!("{}: {e}", dest.display()))?;
        }
        Some("csv") => {
            CsvWriter::new(file.writer())
                .finish(df)
                .map_err(|e| format!("{}: {e}", dest.display()))?;
        }
        _ => return Err(format!("{}: --out must end in .parquet or .csv", dest.display())),
    }
    file.commit()
}
