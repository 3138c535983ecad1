//! Configuration-consistent sequencing (GTSP) against exhaustive optima.

use super::*;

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
