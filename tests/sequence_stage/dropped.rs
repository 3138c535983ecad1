//! Unreachable tasks dropped with their constraints; reference orders.

use super::*;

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
