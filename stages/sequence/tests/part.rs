//! A part of named tasks as the `sequence` stage reads it (`part`,
//! `part_gtsp`): presolve notes, constraint remapping, reference orders and
//! the configuration-level search, without any table IO.

use std::collections::BTreeMap;

use spindle_sequence::part::{
    sequence_part, PairCosts, PartConstraints, PartError, PartInput, Reference, ReferenceRow,
};
use spindle_sequence::part_gtsp::{sequence_configurations, ConfigLegs};
use spindle_sequence::{SolveOptions, StopRule};

/// Six tasks on a line (cost = distance), task `t5` walled in (no feasible pair).
fn line_part() -> PairCosts {
    let tasks: Vec<String> = (0..6).map(|k| format!("t{k}")).collect();
    let n = tasks.len();
    let mut cost = vec![None; n * n];
    let mut why = BTreeMap::new();
    for a in 0..n {
        for b in 0..n {
            if a == b {
                continue;
            }
            if a == 5 || b == 5 {
                why.insert(
                    (a.min(b), a.max(b)),
                    "task t5 unreachable: outside the workspace".to_string(),
                );
            } else {
                cost[a * n + b] = Some((a as f64 - b as f64).abs());
            }
        }
    }
    PairCosts { tasks, cost, why }
}

fn input<'a>(pairs: &'a PairCosts, c: PartConstraints, reference: Option<&'a Reference>) -> PartInput<'a> {
    PartInput {
        pairs,
        constraints: c,
        tool_change_s: 0.0,
        costs_origin: "costs.csv",
        constraints_origin: "constraints.csv",
        reference,
    }
}

fn reference(order: &[&str]) -> Reference {
    Reference {
        rows: order
            .iter()
            .enumerate()
            .map(|(k, t)| ReferenceRow {
                position: k as i64,
                task: t.to_string(),
                at: format!("reference.csv: data row {}", k + 1),
                row: Some(k as u64 + 1),
            })
            .collect(),
        origin: "reference.csv".into(),
    }
}

#[test]
fn a_walled_in_task_is_dropped_with_its_constraints_and_the_reference_evaluated() {
    let pairs = line_part();
    let mut c = PartConstraints::default();
    c.clusters.insert("left".into(), vec![0, 1, 5]);
    c.forced = vec![(4, 5), (0, 1)];
    let r = reference(&["t0", "t1", "t2", "t3", "t5", "t4"]);
    let mut notes = Vec::new();
    let t = sequence_part(input(&pairs, c, Some(&r)), &SolveOptions::default(), &mut notes).expect("solves");
    assert_eq!(t.dropped, 1);
    assert_eq!(t.tasks.len(), 5);
    assert!(t.solution.optimal);
    assert_eq!(t.solution.length, 8.0, "a closed tour over 0..4 on a line");
    assert_eq!(t.reference_s, Some(8.0));
    assert_eq!(
        notes,
        vec![
            "task t5 dropped from the sequence (it leaves cluster left): no feasible motion to any other task: task t5 unreachable: outside the workspace",
            "forced connection t4-t5 removed: task t5 is dropped",
            "reference.csv: the reference order is evaluated without the dropped task t5",
        ]
    );
    let left = t.tasks.iter().position(|x| x == "t0").expect("t0 visited");
    assert_eq!(t.clusters[left].as_deref(), Some("left"));
}

#[test]
fn contradictions_are_typed_errors_with_the_stage_messages() {
    let mut pairs = line_part();
    pairs.cost[1] = None;
    pairs.cost[6] = None;
    pairs.why.insert((0, 1), "collides with the fixture".into());
    let forced = PartConstraints {
        forced: vec![(0, 1)],
        ..Default::default()
    };
    let mut notes = Vec::new();
    let err = sequence_part(input(&pairs, forced, None), &SolveOptions::default(), &mut notes).unwrap_err();
    assert_eq!(
        err,
        PartError::ForcedInfeasible {
            a: "t0".into(),
            b: "t1".into(),
            why: "collides with the fixture".into()
        }
    );
    assert_eq!(
        err.to_string(),
        "forced connection t0-t1 has no feasible motion: collides with the fixture"
    );
    let mut tools = PartConstraints::default();
    tools.tools.insert("nowhere".into(), "wheel".into());
    let err = sequence_part(input(&pairs, tools, None), &SolveOptions::default(), &mut notes).unwrap_err();
    assert_eq!(
        err.to_string(),
        "constraints.csv: a tool is given for cluster 'nowhere', which the part does not have"
    );
    let r = reference(&["t0", "t1", "t2", "t3"]);
    let err = sequence_part(
        input(&pairs, PartConstraints::default(), Some(&r)),
        &SolveOptions::default(),
        &mut notes,
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "reference.csv: the part's reference order misses task t4"
    );
}

/// Tasks a-d on a line, two configurations each (configuration 1 costs 0.5 s more per leg
/// end); task e has only colliding legs, and b's legs from configuration 0 to c collide.
fn config_part() -> ConfigLegs {
    let nodes: Vec<(String, i64)> = ["a", "b", "c", "d"]
        .iter()
        .flat_map(|t| (0..2).map(move |k| (t.to_string(), k)))
        .chain([("e".to_string(), 0)])
        .collect();
    let n = nodes.len();
    let mut free = vec![None; n * n];
    for u in 0..n {
        for v in 0..n {
            let (tu, tv) = (&nodes[u].0, &nodes[v].0);
            let collides = tu == "e"
                || tv == "e"
                || (tu == "b" && tv == "c" && nodes[u].1 == 0)
                || (tv == "b" && tu == "c" && nodes[v].1 == 0);
            if tu == tv || collides {
                continue;
            }
            let d = (tu.as_bytes()[0] as f64 - tv.as_bytes()[0] as f64).abs();
            let t = d + 0.5 * (nodes[u].1 + nodes[v].1) as f64;
            free[u * n + v] = Some((t, t));
        }
    }
    ConfigLegs {
        nodes,
        free,
        penalised: false,
    }
}

#[test]
fn configuration_parts_drop_walled_tasks_and_avoid_colliding_legs() {
    let legs = config_part();
    let mut notes = Vec::new();
    let r = reference(&["a", "b", "c", "d"]);
    let t = sequence_configurations(
        &legs,
        "config_costs.csv",
        Some(&r),
        &SolveOptions::default(),
        &mut notes,
    )
    .expect("solves");
    assert_eq!(t.dropped, 1);
    assert_eq!(
        notes,
        vec![
            "task e dropped from the sequence: none of its 1 configurations has a collision-free leg to any other task"
        ]
    );
    assert_eq!(t.tasks.len(), 4);
    // Every leg is collision-free, and the tour pays 6 s on the line plus the detour b1 -> c.
    let n = legs.nodes.len();
    let node = |task: &str, k: i64| (0..n).find(|&u| legs.nodes[u] == (task.to_string(), k)).expect("node");
    for k in 0..4 {
        let (u, v) = (
            node(&t.tasks[k], t.configurations[k]),
            node(&t.tasks[(k + 1) % 4], t.configurations[(k + 1) % 4]),
        );
        assert!(legs.leg(u, v).is_some(), "leg {k} collides");
    }
    assert!(t.legs.iter().sum::<f64>() == t.length && t.length >= t.lower_bound);
    // a0 b0 d0 c0: b stays in configuration 0 by not meeting c; the relaxation finds the
    // same order, so its bound proves the tour.
    assert_eq!(t.length, 6.0);
    assert_eq!(t.thesis_s, 6.0);
    assert_eq!(t.thesis_executed_s, Some(6.0));
    assert!(t.optimal);
    assert_eq!(t.stop_rule, StopRule::Proven);
    // The order a b c d must take b in configuration 1 next to c: 1.5 + 1.5 + 1 + 3.
    assert_eq!(t.reference_s, Some(7.0));
}
