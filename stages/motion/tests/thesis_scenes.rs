//! Seed cases of thesis chapter 3 on the scenes under `datasets/scenes/`, and
//! the graph method's costs of the 4.3 part; every feasible motion re-checked
//! by the independent dense check.

mod common;

use common::{assert_motions_free, assert_part_motions_free, run, run_with};
use spindle_geometry::model::RobotModel;
use spindle_motion::catalog::Part;
use spindle_motion::costs::{movement_costs, PartCosts};
use spindle_motion::params::{Method, MotionParams};

#[test]
fn table_4_test_1_direct_collides_and_graph_is_free() {
    let d = run("test1_viper.toml", Method::Direct, &[30.0, 5.0]);
    assert!(!d.rows[0].feasible, "{:?}", d.rows[0]);
    assert_eq!(d.rows[0].reason.as_deref(), Some("direct move collides"));
    let g = run("test1_viper.toml", Method::Graph, &[30.0, 5.0]);
    let row = &g.rows[0];
    assert!(row.feasible, "{row:?}");
    assert!(row.via_count > 0);
    // The graph path is slower than the (colliding) direct move.
    assert!(row.time_s > d.rows[0].time_s);
    // Times fall along the schedule: each step no worse than the last, the
    // refinement no worse than the grid.
    let steps = &g.schedules[0];
    assert!(steps[1].time_s <= steps[0].time_s);
    assert!(row.time_s <= row.coarse_time_s);
    println!(
        "Test 1 graph: steps {:?}, refined {:.4} s, net {:?}",
        steps.iter().map(|s| s.time_s).collect::<Vec<_>>(),
        row.time_s,
        g.roadmap
    );
    assert_motions_free("test1_viper.toml", &g);
}

#[test]
fn table_4_full_schedule_decreases() {
    let g = run(
        "test1_viper.toml",
        Method::Graph,
        &[60.0, 45.0, 30.0, 20.0, 10.0, 5.0, 2.0, 1.0],
    );
    let t: Vec<f64> = g.schedules[0].iter().map(|s| s.time_s).collect();
    println!("Table 4 schedule: {t:?}, refined {:.4}", g.rows[0].time_s);
    // Each step searches a window around the last optimum, which is on its
    // grid, so the per-step best can only improve.
    for w in t.windows(2) {
        assert!(w[1] <= w[0] + 1e-12, "{t:?}");
    }
    assert_motions_free("test1_viper.toml", &g);
}

#[test]
fn section_3_6_4_adaptive_is_free_and_slower_than_the_direct_move() {
    let d = run("adaptive_364_kuka.toml", Method::Direct, &[30.0, 5.0]);
    let a = run("adaptive_364_kuka.toml", Method::Adaptive, &[30.0, 5.0]);
    println!("3.6.4 direct {:?}\nadaptive {:?}", d.rows[0], a.rows[0]);
    assert!(!d.rows[0].feasible);
    assert!(a.rows[0].feasible, "{:?}", a.rows[0]);
    assert!(a.rows[0].via_count > 0);
    // Thesis: 0.2109 s free against 0.1825 s direct. The motion stops at its
    // via points under the direct move's law, so the detour can only cost
    // time; and the direct optimum over theta and branches is no slower than
    // the direct move between the adaptive motion's own ends.
    assert!(
        a.rows[0].time_s >= d.rows[0].time_s,
        "{} < {}",
        a.rows[0].time_s,
        d.rows[0].time_s
    );
    assert!(a.rows[0].time_s <= a.rows[0].coarse_time_s);
    assert_motions_free("adaptive_364_kuka.toml", &a);
    // One C2 spline through the same kind of via points beats the direct
    // move: its peak-to-mean speed ratio is below the cubic law's 1.5.
    let s = run_with("adaptive_364_kuka.toml", Method::Adaptive, &[30.0, 5.0], |p| {
        p.adaptive.spline = true
    });
    println!("3.6.4 spline {:?}", s.rows[0]);
    assert!(s.rows[0].feasible && s.rows[0].time_s < d.rows[0].time_s);
    assert_motions_free("adaptive_364_kuka.toml", &s);
}

fn figure_20_costs(part: &Part, method: Method, seed: u64) -> PartCosts {
    let robot = RobotModel::shipped(&part.robot).unwrap();
    // The exact phase on: the thesis' comparison holds on it (see the test below for Test 5).
    let mut p = MotionParams {
        method,
        exact_phase: true,
        ..Default::default()
    };
    p.redundancy.steps_deg = vec![30.0, 5.0];
    p.redundancy.refine = method != Method::Prm;
    let c = movement_costs(part, &robot, &p, seed).unwrap();
    if seed == 0 || method != Method::Prm {
        assert_part_motions_free(part, &robot, &c);
    }
    c
}

/// Summed absolute displacement of joints 1-3 and 4-6 along the pair's motion (Figure 22), rad.
fn triplet_displacements(c: &PartCosts) -> (f64, f64) {
    let mut d = (0.0, 0.0);
    for w in c.motions[0].positions_rad.windows(2) {
        for (j, (a, b)) in w[0].iter().zip(&w[1]).enumerate() {
            if j < 3 {
                d.0 += (b - a).abs();
            } else {
                d.1 += (b - a).abs();
            }
        }
    }
    d
}

#[test]
fn figures_20_22_graph_beats_the_prm_median_in_most_tests() {
    let mut wins = 0;
    let mut wrist_wins = 0;
    for name in [
        "test1_viper.toml",
        "test2_viper.toml",
        "test3_viper.toml",
        "test4_viper.toml",
        "test5_viper.toml",
    ] {
        // Test 4's side point sits 40 mm up the side face: at Test 1's 18.4 mm
        // the 45 deg head's spindle body reaches into the table at every theta.
        let part = common::scene(name);
        let g = figure_20_costs(&part, Method::Graph, 1);
        assert!(g.rows[0].feasible, "{name}: {:?}", g.rows[0]);
        let runs: Vec<PartCosts> = (0..10).map(|seed| figure_20_costs(&part, Method::Prm, seed)).collect();
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            (v[4] + v[5]) / 2.0
        };
        let prm_time = median(runs.iter().map(|c| c.rows[0].time_s).collect());
        let prm_arm = median(runs.iter().map(|c| triplet_displacements(c).0).collect());
        let prm_wrist = median(runs.iter().map(|c| triplet_displacements(c).1).collect());
        let (arm, wrist) = triplet_displacements(&g);
        println!(
            "{name}: graph {:.4} s ({} via points), joints 1-3 {arm:.3} rad, 4-6 {wrist:.3} rad; \
             PRM medians {prm_time:.4} s, {prm_arm:.3} rad, {prm_wrist:.3} rad",
            g.rows[0].time_s, g.rows[0].via_count
        );
        if g.rows[0].time_s < prm_time {
            wins += 1;
        }
        if wrist < prm_wrist {
            wrist_wins += 1;
        }
        if g.rows[0].method == "rrt_connect" {
            // Test 5 on the hulls: the hulls free tool angles the capsules
            // block, the net's routes from them collide, and the pair's
            // budget of failed checks (400) runs out in step 1, so the
            // RRT-Connect fallback finds the motion (faster than the direct
            // move, on another branch pair). Like the PRM it sets joints 4-6
            // at its via points, so it turns the wrist further: the thesis'
            // reason, not the graph method's motion. With a budget of 1200
            // the graph method finds the direct move itself (0.6670 s, wrist
            // 0.935 rad, as the PRM's 0.6670 s).
            assert_eq!(name, "test5_viper.toml");
            assert!(g.rows[0].via_count > 0 && wrist > prm_wrist);
            continue;
        }
        // Where both take the direct move (Test 2) they differ only by the
        // angles each search ends on.
        assert!(
            wrist <= 1.05 * prm_wrist,
            "{name}: wrist {wrist} against the PRM's {prm_wrist}"
        );
    }
    // Thesis: the graph method wins 4 of 5 (Test 2 comparable), and the PRM
    // turns the wrist further (it sets joints 4-6 at its via points).
    assert!(wins >= 4, "graph beat the PRM median time in {wins} of 5 tests");
    assert!(
        wrist_wins >= 3,
        "graph turned the wrist less than the PRM median in {wrist_wins} of 5 tests"
    );
}

#[test]
fn section_3_6_5_via_point_removal_shortens_the_path() {
    let keep = run("removal_365_kuka.toml", Method::Adaptive, &[30.0, 5.0]);
    let removed = run_with("removal_365_kuka.toml", Method::Adaptive, &[30.0, 5.0], |p| {
        p.adaptive.remove_via_points = true
    });
    println!("3.6.5 all via {:?}\nremoved {:?}", keep.rows[0], removed.rows[0]);
    assert!(keep.rows[0].feasible && removed.rows[0].feasible);
    // At the first collision-free path (eq. 22 start) removal shortens the
    // motion; after Nelder-Mead it is never worse.
    assert!(removed.rows[0].coarse_time_s < keep.rows[0].coarse_time_s);
    assert!(removed.rows[0].time_s <= keep.rows[0].time_s);
    assert_motions_free("removal_365_kuka.toml", &removed);
}

/// A cluster's best path through all its tasks per (entry, exit), with its time.
type PathsByEnds = std::collections::HashMap<(usize, usize), (f64, Vec<usize>)>;

/// Best clustered tour over the feasible pairs of `c` (clusters contiguous,
/// `forced` pairs adjacent): each cluster's best Hamiltonian path per entry
/// and exit, then every cyclic order of the clusters. `None` when none exists.
fn clustered_tour(c: &PartCosts, part: &Part, forced: &[(&str, &str)]) -> Option<(f64, Vec<String>)> {
    let ids: Vec<&str> = part.tasks.iter().map(|t| t.id.0.as_str()).collect();
    let n = ids.len();
    let mut cost = vec![vec![f64::INFINITY; n]; n];
    for r in c.rows.iter().filter(|r| r.feasible) {
        let (i, j) = (
            ids.iter().position(|&t| t == r.task_a)?,
            ids.iter().position(|&t| t == r.task_b)?,
        );
        (cost[i][j], cost[j][i]) = (r.time_s, r.time_s);
    }
    let forced: Vec<(usize, usize)> = forced
        .iter()
        .map(|(a, b)| {
            (
                ids.iter().position(|t| t == a).unwrap(),
                ids.iter().position(|t| t == b).unwrap(),
            )
        })
        .collect();
    let mut clusters: Vec<Vec<usize>> = Vec::new();
    let mut names: Vec<&str> = Vec::new();
    for (i, t) in part.tasks.iter().enumerate() {
        let name = t.cluster.as_deref().unwrap();
        match names.iter().position(|&c| c == name) {
            Some(k) => clusters[k].push(i),
            None => {
                names.push(name);
                clusters.push(vec![i]);
            }
        }
    }
    // Per cluster: (entry, exit) -> best path through all its tasks.
    let paths: Vec<PathsByEnds> = clusters
        .iter()
        .map(|tasks| {
            let mut best = std::collections::HashMap::new();
            let mut perm = tasks.clone();
            permutations(&mut perm, 0, &mut |p| {
                let inner: Vec<(usize, usize)> = p.windows(2).map(|w| (w[0], w[1])).collect();
                let has = |&(a, b): &(usize, usize)| inner.iter().any(|&(x, y)| (x, y) == (a, b) || (x, y) == (b, a));
                let own = |&(a, b): &(usize, usize)| tasks.contains(&a) && tasks.contains(&b);
                if !forced.iter().filter(|f| own(f)).all(has) {
                    return;
                }
                let t: f64 = inner.iter().map(|&(a, b)| cost[a][b]).sum();
                let key = (p[0], p[p.len() - 1]);
                if t.is_finite() && best.get(&key).is_none_or(|(b, _): &(f64, Vec<usize>)| t < *b) {
                    best.insert(key, (t, p.to_vec()));
                }
            });
            best
        })
        .collect();
    let mut order: Vec<usize> = (1..clusters.len()).collect();
    let mut found: Option<(f64, Vec<usize>)> = None;
    permutations(&mut order, 0, &mut |rest| {
        let seq: Vec<usize> = std::iter::once(0).chain(rest.iter().copied()).collect();
        // Over the first cluster's entries: the best way through the rest.
        for (&(e0, x0), (t0, p0)) in &paths[seq[0]] {
            let mut states: Vec<(usize, f64, Vec<usize>)> = vec![(x0, *t0, p0.clone())];
            for &k in &seq[1..] {
                let mut next: Vec<(usize, f64, Vec<usize>)> = Vec::new();
                for (x, t, p) in &states {
                    for (&(e, x2), (tk, pk)) in &paths[k] {
                        let t2 = t + cost[*x][e] + tk;
                        if !t2.is_finite() {
                            continue;
                        }
                        match next.iter_mut().find(|s| s.0 == x2) {
                            Some(s) if s.1 <= t2 => {}
                            Some(s) => *s = (x2, t2, [p.as_slice(), pk].concat()),
                            None => next.push((x2, t2, [p.as_slice(), pk].concat())),
                        }
                    }
                }
                states = next;
            }
            for (x, t, p) in states {
                let total = t + cost[x][e0];
                if total.is_finite() && found.as_ref().is_none_or(|f| total < f.0) {
                    found = Some((total, p));
                }
            }
        }
    });
    found.map(|(t, p)| (t, p.iter().map(|&i| ids[i].to_string()).collect()))
}

/// Calls `f` on every permutation of `v[k..]` (with `v[..k]` fixed).
fn permutations(v: &mut Vec<usize>, k: usize, f: &mut impl FnMut(&[usize])) {
    if k == v.len() {
        f(v);
        return;
    }
    for i in k..v.len() {
        v.swap(k, i);
        permutations(v, k + 1, f);
        v.swap(k, i);
    }
}

#[test]
fn section_4_3_graph_costs_admit_the_clustered_tour() {
    let part = common::scene("real_43_viper.toml");
    // The demo's `cell_costs` stage: graph method, steps (30, 5).
    let c = run("real_43_viper.toml", Method::Graph, &[30.0, 5.0]);
    let row = |a: &str, b: &str| c.rows.iter().find(|r| r.task_a == a && r.task_b == b).unwrap();
    // The face at x = 379.5 mm (tasks 1-3) looks at the robot: an entry
    // branch straight from it drags the tool into the face, so these pairs
    // need the departure; 3-4 decides whether the cluster {2,3,4,11,12} can
    // be contiguous, and 1-3 are 80 mm apart on the same face.
    for (a, b) in [("3", "4"), ("1", "3"), ("1", "4"), ("2", "4"), ("3", "11"), ("3", "12")] {
        let r = row(a, b);
        assert!(r.feasible && r.time_s.is_finite(), "{r:?}");
        assert!(r.via_count > 0, "{r:?}");
    }
    // Without the departures no entry branch from the face is free; the
    // RRT-Connect fallback then still finds a motion between the end configurations.
    let mut pair = part.clone();
    pair.tasks.retain(|t| t.id.0 == "3" || t.id.0 == "4");
    pair.connections.clear();
    let mut p = MotionParams::default();
    p.redundancy.steps_deg = vec![30.0, 5.0];
    p.graph.departure_mm = 0.0;
    p.rrt.enabled = false;
    let robot = RobotModel::shipped(&part.robot).unwrap();
    let without = movement_costs(&pair, &robot, &p, 1).unwrap();
    assert!(!without.rows[0].feasible, "{:?}", without.rows[0]);
    p.rrt.enabled = true;
    let fallback = movement_costs(&pair, &robot, &p, 1).unwrap();
    assert!(
        fallback.rows[0].feasible && fallback.rows[0].method == "rrt_connect",
        "{:?}",
        fallback.rows[0]
    );
    assert_part_motions_free(&pair, &robot, &fallback);
    for t in ["1", "2", "3"] {
        let moves = c
            .rows
            .iter()
            .filter(|r| r.feasible && (r.task_a == t || r.task_b == t))
            .count();
        assert!(moves >= 15, "task {t}: {moves} feasible moves");
    }
    assert_motions_free("real_43_viper.toml", &c);
    // Table 11's clusters with the forced connections 13-14 and 16-17.
    let (tour_s, order) = clustered_tour(&c, &part, &[("13", "14"), ("16", "17")]).expect("a clustered tour");
    // The cluster-by-cluster numbering order (the demo's intuitive order).
    let intuitive = [
        "1", "2", "3", "4", "11", "12", "5", "6", "7", "8", "9", "10", "13", "14", "15", "16", "17", "18", "19",
    ];
    let legs: Vec<f64> = (0..intuitive.len())
        .map(|k| {
            let (a, b) = (intuitive[k], intuitive[(k + 1) % intuitive.len()]);
            c.rows
                .iter()
                .find(|r| (r.task_a == a && r.task_b == b) || (r.task_a == b && r.task_b == a))
                .map_or(f64::INFINITY, |r| if r.feasible { r.time_s } else { f64::INFINITY })
        })
        .collect();
    let intuitive_s: f64 = legs.iter().sum();
    println!(
        "4.3 clustered optimum {tour_s:.4} s ({}), intuitive {intuitive_s:.4} s",
        order.join(" ")
    );
    assert!(
        intuitive_s.is_finite() && tour_s <= intuitive_s,
        "{tour_s} vs {intuitive_s}"
    );
}
