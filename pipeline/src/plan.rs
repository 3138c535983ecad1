//! The planner: a raw pipeline file becomes a resolved, checked plan.
//!
//! Paths are resolved against the pipeline file's folder, parameters are
//! parsed by their kind (defaults filled in), inputs are typed and wired,
//! and the stages are put in dependency order. Every problem is collected
//! and reported at once, each naming the stage and field: a
//! [`StageError`] of kind pipeline with the file, the key path and the line
//! of the entry at fault ([`config`]).

use crate::config::{self, pipeline_error, RawPipeline};
use crate::error::StageError;
use crate::registry::{self, DataKind, Sharding, StageKind};
use crate::tableio;
use spindle_schemas::TableDef;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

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

fn infer_format(path: &Path) -> Option<String> {
    if path.is_dir() {
        let mut files = Vec::new();
        crate::data::collect_files(path, &mut files).ok()?;
        let formats: BTreeSet<_> = files.iter().filter_map(|p| tableio::format_of(p)).collect();
        if formats.len() == 1 {
            return formats.into_iter().next().map(str::to_string);
        }
        return None;
    }
    tableio::format_of(path).map(str::to_string)
}

fn resolve_ref(
    reference: &str,
    sources: &BTreeMap<String, Source>,
    raw_sources: &BTreeMap<String, config::SourceSpec>,
    kinds_by_id: &BTreeMap<&str, &'static dyn StageKind>,
) -> Result<InputRef, String> {
    if sources.contains_key(reference) || raw_sources.contains_key(reference) {
        return Ok(InputRef::Source(reference.to_string()));
    }
    let (stage, table) = match reference.split_once('.') {
        Some((s, t)) => (s, Some(t)),
        None => (reference, None),
    };
    let Some(kind) = kinds_by_id.get(stage) else {
        return Err(format!("'{reference}' is neither a source nor a stage"));
    };
    let table = match table {
        Some(t) => *kind.outputs().iter().find(|o| **o == t).ok_or_else(|| {
            format!(
                "stage '{stage}' writes no table '{t}'; it writes: {}",
                kind.outputs().join(", ")
            )
        })?,
        None if kind.outputs().len() == 1 => kind.outputs()[0],
        None => {
            return Err(format!(
                "stage '{stage}' writes several tables; name one: {}",
                kind.outputs()
                    .iter()
                    .map(|o| format!("'{stage}.{o}'"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        }
    };
    Ok(InputRef::Stage {
        stage: stage.to_string(),
        table: spindle_schemas::table(table).expect("defined table"),
    })
}

fn check_kind(r: &InputRef, expected: DataKind, sources: &BTreeMap<String, Source>) -> Result<(), String> {
    match r {
        InputRef::Stage { stage, table } => match expected {
            DataKind::Table(t) if t == table.name => Ok(()),
            _ => Err(format!(
                "stage '{stage}' gives table '{}', expected {}",
                table.name,
                expected.describe()
            )),
        },
        InputRef::Source(name) => {
            let Some(source) = sources.get(name) else { return Ok(()) };
            if source.model.is_some() {
                return match expected {
                    DataKind::Robot => Ok(()),
                    _ => Err(format!(
                        "source '{name}' names a shipped model, expected {}",
                        expected.describe()
                    )),
                };
            }
            if expected.formats().contains(&source.format.as_str()) {
                Ok(())
            } else {
                Err(format!(
                    "source '{name}' has format '{}', expected {} ({})",
                    source.format,
                    expected.describe(),
                    expected.formats().join(", ")
                ))
            }
        }
    }
}

/// Topological order, stable in file order; an error names a cycle.
fn order(stages: &[PlannedStage]) -> Result<Vec<PlannedStage>, String> {
    let deps = |s: &PlannedStage| -> Vec<String> {
        s.inputs
            .values()
            .filter_map(|(r, _)| match r {
                InputRef::Stage { stage, .. } => Some(stage.clone()),
                InputRef::Source(_) => None,
            })
            .collect()
    };
    let mut done: BTreeSet<String> = BTreeSet::new();
    let mut out = Vec::new();
    while out.len() < stages.len() {
        let next = stages
            .iter()
            .find(|s| !done.contains(&s.id) && deps(s).iter().all(|d| done.contains(d)));
        match next {
            Some(s) => {
                done.insert(s.id.clone());
                out.push(s.clone());
            }
            None => {
                let remaining: Vec<&PlannedStage> = stages.iter().filter(|s| !done.contains(&s.id)).collect();
                return Err(format!("stages form a cycle: {}", describe_cycle(&remaining, &deps)));
            }
        }
    }
    Ok(out)
}

fn describe_cycle(remaining: &[&PlannedStage], deps: &dyn Fn(&PlannedStage) -> Vec<String>) -> String {
    let mut path = vec![remaining[0].id.clone()];
    loop {
        let current = remaining.iter().find(|s| s.id == *path.last().unwrap()).unwrap();
        let next = deps(current)
            .into_iter()
            .find(|d| remaining.iter().any(|s| &s.id == d))
            .unwrap();
        if let Some(pos) = path.iter().position(|p| *p == next) {
            let mut cycle: Vec<String> = path[pos..].to_vec();
            cycle.push(next);
            cycle.reverse();
            return cycle.join(" -> ");
        }
        path.push(next);
    }
}

/// How a sharded run treats one stage.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Scope {
    /// Its items split across the shards: each shard computes its own.
    Split,
    /// Computed in full in every shard because a later input needs all of
    /// its rows; each shard still writes only its own items, so the union
    /// of the shards equals the single run.
    Full {
        /// Why, one entry per reading input: `stage.input reads it whole`,
        /// or `stage.input (in full)` for an input of a stage computed in full.
        needed_by: Vec<String>,
    },
}

impl Scope {
    /// Whether the stage is computed in full in every shard.
    pub fn is_full(&self) -> bool {
        matches!(self, Scope::Full { .. })
    }
}

/// The scope of every stage of a sharded run, in plan order. A stage is
/// computed in full when an input reads its table whole, or when a stage
/// computed in full reads it at all (it needs every row). Refused, with one
/// line per reading input, when such a stage is per-part work too costly to
/// repeat in every shard.
pub fn shard_scopes(plan: &Plan) -> Result<Vec<Scope>, Vec<String>> {
    let n = plan.stages.len();
    let mut scopes = vec![Scope::Split; n];
    // The whole-table inputs that make each stage full: (reader, input, table).
    let mut roots: Vec<BTreeSet<(String, String, String)>> = vec![BTreeSet::new(); n];
    for i in (0..n).rev() {
        let producer = &plan.stages[i];
        let mut needed_by = Vec::new();
        for (j, reader) in plan.stages.iter().enumerate().skip(i + 1) {
            for (name, (r, _)) in &reader.inputs {
                let InputRef::Stage { stage, table } = r else { continue };
                if *stage != producer.id {
                    continue;
                }
                let whole = reader
                    .kind
                    .inputs()
                    .iter()
                    .any(|spec| spec.name == name && spec.shard == Sharding::Whole);
                if whole {
                    roots[i].insert((reader.id.clone(), name.clone(), table.name.to_string()));
                    needed_by.push(format!("{}.{name} reads it whole", reader.id));
                } else if scopes[j].is_full() {
                    let inherited = roots[j].clone();
                    roots[i].extend(inherited);
                    needed_by.push(format!("{}.{name} (in full)", reader.id));
                }
            }
        }
        if !needed_by.is_empty() {
            scopes[i] = Scope::Full { needed_by };
        }
    }
    let f = plan.file.display();
    let mut errors = Vec::new();
    for (i, stage) in plan.stages.iter().enumerate() {
        if !scopes[i].is_full() || stage.kind.cheap_to_replicate() {
            continue;
        }
        for (reader, input, table) in &roots[i] {
            errors.push(format!(
                "{f}: stage '{reader}' input '{input}' reads table '{table}' whole, so every shard would have to compute stage '{}' (kind '{}') in full, and that per-part work is not repeated in every shard; run '{}' in a pipeline of its own without --shard and give its output to this one as a source, or run this pipeline without --shard",
                stage.id,
                stage.kind.name(),
                stage.id
            ));
        }
    }
    if errors.is_empty() {
        Ok(scopes)
    } else {
        Err(errors)
    }
}

/// What each shard computes in full and what it splits, for `spindle validate --shard`.
pub fn describe_shards(plan: &Plan, scopes: &[Scope], index: u32, count: u32) -> String {
    let mut text = format!(
        "shard {index}/{count}: sources are read whole by every shard; items go to shards by a hash of their id\n"
    );
    let width = plan.stages.iter().map(|s| s.id.len()).max().unwrap_or(0);
    let kind_width = plan.stages.iter().map(|s| s.kind.name().len()).max().unwrap_or(0);
    for (stage, scope) in plan.stages.iter().zip(scopes) {
        let what = match scope {
            Scope::Split => "split: this shard computes and writes its own items".to_string(),
            Scope::Full { needed_by } => format!(
                "in full in every shard ({}); writes its own items",
                needed_by.join(", ")
            ),
        };
        text.push_str(&format!(
            "  {:<width$}  {:<kind_width$}  {what}\n",
            stage.id,
            stage.kind.name()
        ));
    }
    text.push_str(&format!(
        "outputs: <table>/shard={index}/part-0.parquet, manifest-shard-{index}-of-{count}.json\n"
    ));
    text
}

/// The seed of one stage: the pipeline seed mixed with the stage id.
pub fn stage_seed(seed: u64, id: &str) -> u64 {
    let h = blake3::Hasher::new()
        .update(&seed.to_le_bytes())
        .update(id.as_bytes())
        .finalize();
    u64::from_le_bytes(h.as_bytes()[..8].try_into().expect("8 bytes"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::ErrorKind;
    use crate::registry::{InputSpec, PrepareContext, PreparedStage, Sharding};

    /// A test kind reading and writing the `errors` table, so stages can be
    /// wired in any shape (cycles too): `relay` reads its input `x` per
    /// item, `gather` its input `all` whole; `cheap` says whether shards may
    /// repeat it.
    struct Fake {
        name: &'static str,
        inputs: &'static [InputSpec],
        cheap: bool,
    }

    const fn input(name: &'static str, shard: Sharding) -> InputSpec {
        InputSpec {
            name,
            data: DataKind::Table("errors"),
            optional: false,
            doc: "anything",
            shard,
        }
    }

    const fn fake(name: &'static str, inputs: &'static [InputSpec], cheap: bool) -> Fake {
        Fake { name, inputs, cheap }
    }

    static PER_ITEM: [InputSpec; 1] = [input("x", Sharding::PerItem)];
    static WHOLE: [InputSpec; 1] = [input("all", Sharding::Whole)];
    static FAKES: [Fake; 4] = [
        fake("relay", &PER_ITEM, false),
        fake("cheap_relay", &PER_ITEM, true),
        fake("gather", &WHOLE, false),
        fake("cheap_gather", &WHOLE, true),
    ];

    impl StageKind for Fake {
        fn name(&self) -> &'static str {
            self.name
        }
        fn summary(&self) -> &'static str {
            "test kind"
        }
        fn inputs(&self) -> &'static [InputSpec] {
            self.inputs
        }
        fn outputs(&self) -> &'static [&'static str] {
            &["errors"]
        }
        fn params_schema(&self) -> serde_json::Value {
            serde_json::Value::Null
        }
        fn check_params(&self, _raw: &toml::Table) -> crate::error::StageResult<serde_json::Value> {
            Ok(serde_json::Value::Null)
        }
        fn prepare(&self, _ctx: &PrepareContext) -> crate::error::StageResult<Box<dyn PreparedStage>> {
            Err("not run in tests".into())
        }
        fn cheap_to_replicate(&self) -> bool {
            self.cheap
        }
    }

    fn plan_text(text: &str) -> Result<Plan, Vec<StageError>> {
        let file = Path::new("p.toml");
        let raw = config::parse(file, text)?;
        let kinds: Vec<&'static dyn StageKind> = FAKES.iter().map(|k| k as &'static dyn StageKind).collect();
        plan(file, Path::new("."), raw, String::new(), &kinds)
    }

    /// a -> b (kind `relay`) -> c (kind `reader`, reading b whole), and d
    /// (kind `relay`) reading b per item.
    fn chain(relay: &str, reader: &str) -> Plan {
        let text = format!(
            r#"
[pipeline]
name = "c"
out_dir = "o"
[sources]
s = {{ path = "Cargo.toml", format = "parquet" }}
[[stage]]
id = "a"
kind = "{relay}"
inputs = {{ x = "s" }}
outputs = {{ errors = "ea" }}
[[stage]]
id = "b"
kind = "{relay}"
inputs = {{ x = "a" }}
outputs = {{ errors = "eb" }}
[[stage]]
id = "c"
kind = "{reader}"
inputs = {{ all = "b" }}
outputs = {{ errors = "ec" }}
[[stage]]
id = "d"
kind = "{relay}"
inputs = {{ x = "b" }}
outputs = {{ errors = "ed" }}
"#
        );
        plan_text(&text).expect("plans")
    }

    #[test]
    fn a_table_read_whole_is_computed_in_full_with_its_upstream() {
        let plan = chain("relay", "gather");
        let refused = shard_scopes(&plan).expect_err("relay is per-part work");
        assert_eq!(refused.len(), 2, "b and a, each named with the input: {refused:?}");
        assert!(
            refused
                .iter()
                .all(|e| e.contains("stage 'c' input 'all' reads table 'errors' whole")),
            "{refused:?}"
        );
        assert!(refused[0].contains("stage 'a' (kind 'relay') in full"), "{refused:?}");
        assert!(
            refused[1].contains("run 'b' in a pipeline of its own without --shard"),
            "{refused:?}"
        );

        let cheap = chain("cheap_relay", "gather");
        let scopes = shard_scopes(&cheap).expect("cheap kinds are repeated in every shard");
        let ids: Vec<_> = cheap.stages.iter().map(|s| s.id.as_str()).collect();
        assert_eq!(ids, ["a", "b", "c", "d"]);
        assert_eq!(scopes[2], Scope::Split);
        assert_eq!(scopes[3], Scope::Split);
        assert_eq!(
            scopes[1],
            Scope::Full {
                needed_by: vec!["c.all reads it whole".into()]
            }
        );
        assert_eq!(
            scopes[0],
            Scope::Full {
                needed_by: vec!["b.x (in full)".into()]
            }
        );
        let text = describe_shards(&cheap, &scopes, 1, 4);
        assert!(text.contains("in full in every shard (c.all reads it whole)"), "{text}");
        assert!(
            text.contains("shard=1/part-0.parquet, manifest-shard-1-of-4.json"),
            "{text}"
        );
    }

    #[test]
    fn cycle_is_named() {
        let text = r#"
[pipeline]
name = "c"
out_dir = "o"
[[stage]]
id = "a"
kind = "relay"
inputs = { x = "c" }
outputs = { errors = "ea" }
[[stage]]
id = "b"
kind = "relay"
inputs = { x = "a" }
outputs = { errors = "eb" }
[[stage]]
id = "c"
kind = "relay"
inputs = { x = "b" }
outputs = { errors = "ec" }
"#;
        let errors = plan_text(text).err().expect("a cycle is an error");
        assert_eq!(errors.len(), 1, "{errors:?}");
        assert!(
            errors[0].message.contains("stages form a cycle: a -> b -> c -> a"),
            "{}",
            errors[0]
        );
    }

    #[test]
    fn order_follows_dependencies_then_file_order() {
        let text = r#"
[pipeline]
name = "c"
out_dir = "o"
[sources]
s = { path = "Cargo.toml", format = "parquet" }
[[stage]]
id = "late"
kind = "relay"
inputs = { x = "early" }
outputs = { errors = "e1" }
[[stage]]
id = "early"
kind = "relay"
inputs = { x = "s" }
outputs = { errors = "e2" }
"#;
        let plan = plan_text(text).expect("plans");
        let ids: Vec<_> = plan.stages.iter().map(|s| s.id.as_str()).collect();
        assert_eq!(ids, ["early", "late"]);
    }

    #[test]
    fn output_collisions_are_rejected() {
        let text = r#"
[pipeline]
name = "c"
out_dir = "o"
[sources]
s = { path = "Cargo.toml", format = "parquet" }
[[stage]]
id = "a"
kind = "relay"
inputs = { x = "s" }
outputs = { errors = "same" }
[[stage]]
id = "b"
kind = "relay"
inputs = { x = "s" }
outputs = { errors = "same" }
"#;
        let errors = plan_text(text).err().expect("collision");
        assert_eq!(
            errors[0].message,
            "p.toml: stage 'b' field 'outputs': stage 'a' also writes 'same'; rename one with outputs = { errors = \"new_name\" }"
        );
        assert_eq!(
            (
                errors[0].kind,
                errors[0].file.as_deref(),
                errors[0].field.as_deref(),
                errors[0].row
            ),
            (ErrorKind::Pipeline, Some("p.toml"), Some("stage.b.outputs"), Some(12)),
            "the key path and the line of stage b's entry"
        );
    }
}
