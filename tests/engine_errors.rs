//! The typed error in the run's error table: a bad catalog row fails its
//! part alone, and its `errors.parquet` row names the kind, the table file,
//! the row and the field beside the one-line message.

mod common;

use arrow::array::{Array, Int64Array, RecordBatch, StringArray};
use common::*;
use spindle_pipeline::tableio::{read_parquet, write_table};
use std::path::Path;
use std::sync::Arc;

/// The demo catalog written as catalog tables into `<dir>/tables`.
fn demo_tables(dir: &Path) -> std::path::PathBuf {
    let p = write_pipeline(
        dir,
        &format!(
            r#"[pipeline]
name = "tables"
out_dir = "tables"

[sources]
parts = {{ path = "{}", format = "toml" }}

[[stage]]
id = "tables"
kind = "catalog_tables"
inputs = {{ parts = "parts" }}
"#,
            repo().join("datasets/catalogs/demo").display()
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 0, "{}", stderr(&run));
    dir.join("tables")
}

fn one_batch(path: &Path) -> RecordBatch {
    let batches = read_parquet(path).unwrap();
    arrow::compute::concat_batches(&batches[0].schema(), &batches).unwrap()
}

fn strings<'a>(b: &'a RecordBatch, name: &str) -> &'a StringArray {
    b.column_by_name(name).unwrap().as_any().downcast_ref().unwrap()
}

#[test]
fn a_bad_catalog_row_is_an_error_row_with_file_row_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let tables = demo_tables(dir.path());
    // Row 4 of catalog_obstacles is the first obstacle of the second part.
    let obstacles = tables.join("catalog_obstacles.parquet");
    let b = one_batch(&obstacles);
    assert_eq!(strings(&b, "part").value(3), "gen00001");
    let shape = strings(&b, "shape");
    let bad: StringArray = (0..b.num_rows())
        .map(|i| Some(if i == 3 { "sphere" } else { shape.value(i) }))
        .collect();
    let mut columns = b.columns().to_vec();
    columns[b.schema().index_of("shape").unwrap()] = Arc::new(bad);
    let def = spindle_schemas::table("catalog_obstacles").unwrap();
    let batch = RecordBatch::try_new(Arc::new(def.arrow_schema()), columns).unwrap();
    write_table(&obstacles, def, &[batch]).unwrap();

    let p = write_pipeline(
        dir.path(),
        &format!(
            r#"[pipeline]
name = "bad-row"
out_dir = "out"

[sources]
parts = {{ path = "{}", format = "parquet" }}
robot = {{ model = "viper_s650" }}

[[stage]]
id = "copy"
kind = "catalog_tables"
inputs = {{ parts = "parts" }}

[[stage]]
id = "costs"
kind = "movement_costs"
inputs = {{ parts = "parts", robot = "robot" }}
method = "direct"
motions = false
"#,
            tables.display()
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "some parts failed: {}", stderr(&run));
    let out = dir.path().join("out");
    let m = manifest(&out);
    for stage in ["copy", "costs"] {
        assert_eq!(count(&m, stage, "items"), 3);
        assert_eq!(count(&m, stage, "failed"), 1, "{stage}: only the bad part fails");
    }
    let errors = one_batch(&out.join("errors.parquet"));
    assert_eq!(errors.num_rows(), 2, "one row per stage");
    let rows = errors
        .column_by_name("row")
        .unwrap()
        .as_any()
        .downcast_ref::<Int64Array>()
        .unwrap();
    for i in 0..errors.num_rows() {
        assert_eq!(strings(&errors, "part").value(i), "gen00001");
        assert_eq!(strings(&errors, "kind").value(i), "input");
        let file = strings(&errors, "file").value(i);
        assert_eq!(Path::new(file), obstacles, "file column names the table file");
        assert_eq!(rows.value(i), 4, "1-based data row");
        assert_eq!(strings(&errors, "field").value(i), "shape");
        let message = strings(&errors, "message").value(i);
        assert_eq!(
            message,
            format!(
                "{}: row 4: field 'shape': unknown shape 'sphere'; expected box, planes, half_space or mesh",
                obstacles.display()
            ),
            "the message people read is the one-line text as before"
        );
    }
}
