//! Bad input to the engine: each case gives one clear line on stderr, the
//! documented exit code, and leaves nothing half-written.

mod common;

use common::*;
use std::path::Path;

const HEADER: &str =
    "part,task,width_mm,height_mm,wheel_radius_mm,feed_speed_mm_s,specific_energy_ws_mm3,spindle_speed_rad_s\n";

/// Asserts exit code 1, exactly one `error:` line mentioning `needle`, and no output folder.
fn fails_to_start(dir: &Path, pipeline: &Path, needle: &str) -> String {
    let out = spindle(&["run", pipeline.to_str().unwrap(), "--quiet"]);
    let err = stderr(&out);
    assert_eq!(code(&out), 1, "exit code, stderr: {err}");
    let lines: Vec<_> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one line: {err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    assert!(err.contains(needle), "expected '{needle}' in: {err}");
    assert!(!dir.join("out").exists(), "nothing written");
    err
}

fn pipeline_with(dir: &Path, sources: &str, stages: &str) -> std::path::PathBuf {
    write_pipeline(
        dir,
        &format!("[pipeline]\nname = \"t\"\nout_dir = \"out\"\n\n[sources]\n{sources}\n{stages}"),
    )
}

const STAGE: &str = "[[stage]]\nid = \"forces\"\nkind = \"deburr_forces\"\ninputs = { burrs = \"burrs\" }\n";

#[test]
fn malformed_toml_names_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_pipeline(
        dir.path(),
        "[pipeline]\nname = \"t\"\nout_dir = \"out\"\n[[stage]\nid = 1\n",
    );
    let err = fails_to_start(dir.path(), &p, "pipeline.toml:4:");
    assert!(err.contains(":4:"), "{err}");
}

#[test]
fn unknown_key_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("b.csv"), HEADER).unwrap();
    let p = pipeline_with(
        dir.path(),
        "burrs = { path = \"b.csv\" }",
        &format!("{STAGE}spindle_speed = 3\n"),
    );
    fails_to_start(
        dir.path(),
        &p,
        "stage 'forces': parameters of kind 'deburr_forces': unknown field `spindle_speed`",
    );
}

#[test]
fn unknown_stage_kind_lists_valid_kinds() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("b.csv"), HEADER).unwrap();
    let p = pipeline_with(
        dir.path(),
        "burrs = { path = \"b.csv\" }",
        "[[stage]]\nid = \"x\"\nkind = \"deburr_force\"\ninputs = { burrs = \"burrs\" }\n",
    );
    let err = fails_to_start(
        dir.path(),
        &p,
        "stage 'x' field 'kind': unknown kind 'deburr_force'; valid kinds: ",
    );
    assert!(err.contains("deburr_forces") && err.contains("movement_costs"), "{err}");
}

#[test]
fn unknown_input_reference_names_stage_and_field() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("b.csv"), HEADER).unwrap();
    let p = pipeline_with(
        dir.path(),
        "burrs = { path = \"b.csv\" }",
        "[[stage]]\nid = \"forces\"\nkind = \"deburr_forces\"\ninputs = { burrs = \"burs\" }\n",
    );
    fails_to_start(
        dir.path(),
        &p,
        "stage 'forces' field 'inputs.burrs': 'burs' is neither a source nor a stage",
    );
}

#[test]
fn kind_mismatch_names_the_expected_input() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("b.csv"), HEADER).unwrap();
    let p = pipeline_with(
        dir.path(),
        "burrs = { path = \"b.csv\" }",
        &format!("{STAGE}\n[[stage]]\nid = \"again\"\nkind = \"deburr_forces\"\ninputs = {{ burrs = \"forces\" }}\noutputs = {{ deburr_forces = \"f2\" }}\n"),
    );
    fails_to_start(
        dir.path(),
        &p,
        "stage 'again' field 'inputs.burrs': stage 'forces' gives table 'deburr_forces', expected table 'burrs'",
    );
}

#[test]
fn duplicate_stage_ids_are_rejected() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("b.csv"), HEADER).unwrap();
    let p = pipeline_with(dir.path(), "burrs = { path = \"b.csv\" }", &format!("{STAGE}\n{STAGE}"));
    let out = spindle(&["validate", p.to_str().unwrap()]);
    assert_eq!(code(&out), 1);
    assert!(
        stderr(&out).contains("stage 'forces' field 'id': duplicate stage id"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn missing_source_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = pipeline_with(dir.path(), "burrs = { path = \"nowhere.csv\" }", STAGE);
    fails_to_start(dir.path(), &p, "source 'burrs': file not found:");
}

#[test]
fn csv_missing_column() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("b.csv"), "part,task,width_mm\np,t,1\n").unwrap();
    let p = pipeline_with(dir.path(), "burrs = { path = \"b.csv\" }", STAGE);
    fails_to_start(dir.path(), &p, "missing column 'height_mm' (float64)");
}

#[test]
fn csv_wrong_type() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("b.csv"), format!("{HEADER}p,t,1.0,high,25,20,,\n")).unwrap();
    let p = pipeline_with(dir.path(), "burrs = { path = \"b.csv\" }", STAGE);
    fails_to_start(dir.path(), &p, "high");
}

#[test]
fn parquet_wrong_type_names_the_column() {
    use arrow::array::{ArrayRef, Float64Array, StringArray};
    use arrow::datatypes::{DataType, Field, Schema};
    use std::sync::Arc;
    let dir = tempfile::tempdir().unwrap();
    let cols = ["task", "width_mm", "height_mm", "wheel_radius_mm", "feed_speed_mm_s"];
    let schema = Arc::new(Schema::new(
        cols.iter()
            .map(|c| {
                Field::new(
                    *c,
                    if *c == "task" || *c == "height_mm" {
                        DataType::Utf8
                    } else {
                        DataType::Float64
                    },
                    false,
                )
            })
            .collect::<Vec<_>>(),
    ));
    let arrays: Vec<ArrayRef> = cols
        .iter()
        .map(|c| -> ArrayRef {
            if *c == "task" || *c == "height_mm" {
                Arc::new(StringArray::from(vec!["x"]))
            } else {
                Arc::new(Float64Array::from(vec![1.0]))
            }
        })
        .collect();
    let batch = arrow::record_batch::RecordBatch::try_new(schema.clone(), arrays).unwrap();
    let file = std::fs::File::create(dir.path().join("b.parquet")).unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(file, schema, None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
    let p = pipeline_with(dir.path(), "burrs = { path = \"b.parquet\" }", STAGE);
    fails_to_start(dir.path(), &p, "column 'height_mm' has type Utf8, expected float64");
}

#[test]
fn nan_and_inf_rows_are_row_level_errors_and_the_rest_completes() {
    let dir = tempfile::tempdir().unwrap();
    let csv = format!(
        "{HEADER}a,t1,1.0,0.5,25,20,20,628\na,t2,NaN,0.5,25,20,20,628\nb,t1,1.0,0.5,25,inf,20,628\nc,t1,1.0,30,25,20,20,628\nd,t1,1.0,0.5,25,20,20,628\n"
    );
    std::fs::write(dir.path().join("b.csv"), csv).unwrap();
    let p = pipeline_with(dir.path(), "burrs = { path = \"b.csv\" }", STAGE);
    let out = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&out), 2, "{}", stderr(&out));
    assert_eq!(stderr(&out).lines().count(), 1, "{}", stderr(&out));
    let out_dir = dir.path().join("out");
    let csv_out = dir.path().join("errors.csv");
    let q = spindle(&[
        "query",
        out_dir.to_str().unwrap(),
        "SELECT part, message FROM errors ORDER BY part",
        "--out",
        csv_out.to_str().unwrap(),
    ]);
    assert_eq!(code(&q), 0, "{}", stderr(&q));
    let text = std::fs::read_to_string(&csv_out).unwrap();
    assert!(
        text.contains("data row 2") && text.contains("width_mm is not finite"),
        "{text}"
    );
    assert!(
        text.contains("data row 3") && text.contains("feed_speed_mm_s is not finite"),
        "{text}"
    );
    assert!(
        text.contains("data row 4") && text.contains("must be below wheel_radius_mm"),
        "{text}"
    );
    let parts_csv = dir.path().join("parts.csv");
    let ok = spindle(&[
        "query",
        out_dir.to_str().unwrap(),
        "SELECT part FROM deburr_forces ORDER BY part",
        "--out",
        parts_csv.to_str().unwrap(),
    ]);
    assert_eq!(code(&ok), 0, "{}", stderr(&ok));
    assert_eq!(
        std::fs::read_to_string(&parts_csv).unwrap(),
        "part\na\nd\n",
        "the valid rows of a and d are computed"
    );
}

#[test]
fn unwritable_out_dir() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("b.csv"), format!("{HEADER}p,t,1.0,0.5,25,20,,\n")).unwrap();
    std::fs::write(dir.path().join("blocker"), "a file where a folder should be").unwrap();
    let p = write_pipeline(
        dir.path(),
        &format!(
            "[pipeline]\nname = \"t\"\nout_dir = \"blocker/out\"\n\n[sources]\nburrs = {{ path = \"b.csv\" }}\n{STAGE}"
        ),
    );
    let out = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&out), 1);
    let err = stderr(&out);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("out_dir") && err.contains("blocker/out"), "{err}");
}

#[test]
fn all_problems_are_reported_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let p = pipeline_with(
        dir.path(),
        "burrs = { path = \"nowhere.csv\" }",
        "[[stage]]\nid = \"a\"\nkind = \"nope\"\n\n[[stage]]\nid = \"b\"\nkind = \"deburr_forces\"\ninputs = { burrs = \"missing\" }\n",
    );
    let out = spindle(&["validate", p.to_str().unwrap()]);
    assert_eq!(code(&out), 1);
    assert_eq!(stderr(&out).lines().count(), 3, "{}", stderr(&out));
}

/// Runs `spindle run PIPELINE --shard SHARD` with no shard variables in the
/// environment but `env` (see `SHARD_VARS`); asserts exit code 1, one `error:` line with
/// `needle`, and that the files below `dir` did not change.
fn shard_refused(dir: &Path, pipeline: &Path, shard: &str, env: &[(&str, &str)], needle: &str) {
    let before = files_below(dir);
    let mut cmd = command(env!("CARGO_BIN_EXE_spindle"));
    cmd.args(["run", pipeline.to_str().unwrap(), "--quiet", "--shard", shard]);
    let out = cmd.envs(env.iter().copied()).output().unwrap();
    let err = stderr(&out);
    assert_eq!(code(&out), 1, "--shard {shard}: {err}");
    let lines: Vec<_> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one line: {err}");
    assert!(
        lines[0].starts_with("error: ") && err.contains(needle),
        "expected '{needle}' in: {err}"
    );
    assert_eq!(files_below(dir), before, "--shard {shard}: nothing written");
}

#[test]
fn bad_shards_are_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("b.csv"), burrs_csv(8, 1)).unwrap();
    let p = pipeline_with(dir.path(), "burrs = { path = \"b.csv\" }", STAGE);
    let d = dir.path();
    shard_refused(d, &p, "3/3", &[], "--shard '3/3': expected K/N with 0 <= K < N");
    shard_refused(d, &p, "0/0", &[], "--shard '0/0': expected K/N with 0 <= K < N");
    shard_refused(d, &p, "auto", &[], "neither SLURM_ARRAY_TASK_ID");
    shard_refused(
        d,
        &p,
        "auto",
        &[("JOB_COMPLETION_INDEX", "1")],
        "set SPINDLE_SHARD_COUNT",
    );
    shard_refused(
        d,
        &p,
        "auto",
        &[("SLURM_ARRAY_TASK_ID", "4"), ("SLURM_ARRAY_TASK_COUNT", "4")],
        "--shard '4/4'",
    );
    assert!(!d.join("out").exists());

    let first = spindle(&["run", p.to_str().unwrap(), "--quiet", "--shard", "0/2"]);
    assert_eq!(code(&first), 0, "{}", stderr(&first));
    shard_refused(
        d,
        &p,
        "1/3",
        &[],
        "holds shards of a 2-way split (manifest-shard-0-of-2.json)",
    );
    let edited = std::fs::read_to_string(&p).unwrap() + "# edited\n";
    std::fs::write(&p, edited).unwrap();
    shard_refused(
        d,
        &p,
        "1/2",
        &[],
        "manifest-shard-0-of-2.json comes from another version of the pipeline file",
    );
}
