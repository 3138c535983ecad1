//! Catalog tables: round trips and the errors of bad rows.

use super::*;
use arrow::array::{Array, ArrayRef, Float64Array, Float64Builder, ListBuilder, StringArray};
use arrow::datatypes::{DataType, Field};

/// A part using every field the TOML format has.
const FULL: &str = r#"
id = "full"
robot = "viper_s650"
base = { position_mm = [10, -20, 5], rotation = [[0, -1, 0], [1, 0, 0], [0, 0, 1]] }
tool = { xyz_mm = [0, 0, 120], rpy_deg = [0, -90, 0] }
[[obstacles]]
id = "clamp"
role = "fixture"
shape = { kind = "box", center_mm = [400, 0, 50], half_extents_mm = [10, 20, 30], rpy_deg = [0, 0, 15] }
exempt_links = [1, 2]
[[obstacles]]
id = "casting"
shape = { kind = "mesh", path = "meshes/casting.stl", scale_to_m = 0.001 }
[[obstacles]]
id = "wedge"
shape = { kind = "planes", planes = [[1, 0, 0, -300], [0, 0, -1, 40]] }
[[tasks]]
id = "A"
position_mm = [450, 10, 60]
rpy_deg = [180, 0, 30]
cluster = "top"
path = { duration_s = 1.5, waypoints_mm = [[460, 10, 60], [470, 12, 60]] }
[[tasks]]
id = "B"
position_mm = [450, -40, 30]
rotation = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
path = { duration_s = 0.25 }
[[connections]]
a = "A"
b = "B"
kind = "forbidden"
[[homes]]
id = "rest"
joints_deg = [0, -90, 180, 0, 0, 0]
"#;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Writes parts as catalog tables into `dir`.
fn write_tables(dir: &Path, parts: &[Part]) {
    let rows: Vec<Vec<RecordBatch>> = parts.iter().map(|p| part_rows(p).unwrap()).collect();
    for (k, name) in TABLES.iter().enumerate() {
        let def = spindle_schemas::table(name).unwrap();
        let batches: Vec<RecordBatch> = rows.iter().map(|r| r[k].clone()).collect();
        tableio::write_table(&dir.join(format!("{name}.parquet")), def, &batches).unwrap();
    }
}

fn read_back(dir: &Path) -> Vec<CatalogEntry> {
    load_tables(dir).unwrap()
}

fn table(dir: &Path, name: &str) -> RecordBatch {
    let batches = tableio::read_parquet(&dir.join(format!("{name}.parquet"))).unwrap();
    concat_batches(&batches[0].schema(), &batches).unwrap()
}

/// Rewrites one table of `dir` with `column` replaced.
fn replace(dir: &Path, name: &str, column: &str, values: ArrayRef) {
    let b = table(dir, name);
    let mut columns = b.columns().to_vec();
    columns[b.schema().index_of(column).unwrap()] = values;
    let def = spindle_schemas::table(name).unwrap();
    let batch = RecordBatch::try_new(Arc::new(def.arrow_schema()), columns).unwrap();
    tableio::write_table(&dir.join(format!("{name}.parquet")), def, &[batch]).unwrap();
}

fn strings(dir: &Path, name: &str, column: &str, row: usize, value: Option<&str>) -> ArrayRef {
    let b = table(dir, name);
    let c = str_col(&b, column).unwrap();
    Arc::new(StringArray::from_iter((0..c.len()).map(|i| {
        if i == row {
            value
        } else {
            (!c.is_null(i)).then(|| c.value(i))
        }
    })))
}

fn typed_error_of(entries: &[CatalogEntry], id: &str) -> StageError {
    match &entries.iter().find(|e| e.id == id).unwrap().part {
        Ok(_) => panic!("part {id} read without error"),
        Err(e) => e.clone(),
    }
}

fn error_of(entries: &[CatalogEntry], id: &str) -> String {
    typed_error_of(entries, id).message
}

#[test]
fn every_toml_field_survives_the_tables() {
    let mut parts = vec![catalog::parse_part(FULL).unwrap()];
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(repo().join("datasets/scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    scenes.sort();
    for f in scenes {
        parts.push(catalog::parse_part(&std::fs::read_to_string(f).unwrap()).unwrap());
    }
    let dir = tempfile::tempdir().unwrap();
    write_tables(dir.path(), &parts);
    let back = read_back(dir.path());
    assert_eq!(back.len(), parts.len());
    for (entry, part) in back.iter().zip(&parts) {
        assert_eq!(entry.id, part.id.0);
        let read = entry.part.as_ref().unwrap();
        assert_eq!(&read.part, part, "part {}", part.id.0);
        assert_eq!(read.dir, dir.path());
    }
    // A part's fingerprint covers its rows only: another part's change leaves it.
    let before: Vec<_> = back.iter().map(|e| e.part.as_ref().unwrap().fingerprint).collect();
    parts[1].tasks[0].position_mm[0] += 1.0;
    write_tables(dir.path(), &parts);
    let after: Vec<_> = read_back(dir.path())
        .iter()
        .map(|e| e.part.as_ref().unwrap().fingerprint)
        .collect();
    assert_eq!(before[0], after[0]);
    assert_ne!(before[1], after[1]);
    assert_eq!(before[2..], after[2..]);
}

#[test]
fn sharded_tables_read_as_one_catalog() {
    let a = catalog::parse_part(FULL).unwrap();
    let b = catalog::parse_part(&FULL.replacen("id = \"full\"", "id = \"other\"", 1)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (k, part) in [&a, &b].into_iter().enumerate() {
        let shard = tempfile::tempdir().unwrap();
        write_tables(shard.path(), std::slice::from_ref(part));
        for name in TABLES {
            let dest = dir.path().join(name).join(format!("shard={k}"));
            std::fs::create_dir_all(&dest).unwrap();
            std::fs::copy(
                shard.path().join(format!("{name}.parquet")),
                dest.join("part-0.parquet"),
            )
            .unwrap();
        }
    }
    let back = read_back(dir.path());
    let parts: Vec<&Part> = back.iter().map(|e| &e.part.as_ref().unwrap().part).collect();
    assert_eq!(parts, [&a, &b]);
}

#[test]
fn bad_rows_fail_their_part_naming_table_row_and_field() {
    let parts: Vec<Part> = ["a", "b", "c", "d", "e", "f"]
        .iter()
        .map(|id| catalog::parse_part(&FULL.replacen("id = \"full\"", &format!("id = \"{id}\""), 1)).unwrap())
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_tables(d, &parts);
    // Three obstacles and two tasks per part, in part order.
    replace(
        d,
        "catalog_obstacles",
        "shape",
        strings(d, "catalog_obstacles", "shape", 3, Some("sphere")),
    );
    replace(
        d,
        "catalog_obstacles",
        "role",
        strings(d, "catalog_obstacles", "role", 6, Some("floor")),
    );
    replace(d, "catalog_tasks", "rpy_y_deg", {
        let b = table(d, "catalog_tasks");
        let c = crate::data::f64_col(&b, "rpy_y_deg").unwrap().clone();
        Arc::new(Float64Array::from_iter(
            (0..c.len()).map(|i| (i != 6 && !c.is_null(i)).then(|| c.value(i))),
        ))
    });
    replace(
        d,
        "catalog_connections",
        "kind",
        strings(d, "catalog_connections", "kind", 4, Some("maybe")),
    );
    replace(
        d,
        "catalog_parts",
        "part",
        strings(d, "catalog_parts", "part", 5, Some("a")),
    );
    let entries = read_back(d);
    let ids: Vec<&str> = entries.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(
        ids,
        ["a", "b", "c", "d", "e", "f"],
        "f has rows but no part row of its own"
    );
    let e = error_of(&entries, "a");
    assert!(
        e.contains("catalog_parts.parquet: rows 1 and 6: part 'a' is defined twice"),
        "{e}"
    );
    let e = error_of(&entries, "b");
    assert!(
        e.contains("catalog_obstacles.parquet: row 4: field 'shape': unknown shape 'sphere'"),
        "{e}"
    );
    let typed = typed_error_of(&entries, "b");
    assert_eq!(typed.kind, crate::error::ErrorKind::Input);
    assert!(
        typed
            .file
            .as_deref()
            .is_some_and(|f| f.ends_with("catalog_obstacles.parquet")),
        "{typed:?}"
    );
    assert_eq!((typed.row, typed.field.as_deref()), (Some(4), Some("shape")));
    let twice = typed_error_of(&entries, "a");
    assert_eq!((twice.row, twice.field.as_deref()), (Some(6), Some("part")));
    let e = error_of(&entries, "c");
    assert!(
        e.contains("catalog_obstacles.parquet: row 7: field 'role': unknown variant `floor`"),
        "{e}"
    );
    let e = error_of(&entries, "d");
    assert!(
        e.contains("catalog_tasks.parquet: row 7: field 'rpy_y_deg': is empty; give all of rpy_x_deg, rpy_y_deg, rpy_z_deg or none"),
        "{e}"
    );
    let e = error_of(&entries, "e");
    assert!(e.contains("catalog_connections.parquet: row 5: field 'kind'"), "{e}");
    let e = error_of(&entries, "f");
    assert!(
        e.contains("part 'f': has rows in catalog_obstacles, catalog_tasks, catalog_connections, catalog_homes but none in catalog_parts"),
        "{e}"
    );
    assert!(entries
        .iter()
        .all(|e| e.part.as_ref().map_or_else(|m| !m.message.contains('\n'), |_| false)));
}

#[test]
fn shapes_lists_and_links_are_checked() {
    let part = catalog::parse_part(FULL).unwrap();
    let cases: [(&str, &str, ArrayRef, &str); 4] = [
        (
            "catalog_obstacles",
            "planes",
            {
                let mut b =
                    ListBuilder::new(Float64Builder::new()).with_field(Field::new("item", DataType::Float64, false));
                b.append(false);
                b.append(false);
                b.values().append_slice(&[1.0, 0.0, 0.0, -300.0, 0.0]);
                b.append(true);
                Arc::new(b.finish())
            },
            "row 3: field 'planes': has 5 values, expected 4 per plane",
        ),
        (
            "catalog_obstacles",
            "exempt_links",
            {
                let mut b =
                    ListBuilder::new(Float64Builder::new()).with_field(Field::new("item", DataType::Float64, false));
                b.values().append_slice(&[1.5]);
                b.append(true);
                b.append(false);
                b.append(false);
                Arc::new(b.finish())
            },
            "row 1: field 'exempt_links': 1.5 is not a body index",
        ),
        (
            "catalog_obstacles",
            "mesh_path",
            Arc::new(StringArray::from(vec![Some("x.stl"), Some("meshes/casting.stl"), None])),
            "row 1: field 'mesh_path': is not used by shape box; leave it empty",
        ),
        (
            "catalog_tasks",
            "rotation",
            {
                let mut b =
                    ListBuilder::new(Float64Builder::new()).with_field(Field::new("item", DataType::Float64, false));
                b.values().append_slice(&[1.0; 9]);
                b.append(true);
                b.values().append_slice(&[1.0; 6]);
                b.append(true);
                Arc::new(b.finish())
            },
            "row 1: field 'rotation': exclusive with rpy_x_deg, rpy_y_deg, rpy_z_deg",
        ),
    ];
    for (name, column, values, expected) in cases {
        let dir = tempfile::tempdir().unwrap();
        write_tables(dir.path(), std::slice::from_ref(&part));
        replace(dir.path(), name, column, values);
        let e = error_of(&read_back(dir.path()), "full");
        assert!(e.contains(&format!("{name}.parquet: {expected}")), "{e}");
    }
    let dir = tempfile::tempdir().unwrap();
    write_tables(dir.path(), &[part]);
    std::fs::remove_file(dir.path().join("catalog_tasks.parquet")).unwrap();
    let e = load_tables(dir.path()).map(|_| ()).unwrap_err().message;
    assert!(
        e.contains("no table catalog_tasks (catalog_tasks.parquet or catalog_tasks/)"),
        "{e}"
    );
}
