//! `movement_costs` under the compliance option, and its parameter schema.

use super::*;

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
