//! Sharded runs (issue 12): the union of N shards equals the single run, row
//! for row and value for value, read back with arrow-rs, polars and DuckDB,
//! for the demo pipeline and for a generated catalog with the modal ->
//! joint_stiffness -> compliance chain. The shards run as parallel
//! processes started the way each engine starts them (`--shard K/N`, the
//! Slurm array script, a Kubernetes Indexed Job's environment); the files of
//! deploy/ are checked with parsers; `spindle status` merges the manifests.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// How the shard processes learn their K and N.
#[derive(Clone, Copy, Debug)]
enum Launcher {
    /// `--shard K/N` on the command line.
    Flag,
    /// `deploy/slurm/spindle-array.sh` with the variables Slurm sets for array task K.
    Slurm,
    /// `--shard auto` with the variables of pod K of a Kubernetes Indexed Job.
    Kubernetes,
}

/// Starts all N shards of `pipeline` at once and waits for them.
fn run_shards(pipeline: &Path, n: u32, launcher: Launcher) -> Vec<Output> {
    let bin = env!("CARGO_BIN_EXE_spindle");
    let p = pipeline.to_str().unwrap();
    let children: Vec<_> = (0..n)
        .map(|k| {
            let mut c = command(if matches!(launcher, Launcher::Slurm) {
                "bash"
            } else {
                bin
            });
            match launcher {
                Launcher::Flag => c.args(["run", p, "--quiet", "--jobs", "1", "--shard", &format!("{k}/{n}")]),
                Launcher::Slurm => c
                    .arg(repo().join("deploy/slurm/spindle-array.sh"))
                    .arg(p)
                    .env("SPINDLE_BIN", bin)
                    .env("SLURM_ARRAY_TASK_ID", k.to_string())
                    .env("SLURM_ARRAY_TASK_COUNT", n.to_string())
                    .env("SLURM_CPUS_PER_TASK", "1")
                    .env("SPINDLE_SHARD_COUNT", n.to_string()),
                Launcher::Kubernetes => c
                    .args(["run", p, "--shard", "auto", "--jobs", "1", "--quiet"])
                    .env("JOB_COMPLETION_INDEX", k.to_string())
                    .env("SPINDLE_SHARD_COUNT", n.to_string()),
            };
            c.stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("shard starts")
        })
        .collect();
    children
        .into_iter()
        .map(|c| c.wait_with_output().expect("shard ends"))
        .collect()
}

/// The rows of a table as polars reads it (a sharded table with Hive
/// partitioning, its `shard` column dropped), each as its values, sorted.
fn polars_rows(out_dir: &Path, table: &str) -> Vec<String> {
    let mut df = spindle_pipeline::query::run(out_dir, &format!("SELECT * FROM {table}")).unwrap();
    if df.get_column_names().iter().any(|c| c.as_str() == "shard") {
        df = df.drop("shard").unwrap();
    }
    let mut rows: Vec<String> = (0..df.height())
        .map(|i| format!("{:?}", df.get_row(i).unwrap().0))
        .collect();
    rows.sort();
    rows
}

/// The output tables of a single run (the top-level Parquet files).
fn tables_of(out: &Path) -> Vec<String> {
    let mut tables: Vec<String> = std::fs::read_dir(out)
        .unwrap()
        .flatten()
        .filter_map(|e| {
            e.file_name()
                .to_string_lossy()
                .strip_suffix(".parquet")
                .map(str::to_string)
        })
        .collect();
    tables.sort();
    tables
}

/// The side files of a run (plots, MCAP, UFF), relative, with their bytes.
fn side_files(out: &Path) -> Vec<(String, Vec<u8>)> {
    files_below(out)
        .into_iter()
        .filter(|f| !f.starts_with('.') && !f.ends_with(".parquet") && !f.starts_with("manifest") && f.contains('/'))
        .map(|f| {
            let bytes = std::fs::read(out.join(&f)).unwrap();
            (f, bytes)
        })
        .collect()
}

/// Whether DuckDB can be used; under CI its absence fails the test.
fn duckdb_available() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import duckdb"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: python3 cannot import duckdb (.ci/run installs it with pip)"
        );
        eprintln!("skipped the DuckDB check: python3 cannot import duckdb (pip install duckdb)");
    }
    ok
}

/// Runs `pipeline` once unsharded into `single` (its out_dir), then in N
/// shards for each (N, launcher) into `sharded(N)`, and checks that the
/// union of the shards equals the single run: every table, every error
/// row and every side file.
fn assert_shards_equal_single(single_pipeline: &Path, single: &Path, sharded: &[(u32, Launcher, PathBuf, PathBuf)]) {
    let one = spindle(&["run", single_pipeline.to_str().unwrap(), "--quiet"]);
    let expected_code = code(&one);
    assert!(expected_code == 0 || expected_code == 2, "{}", stderr(&one));
    let tables = tables_of(single);
    assert!(tables.len() > 3, "{tables:?}");
    let duckdb = duckdb_available();
    for (n, launcher, pipeline, out) in sharded {
        let outputs = run_shards(pipeline, *n, *launcher);
        for (k, o) in outputs.iter().enumerate() {
            let c = code(o);
            assert!(
                c == 0 || c == 2,
                "shard {k}/{n} ({launcher:?}): exit {c}: {}",
                stderr(o)
            );
            assert!(
                out.join(format!("manifest-shard-{k}-of-{n}.json")).is_file(),
                "manifest of shard {k}/{n}"
            );
        }
        for table in &tables {
            let single_rows = rows_of(&single.join(format!("{table}.parquet")));
            let union = rows_of(&out.join(table));
            assert_eq!(union.len(), single_rows.len(), "{table}, {n} shards: row count");
            assert!(union == single_rows, "{table}, {n} shards: rows differ");
            assert!(
                polars_rows(out, table) == polars_rows(single, table),
                "{table}, {n} shards: polars rows differ"
            );
        }
        assert!(side_files(out) == side_files(single), "{n} shards: side files differ");
        if duckdb {
            let check = Command::new("python3")
                .arg(repo().join("tests/check_shards.py"))
                .arg(single)
                .arg(out)
                .output()
                .unwrap();
            assert!(
                check.status.success(),
                "DuckDB, {n} shards: {}{}",
                stdout(&check),
                stderr(&check)
            );
        }
        let status = spindle(&["status", out.to_str().unwrap()]);
        assert_eq!(code(&status), expected_code, "{}{}", stdout(&status), stderr(&status));
        assert!(stdout(&status).contains(&format!("{n} shards")), "{}", stdout(&status));
    }
}

/// A time budget of the sequence stages that no solve reaches even on a
/// loaded machine: the solver gives its heuristic 10 % of the budget before
/// the exact search, so under the default 10 s the tie between equally
/// short tours (and the last bit of their summed time) depended on load.
const SEQUENCE_BUDGET: &str = "kind = \"sequence\"\ntime_limit_s = 600";

/// The demo pipeline with its sources resolved against datasets/demo, its
/// out_dir in `dir` and the sequence stages' budget [`SEQUENCE_BUDGET`].
fn demo_pipeline(dir: &Path, name: &str) -> PathBuf {
    let demo = repo().join("datasets/demo");
    let text = std::fs::read_to_string(demo.join("pipeline.toml")).unwrap();
    let moved = text
        .replace("path = \"", &format!("path = \"{}/", demo.display()))
        .replace("out_dir = \"../../out/demo\"", &format!("out_dir = \"../{name}\""))
        .replace("kind = \"sequence\"", SEQUENCE_BUDGET);
    assert!(moved.contains(&format!("out_dir = \"../{name}\"")));
    let sub = dir.join(format!("{name}-pipeline"));
    std::fs::create_dir_all(&sub).unwrap();
    write_pipeline(&sub, &moved)
}

#[test]
fn demo_shards_equal_the_single_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sharded: Vec<_> = [(2, Launcher::Flag), (3, Launcher::Slurm), (7, Launcher::Kubernetes)]
        .into_iter()
        .map(|(n, l)| {
            let name = format!("out{n}");
            (n, l, demo_pipeline(d, &name), d.join(&name))
        })
        .collect();
    assert_shards_equal_single(&demo_pipeline(d, "single"), &d.join("single"), &sharded);
}

/// A generated catalog of `parts` parts with 4 tasks each (the motion
/// generator), its burrs, a joint configuration per task, and a pipeline
/// running the hammer test through frf -> modal_fit -> joint_stiffness into
/// compliance and into the compliance-aware movement costs, then tours.
fn catalog_pipeline(dir: &Path, parts: usize, out: &str) -> PathBuf {
    use spindle_motion::generator::{generate, to_toml, GeneratorParams};
    let catalog = dir.join("catalog");
    if !catalog.is_dir() {
        std::fs::create_dir_all(&catalog).unwrap();
        let params = GeneratorParams {
            tasks_per_part: 4,
            ..Default::default()
        };
        let mut burrs = String::from(
            "part,task,width_mm,height_mm,wheel_radius_mm,feed_speed_mm_s,specific_energy_ws_mm3,spindle_speed_rad_s\n",
        );
        let mut configurations = String::from("part,task,theta_rad,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad\n");
        for (i, part) in generate(parts, &params, 12).iter().enumerate() {
            std::fs::write(catalog.join(format!("{}.toml", part.id.0)), to_toml(part)).unwrap();
            for (t, task) in part.tasks.iter().enumerate() {
                let (p, id) = (&part.id.0, &task.id.0);
                let h = 0.2 + 0.1 * ((i + t) % 7) as f64;
                burrs.push_str(&format!("{p},{id},{:.1},{h:.1},25,20,20,628.3\n", 1.0 + 0.5 * t as f64));
                let q = |base: f64, step: f64| base + step * ((i * 4 + t) % 9) as f64;
                configurations.push_str(&format!(
                    "{p},{id},0,{:.4},{:.4},{:.4},{:.4},{:.4},0\n",
                    q(-0.4, 0.1),
                    q(-1.2, 0.05),
                    q(2.2, 0.06),
                    q(-0.3, 0.07),
                    q(0.5, 0.04)
                ));
            }
        }
        std::fs::write(dir.join("burrs.csv"), burrs).unwrap();
        std::fs::write(dir.join("configurations.csv"), configurations).unwrap();
    }
    let modal = repo().join("datasets/modal");
    for f in ["demo_viper_t1.csv", "demo_viper_t1.toml"] {
        std::fs::copy(modal.join(f), dir.join(f)).unwrap();
    }
    let sub = dir.join(format!("{out}-pipeline"));
    std::fs::create_dir_all(&sub).unwrap();
    write_pipeline(
        &sub,
        &format!(
            r#"[pipeline]
name = "catalog"
out_dir = "../{out}"
seed = 7

[sources]
parts = {{ path = "../catalog", format = "toml" }}
burrs = {{ path = "../burrs.csv" }}
configurations = {{ path = "../configurations.csv" }}
recordings = {{ path = "../demo_viper_t1.csv" }}
robot = {{ model = "viper_s650" }}

[[stage]]
id = "frf"
kind = "frf"
inputs = {{ recordings = "recordings" }}

[[stage]]
id = "modal_fit"
kind = "modal_fit"
inputs = {{ frf = "frf.frf" }}

[[stage]]
id = "joint_stiffness"
kind = "joint_stiffness"
inputs = {{ modes = "modal_fit.modes" }}

[[stage]]
id = "forces"
kind = "deburr_forces"
inputs = {{ burrs = "burrs" }}

[[stage]]
id = "compliance"
kind = "compliance"
inputs = {{ robot = "robot", configurations = "configurations", forces = "forces", stiffness = "joint_stiffness.stiffness" }}

[[stage]]
id = "costs"
kind = "movement_costs"
inputs = {{ parts = "parts", robot = "robot", forces = "forces", stiffness = "joint_stiffness.stiffness" }}
method = "graph"
redundancy = {{ steps_deg = [60] }}
compliance = {{ policy = "weigh", s_per_mm = 0.5 }}

[[stage]]
id = "tours"
{SEQUENCE_BUDGET}
inputs = {{ costs = "costs.costs", parts = "parts" }}
"#
        ),
    )
}

#[test]
fn catalog_with_the_modal_chain_shards_equal_the_single_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let single = catalog_pipeline(d, 20, "single");
    let sharded: Vec<_> = [(2, Launcher::Kubernetes), (3, Launcher::Flag), (7, Launcher::Slurm)]
        .into_iter()
        .map(|(n, l)| {
            let name = format!("out{n}");
            (n, l, catalog_pipeline(d, 20, &name), d.join(&name))
        })
        .collect();
    assert_shards_equal_single(&single, &d.join("single"), &sharded);
    // The measured stiffness reached every shard: no compliance row of any
    // shard used the default, and the stiffness table is written once.
    let k = rows_of(&d.join("out7/stiffness"));
    assert_eq!(k, rows_of(&d.join("single/stiffness.parquet")));
    assert!(!k.is_empty());
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("out7/manifest-shard-0-of-7.json")).unwrap()).unwrap();
    let scope = |id: &str| {
        m["stages"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["id"] == id)
            .map(|s| s["scope"].as_str().unwrap().to_string())
            .unwrap()
    };
    assert_eq!(scope("joint_stiffness"), "full");
    assert_eq!(scope("frf"), "full");
    assert_eq!(scope("costs"), "split");
    assert_eq!(scope("compliance"), "split");
}

#[test]
fn validate_prints_what_each_shard_computes_in_full_and_splits() {
    let dir = tempfile::tempdir().unwrap();
    let p = demo_pipeline(dir.path(), "out");
    let v = spindle(&["validate", p.to_str().unwrap(), "--shard", "1/3"]);
    assert_eq!(code(&v), 0, "{}", stderr(&v));
    let text = stdout(&v);
    let line = |id: &str| {
        text.lines()
            .find(|l| l.split_whitespace().next() == Some(id))
            .unwrap_or_else(|| panic!("no line for {id}: {text}"))
            .to_string()
    };
    assert!(line("joint_stiffness").contains("in full in every shard"), "{text}");
    assert!(
        line("joint_stiffness").contains("costs.stiffness reads it whole"),
        "{text}"
    );
    assert!(line("modal_fit").contains("joint_stiffness.modes (in full)"), "{text}");
    assert!(line("frf").contains("modal_fit.frf reads it whole"), "{text}");
    for split in ["costs", "compliant_costs", "compliance", "forces", "cell_tour"] {
        assert!(line(split).contains("split"), "{split}: {text}");
    }
    assert!(text.contains("shard=1/part-0.parquet"), "{text}");
    assert!(!dir.path().join("out").exists(), "validate writes nothing");
}

#[test]
fn status_merges_the_shard_manifests() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("burrs.csv");
    let mut text = burrs_csv(30, 2);
    text.push_str("p00031,t0,1.0,NaN,25,20,20,628.3\n");
    std::fs::write(&csv, text).unwrap();
    let p = deburr_pipeline(dir.path(), &csv);
    let out = dir.path().join("out");
    let runs = run_shards(&p, 4, Launcher::Flag);
    assert_eq!(
        runs.iter().filter(|o| code(o) == 2).count(),
        1,
        "one shard has the bad row"
    );
    let s = spindle(&["status", out.to_str().unwrap()]);
    let report = stdout(&s);
    assert_eq!(code(&s), 2, "{report}{}", stderr(&s));
    assert_eq!(report.matches(": complete,").count(), 4, "{report}");
    assert!(report.contains("p00031"), "the failed item is listed: {report}");
    let forces = report.lines().find(|l| l.starts_with("forces ")).expect("totals line");
    let numbers: Vec<&str> = forces.split_whitespace().collect();
    assert_eq!(numbers[1..6], ["deburr_forces", "31", "31", "0", "1"], "{report}");

    // A shard that did not finish: reported missing, with the rerun line.
    std::fs::remove_file(out.join("manifest-shard-2-of-4.json")).unwrap();
    let s = spindle(&["status", out.to_str().unwrap()]);
    assert_eq!(code(&s), 3, "{}", stdout(&s));
    assert!(stdout(&s).contains("shard 2/4: missing"), "{}", stdout(&s));
    assert!(stdout(&s).contains("--array=2"), "{}", stdout(&s));
    let rerun = run_shards_listed(&p, 4, "2");
    assert_eq!(code(&rerun), code(&runs[2]), "{}", stderr(&rerun));
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest-shard-2-of-4.json")).unwrap()).unwrap();
    assert_eq!(
        count(&m, "forces", "computed"),
        0,
        "the rerun shard's items were cached"
    );
    assert!(code(&spindle(&["status", out.to_str().unwrap()])) == 2);

    let empty = tempfile::tempdir().unwrap();
    let none = spindle(&["status", empty.path().to_str().unwrap()]);
    assert_eq!(code(&none), 1);
    assert!(stderr(&none).contains("no shard manifests"), "{}", stderr(&none));
}

/// Reruns the shards listed in `SPINDLE_SHARDS` as task 0 of a Kubernetes Job would.
fn run_shards_listed(pipeline: &Path, n: u32, list: &str) -> Output {
    command(env!("CARGO_BIN_EXE_spindle"))
        .args(["run", pipeline.to_str().unwrap(), "--shard", "auto", "--quiet"])
        .env("JOB_COMPLETION_INDEX", "0")
        .env("SPINDLE_SHARD_COUNT", n.to_string())
        .env("SPINDLE_SHARDS", list)
        .output()
        .unwrap()
}

/// Whether python3 imports `modules`; under CI their absence fails the test.
fn python_with(modules: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", &format!("import {modules}")])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: python3 cannot import {modules} (.ci/run installs them with pip)"
        );
        eprintln!("skipped the parser checks of deploy/: python3 cannot import {modules}");
    }
    ok
}

#[test]
fn deploy_files_parse_and_say_what_the_shards_need() {
    let slurm = repo().join("deploy/slurm/spindle-array.sh");
    let syntax = Command::new("bash").arg("-n").arg(&slurm).output().unwrap();
    assert!(syntax.status.success(), "{}", stderr(&syntax));
    let script = std::fs::read_to_string(&slurm).unwrap();
    assert!(script.contains("#SBATCH --array=0-49") && script.contains("SPINDLE_SHARD_COUNT:-50"));
    assert!(script.contains("--shard auto"));
    if !python_with("yaml, dockerfile_parse") {
        return;
    }
    let check = Command::new("python3")
        .arg(repo().join("tests/check_deploy.py"))
        .arg(repo().join("deploy"))
        .output()
        .unwrap();
    assert!(check.status.success(), "{}{}", stdout(&check), stderr(&check));
    let facts: serde_json::Value = serde_json::from_str(&stdout(&check)).unwrap();
    assert_eq!(facts["completions"], 50);
    assert_eq!(facts["shard_count"], "50");
    let args: Vec<&str> = facts["args"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap())
        .collect();
    assert_eq!(args[0], "run");
    assert!(args.windows(2).any(|w| w == ["--shard", "auto"]), "{args:?}");
    assert!(
        args[1].starts_with(facts["mount"].as_str().unwrap()),
        "pipeline on the shared volume: {args:?}"
    );
    assert_eq!(facts["binary"], "/usr/local/bin/spindle");
}
