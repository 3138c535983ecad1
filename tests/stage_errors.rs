//! Typed errors of the `sequence` and `trajectories` kinds: a bad input row
//! fails its part alone (or is a row-level note), and its `errors.parquet`
//! row names the kind, the table file, the 1-based data row and the column
//! beside the one-line message.

mod common;

use arrow::array::{Array, ArrayRef, Float64Array, Int64Array, ListArray, RecordBatch, StringArray};
use arrow::buffer::OffsetBuffer;
use arrow::datatypes::DataType;
use common::*;
use spindle_pipeline::tableio::{read_parquet, write_table};
use std::path::Path;
use std::sync::Arc;

/// One error row: (stage, part, kind, file, row, field, message).
type ErrorRow = (
    String,
    String,
    String,
    Option<String>,
    Option<i64>,
    Option<String>,
    String,
);

fn error_rows(out: &Path) -> Vec<ErrorRow> {
    let batches = read_parquet(&out.join("errors.parquet")).unwrap();
    let mut rows = Vec::new();
    for b in &batches {
        let s = |name: &str| -> StringArray {
            b.column_by_name(name)
                .unwrap()
                .as_any()
                .downcast_ref::<StringArray>()
                .unwrap()
                .clone()
        };
        let opt = |a: &StringArray, i: usize| a.is_valid(i).then(|| a.value(i).to_string());
        let (stage, part, kind, file, field, message) =
            (s("stage"), s("part"), s("kind"), s("file"), s("field"), s("message"));
        let row = b
            .column_by_name("row")
            .unwrap()
            .as_any()
            .downcast_ref::<Int64Array>()
            .unwrap();
        for i in 0..b.num_rows() {
            rows.push((
                stage.value(i).to_string(),
                part.value(i).to_string(),
                kind.value(i).to_string(),
                opt(&file, i),
                row.is_valid(i).then(|| row.value(i)),
                opt(&field, i),
                message.value(i).to_string(),
            ));
        }
    }
    rows.sort();
    rows
}

fn the_error<'a>(rows: &'a [ErrorRow], part: &str) -> &'a ErrorRow {
    let mine: Vec<&ErrorRow> = rows.iter().filter(|r| r.1 == part).collect();
    assert_eq!(mine.len(), 1, "one error row for part {part}: {rows:?}");
    mine[0]
}

#[test]
fn bad_cost_and_constraint_rows_name_table_row_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let costs = dir.path().join("task_costs.csv");
    // Data rows 1-3: part good; 4-6: part same_task (row 5 pairs t1 with
    // itself); 7-9: part bad_kind, whose constraint row 2 has an unknown kind.
    std::fs::write(
        &costs,
        "part,task_a,task_b,time_s,feasible\n\
         good,t1,t2,1.0,true\ngood,t1,t3,2.0,true\ngood,t2,t3,1.5,true\n\
         same_task,t1,t2,1.0,true\nsame_task,t1,t1,2.0,true\nsame_task,t2,t1,1.5,true\n\
         bad_kind,t1,t2,1.0,true\nbad_kind,t1,t3,2.0,true\nbad_kind,t2,t3,1.5,true\n",
    )
    .unwrap();
    let constraints = dir.path().join("constraints.csv");
    std::fs::write(
        &constraints,
        "part,kind,a,b\nbad_kind,start,t1,\nbad_kind,clusterr,t2,c1\n",
    )
    .unwrap();
    let p = write_pipeline(
        dir.path(),
        &sequence_toml(
            "sequence-errors",
            "out",
            None,
            "task_costs = { path = \"task_costs.csv\" }\nconstraints = { path = \"constraints.csv\" }",
            r#"task_costs = "task_costs", constraints = "constraints""#,
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "some parts failed: {}", stderr(&run));
    let out = dir.path().join("out");
    let m = manifest(&out);
    assert_eq!((count(&m, "order", "items"), count(&m, "order", "failed")), (3, 2));
    let rows = error_rows(&out);
    assert_eq!(rows.len(), 2, "{rows:?}");
    let costs_file = costs.display().to_string();
    let same = the_error(&rows, "same_task");
    assert_eq!(
        (same.2.as_str(), same.3.as_deref(), same.4, same.5.as_deref()),
        ("input", Some(costs_file.as_str()), Some(5), Some("task_b"))
    );
    assert_eq!(
        same.6,
        format!("{costs_file}: data row 5: task_a and task_b are both 't1'")
    );
    let constraints_file = constraints.display().to_string();
    let kind = the_error(&rows, "bad_kind");
    assert_eq!(
        (kind.2.as_str(), kind.3.as_deref(), kind.4, kind.5.as_deref()),
        ("input", Some(constraints_file.as_str()), Some(2), Some("kind"))
    );
    assert_eq!(
        kind.6,
        format!(
            "{constraints_file}: data row 2: column 'kind' is 'clusterr', expected cluster, forced, forbidden, start, end or tool"
        )
    );
    let tours = rows_of(&out.join("tours.parquet"));
    assert!(
        tours.iter().any(|r| r.contains("good")),
        "the good part is sequenced: {tours:?}"
    );
}

#[test]
fn bad_reference_rows_name_table_row_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let mut costs = String::from("part,task_a,task_b,time_s,feasible\n");
    for part in ["good", "twice", "unknown", "missing"] {
        for (a, b, t) in [("t1", "t2", 1.0), ("t1", "t3", 2.0), ("t2", "t3", 1.5)] {
            costs.push_str(&format!("{part},{a},{b},{t},true\n"));
        }
    }
    std::fs::write(dir.path().join("task_costs.csv"), costs).unwrap();
    let reference = dir.path().join("reference.csv");
    // Data rows 1-3 good; 4-6 twice (row 6 repeats t1); 7-9 unknown (row 8
    // names t9); 10-11 missing (t3 absent: no single row at fault).
    std::fs::write(
        &reference,
        "part,position,task\n\
         good,1,t1\ngood,2,t2\ngood,3,t3\n\
         twice,1,t1\ntwice,2,t2\ntwice,3,t1\n\
         unknown,1,t1\nunknown,2,t9\nunknown,3,t3\n\
         missing,1,t1\nmissing,2,t2\n",
    )
    .unwrap();
    let p = write_pipeline(
        dir.path(),
        &sequence_toml(
            "reference-errors",
            "out",
            None,
            "task_costs = { path = \"task_costs.csv\" }\nreference = { path = \"reference.csv\" }",
            r#"task_costs = "task_costs", reference = "reference""#,
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "some parts failed: {}", stderr(&run));
    let out = dir.path().join("out");
    let rows = error_rows(&out);
    assert_eq!(rows.len(), 3, "{rows:?}");
    let file = reference.display().to_string();
    let fields = |part: &str| {
        let e = the_error(&rows, part);
        (e.2.clone(), e.3.clone(), e.4, e.5.clone())
    };
    let input = |row: Option<i64>, field: &str| ("input".to_string(), Some(file.clone()), row, Some(field.to_string()));
    assert_eq!(fields("twice"), input(Some(6), "task"));
    assert_eq!(
        the_error(&rows, "twice").6,
        format!("{file}: data row 6: task 't1' is listed twice (also {file}: data row 4)")
    );
    assert_eq!(fields("unknown"), input(Some(8), "task"));
    assert_eq!(fields("missing"), input(None, "task"));
    let tours = rows_of(&out.join("tours.parquet"));
    assert!(
        tours.iter().any(|r| r.contains("good")),
        "the good part is sequenced: {tours:?}"
    );
}

/// Per part: task order, leg times and task times of a closed tour.
struct Tour<'a> {
    part: &'a str,
    tasks: &'a [&'a str],
    legs: &'a [f64],
}

fn tours_batch(tours: &[Tour]) -> RecordBatch {
    let (mut part, mut position, mut task, mut leg, mut cumulative) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for t in tours {
        for (k, name) in t.tasks.iter().enumerate() {
            part.push(t.part);
            position.push(k as i64);
            task.push(*name);
            leg.push(t.legs[k]);
            cumulative.push(t.legs[1..=k].iter().sum::<f64>());
        }
    }
    let n = part.len();
    let columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from(part)),
        Arc::new(Int64Array::from(position)),
        Arc::new(StringArray::from(task)),
        Arc::new(StringArray::from(vec![None::<&str>; n])),
        Arc::new(Int64Array::from(vec![None::<i64>; n])),
        Arc::new(Float64Array::from(leg)),
        Arc::new(Float64Array::from(vec![0.0; n])),
        Arc::new(Float64Array::from(cumulative)),
    ];
    let def = spindle_schemas::table("tours").unwrap();
    RecordBatch::try_new(Arc::new(def.arrow_schema()), columns).unwrap()
}

/// Two samples (6 joints, 1 s apart) per (part, task_a, task_b); the sample
/// at 0-based row `short_row` has 5 joint positions.
fn motions_batch(pairs: &[(&str, &str, &str)], short_row: usize) -> RecordBatch {
    let (mut part, mut a, mut b, mut sample, mut time, mut q) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &(p, ta, tb) in pairs {
        for s in 0..2 {
            let joints = if q.len() == short_row { 5 } else { 6 };
            part.push(p);
            a.push(ta);
            b.push(tb);
            sample.push(s);
            time.push(s as f64);
            q.push(vec![0.1 * s as f64; joints]);
        }
    }
    let def = spindle_schemas::table("motion_samples").unwrap();
    let schema = Arc::new(def.arrow_schema());
    let DataType::List(item) = schema.field_with_name("positions_rad").unwrap().data_type().clone() else {
        panic!("positions_rad is a list column");
    };
    let offsets = OffsetBuffer::from_lengths(q.iter().map(Vec::len));
    let values = Float64Array::from(q.concat());
    let columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from(part)),
        Arc::new(StringArray::from(a)),
        Arc::new(StringArray::from(b)),
        Arc::new(Int64Array::from(sample)),
        Arc::new(Float64Array::from(time)),
        Arc::new(ListArray::new(item, offsets, Arc::new(values), None)),
    ];
    RecordBatch::try_new(schema, columns).unwrap()
}

#[test]
fn bad_tour_and_motion_rows_name_table_row_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let tasks = ["t1", "t2", "t3"];
    let legs = [1.0, 1.0, 1.0];
    // Tour rows 1-3: good; 4-6: nan_leg (row 5 has a NaN leg time); 7-9:
    // gap (its tour reaches t3 from t2 at row 9, a pair without motion);
    // 10-12: short_q, whose motion sample row 8 has 5 joint positions.
    let nan = [1.0, f64::NAN, 1.0];
    let tours = tours_batch(&[
        Tour {
            part: "good",
            tasks: &tasks,
            legs: &legs,
        },
        Tour {
            part: "nan_leg",
            tasks: &tasks,
            legs: &nan,
        },
        Tour {
            part: "gap",
            tasks: &tasks,
            legs: &legs,
        },
        Tour {
            part: "short_q",
            tasks: &tasks,
            legs: &legs,
        },
    ]);
    let mut pairs = Vec::new();
    for part in ["good", "nan_leg", "short_q"] {
        pairs.extend([(part, "t1", "t2"), (part, "t2", "t3"), (part, "t3", "t1")]);
    }
    pairs.extend([("gap", "t1", "t2"), ("gap", "t3", "t1")]);
    // Rows 0-5 are good's samples, 6-11 nan_leg's, 12-17 short_q's: its row 13 (1-based 14).
    let motions = motions_batch(&pairs, 13);
    let tours_file = dir.path().join("tours.parquet");
    let motions_file = dir.path().join("motions.parquet");
    write_table(&tours_file, spindle_schemas::table("tours").unwrap(), &[tours]).unwrap();
    write_table(
        &motions_file,
        spindle_schemas::table("motion_samples").unwrap(),
        &[motions],
    )
    .unwrap();
    let p = write_pipeline(
        dir.path(),
        r#"[pipeline]
name = "trajectory-errors"
out_dir = "out"

[sources]
tours = { path = "tours.parquet" }
motions = { path = "motions.parquet" }
robot = { model = "viper_s650" }

[[stage]]
id = "cycle"
kind = "trajectories"
inputs = { tours = "tours", motions = "motions", robot = "robot" }
scene = false
"#,
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "some parts failed: {}", stderr(&run));
    let out = dir.path().join("out");
    let m = manifest(&out);
    assert_eq!((count(&m, "cycle", "items"), count(&m, "cycle", "failed")), (4, 3));
    let rows = error_rows(&out);
    assert_eq!(rows.len(), 3, "{rows:?}");
    let (tours_path, motions_path) = (tours_file.display().to_string(), motions_file.display().to_string());
    let nan_leg = the_error(&rows, "nan_leg");
    assert_eq!(
        (
            nan_leg.2.as_str(),
            nan_leg.3.as_deref(),
            nan_leg.4,
            nan_leg.5.as_deref()
        ),
        ("input", Some(tours_path.as_str()), Some(5), Some("leg_time_s"))
    );
    assert_eq!(
        nan_leg.6,
        format!("{tours_path}: data row 5: column 'leg_time_s' is NaN, expected a finite non-negative time")
    );
    let gap = the_error(&rows, "gap");
    assert_eq!(
        (gap.2.as_str(), gap.3.as_deref(), gap.4, gap.5.as_deref()),
        ("input", Some(tours_path.as_str()), Some(9), Some("task"))
    );
    assert_eq!(gap.6, "1 of 3 legs have no recorded motion");
    let short = the_error(&rows, "short_q");
    assert_eq!(
        (short.2.as_str(), short.3.as_deref(), short.4, short.5.as_deref()),
        ("input", Some(motions_path.as_str()), Some(14), Some("positions_rad"))
    );
    assert!(
        short.6.starts_with(&format!(
            "{motions_path}: data row 14: column 'positions_rad' has 5 value(s)"
        )),
        "{}",
        short.6
    );
    let cycles = rows_of(&out.join("cycles.parquet"));
    assert_eq!(cycles.len(), 2, "good and gap have cycles: {cycles:?}");
    assert!(
        out.join("cycle/cycle/good.mcap").exists(),
        "the good part's cycle file is written"
    );
}
