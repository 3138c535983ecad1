//! Run facts from the manifests (versions, input hashes, per-stage counts
//! and timings, host), the error table, and the task positions of the run's
//! part catalogs (for the tour views).

use super::html::{self, esc, figure};
use super::svg::{self, num};
use super::{ident, in_list, nums, strs, text_rows, Run, Section};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

pub(super) fn sections(run: &Run) -> Result<Vec<Section>, String> {
    let mut out = Vec::new();
    if !run.manifests.is_empty() {
        out.push(run_facts(run));
    }
    if let Some(errors) = run.of_schema("errors").first() {
        out.push(errors_section(run, &errors.stem)?);
    }
    Ok(out)
}

fn text(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn run_facts(run: &Run) -> Section {
    let mut body = String::new();
    let first = &run.manifests[0].1;
    let p = &first["pipeline"];
    let shards: Vec<String> = run
        .manifests
        .iter()
        .filter_map(|(_, m)| {
            m["shard"]
                .as_object()
                .map(|s| format!("{}/{}", text(&s["index"]), text(&s["count"])))
        })
        .collect();
    let seconds: f64 = run
        .manifests
        .iter()
        .filter_map(|(_, m)| m["seconds"].as_f64())
        .fold(0.0, f64::max);
    let started = run
        .manifests
        .iter()
        .filter_map(|(_, m)| m["started_unix_s"].as_u64())
        .min();
    let _ = write!(
        body,
        r#"<dl class="facts"><dt>spindle</dt><dd>{}</dd><dt>pipeline</dt><dd>{} ({})</dd><dt>pipeline blake3</dt><dd><code>{}</code></dd><dt>seed</dt><dd>{}</dd><dt>manifests</dt><dd>{}</dd><dt>shards</dt><dd>{}</dd><dt>started</dt><dd>{}</dd><dt>wall time (longest manifest)</dt><dd>{} s</dd><dt>host</dt><dd>{} ({} {}, {} cpus, {} jobs)</dd></dl>"#,
        esc(&text(&first["spindle_version"])),
        esc(&text(&p["name"])),
        esc(&text(&p["file"])),
        esc(&text(&p["blake3"])),
        esc(&text(&p["seed"])),
        run.manifests.iter().map(|m| esc(&m.0)).collect::<Vec<_>>().join(", "),
        if shards.is_empty() {
            "none (single run)".to_string()
        } else {
            shards.join(", ")
        },
        started.map_or_else(String::new, utc),
        num(seconds),
        esc(&text(&first["host"]["hostname"])),
        esc(&text(&first["host"]["os"])),
        esc(&text(&first["host"]["arch"])),
        esc(&text(&first["host"]["cpus"])),
        esc(&text(&first["host"]["jobs"])),
    );
    // Per-stage counts summed over shards; a stage's time is its longest shard.
    let mut stages: Vec<(String, String, [f64; 4], f64)> = Vec::new();
    for (_, m) in &run.manifests {
        for s in m["stages"].as_array().into_iter().flatten() {
            let id = text(&s["id"]);
            let counts = ["items", "computed", "cached", "failed"].map(|k| s[k].as_f64().unwrap_or(0.0));
            let secs = s["seconds"].as_f64().unwrap_or(0.0);
            match stages.iter_mut().find(|x| x.0 == id) {
                Some(x) => {
                    for (sum, c) in x.2.iter_mut().zip(counts) {
                        *sum += c;
                    }
                    x.3 = x.3.max(secs);
                }
                None => stages.push((id, text(&s["kind"]), counts, secs)),
            }
        }
    }
    let labels: Vec<String> = stages.iter().map(|s| s.0.clone()).collect();
    let secs: Vec<f64> = stages.iter().map(|s| s.3).collect();
    let _ = write!(
        body,
        r#"<div class="charts">{}</div>"#,
        figure(
            "stage-times",
            "wall time per stage",
            &svg::bars(&labels, &[("time [s]", secs)], "time [s]")
        )
    );
    let rows: Vec<Vec<String>> = stages
        .iter()
        .map(|(id, kind, c, secs)| {
            vec![
                esc(id),
                esc(kind),
                num(c[0]),
                num(c[1]),
                num(c[2]),
                num(c[3]),
                format!("{secs:.3}"),
            ]
        })
        .collect();
    body.push_str("<h3>Stages</h3>");
    body.push_str(&html::table(
        "stages",
        &["stage", "kind", "items", "computed", "cached", "failed", "seconds"],
        &rows,
        &[false, false, true, true, true, true, true],
        500,
    ));
    let rows: Vec<Vec<String>> = first["inputs"]
        .as_object()
        .into_iter()
        .flatten()
        .map(|(name, i)| {
            vec![
                esc(name),
                esc(&text(if i["path"].is_null() { &i["model"] } else { &i["path"] })),
                esc(&text(&i["format"])),
                format!("<code>{}</code>", esc(&text(&i["blake3"]))),
            ]
        })
        .collect();
    body.push_str("<h3>Inputs</h3>");
    body.push_str(&html::table(
        "inputs",
        &["source", "path or model", "format", "blake3"],
        &rows,
        &[],
        500,
    ));
    Section {
        key: "run".into(),
        title: "Run facts".into(),
        body,
    }
}

/// A Unix time as `YYYY-MM-DD HH:MM:SS UTC` (civil-from-days, proleptic Gregorian).
fn utc(t: u64) -> String {
    let (days, rem) = ((t / 86_400) as i64, t % 86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

fn errors_section(run: &Run, stem: &str) -> Result<Section, String> {
    let t = ident(stem);
    let by_stage = run.query(&format!(
        "SELECT stage, count(*) AS n FROM {t} GROUP BY stage ORDER BY n DESC, stage"
    ))?;
    let mut body = String::new();
    if by_stage.height() == 0 {
        body.push_str(r#"<p class="note">No errors: every item of every stage completed.</p>"#);
    } else {
        let labels = strs(&by_stage, "stage")?;
        let counts: Vec<f64> = nums(&by_stage, "n")?.into_iter().map(|v| v.unwrap_or(0.0)).collect();
        let _ = write!(
            body,
            r#"<div class="charts">{}</div>"#,
            figure(
                "errors-by-stage",
                "errors per stage",
                &svg::bars(&labels, &[("errors", counts)], "errors")
            )
        );
        let rows = run.query(&format!(
            "SELECT stage, part, message FROM {t} ORDER BY stage, part LIMIT 500"
        ))?;
        let (header, rows) = text_rows(&rows)?;
        let header: Vec<&str> = header.iter().map(String::as_str).collect();
        body.push_str(&html::table("errors", &header, &rows, &[], 500));
    }
    Ok(Section {
        key: "errors".into(),
        title: "Errors".into(),
        body,
    })
}

/// Task positions [mm] of `parts`, by part and task: from `catalog_tasks`
/// tables of the run and from the catalogs the manifests name as inputs
/// (per-part TOML files or catalog tables); parts found nowhere are absent.
pub(super) fn task_positions(
    run: &Run,
    parts: &[String],
) -> Result<BTreeMap<String, BTreeMap<String, [f64; 3]>>, String> {
    let mut out: BTreeMap<String, BTreeMap<String, [f64; 3]>> = BTreeMap::new();
    if parts.is_empty() {
        return Ok(out);
    }
    let mut sql_tables: Vec<String> = run.of_schema("catalog_tasks").iter().map(|t| ident(&t.stem)).collect();
    let mut toml_paths: Vec<PathBuf> = Vec::new();
    for (_, m) in &run.manifests {
        for (_, input) in m["inputs"].as_object().into_iter().flatten() {
            let (Some(path), Some(format)) = (input["path"].as_str(), input["format"].as_str()) else {
                continue;
            };
            let path = PathBuf::from(path);
            match format {
                "toml" if !toml_paths.contains(&path) => toml_paths.push(path),
                "parquet" => {
                    for candidate in [path.join("catalog_tasks.parquet"), path.join("catalog_tasks")] {
                        if candidate.exists() {
                            let name = format!("input_catalog_tasks_{}", sql_tables.len());
                            run.register(&name, &candidate)?;
                            sql_tables.push(ident(&name));
                        }
                    }
                }
                _ => {}
            }
        }
    }
    for t in sql_tables {
        let df = run.query(&format!(
            "SELECT part, task, x_mm, y_mm, z_mm FROM {t} WHERE part IN {}",
            in_list(parts)
        ))?;
        let (p, task, x, y, z) = (
            strs(&df, "part")?,
            strs(&df, "task")?,
            nums(&df, "x_mm")?,
            nums(&df, "y_mm")?,
            nums(&df, "z_mm")?,
        );
        for i in 0..df.height() {
            if let (Some(x), Some(y), Some(z)) = (x[i], y[i], z[i]) {
                out.entry(p[i].clone())
                    .or_default()
                    .entry(task[i].clone())
                    .or_insert([x, y, z]);
            }
        }
    }
    for path in toml_paths {
        for file in toml_files(&path) {
            // Other TOML inputs (robot models, tables) are not parts: skipped.
            let Ok(text) = std::fs::read_to_string(&file) else {
                continue;
            };
            let Ok(part) = spindle_motion::catalog::parse_part(&text) else {
                continue;
            };
            if !parts.contains(&part.id.0) || out.contains_key(&part.id.0) {
                continue;
            }
            let tasks = part.tasks.iter().map(|t| (t.id.0.clone(), t.position_mm)).collect();
            out.insert(part.id.0.clone(), tasks);
        }
    }
    Ok(out)
}

fn toml_files(path: &Path) -> Vec<PathBuf> {
    if path.is_file() {
        return vec![path.to_path_buf()];
    }
    let mut files = Vec::new();
    if crate::data::collect_files(path, &mut files).is_err() {
        return Vec::new();
    }
    files.retain(|f| f.extension().is_some_and(|e| e == "toml"));
    files.sort();
    files
}

#[cfg(test)]
mod tests {
    use super::utc;

    #[test]
    fn unix_times_read_as_utc() {
        assert_eq!(utc(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(utc(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(utc(1_797_465_600 + 3_723), "2026-12-17 01:02:03 UTC");
    }
}
