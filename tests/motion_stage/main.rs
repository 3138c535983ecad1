//! End-to-end tests of the `movement_costs` stage (thesis ch. 3): the demo
//! catalog through a pipeline, the MCAP motions, caching, and per-part
//! failure isolation; and of `configuration_costs` with its
//! configuration-consistent tour.

#[path = "../common/mod.rs"]
mod common;
mod compliance;
mod configurations;

use common::*;
use spindle_pipeline::mcapio::{read_messages, JointState};
use spindle_pipeline::tableio::read_parquet;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

fn costs_pipeline(dir: &Path, parts: &Path, extra: &str) -> std::path::PathBuf {
    costs_pipeline_from(dir, parts, "toml", extra)
}

/// `spindle query <out> <sql> --out <csv>`.
fn query(out: &Path, sql: &str, csv: &Path) -> std::process::Output {
    spindle(&["query", out.to_str().unwrap(), sql, "--out", csv.to_str().unwrap()])
}

/// Converts the catalog `parts` (`format`) into catalog tables in `dir/tables`.
fn convert_catalog(dir: &Path, parts: &Path, format: &str) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = write_pipeline(
        dir,
        &format!(
            r#"[pipeline]
name = "convert"
out_dir = "tables"

[sources]
parts = {{ path = "{}", format = "{format}" }}

[[stage]]
id = "tables"
kind = "catalog_tables"
inputs = {{ parts = "parts" }}
"#,
            parts.display()
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 0, "{}", stderr(&run));
    dir.join("tables")
}

/// A whole output table as one batch (`table`: the file stem; an empty
/// file must carry its table's own name).
fn whole(out: &Path, table: &str) -> arrow::array::RecordBatch {
    let batches = read_parquet(&out.join(format!("{table}.parquet"))).unwrap();
    let schema = match batches.first() {
        Some(b) => b.schema(),
        None => std::sync::Arc::new(spindle_schemas::table(table).unwrap().arrow_schema()),
    };
    arrow::compute::concat_batches(&schema, &batches).unwrap()
}

#[test]
fn demo_catalog_costs_every_pair_and_writes_ros2_motions() {
    let dir = tempfile::tempdir().unwrap();
    let p = costs_pipeline(dir.path(), &repo().join("datasets/catalogs/demo"), "");
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 0, "{}", stderr(&run));
    let out = dir.path().join("out");

    let costs = read_parquet(&out.join("costs.parquet")).unwrap();
    let rows: usize = costs.iter().map(|b| b.num_rows()).sum();
    assert_eq!(rows, 3 * 15, "three parts of six tasks: 15 unordered pairs each");
    let reach: usize = read_parquet(&out.join("task_reach.parquet"))
        .unwrap()
        .iter()
        .map(|b| b.num_rows())
        .sum();
    assert_eq!(reach, 18);
    for b in &costs {
        let time = spindle_pipeline::data::f64_col(b, "time_s").unwrap();
        let feasible = b
            .column_by_name("feasible")
            .unwrap()
            .as_any()
            .downcast_ref::<arrow::array::BooleanArray>()
            .unwrap();
        for i in 0..b.num_rows() {
            use arrow::array::Array;
            assert_eq!(feasible.value(i), !time.is_null(i), "a time exactly for feasible pairs");
            if feasible.value(i) {
                assert!(time.value(i) > 0.0 && time.value(i) < 10.0);
            }
        }
    }

    let mcaps: Vec<_> = files_below(&out.join("costs/motions"));
    assert!(!mcaps.is_empty(), "motions written");
    let bytes = std::fs::read(out.join("costs/motions").join(&mcaps[0])).unwrap();
    let msgs = read_messages(&mcaps[0], &bytes).unwrap();
    assert!(!msgs.is_empty());
    assert!(msgs
        .iter()
        .all(|m| m.schema == "sensor_msgs/msg/JointState" && m.topic.ends_with("/joint_states")));
    let first = JointState::from_cdr(&msgs[0].data).unwrap();
    assert_eq!(first.name.len(), 6);
    assert_eq!(first.position.len(), 6);

    let again = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&again), 0);
    let m = manifest(&out);
    assert_eq!(count(&m, "costs", "cached"), 3);
}

#[test]
fn a_bad_part_is_recorded_and_the_rest_of_the_catalog_completes() {
    let dir = tempfile::tempdir().unwrap();
    let catalog = dir.path().join("parts");
    std::fs::create_dir(&catalog).unwrap();
    std::fs::copy(
        repo().join("datasets/catalogs/demo/gen00000.toml"),
        catalog.join("good.toml"),
    )
    .unwrap();
    let good = std::fs::read_to_string(catalog.join("good.toml")).unwrap();
    let nan = good.replacen("id = \"gen00000\"", "id = \"nan-part\"", 1).replacen(
        "position_mm = [",
        "position_mm = [nan, ",
        1,
    );
    let nan = nan.replacen("[nan, ", "[nan, 0.0, 0.0]\n#", 1);
    std::fs::write(catalog.join("nan.toml"), nan).unwrap();
    std::fs::write(catalog.join("broken.toml"), "id = \"broken\"\nrobot = [\n").unwrap();
    let p = costs_pipeline(dir.path(), &catalog, "method = \"direct\"\n");
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let out = dir.path().join("out");
    let csv = dir.path().join("errors.csv");
    let q = query(&out, "SELECT part, message FROM errors ORDER BY part", &csv);
    assert_eq!(code(&q), 0, "{}", stderr(&q));
    let errors = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<_> = errors.lines().collect();
    assert_eq!(lines.len(), 3, "header + two failed parts: {errors}");
    assert!(
        lines[1].starts_with("broken,") && lines[1].contains("broken.toml"),
        "{errors}"
    );
    assert!(lines[2].starts_with("nan-part,"), "{errors}");
    let parts = dir.path().join("parts.csv");
    let q = query(&out, "SELECT DISTINCT part FROM costs", &parts);
    assert_eq!(code(&q), 0);
    assert_eq!(std::fs::read_to_string(&parts).unwrap(), "part\ngen00000\n");
}

#[test]
fn unknown_robot_in_a_part_fails_that_part_only() {
    let dir = tempfile::tempdir().unwrap();
    let catalog = dir.path().join("parts");
    std::fs::create_dir(&catalog).unwrap();
    let good = std::fs::read_to_string(repo().join("datasets/catalogs/demo/gen00001.toml")).unwrap();
    std::fs::write(catalog.join("a.toml"), &good).unwrap();
    let other = good.replacen("id = \"gen00001\"", "id = \"other-robot\"", 1).replacen(
        "robot = \"viper_s650\"",
        "robot = \"kuka_kr180_r2500\"",
        1,
    );
    std::fs::write(catalog.join("b.toml"), other).unwrap();
    let p = costs_pipeline(dir.path(), &catalog, "method = \"direct\"\n");
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let csv = dir.path().join("errors.csv");
    query(&dir.path().join("out"), "SELECT part FROM errors", &csv);
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "part\nother-robot\n");
}

#[test]
fn section_4_3_part_costs_tour_and_cycle_assembled() {
    let dir = tempfile::tempdir().unwrap();
    let p = costs_pipeline(
        dir.path(),
        &repo().join("datasets/scenes/real_43_viper.toml"),
        r#"
[[stage]]
id = "tour"
kind = "sequence"
inputs = { costs = "costs.costs" }

[[stage]]
id = "cycle"
kind = "trajectories"
inputs = { tours = "tour.tours", motions = "costs.motion_samples", robot = "robot" }
"#,
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 0, "{}", stderr(&run));
    let out = dir.path().join("out");
    let csv = dir.path().join("c.csv");
    let q = query(&out, "SELECT c.part, c.cycle_time_s, s.cycle_time_s AS tour_s, c.legs, c.missing_legs FROM cycles c JOIN tour_summary s ON c.part = s.part", &csv);
    assert_eq!(code(&q), 0, "{}", stderr(&q));
    let text = std::fs::read_to_string(&csv).unwrap();
    let row: Vec<&str> = text.lines().nth(1).expect("one part").split(',').collect();
    assert_eq!(row[0], "real_43");
    let (cycle, tour): (f64, f64) = (row[1].parse().unwrap(), row[2].parse().unwrap());
    assert!((cycle - tour).abs() < 1e-9, "cycle {cycle} = tour {tour}");
    assert_eq!(row[3], "19", "closed tour of 19 tasks");
    assert_eq!(row[4], "0", "every leg has its motion");

    let bytes = std::fs::read(out.join("cycle/cycle/real_43.mcap")).unwrap();
    let msgs = read_messages("real_43.mcap", &bytes).unwrap();
    let stamps: Vec<u64> = msgs.iter().map(|m| m.log_time_ns).collect();
    assert!(
        stamps.windows(2).all(|w| w[0] <= w[1]),
        "one monotone clock over the cycle"
    );
    let end_s = *stamps.last().unwrap() as f64 * 1e-9;
    assert!(
        end_s <= cycle + 1e-6 && end_s > 0.5 * cycle,
        "the cycle spans its time: {end_s} of {cycle}"
    );
}

#[test]
fn catalog_as_parquet_tables_gives_identical_costs() {
    let dir = tempfile::tempdir().unwrap();
    let demo = repo().join("datasets/catalogs/demo");
    let tables = convert_catalog(&dir.path().join("convert"), &demo, "toml");
    let rows = |t: &str| whole(&tables, t).num_rows();
    assert_eq!(
        [rows("catalog_parts"), rows("catalog_obstacles"), rows("catalog_tasks")],
        [3, 9, 18],
        "three parts: two blocks and the table, six tasks each"
    );
    // Tables -> parts -> tables is the identity too.
    let again = convert_catalog(&dir.path().join("again"), &tables, "parquet");
    for t in [
        "catalog_parts",
        "catalog_obstacles",
        "catalog_tasks",
        "catalog_connections",
        "catalog_homes",
    ] {
        assert_eq!(whole(&tables, t), whole(&again, t), "{t}");
    }

    let (a, b) = (dir.path().join("toml"), dir.path().join("parquet"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    for (d, p) in [
        (&a, costs_pipeline(&a, &demo, "")),
        (&b, costs_pipeline_from(&b, &tables, "parquet", "")),
    ] {
        let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
        assert_eq!(code(&run), 0, "{}: {}", d.display(), stderr(&run));
    }
    for t in ["costs", "task_reach", "via_points", "motion_samples"] {
        assert_eq!(whole(&a.join("out"), t), whole(&b.join("out"), t), "{t}");
    }
    let again = spindle(&["run", b.join("pipeline.toml").to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&again), 0);
    assert_eq!(count(&manifest(&b.join("out")), "costs", "cached"), 3);
}

#[test]
fn a_bad_catalog_row_fails_its_part_and_names_table_row_and_field() {
    use arrow::array::{Array, ArrayRef, StringArray};
    use std::sync::Arc;
    let dir = tempfile::tempdir().unwrap();
    let tables = convert_catalog(
        &dir.path().join("convert"),
        &repo().join("datasets/catalogs/demo"),
        "toml",
    );
    let obstacles = whole(&tables, "catalog_obstacles");
    let part = spindle_pipeline::data::str_col(&obstacles, "part").unwrap();
    let row = (0..part.len()).find(|&i| part.value(i) == "gen00001").unwrap();
    let shape = spindle_pipeline::data::str_col(&obstacles, "shape").unwrap();
    let bad: ArrayRef = Arc::new(StringArray::from_iter_values((0..shape.len()).map(|i| {
        if i == row {
            "sphere"
        } else {
            shape.value(i)
        }
    })));
    let mut columns = obstacles.columns().to_vec();
    columns[obstacles.schema().index_of("shape").unwrap()] = bad;
    let def = spindle_schemas::table("catalog_obstacles").unwrap();
    let batch = arrow::array::RecordBatch::try_new(Arc::new(def.arrow_schema()), columns).unwrap();
    spindle_pipeline::tableio::write_table(&tables.join("catalog_obstacles.parquet"), def, &[batch]).unwrap();

    let p = costs_pipeline_from(dir.path(), &tables, "parquet", "");
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let out = dir.path().join("out");
    let errors = whole(&out, "errors");
    assert_eq!(errors.num_rows(), 1);
    let message = spindle_pipeline::data::str_col(&errors, "message").unwrap().value(0);
    assert_eq!(
        spindle_pipeline::data::str_col(&errors, "part").unwrap().value(0),
        "gen00001"
    );
    assert!(
        message.contains(&format!(
            "catalog_obstacles.parquet: row {}: field 'shape': unknown shape 'sphere'; expected box, planes, half_space or mesh",
            row + 1
        )),
        "{message}"
    );
    let costs = whole(&out, "costs");
    let parts = spindle_pipeline::data::str_col(&costs, "part").unwrap();
    let mut names: Vec<&str> = (0..parts.len()).map(|i| parts.value(i)).collect();
    names.dedup();
    assert_eq!(names, ["gen00000", "gen00002"]);
}
