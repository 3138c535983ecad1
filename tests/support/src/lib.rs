//! Test support for every crate of the workspace: where the shared datasets
//! are, and the one policy for a test that needs them.
//!
//! The shared datasets are third-party reference data the repository does
//! not ship (TSPLIB and GTSPLIB instances, URDF robot packages, a measured
//! modal beam): the folder `shared/datasets/` next to the repository
//! checkout, i.e. `../shared/datasets` from its root, which the project
//! hands to developers and CI beside the repository.

use std::path::{Path, PathBuf};

/// The shared datasets folder: `../shared/datasets` from the repository root.
pub fn shared_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/datasets")
}

/// `shared/datasets/<rel>` when it exists. When it does not, the calling
/// test fails if the environment variable `CI` is set (CI must run it), and
/// otherwise one line on stderr names the test (its file and line) and what
/// it skipped, and the result is `None`.
#[track_caller]
pub fn shared_dataset(rel: &str) -> Option<PathBuf> {
    let path = shared_root().join(rel);
    if path.exists() {
        return Some(path);
    }
    let at = std::panic::Location::caller();
    let what = format!(
        "the test at {}:{} needs shared/datasets/{rel}, which is absent ({})",
        at.file(),
        at.line(),
        path.display()
    );
    assert!(std::env::var_os("CI").is_none(), "CI: {what}");
    eprintln!("skipped: {what}");
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_absent_dataset_is_skipped_outside_ci_and_fails_under_ci() {
        let missing = "no-such-dataset/for-this-test";
        if std::env::var_os("CI").is_some() {
            let caught = std::panic::catch_unwind(|| shared_dataset(missing));
            assert!(caught.is_err(), "CI fails a test whose shared data is absent");
        } else {
            assert_eq!(shared_dataset(missing), None);
        }
    }
}
