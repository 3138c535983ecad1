//! Recordings of lab acquisition software (NI LabVIEW LVM text, NI TDMS in
//! `tdms`): named channels with their unit and sensitivity as the file
//! states them, one block per blow, turned into a [`Recording`]. The force
//! channel is the one whose name starts with `force` or `hammer`; responses
//! are named `acc_<point>_<axis>` or `<point>_<axis>` (`_`, `:` or blank
//! before the axis letter). Units as [`SignalUnit::parse`] spells them;
//! volts need a sensitivity from the file or the sidecar.

use crate::error::{ModalError, Result};
use crate::recording::{Axis, Channel, ChannelId, Recording, ResponseChannel, SignalUnit};
use crate::sidecar::{default_reference, Sidecar};
use crate::timing::{fit_sample_rate, printed_resolution, Timing};

/// One channel as a lab file holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct LabChannel {
    /// Channel name in the file.
    pub name: String,
    /// Unit string in the file (empty: physical default, N or m/s^2).
    pub unit: String,
    /// Sensitivity from the file's properties, mV per unit.
    pub sensitivity_mv_per_unit: Option<f64>,
    /// Samples of each blow (one block: a continuous record).
    pub blocks: Vec<Vec<f64>>,
}

/// Whether a channel name is the hammer's.
fn is_force(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    n.starts_with("force") || n.starts_with("hammer")
}

/// The point and axis of a response channel name.
pub fn response_id(name: &str) -> Option<ChannelId> {
    let rest = name.strip_prefix("acc_").unwrap_or(name).trim();
    let cut = rest.rfind(['_', ':', ' '])?;
    let (point, axis) = (rest[..cut].trim(), &rest[cut + 1..]);
    (!point.is_empty()).then_some(())?;
    Some(ChannelId::new(point, Axis::parse(axis)?))
}

/// Builds the recording: blocks of every channel must agree in number and length.
pub fn recording_from_lab(
    name: &str,
    sample_rate_hz: f64,
    timing: Option<Timing>,
    channels: Vec<LabChannel>,
    sidecar: Option<&Sidecar>,
) -> Result<Recording> {
    let found = channels
        .iter()
        .map(|c| c.name.as_str())
        .collect::<Vec<_>>()
        .join("`, `");
    let Some(first) = channels.first() else {
        return Err(ModalError::NoForceChannel { found });
    };
    let lens: Vec<usize> = first.blocks.iter().map(Vec::len).collect();
    let first_name = first.name.clone();
    let mut force = None;
    let mut responses = Vec::new();
    for c in channels {
        let l: Vec<usize> = c.blocks.iter().map(Vec::len).collect();
        if l != lens {
            return Err(ModalError::BadColumn {
                column: c.name.clone(),
                reason: format!("blocks of {l:?} samples, channel `{first_name}` has {lens:?}"),
            });
        }
        let unit = if c.unit.trim().is_empty() {
            None
        } else {
            Some(SignalUnit::parse(&c.name, &c.unit)?)
        };
        let samples: Vec<f64> = c.blocks.into_iter().flatten().collect();
        if is_force(&c.name) {
            if force.is_some() {
                return Err(ModalError::BadColumn {
                    column: c.name,
                    reason: "more than one force channel".into(),
                });
            }
            force = Some(Channel {
                sensitivity_mv_per_unit: c
                    .sensitivity_mv_per_unit
                    .or_else(|| sidecar.and_then(|s| s.force.sensitivity_mv_per_n)),
                name: c.name,
                unit: unit.unwrap_or(SignalUnit::Newton),
                samples,
            });
        } else {
            let id = response_id(&c.name).ok_or_else(|| ModalError::BadColumn {
                column: c.name.clone(),
                reason: "expected a force channel (force..., hammer...) or a response <point>_<axis>".into(),
            })?;
            if responses.iter().any(|r: &ResponseChannel| r.id == id) {
                return Err(ModalError::BadColumn {
                    column: c.name,
                    reason: format!("second channel for {id}"),
                });
            }
            responses.push(ResponseChannel {
                channel: Channel {
                    sensitivity_mv_per_unit: c
                        .sensitivity_mv_per_unit
                        .or_else(|| sidecar.and_then(|s| s.response_sensitivity(&id))),
                    name: c.name,
                    unit: unit.unwrap_or(SignalUnit::MetrePerSecond2),
                    samples,
                },
                id,
            });
        }
    }
    let blows = (lens.len() > 1).then(|| {
        let mut start = 0;
        lens.iter()
            .map(|&l| {
                start += l;
                start - l..start
            })
            .collect()
    });
    let rec = Recording {
        name: name.to_string(),
        sample_rate_hz,
        force: force.ok_or(ModalError::NoForceChannel { found })?,
        reference: sidecar.map(Sidecar::reference).unwrap_or_else(default_reference),
        responses,
        blows,
        timing,
    };
    rec.validate()?;
    rec.into_physical()
}

/// One segment of an LVM file: its header fields and data rows.
struct Segment {
    names: Vec<String>,
    units: Vec<String>,
    sensitivity: Vec<Option<f64>>,
    delta_x: Vec<f64>,
    /// (line number, fields) of every data row.
    rows: Vec<(usize, Vec<String>)>,
}

/// Parses LabVIEW Measurement (LVM) text: the file header, then per segment
/// (one blow) a header with `Y_Unit_Label`, `Delta_X` and an optional
/// `Sensitivity` row (mV per unit), the column-name row and the data.
/// Separator tab or comma as the header says, decimal point or comma;
/// `X_Columns` `No`, `One` or `Multi` (X columns are named `X_Value`). With
/// an X column the rate is fitted over its time stamps, else it is
/// 1 / `Delta_X`. A data row with the wrong number of fields is an error
/// naming the line and the first missing (or the extra) channel.
pub fn parse_lvm(name: &str, text: &str, sidecar: Option<&Sidecar>) -> Result<Recording> {
    let mut lines = text.lines().enumerate().peekable();
    let bad = |line: usize, reason: String| ModalError::Parse {
        line,
        field: "header".into(),
        reason,
    };
    match lines.next() {
        Some((_, l)) if l.trim_start_matches('\u{feff}').starts_with("LabVIEW Measurement") => {}
        _ => return Err(bad(1, "expected `LabVIEW Measurement` on the first line".into())),
    }
    let (mut sep, mut decimal_comma) = ('\t', false);
    let mut header_done = false;
    for (_, l) in lines.by_ref() {
        let (key, value) = l.split_once('\t').or_else(|| l.split_once(',')).unwrap_or((l, ""));
        let value = value.trim_end_matches('\t').trim();
        match key.trim() {
            "Separator" => sep = if value == "Comma" { ',' } else { '\t' },
            "Decimal_Separator" => decimal_comma = value.starts_with(','),
            "***End_of_Header***" => {
                header_done = true;
                break;
            }
            _ => {}
        }
    }
    if !header_done {
        return Err(bad(0, "no `***End_of_Header***` after the file header".into()));
    }
    let number = |s: &str| -> Option<f64> {
        let s = s.trim();
        if decimal_comma {
            s.replace(',', ".").parse().ok()
        } else {
            s.parse().ok()
        }
    };
    let mut segments: Vec<Segment> = Vec::new();
    while let Some(&(_, l)) = lines.peek() {
        if l.trim().is_empty() {
            lines.next();
            continue;
        }
        let mut seg = Segment {
            names: Vec::new(),
            units: Vec::new(),
            sensitivity: Vec::new(),
            delta_x: Vec::new(),
            rows: Vec::new(),
        };
        let mut closed = false;
        for (_, l) in lines.by_ref() {
            let f: Vec<&str> = l.split(sep).collect();
            match f[0].trim() {
                "Y_Unit_Label" => seg.units = f[1..].iter().map(|s| s.trim().to_string()).collect(),
                "Delta_X" => seg.delta_x = f[1..].iter().map(|s| number(s).unwrap_or(f64::NAN)).collect(),
                "Sensitivity" => seg.sensitivity = f[1..].iter().map(|s| number(s)).collect(),
                "***End_of_Header***" => {
                    closed = true;
                    break;
                }
                _ => {}
            }
        }
        let Some((i, names)) = lines.find(|(_, l)| !l.trim().is_empty()).filter(|_| closed) else {
            return Err(bad(
                0,
                "a segment header without `***End_of_Header***` and a column-name row".into(),
            ));
        };
        seg.names = names.split(sep).map(|s| s.trim().to_string()).collect();
        if seg.names.last().is_some_and(|n| n == "Comment" || n.is_empty()) {
            seg.names.pop();
        }
        if seg.names.is_empty() {
            return Err(bad(i + 1, "no column names".into()));
        }
        while let Some(&(i, l)) = lines.peek() {
            if l.trim().is_empty() || l.starts_with("Channels") {
                break;
            }
            let mut fields: Vec<String> = l.split(sep).map(|s| s.trim().to_string()).collect();
            // A trailing Comment field may be empty or absent.
            if fields.len() == seg.names.len() + 1 {
                fields.pop();
            }
            if fields.len() != seg.names.len() {
                let channel = seg
                    .names
                    .get(fields.len())
                    .cloned()
                    .unwrap_or_else(|| "(extra field)".into());
                return Err(ModalError::Parse {
                    line: i + 1,
                    field: channel,
                    reason: format!("{} fields, the column-name row has {}", fields.len(), seg.names.len()),
                });
            }
            seg.rows.push((i + 1, fields));
            lines.next();
        }
        segments.push(seg);
    }
    lvm_recording(name, &segments, &number, sidecar)
}

/// Channels and clock of the parsed LVM segments.
fn lvm_recording(
    name: &str,
    segments: &[Segment],
    number: &dyn Fn(&str) -> Option<f64>,
    sidecar: Option<&Sidecar>,
) -> Result<Recording> {
    let Some(first) = segments.first() else {
        return Err(ModalError::NoForceChannel { found: String::new() });
    };
    let y_cols: Vec<usize> = (0..first.names.len())
        .filter(|&c| first.names[c] != "X_Value")
        .collect();
    let x_col = first.names.iter().position(|n| n == "X_Value");
    let mut channels: Vec<LabChannel> = y_cols
        .iter()
        .enumerate()
        .map(|(k, &c)| LabChannel {
            name: first.names[c].clone(),
            unit: first.units.get(k).cloned().unwrap_or_default(),
            sensitivity_mv_per_unit: first.sensitivity.get(k).copied().flatten(),
            blocks: Vec::new(),
        })
        .collect();
    let (mut time, mut line_of, mut ranges) = (Vec::new(), Vec::new(), Vec::new());
    let mut resolution_s = f64::INFINITY;
    for seg in segments {
        if seg.names != first.names {
            return Err(ModalError::BadColumn {
                column: seg.names.join(","),
                reason: format!(
                    "segment columns differ from the first segment's {}",
                    first.names.join(",")
                ),
            });
        }
        let start = time.len();
        for ch in &mut channels {
            ch.blocks.push(Vec::with_capacity(seg.rows.len()));
        }
        for (line, fields) in &seg.rows {
            let parse = |c: usize| {
                number(&fields[c]).ok_or_else(|| ModalError::Parse {
                    line: *line,
                    field: seg.names[c].clone(),
                    reason: format!("`{}` is not a number", fields[c]),
                })
            };
            for (ch, &c) in channels.iter_mut().zip(&y_cols) {
                let v = parse(c)?;
                ch.blocks.last_mut().expect("block pushed").push(v);
            }
            if let Some(x) = x_col {
                time.push(parse(x)?);
                resolution_s = resolution_s.min(printed_resolution(&fields[x]));
                line_of.push(*line);
            }
        }
        ranges.push(start..time.len());
    }
    let (rate, timing) = if x_col.is_some() {
        let (r, t) = fit_sample_rate("X_Value", &time, resolution_s, &ranges, |i| line_of[i])?;
        (r, Some(t))
    } else {
        let dx = first
            .delta_x
            .iter()
            .copied()
            .find(|d| d.is_finite() && *d > 0.0)
            .ok_or_else(|| ModalError::MissingColumn {
                column: "Delta_X (or an X_Value column)".into(),
            })?;
        (1.0 / dx, None)
    };
    recording_from_lab(name, rate, timing, channels, sidecar)
}
