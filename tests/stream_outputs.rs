//! The engine streams a stage's results to its output files as the items
//! complete, in item order (issue 17: memory bounded by the items in flight
//! and the reorder buffer, not by the catalog): the `movement_costs` tables
//! and side files are byte-identical whatever the reorder bound and the
//! sequence stage's range size, and a stage that fails or a run that is
//! killed leaves the previous outputs whole and keeps its finished items in
//! the run cache.

mod common;

use common::*;
use spindle_motion::family::variants::generate_families;
use spindle_motion::generator::{to_toml, GeneratorParams};
use std::path::{Path, PathBuf};

const TABLES: [&str; 4] = ["costs", "via_points", "task_reach", "motion_samples"];

/// 3 families x 6 variants of 6-task parts: the catalog's part ids, sorted.
fn catalog(dir: &Path) -> Vec<String> {
    let params = GeneratorParams {
        tasks_per_part: 6,
        ..Default::default()
    };
    std::fs::create_dir_all(dir).unwrap();
    let mut ids: Vec<String> = generate_families(3, 6, &params, 11)
        .iter()
        .map(|p| {
            std::fs::write(dir.join(format!("{}.toml", p.id.0)), to_toml(p)).unwrap();
            p.id.0.clone()
        })
        .collect();
    ids.sort();
    ids
}

/// Costs (motions written as side files), then sequence reading the costs
/// a range of parts at a time; out_dir `out` next to the pipeline file.
fn pipeline(dir: &Path, parts: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    costs_pipeline_from(
        dir,
        parts,
        "toml",
        "\n[[stage]]\nid = \"order\"\nkind = \"sequence\"\ninputs = { costs = \"costs.costs\", parts = \"parts\" }\n",
    )
}

fn run(p: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["run", p.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    spindle(&args)
}

fn run_ok(p: &Path, extra: &[&str]) {
    let out = run(p, extra);
    assert!(code(&out) == 0 || code(&out) == 2, "{}", stderr(&out));
}

/// Every output file below `out` (not the run cache) and its bytes.
fn outputs(out: &Path) -> Vec<(String, Vec<u8>)> {
    files_below(out)
        .into_iter()
        .filter(|f| !f.starts_with(".spindle-cache") && f != "manifest.json")
        .map(|f| {
            let bytes = std::fs::read(out.join(&f)).unwrap();
            (f, bytes)
        })
        .collect()
}

/// Files below `out` (run cache included) named as temporaries.
fn temporaries(out: &Path) -> Vec<String> {
    files_below(out).into_iter().filter(|f| f.contains(".tmp-")).collect()
}

/// Item-cache entries of `movement_costs`.
fn cached_items(out: &Path) -> usize {
    std::fs::read_dir(out.join(".spindle-cache/movement_costs"))
        .map(|d| {
            d.flatten()
                .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                .count()
        })
        .unwrap_or(0)
}

#[test]
fn costs_outputs_do_not_depend_on_the_reorder_bound_or_the_range_size() {
    let tmp = tempfile::tempdir().unwrap();
    let parts = tmp.path().join("parts");
    let ids = catalog(&parts);
    let default = pipeline(&tmp.path().join("default"), &parts);
    let tight = pipeline(&tmp.path().join("tight"), &parts);
    let serial = pipeline(&tmp.path().join("serial"), &parts);
    run_ok(&default, &[]);
    // One row a range, and a reorder bound of 256 bytes: every result that
    // completes before its predecessor is spilled and reloaded from the cache.
    run_ok(&tight, &["--chunk-rows", "1"]);
    run_ok(&serial, &["--jobs", "1", "--chunk-rows", "1"]);
    let out = |name: &str| tmp.path().join(name).join("out");
    let m = manifest(&out("tight"));
    assert_eq!(count(&m, "order", "part_ranges"), ids.len() as u64, "one part a range");
    assert_eq!(count(&manifest(&out("default")), "order", "part_ranges"), 1);
    assert_eq!(count(&m, "costs", "computed"), ids.len() as u64);
    let reference = outputs(&out("default"));
    let names: Vec<&str> = reference.iter().map(|(f, _)| f.as_str()).collect();
    for t in TABLES.iter().chain(&["tours", "tour_summary"]) {
        assert!(
            names.contains(&format!("{t}.parquet").as_str()),
            "{t} written: {names:?}"
        );
    }
    let motions = names.iter().filter(|f| f.starts_with("costs/motions/")).count();
    assert_eq!(motions, ids.len(), "one motions file a part");
    for other in ["tight", "serial"] {
        let got = outputs(&out(other));
        assert_eq!(got.len(), reference.len(), "{other}: the same files");
        for ((f, bytes), (g, expected)) in got.iter().zip(&reference) {
            assert_eq!(f, g);
            assert!(bytes == expected, "{other}: {f} differs from the default run's");
        }
    }
    // The tables list the parts in catalog order.
    let mut seen: Vec<String> = Vec::new();
    for b in spindle_pipeline::tableio::read_parquet(&out("tight").join("costs.parquet")).unwrap() {
        let part = b.column_by_name("part").unwrap();
        let part = part.as_any().downcast_ref::<arrow::array::StringArray>().unwrap();
        for p in part.iter().flatten() {
            if seen.last().map(String::as_str) != Some(p) {
                seen.push(p.to_string());
            }
        }
    }
    assert!(
        seen.windows(2).all(|w| w[0] < w[1]),
        "parts in catalog order, each in one run of rows: {seen:?}"
    );
    assert!(
        seen.iter().all(|p| ids.contains(p)) && seen.len() > ids.len() / 2,
        "{seen:?}"
    );
}

/// A first run over the first family, its outputs, and the pipeline over
/// the whole catalog for a second run that does not complete.
struct Rerun {
    tmp: tempfile::TempDir,
    parts: PathBuf,
    pipeline: PathBuf,
    first: Vec<(String, Vec<u8>)>,
}

impl Rerun {
    fn new() -> Self {
        let tmp = tempfile::tempdir().unwrap();
        let parts = tmp.path().join("parts");
        let held_back = tmp.path().join("held_back");
        let ids = catalog(&parts);
        std::fs::create_dir_all(&held_back).unwrap();
        for id in ids.iter().filter(|id| !id.starts_with("fam000")) {
            let name = format!("{id}.toml");
            std::fs::rename(parts.join(&name), held_back.join(&name)).unwrap();
        }
        let pipeline = pipeline(&tmp.path().join("run"), &parts);
        run_ok(&pipeline, &[]);
        let first = outputs(&tmp.path().join("run/out"));
        for e in std::fs::read_dir(&held_back).unwrap().flatten() {
            std::fs::rename(e.path(), parts.join(e.file_name())).unwrap();
        }
        Self {
            tmp,
            parts,
            pipeline,
            first,
        }
    }

    fn out(&self) -> PathBuf {
        self.tmp.path().join("run/out")
    }

    /// The tables are the first run's, byte for byte.
    fn assert_first_run_intact(&self, what: &str) {
        let now = outputs(&self.out());
        let tables = |o: &[(String, Vec<u8>)]| -> Vec<(String, Vec<u8>)> {
            o.iter()
                .filter(|(f, _)| f.ends_with(".parquet") && f != "errors.parquet")
                .cloned()
                .collect()
        };
        assert_eq!(
            tables(&now),
            tables(&self.first),
            "{what}: the previous tables stay whole"
        );
    }

    /// Completes the run over the whole catalog and checks it against a fresh run.
    fn assert_completes_like_a_fresh_run(&self, reused_at_least: u64) {
        let out = run(&self.pipeline, &[]);
        assert_eq!(code(&out), 0, "{}", stderr(&out));
        let m = manifest(&self.out());
        let parts = std::fs::read_dir(&self.parts).unwrap().count() as u64;
        assert_eq!(count(&m, "costs", "items"), parts);
        assert!(
            count(&m, "costs", "cached") >= reused_at_least,
            "finished items kept: {m}"
        );
        assert!(temporaries(&self.out()).is_empty(), "{:?}", temporaries(&self.out()));
        let fresh = pipeline(&self.tmp.path().join("fresh"), &self.parts);
        run_ok(&fresh, &[]);
        let expected = outputs(&self.tmp.path().join("fresh/out"));
        let got = outputs(&self.out());
        assert_eq!(
            got.iter().map(|x| &x.0).collect::<Vec<_>>(),
            expected.iter().map(|x| &x.0).collect::<Vec<_>>()
        );
        for ((f, bytes), (_, want)) in got.iter().zip(&expected) {
            assert!(bytes == want, "{f}: the completed rerun differs from a fresh run");
        }
    }
}

#[test]
fn a_failed_costs_stage_leaves_the_previous_outputs_and_keeps_its_finished_items() {
    let r = Rerun::new();
    // A folder where a new part's motions file goes: its rename into place
    // fails, and with it the stage, after every item is computed.
    let ids = catalog(&r.tmp.path().join("ids"));
    let blocked = r.out().join(format!("costs/motions/{}.mcap", ids.last().unwrap()));
    std::fs::create_dir_all(blocked.join("x")).unwrap();
    let out = run(&r.pipeline, &[]);
    assert_eq!(code(&out), 2, "the failed stage is reported: {}", stderr(&out));
    let m = manifest(&r.out());
    assert!(m["errors"].as_u64().unwrap() >= 1);
    r.assert_first_run_intact("after a failed stage");
    assert!(temporaries(&r.out()).is_empty(), "{:?}", temporaries(&r.out()));
    assert_eq!(cached_items(&r.out()), ids.len(), "every finished item is in the cache");
    std::fs::remove_dir_all(&blocked).unwrap();
    r.assert_completes_like_a_fresh_run(ids.len() as u64);
}

#[test]
fn a_killed_run_leaves_the_previous_outputs_and_the_rerun_keeps_its_finished_items() {
    let r = Rerun::new();
    let first_items = cached_items(&r.out());
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_spindle"))
        .args(["run", r.pipeline.to_str().unwrap(), "--quiet", "--jobs", "1"])
        .spawn()
        .unwrap();
    // Killed once it has finished a new item (or when it ends first).
    let finished = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if cached_items(&r.out()) > first_items {
            child.kill().unwrap();
            child.wait().unwrap();
            break None;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    let kept = (cached_items(&r.out()) - first_items) as u64;
    if finished.is_none() {
        r.assert_first_run_intact("after a kill");
    } else {
        println!("skipped the kill: the run ended before its first new item was seen");
    }
    r.assert_completes_like_a_fresh_run(first_items as u64 + kept);
}

/// How many names the file at `path` has.
#[cfg(unix)]
fn links(path: &Path) -> u64 {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(path).unwrap().nlink()
}

#[cfg(unix)]
#[test]
fn a_motions_file_is_stored_once_and_an_output_edited_in_place_is_not_served_again() {
    let tmp = tempfile::tempdir().unwrap();
    let parts = tmp.path().join("parts");
    let ids = catalog(&parts);
    for id in &ids[2..] {
        std::fs::remove_file(parts.join(format!("{id}.toml"))).unwrap();
    }
    let p = pipeline(&tmp.path().join("run"), &parts);
    run_ok(&p, &[]);
    let out = tmp.path().join("run/out");
    let motions = out.join(format!("costs/motions/{}.mcap", ids[0]));
    assert_eq!(links(&motions), 2, "the output and its cache entry share one file");
    let first = outputs(&out);
    run_ok(&p, &[]);
    assert!(outputs(&out) == first, "a cached rerun writes the same bytes");
    assert!(temporaries(&out).is_empty(), "{:?}", temporaries(&out));
    assert_eq!(links(&motions), 2);
    // Appending through the output's name alters the entry's file too: its
    // hash no longer matches, so the rerun recomputes the item.
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new().append(true).open(&motions).unwrap();
    f.write_all(b"edited").unwrap();
    drop(f);
    run_ok(&p, &[]);
    assert!(outputs(&out) == first, "the altered entry is recomputed, not served");
    assert!(temporaries(&out).is_empty(), "{:?}", temporaries(&out));
    assert_eq!(links(&motions), 2, "the recomputed entry is stored and linked again");
}
