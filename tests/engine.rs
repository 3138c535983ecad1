//! End-to-end tests of the engine (issue: foundation): caching, resumption
//! after `kill -9`, sharding, queries, schemas and progress output.

mod common;

use common::*;
use std::time::{Duration, Instant};

#[test]
fn demo_rerun_is_fully_cached_and_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    let p = deburr_pipeline(dir.path(), &repo().join("datasets/demo/burrs.csv"));
    let first = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&first), 0, "{}", stderr(&first));
    let out = dir.path().join("out");
    let m1 = manifest(&out);
    let items = count(&m1, "forces", "items");
    assert_eq!(items, 3, "three demo parts");
    assert_eq!(count(&m1, "forces", "computed"), items);
    let bytes1 = std::fs::read(out.join("deburr_forces.parquet")).unwrap();
    let errors1 = std::fs::read(out.join("errors.parquet")).unwrap();

    let second = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&second), 0, "{}", stderr(&second));
    let m2 = manifest(&out);
    assert_eq!(count(&m2, "forces", "cached"), items);
    assert_eq!(count(&m2, "forces", "computed"), 0);
    assert_eq!(std::fs::read(out.join("deburr_forces.parquet")).unwrap(), bytes1);
    assert_eq!(std::fs::read(out.join("errors.parquet")).unwrap(), errors1);

    let forced = spindle(&["run", p.to_str().unwrap(), "--quiet", "--force"]);
    assert_eq!(code(&forced), 0);
    assert_eq!(count(&manifest(&out), "forces", "computed"), items);
    assert_eq!(std::fs::read(out.join("deburr_forces.parquet")).unwrap(), bytes1);
}

#[test]
fn changing_one_part_recomputes_only_that_part() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("burrs.csv");
    let text = burrs_csv(40, 3);
    std::fs::write(&csv, &text).unwrap();
    let p = deburr_pipeline(dir.path(), &csv);
    assert_eq!(code(&spindle(&["run", p.to_str().unwrap(), "--quiet"])), 0);
    let changed = text.replacen("p00007,t1,1.10,", "p00007,t1,1.25,", 1);
    assert_ne!(changed, text);
    std::fs::write(&csv, changed).unwrap();
    assert_eq!(code(&spindle(&["run", p.to_str().unwrap(), "--quiet"])), 0);
    let m = manifest(&dir.path().join("out"));
    assert_eq!(count(&m, "forces", "computed"), 1);
    assert_eq!(count(&m, "forces", "cached"), 39);
}

#[test]
fn kill_9_mid_run_then_rerun_resumes_without_recomputing() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("burrs.csv");
    let parts = 40_000;
    std::fs::write(&csv, burrs_csv(parts, 1)).unwrap();
    let p = deburr_pipeline(dir.path(), &csv);
    let entries = dir.path().join("out/.spindle-cache/deburr_forces");
    let count_entries = || {
        std::fs::read_dir(&entries)
            .map(|d| {
                d.flatten()
                    .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                    .count()
            })
            .unwrap_or(0)
    };

    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_spindle"))
        .args(["run", p.to_str().unwrap(), "--quiet", "--jobs", "1"])
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while count_entries() < 500 && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        child.try_wait().unwrap().is_none(),
        "the run must still be going when killed"
    );
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let done_at_kill = count_entries();
    assert!(done_at_kill >= 500);
    assert!(
        !dir.path().join("out/deburr_forces.parquet").exists(),
        "no output before the stage completes"
    );
    let leftovers: Vec<_> = files_below(&dir.path().join("out"))
        .into_iter()
        .filter(|f| f.ends_with(".parquet"))
        .collect();
    assert!(leftovers.is_empty(), "no Parquet file, whole or partial: {leftovers:?}");

    let rerun = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&rerun), 0, "{}", stderr(&rerun));
    let m = manifest(&dir.path().join("out"));
    let cached = count(&m, "forces", "cached") as usize;
    let computed = count(&m, "forces", "computed") as usize;
    assert!(
        cached >= done_at_kill,
        "cached {cached} < done before kill {done_at_kill}"
    );
    assert_eq!(cached + computed, parts);
    assert_eq!(rows_of(&dir.path().join("out/deburr_forces.parquet")).len(), parts);
    let tmp: Vec<_> = files_below(&dir.path().join("out"))
        .into_iter()
        .filter(|f| f.contains(".tmp-"))
        .collect();
    assert!(tmp.is_empty(), "temporary files swept: {tmp:?}");
}

#[test]
fn shards_union_equals_single_run() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("burrs.csv");
    std::fs::write(&csv, burrs_csv(60, 2)).unwrap();
    let p = deburr_pipeline(dir.path(), &csv);
    assert_eq!(code(&spindle(&["run", p.to_str().unwrap(), "--quiet"])), 0);
    let single = rows_of(&dir.path().join("out/deburr_forces.parquet"));

    let sharded_dir = tempfile::tempdir().unwrap();
    let ps = deburr_pipeline(sharded_dir.path(), &csv);
    let mut union = Vec::new();
    let mut items = 0;
    for k in 0..3 {
        let shard = format!("{k}/3");
        let out = spindle(&["run", ps.to_str().unwrap(), "--quiet", "--shard", &shard]);
        assert_eq!(code(&out), 0, "{}", stderr(&out));
        let part = sharded_dir
            .path()
            .join(format!("out/deburr_forces/shard={k}/part-0.parquet"));
        union.extend(rows_of(&part));
        let m: serde_json::Value = serde_json::from_slice(
            &std::fs::read(sharded_dir.path().join(format!("out/manifest-shard-{k}-of-3.json"))).unwrap(),
        )
        .unwrap();
        items += count(&m, "forces", "items");
        assert!(count(&m, "forces", "items") > 0, "every shard gets parts");
    }
    union.sort();
    assert_eq!(items, 60);
    assert_eq!(union, single);

    let q = spindle(&[
        "query",
        sharded_dir.path().join("out").to_str().unwrap(),
        "SELECT count(*) AS n, count(DISTINCT part) AS parts FROM deburr_forces",
    ]);
    assert_eq!(code(&q), 0, "{}", stderr(&q));
    assert!(
        stdout(&q).contains("120") && stdout(&q).contains("60"),
        "{}",
        stdout(&q)
    );
}

#[test]
fn shard_assignment_is_stable_when_parts_are_added() {
    use spindle_pipeline::exec::Shard;
    let s: Shard = "1/4".parse().unwrap();
    let before: Vec<bool> = (0..200).map(|i| s.owns(&format!("p{i}"))).collect();
    let after: Vec<bool> = (0..400).map(|i| s.owns(&format!("p{i}"))).collect();
    assert_eq!(&after[..200], &before[..]);
    assert!("4/4".parse::<Shard>().is_err());
    assert!("x".parse::<Shard>().is_err());
}

#[test]
fn query_prints_and_writes_results() {
    let dir = tempfile::tempdir().unwrap();
    let p = deburr_pipeline(dir.path(), &repo().join("datasets/demo/burrs.csv"));
    assert_eq!(code(&spindle(&["run", p.to_str().unwrap(), "--quiet"])), 0);
    let out = dir.path().join("out");
    let q = spindle(&[
        "query",
        out.to_str().unwrap(),
        "SELECT part, count(*) AS burrs, max(force_n) AS f FROM deburr_forces GROUP BY part ORDER BY part",
    ]);
    assert_eq!(code(&q), 0, "{}", stderr(&q));
    let text = stdout(&q);
    assert!(text.contains("bracket-a") && text.contains("housing-c"), "{text}");
    let csv = dir.path().join("r.csv");
    let w = spindle(&[
        "query",
        out.to_str().unwrap(),
        "SELECT * FROM errors",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code(&w), 0, "{}", stderr(&w));
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap().trim(),
        "stage,part,message,kind,file,row,field"
    );
    let bad = spindle(&["query", out.to_str().unwrap(), "SELECT nope FROM deburr_forces"]);
    assert_eq!(code(&bad), 1);
}

#[test]
fn schemas_and_stage_listing_come_from_the_registry() {
    let s = spindle(&["schema", "pipeline"]);
    assert_eq!(code(&s), 0);
    let schema: serde_json::Value = serde_json::from_str(&stdout(&s)).unwrap();
    let variants = schema["properties"]["stage"]["items"]["oneOf"].as_array().unwrap();
    assert!(variants
        .iter()
        .any(|v| v["properties"]["kind"]["const"] == "deburr_forces"));
    let t = spindle(&["schema", "deburr_forces", "--json"]);
    let table: serde_json::Value = serde_json::from_str(&stdout(&t)).unwrap();
    assert_eq!(table["columns"][3]["name"], "force_n");
    let st = spindle(&["stages"]);
    assert!(stdout(&st).contains("deburr_forces") && stdout(&st).contains("specific_energy_ws_mm3"));
    let unknown = spindle(&["schema", "nope"]);
    assert_eq!(code(&unknown), 1);
    assert!(stderr(&unknown).contains("known: pipeline"));
}

#[test]
fn progress_lines_when_not_a_terminal_and_silence_when_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let p = deburr_pipeline(dir.path(), &repo().join("datasets/demo/burrs.csv"));
    let loud = spindle(&["run", p.to_str().unwrap()]);
    assert!(
        stderr(&loud).contains("[forces] 3 items: 3 computed, 0 cached, 0 failed"),
        "{}",
        stderr(&loud)
    );
    let quiet = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(stderr(&quiet), "");
}

#[test]
fn validate_checks_without_computing() {
    let dir = tempfile::tempdir().unwrap();
    let p = deburr_pipeline(dir.path(), &repo().join("datasets/demo/burrs.csv"));
    let v = spindle(&["validate", p.to_str().unwrap()]);
    assert_eq!(code(&v), 0, "{}", stderr(&v));
    assert!(stdout(&v).starts_with("ok: pipeline 't'"));
    assert!(!dir.path().join("out").exists(), "validate writes nothing");
}

#[test]
fn outputs_open_in_python_with_documented_schemas() {
    let probe = std::process::Command::new("python3")
        .args(["-c", "import pyarrow, polars"])
        .output();
    if !probe.map(|o| o.status.success()).unwrap_or(false) {
        eprintln!("skipped: python3 with pyarrow and polars is not installed (.ci/run installs them)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let p = deburr_pipeline(dir.path(), &repo().join("datasets/demo/burrs.csv"));
    assert_eq!(code(&spindle(&["run", p.to_str().unwrap(), "--quiet"])), 0);
    for table in ["deburr_forces", "errors"] {
        let schema = stdout(&spindle(&["schema", table, "--json"]));
        let out = std::process::Command::new("python3")
            .arg(repo().join("tests/check_outputs.py"))
            .arg(dir.path().join("out").join(format!("{table}.parquet")))
            .arg(schema)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{table}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn every_file_in_tests_is_discovered_as_a_test_target() {
    let link = repo().join("pipeline/tests");
    assert_eq!(
        link.canonicalize().unwrap(),
        repo().join("tests").canonicalize().unwrap(),
        "pipeline/tests links to tests/, the folder cargo searches"
    );
    let manifest = std::fs::read_to_string(repo().join("pipeline/Cargo.toml")).unwrap();
    assert!(
        !manifest.contains("autotests = false") && !manifest.contains("[[test]]"),
        "no hand-kept list of test files"
    );
}
