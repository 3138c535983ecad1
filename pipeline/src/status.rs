//! `spindle status OUT_DIR`: the shard manifests of an output folder merged
//! into one account: which shards are complete, which items failed, and the
//! totals per stage.

use crate::exec::{self, Shard};
use crate::tableio;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// Failed items listed in full; the rest are counted.
const LISTED_FAILURES: usize = 20;

/// What `spindle status` found: its report and exit code.
#[derive(Debug, Clone)]
pub struct Status {
    /// The report, one line per fact.
    pub text: String,
    /// 0: every shard complete, no failed item; 2: complete, some items
    /// failed; 3: some shards have no manifest yet.
    pub code: u8,
}

#[derive(Default)]
struct Totals {
    kind: String,
    scope: String,
    items: u64,
    computed: u64,
    cached: u64,
    failed: u64,
}

/// Reads and merges the shard manifests of `out_dir`. `Err` when there is
/// nothing to report or the manifests contradict each other (another N,
/// another pipeline file).
pub fn status(out_dir: &Path) -> Result<Status, String> {
    let dir = out_dir.display();
    let manifests = exec::shard_manifests(out_dir)?;
    let Some((_, first, first_json)) = manifests.first() else {
        let hint = if out_dir.join(exec::manifest_name(None)).is_file() {
            " (it holds an unsharded run: see manifest.json)"
        } else {
            ""
        };
        return Err(format!("{dir}: no shard manifests (manifest-shard-K-of-N.json){hint}"));
    };
    let count = first.count;
    let hash = first_json["pipeline"]["blake3"].as_str().unwrap_or_default();
    for (name, shard, json) in &manifests {
        if shard.count != count {
            return Err(format!(
                "{dir}: shards of a {count}-way and a {}-way split ({name}) in one out_dir; their union mixes runs",
                shard.count
            ));
        }
        if json["pipeline"]["blake3"].as_str().unwrap_or_default() != hash {
            return Err(format!(
                "{dir}: {name} comes from another version of the pipeline file than manifest-shard-{}-of-{count}.json; their union mixes runs",
                first.index
            ));
        }
    }
    let by_index: BTreeMap<u32, &serde_json::Value> = manifests.iter().map(|(_, s, j)| (s.index, j)).collect();
    let mut text = String::new();
    let _ = writeln!(
        text,
        "{dir}: pipeline '{}' (blake3 {}), {count} shards",
        first_json["pipeline"]["name"].as_str().unwrap_or_default(),
        &hash[..hash.len().min(12)]
    );
    let mut missing = Vec::new();
    let mut with_failures = Vec::new();
    let mut totals: Vec<(String, Totals)> = Vec::new();
    for index in 0..count {
        let Some(json) = by_index.get(&index) else {
            missing.push(index);
            let _ = writeln!(
                text,
                "shard {index}/{count}: missing: no {} (not run, still running, or stopped)",
                exec::manifest_name(Some(Shard { index, count }))
            );
            continue;
        };
        let failed: u64 = stages(json).iter().map(|s| s["failed"].as_u64().unwrap_or(0)).sum();
        let errors = json["errors"].as_u64().unwrap_or(0);
        if errors > 0 {
            with_failures.push(index);
        }
        let _ = writeln!(
            text,
            "shard {index}/{count}: complete, {failed} failed item(s), {errors} error row(s), {:.1} s",
            json["seconds"].as_f64().unwrap_or(0.0)
        );
        for s in stages(json) {
            let id = s["id"].as_str().unwrap_or_default().to_string();
            let at = match totals.iter().position(|(t, _)| *t == id) {
                Some(at) => at,
                None => {
                    totals.push((
                        id,
                        Totals {
                            kind: s["kind"].as_str().unwrap_or_default().into(),
                            scope: s["scope"].as_str().unwrap_or("split").into(),
                            ..Totals::default()
                        },
                    ));
                    totals.len() - 1
                }
            };
            let t = &mut totals[at].1;
            let n = |f: &str| s[f].as_u64().unwrap_or(0);
            t.items += n("items");
            t.computed += n("computed");
            t.cached += n("cached");
            t.failed += n("failed");
        }
    }
    failures(out_dir, &with_failures, &mut text);
    let width = totals.iter().map(|(id, _)| id.len()).max().unwrap_or(5).max(5);
    let _ = writeln!(
        text,
        "{:<width$}  {:<20} {:>8} {:>9} {:>8} {:>7}  scope",
        "stage", "kind", "items", "computed", "cached", "failed"
    );
    for (id, t) in &totals {
        let _ = writeln!(
            text,
            "{id:<width$}  {:<20} {:>8} {:>9} {:>8} {:>7}  {}",
            t.kind, t.items, t.computed, t.cached, t.failed, t.scope
        );
    }
    let _ = writeln!(
        text,
        "(items and failed add up to the single run's; a stage of scope 'full' is computed by every shard, so its computed and cached count each shard's work)"
    );
    let list = |v: &[u32]| v.iter().map(u32::to_string).collect::<Vec<_>>().join(",");
    let code = if !missing.is_empty() {
        let _ = writeln!(
            text,
            "rerun shards {0}: Slurm: sbatch --array={0} deploy/slurm/spindle-array.sh; Kubernetes: {1}={0} with completions: {2} (deploy/README.md)",
            list(&missing),
            exec::SHARD_LIST_VAR,
            missing.len()
        );
        3
    } else if !with_failures.is_empty() {
        let _ = writeln!(
            text,
            "shards with failed items: {} (failures are cached: fix the input, then rerun those shards and only the changed items recompute)",
            list(&with_failures)
        );
        2
    } else {
        0
    };
    Ok(Status { text, code })
}

fn stages(json: &serde_json::Value) -> &[serde_json::Value] {
    json["stages"].as_array().map_or(&[], Vec::as_slice)
}

/// Lists the failed items of the shards `shards` from their error tables.
fn failures(out_dir: &Path, shards: &[u32], text: &mut String) {
    let mut rows = Vec::new();
    for &index in shards {
        let path = out_dir
            .join("errors")
            .join(format!("shard={index}"))
            .join("part-0.parquet");
        let batches = match tableio::read_parquet(&path) {
            Ok(b) => b,
            Err(e) => {
                let _ = writeln!(text, "shard {index}: error table unreadable: {e}");
                continue;
            }
        };
        for b in &batches {
            let col = |name: &str| crate::data::str_col(b, name).ok();
            let (Some(stage), Some(part), Some(message)) = (col("stage"), col("part"), col("message")) else {
                continue;
            };
            for i in 0..b.num_rows() {
                rows.push(format!(
                    "  shard {index}  {}  {}  {}",
                    stage.value(i),
                    part.value(i),
                    message.value(i)
                ));
            }
        }
    }
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        text,
        "failed items ({} error row(s), errors/shard=K/part-0.parquet):",
        rows.len()
    );
    for row in rows.iter().take(LISTED_FAILURES) {
        let _ = writeln!(text, "{row}");
    }
    if rows.len() > LISTED_FAILURES {
        let _ = writeln!(
            text,
            "  ... and {} more: spindle query {} \"SELECT * FROM errors\"",
            rows.len() - LISTED_FAILURES,
            out_dir.display()
        );
    }
}
