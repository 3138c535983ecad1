//! Part-variant families end to end: a catalog of generated families costed
//! in one run gives, row for row, the tables of costing every part alone,
//! while reusing pairs between variants; a rerun after moving one task
//! recomputes only that task's pairs and takes the others from the run
//! cache (the manifest counts both).

mod common;

use common::*;
use spindle_motion::family::variants::generate_families;
use spindle_motion::generator::{to_toml, GeneratorParams};
use std::path::Path;

const TABLES: [&str; 4] = ["costs", "via_points", "task_reach", "motion_samples"];

/// The costing pipeline of these tests (motions off) over the catalog folder `parts`.
fn pipeline(dir: &Path, parts: &Path) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    costs_pipeline_from(dir, parts, "toml", "motions = false")
}

fn run(p: &Path, extra: &[&str]) {
    let mut args = vec!["run", p.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let out = spindle(&args);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
}

fn counter(m: &serde_json::Value, name: &str) -> u64 {
    m["stages"][0]["counters"][name]
        .as_u64()
        .unwrap_or_else(|| panic!("counter {name} in {m}"))
}

/// 2 families x 6 variants of 6-task parts (every kind of change).
fn catalog(dir: &Path) -> Vec<String> {
    let params = GeneratorParams {
        tasks_per_part: 6,
        ..Default::default()
    };
    std::fs::create_dir_all(dir).unwrap();
    generate_families(2, 6, &params, 11)
        .iter()
        .map(|p| {
            std::fs::write(dir.join(format!("{}.toml", p.id.0)), to_toml(p)).unwrap();
            p.id.0.clone()
        })
        .collect()
}

#[test]
fn a_family_run_gives_the_rows_of_every_part_costed_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let parts = tmp.path().join("parts");
    let ids = catalog(&parts);
    let family = pipeline(&tmp.path().join("family"), &parts);
    run(&family, &[]);
    let out = tmp.path().join("family/out");
    let m = manifest(&out);
    assert_eq!(counter(&m, "families"), 2, "the catalog names two families");
    let reused = counter(&m, "pairs_reused");
    assert!(reused > 0, "variants share pairs: {m}");
    let mut alone: Vec<Vec<String>> = vec![Vec::new(); TABLES.len()];
    for id in &ids {
        let dir = tmp.path().join(format!("alone_{id}"));
        let p = pipeline(&dir, &parts.join(format!("{id}.toml")));
        run(&p, &[]);
        let m = manifest(&dir.join("out"));
        assert_eq!(counter(&m, "pairs_reused") + counter(&m, "pairs_cached"), 0);
        for (rows, t) in alone.iter_mut().zip(TABLES) {
            rows.extend(rows_of(&dir.join("out").join(format!("{t}.parquet"))));
        }
    }
    for (rows, t) in alone.iter_mut().zip(TABLES) {
        rows.sort();
        let together = rows_of(&out.join(format!("{t}.parquet")));
        assert_eq!(together.len(), rows.len(), "{t}: row count");
        assert!(
            together == *rows,
            "{t}: the family run differs from costing each part alone"
        );
    }
}

#[test]
fn a_rerun_after_moving_one_task_recomputes_only_its_pairs() {
    let tmp = tempfile::tempdir().unwrap();
    let parts = tmp.path().join("parts");
    let ids = catalog(&parts);
    let p = pipeline(&tmp.path().join("run"), &parts);
    run(&p, &[]);
    let out = tmp.path().join("run/out");
    let before = counter(&manifest(&out), "pairs_computed") + counter(&manifest(&out), "pairs_reused");
    // Move the first task of one part by 1 mm along its face (x of a top or side task).
    let file = parts.join(format!("{}.toml", ids[0]));
    let mut part = spindle_motion::catalog::parse_part(&std::fs::read_to_string(&file).unwrap()).unwrap();
    let n = part.tasks.len() as u64;
    let moved = part.tasks[0].position_mm;
    part.tasks[0].position_mm[0] = moved[0] + 1.0;
    std::fs::write(&file, to_toml(&part)).unwrap();
    run(&p, &[]);
    let m = manifest(&out);
    assert_eq!(count(&m, "costs", "computed"), 1, "one part changed: {m}");
    assert_eq!(counter(&m, "pairs_computed"), n - 1, "the moved task's pairs: {m}");
    assert_eq!(
        counter(&m, "pairs_cached"),
        (n - 1) * (n - 2) / 2,
        "the other pairs: {m}"
    );
    assert!(before > 0);
    let rerun: Vec<Vec<String>> = TABLES
        .iter()
        .map(|t| rows_of(&out.join(format!("{t}.parquet"))))
        .collect();
    run(&p, &["--force"]);
    let m = manifest(&out);
    assert_eq!(counter(&m, "pairs_cached"), 0, "--force reads no pair file");
    for (rows, t) in rerun.iter().zip(TABLES) {
        assert!(
            *rows == rows_of(&out.join(format!("{t}.parquet"))),
            "{t}: the rerun differs from a full run"
        );
    }
}

/// A temporary directory with an empty `parts` folder and the generator's 6-task parameters.
fn six_task_parts_dir() -> (tempfile::TempDir, std::path::PathBuf, GeneratorParams) {
    let tmp = tempfile::tempdir().unwrap();
    let parts = tmp.path().join("parts");
    std::fs::create_dir_all(&parts).unwrap();
    let params = GeneratorParams {
        tasks_per_part: 6,
        ..Default::default()
    };
    (tmp, parts, params)
}

/// The id of the copy [`run_base_and_copy`] writes.
const COPY_ID: &str = "fam000_copy";

/// Writes `base` and a copy of it under the id [`COPY_ID`] into `parts`, costs both on two
/// threads under `dir/run`, and returns the run's output folder.
fn run_base_and_copy(dir: &Path, parts: &Path, base: &spindle_motion::catalog::Part) -> std::path::PathBuf {
    let mut copy = base.clone();
    copy.id = spindle_motion::catalog::PartId(COPY_ID.into());
    for p in [base, &copy] {
        std::fs::write(parts.join(format!("{}.toml", p.id.0)), to_toml(p)).unwrap();
    }
    run(&pipeline(&dir.join("run"), parts), &["--jobs", "2"]);
    dir.join("run/out")
}

#[test]
fn a_family_member_waits_for_the_first_one_and_reuses_its_pairs() {
    let (tmp, parts, params) = six_task_parts_dir();
    // The base part and a copy under another id: on two threads both start
    // at once, so only the wait for the first makes the copy reuse its pairs.
    let base = generate_families(1, 1, &params, 11).remove(0);
    let out = run_base_and_copy(tmp.path(), &parts, &base);
    let n = base.tasks.len() as u64;
    let m = manifest(&out);
    assert_eq!(
        counter(&m, "pairs_computed"),
        n * (n - 1) / 2,
        "the first part's pairs: {m}"
    );
    assert_eq!(
        counter(&m, "pairs_reused"),
        n * (n - 1) / 2,
        "the copy takes them all: {m}"
    );
}

/// An ASCII STL of the closed box `centre` +- `half` (mm), wound outwards.
fn box_stl(centre: [f64; 3], half: [f64; 3]) -> String {
    let corner = |i: usize| [0, 1, 2].map(|k| centre[k] + if i >> k & 1 == 1 { half[k] } else { -half[k] });
    // Per face (axis, side): its four corners counter-clockwise seen from outside.
    let faces = [
        [0, 4, 6, 2],
        [1, 3, 7, 5],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 2, 3, 1],
        [4, 5, 7, 6],
    ];
    let mut s = String::from("solid clamp\n");
    for f in faces {
        for t in [[f[0], f[1], f[2]], [f[0], f[2], f[3]]] {
            s.push_str(" facet normal 0 0 0\n  outer loop\n");
            for v in t {
                let p = corner(v);
                s.push_str(&format!("   vertex {} {} {}\n", p[0], p[1], p[2]));
            }
            s.push_str("  endloop\n endfacet\n");
        }
    }
    s.push_str("endsolid clamp\n");
    s
}

/// A generated 6-task part whose clamp is a closed mesh, `clamp.stl` in `parts`.
fn part_with_mesh_clamp(parts: &Path, params: &GeneratorParams) -> spindle_motion::catalog::Part {
    let mut base = generate_families(1, 1, params, 11).remove(0);
    let clamp = base.obstacles.iter_mut().find(|o| o.id == "clamp").expect("a clamp");
    let spindle_motion::catalog::Shape::Box {
        center_mm,
        half_extents_mm,
        ..
    } = clamp.shape.clone()
    else {
        panic!("the clamp is a box")
    };
    std::fs::write(parts.join("clamp.stl"), box_stl(center_mm, half_extents_mm)).unwrap();
    clamp.shape = spindle_motion::catalog::Shape::Mesh {
        path: "clamp.stl".into(),
        scale_to_m: None,
    };
    base
}

#[test]
fn a_copy_holding_the_same_mesh_clamp_reuses_every_pair_with_the_rows_of_costing_alone() {
    let (tmp, parts, params) = six_task_parts_dir();
    // One clamp file both parts name: a mesh obstacle is hashed by its
    // triangles, so the copy shares it.
    let base = part_with_mesh_clamp(&parts, &params);
    let out = run_base_and_copy(tmp.path(), &parts, &base);
    let n = base.tasks.len() as u64;
    let m = manifest(&out);
    assert_eq!(
        counter(&m, "pairs_reused"),
        n * (n - 1) / 2,
        "the copy takes them all: {m}"
    );
    for (id, t) in [
        (base.id.0.as_str(), "costs"),
        (COPY_ID, "costs"),
        (COPY_ID, "via_points"),
    ] {
        let dir = tmp.path().join(format!("alone_{id}_{t}"));
        let alone = pipeline(&dir, &parts.join(format!("{id}.toml")));
        run(&alone, &[]);
        let rows = rows_of(&dir.join("out").join(format!("{t}.parquet")));
        let together: Vec<String> = rows_of(&out.join(format!("{t}.parquet")))
            .into_iter()
            .filter(|r| rows.contains(r))
            .collect();
        assert_eq!(
            together.len(),
            rows.len(),
            "{t} of {id}: the family run differs from costing it alone"
        );
    }
}

#[test]
fn a_meshed_part_alone_in_its_family_reruns_only_the_pairs_of_a_moved_task() {
    // Alone in its family, a part's obstacle hashes come from its own
    // resolution when it is costed: the run cache must still key on them.
    let (tmp, parts, params) = six_task_parts_dir();
    let mut part = part_with_mesh_clamp(&parts, &params);
    let file = parts.join(format!("{}.toml", part.id.0));
    std::fs::write(&file, to_toml(&part)).unwrap();
    let p = pipeline(&tmp.path().join("run"), &parts);
    run(&p, &[]);
    let out = tmp.path().join("run/out");
    let n = part.tasks.len() as u64;
    assert_eq!(counter(&manifest(&out), "pairs_computed"), n * (n - 1) / 2);
    part.tasks[0].position_mm[0] += 1.0;
    std::fs::write(&file, to_toml(&part)).unwrap();
    run(&p, &[]);
    let m = manifest(&out);
    assert_eq!(counter(&m, "pairs_computed"), n - 1, "the moved task's pairs: {m}");
    assert_eq!(
        counter(&m, "pairs_cached"),
        (n - 1) * (n - 2) / 2,
        "the other pairs: {m}"
    );
    let rerun: Vec<Vec<String>> = TABLES
        .iter()
        .map(|t| rows_of(&out.join(format!("{t}.parquet"))))
        .collect();
    run(&p, &["--force"]);
    for (rows, t) in rerun.iter().zip(TABLES) {
        assert!(
            *rows == rows_of(&out.join(format!("{t}.parquet"))),
            "{t}: the rerun differs from a full run"
        );
    }
}
