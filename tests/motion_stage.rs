//! End-to-end tests of the `movement_costs` stage (thesis ch. 3): the demo
//! catalog through a pipeline, the MCAP motions, caching, and per-part
//! failure isolation; and of `configuration_costs` with its
//! configuration-consistent tour.

mod common;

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

/// The demo catalog's movement costs under several compliance options, all
/// in one pipeline: `<id>.costs` and `<id>.task_reach` per stage `id` (the
/// RRT-Connect fallback is off: it draws from each stage's own seed, and the
/// stages must differ only in their compliance option).
fn compliance_pipeline(dir: &Path, stages: &[(&str, &str)]) -> std::path::PathBuf {
    let mut text = format!(
        r#"[pipeline]
name = "compliance"
out_dir = "out"
seed = 7

[sources]
parts = {{ path = "{}", format = "toml" }}
burrs = {{ path = "{}" }}
robot = {{ model = "viper_s650" }}

[[stage]]
id = "forces"
kind = "deburr_forces"
inputs = {{ burrs = "burrs" }}
"#,
        repo().join("datasets/catalogs/demo").display(),
        repo().join("datasets/catalogs/demo_burrs.csv").display()
    );
    for (id, option) in stages {
        let compliance = if option.is_empty() {
            String::new()
        } else {
            format!("compliance = {option}\n")
        };
        let forces = if option.is_empty() { "" } else { ", forces = \"forces\"" };
        text.push_str(&format!(
            r#"
[[stage]]
id = "{id}"
kind = "movement_costs"
inputs = {{ parts = "parts", robot = "robot"{forces} }}
redundancy = {{ steps_deg = [30, 5] }}
rrt = {{ enabled = false }}
motions = false
{compliance}outputs = {{ costs = "{id}_costs", via_points = "{id}_via_points", task_reach = "{id}_task_reach", motion_samples = "{id}_motion_samples" }}
"#
        ));
    }
    write_pipeline(dir, &text)
}

/// (feasible, |normal deflection| at A, at B, penalty_s) of every cost row.
fn deflections(out: &Path, table: &str) -> Vec<(bool, Option<f64>, Option<f64>, f64)> {
    use arrow::array::{Array, BooleanArray};
    let b = whole(out, table);
    let feasible = b
        .column_by_name("feasible")
        .unwrap()
        .as_any()
        .downcast_ref::<BooleanArray>()
        .unwrap();
    let a = spindle_pipeline::data::f64_col(&b, "normal_deflection_a_m").unwrap();
    let bb = spindle_pipeline::data::f64_col(&b, "normal_deflection_b_m").unwrap();
    let penalty = spindle_pipeline::data::f64_col(&b, "penalty_s").unwrap();
    let value = |c: &arrow::array::Float64Array, i: usize| (!c.is_null(i)).then(|| c.value(i).abs());
    (0..b.num_rows())
        .map(|i| (feasible.value(i), value(a, i), value(bb, i), penalty.value(i)))
        .collect()
}

#[test]
fn compliance_limit_bounds_every_normal_deflection_and_ignore_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let p = compliance_pipeline(
        dir.path(),
        &[
            ("plain", ""),
            ("ignore", r#"{ policy = "ignore" }"#),
            ("limit", r#"{ policy = "limit", max_normal_mm = 0.2 }"#),
            ("tiny", r#"{ policy = "limit", max_normal_mm = 1e-6 }"#),
            ("weigh", r#"{ policy = "weigh", s_per_mm = 2.0 }"#),
        ],
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 0, "{}", stderr(&run));
    let out = dir.path().join("out");

    // Without the option: no deflections, no penalty; `ignore` reports the
    // deflections of exactly the same choices.
    let plain = deflections(&out, "plain_costs");
    assert!(plain.iter().all(|r| r.1.is_none() && r.2.is_none() && r.3 == 0.0));
    let ignore = deflections(&out, "ignore_costs");
    assert!(ignore.iter().all(|r| !r.0 || (r.1.is_some() && r.2.is_some())));
    let strip = |t: &str| {
        let b = whole(&out, t);
        let keep: Vec<usize> = (0..b.num_columns())
            .filter(|&i| !b.schema().field(i).name().starts_with("normal_deflection"))
            .collect();
        b.project(&keep).unwrap()
    };
    assert_eq!(strip("plain_costs"), strip("ignore_costs"));
    assert_eq!(whole(&out, "plain_task_reach"), whole(&out, "ignore_task_reach"));
    let worst = ignore.iter().flat_map(|r| [r.1, r.2]).flatten().fold(0.0, f64::max);
    assert!(worst > 0.2e-3, "the limit binds: worst without it {worst} m");

    // Limit: every feasible row within it; some task loses every configuration.
    let limit = deflections(&out, "limit_costs");
    assert!(limit.iter().any(|r| r.0));
    for r in limit.iter().filter(|r| r.0) {
        assert!(r.1.unwrap() <= 0.2e-3 && r.2.unwrap() <= 0.2e-3, "{r:?}");
    }
    let reach = whole(&out, "limit_task_reach");
    let reason = spindle_pipeline::data::str_col(&reach, "reason").unwrap();
    use arrow::array::Array;
    let rejected: Vec<&str> = (0..reach.num_rows())
        .filter(|&i| !reason.is_null(i))
        .map(|i| reason.value(i))
        .collect();
    assert!(!rejected.is_empty() && rejected.len() < 18, "{rejected:?}");
    assert!(
        rejected
            .iter()
            .all(|r| r.starts_with("no admissible configuration under the configuration penalty")),
        "{rejected:?}"
    );

    // A limit nothing passes: every task unreachable, no feasible pair.
    assert!(deflections(&out, "tiny_costs").iter().all(|r| !r.0));
    let reach = whole(&out, "tiny_task_reach");
    let reachable = reach
        .column_by_name("reachable")
        .unwrap()
        .as_any()
        .downcast_ref::<arrow::array::BooleanArray>()
        .unwrap();
    assert_eq!(reachable.true_count(), 0);

    // Weigh: the penalty is half of 2 s/mm times the ends' deflections.
    let weigh = deflections(&out, "weigh_costs");
    assert!(weigh.iter().any(|r| r.0 && r.3 > 0.0));
    for r in weigh.iter().filter(|r| r.0) {
        let expected = 0.5 * 2.0e3 * (r.1.unwrap() + r.2.unwrap());
        assert!((r.3 - expected).abs() < 1e-9, "{r:?}");
    }
}

#[test]
fn compliance_option_errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let p = compliance_pipeline(dir.path(), &[("c", r#"{ policy = "limit", s_per_mm = 2.0 }"#)]);
    let v = spindle(&["validate", p.to_str().unwrap()]);
    assert_eq!(code(&v), 1);
    assert!(
        stderr(&v).contains("compliance.s_per_mm is not used by policy 'limit'"),
        "{}",
        stderr(&v)
    );
    let p = compliance_pipeline(
        dir.path(),
        &[("c", r#"{ policy = "weigh", s_per_mm = 2.0, force_n = 20.0 }"#)],
    );
    let v = spindle(&["validate", p.to_str().unwrap()]);
    assert!(
        stderr(&v).contains("give both force_n and equivalent_radius_mm, or neither"),
        "{}",
        stderr(&v)
    );

    // A task without a deburring force fails its part; the others complete.
    let burrs = dir.path().join("burrs.csv");
    let all = std::fs::read_to_string(repo().join("datasets/catalogs/demo_burrs.csv")).unwrap();
    let kept: Vec<&str> = all.lines().filter(|l| !l.starts_with("gen00001,t03,")).collect();
    std::fs::write(&burrs, kept.join("\n")).unwrap();
    let p = compliance_pipeline(dir.path(), &[("c", r#"{ policy = "ignore" }"#)]);
    let text = std::fs::read_to_string(&p).unwrap().replace(
        &repo().join("datasets/catalogs/demo_burrs.csv").display().to_string(),
        &burrs.display().to_string(),
    );
    std::fs::write(&p, text).unwrap();
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let errors = whole(&dir.path().join("out"), "errors");
    assert_eq!(errors.num_rows(), 1);
    let message = spindle_pipeline::data::str_col(&errors, "message").unwrap().value(0);
    assert!(
        message.contains("part gen00001: task t03: no deburring force"),
        "{message}"
    );
}

#[test]
fn movement_costs_parameters_schema_comes_from_the_types() {
    let s = spindle(&["schema", "pipeline"]);
    assert_eq!(code(&s), 0, "{}", stderr(&s));
    let schema: serde_json::Value = serde_json::from_str(&stdout(&s)).unwrap();
    let variants = schema["properties"]["stage"]["items"]["oneOf"].as_array().unwrap();
    let costs = variants
        .iter()
        .find(|v| v["properties"]["kind"]["const"] == "movement_costs")
        .unwrap();
    let props = &costs["properties"];
    // The planner's keys with their defaults, and the adapter's own.
    assert_eq!(props["method"]["default"], "graph");
    assert_eq!(props["redundancy"]["default"]["steps_deg"][0], 60.0);
    assert_eq!(props["motions"]["default"], true);
    let option = props["compliance"].to_string();
    assert!(option.contains("ComplianceOption"), "{option}");
    let defs = &schema["$defs"]["ComplianceOption"]["properties"];
    for key in [
        "policy",
        "max_normal_mm",
        "s_per_mm",
        "force_n",
        "equivalent_radius_mm",
        "stiffness_n_m_per_rad",
        "compliant_joints",
    ] {
        assert!(defs[key]["description"].is_string(), "{key}: {defs}");
    }
}

/// A pipeline over the catalog `parts`: `configuration_costs` stages (id,
/// extra lines) and, when `tour` names one of them, a `sequence` stage
/// `tour` over its `config_costs`. Stage `id` writes `<id>_config_costs`
/// and `<id>_task_configurations`.
fn configuration_pipeline(dir: &Path, parts: &Path, stages: &[(&str, &str)], tour: Option<&str>) -> std::path::PathBuf {
    let mut text = format!(
        r#"[pipeline]
name = "configurations"
out_dir = "out"
seed = 7

[sources]
parts = {{ path = "{}", format = "toml" }}
robot = {{ model = "viper_s650" }}
"#,
        parts.display()
    );
    for (id, extra) in stages {
        text.push_str(&format!(
            r#"
[[stage]]
id = "{id}"
kind = "configuration_costs"
inputs = {{ parts = "parts", robot = "robot" }}
outputs = {{ config_costs = "{id}_config_costs", task_configurations = "{id}_task_configurations" }}
{extra}
"#
        ));
    }
    if let Some(id) = tour {
        text.push_str(&format!(
            r#"
[[stage]]
id = "tour"
kind = "sequence"
inputs = {{ config_costs = "{id}.config_costs" }}
"#
        ));
    }
    write_pipeline(dir, &text)
}

/// One configuration as read back: (theta_rad, branch, joints_rad, penalty_s, |normal deflection| m).
type ConfigRow = (f64, String, Vec<f64>, f64, Option<f64>);

/// The task_configurations rows of `part` in `table`, by (task, configuration).
fn config_rows(out: &Path, table: &str, part: &str) -> BTreeMap<(String, i64), ConfigRow> {
    use arrow::array::{Array, ListArray};
    use spindle_pipeline::data::{f64_col, i64_col, str_col};
    let b = whole(out, table);
    let (p, task, branch) = (
        str_col(&b, "part").unwrap(),
        str_col(&b, "task").unwrap(),
        str_col(&b, "branch").unwrap(),
    );
    let config = i64_col(&b, "configuration").unwrap();
    let (theta, penalty) = (f64_col(&b, "theta_rad").unwrap(), f64_col(&b, "penalty_s").unwrap());
    let deflection = f64_col(&b, "normal_deflection_m").unwrap();
    let joints = b
        .column_by_name("joints_rad")
        .unwrap()
        .as_any()
        .downcast_ref::<ListArray>()
        .unwrap();
    (0..b.num_rows())
        .filter(|&i| p.value(i) == part)
        .map(|i| {
            let q = joints.value(i);
            let q = q.as_any().downcast_ref::<arrow::array::Float64Array>().unwrap();
            (
                (task.value(i).to_string(), config.value(i)),
                (
                    theta.value(i),
                    branch.value(i).to_string(),
                    q.values().to_vec(),
                    penalty.value(i),
                    (!deflection.is_null(i)).then(|| deflection.value(i).abs()),
                ),
            )
        })
        .collect()
}

/// One leg as read back: (time_s, penalty_s, feasible).
type LegRow = (f64, f64, bool);

/// The config_costs rows of `part` in `table`, in table order, keyed
/// (task_a, config_a, task_b, config_b).
fn leg_rows(out: &Path, table: &str, part: &str) -> Vec<((String, i64, String, i64), LegRow)> {
    use arrow::array::BooleanArray;
    use spindle_pipeline::data::{f64_col, i64_col, str_col};
    let b = whole(out, table);
    let (p, ta, tb) = (
        str_col(&b, "part").unwrap(),
        str_col(&b, "task_a").unwrap(),
        str_col(&b, "task_b").unwrap(),
    );
    let (ca, cb) = (i64_col(&b, "config_a").unwrap(), i64_col(&b, "config_b").unwrap());
    let (time, penalty) = (f64_col(&b, "time_s").unwrap(), f64_col(&b, "penalty_s").unwrap());
    let feasible = b
        .column_by_name("feasible")
        .unwrap()
        .as_any()
        .downcast_ref::<BooleanArray>()
        .unwrap();
    (0..b.num_rows())
        .filter(|&i| p.value(i) == part)
        .map(|i| {
            (
                (
                    ta.value(i).to_string(),
                    ca.value(i),
                    tb.value(i).to_string(),
                    cb.value(i),
                ),
                (time.value(i), penalty.value(i), feasible.value(i)),
            )
        })
        .collect()
}

/// A demo catalog part, resolved for the Viper s650.
fn demo_part(id: &str) -> (spindle_motion::catalog::ResolvedPart, spindle_geometry::RobotModel) {
    let text = std::fs::read_to_string(repo().join(format!("datasets/catalogs/demo/{id}.toml"))).unwrap();
    let part = spindle_motion::catalog::parse_part(&text).unwrap();
    let robot = spindle_geometry::RobotModel::shipped(&part.robot).unwrap();
    let resolved = part.validate(robot.name(), &|_| None).unwrap();
    (resolved, robot)
}

/// A part's tour as read back: (task, configuration, leg_time_s) in visiting order.
fn config_tour(out: &Path, part: &str) -> Vec<(String, i64, f64)> {
    use spindle_pipeline::data::{f64_col, i64_col, str_col};
    let b = whole(out, "tours");
    let (p, task) = (str_col(&b, "part").unwrap(), str_col(&b, "task").unwrap());
    let (config, leg) = (
        i64_col(&b, "configuration").unwrap(),
        f64_col(&b, "leg_time_s").unwrap(),
    );
    (0..b.num_rows())
        .filter(|&i| p.value(i) == part)
        .map(|i| (task.value(i).to_string(), config.value(i), leg.value(i)))
        .collect()
}

/// The permutations of `v[k..]` behind the fixed `v[..k]`.
fn permutations(v: &mut Vec<usize>, k: usize, out: &mut Vec<Vec<usize>>) {
    if k == v.len() {
        out.push(v.clone());
        return;
    }
    for i in k..v.len() {
        v.swap(k, i);
        permutations(v, k + 1, out);
        v.swap(k, i);
    }
}

#[test]
fn configuration_costs_are_the_motion_crates_and_the_tour_takes_only_collision_free_legs() {
    use spindle_pipeline::data::{f64_col, str_col};
    let dir = tempfile::tempdir().unwrap();
    let p = configuration_pipeline(
        dir.path(),
        &repo().join("datasets/catalogs/demo"),
        &[("config", "")],
        Some("config"),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    // Direct moves alone do not connect every demo part: gen00001's t01 reaches only t03
    // without a collision, and none of gen00002's t04 configurations reaches any task.
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let out = dir.path().join("out");
    let errors = whole(&out, "errors");
    let messages: Vec<(String, String)> = (0..errors.num_rows())
        .map(|i| {
            (
                str_col(&errors, "part").unwrap().value(i).to_string(),
                str_col(&errors, "message").unwrap().value(i).to_string(),
            )
        })
        .collect();
    assert_eq!(messages.len(), 2, "{messages:?}");
    assert!(
        messages.iter().any(|(p, m)| p == "gen00001"
            && m.contains("no tour over the collision-free legs even with each leg choosing its own configurations")),
        "{messages:?}"
    );
    assert!(
        messages.iter().any(|(p, m)| p == "gen00002"
            && m.contains(
                "task t04 dropped from the sequence: none of its 12 configurations has a collision-free leg"
            )),
        "{messages:?}"
    );

    let summary = whole(&out, "tour_summary");
    for id in ["gen00000", "gen00001", "gen00002"] {
        // The tables hold exactly what the motion crate computes.
        let (part, robot) = demo_part(id);
        let params = spindle_motion::params::MotionParams::default();
        let c = spindle_motion::costs::configuration_costs(&part, &robot, &params, 30.0, None).unwrap();
        let configs = config_rows(&out, "config_task_configurations", id);
        assert_eq!(configs.len(), c.configs.len(), "{id}");
        for k in &c.configs {
            let got = &configs[&(k.task.clone(), i64::from(k.index))];
            assert_eq!(
                (got.0, &got.1, &got.2, got.3, got.4),
                (k.theta_rad, &k.branch, &k.joints_rad, 0.0, None),
                "{id} {}",
                k.task
            );
        }
        let legs = leg_rows(&out, "config_config_costs", id);
        assert_eq!(legs.len(), c.legs.len(), "{id}");
        for (row, l) in legs.iter().zip(&c.legs) {
            let want = (
                (
                    l.task_a.clone(),
                    i64::from(l.config_a),
                    l.task_b.clone(),
                    i64::from(l.config_b),
                ),
                (l.time_s, 0.0, !l.collides),
            );
            assert_eq!(row, &want, "{id}");
        }
        let Some(s) = (0..summary.num_rows()).find(|&i| str_col(&summary, "part").unwrap().value(i) == id) else {
            assert_eq!(id, "gen00001", "only gen00001 has no tour");
            continue;
        };

        // One configuration per task, every leg a collision-free row of the table, the cycle their sum.
        let tour = config_tour(&out, id);
        let tasks: BTreeSet<&str> = tour.iter().map(|t| t.0.as_str()).collect();
        assert_eq!(tasks.len(), tour.len(), "{id}: every task once");
        let expected: BTreeSet<&str> = part
            .tasks
            .iter()
            .map(|t| t.id.0.as_str())
            .filter(|t| !(id == "gen00002" && *t == "t04"))
            .collect();
        assert_eq!(tasks, expected, "{id}");
        let by_key: BTreeMap<_, _> = legs.iter().cloned().collect();
        let order = |t: &str| part.tasks.iter().position(|x| x.id.0 == t).unwrap();
        let scene = spindle_motion::scene::Scene::new(&robot, &part, &params).unwrap();
        let mut total = 0.0;
        for k in 0..tour.len() {
            let ((x, cx, _), (y, cy, leg)) = (&tour[(k + tour.len() - 1) % tour.len()], &tour[k]);
            let key = if order(x) < order(y) {
                (x.clone(), *cx, y.clone(), *cy)
            } else {
                (y.clone(), *cy, x.clone(), *cx)
            };
            let (time, _, feasible) = by_key[&key];
            assert!(feasible, "{id}: leg {key:?} collides");
            assert_eq!(*leg, time, "{id}: leg {key:?}");
            total += time;
            // The planner's own check, run again on the two configurations.
            let (qa, qb) = (&configs[&(x.clone(), *cx)].2, &configs[&(y.clone(), *cy)].2);
            let traj = spindle_motion::law::point_to_point(params.law, &scene.limits, qa, qb);
            let exempt = scene.exemption(order(x), order(y));
            assert!(
                scene.trajectory_collides(&traj, Some(&exempt)).is_none(),
                "{id}: {key:?}"
            );
        }
        let col = |n: &str| {
            let c = f64_col(&summary, n).unwrap();
            (!arrow::array::Array::is_null(c, s)).then(|| c.value(s))
        };
        let cycle = col("cycle_time_s").unwrap();
        assert!((cycle - total).abs() < 1e-9, "{id}: cycle {cycle} = legs {total}");
        let thesis = col("independent_choice_time_s").unwrap();
        assert!(
            thesis <= cycle + 1e-12,
            "{id}: thesis-style {thesis} <= consistent {cycle}"
        );
        assert!(col("lower_bound_s").unwrap() <= cycle + 1e-12);
        if let Some(executed) = col("independent_order_time_s") {
            assert!(cycle <= executed + 1e-12, "{id}: {cycle} <= {executed}");
        }

        // Exhaustive over the task orders (each with its best configurations, exact DP):
        // the tour is optimal, and the thesis-style figure is the best tour over each
        // task pair's cheapest collision-free configuration pair.
        let names: Vec<&str> = expected.iter().copied().collect();
        let nodes: Vec<(String, i64)> = configs
            .keys()
            .filter(|(t, _)| expected.contains(t.as_str()))
            .cloned()
            .collect();
        let n = nodes.len();
        let free = |u: usize, v: usize| {
            let ((x, cx), (y, cy)) = (&nodes[u], &nodes[v]);
            if x == y {
                return None;
            }
            let key = if order(x) < order(y) {
                (x.clone(), *cx, y.clone(), *cy)
            } else {
                (y.clone(), *cy, x.clone(), *cx)
            };
            let (time, _, feasible) = by_key[&key];
            feasible.then_some(time)
        };
        let big = 1e3;
        let matrix = spindle_sequence::CostMatrix::from_fn(n, |u, v| free(u, v).unwrap_or(big)).unwrap();
        let sets: Vec<Vec<usize>> = names
            .iter()
            .map(|t| (0..n).filter(|&u| nodes[u].0 == *t).collect())
            .collect();
        let problem = spindle_sequence::GtspProblem::new(matrix, sets.clone()).unwrap();
        let cheapest = |a: usize, b: usize| {
            sets[a]
                .iter()
                .flat_map(|&u| sets[b].iter().filter_map(move |&v| free(u, v)))
                .fold(f64::INFINITY, f64::min)
        };
        let (mut best, mut best_thesis) = (f64::INFINITY, f64::INFINITY);
        let mut v: Vec<usize> = (0..names.len()).collect();
        let mut orders = Vec::new();
        permutations(&mut v, 1, &mut orders);
        for o in orders {
            best = best.min(problem.best_configurations(&o).1);
            best_thesis = best_thesis.min((0..o.len()).map(|k| cheapest(o[k], o[(k + 1) % o.len()])).sum());
        }
        assert!(
            (cycle - best).abs() < 1e-9,
            "{id}: tour {cycle} s, exhaustive optimum {best} s"
        );
        assert!(
            (thesis - best_thesis).abs() < 1e-9,
            "{id}: thesis-style {thesis} s, exhaustive {best_thesis} s"
        );
        println!(
            "{id}: consistent {cycle:.6} s, thesis-style {thesis:.6} s (underestimates by {:.1} %), its order executed {:?}",
            100.0 * (cycle - thesis) / cycle,
            col("independent_order_time_s")
        );
    }
}

#[test]
fn configuration_costs_respect_the_compliance_option() {
    let dir = tempfile::tempdir().unwrap();
    let load = "force_n = 50.0, equivalent_radius_mm = 25.0";
    let p = configuration_pipeline(
        dir.path(),
        &repo().join("datasets/catalogs/demo/gen00000.toml"),
        &[
            ("plain", ""),
            ("ignore", &format!("compliance = {{ policy = \"ignore\", {load} }}")),
            (
                "limit",
                &format!("compliance = {{ policy = \"limit\", max_normal_mm = 0.3, {load} }}"),
            ),
            (
                "weigh",
                &format!("compliance = {{ policy = \"weigh\", s_per_mm = 0.5, {load} }}"),
            ),
        ],
        Some("weigh"),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 0, "{}", stderr(&run));
    let out = dir.path().join("out");
    let plain = config_rows(&out, "plain_task_configurations", "gen00000");
    let ignore = config_rows(&out, "ignore_task_configurations", "gen00000");
    let same = |a: &ConfigRow, b: &ConfigRow| (a.0, &a.1, &a.2) == (b.0, &b.1, &b.2);
    // ignore: the same configurations and legs, with their deflections reported.
    assert_eq!(ignore.len(), plain.len());
    for (k, c) in &ignore {
        assert!(same(c, &plain[k]) && c.3 == 0.0 && c.4.is_some(), "{k:?}");
    }
    let plain_legs = leg_rows(&out, "plain_config_costs", "gen00000");
    assert_eq!(leg_rows(&out, "ignore_config_costs", "gen00000"), plain_legs);
    // The same configuration (angle, branch, joints) in the unpenalised run.
    let in_plain = |c: &ConfigRow| plain.iter().find(|(_, p)| same(p, c)).map(|(k, _)| k.clone()).unwrap();
    let plain_legs: BTreeMap<_, _> = plain_legs.into_iter().collect();
    for id in ["limit", "weigh"] {
        let configs = config_rows(&out, &format!("{id}_task_configurations"), "gen00000");
        for (k, c) in &configs {
            let d = c.4.unwrap_or_else(|| panic!("{id} {k:?}: no deflection"));
            if id == "limit" {
                assert!(d <= 0.3e-3 + 1e-15 && c.3 == 0.0, "{id} {k:?}: {d} m");
            } else {
                // 0.5 s per mm of |normal deflection|.
                assert!((c.3 - 0.5 * d * 1e3).abs() < 1e-12, "{id} {k:?}: {} s for {d} m", c.3);
            }
        }
        if id == "limit" {
            assert!(configs.len() < plain.len(), "the 0.3 mm limit drops configurations");
            assert!(!configs.is_empty());
        }
        // Every leg is the unpenalised one between the same configurations, priced half of each end's penalty.
        for ((ta, ca, tb, cb), (time, penalty, feasible)) in leg_rows(&out, &format!("{id}_config_costs"), "gen00000") {
            let (x, y) = (&configs[&(ta.clone(), ca)], &configs[&(tb.clone(), cb)]);
            let ((pa, ka), (pb, kb)) = (in_plain(x), in_plain(y));
            assert_eq!(plain_legs[&(pa, ka, pb, kb)], (time, 0.0, feasible));
            assert!((penalty - 0.5 * (x.3 + y.3)).abs() < 1e-15);
        }
    }
    // The tour over the weighed legs reports their movement time, not the penalties.
    let weigh = config_rows(&out, "weigh_task_configurations", "gen00000");
    let legs: BTreeMap<_, _> = leg_rows(&out, "weigh_config_costs", "gen00000").into_iter().collect();
    let tour = config_tour(&out, "gen00000");
    assert_eq!(tour.len(), 6);
    let (mut time, mut penalty) = (0.0, 0.0);
    for k in 0..tour.len() {
        let ((x, cx, _), (y, cy, leg)) = (&tour[(k + 5) % 6], &tour[k]);
        let (a, b) = if x < y { ((x, cx), (y, cy)) } else { ((y, cy), (x, cx)) };
        let (t, _, feasible) = legs[&(a.0.clone(), *a.1, b.0.clone(), *b.1)];
        assert!(feasible && *leg == t);
        time += t;
        penalty += weigh[&(y.clone(), *cy)].3;
    }
    let summary = whole(&out, "tour_summary");
    let cycle = spindle_pipeline::data::f64_col(&summary, "cycle_time_s")
        .unwrap()
        .value(0);
    assert!((cycle - time).abs() < 1e-9, "cycle {cycle} = legs {time}");
    assert!(penalty > 0.0);
}

#[test]
fn configuration_costs_parameter_errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let parts = repo().join("datasets/catalogs/demo/gen00000.toml");
    for (extra, message) in [
        (
            "method = \"graph\"",
            "parameter 'method' has no effect on configuration_costs",
        ),
        ("step_deg = 0.0", "step_deg must be in (0, 360] (got 0)"),
        (
            "compliance = { policy = \"limit\" }",
            "compliance: policy 'limit' needs max_normal_mm",
        ),
        ("check_step_deg = \"fine\"", "invalid type"),
    ] {
        let p = configuration_pipeline(dir.path(), &parts, &[("c", extra)], None);
        let v = spindle(&["validate", p.to_str().unwrap()]);
        assert_eq!(code(&v), 1, "{extra}");
        assert!(stderr(&v).contains(message), "{extra}: {}", stderr(&v));
    }
}
