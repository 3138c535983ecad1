//! `spindle report`: one self-contained HTML page from the tables of a run.
//!
//! Tables are found as `spindle query` finds them (`<name>.parquet` or a
//! Hive-partitioned `<name>/shard=K/` folder), recognised by the schema name
//! in their Parquet metadata (`spindle.table`), so renamed outputs
//! (`cell_costs`) are read as what they are, and grouped into stages by the
//! run manifests. All reading goes through polars SQL over the files;
//! aggregates are computed by polars, and only the parts shown in detail
//! (the worst and a deterministic sample in large catalogs) are read row
//! by row. Sections appear for the stages the run has; optional tables and
//! columns (`pole_clusters`, `mac`, extra diagnostic columns) are shown
//! when present. Charts are inline SVG; the page loads nothing.

mod catalog;
mod diagnostics;
mod facts;
mod html;
mod modal;
mod svg;

use polars::prelude::*;
use polars::sql::SQLContext;
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What `spindle report` wrote.
#[derive(Debug, Clone)]
pub struct ReportSummary {
    /// The page's path.
    pub path: PathBuf,
    /// Its size in bytes.
    pub bytes: usize,
    /// Section keys, in page order.
    pub sections: Vec<String>,
}

/// Builds the report of `out_dir` and writes it to `dest` (default `OUT_DIR/report.html`), atomically.
pub fn run(out_dir: &Path, dest: Option<&Path>) -> Result<ReportSummary, String> {
    let (page, sections) = build(out_dir)?;
    let path = dest.map_or_else(|| out_dir.join("report.html"), Path::to_path_buf);
    crate::tableio::write_atomic(&path, page.as_bytes())?;
    Ok(ReportSummary {
        path,
        bytes: page.len(),
        sections,
    })
}

/// The page of `out_dir` and its section keys.
pub fn build(out_dir: &Path) -> Result<(String, Vec<String>), String> {
    let run = Run::open(out_dir)?;
    let mut sections: Vec<Section> = Vec::new();
    sections.extend(catalog::sections(&run)?);
    sections.extend(modal::sections(&run)?);
    sections.extend(facts::sections(&run)?);
    let nav: Vec<(String, String)> = sections.iter().map(|s| (s.key.clone(), s.title.clone())).collect();
    let bodies: Vec<String> = sections
        .iter()
        .map(|s| html::section(&s.key, &s.title, &s.body))
        .collect();
    let title = format!("spindle report: {}", run.name());
    Ok((
        html::page(&title, &nav, &bodies),
        sections.into_iter().map(|s| s.key).collect(),
    ))
}

/// One section of the page.
struct Section {
    key: String,
    title: String,
    body: String,
}

/// One output table of the run.
#[derive(Debug, Clone)]
struct TableInfo {
    /// Name it is registered under (the file stem).
    stem: String,
    /// Schema name from the Parquet metadata (the stem when absent).
    schema: String,
    /// Top-level column names.
    columns: Vec<String>,
}

/// A stage of the run, from the manifests.
#[derive(Debug, Clone)]
struct StageInfo {
    id: String,
    kind: String,
    /// Output table stems.
    tables: Vec<String>,
    /// Side files, relative to the out_dir.
    files: Vec<String>,
}

/// A run's output folder, opened for reading.
struct Run {
    out_dir: PathBuf,
    tables: Vec<TableInfo>,
    stages: Vec<StageInfo>,
    manifests: Vec<(String, serde_json::Value)>,
    ctx: RefCell<SQLContext>,
}

impl Run {
    fn open(out_dir: &Path) -> Result<Self, String> {
        if !out_dir.is_dir() {
            return Err(format!("{}: not a folder (give a run's out_dir)", out_dir.display()));
        }
        let ctx = SQLContext::new();
        let mut tables = Vec::new();
        for (stem, path) in crate::query::tables(out_dir)? {
            let (schema, columns) = table_meta(&path)?;
            ctx.register(&stem, scan(&path)?);
            tables.push(TableInfo {
                schema: schema.unwrap_or_else(|| stem.clone()),
                stem,
                columns,
            });
        }
        let manifests = read_manifests(out_dir)?;
        let stages = stages_of(&manifests);
        Ok(Self {
            out_dir: out_dir.to_path_buf(),
            tables,
            stages,
            manifests,
            ctx: RefCell::new(ctx),
        })
    }

    /// The pipeline's name (from a manifest, else the folder's name).
    fn name(&self) -> String {
        self.manifests
            .iter()
            .find_map(|(_, m)| m["pipeline"]["name"].as_str().map(str::to_string))
            .unwrap_or_else(|| {
                self.out_dir.file_name().map_or_else(
                    || self.out_dir.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                )
            })
    }

    /// Tables of a schema, in stem order.
    fn of_schema(&self, schema: &str) -> Vec<&TableInfo> {
        self.tables.iter().filter(|t| t.schema == schema).collect()
    }

    /// The stage that wrote a table, when a manifest says.
    fn stage_of(&self, stem: &str) -> Option<&StageInfo> {
        self.stages.iter().find(|s| s.tables.iter().any(|t| t == stem))
    }

    /// A table of `schema` written by the same stage as `stem`; without a
    /// manifest naming the stage, the run's only table of that schema.
    fn sibling(&self, stem: &str, schema: &str) -> Option<&TableInfo> {
        match self.stage_of(stem) {
            Some(stage) => self
                .tables
                .iter()
                .find(|t| t.schema == schema && stage.tables.contains(&t.stem)),
            None => match self.of_schema(schema).as_slice() {
                [only] => Some(only),
                _ => None,
            },
        }
    }

    /// The inputs of `stage` as the pipeline file named in the manifest
    /// declares them (input name -> `stage` or `stage.table`); None when the
    /// file is not readable here or has no such stage.
    fn declared_inputs(&self, stage: &str) -> Option<BTreeMap<String, String>> {
        let file = self
            .manifests
            .iter()
            .find_map(|(_, m)| m["pipeline"]["file"].as_str().map(str::to_string))?;
        let doc: toml::Table = std::fs::read_to_string(file).ok()?.parse().ok()?;
        let declared = doc
            .get("stage")?
            .as_array()?
            .iter()
            .find(|s| s.get("id").and_then(|v| v.as_str()) == Some(stage))?;
        let inputs = declared
            .get("inputs")
            .and_then(|i| i.as_table())
            .cloned()
            .unwrap_or_default();
        Some(
            inputs
                .into_iter()
                .filter_map(|(k, v)| v.as_str().map(|v| (k, v.split('.').next().unwrap_or(v).to_string())))
                .collect(),
        )
    }

    /// Registers one more Parquet file or Hive-partitioned folder under `name`.
    fn register(&self, name: &str, path: &Path) -> Result<(), String> {
        let mut p = path.display().to_string();
        if path.is_dir() && !p.ends_with('/') {
            p.push('/');
        }
        let lf = scan(&p)?;
        self.ctx.borrow_mut().register(name, lf);
        Ok(())
    }

    /// Runs a query over the run's tables.
    fn query(&self, sql: &str) -> Result<DataFrame, String> {
        let lf = self
            .ctx
            .borrow_mut()
            .execute(sql)
            .map_err(|e| format!("report query {sql}: {e}"))?;
        // The streaming engine keeps memory to the aggregates over catalog-sized
        // tables; a query has one sink, so its result is a single frame.
        lf.collect_with_engine(Engine::Streaming)
            .map(|r| r.unwrap_single())
            .map_err(|e| format!("report query {sql}: {e}"))
    }
}

/// A lazy scan of a Parquet file, or with Hive partitions of a folder ending
/// in `/` or of the shards' files of a sharded table (`spindle query`'s glob).
fn scan(path: &str) -> Result<LazyFrame, String> {
    let mut args = ScanArgsParquet::default();
    if path.ends_with('/') || crate::query::shard_folder(path).is_some() {
        args.hive_options = HiveOptions::new_enabled();
    }
    LazyFrame::scan_parquet(PlRefPath::new(path), args).map_err(|e| format!("{path}: {e}"))
}

/// A SQL identifier (table or column name), quoted.
fn ident(name: &str) -> String {
    format!("\"{}\"", name.replace('"', "\"\""))
}

/// A SQL string literal.
fn lit_str(s: &str) -> String {
    format!("'{}'", s.replace('\'', "''"))
}

/// A SQL list of string literals, for `IN (...)`.
fn in_list<S: AsRef<str>>(values: &[S]) -> String {
    let items: Vec<String> = values.iter().map(|v| lit_str(v.as_ref())).collect();
    format!("({})", items.join(", "))
}

/// A column as text ("" for missing values).
fn strs(df: &DataFrame, name: &str) -> Result<Vec<String>, String> {
    let c = df
        .column(name)
        .map_err(|e| e.to_string())?
        .cast(&DataType::String)
        .map_err(|e| e.to_string())?;
    let s = c.str().map_err(|e| e.to_string())?;
    Ok(s.iter().map(|v| v.unwrap_or("").to_string()).collect())
}

/// A column as numbers (None for missing values).
fn nums(df: &DataFrame, name: &str) -> Result<Vec<Option<f64>>, String> {
    let c = df
        .column(name)
        .map_err(|e| e.to_string())?
        .cast(&DataType::Float64)
        .map_err(|e| e.to_string())?;
    let f = c.f64().map_err(|e| e.to_string())?;
    Ok(f.iter().collect())
}

/// Every column of a frame as text rows (for generic tables of optional data).
fn text_rows(df: &DataFrame) -> Result<(Vec<String>, Vec<Vec<String>>), String> {
    let names: Vec<String> = df.get_column_names().iter().map(|n| n.to_string()).collect();
    let mut columns = Vec::new();
    for n in &names {
        let c = df.column(n).map_err(|e| e.to_string())?;
        let text = match c.dtype() {
            dt if dt.is_nested() => (0..df.height())
                .map(|i| c.get(i).map(|v| v.to_string()).unwrap_or_default())
                .collect(),
            DataType::Float64 | DataType::Float32 => nums(df, n)?
                .into_iter()
                .map(|v| v.map(svg::num).unwrap_or_default())
                .collect(),
            _ => strs(df, n)?,
        };
        columns.push(text);
    }
    let rows = (0..df.height())
        .map(|i| columns.iter().map(|c| html::esc(&c[i])).collect())
        .collect();
    Ok((names, rows))
}

/// The schema name and top-level columns of a table file (or of the first file of a sharded table).
fn table_meta(path: &str) -> Result<(Option<String>, Vec<String>), String> {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    let shards = |folder: &str| -> Result<PathBuf, String> {
        let mut files = Vec::new();
        if let Some(dir) = folder.strip_suffix('/') {
            crate::data::collect_files(Path::new(dir), &mut files).map_err(|e| format!("{dir}: {e}"))?;
        } else {
            // Only what the glob reads: the shards' own Parquet files, not side files beside them.
            files = std::fs::read_dir(folder)
                .map_err(|e| format!("{folder}: {e}"))?
                .flatten()
                .filter(|e| e.file_name().to_string_lossy().starts_with("shard="))
                .filter_map(|e| std::fs::read_dir(e.path()).ok())
                .flat_map(|d| d.flatten().map(|f| f.path()).collect::<Vec<_>>())
                .collect();
        }
        files.retain(|f| f.extension().is_some_and(|e| e == "parquet"));
        files.sort();
        files
            .into_iter()
            .next()
            .ok_or_else(|| format!("{path}: no Parquet files in the shard folders"))
    };
    let file = if path.ends_with('/') {
        shards(path)?
    } else if let Some(folder) = crate::query::shard_folder(path) {
        shards(folder)?
    } else {
        PathBuf::from(path)
    };
    let f = std::fs::File::open(&file).map_err(|e| format!("{}: {e}", file.display()))?;
    let reader = SerializedFileReader::new(f).map_err(|e| format!("{}: not a Parquet file: {e}", file.display()))?;
    let meta = reader.metadata().file_metadata();
    let schema = meta
        .key_value_metadata()
        .and_then(|kv| kv.iter().find(|k| k.key == "spindle.table"))
        .and_then(|k| k.value.clone());
    let columns = meta
        .schema_descr()
        .root_schema()
        .get_fields()
        .iter()
        .map(|f| f.name().to_string())
        .collect();
    Ok((schema, columns))
}

/// `manifest.json` and `manifest-shard-K-of-N.json`, by file name.
fn read_manifests(out_dir: &Path) -> Result<Vec<(String, serde_json::Value)>, String> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(out_dir)
        .map_err(|e| format!("{}: {e}", out_dir.display()))?
        .flatten()
    {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name == "manifest.json" || (name.starts_with("manifest-shard-") && name.ends_with(".json")) {
            let text = std::fs::read_to_string(entry.path()).map_err(|e| format!("{}: {e}", entry.path().display()))?;
            let value: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| format!("{}: not a run manifest: {e}", entry.path().display()))?;
            found.push((name, value));
        }
    }
    found.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(found)
}

/// The stages of the manifests (shards merged by stage id), with their tables and side files.
fn stages_of(manifests: &[(String, serde_json::Value)]) -> Vec<StageInfo> {
    let mut stages: Vec<StageInfo> = Vec::new();
    for (_, m) in manifests {
        for s in m["stages"].as_array().into_iter().flatten() {
            let id = s["id"].as_str().unwrap_or_default().to_string();
            let index = match stages.iter().position(|x| x.id == id) {
                Some(i) => i,
                None => {
                    stages.push(StageInfo {
                        id: id.clone(),
                        kind: s["kind"].as_str().unwrap_or_default().to_string(),
                        tables: Vec::new(),
                        files: Vec::new(),
                    });
                    stages.len() - 1
                }
            };
            for out in s["outputs"].as_array().into_iter().flatten().filter_map(|o| o.as_str()) {
                let stage = &mut stages[index];
                if let Some(stem) = out.strip_suffix(".parquet").filter(|s| !s.contains('/')) {
                    push_new(&mut stage.tables, stem);
                } else if out.ends_with(".parquet") && out.contains("/shard=") {
                    push_new(&mut stage.tables, out.split('/').next().unwrap_or_default());
                } else {
                    push_new(&mut stage.files, out);
                }
            }
        }
    }
    stages
}

fn push_new(list: &mut Vec<String>, value: &str) {
    if !list.iter().any(|v| v == value) {
        list.push(value.to_string());
    }
}
