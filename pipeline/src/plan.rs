//! The planner: a raw pipeline file becomes a resolved, checked plan.
//!
//! Paths are resolved against the pipeline file's folder, parameters are
//! parsed by their kind (defaults filled in), inputs are typed and wired,
//! and the stages are put in dependency order. Every problem is collected
//! and reported at once, each naming the stage and field: a
//! [`StageError`] of kind pipeline with the file, the key path and the line
//! of the entry at fault ([`config`]).

mod shard;
#[cfg(test)]
mod tests;
mod wiring;

use crate::config::{self, pipeline_error, RawPipeline};
use crate::error::StageError;
use crate::registry::{self, DataKind, StageKind};
pub use shard::{describe_shards, shard_scopes, Scope};
use spindle_schemas::TableDef;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use wiring::{check_kind, infer_format, order, resolve_ref};

/// A source, resolved.
#[derive(Debug, Clone)]
pub struct Source {
    /// Source name.
    pub name: String,
    /// Resolved path, when the source is a file or folder.
    pub path: Option<PathBuf>,
    /// Shipped model name, when the source names one.
    pub model: Option<String>,
    /// Format (given or inferred).
    pub format: String,
}

/// Where a stage input comes from.
#[derive(Debug, Clone)]
pub enum InputRef {
    /// A named source.
    Source(String),
    /// An output table of an earlier stage.
    Stage {
        /// Producing stage id.
        stage: String,
        /// Its table.
        table: &'static TableDef,
    },
}

/// One output of a planned stage.
#[derive(Debug, Clone)]
pub struct Output {
    /// Table definition.
    pub def: &'static TableDef,
    /// File stem under out_dir (the table name unless renamed).
    pub stem: String,
}

/// A stage, resolved.
#[derive(Clone)]
pub struct PlannedStage {
    /// Stage id.
    pub id: String,
    /// Its kind.
    pub kind: &'static dyn StageKind,
    /// Canonical parameters.
    pub params: serde_json::Value,
    /// Stage seed (from the pipeline seed and the stage id).
    pub seed: u64,
    /// Wired inputs by name, with the data kind each expects.
    pub inputs: BTreeMap<String, (InputRef, DataKind)>,
    /// Outputs in the kind's order.
    pub outputs: Vec<Output>,
}

/// A whole resolved pipeline.
#[derive(Clone)]
pub struct Plan {
    /// The pipeline file.
    pub file: PathBuf,
    /// Pipeline name.
    pub name: String,
    /// Resolved output folder.
    pub out_dir: PathBuf,
    /// Pipeline seed.
    pub seed: u64,
    /// Hash of the pipeline file's bytes.
    pub pipeline_hash: String,
    /// Sources by name.
    pub sources: BTreeMap<String, Source>,
    /// Stages in execution order.
    pub stages: Vec<PlannedStage>,
}

/// Reads, parses and plans a pipeline file. Every problem is returned.
pub fn load(file: &Path) -> Result<Plan, Vec<StageError>> {
    let bytes = std::fs::read(file).map_err(|e| {
        vec![
            StageError::io(format!("{}: cannot read pipeline file: {e}", file.display()))
                .file(file.display().to_string()),
        ]
    })?;
    let text = String::from_utf8(bytes.clone()).map_err(|_| {
        vec![pipeline_error(
            file,
            None,
            format!("{}: not UTF-8 text", file.display()),
        )]
    })?;
    let raw = config::parse(file, &text)?;
    let base = file.parent().map(Path::to_path_buf).unwrap_or_default();
    plan(
        file,
        &base,
        raw,
        blake3::hash(&bytes).to_hex().to_string(),
        &registry::kinds(),
    )
}

fn plan(
    file: &Path,
    base: &Path,
    raw: RawPipeline,
    pipeline_hash: String,
    registry: &[&'static dyn StageKind],
) -> Result<Plan, Vec<StageError>> {
    let lookup = |name: &str| registry.iter().copied().find(|k| k.name() == name);
    let mut errors = Vec::new();
    let f = file.display().to_string();
    // An error at key path `field` of the entry on `line`.
    let at_line = |line: u64, field: String, message: String| pipeline_error(file, Some(field), message).row(line);

    let mut sources = BTreeMap::new();
    for (name, spec) in &raw.sources {
        let line = raw.source_lines.get(name).copied().unwrap_or_default();
        let key = format!("sources.{name}");
        match (&spec.path, &spec.model) {
            (Some(p), None) => {
                let path = base.join(p);
                let format = spec.format.clone().or_else(|| infer_format(&path));
                match format {
                    None => errors.push(at_line(line, format!("{key}.format"), format!(
                        "{f}: source '{name}' field 'format': cannot infer the format of '{p}'; give format = \"csv\" | \"ndjson\" | \"parquet\" | \"toml\" | \"urdf\" | \"mcap\" | \"uff\" | \"txt\""
                    ))),
                    Some(format) => {
                        if !path.exists() {
                            errors.push(at_line(
                                line,
                                format!("{key}.path"),
                                format!("{f}: source '{name}': file not found: {}", path.display()),
                            ));
                        }
                        sources.insert(name.clone(), Source { name: name.clone(), path: Some(path), model: None, format });
                    }
                }
            }
            (None, Some(m)) => {
                sources.insert(
                    name.clone(),
                    Source {
                        name: name.clone(),
                        path: None,
                        model: Some(m.clone()),
                        format: "model".into(),
                    },
                );
            }
            _ => errors.push(at_line(
                line,
                key,
                format!("{f}: source '{name}': give exactly one of 'path' or 'model'"),
            )),
        }
    }

    let mut ids = BTreeSet::new();
    for s in &raw.stages {
        let key = format!("stage.{}.id", s.id);
        if !ids.insert(s.id.clone()) {
            errors.push(at_line(
                s.line,
                key.clone(),
                format!("{f}: stage '{}' field 'id': duplicate stage id", s.id),
            ));
        }
        if raw.sources.contains_key(&s.id) {
            errors.push(at_line(
                s.line,
                key,
                format!("{f}: stage '{}' field 'id': a source has the same name", s.id),
            ));
        }
    }
    let kinds_by_id: BTreeMap<&str, &'static dyn StageKind> = raw
        .stages
        .iter()
        .filter_map(|s| lookup(&s.kind).map(|k| (s.id.as_str(), k)))
        .collect();

    let mut planned = Vec::new();
    let mut written: BTreeMap<String, String> = BTreeMap::new();
    for s in &raw.stages {
        let at = format!("{f}: stage '{}'", s.id);
        let err = |key: &str, message: String| at_line(s.line, format!("stage.{}.{key}", s.id), message);
        let Some(kind) = lookup(&s.kind) else {
            let valid: Vec<_> = registry.iter().map(|k| k.name()).collect();
            errors.push(err(
                "kind",
                format!(
                    "{at} field 'kind': unknown kind '{}'; valid kinds: {}",
                    s.kind,
                    valid.join(", ")
                ),
            ));
            continue;
        };
        let checked = match crate::registry::renamed_param(&s.params) {
            Some(renamed) => Err(renamed),
            None => kind.check_params(&s.params),
        };
        let params = match checked {
            Ok(p) => p,
            Err(e) => {
                // The parameter's own key when the kind names one.
                let message = format!("{at}: parameters of kind '{}': {e}", kind.name());
                errors.push(match &e.field {
                    Some(key) => err(key, message),
                    None => pipeline_error(file, Some(format!("stage.{}", s.id)), message).row(s.line),
                });
                serde_json::Value::Null
            }
        };
        let mut inputs = BTreeMap::new();
        for name in s.inputs.keys() {
            if !kind.inputs().iter().any(|i| i.name == name) {
                let names: Vec<_> = kind.inputs().iter().map(|i| i.name).collect();
                errors.push(err(
                    &format!("inputs.{name}"),
                    format!(
                        "{at} field 'inputs.{name}': kind '{}' has no input '{name}'; its inputs: {}",
                        kind.name(),
                        names.join(", ")
                    ),
                ));
            }
        }
        for spec in kind.inputs() {
            let Some(reference) = s.inputs.get(spec.name) else {
                if !spec.optional {
                    errors.push(err(
                        &format!("inputs.{}", spec.name),
                        format!(
                            "{at} field 'inputs.{}': required input missing ({})",
                            spec.name,
                            spec.data.describe()
                        ),
                    ));
                }
                continue;
            };
            let key = format!("inputs.{}", spec.name);
            let field = format!("{at} field '{key}'");
            match resolve_ref(reference, &sources, &raw.sources, &kinds_by_id) {
                Err(e) => errors.push(err(&key, format!("{field}: {e}"))),
                Ok(r) => match check_kind(&r, spec.data, &sources) {
                    Ok(()) => {
                        inputs.insert(spec.name.to_string(), (r, spec.data));
                    }
                    Err(e) => errors.push(err(&key, format!("{field}: {e}"))),
                },
            }
        }
        let mut outputs = Vec::new();
        for table in kind.outputs() {
            let def = spindle_schemas::table(table).expect("stage outputs are defined in schemas/");
            let stem = s.outputs.get(*table).cloned().unwrap_or_else(|| table.to_string());
            if stem == "errors" || stem == "manifest" {
                errors.push(err(
                    "outputs",
                    format!("{at} field 'outputs': '{stem}' is reserved for the run's own files"),
                ));
            }
            if let Some(other) = written.insert(stem.clone(), s.id.clone()) {
                errors.push(err("outputs", format!(
                    "{at} field 'outputs': stage '{other}' also writes '{stem}'; rename one with outputs = {{ {table} = \"new_name\" }}"
                )));
            }
            outputs.push(Output { def, stem });
        }
        for name in s.outputs.keys() {
            if !kind.outputs().contains(&name.as_str()) {
                errors.push(err(
                    &format!("outputs.{name}"),
                    format!(
                        "{at} field 'outputs.{name}': kind '{}' writes no table '{name}'; it writes: {}",
                        kind.name(),
                        kind.outputs().join(", ")
                    ),
                ));
            }
        }
        planned.push(PlannedStage {
            id: s.id.clone(),
            kind,
            params,
            seed: stage_seed(raw.pipeline.seed, &s.id),
            inputs,
            outputs,
        });
    }

    if !errors.is_empty() {
        return Err(errors);
    }
    let ordered = match order(&planned) {
        Ok(o) => o,
        Err(e) => {
            errors.push(pipeline_error(file, Some("stage".into()), format!("{f}: {e}")));
            Vec::new()
        }
    };
    if errors.is_empty() {
        Ok(Plan {
            file: file.to_path_buf(),
            name: raw.pipeline.name,
            out_dir: base.join(&raw.pipeline.out_dir),
            seed: raw.pipeline.seed,
            pipeline_hash,
            sources,
            stages: ordered,
        })
    } else {
        Err(errors)
    }
}

/// The seed of one stage: the pipeline seed mixed with the stage id.
pub fn stage_seed(seed: u64, id: &str) -> u64 {
    let h = blake3::Hasher::new()
        .update(&seed.to_le_bytes())
        .update(id.as_bytes())
        .finalize();
    u64::from_le_bytes(h.as_bytes()[..8].try_into().expect("8 bytes"))
}
