//! Solver parameters: tool changes between clusters and the stop rules.

use super::*;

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
