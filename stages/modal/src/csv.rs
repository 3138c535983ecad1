//! CSV hammer-test recordings: one row per sample, columns `blow` (optional,
//! 1-based), `time_s`, `force_n` (or `force_v` in volts) and one column per
//! response `acc_<point>_<axis>` in m/s^2 (suffix `_v` for volts, `_g` for g).
//! Without `blow` the file is one continuous record whose blows are found by
//! trigger (see `blows`). The sample rate is fitted over all time stamps
//! (see `timing`), so exports that round them are read at their true rate.
//! Parsed from `&str`; also the writer of the format.

use std::fmt::Write as _;

use crate::error::{ModalError, Result};
use crate::recording::{Axis, Channel, ChannelId, Recording, ResponseChannel, SignalUnit};
use crate::sidecar::{default_reference, Sidecar};
use crate::timing::{fit_sample_rate, printed_resolution};

/// Relative tolerance between the rate a sidecar states and the fitted one.
const STATED_RATE_TOLERANCE: f64 = 0.01;

enum Column {
    Blow,
    Time,
    Force(SignalUnit),
    Response(ChannelId, SignalUnit),
}

fn classify(name: &str) -> Result<Column> {
    match name {
        "blow" => return Ok(Column::Blow),
        "time_s" => return Ok(Column::Time),
        "force_n" => return Ok(Column::Force(SignalUnit::Newton)),
        "force_v" => return Ok(Column::Force(SignalUnit::Volt)),
        _ => {}
    }
    if let Some(unit) = name.strip_prefix("force_") {
        return Err(ModalError::UnknownUnit {
            channel: name.to_string(),
            unit: unit.to_string(),
        });
    }
    let Some(rest) = name.strip_prefix("acc_") else {
        return Err(ModalError::BadColumn {
            column: name.to_string(),
            reason: "expected blow, time_s, force_n, force_v or acc_<point>_<axis>".into(),
        });
    };
    let parts: Vec<&str> = rest.split('_').collect();
    let bad = || ModalError::BadColumn {
        column: name.to_string(),
        reason: "expected acc_<point>_<axis>[_v|_g]".into(),
    };
    if parts.len() < 2 {
        return Err(bad());
    }
    let last = parts[parts.len() - 1];
    if let Some(axis) = Axis::parse(last) {
        let point = parts[..parts.len() - 1].join("_");
        if point.is_empty() {
            return Err(bad());
        }
        return Ok(Column::Response(
            ChannelId::new(point, axis),
            SignalUnit::MetrePerSecond2,
        ));
    }
    if parts.len() < 3 {
        return Err(bad());
    }
    let axis = Axis::parse(parts[parts.len() - 2]).ok_or_else(bad)?;
    let unit = match last {
        "v" => SignalUnit::Volt,
        "g" => SignalUnit::StandardGravity,
        "ms2" => SignalUnit::MetrePerSecond2,
        other => {
            return Err(ModalError::UnknownUnit {
                channel: name.to_string(),
                unit: other.to_string(),
            })
        }
    };
    let point = parts[..parts.len() - 2].join("_");
    if point.is_empty() {
        return Err(bad());
    }
    Ok(Column::Response(ChannelId::new(point, axis), unit))
}

/// Parses a CSV recording; `sidecar` supplies sensitivities for volt columns
/// and a stated sample rate to check. The result is converted to SI.
pub fn parse_csv_recording(name: &str, text: &str, sidecar: Option<&Sidecar>) -> Result<Recording> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or(ModalError::MissingColumn {
        column: "time_s".into(),
    })?;
    let header = header.trim_start_matches('\u{feff}');
    let columns: Vec<Column> = header.split(',').map(|c| classify(c.trim())).collect::<Result<_>>()?;
    let names: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(ModalError::BadColumn {
                column: n.clone(),
                reason: "duplicate column".into(),
            });
        }
    }
    let time_col = columns
        .iter()
        .position(|c| matches!(c, Column::Time))
        .ok_or(ModalError::MissingColumn {
            column: "time_s".into(),
        })?;
    let force_col = columns
        .iter()
        .position(|c| matches!(c, Column::Force(_)))
        .ok_or(ModalError::MissingForceChannel)?;
    if columns.iter().filter(|c| matches!(c, Column::Force(_))).count() > 1 {
        return Err(ModalError::BadColumn {
            column: names[force_col].clone(),
            reason: "more than one force column".into(),
        });
    }
    let blow_col = columns.iter().position(|c| matches!(c, Column::Blow));

    let mut values: Vec<Vec<f64>> = vec![Vec::new(); columns.len()];
    let mut blow_ids: Vec<i64> = Vec::new();
    let mut line_of: Vec<usize> = Vec::new();
    let mut resolution_s = f64::INFINITY;
    for (line_no, line) in lines {
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != columns.len() {
            let (channel, len) = match fields.len().cmp(&columns.len()) {
                std::cmp::Ordering::Less => (names[fields.len()].clone(), values[fields.len()].len()),
                _ => ("(extra field)".to_string(), values[0].len() + 1),
            };
            return Err(ModalError::UnequalLength {
                channel,
                len,
                expected: values[0].len() + 1,
            });
        }
        line_of.push(line_no + 1);
        for (i, f) in fields.iter().enumerate() {
            let f = f.trim();
            if Some(i) == blow_col {
                let b: i64 = f.parse().map_err(|_| ModalError::Parse {
                    line: line_no + 1,
                    field: "blow".into(),
                    reason: format!("`{f}` is not an integer"),
                })?;
                blow_ids.push(b);
            } else {
                let v: f64 = f.parse().map_err(|_| ModalError::Parse {
                    line: line_no + 1,
                    field: names[i].clone(),
                    reason: format!("`{f}` is not a number"),
                })?;
                values[i].push(v);
                if i == time_col {
                    resolution_s = resolution_s.min(printed_resolution(f));
                }
            }
        }
    }
    let time = &values[time_col];
    if time.len() < 2 {
        return Err(ModalError::UnequalLength {
            channel: "time_s".into(),
            len: time.len(),
            expected: 2,
        });
    }
    if let Some(i) = time.iter().position(|t| !t.is_finite()) {
        return Err(ModalError::NonFinite {
            channel: "time_s".into(),
            index: i,
        });
    }

    let segments: Vec<std::ops::Range<usize>> = match blow_col {
        None => std::iter::once(0..time.len()).collect(),
        Some(_) => {
            let mut segs = Vec::new();
            let mut start = 0;
            for i in 1..=blow_ids.len() {
                if i == blow_ids.len() || blow_ids[i] != blow_ids[i - 1] {
                    if segs
                        .iter()
                        .any(|s: &std::ops::Range<usize>| blow_ids[s.start] == blow_ids[start])
                    {
                        return Err(ModalError::Parse {
                            line: line_of[start],
                            field: "blow".into(),
                            reason: format!("blow {} is not contiguous", blow_ids[start]),
                        });
                    }
                    if blow_ids[start] < 1 {
                        return Err(ModalError::Parse {
                            line: line_of[start],
                            field: "blow".into(),
                            reason: "blow numbers start at 1".into(),
                        });
                    }
                    segs.push(start..i);
                    start = i;
                }
            }
            segs
        }
    };
    let (sample_rate_hz, timing) = fit_sample_rate(&names[time_col], time, resolution_s, &segments, |i| line_of[i])?;
    if let Some(stated) = sidecar.and_then(|s| s.sample_rate_hz) {
        if (stated - sample_rate_hz).abs() > STATED_RATE_TOLERANCE * stated {
            return Err(ModalError::SampleRateMismatch {
                channel: format!("{name}:time_s"),
                rate_hz: sample_rate_hz,
                expected_hz: stated,
                expected_from: "the sidecar".into(),
            });
        }
    }

    let mut force = None;
    let mut responses = Vec::new();
    for (i, (col, vals)) in columns.iter().zip(values.iter_mut()).enumerate() {
        match col {
            Column::Force(unit) => {
                force = Some(Channel {
                    name: names[i].clone(),
                    unit: *unit,
                    sensitivity_mv_per_unit: sidecar.and_then(|s| s.force.sensitivity_mv_per_n),
                    samples: std::mem::take(vals),
                })
            }
            Column::Response(id, unit) => {
                let sens = sidecar.and_then(|s| s.response_sensitivity(id));
                if responses.iter().any(|r: &ResponseChannel| &r.id == id) {
                    return Err(ModalError::BadColumn {
                        column: names[i].clone(),
                        reason: format!("second column for channel {id}"),
                    });
                }
                responses.push(ResponseChannel {
                    id: id.clone(),
                    channel: Channel {
                        name: names[i].clone(),
                        unit: *unit,
                        sensitivity_mv_per_unit: sens,
                        samples: std::mem::take(vals),
                    },
                })
            }
            _ => {}
        }
    }
    let rec = Recording {
        name: name.to_string(),
        sample_rate_hz,
        force: force.ok_or(ModalError::MissingForceChannel)?,
        reference: sidecar.map(Sidecar::reference).unwrap_or_else(default_reference),
        responses,
        blows: blow_col.map(|_| segments),
        timing: Some(timing),
    };
    rec.validate()?;
    rec.into_physical()
}

/// The fitted sample rate of a CSV recording from its `time_s` (and `blow`) columns alone.
pub fn csv_sample_rate(text: &str) -> Result<f64> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or(ModalError::MissingColumn {
        column: "time_s".into(),
    })?;
    let names: Vec<&str> = header
        .trim_start_matches('\u{feff}')
        .split(',')
        .map(str::trim)
        .collect();
    let time_col = names
        .iter()
        .position(|n| *n == "time_s")
        .ok_or(ModalError::MissingColumn {
            column: "time_s".into(),
        })?;
    let blow_col = names.iter().position(|n| *n == "blow");
    let (mut time, mut line_of, mut segments) = (Vec::new(), Vec::new(), Vec::new());
    let mut resolution_s = f64::INFINITY;
    let mut last_blow = None;
    for (line_no, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let field = |i: usize| fields.get(i).copied().unwrap_or("");
        let t: f64 = field(time_col).parse().map_err(|_| ModalError::Parse {
            line: line_no + 1,
            field: "time_s".into(),
            reason: format!("`{}` is not a number", field(time_col)),
        })?;
        let blow = blow_col.map(|b| field(b).to_string());
        if segments.is_empty() || blow != last_blow {
            segments.push(time.len()..time.len());
            last_blow = blow;
        }
        resolution_s = resolution_s.min(printed_resolution(field(time_col)));
        time.push(t);
        line_of.push(line_no + 1);
        if let Some(s) = segments.last_mut() {
            s.end = time.len();
        }
    }
    fit_sample_rate("time_s", &time, resolution_s, &segments, |i| line_of[i]).map(|(fs, _)| fs)
}

/// Writes a recording in SI units as CSV (with a `blow` column when segmented).
pub fn write_csv_recording(rec: &Recording) -> String {
    let mut out = String::new();
    let segmented = rec.blows.is_some();
    if segmented {
        out.push_str("blow,");
    }
    out.push_str("time_s,force_n");
    for r in &rec.responses {
        let _ = write!(out, ",{}", r.id);
    }
    out.push('\n');
    let whole = 0..rec.len();
    let segs: &[std::ops::Range<usize>] = rec.blows.as_deref().unwrap_or(std::slice::from_ref(&whole));
    for (b, seg) in segs.iter().enumerate() {
        for i in seg.clone() {
            if segmented {
                let _ = write!(out, "{},", b + 1);
            }
            // Shortest round-trip form: a fixed number of decimals rounds the
            // clock of high rates (1/51200 s has 11) and skews the fitted rate.
            let _ = write!(
                out,
                "{},{:.6e}",
                (i - seg.start) as f64 / rec.sample_rate_hz,
                rec.force.samples[i]
            );
            for r in &rec.responses {
                let _ = write!(out, ",{:.5e}", r.channel.samples[i]);
            }
            out.push('\n');
        }
    }
    out
}
