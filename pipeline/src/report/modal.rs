//! Modal and mechanics sections: per recording the stabilization diagram and
//! measured vs synthesized FRFs (the modal_fit stage's own plots), measured
//! FRFs and coherence, the modes table, pole clusters and the MAC matrix
//! when the run has them; joint stiffness; compliance (deflection per task,
//! Mozzi axes); the under-actuated study.

use super::html::{self, esc, figure};
use super::svg::{self, Series};
use super::{ident, lit_str, nums, strs, text_rows, Run, Section, TableInfo};
use polars::prelude::DataType;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::PathBuf;

/// Measured FRF curves drawn per recording, and points per curve.
const MAX_CURVES: usize = 8;
const MAX_POINTS: usize = 800;
/// Stage plots embedded per section, at most this many bytes in all.
const EMBED_BYTES: usize = 1_500_000;

pub(super) fn sections(run: &Run) -> Result<Vec<Section>, String> {
    let mut out = Vec::new();
    for modes in run.of_schema("modes") {
        out.push(modal_section(run, modes)?);
    }
    for t in run.of_schema("stiffness") {
        out.push(stiffness_section(run, t)?);
    }
    for t in run.of_schema("compliance") {
        out.push(compliance_section(run, t)?);
    }
    for t in run.of_schema("natural_frequencies") {
        out.push(underactuated_section(run, t)?);
    }
    Ok(out)
}

/// A stage's side file `rel` below `<out_dir>/<stage id>/`, for stages of `kind`
/// (any stage folder when no manifest names one).
fn side_file(run: &Run, kind: &str, rel: &str) -> Option<PathBuf> {
    let by_manifest = run
        .stages
        .iter()
        .filter(|s| s.kind == kind)
        .map(|s| run.out_dir.join(&s.id).join(rel))
        .find(|p| p.is_file());
    by_manifest.or_else(|| {
        let mut dirs: Vec<PathBuf> = std::fs::read_dir(&run.out_dir)
            .ok()?
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_dir())
            .collect();
        dirs.sort();
        dirs.into_iter().map(|d| d.join(rel)).find(|p| p.is_file())
    })
}

fn embed(run: &Run, kind: &str, rel: &str, name: &str, caption: &str, budget: &mut usize) -> Option<String> {
    let text = std::fs::read_to_string(side_file(run, kind, rel)?).ok()?;
    if text.len() > *budget {
        return None;
    }
    *budget -= text.len();
    html::embedded_svg(name, caption, &text)
}

/// Tables by schema or, for tables newer stages add, by name.
fn optional_tables<'a>(run: &'a Run, name: &str) -> Vec<&'a TableInfo> {
    run.tables
        .iter()
        .filter(|t| t.schema == name || t.stem == name)
        .collect()
}

fn modal_section(run: &Run, modes: &TableInfo) -> Result<Section, String> {
    let m = ident(&modes.stem);
    let recordings = strs(
        &run.query(&format!("SELECT DISTINCT recording FROM {m} ORDER BY recording"))?,
        "recording",
    )?;
    let mut body = String::new();
    let mut budget = EMBED_BYTES;
    for rec in &recordings {
        let r = lit_str(rec);
        let _ = write!(body, "<h3>Recording {}</h3><div class=\"charts\">", esc(rec));
        let caption = format!("stabilization diagram of {rec} (modal_fit)");
        if let Some(f) = embed(
            run,
            "modal_fit",
            &format!("{rec}/stabilization.svg"),
            "stabilization",
            &caption,
            &mut budget,
        ) {
            body.push_str(&f);
        }
        let caption = format!("measured vs synthesized FRF of {rec} (modal_fit)");
        if let Some(f) = embed(
            run,
            "modal_fit",
            &format!("{rec}/frf_fit.svg"),
            "frf-fit",
            &caption,
            &mut budget,
        ) {
            body.push_str(&f);
        }
        for frf in run.of_schema("frf") {
            body.push_str(&frf_figures(run, frf, rec)?);
        }
        for mac in optional_tables(run, "mac") {
            if let Some(f) = mac_figure(run, mac, rec)? {
                body.push_str(&f);
            }
        }
        body.push_str("</div>");
        let df = run.query(&format!(
            "SELECT mode, freq_hz, zeta * 100.0 AS damping_pct, stability, stable_orders, fit_error FROM {m} WHERE recording = {r} ORDER BY mode"
        ))?;
        let (header, rows) = text_rows(&df)?;
        let header: Vec<&str> = header.iter().map(String::as_str).collect();
        body.push_str("<h4>Modes</h4>");
        body.push_str(&html::table(
            "modes",
            &header,
            &rows,
            &[true, true, true, false, true, true],
            200,
        ));
        for clusters in optional_tables(run, "pole_clusters") {
            let filter = if clusters.columns.iter().any(|c| c == "recording") {
                format!(" WHERE recording = {r}")
            } else {
                String::new()
            };
            let df = run.query(&format!("SELECT * FROM {}{filter}", ident(&clusters.stem)))?;
            let (header, rows) = text_rows(&df)?;
            let header: Vec<&str> = header.iter().map(String::as_str).collect();
            let _ = write!(body, "<h4>Pole clusters ({})</h4>", esc(&clusters.stem));
            body.push_str(&html::table("pole-clusters", &header, &rows, &[], 200));
        }
        for blows in run.of_schema("blows") {
            let df = run.query(&format!(
                "SELECT COALESCE(rejection, '') AS rejection, count(*) AS blows FROM {} WHERE recording = {r} GROUP BY rejection ORDER BY rejection",
                ident(&blows.stem)
            ))?;
            if df.height() > 0 {
                let (header, rows) = text_rows(&df)?;
                let header: Vec<&str> = header.iter().map(String::as_str).collect();
                body.push_str("<h4>Blows (empty rejection: accepted)</h4>");
                body.push_str(&html::table("blows", &header, &rows, &[false, true], 50));
            }
        }
    }
    Ok(Section {
        key: format!("modal-{}", modes.stem),
        title: format!("Modal: {}", modes.stem),
        body,
    })
}

/// Every `n`-th point, so that a curve has at most [`MAX_POINTS`].
fn thin(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    let step = points.len().div_ceil(MAX_POINTS).max(1);
    points.into_iter().step_by(step).collect()
}

fn frf_figures(run: &Run, frf: &TableInfo, rec: &str) -> Result<String, String> {
    let df = run.query(&format!(
        "SELECT channel, reference, freq_hz, real, imag, coherence FROM {} WHERE recording = {} ORDER BY channel, reference, freq_hz",
        ident(&frf.stem),
        lit_str(rec)
    ))?;
    if df.height() == 0 {
        return Ok(String::new());
    }
    let (ch, re, f, a, b, coh) = (
        strs(&df, "channel")?,
        strs(&df, "reference")?,
        nums(&df, "freq_hz")?,
        nums(&df, "real")?,
        nums(&df, "imag")?,
        nums(&df, "coherence")?,
    );
    let mut magnitude: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    let mut coherence: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for i in 0..df.height() {
        let key = format!("{}/{}", ch[i], re[i]);
        if !magnitude.contains_key(&key) && magnitude.len() >= MAX_CURVES {
            continue;
        }
        let (Some(f), Some(a), Some(b)) = (f[i], a[i], b[i]) else {
            continue;
        };
        magnitude.entry(key.clone()).or_default().push((f, a.hypot(b)));
        if let Some(c) = coh[i] {
            coherence.entry(key).or_default().push((f, c));
        }
    }
    let series = |m: BTreeMap<String, Vec<(f64, f64)>>| -> Vec<Series> {
        m.into_iter()
            .map(|(name, points)| Series {
                name,
                points: thin(points),
            })
            .collect()
    };
    let mut out = figure(
        "frf-measured",
        &format!("measured FRF magnitude of {rec} (channel/reference)"),
        &svg::lines(&series(magnitude), "frequency [Hz]", "|H|", true),
    );
    if !coherence.is_empty() {
        out.push_str(&figure(
            "coherence",
            &format!("coherence of {rec}"),
            &svg::lines(&series(coherence), "frequency [Hz]", "coherence", false),
        ));
    }
    Ok(out)
}

/// The MAC matrix of a recording: the first two key columns (integers or
/// text, other than the recording) index it, the first float column holds it.
fn mac_figure(run: &Run, mac: &TableInfo, rec: &str) -> Result<Option<String>, String> {
    let filter = if mac.columns.iter().any(|c| c == "recording") {
        format!(" WHERE recording = {}", lit_str(rec))
    } else {
        String::new()
    };
    let df = run.query(&format!("SELECT * FROM {}{filter}", ident(&mac.stem)))?;
    if df.height() == 0 {
        return Ok(None);
    }
    let mut keys = Vec::new();
    let mut value = None;
    for c in df.columns() {
        let name = c.name().to_string();
        if name == "recording" || name == "shard" {
            continue;
        }
        match c.dtype() {
            DataType::Float64 | DataType::Float32 if value.is_none() => value = Some(name),
            DataType::Int64 | DataType::Int32 | DataType::UInt32 | DataType::UInt64 | DataType::String => {
                keys.push(name)
            }
            _ => {}
        }
    }
    let (Some(value), [row_key, col_key, ..]) = (value, keys.as_slice()) else {
        return Ok(None);
    };
    let (rk, ck, v) = (strs(&df, row_key)?, strs(&df, col_key)?, nums(&df, &value)?);
    let mut rows: Vec<String> = Vec::new();
    let mut cols: Vec<String> = Vec::new();
    for (r, c) in rk.iter().zip(&ck) {
        if !rows.contains(r) {
            rows.push(r.clone());
        }
        if !cols.contains(c) {
            cols.push(c.clone());
        }
    }
    let mut matrix = vec![vec![None; cols.len()]; rows.len()];
    for i in 0..df.height() {
        let r = rows.iter().position(|x| *x == rk[i]).unwrap_or(0);
        let c = cols.iter().position(|x| *x == ck[i]).unwrap_or(0);
        matrix[r][c] = v[i];
    }
    Ok(Some(figure(
        "mac",
        &format!("MAC matrix of {rec} ({} by {row_key} and {col_key})", mac.stem),
        &svg::heatmap(&rows, &cols, &matrix, &value),
    )))
}

fn stiffness_section(run: &Run, t: &TableInfo) -> Result<Section, String> {
    let df = run.query(&format!(
        "SELECT recording, joint, mode, freq_hz, zeta, inertia_kg_m2, stiffness_n_m_per_rad, compliance_rad_per_n_m FROM {} ORDER BY recording, joint",
        ident(&t.stem)
    ))?;
    let recordings = strs(&df, "recording")?;
    let one = recordings.windows(2).all(|w| w[0] == w[1]);
    let labels: Vec<String> = recordings
        .iter()
        .zip(strs(&df, "joint")?)
        .map(|(r, j)| if one { format!("J{j}") } else { format!("{r} J{j}") })
        .collect();
    let k: Vec<f64> = nums(&df, "stiffness_n_m_per_rad")?
        .into_iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect();
    let (header, rows) = text_rows(&df)?;
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let body = format!(
        r#"<div class="charts">{}</div>{}"#,
        figure(
            "joint-stiffness",
            "identified joint stiffness",
            &svg::bars(&labels, &[("stiffness [N m/rad]", k)], "stiffness [N m/rad]")
        ),
        html::table(
            "stiffness",
            &header,
            &rows,
            &[false, true, true, true, true, true, true, true],
            200
        )
    );
    Ok(Section {
        key: format!("stiffness-{}", t.stem),
        title: format!("Joint stiffness: {}", t.stem),
        body,
    })
}

fn compliance_section(run: &Run, t: &TableInfo) -> Result<Section, String> {
    let df = run.query(&format!(
        "SELECT part, task, row, force_n, deflection_m * 1000.0 AS deflection_mm, normal_deflection_m * 1000.0 AS normal_deflection_mm, axis_kind, axis_dir_x, axis_dir_y, axis_dir_z, axis_point_x_m, axis_point_y_m, axis_point_z_m, pitch_m_per_rad, rotation_rad, jacobian_condition FROM {} ORDER BY deflection_m DESC, part, task, row LIMIT 60",
        ident(&t.stem)
    ))?;
    let labels: Vec<String> = strs(&df, "part")?
        .iter()
        .zip(strs(&df, "task")?)
        .zip(strs(&df, "row")?)
        .map(|((p, t), r)| format!("{p}/{t}#{r}"))
        .collect();
    let col = |n: &str| -> Result<Vec<f64>, String> {
        Ok(nums(&df, n)?.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
    };
    let mut body = String::from(r#"<div class="charts">"#);
    body.push_str(&figure(
        "deflection",
        "deflection at the contact per task (largest first)",
        &svg::bars(
            &labels,
            &[
                ("deflection [mm]", col("deflection_mm")?),
                ("normal [mm]", col("normal_deflection_mm")?),
            ],
            "deflection [mm]",
        ),
    ));
    // Mozzi (screw) axes seen from above: each axis as a 0.2 m segment through its point.
    let (dx, dy, px, py) = (
        col("axis_dir_x")?,
        col("axis_dir_y")?,
        col("axis_point_x_m")?,
        col("axis_point_y_m")?,
    );
    let kinds = strs(&df, "axis_kind")?;
    let axes: Vec<Series> = (0..df.height())
        .filter(|&i| kinds[i] == "screw" && [dx[i], dy[i], px[i], py[i]].iter().all(|v| v.is_finite()))
        .take(12)
        .map(|i| Series {
            name: labels[i].clone(),
            points: vec![
                (px[i] - 0.1 * dx[i], py[i] - 0.1 * dy[i]),
                (px[i] + 0.1 * dx[i], py[i] + 0.1 * dy[i]),
            ],
        })
        .collect();
    if !axes.is_empty() {
        body.push_str(&figure(
            "mozzi-axes",
            "Mozzi axes of the largest deflections, top view (0.2 m segments)",
            &svg::lines(&axes, "x [m]", "y [m]", false),
        ));
    }
    body.push_str("</div>");
    let (header, rows) = text_rows(&df)?;
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let numeric: Vec<bool> = header
        .iter()
        .map(|h| !matches!(*h, "part" | "task" | "axis_kind"))
        .collect();
    body.push_str(&html::table("compliance", &header, &rows, &numeric, 60));
    Ok(Section {
        key: format!("compliance-{}", t.stem),
        title: format!("Compliance: {}", t.stem),
        body,
    })
}

fn underactuated_section(run: &Run, t: &TableInfo) -> Result<Section, String> {
    let df = run.query(&format!(
        "SELECT system, mode, q2_rad, freq_hz FROM {} ORDER BY system, mode, q2_rad",
        ident(&t.stem)
    ))?;
    let (sys, mode, q2, f) = (
        strs(&df, "system")?,
        strs(&df, "mode")?,
        nums(&df, "q2_rad")?,
        nums(&df, "freq_hz")?,
    );
    let mut curves: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for i in 0..df.height() {
        if let (Some(q), Some(f)) = (q2[i], f[i]) {
            curves
                .entry(format!("{} mode {}", sys[i], mode[i]))
                .or_default()
                .push((q.to_degrees(), f));
        }
    }
    let series: Vec<Series> = curves
        .into_iter()
        .map(|(name, points)| Series { name, points })
        .collect();
    let mut body = String::from(r#"<div class="charts">"#);
    body.push_str(&figure(
        "natural-frequencies",
        "natural frequencies over the rest angle q2",
        &svg::lines(&series, "q2 [deg]", "frequency [Hz]", false),
    ));
    let mut budget = EMBED_BYTES;
    if let Some(stage) = run.stage_of(&t.stem) {
        for file in stage.files.iter().filter(|f| f.ends_with(".svg")) {
            let rel = file.strip_prefix(&format!("{}/", stage.id)).unwrap_or(file);
            if rel == "natural_frequencies.svg" {
                continue;
            }
            if let Some(f) = embed(run, &stage.kind, rel, "underactuated-plot", rel, &mut budget) {
                body.push_str(&f);
            }
        }
    }
    body.push_str("</div>");
    if let Some(peaks) = run.sibling(&t.stem, "peak_reduction") {
        let df = run.query(&format!(
            "SELECT * FROM {} ORDER BY q2_rad, active_mode, joint",
            ident(&peaks.stem)
        ))?;
        let (header, rows) = text_rows(&df)?;
        let header: Vec<&str> = header.iter().map(String::as_str).collect();
        body.push_str("<h3>Peak reduction</h3>");
        body.push_str(&html::table("peak-reduction", &header, &rows, &[], 200));
    }
    Ok(Section {
        key: format!("underactuated-{}", t.stem),
        title: format!("Under-actuated arm: {}", t.stem),
        body,
    })
}
