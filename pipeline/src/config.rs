//! Pipeline files as written: the raw TOML layer.
//!
//! A pipeline file has a `[pipeline]` table (name, out_dir, seed), a
//! `[sources]` table of named inputs and `[[stage]]` entries. This module
//! only parses and checks the file's own shape (unknown keys are errors,
//! syntax errors carry line and column); resolving references, kinds and
//! parameters is the planner's job (`plan.rs`), so stages never see raw TOML.
//!
//! Problems are [`StageError`]s of kind [`ErrorKind::Pipeline`]: `file` is
//! the pipeline file, `field` the key path at fault (`pipeline.out_dir`,
//! `sources.parts.format`, `stage.costs.inputs.robot`), `row` the line (of
//! the syntax error, or of the source or `[[stage]]` entry at fault).

use crate::error::{ErrorKind, StageError};
use schemars::JsonSchema;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use toml::Spanned;

/// The `[pipeline]` table.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PipelineSection {
    /// Name of the pipeline, recorded in the manifest.
    pub name: String,
    /// Output folder, relative to the pipeline file's folder.
    pub out_dir: String,
    /// Seed of every randomized algorithm in the run.
    #[serde(default)]
    pub seed: u64,
}

/// One entry of `[sources]`: a named input file or folder.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    /// File or folder, relative to the pipeline file's folder. Either `path`
    /// or `model` is given.
    #[serde(default)]
    pub path: Option<String>,
    /// Name of a model shipped with spindle (e.g. a robot: `viper_s650`).
    #[serde(default)]
    pub model: Option<String>,
    /// Format: csv, ndjson, parquet, toml, urdf, mcap, uff, txt. Inferred
    /// from the file extension when omitted.
    #[serde(default)]
    pub format: Option<String>,
}

/// One `[[stage]]` entry as written; its kind-specific parameters are kept
/// as a TOML table until the planner knows the kind.
#[derive(Debug, Clone)]
pub struct RawStage {
    /// 0-based position in the file, for messages.
    pub index: usize,
    /// 1-based line of the entry in the file.
    pub line: u64,
    /// Stage id (unique).
    pub id: String,
    /// Stage kind name.
    pub kind: String,
    /// Input name -> reference (source name, stage id or `stage.table`).
    pub inputs: BTreeMap<String, String>,
    /// Output table -> file stem, for renaming outputs (default: the table name).
    pub outputs: BTreeMap<String, String>,
    /// Everything else: the kind's parameters.
    pub params: toml::Table,
}

/// A whole pipeline file as written.
#[derive(Debug, Clone)]
pub struct RawPipeline {
    /// The `[pipeline]` table.
    pub pipeline: PipelineSection,
    /// The `[sources]` table.
    pub sources: BTreeMap<String, SourceSpec>,
    /// 1-based line of each source's entry.
    pub source_lines: BTreeMap<String, u64>,
    /// The `[[stage]]` entries in file order.
    pub stages: Vec<RawStage>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileShape {
    pipeline: PipelineSection,
    #[serde(default)]
    sources: BTreeMap<String, Spanned<SourceSpec>>,
    #[serde(default)]
    stage: Vec<Spanned<toml::Table>>,
}

/// A problem with the pipeline `file`: kind [`ErrorKind::Pipeline`], the
/// key path at fault, and the message (which names the file for people).
pub fn pipeline_error(file: &Path, field: Option<String>, message: String) -> StageError {
    let e = StageError::new(ErrorKind::Pipeline, message).file(file.display().to_string());
    match field {
        Some(f) => e.field(f),
        None => e,
    }
}

/// Parses a pipeline file's text. Every problem found is returned, each
/// with a message of one line starting with `file:` (and `line:column:`
/// for syntax errors).
pub fn parse(file: &Path, text: &str) -> Result<RawPipeline, Vec<StageError>> {
    let shape: FileShape = toml::from_str(text).map_err(|e| vec![toml_error(file, text, &e)])?;
    let mut errors = Vec::new();
    let mut stages = Vec::new();
    for (index, table) in shape.stage.into_iter().enumerate() {
        let line = line_column(text, table.span().start).0 as u64;
        match raw_stage(index, line, table.into_inner()) {
            Ok(stage) => stages.push(stage),
            Err((field, msg)) => {
                errors.push(pipeline_error(file, Some(field), format!("{}: {msg}", file.display())).row(line))
            }
        }
    }
    let source_lines = shape
        .sources
        .iter()
        .map(|(name, spec)| (name.clone(), line_column(text, spec.span().start).0 as u64))
        .collect();
    if errors.is_empty() {
        Ok(RawPipeline {
            pipeline: shape.pipeline,
            sources: shape.sources.into_iter().map(|(k, v)| (k, v.into_inner())).collect(),
            source_lines,
            stages,
        })
    } else {
        Err(errors)
    }
}

/// A TOML error of the pipeline file: the message of [`toml_error_line`],
/// the line as the row.
fn toml_error(file: &Path, text: &str, e: &toml::de::Error) -> StageError {
    let error = pipeline_error(file, None, toml_error_line(file, text, e));
    match e.span() {
        Some(span) => error.row(line_column(text, span.start).0 as u64),
        None => error,
    }
}

/// Formats a TOML error as `file:line:column: message`.
pub fn toml_error_line(file: &Path, text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim().replace('\n', " ");
    match e.span() {
        Some(span) => {
            let (line, column) = line_column(text, span.start);
            format!("{}:{line}:{column}: {message}", file.display())
        }
        None => format!("{}: {message}", file.display()),
    }
}

fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// A stage entry's problem: the key path at fault and the message without the file.
type EntryError = (String, String);

fn raw_stage(index: usize, line: u64, mut table: toml::Table) -> Result<RawStage, EntryError> {
    let position = format!("stage #{}", index + 1);
    let id =
        take_string(&mut table, "id").map_err(|e| (format!("stage.#{}.id", index + 1), format!("{position}: {e}")))?;
    let at = format!("stage '{id}'");
    let key = format!("stage.{id}");
    let kind = take_string(&mut table, "kind").map_err(|e| (format!("{key}.kind"), format!("{at}: {e}")))?;
    let inputs = string_map(&mut table, "inputs", &at, &key)?;
    let outputs = string_map(&mut table, "outputs", &at, &key)?;
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        return Err((
            format!("{key}.id"),
            format!("{at} field 'id': use letters, digits, '_' or '-' only"),
        ));
    }
    Ok(RawStage {
        index,
        line,
        id,
        kind,
        inputs,
        outputs,
        params: table,
    })
}

fn string_map(
    table: &mut toml::Table,
    key: &str,
    at: &str,
    stage_key: &str,
) -> Result<BTreeMap<String, String>, EntryError> {
    let mut map = BTreeMap::new();
    match table.remove(key) {
        None => {}
        Some(toml::Value::Table(t)) => {
            for (name, value) in t {
                match value {
                    toml::Value::String(s) => {
                        map.insert(name, s);
                    }
                    other => {
                        return Err((
                            format!("{stage_key}.{key}.{name}"),
                            format!(
                                "{at} field '{key}.{name}': expected a string, found {}",
                                other.type_str()
                            ),
                        ))
                    }
                }
            }
        }
        Some(other) => {
            return Err((
                format!("{stage_key}.{key}"),
                format!(
                    "{at} field '{key}': expected a table of name = \"...\", found {}",
                    other.type_str()
                ),
            ))
        }
    }
    Ok(map)
}

fn take_string(table: &mut toml::Table, key: &str) -> Result<String, String> {
    match table.remove(key) {
        Some(toml::Value::String(s)) => Ok(s),
        Some(other) => Err(format!("field '{key}': expected a string, found {}", other.type_str())),
        None => Err(format!("missing field '{key}'")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn syntax_error_names_line_and_column() {
        let text = "[pipeline]\nname = \"x\"\nout_dir = = \"o\"\n";
        let err = parse(Path::new("p.toml"), text).unwrap_err();
        assert_eq!(err.len(), 1);
        assert!(err[0].message.starts_with("p.toml:3:"), "{}", err[0]);
        assert_eq!(
            (err[0].kind, err[0].file.as_deref(), err[0].row),
            (ErrorKind::Pipeline, Some("p.toml"), Some(3))
        );
    }

    #[test]
    fn unknown_top_level_key_is_an_error() {
        let text = "[pipeline]\nname = \"x\"\nout_dir = \"o\"\ncolour = 1\n";
        let err = parse(Path::new("p.toml"), text).unwrap_err();
        assert!(err[0].message.contains("colour"), "{}", err[0]);
        assert_eq!(err[0].row, Some(4), "the line of the unknown key");
    }

    #[test]
    fn a_bad_stage_entry_names_its_key_and_line() {
        let text = "[pipeline]\nname = \"x\"\nout_dir = \"o\"\n\n[[stage]]\nid = \"f\"\nkind = \"frf\"\ninputs = { recordings = 3 }\n";
        let err = parse(Path::new("p.toml"), text).unwrap_err();
        assert_eq!(
            err[0].message,
            "p.toml: stage 'f' field 'inputs.recordings': expected a string, found integer"
        );
        assert_eq!(
            (err[0].kind, err[0].field.as_deref(), err[0].row),
            (ErrorKind::Pipeline, Some("stage.f.inputs.recordings"), Some(5))
        );
    }

    #[test]
    fn stage_entries_keep_parameters_apart() {
        let text = r#"
[pipeline]
name = "x"
out_dir = "o"
[[stage]]
id = "f"
kind = "deburr_forces"
inputs = { burrs = "b" }
extra = 3
"#;
        let p = parse(Path::new("p.toml"), text).unwrap();
        assert_eq!(p.stages[0].inputs["burrs"], "b");
        assert_eq!(p.stages[0].params["extra"].as_integer(), Some(3));
    }
}
