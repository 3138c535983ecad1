//! End-to-end tests of the `sequence` stage kind (issue 5, thesis ch. 4):
//! a pipeline over generated task costs of several parts (among them the
//! 22-position case with Table 9's clusters, a part closed through a home,
//! an open path between two homes), checking every tour against its
//! constraints and its costs, the cache, and per-part failure isolation.

mod common;

use arrow::array::{Array, BooleanArray, Float64Array, Int64Array, StringArray};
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

fn pipeline(dir: &Path) -> std::path::PathBuf {
    write_pipeline(
        dir,
        r#"[pipeline]
name = "sequence-test"
out_dir = "out"
seed = 5

[sources]
costs = { path = "task_costs.csv" }
cons = { path = "constraints.csv" }

[[stage]]
id = "order"
kind = "sequence"
inputs = { task_costs = "costs", constraints = "cons" }
"#,
    )
}

/// A tour row as read back.
struct Row {
    position: i64,
    task: String,
    cluster: Option<String>,
    leg: f64,
    cumulative: f64,
}

fn tours(out: &Path) -> BTreeMap<String, Vec<Row>> {
    let mut by_part: BTreeMap<String, Vec<Row>> = BTreeMap::new();
    for b in read_parquet(&out.join("tours.parquet")).unwrap() {
        let s = |n: &str| {
            b.column_by_name(n)
                .unwrap()
                .as_any()
                .downcast_ref::<StringArray>()
                .unwrap()
                .clone()
        };
        let f = |n: &str| {
            b.column_by_name(n)
                .unwrap()
                .as_any()
                .downcast_ref::<Float64Array>()
                .unwrap()
                .clone()
        };
        let (part, task, cluster) = (s("part"), s("task"), s("cluster"));
        let position = b
            .column_by_name("position")
            .unwrap()
            .as_any()
            .downcast_ref::<Int64Array>()
            .unwrap()
            .clone();
        let (leg, cumulative) = (f("leg_time_s"), f("cumulative_time_s"));
        for i in 0..b.num_rows() {
            by_part.entry(part.value(i).to_string()).or_default().push(Row {
                position: position.value(i),
                task: task.value(i).to_string(),
                cluster: cluster.is_valid(i).then(|| cluster.value(i).to_string()),
                leg: leg.value(i),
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
        let col = |n: &str| b.column_by_name(n).unwrap().clone();
        let part = col("part");
        let part = part.as_any().downcast_ref::<StringArray>().unwrap();
        let cycle = col("cycle_time_s");
        let cycle = cycle.as_any().downcast_ref::<Float64Array>().unwrap();
        let bound = col("lower_bound_s");
        let bound = bound.as_any().downcast_ref::<Float64Array>().unwrap();
        let optimal = col("optimal");
        let optimal = optimal.as_any().downcast_ref::<BooleanArray>().unwrap();
        let n = col("n_tasks");
        let n = n.as_any().downcast_ref::<Int64Array>().unwrap();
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
            let part = b
                .column_by_name("part")
                .unwrap()
                .as_any()
                .downcast_ref::<StringArray>()
                .unwrap()
                .clone();
            let msg = b
                .column_by_name("message")
                .unwrap()
                .as_any()
                .downcast_ref::<StringArray>()
                .unwrap()
                .clone();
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
        let part = b
            .column_by_name("part")
            .unwrap()
            .as_any()
            .downcast_ref::<StringArray>()
            .unwrap()
            .clone();
        let msg = b
            .column_by_name("message")
            .unwrap()
            .as_any()
            .downcast_ref::<StringArray>()
            .unwrap()
            .clone();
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
        messages["h"].contains("task x has no feasible motion to any other task"),
        "{}",
        messages["h"]
    );
    assert!(
        messages["i"].contains("cluster #0")
            && messages["i"].contains("feasible moves: w only to y, z; x only to y, z"),
        "the infeasible motions behind an infeasible tour are named: {}",
        messages["i"]
    );
    assert!(!messages.contains_key("a"), "part a is fine: {messages:?}");
    assert_eq!(summaries(&out)["a"].3, 3);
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

/// The parts as a `costs` table, as `movement_costs` writes it.
fn movement_costs_csv(parts: &[GenPart]) -> String {
    let mut s = String::from(
        "part,task_a,task_b,time_s,theta_a_rad,theta_b_rad,branch_a,branch_b,method,via_count,feasible,reason,coarse_time_s,coarse_theta_a_rad,coarse_theta_b_rad\n",
    );
    for p in parts {
        for (i, a) in p.points.iter().enumerate() {
            for b in &p.points[i + 1..] {
                if p.is_infeasible(&a.0, &b.0) {
                    s.push_str(&format!(
                        "{},{},{},,0,0,none,none,graph,0,false,collision,,0,0\n",
                        p.id, a.0, b.0
                    ));
                } else {
                    let t = p.time(&a.0, &b.0);
                    s.push_str(&format!(
                        "{},{},{},{t},0.5,1.0,b0,b0,graph,0,true,,{t},0.5,1.0\n",
                        p.id, a.0, b.0
                    ));
                }
            }
        }
    }
    s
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
        r#"[pipeline]
name = "sequence-catalog"
out_dir = "out"

[sources]
costs = { path = "costs.csv" }
parts = { path = "parts", format = "toml" }

[[stage]]
id = "order"
kind = "sequence"
inputs = { costs = "costs", parts = "parts" }
"#,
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
    let msg = errors[0]
        .column_by_name("message")
        .unwrap()
        .as_any()
        .downcast_ref::<StringArray>()
        .unwrap()
        .value(0)
        .to_string();
    assert!(
        msg.contains("c_nohome.toml") && msg.contains("homes nowhere have no cost rows"),
        "{msg}"
    );

    let both = write_pipeline(
        dir.path(),
        r#"[pipeline]
name = "sequence-neither"
out_dir = "out2"

[sources]
parts = { path = "parts", format = "toml" }

[[stage]]
id = "order"
kind = "sequence"
inputs = { parts = "parts" }
"#,
    );
    let run = spindle(&["run", both.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2);
    let errors = read_parquet(&dir.path().join("out2/errors.parquet")).unwrap();
    let msg = errors[0]
        .column_by_name("message")
        .unwrap()
        .as_any()
        .downcast_ref::<StringArray>()
        .unwrap()
        .value(0)
        .to_string();
    assert!(msg.contains("wire exactly one of the inputs 'costs'"), "{msg}");
}

/// Leg time between (task t, configuration a) and (task u, configuration b) of a GTSP part.
fn config_time(pts: &[(String, [f64; 3])], t: usize, a: i64, u: usize, b: i64) -> f64 {
    let (p, q) = (pts[t].1, pts[u].1);
    let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt() / SPEED_MM_S;
    let turn = (a - b).abs() as f64 * 0.4;
    ((d.max(turn) + 0.05 * (a + b) as f64) * 1000.0).round() / 1000.0
}

#[test]
fn configurations_give_a_configuration_consistent_tour() {
    let dir = tempfile::tempdir().unwrap();
    let pts = random_points("g", 5, 31);
    let configs = 3i64;
    let mut csv = String::from("part,task_a,task_b,time_s,config_a,config_b,feasible\n");
    for part in ["g_ok", "g_constrained", "g_infeasible"] {
        for t in 0..pts.len() {
            for u in (t + 1)..pts.len() {
                for a in 0..configs {
                    for b in 0..configs {
                        let infeasible = part == "g_infeasible" && (t, u, a, b) == (0, 1, 0, 0);
                        let time = config_time(&pts, t, a, u, b);
                        csv.push_str(&format!(
                            "{part},{},{},{time},{a},{b},{}\n",
                            pts[t].0, pts[u].0, !infeasible
                        ));
                    }
                }
            }
        }
    }
    std::fs::write(dir.path().join("task_costs.csv"), csv).unwrap();
    std::fs::write(
        dir.path().join("constraints.csv"),
        "part,kind,a,b\ng_constrained,forced,g00,g01\n",
    )
    .unwrap();
    let p = pipeline(dir.path());
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let out = dir.path().join("out");

    let b = &read_parquet(&out.join("tours.parquet")).unwrap()[0];
    let task = b
        .column_by_name("task")
        .unwrap()
        .as_any()
        .downcast_ref::<StringArray>()
        .unwrap();
    let config = b
        .column_by_name("configuration")
        .unwrap()
        .as_any()
        .downcast_ref::<Int64Array>()
        .unwrap();
    let leg = b
        .column_by_name("leg_time_s")
        .unwrap()
        .as_any()
        .downcast_ref::<Float64Array>()
        .unwrap();
    assert_eq!(b.num_rows(), 5, "only g_ok is sequenced");
    let order: Vec<usize> = (0..5)
        .map(|i| pts.iter().position(|p| p.0 == task.value(i)).unwrap())
        .collect();
    assert_eq!(
        order.iter().copied().collect::<BTreeSet<_>>().len(),
        5,
        "every task once"
    );
    let chosen: Vec<i64> = (0..5).map(|i| config.value(i)).collect();
    assert!(chosen.iter().all(|c| (0..configs).contains(c)));
    let mut total = 0.0;
    for i in 0..5 {
        let prev = (i + 4) % 5;
        let expected = config_time(&pts, order[prev], chosen[prev], order[i], chosen[i]);
        assert!(
            close(leg.value(i), expected),
            "leg into {} is {}, costs say {expected}",
            task.value(i),
            leg.value(i)
        );
        total += expected;
    }
    let (cycle, bound, _, n) = summaries(&out)["g_ok"];
    assert_eq!(n, 5);
    assert!(close(total, cycle), "cycle {cycle} equals the recomputed {total}");
    assert!(bound <= cycle + 1e-9);

    // Exhaustive optimum: every order starting at task 0, every configuration choice.
    let mut best = f64::INFINITY;
    let mut perm = vec![1, 2, 3, 4];
    let mut orders = Vec::new();
    permutations(&mut perm, 0, &mut orders);
    for rest in orders {
        let ord: Vec<usize> = std::iter::once(0).chain(rest).collect();
        for code in 0..configs.pow(5) {
            let cfg: Vec<i64> = (0..5).map(|k| (code / configs.pow(k as u32)) % configs).collect();
            let len: f64 = (0..5)
                .map(|i| config_time(&pts, ord[i], cfg[i], ord[(i + 1) % 5], cfg[(i + 1) % 5]))
                .sum();
            best = best.min(len);
        }
    }
    assert!(close(cycle, best), "the tour {cycle} is the exhaustive optimum {best}");

    let errors = read_parquet(&out.join("errors.parquet")).unwrap();
    let part = errors[0]
        .column_by_name("part")
        .unwrap()
        .as_any()
        .downcast_ref::<StringArray>()
        .unwrap();
    let msg = errors[0]
        .column_by_name("message")
        .unwrap()
        .as_any()
        .downcast_ref::<StringArray>()
        .unwrap();
    let messages: BTreeMap<&str, &str> = (0..errors[0].num_rows())
        .map(|i| (part.value(i), msg.value(i)))
        .collect();
    assert!(
        messages["g_constrained"].contains("takes no clusters, connections or ends"),
        "{}",
        messages["g_constrained"]
    );
    assert!(
        messages["g_infeasible"].contains("an infeasible configuration pair"),
        "{}",
        messages["g_infeasible"]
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
