//! Tours against their constraints and costs, the cache, bad cost rows,
//! catalog constraints over a `costs` table, and parameter checks.

use super::*;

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
