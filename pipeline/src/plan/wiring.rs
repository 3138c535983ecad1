//! Wiring checks of the planner: source formats, input references and the
//! stages' dependency order.

use super::{InputRef, PlannedStage, Source};
use crate::config;
use crate::registry::{DataKind, StageKind};
use crate::tableio;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

pub(super) fn infer_format(path: &Path) -> Option<String> {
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

pub(super) fn resolve_ref(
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

pub(super) fn check_kind(r: &InputRef, expected: DataKind, sources: &BTreeMap<String, Source>) -> Result<(), String> {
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
pub(super) fn order(stages: &[PlannedStage]) -> Result<Vec<PlannedStage>, String> {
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
