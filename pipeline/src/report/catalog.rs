//! Catalog sections: cycle times over parts, the slowest and most improved
//! parts, feasibility of pairs and tasks with their reasons, per-part detail
//! (cost matrix, tour over the task positions, leg times, via points) and
//! the assembled cycles with their scene files.

use super::html::{self, anchor, esc, figure};
use super::svg::{self, num};
use super::{ident, in_list, nums, strs, text_rows, Run, Section, TableInfo};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;

/// Parts shown in full when a catalog has at most this many; above it, the
/// worst and a sample, [`PER_GROUP`] each.
const ALL_PARTS_UP_TO: usize = 24;
const PER_GROUP: usize = 8;
/// The search box appears above this many part sections.
const SEARCH_FROM: usize = 6;

pub(super) fn sections(run: &Run) -> Result<Vec<Section>, String> {
    let mut out = Vec::new();
    let costs = run.of_schema("costs");
    for summary in run.of_schema("tour_summary") {
        let tours = run.sibling(&summary.stem, "tours");
        let paired = pair_costs(run, summary, &costs)?;
        out.push(cycle_section(run, summary)?);
        if let Some(tours) = tours {
            out.push(parts_section(run, summary, tours, paired)?);
        }
    }
    for c in &costs {
        out.push(feasibility_section(run, c)?);
    }
    for cycles in run.of_schema("cycles") {
        out.push(cycles_section(run, cycles)?);
    }
    Ok(out)
}

fn distinct_parts(run: &Run, table: &TableInfo) -> Result<BTreeSet<String>, String> {
    let df = run.query(&format!("SELECT DISTINCT part FROM {}", ident(&table.stem)))?;
    Ok(strs(&df, "part")?.into_iter().collect())
}

/// The cost table sequenced by a tour summary: the one of the stage the
/// pipeline file wires to it, else the one sharing most parts with it.
fn pair_costs<'a>(run: &Run, summary: &TableInfo, costs: &[&'a TableInfo]) -> Result<Option<&'a TableInfo>, String> {
    if let Some(inputs) = run.stage_of(&summary.stem).and_then(|s| run.declared_inputs(&s.id)) {
        return Ok(inputs.get("costs").and_then(|source| {
            costs
                .iter()
                .copied()
                .find(|c| run.stage_of(&c.stem).is_some_and(|s| &s.id == source))
        }));
    }
    let parts = distinct_parts(run, summary)?;
    let mut best: Option<(usize, &TableInfo)> = None;
    for c in costs {
        let shared = distinct_parts(run, c)?.intersection(&parts).count();
        if shared > 0 && best.is_none_or(|b| shared > b.0) {
            best = Some((shared, c));
        }
    }
    Ok(best.map(|b| b.1))
}

fn stage_note(run: &Run, stem: &str) -> String {
    match run.stage_of(stem) {
        Some(s) => format!(" (stage {}, {})", s.id, s.kind),
        None => String::new(),
    }
}

fn cycle_section(run: &Run, summary: &TableInfo) -> Result<Section, String> {
    let t = ident(&summary.stem);
    let mut body = String::new();
    let all = run.query(&format!(
        "SELECT part, cycle_time_s FROM {t} WHERE cycle_time_s IS NOT NULL ORDER BY part"
    ))?;
    let times: Vec<f64> = nums(&all, "cycle_time_s")?.into_iter().flatten().collect();
    let stats = run.query(&format!(
        "SELECT count(*) AS parts, sum(CASE WHEN optimal THEN 1 ELSE 0 END) AS proven, sum(dropped_tasks) AS dropped, sum(n_tasks) AS tasks FROM {t}"
    ))?;
    let stat = |c: &str| nums(&stats, c).map(|v| v.first().copied().flatten().unwrap_or(0.0));
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied();
    let _ = write!(
        body,
        r#"<dl class="facts"><dt>parts</dt><dd>{}</dd><dt>sequenced</dt><dd>{}</dd><dt>proven optimal</dt><dd>{}</dd><dt>tasks</dt><dd>{}</dd><dt>dropped tasks</dt><dd>{}</dd><dt>cycle time: median / max</dt><dd>{} / {} s</dd></dl>"#,
        stat("parts")?,
        times.len(),
        stat("proven")?,
        stat("tasks")?,
        stat("dropped")?,
        median.map_or("-".into(), num),
        sorted.last().copied().map_or("-".into(), num),
    );
    body.push_str(r#"<div class="charts">"#);
    if times.len() > ALL_PARTS_UP_TO {
        body.push_str(&figure(
            "cycle-time-distribution",
            "cycle time over parts",
            &svg::histogram(&times, 30, "cycle time [s]"),
        ));
    } else {
        let parts = strs(&all, "part")?;
        body.push_str(&figure(
            "cycle-time-distribution",
            "cycle time per part",
            &svg::bars(&parts, &[("cycle time [s]", times.clone())], "cycle time [s]"),
        ));
    }
    let improved = run.query(&format!(
        "SELECT part, cycle_time_s, reference_cycle_time_s, (reference_cycle_time_s - cycle_time_s) / reference_cycle_time_s * 100.0 AS improvement_pct FROM {t} WHERE reference_cycle_time_s IS NOT NULL AND reference_cycle_time_s > 0 AND cycle_time_s IS NOT NULL ORDER BY improvement_pct DESC, part LIMIT 10"
    ))?;
    if improved.height() > 0 {
        let parts = strs(&improved, "part")?;
        let pct: Vec<f64> = nums(&improved, "improvement_pct")?
            .into_iter()
            .map(|v| v.unwrap_or(0.0))
            .collect();
        body.push_str(&figure(
            "most-improved",
            "most improved against the reference order [%]",
            &svg::bars(&parts, &[("improvement [%]", pct)], "improvement [%]"),
        ));
    }
    body.push_str("</div>");
    let slowest = run.query(&format!(
        "SELECT part, cycle_time_s, motion_time_s, task_time_s, reference_cycle_time_s, gap, optimal, method, n_tasks, dropped_tasks FROM {t} WHERE cycle_time_s IS NOT NULL ORDER BY cycle_time_s DESC, part LIMIT 10"
    ))?;
    body.push_str("<h3>Slowest parts</h3>");
    body.push_str(&part_table(&slowest, "slowest-parts")?);
    body.push_str("<h3>Most improved against the reference order</h3>");
    if improved.height() > 0 {
        body.push_str(&part_table(&improved, "most-improved")?);
    } else {
        body.push_str(r#"<p class="note">No reference order was evaluated in this stage.</p>"#);
    }
    Ok(Section {
        key: format!("catalog-{}", summary.stem),
        title: format!("Catalog: {}{}", summary.stem, stage_note(run, &summary.stem)),
        body,
    })
}

/// A table whose first column is a part id, linked to its detail section.
fn part_table(df: &polars::prelude::DataFrame, name: &str) -> Result<String, String> {
    let (header, mut rows) = text_rows(df)?;
    let parts = strs(df, "part")?;
    for (row, part) in rows.iter_mut().zip(&parts) {
        row[0] = format!(r##"<a href="#{}">{}</a>"##, anchor("part", part), esc(part));
    }
    let numeric: Vec<bool> = header
        .iter()
        .map(|h| h.ends_with("_s") || h.ends_with("_pct") || h == "gap")
        .collect();
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    Ok(html::table(name, &header, &rows, &numeric, 50))
}

fn feasibility_section(run: &Run, costs: &TableInfo) -> Result<Section, String> {
    let c = ident(&costs.stem);
    let mut body = String::new();
    let per_part = run.query(&format!(
        "SELECT part, count(*) AS pairs, sum(CASE WHEN feasible THEN 1 ELSE 0 END) AS feasible_pairs FROM {c} GROUP BY part ORDER BY part"
    ))?;
    let parts = strs(&per_part, "part")?;
    let pairs = nums(&per_part, "pairs")?;
    let ok = nums(&per_part, "feasible_pairs")?;
    let ratio: Vec<f64> = pairs
        .iter()
        .zip(&ok)
        .map(|(n, k)| match (n, k) {
            (Some(n), Some(k)) if *n > 0.0 => k / n,
            _ => 0.0,
        })
        .collect();
    let (total, feasible): (f64, f64) = (pairs.iter().flatten().sum(), ok.iter().flatten().sum());
    let _ = write!(
        body,
        r#"<dl class="facts"><dt>parts</dt><dd>{}</dd><dt>pairs</dt><dd>{total}</dd><dt>feasible pairs</dt><dd>{feasible} ({:.1} %)</dd></dl>"#,
        parts.len(),
        if total > 0.0 { 100.0 * feasible / total } else { 0.0 }
    );
    body.push_str(r#"<div class="charts">"#);
    if parts.len() > ALL_PARTS_UP_TO {
        body.push_str(&figure(
            "feasible-ratio",
            "feasible-pair ratio over parts",
            &svg::histogram(&ratio, 20, "feasible pairs / pairs"),
        ));
    } else {
        body.push_str(&figure(
            "feasible-ratio",
            "feasible-pair ratio per part",
            &svg::bars(&parts, &[("feasible ratio", ratio.clone())], "feasible pairs / pairs"),
        ));
    }
    let via = run.query(&format!(
        "SELECT via_count, count(*) AS pairs FROM {c} WHERE feasible GROUP BY via_count ORDER BY via_count"
    ))?;
    if via.height() > 0 {
        let labels = strs(&via, "via_count")?;
        let counts: Vec<f64> = nums(&via, "pairs")?.into_iter().map(|v| v.unwrap_or(0.0)).collect();
        body.push_str(&figure(
            "via-point-counts",
            "feasible pairs by number of via points",
            &svg::bars(&labels, &[("pairs", counts)], "pairs"),
        ));
    }
    body.push_str("</div>");
    let mut worst: Vec<(f64, &String)> = ratio.iter().copied().zip(&parts).filter(|(r, _)| *r < 1.0).collect();
    worst.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(b.1)));
    if !worst.is_empty() {
        body.push_str("<h3>Parts with infeasible pairs (lowest ratio first)</h3>");
        let rows: Vec<Vec<String>> = worst
            .iter()
            .take(20)
            .map(|(r, p)| vec![esc(p), format!("{:.3}", r)])
            .collect();
        body.push_str(&html::table(
            "lowest-feasible-ratio",
            &["part", "feasible ratio"],
            &rows,
            &[false, true],
            20,
        ));
    }
    body.push_str(&super::diagnostics::infeasible(run, costs)?);
    Ok(Section {
        key: format!("feasibility-{}", costs.stem),
        title: format!("Feasibility: {}{}", costs.stem, stage_note(run, &costs.stem)),
        body,
    })
}

/// Parts shown in detail: all of a small catalog, else the slowest, the least
/// feasible and a sample by hash (stable as parts are added).
fn detail_parts(times: &[(String, Option<f64>)], ratio: &BTreeMap<String, f64>) -> Vec<String> {
    if times.len() <= ALL_PARTS_UP_TO {
        return times.iter().map(|t| t.0.clone()).collect();
    }
    let mut chosen: Vec<String> = Vec::new();
    let mut add = |p: &String| {
        if !chosen.contains(p) {
            chosen.push(p.clone());
        }
    };
    let mut slow: Vec<&(String, Option<f64>)> = times.iter().filter(|t| t.1.is_some()).collect();
    slow.sort_by(|a, b| b.1.unwrap_or(0.0).total_cmp(&a.1.unwrap_or(0.0)).then(a.0.cmp(&b.0)));
    slow.iter().take(PER_GROUP).for_each(|t| add(&t.0));
    let mut low: Vec<(&String, &f64)> = ratio.iter().filter(|r| *r.1 < 1.0).collect();
    low.sort_by(|a, b| a.1.total_cmp(b.1).then(a.0.cmp(b.0)));
    low.iter().take(PER_GROUP).for_each(|r| add(r.0));
    let mut sample: Vec<(blake3::Hash, &String)> = times.iter().map(|t| (blake3::hash(t.0.as_bytes()), &t.0)).collect();
    sample.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
    sample.iter().take(PER_GROUP).for_each(|s| add(s.1));
    chosen
}

/// One cost-matrix cell: (time, via points, feasible).
type PairCell = (Option<f64>, Option<f64>, bool);

/// One tour: (position, task, leg time, task time) in position order.
type TourRows = Vec<(i64, String, Option<f64>, Option<f64>)>;

fn parts_section(
    run: &Run,
    summary: &TableInfo,
    tours: &TableInfo,
    costs: Option<&TableInfo>,
) -> Result<Section, String> {
    let all = run.query(&format!(
        "SELECT part, cycle_time_s FROM {} ORDER BY part",
        ident(&summary.stem)
    ))?;
    let times: Vec<(String, Option<f64>)> = strs(&all, "part")?
        .into_iter()
        .zip(nums(&all, "cycle_time_s")?)
        .collect();
    let mut ratio = BTreeMap::new();
    if let Some(c) = costs {
        let df = run.query(&format!(
            "SELECT part, avg(CASE WHEN feasible THEN 1.0 ELSE 0.0 END) AS ratio FROM {} GROUP BY part",
            ident(&c.stem)
        ))?;
        for (p, r) in strs(&df, "part")?.into_iter().zip(nums(&df, "ratio")?) {
            ratio.insert(p, r.unwrap_or(0.0));
        }
    }
    let chosen = detail_parts(&times, &ratio);
    let mut tour_rows: BTreeMap<String, TourRows> = BTreeMap::new();
    if !chosen.is_empty() {
        let df = run.query(&format!(
            "SELECT part, position, task, leg_time_s, task_time_s FROM {} WHERE part IN {} ORDER BY part, position",
            ident(&tours.stem),
            in_list(&chosen)
        ))?;
        let (p, pos, task, leg, in_task) = (
            strs(&df, "part")?,
            nums(&df, "position")?,
            strs(&df, "task")?,
            nums(&df, "leg_time_s")?,
            nums(&df, "task_time_s")?,
        );
        for i in 0..df.height() {
            tour_rows.entry(p[i].clone()).or_default().push((
                pos[i].unwrap_or(0.0) as i64,
                task[i].clone(),
                leg[i],
                in_task[i],
            ));
        }
    }
    let pair_rows = match costs {
        Some(c) if !chosen.is_empty() => pairs_of(run, c, &chosen)?,
        _ => BTreeMap::new(),
    };
    let positions = super::facts::task_positions(run, &chosen)?;
    let mut body = String::new();
    if times.len() > chosen.len() {
        let _ = write!(
            body,
            r#"<p class="note">{} of {} parts in detail: the {PER_GROUP} slowest, the {PER_GROUP} with the lowest feasible-pair ratio and {PER_GROUP} sampled by id hash.</p>"#,
            chosen.len(),
            times.len()
        );
    }
    if chosen.len() > SEARCH_FROM {
        body.push_str(r#"<p><input id="part-search" type="search" placeholder="search parts"> <span id="part-search-count" class="note"></span></p>"#);
    }
    for part in &chosen {
        let tour = tour_rows.get(part).cloned().unwrap_or_default();
        body.push_str(&part_detail(
            part,
            &tour,
            pair_rows.get(part),
            positions.get(part),
            costs.map(|c| c.stem.as_str()),
        ));
    }
    Ok(Section {
        key: format!("parts-{}", summary.stem),
        title: format!("Parts: {}", tours.stem),
        body,
    })
}

/// One pair of a part's cost table: (task a, task b, time, via points, feasible).
type PairRow = (String, String, Option<f64>, Option<f64>, bool);

fn pairs_of(run: &Run, costs: &TableInfo, parts: &[String]) -> Result<BTreeMap<String, Vec<PairRow>>, String> {
    let df = run.query(&format!(
        "SELECT part, task_a, task_b, time_s, via_count, feasible FROM {} WHERE part IN {} ORDER BY part, task_a, task_b",
        ident(&costs.stem),
        in_list(parts)
    ))?;
    let (p, a, b, t, v, f) = (
        strs(&df, "part")?,
        strs(&df, "task_a")?,
        strs(&df, "task_b")?,
        nums(&df, "time_s")?,
        nums(&df, "via_count")?,
        strs(&df, "feasible")?,
    );
    let mut out: BTreeMap<String, Vec<PairRow>> = BTreeMap::new();
    for i in 0..df.height() {
        out.entry(p[i].clone())
            .or_default()
            .push((a[i].clone(), b[i].clone(), t[i], v[i], f[i] == "true"));
    }
    Ok(out)
}

fn part_detail(
    part: &str,
    tour: &TourRows,
    pairs: Option<&Vec<PairRow>>,
    positions: Option<&BTreeMap<String, [f64; 3]>>,
    costs_stem: Option<&str>,
) -> String {
    let mut out = format!(
        r#"<details class="part" data-part="{}" id="{}" open><summary>{}</summary><div class="charts">"#,
        esc(part),
        anchor("part", part),
        esc(part)
    );
    let order: Vec<String> = tour.iter().map(|t| t.1.clone()).collect();
    // Position 0 carries the closing leg of a closed tour.
    let closed = tour.first().and_then(|t| t.2).is_some_and(|l| l > 0.0) && tour.len() > 1;
    let mut pair_of: BTreeMap<(String, String), PairCell> = BTreeMap::new();
    if let Some(pairs) = pairs {
        let mut tasks: Vec<String> = order.clone();
        for (a, b, t, v, f) in pairs {
            pair_of.insert((a.clone(), b.clone()), (*t, *v, *f));
            pair_of.insert((b.clone(), a.clone()), (*t, *v, *f));
            for x in [a, b] {
                if !tasks.contains(x) {
                    tasks.push(x.clone());
                }
            }
        }
        let matrix: Vec<Vec<Option<f64>>> = tasks
            .iter()
            .map(|a| {
                tasks
                    .iter()
                    .map(|b| {
                        pair_of
                            .get(&(a.clone(), b.clone()))
                            .and_then(|p| if p.2 { p.0 } else { None })
                    })
                    .collect()
            })
            .collect();
        out.push_str(&figure(
            "cost-matrix",
            &format!(
                "movement time between tasks (tour order; grey: infeasible) from {}",
                costs_stem.unwrap_or("")
            ),
            &svg::heatmap(&tasks, &tasks, &matrix, "time [s]"),
        ));
    }
    if let Some(pos) = positions {
        let known: Vec<usize> = (0..order.len()).filter(|&i| pos.contains_key(&order[i])).collect();
        if !known.is_empty() {
            let view = |a: usize, b: usize| -> Vec<(f64, f64, String)> {
                known
                    .iter()
                    .map(|&i| {
                        let p = pos[&order[i]];
                        (p[a], p[b], order[i].clone())
                    })
                    .collect()
            };
            let idx: Vec<usize> = (0..known.len()).collect();
            let whole = known.len() == order.len();
            out.push_str(&figure(
                "tour-top",
                "tour over the task positions, top view (red: first task)",
                &svg::tour(&view(0, 1), &idx, closed && whole, "x [mm]", "y [mm]"),
            ));
            out.push_str(&figure(
                "tour-side",
                "tour over the task positions, side view",
                &svg::tour(&view(0, 2), &idx, closed && whole, "x [mm]", "z [mm]"),
            ));
        }
    }
    if !tour.is_empty() {
        let labels: Vec<String> = tour.iter().map(|t| t.1.clone()).collect();
        let legs: Vec<f64> = tour.iter().map(|t| t.2.unwrap_or(f64::NAN)).collect();
        let in_task: Vec<f64> = tour.iter().map(|t| t.3.unwrap_or(f64::NAN)).collect();
        out.push_str(&figure(
            "leg-times",
            "leg time reaching each task and time in the task, in tour order",
            &svg::bars(&labels, &[("leg [s]", legs), ("task [s]", in_task)], "time [s]"),
        ));
    }
    if !pair_of.is_empty() && order.len() > 1 {
        let mut legs: Vec<(String, String)> = order.windows(2).map(|w| (w[0].clone(), w[1].clone())).collect();
        if closed {
            legs.push((order[order.len() - 1].clone(), order[0].clone()));
        }
        let labels: Vec<String> = legs.iter().map(|(a, b)| format!("{a}-{b}")).collect();
        let via: Vec<f64> = legs
            .iter()
            .map(|l| pair_of.get(l).and_then(|p| p.1).unwrap_or(f64::NAN))
            .collect();
        out.push_str(&figure(
            "via-points",
            "via points of each leg's motion",
            &svg::bars(&labels, &[("via points", via)], "via points"),
        ));
    }
    out.push_str("</div></details>");
    out
}

fn cycles_section(run: &Run, cycles: &TableInfo) -> Result<Section, String> {
    let df = run.query(&format!(
        "SELECT part, cycle_time_s, motion_time_s, task_time_s, legs, missing_legs FROM {} ORDER BY part",
        ident(&cycles.stem)
    ))?;
    let parts = strs(&df, "part")?;
    let (header, mut rows) = text_rows(&df)?;
    let stage = run.stage_of(&cycles.stem);
    let mut header: Vec<&str> = header.iter().map(String::as_str).collect();
    header.push("scene (MCAP)");
    for (row, part) in rows.iter_mut().zip(&parts) {
        let file = stage.and_then(|s| {
            let want = format!("{}/cycle/{part}.mcap", s.id);
            s.files.iter().find(|f| **f == want).cloned()
        });
        row.push(match file {
            Some(f) => format!(r#"<a href="{}">{}</a>"#, esc(&f), esc(&f)),
            None => String::new(),
        });
    }
    let motion: Vec<f64> = nums(&df, "motion_time_s")?
        .into_iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect();
    let task: Vec<f64> = nums(&df, "task_time_s")?
        .into_iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect();
    let mut body = format!(
        r#"<div class="charts">{}</div>"#,
        figure(
            "cycle-split",
            "cycle time split into motion and task time",
            &svg::bars(&parts, &[("motion [s]", motion), ("task [s]", task)], "time [s]"),
        )
    );
    body.push_str(&html::table(
        "cycles",
        &header,
        &rows,
        &[false, true, true, true, true, true, false],
        200,
    ));
    body.push_str(r#"<p class="note">Open a scene file in Foxglove (Open local file); add a 3D panel: it shows <code>/tf</code>, <code>/scene/part</code>, <code>/scene/tasks</code>, <code>/scene/tool_path</code> and the robot (<code>/robot_description</code> for URDF robots, else <code>/scene/robot</code>); a Plot panel shows <code>/joint_states</code>.</p>"#);
    Ok(Section {
        key: format!("cycles-{}", cycles.stem),
        title: format!("Cycles: {}{}", cycles.stem, stage_note(run, &cycles.stem)),
        body,
    })
}
