//! Why pairs are infeasible and tasks unreachable: counts by reason, by the
//! schema's diagnostic columns (the robot body and obstacle of the first
//! contact of an infeasible pair, of the least-colliding solution of an
//! unreachable task, and how deep it enters) and by any column a newer stage
//! adds, then the rows themselves. Every column is optional: a table from an
//! older stage shows what it has.

use super::html::{self, esc};
use super::svg::num;
use super::{ident, nums, strs, text_rows, Run, TableInfo};
use std::collections::BTreeSet;
use std::fmt::Write;

/// Rows listed per table (the worst first when the table records a depth).
const LIST_ROWS: usize = 100;

/// What one table's diagnostics are called: the row filter, the unit counted,
/// the contact columns (body, obstacle), the depth column, the row key
/// columns, and the listed rows' table name and heading.
struct Diagnosed {
    filter: &'static str,
    unit: &'static str,
    body: &'static str,
    obstacle: &'static str,
    depth: Option<&'static str>,
    keys: &'static [&'static str],
    list: &'static str,
    title: &'static str,
}

const PAIRS: Diagnosed = Diagnosed {
    filter: "NOT feasible",
    unit: "pairs",
    body: "blocked_body",
    obstacle: "blocked_obstacle",
    depth: None,
    keys: &["part", "task_a", "task_b", "reason"],
    list: "infeasible-pairs",
    title: "Infeasible pairs",
};

const TASKS: Diagnosed = Diagnosed {
    filter: "NOT reachable",
    unit: "tasks",
    body: "contact_body",
    obstacle: "contact_obstacle",
    depth: Some("penetration_mm"),
    keys: &["part", "task", "reason", "feasible_thetas", "thetas_tried"],
    list: "unreachable-tasks",
    title: "Unreachable tasks",
};

/// The feasibility section's account of infeasible pairs of `costs` and of
/// the unreachable tasks of its sibling `task_reach` table.
pub(super) fn infeasible(run: &Run, costs: &TableInfo) -> Result<String, String> {
    let mut body = String::from("<h3>Infeasible pairs by reason</h3>");
    body.push_str(&grouped(run, costs, &PAIRS)?);
    body.push_str(&contacts(run, costs, &PAIRS)?);
    body.push_str(&listed(run, costs, &PAIRS)?);
    if let Some(reach) = run.sibling(&costs.stem, "task_reach") {
        let r = ident(&reach.stem);
        let counts = run.query(&format!(
            "SELECT count(*) AS tasks, sum(CASE WHEN reachable THEN 0 ELSE 1 END) AS unreachable FROM {r}"
        ))?;
        let first = |n: &str| nums(&counts, n).map(|v| v.first().copied().flatten().unwrap_or(0.0));
        let _ = write!(
            body,
            "<h3>Unreachable tasks by reason ({} of {} tasks, {})</h3>",
            first("unreachable")?,
            first("tasks")?,
            esc(&reach.stem)
        );
        body.push_str(&grouped(run, reach, &TASKS)?);
        body.push_str(&contacts(run, reach, &TASKS)?);
        body.push_str(&depths(run, reach, &TASKS)?);
        body.push_str(&listed(run, reach, &TASKS)?);
    }
    Ok(body)
}

/// Rows matching the filter counted by `reason`, by each contact column and
/// by every column the table's schema does not define (diagnostics added by
/// newer stages), as text; one table `by-<column>` each.
fn grouped(run: &Run, table: &TableInfo, d: &Diagnosed) -> Result<String, String> {
    let t = ident(&table.stem);
    let known: BTreeSet<String> = spindle_schemas::table(&table.schema)
        .map(|s| s.arrow_schema().fields().iter().map(|f| f.name().clone()).collect())
        .unwrap_or_default();
    let mut columns = vec!["reason".to_string(), d.body.to_string(), d.obstacle.to_string()];
    columns.extend(
        table
            .columns
            .iter()
            .filter(|c| !known.contains(*c) && c.as_str() != "shard")
            .cloned(),
    );
    let mut out = String::new();
    for col in columns.iter().filter(|c| table.columns.contains(*c)) {
        let sql = format!(
            "SELECT CAST({q} AS VARCHAR) AS value, count(*) AS n, count(DISTINCT part) AS parts FROM {t} WHERE {filter} GROUP BY value ORDER BY n DESC, value LIMIT 30",
            q = ident(col),
            filter = d.filter
        );
        // A diagnostic column that does not read as text (a nested type) is listed, not grouped.
        let Ok(df) = run.query(&sql) else {
            let _ = write!(
                out,
                r#"<p class="note">Column {} is not groupable as text.</p>"#,
                esc(col)
            );
            continue;
        };
        if df.height() == 0 {
            let _ = write!(
                out,
                r#"<p class="note">No {unit} with {filter}.</p>"#,
                unit = d.unit,
                filter = esc(&d.filter.to_lowercase())
            );
            break;
        }
        let rows = counted(&strs(&df, "value")?, &df)?;
        out.push_str(&html::table(
            &format!("by-{col}"),
            &[col.as_str(), d.unit, "parts"],
            &rows,
            &[false, true, true],
            30,
        ));
    }
    Ok(out)
}

/// Rows of `value` labels with the frame's `n` and `parts` counts, escaped.
fn counted(values: &[String], df: &polars::prelude::DataFrame) -> Result<Vec<Vec<String>>, String> {
    let (n, parts) = (nums(df, "n")?, nums(df, "parts")?);
    Ok(values
        .iter()
        .zip(n.iter().zip(&parts))
        .map(|(v, (n, p))| {
            vec![
                esc(if v.is_empty() { "(none)" } else { v }),
                num(n.unwrap_or(0.0)),
                num(p.unwrap_or(0.0)),
            ]
        })
        .collect())
}

/// Which body meets which obstacle, most frequent first, with the depth
/// reached when the table records one (table `contacts-<unit>`).
fn contacts(run: &Run, table: &TableInfo, d: &Diagnosed) -> Result<String, String> {
    let has = |c: &str| table.columns.iter().any(|x| x == c);
    if !has(d.body) || !has(d.obstacle) {
        return Ok(String::new());
    }
    let depth = d.depth.filter(|c| has(c));
    let stats = depth.map_or(String::new(), |c| {
        format!(", max({q}) AS max_mm, median({q}) AS median_mm", q = ident(c))
    });
    let df = run.query(&format!(
        "SELECT {b} AS body, {o} AS obstacle, count(*) AS n, count(DISTINCT part) AS parts{stats} FROM {t} WHERE {filter} AND {b} IS NOT NULL GROUP BY body, obstacle ORDER BY n DESC, body, obstacle LIMIT 30",
        b = ident(d.body),
        o = ident(d.obstacle),
        t = ident(&table.stem),
        filter = d.filter
    ))?;
    if df.height() == 0 {
        return Ok(String::new());
    }
    let (bodies, obstacles) = (strs(&df, "body")?, strs(&df, "obstacle")?);
    let mut rows = counted(&bodies, &df)?;
    let mut header = vec![d.body, d.obstacle, d.unit, "parts"];
    for (row, obstacle) in rows.iter_mut().zip(&obstacles) {
        row.insert(1, esc(obstacle));
    }
    if depth.is_some() {
        header.extend(["max penetration [mm]", "median penetration [mm]"]);
        for (row, (max, median)) in rows
            .iter_mut()
            .zip(nums(&df, "max_mm")?.iter().zip(nums(&df, "median_mm")?))
        {
            row.push(max.map(num).unwrap_or_default());
            row.push(median.map(num).unwrap_or_default());
        }
    }
    let numeric: Vec<bool> = (0..header.len()).map(|k| k >= 2).collect();
    let mut out = format!("<h4>{} by contact (robot body and obstacle)</h4>", esc(d.title));
    out.push_str(&html::table(
        &format!("contacts-{}", d.unit),
        &header,
        &rows,
        &numeric,
        30,
    ));
    Ok(out)
}

/// Depth bands of the contact [mm], shallow first: how far a tool angle or
/// a margin would have to move to free the task (table `by-<depth column>`).
fn depths(run: &Run, table: &TableInfo, d: &Diagnosed) -> Result<String, String> {
    let Some(depth) = d.depth.filter(|c| table.columns.iter().any(|x| x == c)) else {
        return Ok(String::new());
    };
    let q = ident(depth);
    let bands = [
        ("clear, inside the safety margin", "< 0"),
        ("0 to 1 mm", "< 1"),
        ("1 to 5 mm", "< 5"),
        ("5 to 20 mm", "< 20"),
    ];
    let mut case = String::from("CASE");
    for (k, (_, bound)) in bands.iter().enumerate() {
        let _ = write!(case, " WHEN {q} {bound} THEN {k}");
    }
    let _ = write!(case, " ELSE {} END", bands.len());
    let df = run.query(&format!(
        "SELECT {case} AS band, count(*) AS n, count(DISTINCT part) AS parts FROM {t} WHERE {filter} AND {q} IS NOT NULL GROUP BY band ORDER BY band",
        t = ident(&table.stem),
        filter = d.filter
    ))?;
    if df.height() == 0 {
        return Ok(String::new());
    }
    let labels: Vec<String> = nums(&df, "band")?
        .iter()
        .map(|b| {
            let k = b.unwrap_or(0.0) as usize;
            bands.get(k).map_or("20 mm or more", |b| b.0).to_string()
        })
        .collect();
    let mut out = format!("<h4>{} by penetration depth</h4>", esc(d.title));
    out.push_str(&html::table(
        &format!("by-{depth}"),
        &["penetration", d.unit, "parts"],
        &counted(&labels, &df)?,
        &[false, true, true],
        bands.len() + 1,
    ));
    Ok(out)
}

/// The rows themselves, with whichever diagnostic columns the table has:
/// the deepest contacts first when it records a depth, else by part.
fn listed(run: &Run, table: &TableInfo, d: &Diagnosed) -> Result<String, String> {
    let mut columns: Vec<&str> = d.keys.to_vec();
    columns.extend([d.body, d.obstacle]);
    columns.extend(d.depth);
    columns.retain(|c| table.columns.iter().any(|x| x == c));
    let depth_first = d.depth.is_some_and(|c| columns.contains(&c));
    let order = match d.depth.filter(|c| columns.contains(c)) {
        Some(depth) => format!("{} DESC NULLS LAST, part", ident(depth)),
        None => "part".to_string(),
    };
    let keys: Vec<String> = d
        .keys
        .iter()
        .skip(1)
        .filter(|c| columns.contains(c))
        .map(|c| ident(c))
        .collect();
    let df = run.query(&format!(
        "SELECT {cols} FROM {t} WHERE {filter} ORDER BY {order}{more} LIMIT {LIST_ROWS}",
        cols = columns.iter().map(|c| ident(c)).collect::<Vec<_>>().join(", "),
        t = ident(&table.stem),
        filter = d.filter,
        more = keys.iter().map(|k| format!(", {k}")).collect::<String>()
    ))?;
    if df.height() == 0 {
        return Ok(String::new());
    }
    let (header, rows) = text_rows(&df)?;
    let numeric: Vec<bool> = header
        .iter()
        .map(|h| h.ends_with("_mm") || h.ends_with("_thetas") || h == "thetas_tried")
        .collect();
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let first = if depth_first { ", deepest contact first" } else { "" };
    let mut out = format!("<h4>{} (up to {LIST_ROWS}{first})</h4>", esc(d.title));
    out.push_str(&html::table(d.list, &header, &rows, &numeric, LIST_ROWS));
    Ok(out)
}
