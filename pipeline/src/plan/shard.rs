//! How a sharded run treats each stage: split across the shards, or
//! computed in full in every shard because a later input reads it whole.

use super::{InputRef, Plan};
use crate::registry::Sharding;
use std::collections::BTreeSet;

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
