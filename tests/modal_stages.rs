//! End-to-end tests of the modal stages (issue 6, thesis 5.2, Table 13):
//! the pipeline `frf -> modal_fit -> joint_stiffness` on the demo recording,
//! the `spindle modal` CLI (JSON, MCAP convert round trip, UFF round trip,
//! the measured beam) and bad input, each one clear line with the
//! documented exit code.

mod common;

use arrow::array::{Array, Float64Array, Int64Array, StringArray};
use common::*;
use spindle_modal::stiffness::joint_stiffness_n_m_per_rad;
use spindle_modal::synth::{VIPER_FREQ_HZ, VIPER_ZETA};
use spindle_pipeline::tableio::read_parquet;
use std::path::{Path, PathBuf};

fn demo_csv() -> PathBuf {
    repo().join("datasets/modal/demo_viper_t1.csv")
}

fn fixture(name: &str) -> PathBuf {
    repo().join("tests/data/modal").join(name)
}

fn modal_pipeline(dir: &Path, recordings: &Path) -> PathBuf {
    write_pipeline(
        dir,
        &format!(
            r#"[pipeline]
name = "modal"
out_dir = "out"
seed = 7

[sources]
recordings = {{ path = "{}", format = "csv" }}

[[stage]]
id = "frf"
kind = "frf"
inputs = {{ recordings = "recordings" }}

[[stage]]
id = "fit"
kind = "modal_fit"
inputs = {{ frf = "frf.frf" }}
uff = true

[[stage]]
id = "stiffness"
kind = "joint_stiffness"
inputs = {{ modes = "fit.modes" }}
"#,
            recordings.display()
        ),
    )
}

/// (freq_hz, zeta) of every mode, in mode order.
fn modes_of(path: &Path) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for b in read_parquet(path).unwrap() {
        let f = b
            .column_by_name("freq_hz")
            .unwrap()
            .as_any()
            .downcast_ref::<Float64Array>()
            .unwrap()
            .clone();
        let z = b
            .column_by_name("zeta")
            .unwrap()
            .as_any()
            .downcast_ref::<Float64Array>()
            .unwrap()
            .clone();
        out.extend((0..b.num_rows()).map(|i| (f.value(i), z.value(i))));
    }
    out
}

/// The crate's tolerances on the demo recording: frequency 0.1 %, damping 2 % relative.
fn assert_table_13_modes(modes: &[(f64, f64)]) {
    assert_eq!(modes.len(), 5, "five modes, no spurious ones: {modes:?}");
    for ((f, z), (f0, z0)) in modes.iter().zip(VIPER_FREQ_HZ.iter().zip(VIPER_ZETA)) {
        assert!((f - f0).abs() / f0 <= 1e-3, "{f} Hz vs {f0} Hz");
        assert!((z - z0).abs() / z0 <= 0.02, "zeta {z} vs {z0} at {f0} Hz");
    }
}

fn json_modes(stdout: &str) -> Vec<(f64, f64)> {
    let v: serde_json::Value = serde_json::from_str(stdout).expect("--json prints JSON");
    v["modes"]
        .as_array()
        .expect("modes array")
        .iter()
        .map(|m| (m["freq_hz"].as_f64().unwrap(), m["zeta"].as_f64().unwrap()))
        .collect()
}

fn cli_json(args: &[&str]) -> (serde_json::Value, Vec<(f64, f64)>) {
    let out = spindle(args);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    let text = stdout(&out);
    (serde_json::from_str(&text).unwrap(), json_modes(&text))
}

#[test]
fn table_13_pipeline_end_to_end_then_fully_cached() {
    let dir = tempfile::tempdir().unwrap();
    let p = modal_pipeline(dir.path(), &demo_csv());
    let first = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&first), 0, "{}", stderr(&first));
    let out = dir.path().join("out");
    assert_table_13_modes(&modes_of(&out.join("modes.parquet")));

    let frf = read_parquet(&out.join("frf.parquet")).unwrap();
    let rows: usize = frf.iter().map(|b| b.num_rows()).sum();
    let nulls: usize = frf
        .iter()
        .map(|b| b.column_by_name("coherence").unwrap().null_count())
        .sum();
    assert_eq!(nulls, 0, "time data carries coherence");
    assert_eq!(rows, 33 * 1025, "33 channels on the 1025 lines of a 2048-sample block");
    let blows = &read_parquet(&out.join("blows.parquet")).unwrap()[0];
    assert_eq!(blows.num_rows(), 3, "three blows reported");

    let stiffness = &read_parquet(&out.join("stiffness.parquet")).unwrap()[0];
    assert_eq!(stiffness.num_rows(), 5, "Table 13's five joints");
    let col = |n: &str| {
        stiffness
            .column_by_name(n)
            .unwrap()
            .as_any()
            .downcast_ref::<Float64Array>()
            .unwrap()
            .clone()
    };
    let (f, inertia, k) = (col("freq_hz"), col("inertia_kg_m2"), col("stiffness_n_m_per_rad"));
    let joints = stiffness
        .column_by_name("joint")
        .unwrap()
        .as_any()
        .downcast_ref::<Int64Array>()
        .unwrap();
    let modes = stiffness
        .column_by_name("mode")
        .unwrap()
        .as_any()
        .downcast_ref::<Int64Array>()
        .unwrap();
    for i in 0..5 {
        assert!((k.value(i) - joint_stiffness_n_m_per_rad(f.value(i), inertia.value(i))).abs() < 1e-9 * k.value(i));
    }
    let joint_4 = (0..5).find(|&i| joints.value(i) == 4).unwrap();
    assert_eq!(modes.value(joint_4), 5, "joint 4 dominates the 92.5 Hz mode (Table 13)");

    for side in ["stabilization.svg", "frf_fit.svg"] {
        let svg = std::fs::read_to_string(out.join("fit/demo_viper_t1").join(side)).unwrap();
        assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{side} is SVG");
    }
    let uff55 = std::fs::read_to_string(out.join("fit/demo_viper_t1/modes.uff")).unwrap();
    assert_eq!(
        uff55.lines().filter(|l| l.trim() == "55").count(),
        5,
        "one dataset 55 per mode"
    );

    let bytes = |name: &str| std::fs::read(out.join(name)).unwrap();
    let before: Vec<Vec<u8>> = [
        "frf.parquet",
        "modes.parquet",
        "mode_shapes.parquet",
        "stiffness.parquet",
    ]
    .map(bytes)
    .to_vec();
    let second = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&second), 0, "{}", stderr(&second));
    let m = manifest(&out);
    for stage in ["frf", "fit", "stiffness"] {
        assert_eq!(count(&m, stage, "computed"), 0, "{stage} recomputed");
        assert_eq!(count(&m, stage, "cached"), 1, "{stage} not cached");
    }
    let after: Vec<Vec<u8>> = [
        "frf.parquet",
        "modes.parquet",
        "mode_shapes.parquet",
        "stiffness.parquet",
    ]
    .map(bytes)
    .to_vec();
    assert!(before == after, "cached rerun writes the same bytes");
}

#[test]
fn cli_json_prints_the_table_13_modes_and_writes_the_tables() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let (doc, modes) = cli_json(&[
        "modal",
        demo_csv().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_table_13_modes(&modes);
    assert_eq!(doc["modes"][0]["recording"], "demo_viper_t1");
    assert!(doc["modes"][0]["stability"].as_f64().unwrap() > 0.5);
    for f in [
        "frf.parquet",
        "blows.parquet",
        "modes.parquet",
        "mode_shapes.parquet",
        "demo_viper_t1/stabilization.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} written");
    }
    assert_table_13_modes(&modes_of(&out.join("modes.parquet")));
}

#[test]
fn mcap_convert_round_trip_gives_the_same_modes() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("demo_viper_t1.mcap");
    let conv = spindle(&["modal", "convert", demo_csv().to_str().unwrap(), mcap.to_str().unwrap()]);
    assert_eq!(code(&conv), 0, "{}", stderr(&conv));
    let msgs = spindle_pipeline::mcapio::read_messages("m", &std::fs::read(&mcap).unwrap()).unwrap();
    assert_eq!(msgs.len(), 34 * 3, "one message per sensor channel and blow");
    assert!(msgs.iter().all(|m| m.schema == "spindle.modal.Samples"));

    let (_, from_csv) = cli_json(&[
        "modal",
        demo_csv().to_str().unwrap(),
        "--out",
        dir.path().join("a").to_str().unwrap(),
        "--json",
    ]);
    let (_, from_mcap) = cli_json(&[
        "modal",
        mcap.to_str().unwrap(),
        "--out",
        dir.path().join("b").to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(from_csv.len(), from_mcap.len());
    for ((f1, z1), (f2, z2)) in from_csv.iter().zip(&from_mcap) {
        assert!(
            (f1 - f2).abs() <= 1e-9 * f1 && (z1 - z2).abs() <= 1e-9 * z1,
            "{f1}/{z1} vs {f2}/{z2}"
        );
    }
}

#[test]
fn uff58_frfs_written_by_modal_fit_are_fitted_again_as_measured_frfs() {
    let dir = tempfile::tempdir().unwrap();
    let first = dir.path().join("a");
    let (doc, modes) = cli_json(&[
        "modal",
        demo_csv().to_str().unwrap(),
        "--out",
        first.to_str().unwrap(),
        "--json",
        "--uff",
    ]);
    let band = &doc["recordings"][0]["band_hz"];
    let config = dir.path().join("band.toml");
    std::fs::write(&config, format!("[fit]\nband_hz = [{}, {}]\n", band[0], band[1])).unwrap();
    let uff = first.join("demo_viper_t1/frf.uff");
    let (doc2, again) = cli_json(&[
        "modal",
        uff.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
        "--out",
        dir.path().join("b").to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(doc2["recordings"][0]["channels"], 33, "33 FRFs read back from UFF 58");
    assert_eq!(modes.len(), again.len());
    for ((f1, z1), (f2, z2)) in modes.iter().zip(&again) {
        assert!(
            (f1 - f2).abs() <= 1e-6 * f1 && (z1 - z2).abs() <= 1e-4 * z1,
            "{f1}/{z1} vs {f2}/{z2}"
        );
    }
}

#[test]
fn section_5_2_measured_beam_text_frfs_through_the_cli() {
    let Some(shared) = shared_datasets() else {
        return;
    };
    let beam = shared.join("modal/modelab_beam");
    let files: Vec<String> = (1..=9)
        .map(|k| {
            beam.join(format!("ASCII0000{k}/Hxysv0000{k}.txt.gz"))
                .display()
                .to_string()
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("beam.toml");
    std::fs::write(&config, "[fit]\nband_hz = [65.0, 1000.0]\n").unwrap();
    let out = dir.path().join("o");
    let mut args = vec!["modal"];
    args.extend(files.iter().map(String::as_str));
    args.extend([
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let (doc, modes) = cli_json(&args);
    assert_eq!(
        doc["recordings"][0]["recording"], "modelab_beam",
        "the nine exports form one test"
    );
    assert_eq!(doc["recordings"][0]["channels"], 9);
    // Reference frequencies of the dataset README (sdypy-EMA), tolerance 0.1 Hz.
    let reference = [111.993, 306.852, 596.367, 974.179];
    assert_eq!(modes.len(), 4, "{modes:?}");
    for ((f, z), f0) in modes.iter().zip(reference) {
        assert!((f - f0).abs() <= 0.1, "{f} Hz vs {f0} Hz");
        assert!(*z > 0.5e-4 && *z < 2.1e-4, "zeta {z} is of order 1e-4 at {f0} Hz");
    }
    let frf = read_parquet(&out.join("frf.parquet")).unwrap();
    let rows: usize = frf.iter().map(|b| b.num_rows()).sum();
    let nulls: usize = frf
        .iter()
        .map(|b| b.column_by_name("coherence").unwrap().null_count())
        .sum();
    assert_eq!((rows, nulls), (9 * 51_201, rows), "nine exports, no coherence in them");
}

/// One `error:` line on stderr, exit code 1, naming `file` and saying `what`.
fn assert_one_error_line(out: &std::process::Output, file: &str, what: &str) {
    assert_eq!(code(out), 1, "{}", stderr(out));
    let err = stderr(out);
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one line: {err}");
    assert!(
        lines[0].starts_with("error: ") && lines[0].contains(file) && lines[0].contains(what),
        "{err}"
    );
}

#[test]
fn bad_input_missing_force_channel_is_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let run = spindle(&[
        "modal",
        fixture("no_force.csv").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_one_error_line(&run, "no_force.csv", "no force channel");
    assert!(!out.exists(), "nothing written");
}

#[test]
fn bad_input_truncated_mcap_is_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("whole.mcap");
    assert_eq!(
        code(&spindle(&[
            "modal",
            "convert",
            demo_csv().to_str().unwrap(),
            mcap.to_str().unwrap()
        ])),
        0
    );
    let bytes = std::fs::read(&mcap).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
    let out = dir.path().join("o");
    let run = spindle(&["modal", cut.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_one_error_line(&run, "cut.mcap", "truncated");
    assert!(!out.exists(), "nothing written");
}

#[test]
fn bad_input_sample_rate_mismatch_between_files_of_one_test() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let run = spindle(&[
        "modal",
        demo_csv().to_str().unwrap(),
        fixture("fast_2048hz.csv").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_one_error_line(&run, "fast_2048hz.csv", "sample rate");
    assert!(!out.exists(), "nothing written");

    // In a pipeline the mismatched file fails alone: errors.parquet, exit code 2.
    let test = dir.path().join("test");
    std::fs::create_dir(&test).unwrap();
    std::fs::copy(demo_csv(), test.join("t1.csv")).unwrap();
    std::fs::copy(repo().join("datasets/modal/demo_viper_t1.toml"), test.join("t1.toml")).unwrap();
    std::fs::copy(fixture("fast_2048hz.csv"), test.join("t2.csv")).unwrap();
    let p = modal_pipeline(dir.path(), &test);
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let errors = &read_parquet(&dir.path().join("out/errors.parquet")).unwrap()[0];
    assert_eq!(errors.num_rows(), 1);
    let text = |n: &str| {
        errors
            .column_by_name(n)
            .unwrap()
            .as_any()
            .downcast_ref::<StringArray>()
            .unwrap()
            .value(0)
            .to_string()
    };
    assert_eq!((text("stage"), text("part")), ("frf".to_string(), "t2".to_string()));
    assert!(
        text("message").contains("t2.csv") && text("message").contains("sample rate"),
        "{}",
        text("message")
    );
    assert_table_13_modes(&modes_of(&dir.path().join("out/modes.parquet")));
}

#[test]
fn section_5_2_measured_beam_folder_through_the_pipeline() {
    let Some(shared) = shared_datasets() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let p = write_pipeline(
        dir.path(),
        &format!(
            r#"[pipeline]
name = "beam"
out_dir = "out"

[sources]
beam = {{ path = "{}", format = "txt" }}

[[stage]]
id = "frf"
kind = "frf"
inputs = {{ recordings = "beam" }}

[[stage]]
id = "fit"
kind = "modal_fit"
inputs = {{ frf = "frf.frf" }}
band_hz = [65.0, 1000.0]
"#,
            shared.join("modal/modelab_beam").display()
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 0, "setup.csv is skipped for a txt source: {}", stderr(&run));
    let m = manifest(&dir.path().join("out"));
    assert_eq!(count(&m, "frf", "items"), 9, "one item per export");
    assert_eq!(count(&m, "fit", "items"), 1, "the exports form one test");
    let modes = modes_of(&dir.path().join("out/modes.parquet"));
    assert_eq!(modes.len(), 4, "{modes:?}");
    for ((f, _), f0) in modes.iter().zip([111.993, 306.852, 596.367, 974.179]) {
        assert!((f - f0).abs() <= 0.1, "{f} Hz vs {f0} Hz");
    }
}

/// Rows of one column of a written table as strings (nulls empty), in row order.
fn column_text(path: &Path, name: &str) -> Vec<String> {
    let mut out = Vec::new();
    for b in read_parquet(path).unwrap() {
        let c = arrow::util::display::ArrayFormatter::try_new(
            b.column_by_name(name).unwrap().as_ref(),
            &Default::default(),
        )
        .unwrap();
        out.extend((0..b.num_rows()).map(|i| c.value(i).to_string()));
    }
    out
}

#[test]
fn issue_13_tables_clusters_mac_positions_and_pngs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let (_, modes) = cli_json(&[
        "modal",
        demo_csv().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_table_13_modes(&modes);
    for f in ["stabilization", "frf_fit"] {
        let png = std::fs::read(out.join(format!("demo_viper_t1/{f}.png"))).unwrap();
        assert_eq!(&png[..4], b"\x89PNG", "{f}.png beside {f}.svg");
    }
    let kept = column_text(&out.join("pole_clusters.parquet"), "kept");
    let mode = column_text(&out.join("pole_clusters.parquet"), "mode");
    let reason = column_text(&out.join("pole_clusters.parquet"), "reason");
    assert_eq!(
        kept.iter().filter(|k| *k == "true").count(),
        5,
        "one kept cluster per mode"
    );
    for ((k, m), r) in kept.iter().zip(&mode).zip(&reason) {
        assert_eq!(k == "true", !m.is_empty(), "kept clusters name their mode");
        assert!(!r.is_empty(), "every cluster says why");
    }
    let mac = column_text(&out.join("mac.parquet"), "mac");
    assert_eq!(mac.len(), 25, "5 x 5 mode pairs");
    let a = column_text(&out.join("mac.parquet"), "mode_a");
    let b = column_text(&out.join("mac.parquet"), "mode_b");
    for ((a, b), v) in a.iter().zip(&b).zip(&mac) {
        let v: f64 = v.parse().unwrap();
        if a == b {
            assert!((v - 1.0).abs() < 1e-9);
        } else {
            assert!(v < 0.9, "distinct modes {a} and {b}: MAC {v}");
        }
    }
    // Positions and directions from datasets/modal/demo_viper_t1.toml.
    let shapes = out.join("mode_shapes.parquet");
    let (channel, x, z, dz) = (
        column_text(&shapes, "channel"),
        column_text(&shapes, "x_m"),
        column_text(&shapes, "z_m"),
        column_text(&shapes, "dir_z"),
    );
    let i = channel.iter().position(|c| c == "acc_p2_y").unwrap();
    assert_eq!((x[i].as_str(), z[i].as_str()), ("0.105", "0.389"));
    let i = channel.iter().position(|c| c == "acc_p11_z").unwrap();
    assert_eq!(dz[i], "1.0");
    assert_eq!(column_text(&out.join("sensors.parquet"), "point").len(), 33);
    let jitter = column_text(&out.join("blows.parquet"), "time_jitter_s");
    assert!(
        jitter.iter().all(|j| j.parse::<f64>().unwrap() <= 0.55e-10),
        "{jitter:?}"
    );
}

#[test]
fn rates_within_1e_4_are_one_test_and_a_mismatch_names_both_files_and_rates() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(demo_csv()).unwrap();
    // The same test re-exported with 6-decimal stamps and a clock 5e-5 slow.
    let mut slow = String::new();
    for (i, l) in text.lines().enumerate() {
        if i == 0 {
            slow.push_str(l);
        } else {
            let (blow, rest) = l.split_once(',').unwrap();
            let (t, rest) = rest.split_once(',').unwrap();
            let t: f64 = t.parse().unwrap();
            slow.push_str(&format!("{blow},{:.6},{rest}", t * (1.0 + 5e-5)));
        }
        slow.push('\n');
    }
    std::fs::write(dir.path().join("slow.csv"), &slow).unwrap();
    let out = dir.path().join("o");
    let (doc, _) = cli_json(&[
        "modal",
        demo_csv().to_str().unwrap(),
        dir.path().join("slow.csv").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(doc["recordings"].as_array().unwrap().len(), 2);
    let run = spindle(&[
        "modal",
        demo_csv().to_str().unwrap(),
        fixture("fast_2048hz.csv").to_str().unwrap(),
        "--out",
        dir.path().join("o2").to_str().unwrap(),
    ]);
    assert_one_error_line(&run, "fast_2048hz.csv", "demo_viper_t1.csv");
    assert!(
        stderr(&run).contains("2047.99") && stderr(&run).contains("1024 Hz"),
        "{}",
        stderr(&run)
    );
}

#[test]
fn bad_lab_files_are_one_line_naming_file_and_channel() {
    let dir = tempfile::tempdir().unwrap();
    let data = repo().join("stages/modal/tests/data");
    for (file, what) in [
        ("nptdms_no_force.tdms", "acc_p1_x"),
        ("nptdms_truncated.tdms", "truncated TDMS segment"),
    ] {
        let run = spindle(&[
            "modal",
            data.join(file).to_str().unwrap(),
            "--out",
            dir.path().join("o").to_str().unwrap(),
        ]);
        assert_one_error_line(&run, file, what);
    }
    let lvm = dir.path().join("short.lvm");
    std::fs::write(
        &lvm,
        "LabVIEW Measurement\t\nX_Columns\tNo\n***End_of_Header***\t\n\nChannels\t2\nDelta_X\t0.001\t0.001\n***End_of_Header***\t\nforce\tp1_z\n0\t0\n1\n",
    )
    .unwrap();
    let run = spindle(&[
        "modal",
        lvm.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert_one_error_line(&run, "short.lvm", "p1_z");
    assert!(!dir.path().join("o").exists(), "nothing written");
}
