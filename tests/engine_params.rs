//! Canonical parameters: the cache key is computed from the parameters with
//! every default filled in, so writing a default out changes nothing and
//! the rerun is served from the cache; a changed value recomputes.

mod common;

use common::*;
use std::path::Path;

/// `movement_costs` and `configuration_costs` over the demo catalog, each
/// stage with `extra` parameter lines.
fn pipeline(dir: &Path, costs_extra: &str, configs_extra: &str) -> std::path::PathBuf {
    write_pipeline(
        dir,
        &format!(
            r#"[pipeline]
name = "canonical"
out_dir = "out"
seed = 7

[sources]
parts = {{ path = "{}", format = "toml" }}
robot = {{ model = "viper_s650" }}

[[stage]]
id = "costs"
kind = "movement_costs"
inputs = {{ parts = "parts", robot = "robot" }}
method = "direct"
{costs_extra}

[[stage]]
id = "configs"
kind = "configuration_costs"
inputs = {{ parts = "parts", robot = "robot" }}
{configs_extra}
"#,
            repo().join("datasets/catalogs/demo").display()
        ),
    )
}

fn run(p: &Path) -> serde_json::Value {
    let out = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    manifest(&p.parent().unwrap().join("out"))
}

#[test]
fn explicit_defaults_are_served_from_the_cache() {
    let dir = tempfile::tempdir().unwrap();
    let first = run(&pipeline(dir.path(), "", ""));
    for stage in ["costs", "configs"] {
        assert_eq!(count(&first, stage, "computed"), 3, "{stage}");
    }
    let explicit = pipeline(
        dir.path(),
        "motions = true\nlaw = \"cubic\"\ncheck_step_deg = 0.5\nsafety_margin_mm = 0.5\nself_collision = true\nexact_phase = true\ndefault_accel_per_s = 5",
        "step_deg = 30\nlaw = \"cubic\"\nsafety_margin_mm = 0.5\nself_collision = true",
    );
    let second = run(&explicit);
    for stage in ["costs", "configs"] {
        assert_eq!(
            count(&second, stage, "cached"),
            3,
            "{stage}: explicit defaults are cached"
        );
        assert_eq!(count(&second, stage, "computed"), 0, "{stage}");
    }
    let changed = run(&pipeline(dir.path(), "check_step_deg = 1.0", ""));
    assert_eq!(count(&changed, "costs", "computed"), 3, "another value recomputes");
    assert_eq!(count(&changed, "configs", "cached"), 3);
}

#[test]
fn old_unit_spellings_are_rejected_naming_the_new_name() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_pipeline(
        dir.path(),
        &format!(
            r#"[pipeline]
name = "renamed"
out_dir = "out"

[sources]
configurations = {{ path = "{}" }}
parts = {{ path = "{}", format = "toml" }}
robot = {{ model = "viper_s650" }}

[[stage]]
id = "compliance"
kind = "compliance"
inputs = {{ robot = "robot", configurations = "configurations" }}
stiffness_n_m_rad = [12913, 9738, 10240, 1706, 336, 100]

[[stage]]
id = "costs"
kind = "movement_costs"
inputs = {{ parts = "parts", robot = "robot" }}
compliance = {{ policy = "ignore", stiffness_n_m_rad = [12913, 9738, 10240, 1706, 336, 100] }}
"#,
            repo().join("datasets/demo/configurations.csv").display(),
            repo().join("datasets/catalogs/demo").display()
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 1, "the run does not start");
    let text = stderr(&run);
    for at in ["stiffness_n_m_rad", "compliance.stiffness_n_m_rad"] {
        let line = format!("parameter '{at}' was renamed: write 'stiffness_n_m_per_rad' (N m is spelled _n_m)");
        assert!(text.contains(&line), "{text}");
    }
    assert!(!dir.path().join("out").exists(), "nothing was written");
}
