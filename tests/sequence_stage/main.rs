//! End-to-end tests of the `sequence` stage kind (issue 5, thesis ch. 4):
//! a pipeline over generated task costs of several parts (among them the
//! 22-position case with Table 9's clusters, a part closed through a home,
//! an open path between two homes), checking every tour against its
//! constraints and its costs, the cache, and per-part failure isolation.

#[path = "../common/mod.rs"]
mod common;
mod configurations;
mod cycles;
mod dropped;
mod solver;
mod tours;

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
