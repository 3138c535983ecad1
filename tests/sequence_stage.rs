//! End-to-end tests of the `sequence` stage kind (issue 5, thesis ch. 4):
//! a pipeline over generated task costs of several parts (among them the
//! 22-position case with Table 9's clusters, a part closed through a home,
//! an open path between two homes), checking every tour against its
//! constraints and its costs, the cache, and per-part failure isolation.

mod common;

use arrow::array::{Array, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray};
use common::*;
use spindle_pipeline::tableio::read_parquet;
use spindle_sequence::seed_cases::POINTS_MM;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Tool speed turning distances into movement times.
const SPEED_MM_S: f64 = 500.0;

/// One generated part: task positions and its constraint rows.
struct GenPart {
    id: &'static str,
    points: Vec<(String, [f64; 3])>,
    infeasible: Vec<(String, String)>,
    /// (kind, a, b) rows of the constraints table.
    constraints: Vec<(&'static str, String, String)>,
}

impl GenPart {
    fn time(&self, a: &str, b: &str) -> f64 {
        let pa = self.points.iter().find(|p| p.0 == a).unwrap().1;
        let pb = self.points.iter().find(|p| p.0 == b).unwrap().1;
        let d = ((pa[0] - pb[0]).powi(2) + (pa[1] - pb[1]).powi(2) + (pa[2] - pb[2]).powi(2)).sqrt();
        // Millisecond resolution, as a cost table would store it.
        (d / SPEED_MM_S * 1000.0).round() / 1000.0
    }

    fn is_infeasible(&self, a: &str, b: &str) -> bool {
        self.infeasible
            .iter()
            .any(|(x, y)| (x == a && y == b) || (x == b && y == a))
    }
}

/// Deterministic pseudo-random positions on a 400 x 300 x 100 mm part.
fn random_points(prefix: &str, n: usize, seed: u64) -> Vec<(String, [f64; 3])> {
    let mut s = seed;
    let mut next = move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|i| {
            (
                format!("{prefix}{i:02}"),
                [400.0 * next(), 300.0 * next(), 100.0 * next()],
            )
        })
        .collect()
}

fn pair(a: &str, b: &str) -> (String, String) {
    (a.to_string(), b.to_string())
}

fn parts() -> Vec<GenPart> {
    let t22: Vec<(String, [f64; 3])> = POINTS_MM
        .iter()
        .enumerate()
        .map(|(i, p)| (format!("t{:02}", i + 1), *p))
        .collect();
    let table_9 = [(1, 4), (5, 8), (9, 14), (15, 19), (20, 22)];
    let mut clustered = Vec::new();
    for (k, &(a, b)) in table_9.iter().enumerate() {
        for i in a..=b {
            clustered.push(("cluster", format!("t{i:02}"), format!("c{}", k + 1)));
        }
    }
    let mut homed = random_points("h", 10, 7);
    homed.push(("home".into(), [-100.0, -100.0, 300.0]));
    let mut path = random_points("q", 8, 11);
    path.push(("home_a".into(), [-100.0, -100.0, 300.0]));
    path.push(("home_b".into(), [450.0, 300.0, 300.0]));
    vec![
        GenPart {
            id: "p22_plain",
            points: t22.clone(),
            infeasible: vec![],
            constraints: vec![],
        },
        GenPart {
            id: "p22_table9",
            points: t22,
            infeasible: vec![],
            constraints: clustered,
        },
        GenPart {
            id: "p_bad",
            points: random_points("b", 6, 3),
            infeasible: vec![],
            constraints: vec![
                ("forced", "b00".into(), "b01".into()),
                ("forbidden", "b01".into(), "b00".into()),
            ],
        },
        GenPart {
            id: "p_home",
            points: homed,
            infeasible: vec![pair("h00", "h01"), pair("h02", "home")],
            constraints: vec![
                ("start", "home".into(), String::new()),
                ("end", "home".into(), String::new()),
                ("forbidden", "h03".into(), "h04".into()),
                ("cluster", "h05".into(), "outer".into()),
                ("cluster", "h06".into(), "outer".into()),
                ("cluster", "h07".into(), "outer".into()),
                ("cluster", "h05".into(), "inner".into()),
                ("cluster", "h06".into(), "inner".into()),
            ],
        },
        GenPart {
            id: "p_path",
            points: path,
            infeasible: vec![],
            constraints: vec![
                ("start", "home_a".into(), String::new()),
                ("end", "home_b".into(), String::new()),
                ("forced", "q00".into(), "q07".into()),
            ],
        },
    ]
}

fn costs_csv(parts: &[GenPart]) -> String {
    let mut s = String::from("part,task_a,task_b,time_s,feasible\n");
    for p in parts {
        for (i, a) in p.points.iter().enumerate() {
            for b in &p.points[i + 1..] {
                if p.is_infeasible(&a.0, &b.0) {
                    s.push_str(&format!("{},{},{},,false\n", p.id, a.0, b.0));
                } else {
                    s.push_str(&format!("{},{},{},{},true\n", p.id, a.0, b.0, p.time(&a.0, &b.0)));
                }
            }
        }
    }
    s
}

fn constraints_csv(parts: &[GenPart]) -> String {
    let mut s = String::from("part,kind,a,b\n");
    for p in parts {
        for (kind, a, b) in &p.constraints {
            s.push_str(&format!("{},{kind},{a},{b}\n", p.id));
        }
    }
    s
}

/// A pipeline of one `sequence` stage `order` reading `sources` (TOML lines
/// of the `[sources]` table) wired as `inputs` (the stage's inline input table).
fn sequence_toml(name: &str, out_dir: &str, seed: Option<u64>, sources: &str, inputs: &str) -> String {
    let seed = seed.map(|s| format!("seed = {s}\n")).unwrap_or_default();
    format!(
        "[pipeline]\nname = \"{name}\"\nout_dir = \"{out_dir}\"\n{seed}\n[sources]\n{sources}\n\n[[stage]]\nid = \"order\"\nkind = \"sequence\"\ninputs = {{ {inputs} }}\n"
    )
}

/// Sources and stage inputs of a pipeline over `task_costs.csv` and `constraints.csv`.
const TASK_COSTS_SOURCES: &str = r#"costs = { path = "task_costs.csv" }
cons = { path = "constraints.csv" }"#;
const TASK_COSTS_INPUTS: &str = r#"task_costs = "costs", constraints = "cons""#;

fn pipeline(dir: &Path) -> std::path::PathBuf {
    write_pipeline(
        dir,
        &sequence_toml("sequence-test", "out", Some(5), TASK_COSTS_SOURCES, TASK_COSTS_INPUTS),
    )
}

/// A tour row as read back.
#[derive(Debug, PartialEq)]
struct Row {
    position: i64,
    task: String,
    cluster: Option<String>,
    leg: f64,
    task_time: f64,
    cumulative: f64,
}

/// Column `name` of a batch as an array of type `A`.
fn column<A: Array + Clone + 'static>(b: &RecordBatch, name: &str) -> A {
    b.column_by_name(name)
        .unwrap_or_else(|| panic!("column {name}"))
        .as_any()
        .downcast_ref::<A>()
        .unwrap()
        .clone()
}

fn tours(out: &Path) -> BTreeMap<String, Vec<Row>> {
    tours_in(&out.join("tours.parquet"))
}

fn tours_in(file: &Path) -> BTreeMap<String, Vec<Row>> {
    let mut by_part: BTreeMap<String, Vec<Row>> = BTreeMap::new();
    for b in read_parquet(file).unwrap() {
        let s = |n: &str| column::<StringArray>(&b, n);
        let f = |n: &str| column::<Float64Array>(&b, n);
        let (part, task, cluster) = (s("part"), s("task"), s("cluster"));
        let position = column::<Int64Array>(&b, "position");
        let (leg, task_time, cumulative) = (f("leg_time_s"), f("task_time_s"), f("cumulative_time_s"));
        for i in 0..b.num_rows() {
            by_part.entry(part.value(i).to_string()).or_default().push(Row {
                position: position.value(i),
                task: task.value(i).to_string(),
                cluster: cluster.is_valid(i).then(|| cluster.value(i).to_string()),
                leg: leg.value(i),
                task_time: task_time.value(i),
                cumulative: cumulative.value(i),
            });
        }
    }
    by_part
}

/// part -> (cycle_time_s, lower_bound_s, optimal, n_tasks)
fn summaries(out: &Path) -> BTreeMap<String, (f64, f64, bool, i64)> {
    let mut m = BTreeMap::new();
    for b in read_parquet(&out.join("tour_summary.parquet")).unwrap() {
        let part = column::<StringArray>(&b, "part");
        let cycle = column::<Float64Array>(&b, "cycle_time_s");
        let bound = column::<Float64Array>(&b, "lower_bound_s");
        let optimal = column::<BooleanArray>(&b, "optimal");
        let n = column::<Int64Array>(&b, "n_tasks");
        for i in 0..b.num_rows() {
            m.insert(
                part.value(i).to_string(),
                (cycle.value(i), bound.value(i), optimal.value(i), n.value(i)),
            );
        }
    }
    m
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// Checks one part's tour: permutation, constraints, legs against the costs.
fn check_tour(p: &GenPart, rows: &[Row], cycle: f64) {
    let n = p.points.len();
    assert_eq!(rows.len(), n, "{}: one row per task", p.id);
    let order: Vec<&str> = rows.iter().map(|r| r.task.as_str()).collect();
    assert_eq!(
        rows.iter().map(|r| r.position).collect::<Vec<_>>(),
        (0..n as i64).collect::<Vec<_>>()
    );
    let tasks: BTreeSet<&str> = p.points.iter().map(|t| t.0.as_str()).collect();
    assert_eq!(
        order.iter().copied().collect::<BTreeSet<_>>(),
        tasks,
        "{}: a permutation of its tasks",
        p.id
    );
    let kinds = |k: &'static str| p.constraints.iter().filter(move |c| c.0 == k);
    let start = kinds("start").next().map(|c| c.1.as_str());
    let end = kinds("end").next().map(|c| c.1.as_str());
    let closed = start.is_none() || start == end;
    let legs: Vec<(&str, &str)> = if closed {
        (0..n).map(|k| (order[k], order[(k + 1) % n])).collect()
    } else {
        order.windows(2).map(|w| (w[0], w[1])).collect()
    };
    let has = |a: &str, b: &str| legs.iter().any(|&(x, y)| (x == a && y == b) || (x == b && y == a));
    if let Some(s) = start {
        assert_eq!(order[0], s, "{}: starts at {s}", p.id);
    }
    if let (Some(e), false) = (end, closed) {
        assert_eq!(order[n - 1], e, "{}: ends at {e}", p.id);
    }
    for (_, a, b) in kinds("forced") {
        assert!(has(a, b), "{}: forced {a}-{b} in {order:?}", p.id);
    }
    for (_, a, b) in kinds("forbidden") {
        assert!(!has(a, b), "{}: forbidden {a}-{b} not in {order:?}", p.id);
    }
    for (a, b) in &p.infeasible {
        assert!(!has(a, b), "{}: infeasible {a}-{b} not in {order:?}", p.id);
    }
    let mut clusters: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for (_, a, b) in kinds("cluster") {
        clusters.entry(b.as_str()).or_default().insert(a.as_str());
    }
    for (name, members) in &clusters {
        let crossings = legs
            .iter()
            .filter(|(a, b)| members.contains(a) != members.contains(b))
            .count();
        let allowed = if closed {
            2
        } else {
            2 - usize::from(members.contains(order[0])) - usize::from(members.contains(order[n - 1]))
        };
        assert!(crossings <= allowed, "{}: cluster {name} contiguous in {order:?}", p.id);
        for r in rows.iter().filter(|r| members.contains(r.task.as_str())) {
            let innermost = clusters
                .iter()
                .filter(|(_, m)| m.contains(r.task.as_str()))
                .min_by_key(|(_, m)| m.len())
                .unwrap()
                .0;
            assert_eq!(
                r.cluster.as_deref(),
                Some(*innermost),
                "{}: task {} reports its innermost cluster",
                p.id,
                r.task
            );
        }
    }
    let mut total = 0.0;
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.task_time, 0.0, "{}: generated tasks take no time of their own", p.id);
        let expected = match (k, closed) {
            (0, true) => p.time(order[n - 1], order[0]),
            (0, false) => 0.0,
            _ => p.time(order[k - 1], order[k]),
        };
        assert!(
            close(r.leg, expected),
            "{}: leg into {} is {} s, costs say {expected}",
            p.id,
            r.task,
            r.leg
        );
        let reached: f64 = (1..=k).map(|j| p.time(order[j - 1], order[j])).sum();
        assert!(
            close(r.cumulative, reached),
            "{}: {} reached at {} s, costs say {reached}",
            p.id,
            r.task,
            r.cumulative
        );
        total += expected;
    }
    assert!(
        close(total, cycle),
        "{}: cycle {cycle} s equals the recomputed {total}",
        p.id
    );
}

#[test]
fn tours_honour_constraints_and_costs_cache_and_isolate_failures() {
    let dir = tempfile::tempdir().unwrap();
    let parts = parts();
    std::fs::write(dir.path().join("task_costs.csv"), costs_csv(&parts)).unwrap();
    std::fs::write(dir.path().join("constraints.csv"), constraints_csv(&parts)).unwrap();
    let p = pipeline(dir.path());
    let out = dir.path().join("out");

    let first = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&first), 2, "one part fails: {}", stderr(&first));
    let m = manifest(&out);
    assert_eq!(count(&m, "order", "items"), 5);
    assert_eq!(count(&m, "order", "computed"), 5);
    assert_eq!(count(&m, "order", "failed"), 1);

    let errors = read_parquet(&out.join("errors.parquet")).unwrap();
    let rows: Vec<(String, String)> = errors
        .iter()
        .flat_map(|b| {
            let part = column::<StringArray>(b, "part");
            let msg = column::<StringArray>(b, "message");
            (0..b.num_rows())
                .map(move |i| (part.value(i).to_string(), msg.value(i).to_string()))
                .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(rows[0].0, "p_bad");
    assert!(
        rows[0].1.contains("both forced") && rows[0].1.contains("0 = b00"),
        "{}",
        rows[0].1
    );

    let first_tours = tours(&out);
    let sums = summaries(&out);
    assert!(
        !first_tours.contains_key("p_bad") && !sums.contains_key("p_bad"),
        "a failed part writes no rows"
    );
    for part in parts.iter().filter(|p| p.id != "p_bad") {
        let (cycle, bound, optimal, n) = sums[part.id];
        assert_eq!(n as usize, part.points.len());
        assert!(optimal, "{}: small parts are proven optimal", part.id);
        assert!(bound <= cycle + 1e-9, "{}: bound {bound} <= cycle {cycle}", part.id);
        check_tour(part, &first_tours[part.id], cycle);
    }
    assert!(
        sums["p22_table9"].0 >= sums["p22_plain"].0,
        "Table 10: clustered never cheaper than plain"
    );
    let independent = f64_by_part(&out.join("tour_summary.parquet"), "independent_choice_time_s");
    assert!(
        independent.values().all(Option::is_none),
        "configuration columns stay empty without configurations"
    );

    let tours_bytes = std::fs::read(out.join("tours.parquet")).unwrap();
    let second = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&second), 2);
    let m2 = manifest(&out);
    assert_eq!(count(&m2, "order", "cached"), 5, "second run all cached");
    assert_eq!(count(&m2, "order", "computed"), 0);
    assert_eq!(
        std::fs::read(out.join("tours.parquet")).unwrap(),
        tours_bytes,
        "byte-identical"
    );

    let fixed: Vec<GenPart> = parts
        .into_iter()
        .map(|mut p| {
            if p.id == "p_bad" {
                p.constraints.truncate(1);
            }
            p
        })
        .collect();
    std::fs::write(dir.path().join("constraints.csv"), constraints_csv(&fixed)).unwrap();
    let third = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&third), 0, "{}", stderr(&third));
    let m3 = manifest(&out);
    assert_eq!(
        count(&m3, "order", "computed"),
        1,
        "only the part whose constraints changed"
    );
    assert_eq!(count(&m3, "order", "cached"), 4);
    let bad = fixed.iter().find(|p| p.id == "p_bad").unwrap();
    check_tour(bad, &tours(&out)["p_bad"], summaries(&out)["p_bad"].0);
}

#[test]
fn bad_cost_rows_fail_their_part_with_the_row() {
    let dir = tempfile::tempdir().unwrap();
    let csv = "part,task_a,task_b,time_s,feasible\n\
               a,x,y,1.0,\na,x,z,2.0,\na,y,z,1.5,\n\
               b,x,y,1.0,\nb,x,z,-2.0,\nb,y,z,1.5,\n\
               c,x,y,1.0,\nc,y,z,1.5,\n\
               d,x,y,1.0,\nd,y,x,1.0,\n\
               f,x,y,1.0,\nf,x,z,2.0,\nf,y,z,1.5,\n\
               g,x,y,1.0,\ng,x,z,,false\ng,y,z,1.5,\ng,x,w,1,\ng,y,w,1,\ng,z,w,1,\n\
               h,x,y,,false\nh,x,z,,false\nh,y,z,1.0,\nh,y,w,1.0,\nh,z,w,1.0,\nh,x,w,,false\n\
               i,x,y,1,\ni,x,z,1,\ni,x,w,,false\ni,y,z,1,\ni,y,w,1,\ni,z,w,1,\n";
    std::fs::write(dir.path().join("task_costs.csv"), csv).unwrap();
    std::fs::write(
        dir.path().join("constraints.csv"),
        "part,kind,a,b\na,start,x,\ne,cluster,x,c1\nf,around,x,y\ng,forced,x,z\ni,cluster,y,c\ni,cluster,z,c\n",
    )
    .unwrap();
    let p = pipeline(dir.path());
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let out = dir.path().join("out");
    let mut messages = BTreeMap::new();
    for b in read_parquet(&out.join("errors.parquet")).unwrap() {
        let part = column::<StringArray>(&b, "part");
        let msg = column::<StringArray>(&b, "message");
        for i in 0..b.num_rows() {
            messages.insert(part.value(i).to_string(), msg.value(i).to_string());
        }
    }
    assert!(
        messages["b"].contains("data row 5") && messages["b"].contains("time_s"),
        "{}",
        messages["b"]
    );
    assert!(
        messages["c"].contains("no row for the task pair x-z"),
        "{}",
        messages["c"]
    );
    assert!(
        messages["d"].contains("data row 10") && messages["d"].contains("given twice"),
        "{}",
        messages["d"]
    );
    assert!(messages["e"].contains("no cost rows"), "{}", messages["e"]);
    assert!(
        messages["f"].contains("data row 3") && messages["f"].contains("'around'"),
        "{}",
        messages["f"]
    );
    assert!(
        messages["g"].contains("forced connection x-z has no feasible motion")
            && messages["g"].contains("data row 15: feasible = false"),
        "{}",
        messages["g"]
    );
    assert!(
        messages["h"].contains("task x dropped from the sequence: no feasible motion to any other task")
            && messages["h"].contains("data row 20: feasible = false"),
        "a task without one feasible pair is left out, the rest sequenced: {}",
        messages["h"]
    );
    assert_eq!(summaries(&out)["h"].3, 3, "part h: y, z, w");
    assert!(
        messages["i"].contains("cluster #0")
            && messages["i"].contains("feasible moves: w only to y, z; x only to y, z"),
        "the infeasible motions behind an infeasible tour are named: {}",
        messages["i"]
    );
    assert!(!messages.contains_key("a"), "part a is fine: {messages:?}");
    assert_eq!(summaries(&out)["a"].3, 3);
    let m = manifest(&out);
    assert_eq!(
        count(&m, "order", "failed"),
        8,
        "b to g and i fail, h completes with a row-level error, a is fine"
    );
    assert_eq!(tours(&out)["a"][0].task, "x", "part a starts at x");
}

/// The catalog file of a generated part: its clusters (flat), connections and homes.
fn catalog_toml(p: &GenPart, homes: &[&str]) -> String {
    let mut s = format!("id = \"{}\"\nrobot = \"viper_s650\"\n", p.id);
    let ends: BTreeSet<&str> = p
        .constraints
        .iter()
        .filter(|c| c.0 == "start" || c.0 == "end")
        .map(|c| c.1.as_str())
        .collect();
    for (task, pos) in p.points.iter().filter(|t| !ends.contains(t.0.as_str())) {
        s.push_str(&format!(
            "\n[[tasks]]\nid = \"{task}\"\nposition_mm = [{}, {}, {}]\nrpy_deg = [0, 180, 0]\n",
            pos[0], pos[1], pos[2]
        ));
        if let Some(c) = p.constraints.iter().find(|c| c.0 == "cluster" && &c.1 == task) {
            s.push_str(&format!("cluster = \"{}\"\n", c.2));
        }
    }
    for (kind, a, b) in p.constraints.iter().filter(|c| c.0 == "forced" || c.0 == "forbidden") {
        s.push_str(&format!(
            "\n[[connections]]\na = \"{a}\"\nb = \"{b}\"\nkind = \"{kind}\"\n"
        ));
    }
    for h in homes {
        s.push_str(&format!(
            "\n[[homes]]\nid = \"{h}\"\njoints_deg = [0, 0, 90, 0, 0, 0]\n"
        ));
    }
    s
}

/// A `costs` table (as `movement_costs` writes it) as CSV: the columns the
/// sequence stage reads from `rows` (part, task_a, task_b, time, reason; feasible
/// when timed), every other required column of the table's current schema
/// with a neutral value.
fn costs_table_csv(rows: &[(&str, &str, &str, Option<f64>, Option<String>)]) -> String {
    use spindle_schemas::ColType;
    let read = ["part", "task_a", "task_b", "time_s", "feasible", "reason"];
    let def = spindle_schemas::table("costs").unwrap();
    let cols: Vec<_> = def
        .columns
        .iter()
        .filter(|c| read.contains(&c.name) || !c.nullable)
        .collect();
    let mut s = cols.iter().map(|c| c.name).collect::<Vec<_>>().join(",") + "\n";
    for (part, a, b, time, reason) in rows {
        let cells: Vec<String> = cols
            .iter()
            .map(|c| match c.name {
                "part" => part.to_string(),
                "task_a" => a.to_string(),
                "task_b" => b.to_string(),
                "time_s" => time.map_or(String::new(), |t| t.to_string()),
                "feasible" => time.is_some().to_string(),
                "reason" => reason.clone().unwrap_or_default(),
                other => match c.ty {
                    ColType::Float64 | ColType::Int64 => "0".into(),
                    ColType::Utf8 => "none".into(),
                    ColType::Boolean => "true".into(),
                    ColType::ListFloat64 => panic!("required list column {other}: extend costs_table_csv"),
                },
            })
            .collect();
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s
}

/// The parts as a `costs` table, infeasible pairs for a collision.
fn movement_costs_csv(parts: &[GenPart]) -> String {
    let mut rows = Vec::new();
    for p in parts {
        for (i, a) in p.points.iter().enumerate() {
            for b in &p.points[i + 1..] {
                let time = (!p.is_infeasible(&a.0, &b.0)).then(|| p.time(&a.0, &b.0));
                rows.push((
                    p.id,
                    a.0.as_str(),
                    b.0.as_str(),
                    time,
                    time.is_none().then(|| "collision".to_string()),
                ));
            }
        }
    }
    costs_table_csv(&rows)
}

#[test]
fn catalog_constraints_over_the_movement_costs_table() {
    let dir = tempfile::tempdir().unwrap();
    let mut home_part = random_points("k", 7, 19);
    home_part.push(("safe".into(), [-100.0, -100.0, 300.0]));
    let parts = vec![
        GenPart {
            id: "c_clusters",
            points: random_points("c", 9, 23),
            infeasible: vec![pair("c01", "c04")],
            constraints: vec![
                ("cluster", "c00".into(), "left".into()),
                ("cluster", "c01".into(), "left".into()),
                ("cluster", "c02".into(), "left".into()),
                ("cluster", "c05".into(), "right".into()),
                ("cluster", "c06".into(), "right".into()),
                ("forced", "c03".into(), "c08".into()),
                ("forbidden", "c00".into(), "c02".into()),
            ],
        },
        GenPart {
            id: "c_home",
            points: home_part,
            infeasible: vec![],
            constraints: vec![
                ("start", "safe".into(), String::new()),
                ("end", "safe".into(), String::new()),
            ],
        },
        GenPart {
            id: "c_nohome",
            points: random_points("n", 6, 29),
            infeasible: vec![],
            constraints: vec![],
        },
    ];
    let catalog = dir.path().join("parts");
    std::fs::create_dir(&catalog).unwrap();
    for (p, homes) in parts.iter().zip([&[][..], &["safe"][..], &["nowhere"][..]]) {
        std::fs::write(catalog.join(format!("{}.toml", p.id)), catalog_toml(p, homes)).unwrap();
    }
    std::fs::write(dir.path().join("costs.csv"), movement_costs_csv(&parts)).unwrap();
    let p = write_pipeline(
        dir.path(),
        &sequence_toml(
            "sequence-catalog",
            "out",
            None,
            r#"costs = { path = "costs.csv" }
parts = { path = "parts", format = "toml" }"#,
            r#"costs = "costs", parts = "parts""#,
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(
        code(&run),
        2,
        "the home without costs is a row-level problem: {}",
        stderr(&run)
    );
    let out = dir.path().join("out");
    let m = manifest(&out);
    assert_eq!(count(&m, "order", "items"), 3);
    assert_eq!(count(&m, "order", "failed"), 1);
    let tours = tours(&out);
    let sums = summaries(&out);
    for part in &parts {
        check_tour(part, &tours[part.id], sums[part.id].0);
    }
    let errors = read_parquet(&out.join("errors.parquet")).unwrap();
    let msg = column::<StringArray>(&errors[0], "message").value(0).to_string();
    assert!(
        msg.contains("c_nohome.toml") && msg.contains("homes nowhere have no cost rows"),
        "{msg}"
    );

    // The same catalog as Parquet tables gives the same tours.
    let convert = write_pipeline(
        dir.path(),
        r#"[pipeline]
name = "catalog-to-tables"
out_dir = "tables"

[sources]
parts = { path = "parts", format = "toml" }

[[stage]]
id = "tables"
kind = "catalog_tables"
inputs = { parts = "parts" }
"#,
    );
    let run = spindle(&["run", convert.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 0, "{}", stderr(&run));
    let from_tables = write_pipeline(
        dir.path(),
        &sequence_toml(
            "sequence-catalog-tables",
            "out3",
            None,
            r#"costs = { path = "costs.csv" }
parts = { path = "tables", format = "parquet" }"#,
            r#"costs = "costs", parts = "parts""#,
        ),
    );
    let run = spindle(&["run", from_tables.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    assert_eq!(
        tours_in(&dir.path().join("out3/tours.parquet")),
        tours_in(&out.join("tours.parquet")),
        "Parquet catalog tours equal the TOML ones"
    );

    let both = write_pipeline(
        dir.path(),
        &sequence_toml(
            "sequence-neither",
            "out2",
            None,
            r#"parts = { path = "parts", format = "toml" }"#,
            r#"parts = "parts""#,
        ),
    );
    let run = spindle(&["run", both.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2);
    let errors = read_parquet(&dir.path().join("out2/errors.parquet")).unwrap();
    let msg = column::<StringArray>(&errors[0], "message").value(0).to_string();
    assert!(msg.contains("wire exactly one of the inputs 'costs'"), "{msg}");
}

/// Leg time between (task t, configuration a) and (task u, configuration b) of a GTSP part.
fn config_time(pts: &[(String, [f64; 3])], t: usize, a: i64, u: usize, b: i64) -> f64 {
    let (p, q) = (pts[t].1, pts[u].1);
    let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt() / SPEED_MM_S;
    let turn = (a - b).abs() as f64 * 0.4;
    ((d.max(turn) + 0.05 * (a + b) as f64) * 1000.0).round() / 1000.0
}

/// Configurations per task of the generated GTSP parts.
const CONFIGS: i64 = 3;

/// Whether the leg between (task t, configuration a) and (task u, configuration b) of
/// GTSP part `part` collides.
fn config_collides(part: &str, t: usize, a: i64, u: usize, b: i64) -> bool {
    match part {
        "g_collide" => (t + u) as i64 % 3 == (a + b) % 3,
        "g_walled" => t == 4 || u == 4,
        _ => false,
    }
}

/// Penalty of configuration `a` of GTSP part `part` [s].
fn config_penalty(part: &str, a: i64) -> f64 {
    if part == "g_pen" {
        0.3 * a as f64
    } else {
        0.0
    }
}

/// The configuration-level cost rows of the GTSP parts; with `penalty` in the
/// config_costs layout (penalty_s column).
fn config_costs_csv(pts: &[(String, [f64; 3])], parts: &[&str], penalty: bool) -> String {
    let mut csv = String::from(if penalty {
        "part,task_a,task_b,config_a,config_b,time_s,penalty_s,feasible\n"
    } else {
        "part,task_a,task_b,time_s,config_a,config_b,feasible\n"
    });
    for part in parts {
        for t in 0..pts.len() {
            for u in (t + 1)..pts.len() {
                for a in 0..CONFIGS {
                    for b in 0..CONFIGS {
                        let time = config_time(pts, t, a, u, b);
                        let free = !config_collides(part, t, a, u, b);
                        let (x, y) = (&pts[t].0, &pts[u].0);
                        csv.push_str(&if penalty {
                            let p = 0.5 * (config_penalty(part, a) + config_penalty(part, b));
                            format!("{part},{x},{y},{a},{b},{time},{p},{free}\n")
                        } else {
                            format!("{part},{x},{y},{time},{a},{b},{free}\n")
                        });
                    }
                }
            }
        }
    }
    csv
}

/// A part's configuration tour as read back: (task index, configuration, leg_time_s).
fn gtsp_tour(out: &Path, part: &str, pts: &[(String, [f64; 3])]) -> Vec<(usize, i64, f64)> {
    let mut rows = Vec::new();
    for b in read_parquet(&out.join("tours.parquet")).unwrap() {
        let p = column::<StringArray>(&b, "part");
        let task = column::<StringArray>(&b, "task");
        let config = column::<Int64Array>(&b, "configuration");
        let leg = column::<Float64Array>(&b, "leg_time_s");
        for i in (0..b.num_rows()).filter(|&i| p.value(i) == part) {
            let t = pts.iter().position(|x| x.0 == task.value(i)).unwrap();
            rows.push((t, config.value(i), leg.value(i)));
        }
    }
    rows
}

/// Exhaustive optima of a GTSP part over `tasks` (closed tours from tasks[0]):
/// the least (time + penalty) over collision-free consistent tours with the
/// time of one such tour, and the thesis-style least time over each task
/// pair's cheapest collision-free configuration pair.
fn exhaustive(pts: &[(String, [f64; 3])], part: &str, tasks: &[usize]) -> (f64, f64, f64) {
    let leg = |t: usize, a: i64, u: usize, b: i64| {
        (!config_collides(part, t, a, u, b)).then(|| {
            let time = config_time(pts, t, a, u, b);
            (time, time + 0.5 * (config_penalty(part, a) + config_penalty(part, b)))
        })
    };
    let cheapest = |t: usize, u: usize| {
        (0..CONFIGS)
            .flat_map(|a| (0..CONFIGS).filter_map(move |b| leg(t, a, u, b)))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .map_or(f64::INFINITY, |l| l.0)
    };
    let m = tasks.len();
    let mut rest: Vec<usize> = tasks[1..].to_vec();
    let mut orders = Vec::new();
    permutations(&mut rest, 0, &mut orders);
    let (mut best, mut best_time, mut thesis) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for rest in orders {
        let ord: Vec<usize> = std::iter::once(tasks[0]).chain(rest).collect();
        thesis = thesis.min((0..m).map(|i| cheapest(ord[i], ord[(i + 1) % m])).sum());
        for code in 0..CONFIGS.pow(m as u32) {
            let cfg: Vec<i64> = (0..m).map(|k| (code / CONFIGS.pow(k as u32)) % CONFIGS).collect();
            let legs: Option<Vec<(f64, f64)>> = (0..m)
                .map(|i| leg(ord[i], cfg[i], ord[(i + 1) % m], cfg[(i + 1) % m]))
                .collect();
            if let Some(legs) = legs {
                let objective: f64 = legs.iter().map(|l| l.1).sum();
                if objective < best - 1e-12 {
                    best = objective;
                    best_time = legs.iter().map(|l| l.0).sum();
                }
            }
        }
    }
    (best, best_time, thesis)
}

/// Checks a GTSP part's tour: each of `tasks` once in one configuration, every leg
/// collision-free and as the costs give it; returns (motion time, objective).
fn check_gtsp_tour(pts: &[(String, [f64; 3])], part: &str, tour: &[(usize, i64, f64)], tasks: &[usize]) -> (f64, f64) {
    let mut visited: Vec<usize> = tour.iter().map(|r| r.0).collect();
    visited.sort_unstable();
    assert_eq!(visited, tasks, "{part}: every task once");
    let (mut time, mut objective) = (0.0, 0.0);
    let n = tour.len();
    for i in 0..n {
        let ((t, a, _), (u, b, arriving)) = (tour[(i + n - 1) % n], tour[i]);
        assert!((0..CONFIGS).contains(&b), "{part}: configuration {b}");
        assert!(
            !config_collides(part, t, a, u, b),
            "{part}: leg {t}/{a} -> {u}/{b} collides"
        );
        let expected = config_time(pts, t, a, u, b);
        assert!(
            close(arriving, expected),
            "{part}: leg into {u} is {arriving}, costs say {expected}"
        );
        time += expected;
        objective += expected + config_penalty(part, b);
    }
    (time, objective)
}

#[test]
fn configurations_give_a_configuration_consistent_tour() {
    let dir = tempfile::tempdir().unwrap();
    let pts = random_points("g", 5, 31);
    let parts = ["g_ok", "g_constrained", "g_collide", "g_walled"];
    std::fs::write(dir.path().join("task_costs.csv"), config_costs_csv(&pts, &parts, false)).unwrap();
    std::fs::write(
        dir.path().join("constraints.csv"),
        "part,kind,a,b\ng_constrained,forced,g00,g01\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("reference.csv"),
        "part,position,task\ng_ok,0,g00\ng_ok,1,g01\ng_ok,2,g02\ng_ok,3,g03\ng_ok,4,g04\n",
    )
    .unwrap();
    let body = std::fs::read_to_string(pipeline(dir.path())).unwrap();
    let body = body
        .replace(
            "cons = { path = \"constraints.csv\" }",
            "cons = { path = \"constraints.csv\" }\nreference = { path = \"reference.csv\" }",
        )
        .replace(
            "constraints = \"cons\" }",
            "constraints = \"cons\", reference = \"reference\" }",
        );
    let p = write_pipeline(dir.path(), &body);
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let out = dir.path().join("out");
    let summary = out.join("tour_summary.parquet");
    let estimates = f64_by_part(&summary, "independent_choice_time_s");
    let executed = f64_by_part(&summary, "independent_order_time_s");
    let all: Vec<usize> = (0..5).collect();
    for (part, tasks) in [("g_ok", &all[..]), ("g_collide", &all[..]), ("g_walled", &all[..4])] {
        let tour = gtsp_tour(&out, part, &pts);
        let (time, _) = check_gtsp_tour(&pts, part, &tour, tasks);
        let (cycle, bound, _, n) = summaries(&out)[part];
        assert_eq!(n, tasks.len() as i64, "{part}");
        assert!(close(time, cycle), "{part}: cycle {cycle} equals the recomputed {time}");
        assert!(bound <= cycle + 1e-9, "{part}");
        // Exhaustive optimum (every order from the first task, every configuration
        // choice, colliding legs never taken) and the thesis-style optimum.
        let (best, _, thesis) = exhaustive(&pts, part, tasks);
        assert!(
            close(cycle, best),
            "{part}: the tour {cycle} is the exhaustive optimum {best}"
        );
        let estimate = estimates[part].unwrap();
        assert!(
            close(estimate, thesis),
            "{part}: thesis-style {estimate} s = exhaustive {thesis} s"
        );
        assert!(
            estimate <= cycle + 1e-9,
            "{part}: thesis-style {estimate} <= consistent {cycle}"
        );
        if let Some(e) = executed[part] {
            assert!(
                cycle <= e + 1e-9,
                "{part}: consistent {cycle} <= its order executed {e}"
            );
        }
    }
    assert!(executed["g_ok"].is_some(), "without collisions every order executes");
    let listed = {
        let mut best = f64::INFINITY;
        for code in 0..CONFIGS.pow(5) {
            let cfg: Vec<i64> = (0..5).map(|k| (code / CONFIGS.pow(k as u32)) % CONFIGS).collect();
            best = best.min(
                (0..5)
                    .map(|i| config_time(&pts, i, cfg[i], (i + 1) % 5, cfg[(i + 1) % 5]))
                    .sum(),
            );
        }
        best
    };
    let reference = f64_by_part(&summary, "reference_cycle_time_s")["g_ok"].unwrap();
    assert!(
        close(reference, listed),
        "the order g00..g04 at its best configurations: {reference} s = {listed} s"
    );

    let messages = errors_by_part(&out);
    assert_eq!(messages.len(), 2, "{messages:?}");
    assert!(
        messages["g_constrained"][0].contains("takes no clusters, connections or ends"),
        "{messages:?}"
    );
    assert_eq!(
        messages["g_walled"],
        ["task g04 dropped from the sequence: none of its 3 configurations has a collision-free leg to any other task"]
    );
    let dropped = dropped_by_part(&summary);
    assert_eq!((dropped["g_walled"], dropped["g_collide"]), (1, 0));
}

#[test]
fn config_costs_input_weighs_penalties_and_reports_movement_time() {
    let dir = tempfile::tempdir().unwrap();
    let pts = random_points("g", 5, 31);
    std::fs::write(
        dir.path().join("config_costs.csv"),
        config_costs_csv(&pts, &["g_pen", "g_ok"], true),
    )
    .unwrap();
    let p = write_pipeline(
        dir.path(),
        &sequence_toml(
            "gtsp",
            "out",
            Some(5),
            r#"legs = { path = "config_costs.csv" }"#,
            r#"config_costs = "legs""#,
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 0, "{}", stderr(&run));
    let out = dir.path().join("out");
    let all: Vec<usize> = (0..5).collect();
    let summary = out.join("tour_summary.parquet");
    let estimates = f64_by_part(&summary, "independent_choice_time_s");
    let mut cycles = BTreeMap::new();
    for part in ["g_pen", "g_ok"] {
        let tour = gtsp_tour(&out, part, &pts);
        let (time, objective) = check_gtsp_tour(&pts, part, &tour, &all);
        let (cycle, bound, _, _) = summaries(&out)[part];
        // The tour minimises time + penalty, and reports the time the robot moves.
        let (best, best_time, _) = exhaustive(&pts, part, &all);
        assert!(
            close(objective, best),
            "{part}: objective {objective} = exhaustive {best}"
        );
        assert!(
            close(cycle, time) && close(cycle, best_time),
            "{part}: cycle {cycle}, legs {time}"
        );
        assert!(bound <= cycle + 1e-9);
        assert!(estimates[part].unwrap() <= cycle + 1e-9);
        cycles.insert(part, cycle);
    }
    // The penalty buys lower-penalty configurations with movement time.
    assert!(cycles["g_pen"] >= cycles["g_ok"] - 1e-9, "{cycles:?}");

    // Bad rows fail their part with the file and row.
    let mut csv = config_costs_csv(&pts, &["g_ok"], true);
    csv = csv.replacen(",0,true\n", ",-1,true\n", 1);
    std::fs::write(dir.path().join("config_costs.csv"), csv).unwrap();
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let messages = errors_by_part(&out);
    assert!(
        messages["g_ok"][0]
            .ends_with("config_costs.csv: data row 1: column 'penalty_s' is -1, expected a finite non-negative time"),
        "{messages:?}"
    );
}

fn permutations(v: &mut Vec<usize>, k: usize, out: &mut Vec<Vec<usize>>) {
    if k == v.len() {
        out.push(v.clone());
        return;
    }
    for i in k..v.len() {
        v.swap(k, i);
        permutations(v, k + 1, out);
        v.swap(k, i);
    }
}

#[test]
fn out_of_range_parameters_are_rejected_before_running() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("task_costs.csv"),
        "part,task_a,task_b,time_s\na,x,y,1\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("constraints.csv"), "part,kind,a,b\n").unwrap();
    let body = std::fs::read_to_string(pipeline(dir.path())).unwrap();
    for (param, needle) in [
        ("dp_max_nodes = 20", "dp_max_nodes"),
        ("time_limit_s = -1.0", "time_limit_s"),
        ("exact = \"sometimes\"", "sometimes"),
    ] {
        let p = write_pipeline(dir.path(), &format!("{body}{param}\n"));
        let out = spindle(&["validate", p.to_str().unwrap()]);
        assert_eq!(code(&out), 1, "{param}");
        assert!(
            stderr(&out).contains(needle) && stderr(&out).contains("stage 'order'"),
            "{param}: {}",
            stderr(&out)
        );
    }
}

/// A float column of a table by part (first row of each part); `None` where empty.
fn f64_by_part(file: &Path, name: &str) -> BTreeMap<String, Option<f64>> {
    let mut m = BTreeMap::new();
    for b in read_parquet(file).unwrap() {
        let part = column::<StringArray>(&b, "part");
        let c = column::<Float64Array>(&b, name);
        for i in 0..b.num_rows() {
            m.entry(part.value(i).to_string())
                .or_insert_with(|| c.is_valid(i).then(|| c.value(i)));
        }
    }
    m
}

/// The summary's `dropped_tasks` by part.
fn dropped_by_part(summary: &Path) -> BTreeMap<String, i64> {
    let mut m = BTreeMap::new();
    for b in read_parquet(summary).unwrap() {
        let part = column::<StringArray>(&b, "part");
        let n = column::<Int64Array>(&b, "dropped_tasks");
        for i in 0..b.num_rows() {
            m.insert(part.value(i).to_string(), n.value(i));
        }
    }
    m
}

/// Every row-level error, by part.
fn errors_by_part(out: &Path) -> BTreeMap<String, Vec<String>> {
    let mut m: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for b in read_parquet(&out.join("errors.parquet")).unwrap() {
        let col = |n: &str| column::<StringArray>(&b, n);
        let (part, msg) = (col("part"), col("message"));
        for i in 0..b.num_rows() {
            m.entry(part.value(i).to_string())
                .or_default()
                .push(msg.value(i).to_string());
        }
    }
    m
}

/// Why a pair of an unreachable task is infeasible, as `movement_costs` says it.
fn unreachable_reason(task: &str) -> String {
    format!("task {task} unreachable: all 12 IK solutions over theta collide")
}

/// The parts as a `costs` table with the planner's reasons: every pair of an
/// `unreachable` task is infeasible for that task's reason.
fn reasoned_costs_csv(parts: &[GenPart], unreachable: &[&str]) -> String {
    let mut rows = Vec::new();
    for p in parts {
        for (i, a) in p.points.iter().enumerate() {
            for b in &p.points[i + 1..] {
                let stuck: Vec<String> = [&a.0, &b.0]
                    .into_iter()
                    .filter(|t| unreachable.contains(&t.as_str()))
                    .map(|t| unreachable_reason(t))
                    .collect();
                let reason = if !stuck.is_empty() {
                    Some(stuck.join("; "))
                } else if p.is_infeasible(&a.0, &b.0) {
                    Some("no collision-free path over the roadmap".to_string())
                } else {
                    None
                };
                let time = reason.is_none().then(|| p.time(&a.0, &b.0));
                rows.push((p.id, a.0.as_str(), b.0.as_str(), time, reason));
            }
        }
    }
    costs_table_csv(&rows)
}

/// `part` without task `gone` and the constraints that name it: what is left to sequence.
fn without(part: &GenPart, gone: &str) -> GenPart {
    GenPart {
        id: part.id,
        points: part.points.iter().filter(|p| p.0 != gone).cloned().collect(),
        infeasible: part.infeasible.clone(),
        constraints: part
            .constraints
            .iter()
            .filter(|c| c.1 != gone && c.2 != gone)
            .cloned()
            .collect(),
    }
}

#[test]
fn unreachable_tasks_are_dropped_with_their_constraints_and_reference_orders_evaluated() {
    let dir = tempfile::tempdir().unwrap();
    let mut homed = random_points("h", 6, 43);
    homed.push(("home".into(), [-100.0, -100.0, 300.0]));
    let stuck = random_points("s", 7, 47);
    let parts = vec![
        GenPart {
            id: "d_cluster",
            points: random_points("d", 8, 41),
            infeasible: vec![],
            constraints: vec![
                ("cluster", "d00".into(), "c".into()),
                ("cluster", "d01".into(), "c".into()),
                ("cluster", "d07".into(), "c".into()),
                ("forced", "d07".into(), "d02".into()),
                ("forbidden", "d07".into(), "d03".into()),
                ("forced", "d04".into(), "d05".into()),
            ],
        },
        GenPart {
            id: "d_home",
            points: homed,
            infeasible: vec![pair("h01", "h02")],
            constraints: vec![
                ("start", "home".into(), String::new()),
                ("end", "home".into(), String::new()),
            ],
        },
        GenPart {
            id: "d_stuck",
            points: stuck,
            infeasible: (2..6).map(|k| pair("s00", &format!("s{k:02}"))).collect(),
            constraints: vec![],
        },
        GenPart {
            id: "d_none",
            points: random_points("n", 2, 53),
            infeasible: vec![pair("n00", "n01")],
            constraints: vec![],
        },
        GenPart {
            id: "d_badref",
            points: random_points("b", 5, 59),
            infeasible: vec![],
            constraints: vec![],
        },
    ];
    let unreachable = ["d07", "home", "s06"];
    std::fs::write(dir.path().join("costs.csv"), reasoned_costs_csv(&parts, &unreachable)).unwrap();
    std::fs::write(dir.path().join("constraints.csv"), constraints_csv(&parts)).unwrap();
    let mut reference = String::from("part,position,task\n");
    for (part, tasks) in [
        ("d_cluster", (0..8).map(|k| format!("d{k:02}")).collect::<Vec<_>>()),
        ("d_home", (0..6).map(|k| format!("h{k:02}")).collect()),
        ("d_badref", (0..4).map(|k| format!("b{k:02}")).collect()),
    ] {
        for (k, t) in tasks.iter().enumerate() {
            reference.push_str(&format!("{part},{},{t}\n", 10 * (k + 1)));
        }
    }
    std::fs::write(dir.path().join("reference_orders.csv"), reference).unwrap();
    let p = write_pipeline(
        dir.path(),
        &sequence_toml(
            "sequence-dropped",
            "out",
            Some(3),
            r#"costs = { path = "costs.csv" }
cons = { path = "constraints.csv" }
reference = { path = "reference_orders.csv" }"#,
            r#"costs = "costs", constraints = "cons", reference = "reference""#,
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let out = dir.path().join("out");
    let m = manifest(&out);
    assert_eq!(count(&m, "order", "items"), 5);
    assert_eq!(
        count(&m, "order", "failed"),
        5,
        "d_none and d_badref fail, the other three complete with row-level errors"
    );
    let errors = errors_by_part(&out);
    let has = |part: &str, needle: &str| errors[part].iter().any(|e| e.contains(needle));

    let tours = tours(&out);
    let sums = summaries(&out);
    let summary = out.join("tour_summary.parquet");
    let dropped = dropped_by_part(&summary);
    let reference_s = f64_by_part(&summary, "reference_cycle_time_s");

    let cluster = without(&parts[0], "d07");
    check_tour(&cluster, &tours["d_cluster"], sums["d_cluster"].0);
    assert_eq!((sums["d_cluster"].3, dropped["d_cluster"]), (7, 1));
    assert!(
        has("d_cluster", "task d07 dropped from the sequence (it leaves cluster c)")
            && has("d_cluster", &unreachable_reason("d07")),
        "{:?}",
        errors["d_cluster"]
    );
    assert!(
        has("d_cluster", "forced connection d07-d02 removed: task d07 is dropped"),
        "{:?}",
        errors["d_cluster"]
    );
    assert!(!has("d_cluster", "d07-d03"), "a forbidden connection goes silently");
    assert!(
        has(
            "d_cluster",
            "reference_orders.csv: the reference order is evaluated without the dropped task d07"
        ),
        "{:?}",
        errors["d_cluster"]
    );
    let listed: Vec<String> = (0..7).map(|k| format!("d{k:02}")).collect();
    let by_hand: f64 = (0..7).map(|k| cluster.time(&listed[k], &listed[(k + 1) % 7])).sum();
    let got = reference_s["d_cluster"].expect("the reference order has a time");
    assert!(close(got, by_hand), "reference {got} s = {by_hand} s from the costs");
    assert!(
        got >= sums["d_cluster"].0 - 1e-9,
        "the optimum is never slower than the reference"
    );

    let home = without(&parts[1], "home");
    check_tour(&home, &tours["d_home"], sums["d_home"].0);
    assert_eq!((sums["d_home"].3, dropped["d_home"]), (6, 1));
    for needle in [
        "start task home is dropped; the part is sequenced without a fixed start",
        "end task home is dropped; the part is sequenced without a fixed end",
        "task home dropped from the sequence: no feasible motion to any other task: task home unreachable",
        "the reference order has no time: it moves h01 -> h02, which has no feasible motion: no collision-free path over the roadmap",
    ] {
        assert!(has("d_home", needle), "{needle}: {:?}", errors["d_home"]);
    }
    assert_eq!(reference_s["d_home"], None, "an infeasible reference has no time");

    // s00 keeps one feasible move once s06 is gone: no closed tour passes it.
    let stuck = without(&without(&parts[2], "s06"), "s00");
    check_tour(&stuck, &tours["d_stuck"], sums["d_stuck"].0);
    assert_eq!((sums["d_stuck"].3, dropped["d_stuck"]), (5, 2));
    for needle in [
        "task s06 dropped from the sequence: no feasible motion to any other task: task s06 unreachable",
        "task s00 dropped from the sequence: a closed tour needs two feasible moves at every task, and it has one left (to s01)",
    ] {
        assert!(has("d_stuck", needle), "{needle}: {:?}", errors["d_stuck"]);
    }
    assert!(
        errors["d_none"][0].contains("no two tasks of the part have a feasible motion between them"),
        "{:?}",
        errors["d_none"]
    );
    assert!(
        errors["d_badref"][0].contains("reference_orders.csv: the part's reference order misses task b04"),
        "{:?}",
        errors["d_badref"]
    );
    for part in ["d_none", "d_badref"] {
        assert!(
            !tours.contains_key(part) && !sums.contains_key(part),
            "{part} writes no rows"
        );
    }
}

/// Tasks 12-19 (the top) of the thesis 4.3 part, with its boxes and
/// 45-degree tool head; tasks 13 and 19 grind paths of their own.
const TOP_OF_43: &str = r#"id = "top43"
robot = "viper_s650"
tool = { xyz_mm = [0, 0, 100], rpy_deg = [0, 45, 0] }

[[obstacles]]
id = "bottom"
shape = { kind = "box", center_mm = [450, 0, 39.2], half_extents_mm = [70, 80, 40.8] }

[[obstacles]]
id = "middle"
shape = { kind = "box", center_mm = [450, 0, 95], half_extents_mm = [40, 50, 15] }

[[obstacles]]
id = "pyramid"
shape = { kind = "box", center_mm = [450, 0, 120], half_extents_mm = [15, 15, 10] }

[[obstacles]]
id = "table"
role = "fixture"
shape = { kind = "half_space", plane = [0, 0, -1, 1.6] }
"#;

/// id, position (mm) and time in the task (s) of the tasks of [`TOP_OF_43`]; all point down (rpy 180, 0, 0).
const TOP_TASKS: [(&str, [f64; 3], f64); 8] = [
    ("12", [417.0, -40.0, 110.5], 0.0),
    ("13", [417.0, 40.0, 110.5], 0.25),
    ("14", [483.0, -40.0, 110.5], 0.0),
    ("15", [483.0, 40.0, 110.5], 0.0),
    ("16", [442.0, -7.0, 130.5], 0.0),
    ("17", [442.0, 7.0, 130.5], 0.0),
    ("18", [458.0, -7.0, 130.5], 0.0),
    ("19", [458.0, 7.0, 130.5], 0.4),
];

fn top_of_43_toml() -> String {
    let mut s = TOP_OF_43.to_string();
    for (id, p, d) in TOP_TASKS {
        s.push_str(&format!(
            "\n[[tasks]]\nid = \"{id}\"\nposition_mm = [{}, {}, {}]\nrpy_deg = [180, 0, 0]\n",
            p[0], p[1], p[2]
        ));
        if d > 0.0 {
            s.push_str(&format!("path = {{ duration_s = {d} }}\n"));
        }
    }
    s
}

/// Checks one assembled cycle: task times in the tour, summary and cycle
/// tables, and the MCAP's joint states and tool poses (forward kinematics of
/// the part's tool, held still during task time).
fn check_cycle(out: &Path, tours_file: &str, summary_file: &str, cycles_file: &str, mcap: &str) {
    use spindle_pipeline::mcapio::{read_messages, JointState, PoseStamped};
    let rows = tours_in(&out.join(tours_file)).remove("top43").unwrap();
    let time_of = |task: &str| TOP_TASKS.iter().find(|t| t.0 == task).unwrap().2;
    let in_tasks: f64 = TOP_TASKS.iter().map(|t| t.2).sum();
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.task_time, time_of(&r.task), "{tours_file}: time in task {}", r.task);
        if k > 0 {
            let expected = rows[k - 1].cumulative + rows[k - 1].task_time + r.leg;
            assert!(
                close(r.cumulative, expected),
                "{tours_file}: {} reached at {}, not {expected}",
                r.task,
                r.cumulative
            );
        }
    }
    let summary = out.join(summary_file);
    let col = |c: &str| f64_by_part(&summary, c)["top43"].unwrap();
    let (cycle, motion, task) = (col("cycle_time_s"), col("motion_time_s"), col("task_time_s"));
    assert!(
        close(task, in_tasks) && close(cycle, motion + in_tasks),
        "{summary_file}: {cycle} = {motion} + {task}"
    );
    let legs: f64 = rows.iter().map(|r| r.leg).sum();
    assert!(close(motion, legs), "{summary_file}: motion {motion} = the legs {legs}");
    assert!(col("lower_bound_s") <= cycle + 1e-9);

    let cycles = out.join(cycles_file);
    let ccol = |c: &str| f64_by_part(&cycles, c)["top43"].unwrap();
    assert!(
        close(ccol("cycle_time_s"), cycle),
        "{cycles_file}: the cycle of the tour"
    );
    assert!(close(ccol("task_time_s"), in_tasks), "{cycles_file}: time in tasks");
    assert!(
        (ccol("motion_time_s") - motion).abs() < 1e-6,
        "{cycles_file}: motion {} = {motion}",
        ccol("motion_time_s")
    );

    let bytes = std::fs::read(out.join(mcap)).unwrap();
    let msgs = read_messages(mcap, &bytes).unwrap();
    let joints: Vec<_> = msgs.iter().filter(|m| m.topic == "/joint_states").collect();
    let poses: Vec<_> = msgs.iter().filter(|m| m.topic == "/tool_pose").collect();
    // The rest is the Foxglove scene (trajectories' `scene`, on by default): /tf and /scene/*.
    assert!(
        msgs.iter()
            .all(|m| matches!(m.topic.as_str(), "/joint_states" | "/tool_pose" | "/tf")
                || m.topic.starts_with("/scene/")),
        "joint states, tool poses and the scene"
    );
    assert!(poses.iter().all(|m| m.schema == "geometry_msgs/msg/PoseStamped"));
    assert!(joints.iter().all(|m| m.schema == "sensor_msgs/msg/JointState"));
    let closed = rows[0].leg > 0.0;
    let n = rows.len();
    let samples = read_parquet(&out.join("motion_samples.parquet")).unwrap();
    let mut per_pair: BTreeMap<(String, String), usize> = BTreeMap::new();
    for b in &samples {
        let col = |c: &str| column::<StringArray>(&b, c);
        let (a, z) = (col("task_a"), col("task_b"));
        for i in 0..b.num_rows() {
            *per_pair
                .entry((a.value(i).to_string(), z.value(i).to_string()))
                .or_default() += 1;
        }
    }
    let legs_n = if closed { n } else { n - 1 };
    let sampled: usize = (0..legs_n)
        .map(|k| {
            let (a, z) = (rows[k].task.clone(), rows[(k + 1) % n].task.clone());
            per_pair
                .get(&(a.clone(), z.clone()))
                .or(per_pair.get(&(z, a)))
                .copied()
                .unwrap()
        })
        .sum();
    let holds = TOP_TASKS.iter().filter(|t| t.2 > 0.0).count();
    assert_eq!(
        joints.len(),
        sampled + holds,
        "{mcap}: every sample, plus one message ending each task's hold"
    );
    assert_eq!(poses.len(), joints.len(), "{mcap}: a tool pose per joint state");

    let robot = spindle_pipeline::robots::load_model("viper_s650").unwrap().model;
    let tool = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(0.0, 0.0, 0.1),
        nalgebra::UnitQuaternion::from_euler_angles(0.0, 45f64.to_radians(), 0.0),
    );
    let robot = robot.with_tool(tool, robot.r_tool_m()).unwrap();
    let states: Vec<JointState> = joints.iter().map(|m| JointState::from_cdr(&m.data).unwrap()).collect();
    for (k, (j, p)) in joints.iter().zip(&poses).enumerate() {
        let pose = PoseStamped::from_cdr(&p.data).unwrap();
        assert_eq!((pose.stamp_ns(), p.log_time_ns), (states[k].stamp_ns(), j.log_time_ns));
        assert_eq!(pose.frame_id(), "world");
        let fk = spindle_geometry::fk::fk_tool(&robot, &states[k].position).unwrap();
        let [x, y, z] = pose.position_m();
        let [qx, qy, qz, qw] = pose.orientation_xyzw();
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qw, qx, qy, qz));
        assert!(
            (fk.translation.vector - nalgebra::Vector3::new(x, y, z)).norm() < 1e-12 && q.angle_to(&fk.rotation) < 1e-9,
            "{mcap}: pose {k} is the forward kinematics of its joint state"
        );
    }
    // The cycle starts at the first task: the tool tip on its contact point, spindle axis pointing down.
    let first = TOP_TASKS.iter().find(|t| t.0 == rows[0].task).unwrap().1;
    let start = PoseStamped::from_cdr(&poses[0].data).unwrap();
    let at = nalgebra::Vector3::from(start.position_m()) - nalgebra::Vector3::from(first) * 1e-3;
    assert!(
        at.norm() < 1e-6,
        "{mcap}: the tool tip starts {} m off task {}",
        at.norm(),
        rows[0].task
    );
    let [qx, qy, qz, qw] = start.orientation_xyzw();
    let axis =
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qw, qx, qy, qz)) * nalgebra::Vector3::z();
    assert!(
        (axis + nalgebra::Vector3::z()).norm() < 1e-6,
        "{mcap}: spindle axis {axis:?}"
    );
    // During a task's time the robot holds still: two states with the same joints that far apart.
    for (id, _, d) in TOP_TASKS.iter().filter(|t| t.2 > 0.0) {
        let held = states.windows(2).any(|w| {
            w[0].position == w[1].position && (w[1].stamp_ns() as f64 - w[0].stamp_ns() as f64 - d * 1e9).abs() <= 2.0
        });
        assert!(held, "{mcap}: the robot holds still for task {id}'s {d} s");
    }
    let end_s = states.last().unwrap().stamp_ns() as f64 * 1e-9;
    assert!(
        (end_s - cycle).abs() < 1e-6,
        "{mcap}: the last state at {end_s} s ends the {cycle} s cycle"
    );
}

#[test]
fn task_time_from_task_reach_in_tours_cycles_and_a_held_still_mcap_with_tool_poses() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("parts")).unwrap();
    std::fs::write(dir.path().join("parts/top43.toml"), top_of_43_toml()).unwrap();
    std::fs::write(
        dir.path().join("ends.csv"),
        "part,kind,a,b\ntop43,start,12,\ntop43,end,19,\n",
    )
    .unwrap();
    let p = write_pipeline(
        dir.path(),
        r#"[pipeline]
name = "cycle"
out_dir = "out"
seed = 9

[sources]
parts = { path = "parts", format = "toml" }
robot = { model = "viper_s650" }
ends = { path = "ends.csv" }

[[stage]]
id = "costs"
kind = "movement_costs"
inputs = { parts = "parts", robot = "robot" }
redundancy = { steps_deg = [30, 5] }
motions = false

[[stage]]
id = "tour"
kind = "sequence"
inputs = { costs = "costs.costs", task_reach = "costs.task_reach" }

[[stage]]
id = "path"
kind = "sequence"
inputs = { costs = "costs.costs", task_reach = "costs.task_reach", constraints = "ends" }
outputs = { tours = "path_tours", tour_summary = "path_summary" }

[[stage]]
id = "cycle"
kind = "trajectories"
inputs = { tours = "tour.tours", motions = "costs.motion_samples", robot = "robot", parts = "parts" }

[[stage]]
id = "path_cycle"
kind = "trajectories"
inputs = { tours = "path.tours", motions = "costs.motion_samples", robot = "robot", parts = "parts" }
outputs = { cycles = "path_cycles" }
"#,
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 0, "{}", stderr(&run));
    let out = dir.path().join("out");
    check_cycle(
        &out,
        "tours.parquet",
        "tour_summary.parquet",
        "cycles.parquet",
        "cycle/cycle/top43.mcap",
    );
    let path = &tours_in(&out.join("path_tours.parquet"))["top43"];
    assert_eq!(
        (path[0].task.as_str(), path[7].task.as_str()),
        ("12", "19"),
        "open path 12 -> 19"
    );
    check_cycle(
        &out,
        "path_tours.parquet",
        "path_summary.parquet",
        "path_cycles.parquet",
        "path_cycle/cycle/top43.mcap",
    );
}

#[test]
fn task_time_from_the_catalog_must_agree_with_task_reach() {
    let dir = tempfile::tempdir().unwrap();
    let parts = vec![
        GenPart {
            id: "k_agree",
            points: random_points("k", 6, 61),
            infeasible: vec![],
            constraints: vec![],
        },
        GenPart {
            id: "k_clash",
            points: random_points("k", 6, 67),
            infeasible: vec![],
            constraints: vec![],
        },
    ];
    let catalog = dir.path().join("parts");
    std::fs::create_dir(&catalog).unwrap();
    let mut reach = String::from("part,task,reachable,feasible_thetas,thetas_tried,reason,task_duration_s\n");
    for p in &parts {
        let toml = catalog_toml(p, &[]).replace("id = \"k01\"\n", "id = \"k01\"\npath = { duration_s = 0.5 }\n");
        std::fs::write(catalog.join(format!("{}.toml", p.id)), toml).unwrap();
        for (t, _) in &p.points {
            let d = match (p.id, t.as_str()) {
                (_, "k01") if p.id == "k_agree" => 0.5,
                ("k_clash", "k01") => 0.7,
                _ => 0.0,
            };
            reach.push_str(&format!("{},{t},true,12,12,,{d}\n", p.id));
        }
    }
    std::fs::write(dir.path().join("costs.csv"), movement_costs_csv(&parts)).unwrap();
    std::fs::write(dir.path().join("reach.csv"), reach).unwrap();
    let p = write_pipeline(
        dir.path(),
        &sequence_toml(
            "task-times",
            "out",
            None,
            r#"costs = { path = "costs.csv" }
parts = { path = "parts", format = "toml" }
reach = { path = "reach.csv" }"#,
            r#"costs = "costs", parts = "parts", task_reach = "reach""#,
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let out = dir.path().join("out");
    let errors = errors_by_part(&out);
    assert!(
        errors["k_clash"][0].contains("reach.csv: data row 8: task_duration_s of task 'k01' is 0.7 s, the catalog")
            && errors["k_clash"][0].contains("k_clash.toml gives 0.5 s"),
        "{:?}",
        errors["k_clash"]
    );
    assert!(!errors.contains_key("k_agree"), "{errors:?}");
    let rows = &tours(&out)["k_agree"];
    for r in rows {
        assert_eq!(r.task_time, if r.task == "k01" { 0.5 } else { 0.0 }, "task {}", r.task);
    }
    let summary = out.join("tour_summary.parquet");
    let (cycle, motion, task) = (
        f64_by_part(&summary, "cycle_time_s")["k_agree"].unwrap(),
        f64_by_part(&summary, "motion_time_s")["k_agree"].unwrap(),
        f64_by_part(&summary, "task_time_s")["k_agree"].unwrap(),
    );
    assert!(
        close(task, 0.5) && close(cycle, motion + 0.5),
        "{cycle} = {motion} + {task}"
    );
    let legs: f64 = rows.iter().map(|r| r.leg).sum();
    assert!(close(legs, motion), "motion {motion} = the legs {legs}");
    for k in 1..rows.len() {
        let expected = rows[k - 1].cumulative + rows[k - 1].task_time + rows[k].leg;
        assert!(
            close(rows[k].cumulative, expected),
            "{} reached after the time in k01",
            rows[k].task
        );
    }
}

/// Runs the `sequence` stage over `parts` with `params` appended to its
/// stanza; returns the run's exit code and its output folder.
fn run_with_params(dir: &Path, name: &str, parts: &[GenPart], params: &str) -> (i32, std::path::PathBuf) {
    let sub = dir.join(name);
    std::fs::create_dir_all(&sub).unwrap();
    std::fs::write(sub.join("task_costs.csv"), costs_csv(parts)).unwrap();
    std::fs::write(sub.join("constraints.csv"), constraints_csv(parts)).unwrap();
    let p = write_pipeline(
        &sub,
        &format!(
            "{}{params}\n",
            sequence_toml(name, "out", Some(5), TASK_COSTS_SOURCES, TASK_COSTS_INPUTS,)
        ),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    (code(&run), sub.join("out"))
}

#[test]
fn tool_changes_between_clusters_are_paid_on_the_legs_that_change_tool() {
    let dir = tempfile::tempdir().unwrap();
    let clustered = |tools: &[(&str, &str)]| {
        let mut constraints: Vec<(&'static str, String, String)> = (0..8)
            .map(|k| {
                (
                    "cluster",
                    format!("t{k:02}"),
                    if k < 4 { "left" } else { "right" }.to_string(),
                )
            })
            .collect();
        constraints.extend(tools.iter().map(|(c, t)| ("tool", c.to_string(), t.to_string())));
        vec![GenPart {
            id: "p",
            points: random_points("t", 8, 71),
            infeasible: vec![],
            constraints,
        }]
    };
    let (rc, free) = run_with_params(dir.path(), "free", &clustered(&[]), "tool_change_s = 1.5");
    assert_eq!(rc, 0);
    let (rc, same) = run_with_params(
        dir.path(),
        "same",
        &clustered(&[("left", "wheel"), ("right", "wheel")]),
        "tool_change_s = 1.5",
    );
    assert_eq!(rc, 0);
    let (rc, two) = run_with_params(
        dir.path(),
        "two",
        &clustered(&[("left", "wheel"), ("right", "brush")]),
        "tool_change_s = 1.5",
    );
    assert_eq!(rc, 0);
    let (free, same, two) = (summaries(&free)["p"], summaries(&same)["p"], summaries(&two)["p"]);
    assert!(close(free.0, same.0), "one tool: no change to pay");
    assert!(
        close(two.0, free.0 + 3.0),
        "a closed tour over two contiguous clusters changes tool twice: {} vs {}",
        two.0,
        free.0
    );
    assert!(two.2, "still proven optimal");
    let part = &clustered(&[])[0];
    let rows = &tours_in(&dir.path().join("two/out/tours.parquet"))["p"];
    let mut changes = 0;
    for (k, row) in rows.iter().enumerate() {
        let prev = &rows[(k + rows.len() - 1) % rows.len()];
        let extra = row.leg - part.time(&prev.task, &row.task);
        if prev.cluster != row.cluster {
            changes += 1;
            assert!(
                close(extra, 1.5),
                "a leg between the clusters carries the change: {extra}"
            );
        } else {
            assert!(close(extra, 0.0), "a leg within a cluster carries none: {extra}");
        }
    }
    assert_eq!(changes, 2);

    let (rc, out) = run_with_params(dir.path(), "unknown", &clustered(&[("middle", "wheel")]), "");
    assert_eq!(rc, 2);
    let errors = errors_by_part(&out);
    assert!(
        errors["p"][0].contains("a tool is given for cluster 'middle', which the part does not have"),
        "{:?}",
        errors["p"]
    );
    let (rc, out) = run_with_params(
        dir.path(),
        "twice",
        &clustered(&[("left", "wheel"), ("left", "brush")]),
        "",
    );
    assert_eq!(rc, 2);
    let errors = errors_by_part(&out);
    assert!(
        errors["p"][0].contains("cluster 'left' has two tools, 'wheel' and 'brush'"),
        "{:?}",
        errors["p"]
    );
}

/// part -> the summary's stop_rule.
fn stop_rules(out: &Path) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    for b in read_parquet(&out.join("tour_summary.parquet")).unwrap() {
        let part = column::<StringArray>(&b, "part");
        let rule = column::<StringArray>(&b, "stop_rule");
        for i in 0..b.num_rows() {
            m.insert(part.value(i).to_string(), rule.value(i).to_string());
        }
    }
    m
}

/// Issue 18: each part's summary names the stop rule that ended its solve:
/// a proof, the iteration cap, or the stall rule, deterministically.
#[test]
fn every_part_reports_the_stop_rule_that_ended_its_solve() {
    let dir = tempfile::tempdir().unwrap();
    let parts = [
        GenPart {
            id: "p_small",
            points: random_points("s", 14, 3),
            infeasible: vec![],
            constraints: vec![],
        },
        GenPart {
            id: "p_large",
            points: random_points("l", 150, 5),
            infeasible: vec![],
            constraints: vec![],
        },
    ];
    // Beyond exact_max_nodes the large part is left to the local search.
    let (rc, capped) = run_with_params(
        dir.path(),
        "capped",
        &parts,
        "exact_max_nodes = 20\nmax_iterations = 40\nstall_iterations = 100000",
    );
    assert_eq!(rc, 0);
    let rules = stop_rules(&capped);
    assert_eq!(rules["p_small"], "proven");
    assert_eq!(rules["p_large"], "iteration_limit");
    let (rc, stalled) = run_with_params(
        dir.path(),
        "stalled",
        &parts,
        "exact_max_nodes = 20\nmax_iterations = 1000000\nstall_iterations = 30\ntime_limit_s = 600.0",
    );
    assert_eq!(rc, 0);
    let sums = summaries(&stalled);
    assert_eq!(stop_rules(&stalled)["p_large"], "stalled");
    let (cycle, bound, optimal, _) = sums["p_large"];
    assert!(
        !optimal && bound > 0.0 && bound < cycle,
        "bound {bound} and gap reported"
    );
    let (rc, again) = run_with_params(
        dir.path(),
        "again",
        &parts,
        "exact_max_nodes = 20\nmax_iterations = 1000000\nstall_iterations = 30\ntime_limit_s = 600.0",
    );
    assert_eq!(rc, 0);
    assert_eq!(
        std::fs::read(stalled.join("tours.parquet")).unwrap(),
        std::fs::read(again.join("tours.parquet")).unwrap(),
        "the stall rule counts kicks: byte-identical tours"
    );
}
