//! `spindle report` as a person would read it: the demo run's page rendered
//! in headless Chromium (no console message at all, every section and chart
//! present and drawn, a screenshot kept as `target/report-test/report.png`),
//! the demo's scene MCAP decoded by `tests/scene_check.py`, a sharded run,
//! and optional tables and diagnostic columns that newer stages add.

mod common;
#[path = "scene_common/mod.rs"]
mod scene_common;

use common::{code, repo, spindle, stderr, write_pipeline};
use polars::prelude::*;
use scene_common::{python_ready, scene_check};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Where the demo run, the page and the screenshot are kept for inspection.
fn artifacts() -> PathBuf {
    let dir = repo().join("target/report-test");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs the demo pipeline into `out` (the demo file with its paths made absolute).
fn run_demo(out: &Path) {
    let demo = repo().join("datasets/demo");
    let text = std::fs::read_to_string(demo.join("pipeline.toml")).unwrap();
    let text = text
        .replace(
            r#"out_dir = "../../out/demo""#,
            &format!("out_dir = {:?}", out.display().to_string()),
        )
        .replace(r#"path = ""#, &format!("path = \"{}/", demo.display()));
    let dir = out.parent().unwrap();
    let pipeline = dir.join("demo-pipeline.toml");
    std::fs::write(&pipeline, text).unwrap();
    // --force: the kept folder's cache would serve results of an earlier build of the same version.
    let run = spindle(&["run", pipeline.to_str().unwrap(), "--quiet", "--force"]);
    assert!(matches!(code(&run), 0 | 2), "demo run: {}", stderr(&run));
}

/// Headless Chromium, or None (a skip line; a failure under CI).
fn chromium() -> Option<PathBuf> {
    let found = ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .find_map(|name| {
            Command::new(name)
                .arg("--version")
                .output()
                .ok()
                .filter(|o| o.status.success())
                .map(|_| PathBuf::from(name))
        });
    if found.is_none() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: chromium is required (apt-get install chromium, see .ci/run)"
        );
        eprintln!("skipped: chromium is not installed, the report was not rendered");
    }
    found
}

/// Runs headless Chromium on the page with `args`; returns stdout, and fails on any console message.
fn render(browser: &Path, page: &Path, args: &[&str]) -> String {
    let profile = tempfile::tempdir().unwrap();
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(args)
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("chromium runs");
    let log = String::from_utf8_lossy(&out.stderr);
    let console: Vec<&str> = log.lines().filter(|l| l.contains(":CONSOLE")).collect();
    assert!(
        console.is_empty(),
        "the page logged to the console:\n{}",
        console.join("\n")
    );
    assert!(out.status.success(), "chromium failed: {log}");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The `data-section` keys of a page, in order, with each section's HTML.
fn sections(html: &str) -> Vec<(String, String)> {
    html.split("<section data-section=\"")
        .skip(1)
        .map(|s| {
            let key = s.split('"').next().unwrap().to_string();
            let body = s.split("</section>").next().unwrap().to_string();
            (key, body)
        })
        .collect()
}

/// Checks that every section has a chart (the errors section of a run
/// without errors says so instead) and every chart draws something.
fn assert_charts_drawn(html: &str) {
    for (key, body) in sections(html) {
        let figures: Vec<&str> = body.split("<figure class=\"chart\"").skip(1).collect();
        let no_errors = key == "errors" && body.contains("No errors");
        assert!(!figures.is_empty() || no_errors, "section {key} has no chart");
        for f in figures {
            let name = f.split('"').nth(1).unwrap_or("?");
            let svg = f.split("</figure>").next().unwrap();
            assert!(svg.contains("<svg"), "chart {name} of {key} has no svg");
            let marks = ["class=\"mark\"", "<path", "<circle", "<polyline", "<polygon"]
                .iter()
                .map(|m| svg.matches(m).count())
                .sum::<usize>();
            assert!(marks > 0, "chart {name} of section {key} draws nothing");
        }
    }
}

#[test]
fn demo_report_renders_every_section_in_chromium() {
    let dir = artifacts();
    let out = dir.join("demo");
    run_demo(&out);
    let page = dir.join("report.html");
    let r = spindle(&["report", out.to_str().unwrap(), "--out", page.to_str().unwrap()]);
    assert_eq!(code(&r), 0, "{}", stderr(&r));
    let html = std::fs::read_to_string(&page).unwrap();
    let again = dir.join("again.html");
    let r = spindle(&["report", out.to_str().unwrap(), "--out", again.to_str().unwrap()]);
    assert_eq!(code(&r), 0, "{}", stderr(&r));
    assert!(
        std::fs::read_to_string(&again).unwrap() == html,
        "the same run gives the same page"
    );
    // Self-contained: nothing to fetch (the SVG namespace is a name, not a fetch).
    for needle in ["<link", " src=", "@import", "https://", "url(http"] {
        assert!(
            !html.contains(needle),
            "the page refers to an outside resource: {needle}"
        );
    }
    let keys: Vec<String> = sections(&html).into_iter().map(|s| s.0).collect();
    for want in [
        "catalog-catalog_tour_summary",
        "parts-catalog_tour_summary",
        "catalog-cell_tour_summary",
        "parts-cell_tour_summary",
        "feasibility-costs",
        "feasibility-cell_costs",
        "feasibility-compliant_costs",
        "cycles-cycles",
        "modal-modes",
        "stiffness-stiffness",
        "compliance-compliance",
        "underactuated-natural_frequencies",
        "run",
        "errors",
    ] {
        assert!(keys.iter().any(|k| k == want), "section {want} missing; have {keys:?}");
    }
    for chart in [
        "cycle-time-distribution",
        "most-improved",
        "cost-matrix",
        "tour-top",
        "tour-side",
        "leg-times",
        "via-points",
        "feasible-ratio",
        "stabilization",
        "frf-fit",
        "frf-measured",
        "coherence",
        "joint-stiffness",
        "deflection",
        "mozzi-axes",
        "natural-frequencies",
        "stage-times",
    ] {
        assert!(
            html.contains(&format!("data-chart=\"{chart}\"")),
            "chart {chart} missing"
        );
    }
    assert_charts_drawn(&html);

    let Some(browser) = chromium() else { return };
    let dom = render(&browser, &page, &["--dump-dom"]);
    assert_eq!(
        sections(&dom).into_iter().map(|s| s.0).collect::<Vec<_>>(),
        keys,
        "the browser's DOM has the page's sections"
    );
    assert_eq!(
        dom.matches("<figure class=\"chart\"").count(),
        html.matches("<figure class=\"chart\"").count(),
        "every chart parsed"
    );
    assert_charts_drawn(&dom);
    let shot = dir.join("report.png");
    let _ = std::fs::remove_file(&shot);
    render(
        &browser,
        &page,
        &["--window-size=1280,2400", &format!("--screenshot={}", shot.display())],
    );
    let png = std::fs::read(&shot).expect("screenshot written");
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 20_000,
        "screenshot of {} bytes",
        png.len()
    );
    eprintln!(
        "report: {} ({} KB), screenshot {}",
        page.display(),
        html.len() / 1024,
        shot.display()
    );

    if python_ready() {
        let scenes = out.join("cell_cycle/cycle");
        let part = repo().join("datasets/scenes/real_43_viper.toml");
        let mut files: Vec<PathBuf> = std::fs::read_dir(&scenes)
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .collect();
        files.sort();
        assert!(!files.is_empty(), "no scene files in {}", scenes.display());
        for f in files {
            scene_check(&f, &["--part", part.to_str().unwrap()]);
        }
    }
}

#[test]
fn sharded_run_reads_back_as_one_report() {
    let dir = tempfile::tempdir().unwrap();
    let demo = repo().join("datasets/demo");
    let pipeline = write_pipeline(
        dir.path(),
        &format!(
            r#"[pipeline]
name = "sharded"
out_dir = "out"
[sources]
task_costs = {{ path = "{0}/task_costs.csv" }}
sequence_constraints = {{ path = "{0}/sequence_constraints.csv" }}
[[stage]]
id = "order"
kind = "sequence"
inputs = {{ task_costs = "task_costs", constraints = "sequence_constraints" }}
"#,
            demo.display()
        ),
    );
    for shard in ["0/2", "1/2"] {
        let out = spindle(&["run", pipeline.to_str().unwrap(), "--shard", shard, "--quiet"]);
        assert_eq!(code(&out), 0, "{}", stderr(&out));
    }
    let out_dir = dir.path().join("out");
    let r = spindle(&["report", out_dir.to_str().unwrap()]);
    assert_eq!(code(&r), 0, "{}", stderr(&r));
    let html = std::fs::read_to_string(out_dir.join("report.html")).unwrap();
    let single = spindle(&[
        "query",
        out_dir.to_str().unwrap(),
        "SELECT DISTINCT part FROM tour_summary",
    ]);
    let parts = common::stdout(&single);
    let cycle = sections(&html)
        .into_iter()
        .find(|s| s.0 == "catalog-tour_summary")
        .expect("catalog section of the sharded summary")
        .1;
    assert!(
        cycle.contains("<dt>parts</dt><dd>3</dd>"),
        "all shards' parts counted: {parts}"
    );
    assert!(html.contains("manifest-shard-0-of-2.json, manifest-shard-1-of-2.json"));
    assert!(html.contains("<dt>shards</dt><dd>0/2, 1/2</dd>"));
    assert_charts_drawn(&html);
}

fn write(df: &mut DataFrame, path: &Path) {
    let file = std::fs::File::create(path).unwrap();
    ParquetWriter::new(file).finish(df).unwrap();
}

#[test]
fn optional_tables_and_diagnostic_columns_appear_when_present() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path();
    // Tables as a newer stage might write them: no manifest, extra columns, new tables.
    write(
        &mut df!(
            "part" => ["p1", "p1", "p1"],
            "task_a" => ["a", "a", "b"],
            "task_b" => ["b", "c", "c"],
            "time_s" => [Some(0.5), None, None],
            "via_count" => [0i64, 0, 0],
            "feasible" => [true, false, false],
            "reason" => [None, Some("collision"), Some("collision")],
            "blocked_body" => [None, Some("fixture/post"), Some("workpiece/block")],
        )
        .unwrap(),
        &out.join("costs.parquet"),
    );
    write(
        &mut df!(
            "part" => ["p1", "p1", "p1"],
            "task" => ["a", "b", "c"],
            "reachable" => [true, true, false],
            "feasible_thetas" => [12i64, 3, 0],
            "thetas_tried" => [12i64, 12, 12],
            "reason" => [None, None, Some("all IK solutions collide")],
            "penetration_mm" => [None, None, Some(2.5)],
        )
        .unwrap(),
        &out.join("task_reach.parquet"),
    );
    write(
        &mut df!(
            "recording" => ["r1"; 2],
            "mode" => [1i64, 2],
            "freq_hz" => [40.0, 60.0],
            "zeta" => [0.02, 0.03],
            "stability" => ["stable"; 2],
            "stable_orders" => [5i64, 4],
            "fit_error" => [0.01, 0.02],
        )
        .unwrap(),
        &out.join("modes.parquet"),
    );
    write(
        &mut df!(
            "recording" => ["r1"; 4],
            "mode_a" => [1i64, 1, 2, 2],
            "mode_b" => [1i64, 2, 1, 2],
            "mac" => [1.0, 0.1, 0.1, 1.0],
        )
        .unwrap(),
        &out.join("mac.parquet"),
    );
    write(
        &mut df!(
            "recording" => ["r1"; 3],
            "cluster" => [1i64, 2, 3],
            "freq_hz" => [40.0, 60.0, 61.0],
            "kept" => [true, true, false],
            "why" => ["", "", "weak in every channel"],
        )
        .unwrap(),
        &out.join("pole_clusters.parquet"),
    );
    let page = out.join("r.html");
    let r = spindle(&["report", out.to_str().unwrap(), "--out", page.to_str().unwrap()]);
    assert_eq!(code(&r), 0, "{}", stderr(&r));
    let html = std::fs::read_to_string(&page).unwrap();
    for needle in [
        "data-table=\"by-blocked_body\"",
        "fixture/post",
        "data-table=\"by-penetration_mm\"",
        "all IK solutions collide",
        "data-chart=\"mac\"",
        "data-table=\"pole-clusters\"",
        "weak in every channel",
    ] {
        assert!(html.contains(needle), "{needle} missing from the report");
    }
    // No manifest, no errors table: those sections are left out, not failed.
    let keys: Vec<String> = sections(&html).into_iter().map(|s| s.0).collect();
    assert_eq!(keys, ["feasibility-costs", "modal-modes"]);
}

/// The table `name` of a page: its header cells and body rows as text.
fn table_of(html: &str, name: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let t = html
        .split(&format!("<table data-table=\"{name}\">"))
        .nth(1)
        .unwrap_or_else(|| panic!("table {name} missing"))
        .split("</table>")
        .next()
        .unwrap();
    let cells = |row: &str, tag: &str| -> Vec<String> {
        row.split(&format!("<{tag}"))
            .skip(1)
            .map(|c| {
                c.split_once('>')
                    .unwrap()
                    .1
                    .split(&format!("</{tag}>"))
                    .next()
                    .unwrap()
                    .to_string()
            })
            .collect()
    };
    let header = cells(
        t.split("<thead>").nth(1).unwrap().split("</thead>").next().unwrap(),
        "th",
    );
    let rows = t
        .split("<tbody>")
        .nth(1)
        .unwrap()
        .split("<tr>")
        .skip(1)
        .map(|r| cells(r, "td"))
        .collect();
    (header, rows)
}

#[test]
fn contact_diagnostics_are_grouped_by_body_obstacle_and_depth() {
    let out = artifacts().join("contacts");
    std::fs::create_dir_all(&out).unwrap();
    write(
        &mut df!(
            "part" => ["p1", "p1", "p1", "p2"],
            "task_a" => ["a", "a", "b", "a"],
            "task_b" => ["b", "c", "c", "b"],
            "time_s" => [Some(0.5), None, None, None],
            "via_count" => [0i64, 0, 0, 0],
            "feasible" => [true, false, false, false],
            "reason" => [None, Some("collision"), Some("collision"), Some("no route")],
            "blocked_body" => [None, Some("link5"), Some("link5"), None],
            "blocked_obstacle" => [None, Some("workpiece/block"), Some("workpiece/block"), None],
        )
        .unwrap(),
        &out.join("costs.parquet"),
    );
    write(
        &mut df!(
            "part" => ["p1", "p1", "p1", "p2", "p2"],
            "task" => ["a", "b", "c", "a", "b"],
            "reachable" => [true, true, false, false, false],
            "feasible_thetas" => [12i64, 3, 0, 0, 0],
            "thetas_tried" => [12i64, 12, 12, 12, 12],
            "reason" => [None, None, Some("all IK solutions collide"), Some("all IK solutions collide"), Some("out of reach")],
            "task_duration_s" => [0.0; 5],
            "contact_body" => [None, None, Some("spindle body"), Some("spindle body"), None],
            "contact_obstacle" => [None, None, Some("fixture/clamp"), Some("fixture/clamp"), None],
            "penetration_mm" => [None, None, Some(7.5), Some(-0.4), None],
        )
        .unwrap(),
        &out.join("task_reach.parquet"),
    );
    let page = out.join("report.html");
    let r = spindle(&["report", out.to_str().unwrap(), "--out", page.to_str().unwrap()]);
    assert_eq!(code(&r), 0, "{}", stderr(&r));
    let html = std::fs::read_to_string(&page).unwrap();
    // Infeasible pairs: by body, by obstacle, by the two together, and listed with them.
    assert_eq!(
        table_of(&html, "by-blocked_body").1,
        [["link5", "2", "1"], ["(none)", "1", "1"]]
    );
    assert_eq!(
        table_of(&html, "contacts-pairs"),
        (
            vec![
                "blocked_body".into(),
                "blocked_obstacle".into(),
                "pairs".into(),
                "parts".into()
            ],
            vec![vec!["link5".into(), "workpiece/block".into(), "2".into(), "1".into()]]
        )
    );
    let (header, rows) = table_of(&html, "infeasible-pairs");
    assert_eq!(
        header,
        ["part", "task_a", "task_b", "reason", "blocked_body", "blocked_obstacle"]
    );
    assert_eq!(rows.len(), 3);
    // Unreachable tasks: the contact with its depths, depth bands shallow first, deepest listed first.
    let (header, rows) = table_of(&html, "contacts-tasks");
    assert_eq!(header[4..], ["max penetration [mm]", "median penetration [mm]"]);
    assert_eq!(rows[0][..4], ["spindle body", "fixture/clamp", "2", "2"]);
    assert_eq!(
        table_of(&html, "by-penetration_mm").1,
        [["clear, inside the safety margin", "1", "1"], ["5 to 20 mm", "1", "1"]]
    );
    let (header, rows) = table_of(&html, "unreachable-tasks");
    assert_eq!(header.last().map(String::as_str), Some("penetration_mm"));
    assert_eq!(
        rows.iter().map(|r| format!("{}/{}", r[0], r[1])).collect::<Vec<_>>(),
        ["p1/c", "p2/a", "p2/b"],
        "deepest contact first, then clear ones, then tasks without a contact"
    );
    assert_charts_drawn(&html);
    if let Some(browser) = chromium() {
        render(&browser, &page, &["--dump-dom"]);
    }
}

#[test]
fn bad_out_dir_is_one_error_line() {
    let r = spindle(&["report", "/nonexistent/run"]);
    assert_eq!(code(&r), 1);
    let err = stderr(&r);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("/nonexistent/run: not a folder"), "{err}");
}

/// Writes the tables of a sequenced catalog of `parts` parts x `tasks` tasks
/// (costs, task_reach, tours, tour_summary) as a run would, with values from
/// a fixed-seed generator: the report's input at catalog scale.
fn synthetic_catalog(out: &Path, parts: usize, tasks: usize) {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let task = |k: usize| format!("t{k:02}");
    let (mut cp, mut ca, mut cb, mut ct, mut cv, mut cf, mut cr) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    let (mut rp, mut rt, mut rr, mut rf, mut rn, mut rreason) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    let (mut tp, mut tpos, mut tt, mut tleg, mut ttask) = (vec![], vec![], vec![], vec![], vec![]);
    let (mut sp, mut sc, mut sref, mut sn, mut sopt) = (vec![], vec![], vec![], vec![], vec![]);
    for p in 0..parts {
        let part = format!("part{p:05}");
        for a in 0..tasks {
            let reachable = next() > 0.01;
            rp.push(part.clone());
            rt.push(task(a));
            rr.push(reachable);
            rf.push(if reachable { 1 + (next() * 11.0) as i64 } else { 0 });
            rn.push(12i64);
            rreason.push((!reachable).then_some("all IK solutions over theta collide"));
            for b in a + 1..tasks {
                let feasible = next() > 0.03;
                cp.push(part.clone());
                ca.push(task(a));
                cb.push(task(b));
                ct.push(feasible.then(|| 0.1 + next()));
                cv.push((next() * 3.0) as i64);
                cf.push(feasible);
                cr.push((!feasible).then_some(if next() > 0.5 { "collision" } else { "no route" }));
            }
        }
        let mut cycle = 0.0;
        for k in 0..tasks {
            let leg = 0.1 + next();
            cycle += leg + 0.2;
            tp.push(part.clone());
            tpos.push(k as i64);
            tt.push(task(k));
            tleg.push(leg);
            ttask.push(0.2);
        }
        sp.push(part);
        sc.push(cycle);
        sref.push(cycle * (1.0 + 0.3 * next()));
        sn.push(tasks as i64);
        sopt.push(true);
    }
    write(
        &mut df!("part" => cp, "task_a" => ca, "task_b" => cb, "time_s" => ct, "via_count" => cv, "feasible" => cf, "reason" => cr)
            .unwrap(),
        &out.join("costs.parquet"),
    );
    write(
        &mut df!("part" => rp, "task" => rt, "reachable" => rr, "feasible_thetas" => rf, "thetas_tried" => rn, "reason" => rreason)
            .unwrap(),
        &out.join("task_reach.parquet"),
    );
    write(
        &mut df!("part" => tp, "position" => tpos, "task" => tt, "leg_time_s" => tleg, "task_time_s" => ttask).unwrap(),
        &out.join("tours.parquet"),
    );
    let n = sp.len();
    write(
        &mut df!(
            "part" => sp,
            "cycle_time_s" => sc.clone(),
            "motion_time_s" => sc,
            "task_time_s" => vec![0.2 * tasks as f64; n],
            "lower_bound_s" => vec![0.0; n],
            "gap" => vec![0.0; n],
            "optimal" => sopt,
            "method" => vec!["exact"; n],
            "n_tasks" => sn,
            "dropped_tasks" => vec![0i64; n],
            "reference_cycle_time_s" => sref,
        )
        .unwrap(),
        &out.join("tour_summary.parquet"),
    );
}

/// The report of a generated catalog output, for the speed and size figures:
/// `SPINDLE_REPORT_PARTS=1000 cargo test --release -p spindle --test report -- --ignored --nocapture`
/// (default 1,000 parts x 20 tasks; the output is kept in target/report-test/catalog-N).
#[test]
#[ignore]
fn large_catalog_report() {
    let parts: usize = std::env::var("SPINDLE_REPORT_PARTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000);
    let out = artifacts().join(format!("catalog-{parts}"));
    std::fs::create_dir_all(&out).unwrap();
    synthetic_catalog(&out, parts, 20);
    let t0 = std::time::Instant::now();
    let r = spindle(&["report", out.to_str().unwrap()]);
    let seconds = t0.elapsed().as_secs_f64();
    assert_eq!(code(&r), 0, "{}", stderr(&r));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let keys: Vec<String> = sections(&html).into_iter().map(|s| s.0).collect();
    assert_eq!(
        keys,
        ["catalog-tour_summary", "parts-tour_summary", "feasibility-costs"]
    );
    let detail = html.matches("<details class=\"part\"").count();
    assert!(
        (8..=24).contains(&detail),
        "8 slowest, 8 least feasible, 8 sampled (overlapping): {detail}"
    );
    assert_charts_drawn(&html);
    eprintln!(
        "report of {parts} parts x 20 tasks: {seconds:.2} s (spindle report, wall), page {} KB",
        html.len() / 1024
    );
}
