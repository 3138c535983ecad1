//! Which catalog files a range of parts reads.

use super::*;

/// A part file declaring `id`.
fn part(id: &str) -> String {
    format!("id = \"{id}\"\nrobot = \"viper_s650\"\n[[tasks]]\nid = \"A\"\nposition_mm = [450, 10, 60]\nrpy_deg = [180, 0, 30]\n")
}

fn folder(path: &Path) -> InputData {
    InputData::Path {
        path: path.to_path_buf(),
        format: "toml".into(),
    }
}

/// Each id with its entry's origin and hash, or its error.
type Summary = Vec<(String, Result<(String, blake3::Hash), String>)>;

/// The [`Summary`] of a catalog.
fn summary(c: &Catalog) -> Summary {
    c.iter()
        .map(|(id, e)| {
            let e = e
                .as_ref()
                .map(|e| (e.origin.clone(), e.hash))
                .map_err(|e| e.message.clone());
            (id.clone(), e)
        })
        .collect()
}

#[test]
fn a_range_reads_only_the_files_named_after_its_parts() {
    let dir = tempfile::tempdir().unwrap();
    for id in ["p1", "p2", "p3"] {
        std::fs::write(dir.path().join(format!("{id}.toml")), part(id)).unwrap();
    }
    std::fs::write(dir.path().join("broken.toml"), "id = ").unwrap();
    let whole = load_catalog(&folder(dir.path()), &BTreeSet::new()).unwrap();
    assert_eq!(whole.len(), 4, "the whole folder, the broken file included");
    let range = load_catalog(&folder(dir.path()), &BTreeSet::from(["p1", "p3"])).unwrap();
    let expected: Vec<_> = summary(&whole)
        .into_iter()
        .filter(|(id, _)| id == "p1" || id == "p3")
        .collect();
    assert_eq!(summary(&range), expected);
}

#[test]
fn a_file_declaring_another_id_reads_the_whole_folder() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("p1.toml"), part("p1")).unwrap();
    std::fs::write(dir.path().join("p2.toml"), part("q2")).unwrap();
    let whole = summary(&load_catalog(&folder(dir.path()), &BTreeSet::new()).unwrap());
    for wanted in [["p1", "p2"], ["p1", "q2"]] {
        let range = load_catalog(&folder(dir.path()), &BTreeSet::from(wanted)).unwrap();
        assert_eq!(summary(&range), whole, "wanted {wanted:?}");
    }
}

#[test]
fn an_id_that_is_a_path_reads_nothing_outside_the_folder() {
    let dir = tempfile::tempdir().unwrap();
    let catalog = dir.path().join("parts");
    std::fs::create_dir(&catalog).unwrap();
    std::fs::write(catalog.join("p1.toml"), part("p1")).unwrap();
    std::fs::write(dir.path().join("outside.toml"), part("../outside")).unwrap();
    let range = load_catalog(&folder(&catalog), &BTreeSet::from(["p1", "../outside"])).unwrap();
    assert_eq!(range.keys().collect::<Vec<_>>(), ["p1"]);
}
