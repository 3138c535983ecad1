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
