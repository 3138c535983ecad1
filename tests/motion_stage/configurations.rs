//! `configuration_costs` and its configuration-consistent tour.

use super::*;

/// A pipeline over the catalog `parts`: `configuration_costs` stages (id,
/// extra lines) and, when `tour` names one of them, a `sequence` stage
/// `tour` over its `config_costs`. Stage `id` writes `<id>_config_costs`
/// and `<id>_task_configurations`.
fn configuration_pipeline(dir: &Path, parts: &Path, stages: &[(&str, &str)], tour: Option<&str>) -> std::path::PathBuf {
    let mut text = format!(
        r#"[pipeline]
name = "configurations"
out_dir = "out"
seed = 7

[sources]
parts = {{ path = "{}", format = "toml" }}
robot = {{ model = "viper_s650" }}
"#,
        parts.display()
    );
    for (id, extra) in stages {
        text.push_str(&format!(
            r#"
[[stage]]
id = "{id}"
kind = "configuration_costs"
inputs = {{ parts = "parts", robot = "robot" }}
outputs = {{ config_costs = "{id}_config_costs", task_configurations = "{id}_task_configurations" }}
{extra}
"#
        ));
    }
    if let Some(id) = tour {
        text.push_str(&format!(
            r#"
[[stage]]
id = "tour"
kind = "sequence"
inputs = {{ config_costs = "{id}.config_costs" }}
"#
        ));
    }
    write_pipeline(dir, &text)
}

/// One configuration as read back: (theta_rad, branch, joints_rad, penalty_s, |normal deflection| m).
type ConfigRow = (f64, String, Vec<f64>, f64, Option<f64>);

/// The task_configurations rows of `part` in `table`, by (task, configuration).
fn config_rows(out: &Path, table: &str, part: &str) -> BTreeMap<(String, i64), ConfigRow> {
    use arrow::array::{Array, ListArray};
    use spindle_pipeline::data::{f64_col, i64_col, str_col};
    let b = whole(out, table);
    let (p, task, branch) = (
        str_col(&b, "part").unwrap(),
        str_col(&b, "task").unwrap(),
        str_col(&b, "branch").unwrap(),
    );
    let config = i64_col(&b, "configuration").unwrap();
    let (theta, penalty) = (f64_col(&b, "theta_rad").unwrap(), f64_col(&b, "penalty_s").unwrap());
    let deflection = f64_col(&b, "normal_deflection_m").unwrap();
    let joints = b
        .column_by_name("joints_rad")
        .unwrap()
        .as_any()
        .downcast_ref::<ListArray>()
        .unwrap();
    (0..b.num_rows())
        .filter(|&i| p.value(i) == part)
        .map(|i| {
            let q = joints.value(i);
            let q = q.as_any().downcast_ref::<arrow::array::Float64Array>().unwrap();
            (
                (task.value(i).to_string(), config.value(i)),
                (
                    theta.value(i),
                    branch.value(i).to_string(),
                    q.values().to_vec(),
                    penalty.value(i),
                    (!deflection.is_null(i)).then(|| deflection.value(i).abs()),
                ),
            )
        })
        .collect()
}

/// One leg as read back: (time_s, penalty_s, feasible).
type LegRow = (f64, f64, bool);

/// The config_costs rows of `part` in `table`, in table order, keyed
/// (task_a, config_a, task_b, config_b).
fn leg_rows(out: &Path, table: &str, part: &str) -> Vec<((String, i64, String, i64), LegRow)> {
    use arrow::array::BooleanArray;
    use spindle_pipeline::data::{f64_col, i64_col, str_col};
    let b = whole(out, table);
    let (p, ta, tb) = (
        str_col(&b, "part").unwrap(),
        str_col(&b, "task_a").unwrap(),
        str_col(&b, "task_b").unwrap(),
    );
    let (ca, cb) = (i64_col(&b, "config_a").unwrap(), i64_col(&b, "config_b").unwrap());
    let (time, penalty) = (f64_col(&b, "time_s").unwrap(), f64_col(&b, "penalty_s").unwrap());
    let feasible = b
        .column_by_name("feasible")
        .unwrap()
        .as_any()
        .downcast_ref::<BooleanArray>()
        .unwrap();
    (0..b.num_rows())
        .filter(|&i| p.value(i) == part)
        .map(|i| {
            (
                (
                    ta.value(i).to_string(),
                    ca.value(i),
                    tb.value(i).to_string(),
                    cb.value(i),
                ),
                (time.value(i), penalty.value(i), feasible.value(i)),
            )
        })
        .collect()
}

/// A demo catalog part, resolved for the Viper s650.
fn demo_part(id: &str) -> (spindle_motion::catalog::ResolvedPart, spindle_geometry::RobotModel) {
    let text = std::fs::read_to_string(repo().join(format!("datasets/catalogs/demo/{id}.toml"))).unwrap();
    let part = spindle_motion::catalog::parse_part(&text).unwrap();
    let robot = spindle_geometry::RobotModel::shipped(&part.robot).unwrap();
    let resolved = part.validate(robot.name(), &|_| None).unwrap();
    (resolved, robot)
}

/// A part's tour as read back: (task, configuration, leg_time_s) in visiting order.
fn config_tour(out: &Path, part: &str) -> Vec<(String, i64, f64)> {
    use spindle_pipeline::data::{f64_col, i64_col, str_col};
    let b = whole(out, "tours");
    let (p, task) = (str_col(&b, "part").unwrap(), str_col(&b, "task").unwrap());
    let (config, leg) = (
        i64_col(&b, "configuration").unwrap(),
        f64_col(&b, "leg_time_s").unwrap(),
    );
    (0..b.num_rows())
        .filter(|&i| p.value(i) == part)
        .map(|i| (task.value(i).to_string(), config.value(i), leg.value(i)))
        .collect()
}

/// The permutations of `v[k..]` behind the fixed `v[..k]`.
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
fn configuration_costs_are_the_motion_crates_and_the_tour_takes_only_collision_free_legs() {
    use spindle_pipeline::data::{f64_col, str_col};
    let dir = tempfile::tempdir().unwrap();
    let p = configuration_pipeline(
        dir.path(),
        &repo().join("datasets/catalogs/demo"),
        &[("config", "")],
        Some("config"),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    // Direct moves alone do not connect every demo part: gen00001's t01 reaches only t03
    // without a collision, and none of gen00002's t04 configurations reaches any task.
    assert_eq!(code(&run), 2, "{}", stderr(&run));
    let out = dir.path().join("out");
    let errors = whole(&out, "errors");
    let messages: Vec<(String, String)> = (0..errors.num_rows())
        .map(|i| {
            (
                str_col(&errors, "part").unwrap().value(i).to_string(),
                str_col(&errors, "message").unwrap().value(i).to_string(),
            )
        })
        .collect();
    assert_eq!(messages.len(), 2, "{messages:?}");
    assert!(
        messages.iter().any(|(p, m)| p == "gen00001"
            && m.contains("no tour over the collision-free legs even with each leg choosing its own configurations")),
        "{messages:?}"
    );
    assert!(
        messages.iter().any(|(p, m)| p == "gen00002"
            && m.contains(
                "task t04 dropped from the sequence: none of its 12 configurations has a collision-free leg"
            )),
        "{messages:?}"
    );

    let summary = whole(&out, "tour_summary");
    for id in ["gen00000", "gen00001", "gen00002"] {
        // The tables hold exactly what the motion crate computes.
        let (part, robot) = demo_part(id);
        let params = spindle_motion::params::MotionParams::default();
        let c = spindle_motion::costs::configuration_costs(&part, &robot, &params, 30.0, None).unwrap();
        let configs = config_rows(&out, "config_task_configurations", id);
        assert_eq!(configs.len(), c.configs.len(), "{id}");
        for k in &c.configs {
            let got = &configs[&(k.task.clone(), i64::from(k.index))];
            assert_eq!(
                (got.0, &got.1, &got.2, got.3, got.4),
                (k.theta_rad, &k.branch, &k.joints_rad, 0.0, None),
                "{id} {}",
                k.task
            );
        }
        let legs = leg_rows(&out, "config_config_costs", id);
        assert_eq!(legs.len(), c.legs.len(), "{id}");
        for (row, l) in legs.iter().zip(&c.legs) {
            let want = (
                (
                    l.task_a.clone(),
                    i64::from(l.config_a),
                    l.task_b.clone(),
                    i64::from(l.config_b),
                ),
                (l.time_s, 0.0, !l.collides),
            );
            assert_eq!(row, &want, "{id}");
        }
        let Some(s) = (0..summary.num_rows()).find(|&i| str_col(&summary, "part").unwrap().value(i) == id) else {
            assert_eq!(id, "gen00001", "only gen00001 has no tour");
            continue;
        };

        // One configuration per task, every leg a collision-free row of the table, the cycle their sum.
        let tour = config_tour(&out, id);
        let tasks: BTreeSet<&str> = tour.iter().map(|t| t.0.as_str()).collect();
        assert_eq!(tasks.len(), tour.len(), "{id}: every task once");
        let expected: BTreeSet<&str> = part
            .tasks
            .iter()
            .map(|t| t.id.0.as_str())
            .filter(|t| !(id == "gen00002" && *t == "t04"))
            .collect();
        assert_eq!(tasks, expected, "{id}");
        let by_key: BTreeMap<_, _> = legs.iter().cloned().collect();
        let order = |t: &str| part.tasks.iter().position(|x| x.id.0 == t).unwrap();
        let scene = spindle_motion::scene::Scene::new(&robot, &part, &params).unwrap();
        let mut total = 0.0;
        for k in 0..tour.len() {
            let ((x, cx, _), (y, cy, leg)) = (&tour[(k + tour.len() - 1) % tour.len()], &tour[k]);
            let key = if order(x) < order(y) {
                (x.clone(), *cx, y.clone(), *cy)
            } else {
                (y.clone(), *cy, x.clone(), *cx)
            };
            let (time, _, feasible) = by_key[&key];
            assert!(feasible, "{id}: leg {key:?} collides");
            assert_eq!(*leg, time, "{id}: leg {key:?}");
            total += time;
            // The planner's own check, run again on the two configurations.
            let (qa, qb) = (&configs[&(x.clone(), *cx)].2, &configs[&(y.clone(), *cy)].2);
            let traj = spindle_motion::law::point_to_point(params.law, &scene.limits, qa, qb);
            let exempt = scene.exemption(order(x), order(y));
            assert!(
                scene.trajectory_collides(&traj, Some(&exempt)).is_none(),
                "{id}: {key:?}"
            );
        }
        let col = |n: &str| {
            let c = f64_col(&summary, n).unwrap();
            (!arrow::array::Array::is_null(c, s)).then(|| c.value(s))
        };
        let cycle = col("cycle_time_s").unwrap();
        assert!((cycle - total).abs() < 1e-9, "{id}: cycle {cycle} = legs {total}");
        let thesis = col("independent_choice_time_s").unwrap();
        assert!(
            thesis <= cycle + 1e-12,
            "{id}: thesis-style {thesis} <= consistent {cycle}"
        );
        assert!(col("lower_bound_s").unwrap() <= cycle + 1e-12);
        if let Some(executed) = col("independent_order_time_s") {
            assert!(cycle <= executed + 1e-12, "{id}: {cycle} <= {executed}");
        }

        // Exhaustive over the task orders (each with its best configurations, exact DP):
        // the tour is optimal, and the thesis-style figure is the best tour over each
        // task pair's cheapest collision-free configuration pair.
        let names: Vec<&str> = expected.iter().copied().collect();
        let nodes: Vec<(String, i64)> = configs
            .keys()
            .filter(|(t, _)| expected.contains(t.as_str()))
            .cloned()
            .collect();
        let n = nodes.len();
        let free = |u: usize, v: usize| {
            let ((x, cx), (y, cy)) = (&nodes[u], &nodes[v]);
            if x == y {
                return None;
            }
            let key = if order(x) < order(y) {
                (x.clone(), *cx, y.clone(), *cy)
            } else {
                (y.clone(), *cy, x.clone(), *cx)
            };
            let (time, _, feasible) = by_key[&key];
            feasible.then_some(time)
        };
        let big = 1e3;
        let matrix = spindle_sequence::CostMatrix::from_fn(n, |u, v| free(u, v).unwrap_or(big)).unwrap();
        let sets: Vec<Vec<usize>> = names
            .iter()
            .map(|t| (0..n).filter(|&u| nodes[u].0 == *t).collect())
            .collect();
        let problem = spindle_sequence::GtspProblem::new(matrix, sets.clone()).unwrap();
        let cheapest = |a: usize, b: usize| {
            sets[a]
                .iter()
                .flat_map(|&u| sets[b].iter().filter_map(move |&v| free(u, v)))
                .fold(f64::INFINITY, f64::min)
        };
        let (mut best, mut best_thesis) = (f64::INFINITY, f64::INFINITY);
        let mut v: Vec<usize> = (0..names.len()).collect();
        let mut orders = Vec::new();
        permutations(&mut v, 1, &mut orders);
        for o in orders {
            best = best.min(problem.best_configurations(&o).1);
            best_thesis = best_thesis.min((0..o.len()).map(|k| cheapest(o[k], o[(k + 1) % o.len()])).sum());
        }
        assert!(
            (cycle - best).abs() < 1e-9,
            "{id}: tour {cycle} s, exhaustive optimum {best} s"
        );
        assert!(
            (thesis - best_thesis).abs() < 1e-9,
            "{id}: thesis-style {thesis} s, exhaustive {best_thesis} s"
        );
        println!(
            "{id}: consistent {cycle:.6} s, thesis-style {thesis:.6} s (underestimates by {:.1} %), its order executed {:?}",
            100.0 * (cycle - thesis) / cycle,
            col("independent_order_time_s")
        );
    }
}

#[test]
fn configuration_costs_respect_the_compliance_option() {
    let dir = tempfile::tempdir().unwrap();
    let load = "force_n = 50.0, equivalent_radius_mm = 25.0";
    let p = configuration_pipeline(
        dir.path(),
        &repo().join("datasets/catalogs/demo/gen00000.toml"),
        &[
            ("plain", ""),
            ("ignore", &format!("compliance = {{ policy = \"ignore\", {load} }}")),
            (
                "limit",
                &format!("compliance = {{ policy = \"limit\", max_normal_mm = 0.3, {load} }}"),
            ),
            (
                "weigh",
                &format!("compliance = {{ policy = \"weigh\", s_per_mm = 0.5, {load} }}"),
            ),
        ],
        Some("weigh"),
    );
    let run = spindle(&["run", p.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&run), 0, "{}", stderr(&run));
    let out = dir.path().join("out");
    let plain = config_rows(&out, "plain_task_configurations", "gen00000");
    let ignore = config_rows(&out, "ignore_task_configurations", "gen00000");
    let same = |a: &ConfigRow, b: &ConfigRow| (a.0, &a.1, &a.2) == (b.0, &b.1, &b.2);
    // ignore: the same configurations and legs, with their deflections reported.
    assert_eq!(ignore.len(), plain.len());
    for (k, c) in &ignore {
        assert!(same(c, &plain[k]) && c.3 == 0.0 && c.4.is_some(), "{k:?}");
    }
    let plain_legs = leg_rows(&out, "plain_config_costs", "gen00000");
    assert_eq!(leg_rows(&out, "ignore_config_costs", "gen00000"), plain_legs);
    // The same configuration (angle, branch, joints) in the unpenalised run.
    let in_plain = |c: &ConfigRow| plain.iter().find(|(_, p)| same(p, c)).map(|(k, _)| k.clone()).unwrap();
    let plain_legs: BTreeMap<_, _> = plain_legs.into_iter().collect();
    for id in ["limit", "weigh"] {
        let configs = config_rows(&out, &format!("{id}_task_configurations"), "gen00000");
        for (k, c) in &configs {
            let d = c.4.unwrap_or_else(|| panic!("{id} {k:?}: no deflection"));
            if id == "limit" {
                assert!(d <= 0.3e-3 + 1e-15 && c.3 == 0.0, "{id} {k:?}: {d} m");
            } else {
                // 0.5 s per mm of |normal deflection|.
                assert!((c.3 - 0.5 * d * 1e3).abs() < 1e-12, "{id} {k:?}: {} s for {d} m", c.3);
            }
        }
        if id == "limit" {
            assert!(configs.len() < plain.len(), "the 0.3 mm limit drops configurations");
            assert!(!configs.is_empty());
        }
        // Every leg is the unpenalised one between the same configurations, priced half of each end's penalty.
        for ((ta, ca, tb, cb), (time, penalty, feasible)) in leg_rows(&out, &format!("{id}_config_costs"), "gen00000") {
            let (x, y) = (&configs[&(ta.clone(), ca)], &configs[&(tb.clone(), cb)]);
            let ((pa, ka), (pb, kb)) = (in_plain(x), in_plain(y));
            assert_eq!(plain_legs[&(pa, ka, pb, kb)], (time, 0.0, feasible));
            assert!((penalty - 0.5 * (x.3 + y.3)).abs() < 1e-15);
        }
    }
    // The tour over the weighed legs reports their movement time, not the penalties.
    let weigh = config_rows(&out, "weigh_task_configurations", "gen00000");
    let legs: BTreeMap<_, _> = leg_rows(&out, "weigh_config_costs", "gen00000").into_iter().collect();
    let tour = config_tour(&out, "gen00000");
    assert_eq!(tour.len(), 6);
    let (mut time, mut penalty) = (0.0, 0.0);
    for k in 0..tour.len() {
        let ((x, cx, _), (y, cy, leg)) = (&tour[(k + 5) % 6], &tour[k]);
        let (a, b) = if x < y { ((x, cx), (y, cy)) } else { ((y, cy), (x, cx)) };
        let (t, _, feasible) = legs[&(a.0.clone(), *a.1, b.0.clone(), *b.1)];
        assert!(feasible && *leg == t);
        time += t;
        penalty += weigh[&(y.clone(), *cy)].3;
    }
    let summary = whole(&out, "tour_summary");
    let cycle = spindle_pipeline::data::f64_col(&summary, "cycle_time_s")
        .unwrap()
        .value(0);
    assert!((cycle - time).abs() < 1e-9, "cycle {cycle} = legs {time}");
    assert!(penalty > 0.0);
}

#[test]
fn configuration_costs_parameter_errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let parts = repo().join("datasets/catalogs/demo/gen00000.toml");
    for (extra, message) in [
        (
            "method = \"graph\"",
            "parameter 'method' has no effect on configuration_costs",
        ),
        ("step_deg = 0.0", "step_deg must be in (0, 360] (got 0)"),
        (
            "compliance = { policy = \"limit\" }",
            "compliance: policy 'limit' needs max_normal_mm",
        ),
        ("check_step_deg = \"fine\"", "invalid type"),
    ] {
        let p = configuration_pipeline(dir.path(), &parts, &[("c", extra)], None);
        let v = spindle(&["validate", p.to_str().unwrap()]);
        assert_eq!(code(&v), 1, "{extra}");
        assert!(stderr(&v).contains(message), "{extra}: {}", stderr(&v));
    }
}
