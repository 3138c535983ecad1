//! The Python scene checker (`tests/scene_check.py`) for the scene and report tests.

use crate::common::repo;
use std::path::Path;
use std::process::Command;

/// Whether the Python checker's packages import; under CI they must.
pub fn python_ready() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import mcap, mcap_ros2, stl"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: python3 with mcap, mcap-ros2-support and numpy-stl is required (see .ci/run)"
        );
        eprintln!("skipped: python3 with mcap, mcap-ros2-support and numpy-stl is not installed");
    }
    ok
}

/// Runs the checker on an MCAP file; panics with its message on failure.
pub fn scene_check(mcap: &Path, extra: &[&str]) {
    let out = Command::new("python3")
        .arg(repo().join("tests/scene_check.py"))
        .arg(mcap)
        .args(extra)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "scene_check {}: {}{}",
        mcap.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{}", String::from_utf8_lossy(&out.stdout).trim());
}
