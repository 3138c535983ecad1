//! Shared helpers of the end-to-end tests: the `spindle` binary, temporary
//! pipelines, reading outputs back.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("pipeline/ has a parent")
        .to_path_buf()
}

/// `../shared/datasets` when present; when absent the test fails under CI
/// and is skipped with one line otherwise (`spindle_test_support`).
#[track_caller]
pub fn shared_datasets() -> Option<PathBuf> {
    spindle_test_support::shared_dataset(".")
}

/// Runs `spindle` with arguments.
pub fn spindle(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spindle"))
        .args(args)
        .output()
        .expect("spindle runs")
}

/// The variables `--shard auto` reads, which a test's commands must not
/// inherit from a machine that is itself a Slurm or Kubernetes worker.
pub const SHARD_VARS: [&str; 5] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_COUNT",
    "JOB_COMPLETION_INDEX",
    "SPINDLE_SHARD_COUNT",
    "SPINDLE_SHARDS",
];

/// `program` as a command inheriting none of [`SHARD_VARS`].
pub fn command(program: &str) -> Command {
    let mut c = Command::new(program);
    for var in SHARD_VARS {
        c.env_remove(var);
    }
    c
}

/// The exit code of an output.
pub fn code(out: &Output) -> i32 {
    out.status.code().unwrap_or(-1)
}

/// stderr as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// stdout as text.
pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Writes a pipeline file into `dir` and returns its path.
pub fn write_pipeline(dir: &Path, body: &str) -> PathBuf {
    let path = dir.join("pipeline.toml");
    std::fs::write(&path, body).expect("write pipeline");
    path
}

/// A `movement_costs` pipeline in `dir` over the catalog `parts` in `format`.
pub fn costs_pipeline_from(dir: &Path, parts: &Path, format: &str, extra: &str) -> PathBuf {
    write_pipeline(
        dir,
        &format!(
            r#"[pipeline]
name = "costs"
out_dir = "out"
seed = 7

[sources]
parts = {{ path = "{}", format = "{format}" }}
robot = {{ model = "viper_s650" }}

[[stage]]
id = "costs"
kind = "movement_costs"
inputs = {{ parts = "parts", robot = "robot" }}
redundancy = {{ steps_deg = [30, 5] }}
{extra}
"#,
            parts.display()
        ),
    )
}

/// A pipeline running `deburr_forces` on `burrs` (a CSV path) into `out`.
pub fn deburr_pipeline(dir: &Path, burrs: &Path) -> PathBuf {
    write_pipeline(
        dir,
        &format!(
            r#"[pipeline]
name = "t"
out_dir = "out"
seed = 1

[sources]
burrs = {{ path = "{}" }}

[[stage]]
id = "forces"
kind = "deburr_forces"
inputs = {{ burrs = "burrs" }}
"#,
            burrs.display()
        ),
    )
}

/// A burrs CSV with `parts` parts of `per_part` burrs each.
pub fn burrs_csv(parts: usize, per_part: usize) -> String {
    let mut s = String::from(
        "part,task,width_mm,height_mm,wheel_radius_mm,feed_speed_mm_s,specific_energy_ws_mm3,spindle_speed_rad_s\n",
    );
    for p in 0..parts {
        for t in 0..per_part {
            let h = 0.1 + 0.05 * ((p * 7 + t) % 20) as f64;
            s.push_str(&format!(
                "p{p:05},t{t},{:.2},{h:.3},25,20,20,628.3\n",
                1.0 + 0.1 * t as f64
            ));
        }
    }
    s
}

/// The run manifest of an output folder.
pub fn manifest(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("manifest.json")).expect("manifest exists"))
        .expect("manifest is JSON")
}

/// Per-stage count from a manifest.
pub fn count(manifest: &serde_json::Value, stage: &str, field: &str) -> u64 {
    manifest["stages"]
        .as_array()
        .expect("stages")
        .iter()
        .find(|s| s["id"] == stage)
        .and_then(|s| s[field].as_u64())
        .unwrap_or_else(|| panic!("stage {stage} field {field} in manifest"))
}

/// All files below a folder (recursively), relative, sorted.
pub fn files_below(dir: &Path) -> Vec<String> {
    fn walk(base: &Path, d: &Path, out: &mut Vec<String>) {
        if let Ok(entries) = std::fs::read_dir(d) {
            for e in entries.flatten() {
                let p = e.path();
                if p.is_dir() {
                    walk(base, &p, out);
                } else {
                    out.push(p.strip_prefix(base).unwrap().display().to_string());
                }
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// The rows of a Parquet file or of a sharded table's folder (its
/// `shard=K/part-0.parquet` files), each as its cells' text (exact for
/// floats), sorted.
pub fn rows_of(path: &Path) -> Vec<String> {
    let files: Vec<PathBuf> = if path.is_dir() {
        files_below(path)
            .into_iter()
            .filter(|f| f.starts_with("shard=") && f.ends_with("/part-0.parquet"))
            .map(|f| path.join(f))
            .collect()
    } else {
        vec![path.to_path_buf()]
    };
    let mut rows = Vec::new();
    for f in files {
        for b in spindle_pipeline::tableio::read_parquet(&f).unwrap() {
            for i in 0..b.num_rows() {
                let cells: Vec<String> = b
                    .columns()
                    .iter()
                    .map(|c| arrow::util::display::array_value_to_string(c, i).unwrap())
                    .collect();
                rows.push(cells.join("|"));
            }
        }
    }
    rows.sort();
    rows
}

/// A pipeline of one `sequence` stage `order` reading `sources` (TOML lines
/// of the `[sources]` table) wired as `inputs` (the stage's inline input table).
pub fn sequence_toml(name: &str, out_dir: &str, seed: Option<u64>, sources: &str, inputs: &str) -> String {
    let seed = seed.map(|s| format!("seed = {s}\n")).unwrap_or_default();
    format!(
        "[pipeline]\nname = \"{name}\"\nout_dir = \"{out_dir}\"\n{seed}\n[sources]\n{sources}\n\n[[stage]]\nid = \"order\"\nkind = \"sequence\"\ninputs = {{ {inputs} }}\n"
    )
}
