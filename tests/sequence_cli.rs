//! End-to-end tests of `spindle sequence` (issue 5, interfaces): the shared
//! TSPLIB instances solved to their published optima with a proof, a GTSP
//! instance at its reference value, a CSV matrix with clusters, forced and
//! forbidden connections, a Parquet matrix, and every bad-input case giving
//! one clear line and exit code 1.

mod common;

use common::*;
use spindle_sequence::{parse_tsplib, CostMatrix};
use std::path::Path;

/// Runs `spindle sequence ... --json` and parses its single JSON object.
fn solve_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["sequence"];
    all.extend_from_slice(args);
    all.push("--json");
    let out = spindle(&all);
    assert_eq!(code(&out), 0, "spindle {all:?}: {}", stderr(&out));
    let text = stdout(&out);
    let mut objects = serde_json::Deserializer::from_str(&text).into_iter::<serde_json::Value>();
    let first = objects.next().expect("one JSON object").expect("valid JSON");
    assert!(objects.next().is_none(), "exactly one JSON object on stdout: {text}");
    for key in [
        "n",
        "length",
        "lower_bound",
        "optimal",
        "gap",
        "tour",
        "seconds",
        "best_found_at_s",
        "stop_rule",
    ] {
        assert!(first.get(key).is_some(), "key {key} in {first}");
    }
    first
}

fn tour_of(v: &serde_json::Value) -> Vec<usize> {
    v["tour"]
        .as_array()
        .expect("tour array")
        .iter()
        .map(|x| x.as_u64().expect("node id") as usize)
        .collect()
}

fn assert_permutation(tour: &[usize], n: usize) {
    let mut sorted = tour.to_vec();
    sorted.sort_unstable();
    assert_eq!(
        sorted,
        (0..n).collect::<Vec<_>>(),
        "tour {tour:?} is a permutation of 0..{n}"
    );
}

fn closed_length(m: &CostMatrix, tour: &[usize]) -> f64 {
    (0..tour.len())
        .map(|p| m.get(tour[p], tour[(p + 1) % tour.len()]))
        .sum()
}

/// Fails (exit 1, one `error:` line containing `needle`).
fn assert_bad(args: &[&str], needle: &str) {
    let mut all = vec!["sequence"];
    all.extend_from_slice(args);
    let out = spindle(&all);
    let err = stderr(&out);
    assert_eq!(code(&out), 1, "spindle {all:?} should fail: {err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains(needle), "'{needle}' in: {err}");
    assert!(stdout(&out).is_empty(), "nothing on stdout");
}

#[test]
fn tsplib_instances_reach_published_optima_with_proof() {
    let Some(shared) = shared_datasets() else {
        return;
    };
    for (name, optimum) in [
        ("ulysses22", 7013.0),
        ("eil51", 426.0),
        ("berlin52", 7542.0),
        ("kroA100", 21282.0),
    ] {
        let path = shared.join(format!("tsplib/{name}.tsp"));
        let v = solve_json(&[path.to_str().unwrap(), "--time-limit", "120", "--seed", "3"]);
        let inst = parse_tsplib(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let n = inst.costs.n();
        assert_eq!(v["n"].as_u64(), Some(n as u64), "{name}");
        let tour = tour_of(&v);
        assert_permutation(&tour, n);
        let length = v["length"].as_f64().unwrap();
        assert_eq!(
            closed_length(&inst.costs, &tour),
            length,
            "{name}: reported length equals the recomputed one"
        );
        assert_eq!(length, optimum, "{name}: published optimum");
        assert_eq!(v["optimal"], true, "{name}: proven optimal");
        assert_eq!(v["lower_bound"].as_f64(), Some(optimum), "{name}");
        assert_eq!(v["gap"].as_f64(), Some(0.0), "{name}");
        assert_eq!(v["stop_rule"], "proven", "{name}");
    }
}

#[test]
fn gtsp_instance_reaches_its_reference_value() {
    let Some(shared) = shared_datasets() else {
        return;
    };
    let path = shared.join("gtsp/11eil51.gtsp");
    let v = solve_json(&[path.to_str().unwrap(), "--time-limit", "60", "--max-iterations", "2000"]);
    let inst = parse_tsplib(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let tour = tour_of(&v);
    assert_eq!(v["n"].as_u64(), Some(11));
    assert_eq!(tour.len(), 11);
    for (k, set) in inst.sets.iter().enumerate() {
        assert_eq!(
            tour.iter().filter(|t| set.contains(t)).count(),
            1,
            "set #{k} visited exactly once"
        );
    }
    let length = v["length"].as_f64().unwrap();
    assert_eq!(closed_length(&inst.costs, &tour), length);
    assert_eq!(length, 174.0, "GTSPLIB reference value of 11eil51");
    let lb = v["lower_bound"].as_f64().unwrap();
    assert!(lb > 0.0 && lb <= length, "set-level bound {lb} <= {length}");
    let estimate = v["independent_choice_length"].as_f64().unwrap();
    let executed = v["independent_order_length"].as_f64().unwrap();
    assert!(
        lb <= estimate && estimate <= length && length <= executed,
        "thesis-style estimate {estimate} <= consistent optimum {length} <= its order executed {executed}"
    );
    let text = spindle(&["sequence", path.to_str().unwrap(), "--max-iterations", "2000"]);
    assert!(
        stdout(&text).contains(&format!("thesis-style {estimate} (each leg picks its own nodes)")),
        "{}",
        stdout(&text)
    );
}

/// Issue 18: without an iteration cap, a 100-node, 20-set GTSP stops by the
/// stall rule long before its time limit, at the reference value, and says so.
#[test]
fn gtsp_20kroa100_stops_by_the_stall_rule_at_its_reference_value() {
    let Some(shared) = shared_datasets() else {
        return;
    };
    let path = shared.join("gtsp/20kroA100.gtsp");
    let v = solve_json(&[path.to_str().unwrap(), "--time-limit", "600", "--seed", "1"]);
    assert_eq!(
        v["length"].as_f64(),
        Some(9711.0),
        "GTSPLIB reference value of 20kroA100"
    );
    assert_eq!(v["stop_rule"], "stalled", "{v}");
    let (found, seconds) = (v["best_found_at_s"].as_f64().unwrap(), v["seconds"].as_f64().unwrap());
    assert!(
        found <= seconds && seconds < 600.0,
        "best found at {found} s of {seconds} s"
    );
    println!("20kroA100: 9711 found at {found:.3} s, stopped by the stall rule at {seconds:.3} s");
    let lb = v["lower_bound"].as_f64().unwrap();
    assert!(lb > 0.0 && lb <= 9711.0 && v["gap"].as_f64().unwrap() >= 0.0);
}

/// A 10-node grid-like matrix whose plain optimum breaks the constraints below.
fn matrix_csv(header: bool) -> (String, Vec<Vec<f64>>) {
    let pts: Vec<(f64, f64)> = (0..10).map(|i| ((i % 5) as f64 * 10.0, (i / 5) as f64 * 7.0)).collect();
    let rows: Vec<Vec<f64>> = pts
        .iter()
        .map(|a| {
            pts.iter()
                .map(|b| ((a.0 - b.0).hypot(a.1 - b.1) + 0.5).floor())
                .collect()
        })
        .collect();
    let mut s = String::new();
    if header {
        s.push_str(&(0..10).map(|i| format!("n{i}")).collect::<Vec<_>>().join(","));
        s.push('\n');
    }
    for r in &rows {
        s.push_str(&r.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(","));
        s.push('\n');
    }
    (s, rows)
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn edges(tour: &[usize], closed: bool) -> Vec<(usize, usize)> {
    let legs = if closed { tour.len() } else { tour.len() - 1 };
    (0..legs)
        .map(|p| {
            (
                tour[p].min(tour[(p + 1) % tour.len()]),
                tour[p].max(tour[(p + 1) % tour.len()]),
            )
        })
        .collect()
}

#[test]
fn csv_matrix_with_clusters_forced_and_forbidden() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, rows) = matrix_csv(true);
    let m = write(dir.path(), "m.csv", &csv);
    let clusters = write(dir.path(), "clusters.txt", "# two clusters\n0,5,9\n2 3\n");
    let forced = write(dir.path(), "forced.txt", "1,8\n");
    let forbidden = write(dir.path(), "forbidden.txt", "0,1\n3,4\n");
    let v = solve_json(&[
        &m,
        "--clusters",
        &clusters,
        "--forced",
        &forced,
        "--forbidden",
        &forbidden,
    ]);
    let tour = tour_of(&v);
    assert_permutation(&tour, 10);
    let e = edges(&tour, true);
    assert!(e.contains(&(1, 8)), "forced 1-8 in {tour:?}");
    assert!(
        !e.contains(&(0, 1)) && !e.contains(&(3, 4)),
        "forbidden edges absent from {tour:?}"
    );
    for cluster in [vec![0, 5, 9], vec![2, 3]] {
        let crossings = e
            .iter()
            .filter(|(a, b)| cluster.contains(a) != cluster.contains(b))
            .count();
        assert_eq!(crossings, 2, "cluster {cluster:?} contiguous in {tour:?}");
    }
    let costs = CostMatrix::from_rows(&rows).unwrap();
    assert_eq!(closed_length(&costs, &tour), v["length"].as_f64().unwrap());
    assert_eq!(v["optimal"], true);
    let plain = solve_json(&[&m]);
    assert!(
        plain["length"].as_f64().unwrap() < v["length"].as_f64().unwrap(),
        "the constraints cost something"
    );

    let one_based = write(dir.path(), "clusters1.txt", "1,6,10\n3 4\n");
    let forced1 = write(dir.path(), "forced1.txt", "2,9\n");
    let forbidden1 = write(dir.path(), "forbidden1.txt", "1,2\n4,5\n");
    let v1 = solve_json(&[
        &m,
        "--one-based",
        "--clusters",
        &one_based,
        "--forced",
        &forced1,
        "--forbidden",
        &forbidden1,
    ]);
    assert_eq!(v1["length"], v["length"], "1-based files describe the same problem");
}

#[test]
fn open_path_between_fixed_ends() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, rows) = matrix_csv(false);
    let m = write(dir.path(), "m.csv", &csv);
    let v = solve_json(&[&m, "--start", "2", "--end", "7"]);
    let tour = tour_of(&v);
    assert_permutation(&tour, 10);
    assert_eq!((tour[0], tour[9]), (2, 7));
    let costs = CostMatrix::from_rows(&rows).unwrap();
    assert_eq!(costs.path_length(&tour), v["length"].as_f64().unwrap());
    assert_eq!(v["optimal"], true);
    let closed = solve_json(&[&m]);
    let closing = costs.get(7, 2);
    assert!(
        closed["length"].as_f64().unwrap() <= v["length"].as_f64().unwrap() + closing,
        "the optimal tour is no longer than the path closed by its 7-2 leg"
    );
}

#[test]
fn parquet_matrix_matches_csv() {
    use arrow::array::{ArrayRef, Float64Array, StringArray};
    use arrow::datatypes::{DataType, Field, Schema};
    use std::sync::Arc;
    let dir = tempfile::tempdir().unwrap();
    let (csv, rows) = matrix_csv(false);
    let m = write(dir.path(), "m.csv", &csv);
    let mut fields = vec![Field::new("label", DataType::Utf8, false)];
    let mut columns: Vec<ArrayRef> = vec![Arc::new(StringArray::from(
        (0..10).map(|i| format!("t{i}")).collect::<Vec<_>>(),
    ))];
    for j in 0..10 {
        fields.push(Field::new(format!("to_{j}"), DataType::Float64, false));
        columns.push(Arc::new(Float64Array::from(
            rows.iter().map(|r| r[j]).collect::<Vec<_>>(),
        )));
    }
    let batch = arrow::record_batch::RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).unwrap();
    let path = dir.path().join("m.parquet");
    let mut w =
        parquet::arrow::ArrowWriter::try_new(std::fs::File::create(&path).unwrap(), batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
    let pq = solve_json(&[path.to_str().unwrap()]);
    let text = solve_json(&[&m]);
    assert_eq!(pq["length"], text["length"]);
    assert_eq!(pq["n"].as_u64(), Some(10));

    let human = spindle(&["sequence", path.to_str().unwrap()]);
    assert_eq!(code(&human), 0);
    assert!(
        stdout(&human).contains(&format!("length       {}", text["length"].as_f64().unwrap())),
        "{}",
        stdout(&human)
    );
}

#[test]
fn bad_inputs_give_one_line_and_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = matrix_csv(false);
    let m = write(dir.path(), "m.csv", &csv);
    assert_bad(&[&dir.path().join("absent.tsp").display().to_string()], "absent.tsp");
    let ragged = write(dir.path(), "ragged.csv", "0,1,2\n1,0\n2,3,0\n");
    assert_bad(&[&ragged], "not square");
    let asym = write(dir.path(), "asym.csv", "0,1,2\n1,0,3\n2,4,0\n");
    assert_bad(&[&asym], "not symmetric");
    let negative = write(dir.path(), "neg.csv", "0,-1,2\n-1,0,3\n2,3,0\n");
    assert_bad(&[&negative], "not a finite non-negative number");
    let nan = write(dir.path(), "nan.csv", "0,NaN,2\nNaN,0,3\n2,3,0\n");
    assert_bad(&[&nan], "c[0][1]");
    let text = write(dir.path(), "text.csv", "0,1\n1,x\n");
    assert_bad(&[&text], "line 2: 'x' is not a number");
    let tsp = write(dir.path(), "bad.tsp", "NAME : bad\nTYPE : ATSP\nDIMENSION : 3\n");
    assert_bad(&[&tsp], "TYPE ATSP is not supported");
    let unknown = write(dir.path(), "unknown.txt", "0,42\n");
    assert_bad(&[&m, "--forced", &unknown], "unknown node id 42");
    let subtour = write(dir.path(), "subtour.txt", "0,1\n1,2\n2,0\n");
    assert_bad(&[&m, "--forced", &subtour], "sub-tour");
    let degree = write(dir.path(), "degree.txt", "0,1\n0,2\n0,3\n");
    assert_bad(&[&m, "--forced", &degree], "degree 3");
    let both = write(dir.path(), "both.txt", "4,5\n");
    assert_bad(
        &[&m, "--forced", &both, "--forbidden", &both],
        "both forced (eq. 29) and forbidden (eq. 30)",
    );
    let cluster = write(dir.path(), "cluster.txt", "0,1,2\n");
    let leaving = write(dir.path(), "leaving.txt", "0,5\n1,6\n2,7\n");
    assert_bad(&[&m, "--clusters", &cluster, "--forced", &leaving], "cluster #0");
    let star: String = (1..10).map(|j| format!("0,{j}\n")).collect();
    let isolating = write(dir.path(), "isolating.txt", &star);
    assert_bad(&[&m, "--forbidden", &isolating], "no tour");
    let triple = write(dir.path(), "triple.txt", "1,2,3\n");
    assert_bad(&[&m, "--forbidden", &triple], "triple.txt: line 1: expected one pair");
    assert_bad(&[&m, "--start", "10"], "unknown node id 10");
    assert_bad(&[&m, "--one-based", "--start", "0"], "--start 0");
    assert_bad(&[&m, "--time-limit", "0"], "--time-limit 0");
    if let Some(shared) = shared_datasets() {
        let gtsp = shared.join("gtsp/11eil51.gtsp");
        assert_bad(
            &[gtsp.to_str().unwrap(), "--forced", &both],
            "GTSP instance takes no constraints",
        );
    }
}
