//! Universal File Format (UFF/UNV) datasets 58 (function at a DOF: time
//! series or FRF) in ASCII and binary (58b) form, read and written, and
//! dataset 55 (data at nodes) written for mode shapes. Layouts follow the
//! I-DEAS specification as implemented by pyuff (the reference used for the
//! test fixtures): fixed-width records 1-11, then the ordinate data
//! (6E13.5 single, 4E20.12 double; uneven abscissa interleaves x). Dataset
//! 58b's header line gives byte order, float format, ASCII line count and
//! the byte length of the binary block. Parsed from `&[u8]`; no file IO.

use std::fmt::Write as _;

use crate::error::{ModalError, Result};
use crate::frf::{FrfChannel, FrfData, FrfKind, C64};
use crate::lsfd::LsfdResult;
use crate::recording::{Axis, Channel, ChannelId, PointId, Recording, ResponseChannel, SignalUnit};

/// One axis description (records 8-11 of dataset 58).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct UffAxis {
    /// Specific data type (e.g. 18 frequency, 17 time, 12 acceleration, 13 excitation force).
    pub spec_data_type: i32,
    /// Length unit exponent.
    pub len_unit_exp: i32,
    /// Force unit exponent.
    pub force_unit_exp: i32,
    /// Temperature unit exponent.
    pub temp_unit_exp: i32,
    /// Axis label.
    pub label: String,
    /// Units label.
    pub units_label: String,
}

/// Abscissa of a dataset 58.
#[derive(Debug, Clone, PartialEq)]
pub enum Abscissa {
    /// Evenly spaced: first value and increment.
    Even {
        /// First abscissa value.
        min: f64,
        /// Increment.
        inc: f64,
    },
    /// Explicit abscissa values.
    Uneven(Vec<f64>),
}

/// Ordinate values of a dataset 58.
#[derive(Debug, Clone, PartialEq)]
pub enum Ordinate {
    /// Real values.
    Real(Vec<f64>),
    /// Complex values.
    Complex(Vec<C64>),
}

impl Ordinate {
    fn len(&self) -> usize {
        match self {
            Ordinate::Real(v) => v.len(),
            Ordinate::Complex(v) => v.len(),
        }
    }
}

/// A dataset 58: a function (time response, FRF, spectrum) at one DOF pair.
#[derive(Debug, Clone, PartialEq)]
pub struct Uff58 {
    /// ID lines 1-5.
    pub id: [String; 5],
    /// Function type: 1 time response, 4 frequency response function, ...
    pub func_type: i32,
    /// Function id.
    pub func_id: i32,
    /// Version number.
    pub version: i32,
    /// Load case.
    pub load_case: i32,
    /// Response entity name.
    pub response_entity: String,
    /// Response node.
    pub response_node: i64,
    /// Response direction (1 +X, 2 +Y, 3 +Z, negative for -; 0 scalar).
    pub response_dir: i32,
    /// Reference entity name.
    pub reference_entity: String,
    /// Reference node.
    pub reference_node: i64,
    /// Reference direction.
    pub reference_dir: i32,
    /// Whether values are stored in double precision.
    pub double: bool,
    /// Abscissa.
    pub abscissa: Abscissa,
    /// Z-axis value.
    pub z_axis_value: f64,
    /// Abscissa, ordinate numerator, ordinate denominator and z axes.
    pub axes: [UffAxis; 4],
    /// The values.
    pub data: Ordinate,
}

/// A dataset found in a UFF file.
#[derive(Debug, Clone, PartialEq)]
pub enum UffDataset {
    /// Dataset 58 or 58b.
    Function(Box<Uff58>),
    /// Any other dataset, skipped (its number).
    Other(u32),
}

fn field(line: &str, start: usize, width: usize) -> &str {
    let b = line.as_bytes();
    if start >= b.len() {
        return "";
    }
    let end = (start + width).min(b.len());
    std::str::from_utf8(&b[start..end]).unwrap_or("").trim()
}

struct Lines<'a> {
    bytes: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Lines<'a> {
    fn next_line(&mut self) -> Option<String> {
        if self.pos >= self.bytes.len() {
            return None;
        }
        let rest = &self.bytes[self.pos..];
        let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        let raw = &rest[..end];
        self.pos += (end + 1).min(rest.len());
        self.line += 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        Some(match std::str::from_utf8(raw) {
            Ok(s) => s.to_string(),
            Err(_) => raw.iter().map(|&b| b as char).collect(),
        })
    }
}

fn is_delimiter(line: &str) -> bool {
    line.trim() == "-1"
}

fn int(line: &str, start: usize, width: usize, dataset: u32, at: usize, name: &str) -> Result<i64> {
    let f = field(line, start, width);
    if f.is_empty() {
        return Ok(0);
    }
    f.parse().map_err(|_| ModalError::BadUff {
        dataset,
        line: at,
        reason: format!("{name}: `{f}` is not an integer"),
    })
}

fn real(line: &str, start: usize, width: usize, dataset: u32, at: usize, name: &str) -> Result<f64> {
    let f = field(line, start, width);
    if f.is_empty() {
        return Ok(0.0);
    }
    f.replace(['D', 'd'], "e").parse().map_err(|_| ModalError::BadUff {
        dataset,
        line: at,
        reason: format!("{name}: `{f}` is not a number"),
    })
}

/// Parses every dataset of a UFF file (58 and 58b decoded, others skipped).
pub fn parse_uff(bytes: &[u8]) -> Result<Vec<UffDataset>> {
    let mut lines = Lines { bytes, pos: 0, line: 0 };
    let mut out = Vec::new();
    while let Some(l) = lines.next_line() {
        if l.trim().is_empty() {
            continue;
        }
        if !is_delimiter(&l) {
            return Err(ModalError::BadUff {
                dataset: 0,
                line: lines.line,
                reason: format!("expected `    -1`, found `{}`", l.trim()),
            });
        }
        let start = lines.line;
        let Some(head) = lines.next_line() else {
            return Err(ModalError::TruncatedUff {
                dataset: 0,
                line: start,
                reason: "file ends after a delimiter".into(),
            });
        };
        let number_text = field(&head, 0, 6);
        let number: u32 = number_text.parse().map_err(|_| ModalError::BadUff {
            dataset: 0,
            line: lines.line,
            reason: format!("`{number_text}` is not a dataset number"),
        })?;
        let binary = head.as_bytes().get(6).is_some_and(|c| c.eq_ignore_ascii_case(&b'b'));
        if number == 58 {
            out.push(UffDataset::Function(Box::new(parse58(
                &mut lines, &head, binary, start,
            )?)));
        } else {
            loop {
                match lines.next_line() {
                    Some(l) if is_delimiter(&l) => break,
                    Some(_) => {}
                    None => {
                        return Err(ModalError::TruncatedUff {
                            dataset: number,
                            line: start,
                            reason: "no closing `-1`".into(),
                        })
                    }
                }
            }
            out.push(UffDataset::Other(number));
        }
    }
    Ok(out)
}

fn parse58(lines: &mut Lines<'_>, head: &str, binary: bool, start: usize) -> Result<Uff58> {
    const DS: u32 = 58;
    let truncated = |reason: &str| ModalError::TruncatedUff {
        dataset: DS,
        line: start,
        reason: reason.to_string(),
    };
    let (mut byte_order, mut n_bytes) = (1, 0usize);
    if binary {
        byte_order = int(head, 7, 6, DS, start + 1, "byte ordering")?;
        let fp = int(head, 13, 6, DS, start + 1, "floating-point format")?;
        if fp != 2 {
            return Err(ModalError::BadUff {
                dataset: DS,
                line: start + 1,
                reason: format!("floating-point format {fp} (only 2 = IEEE 754)"),
            });
        }
        n_bytes = int(head, 31, 12, DS, start + 1, "byte count")? as usize;
    }
    let mut rec = Vec::with_capacity(11);
    for _ in 0..11 {
        rec.push(
            lines
                .next_line()
                .ok_or_else(|| truncated("header records 1-11 incomplete"))?,
        );
    }
    let at = start + 2;
    let r6 = &rec[5];
    let r7 = &rec[6];
    let ord_type = int(r7, 0, 10, DS, at + 6, "ordinate data type")?;
    let num_pts = int(r7, 10, 10, DS, at + 6, "number of points")?;
    let even = int(r7, 20, 10, DS, at + 6, "abscissa spacing")? == 1;
    let (is_complex, double) = match ord_type {
        2 => (false, false),
        4 => (false, true),
        5 => (true, false),
        6 => (true, true),
        t => {
            return Err(ModalError::BadUff {
                dataset: DS,
                line: at + 6,
                reason: format!("ordinate data type {t}"),
            })
        }
    };
    if num_pts < 0 {
        return Err(ModalError::BadUff {
            dataset: DS,
            line: at + 6,
            reason: format!("{num_pts} points"),
        });
    }
    let num_pts = num_pts as usize;
    let per_point = (if is_complex { 2 } else { 1 }) + usize::from(!even);
    let n_values = num_pts.checked_mul(per_point).ok_or(ModalError::BadUff {
        dataset: DS,
        line: at + 6,
        reason: format!("{num_pts} points"),
    })?;
    let axis = |r: &str, i: usize| -> Result<UffAxis> {
        Ok(UffAxis {
            spec_data_type: int(r, 0, 10, DS, at + i, "specific data type")? as i32,
            len_unit_exp: int(r, 10, 5, DS, at + i, "length unit exponent")? as i32,
            force_unit_exp: int(r, 15, 5, DS, at + i, "force unit exponent")? as i32,
            temp_unit_exp: int(r, 20, 5, DS, at + i, "temperature unit exponent")? as i32,
            label: field(r, 25, 21).to_string(),
            units_label: field(r, 46, 21).to_string(),
        })
    };
    let values: Vec<f64> = if binary {
        // The point count of record 7 is authoritative: pyuff writes the
        // header's byte count as points x 8 even for complex data.
        let width = if double { 8 } else { 4 };
        let needed = n_values
            .checked_mul(width)
            .ok_or_else(|| truncated("byte count overflows"))?;
        let begin = lines.pos;
        let end = begin
            .checked_add(needed)
            .filter(|&e| e <= lines.bytes.len())
            .ok_or_else(|| {
                truncated(&format!(
                    "binary block of {needed} bytes (header: {n_bytes}) is cut short"
                ))
            })?;
        let block = &lines.bytes[begin..end];
        let vals = (0..n_values)
            .map(|i| {
                let b = &block[i * width..(i + 1) * width];
                match (double, byte_order == 2) {
                    (true, false) => f64::from_le_bytes(b.try_into().expect("8 bytes")),
                    (true, true) => f64::from_be_bytes(b.try_into().expect("8 bytes")),
                    (false, false) => f32::from_le_bytes(b.try_into().expect("4 bytes")) as f64,
                    (false, true) => f32::from_be_bytes(b.try_into().expect("4 bytes")) as f64,
                }
            })
            .collect();
        lines.pos = end;
        match lines.next_line() {
            Some(l) if l.trim().is_empty() => match lines.next_line() {
                Some(l) if is_delimiter(&l) => {}
                _ => return Err(truncated("no closing `-1` after the binary block")),
            },
            Some(l) if is_delimiter(&l) => {}
            _ => return Err(truncated("no closing `-1` after the binary block")),
        }
        vals
    } else {
        let widths: &[usize] = match (double, even, is_complex) {
            (false, _, _) => &[13],
            (true, true, _) => &[20],
            (true, false, false) => &[13, 20],
            (true, false, true) => &[13, 20, 20],
        };
        let mut vals = Vec::with_capacity(n_values.min(1 << 20));
        loop {
            let l = lines
                .next_line()
                .ok_or_else(|| truncated(&format!("{} of {} values before end of file", vals.len(), n_values)))?;
            if is_delimiter(&l) {
                break;
            }
            let mut pos = 0;
            let mut k = 0;
            while pos < l.len() {
                let w = widths[k % widths.len()];
                let f = field(&l, pos, w);
                if !f.is_empty() {
                    vals.push(
                        f.replace(['D', 'd'], "e")
                            .parse::<f64>()
                            .map_err(|_| ModalError::BadUff {
                                dataset: DS,
                                line: lines.line,
                                reason: format!("`{f}` is not a number"),
                            })?,
                    );
                }
                pos += w;
                k += 1;
            }
        }
        vals
    };
    if values.len() < n_values {
        return Err(truncated(&format!("{} of {} values", values.len(), n_values)));
    }
    let (abscissa, data) = if even {
        let data = if is_complex {
            Ordinate::Complex(values.chunks(2).take(num_pts).map(|c| C64::new(c[0], c[1])).collect())
        } else {
            Ordinate::Real(values[..num_pts].to_vec())
        };
        (
            Abscissa::Even {
                min: real(r7, 30, 13, DS, at + 6, "abscissa minimum")?,
                inc: real(r7, 43, 13, DS, at + 6, "abscissa increment")?,
            },
            data,
        )
    } else {
        let chunks = values.chunks(per_point).take(num_pts);
        let x = chunks.clone().map(|c| c[0]).collect();
        let data = if is_complex {
            Ordinate::Complex(chunks.map(|c| C64::new(c[1], c[2])).collect())
        } else {
            Ordinate::Real(chunks.map(|c| c[1]).collect())
        };
        (Abscissa::Uneven(x), data)
    };
    Ok(Uff58 {
        id: [
            rec[0].trim_end().to_string(),
            rec[1].trim_end().to_string(),
            rec[2].trim_end().to_string(),
            rec[3].trim_end().to_string(),
            rec[4].trim_end().to_string(),
        ],
        func_type: int(r6, 0, 5, DS, at + 5, "function type")? as i32,
        func_id: int(r6, 5, 10, DS, at + 5, "function id")? as i32,
        version: int(r6, 15, 5, DS, at + 5, "version")? as i32,
        load_case: int(r6, 20, 10, DS, at + 5, "load case")? as i32,
        response_entity: field(r6, 30, 11).to_string(),
        response_node: int(r6, 41, 10, DS, at + 5, "response node")?,
        response_dir: int(r6, 51, 4, DS, at + 5, "response direction")? as i32,
        reference_entity: field(r6, 55, 11).to_string(),
        reference_node: int(r6, 66, 10, DS, at + 5, "reference node")?,
        reference_dir: int(r6, 76, 4, DS, at + 5, "reference direction")? as i32,
        double,
        abscissa,
        z_axis_value: real(r7, 56, 13, DS, at + 6, "z axis value")?,
        axes: [
            axis(&rec[7], 7)?,
            axis(&rec[8], 8)?,
            axis(&rec[9], 9)?,
            axis(&rec[10], 10)?,
        ],
        data,
    })
}

/// C-style `%W.Pe` (two-digit signed exponent), right-aligned in `width`.
fn fmt_e(x: f64, width: usize, prec: usize) -> String {
    if !x.is_finite() {
        return format!("{x:>width$}");
    }
    let s = format!("{x:.prec$e}");
    let (mant, exp) = s.split_once('e').expect("`e` format has an exponent");
    let e: i32 = exp.parse().expect("exponent is an integer");
    let body = format!("{mant}e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs());
    format!("{body:>width$}")
}

impl Uff58 {
    /// Abscissa values.
    pub fn x(&self) -> Vec<f64> {
        match &self.abscissa {
            Abscissa::Even { min, inc } => (0..self.data.len()).map(|i| min + i as f64 * inc).collect(),
            Abscissa::Uneven(x) => x.clone(),
        }
    }
}

/// Writes one dataset 58 (ASCII) or 58b (binary, little-endian doubles as pyuff writes).
pub fn write_uff58(ds: &Uff58, binary: bool) -> Vec<u8> {
    let even = matches!(ds.abscissa, Abscissa::Even { .. });
    let is_complex = matches!(ds.data, Ordinate::Complex(_));
    let double = ds.double || binary;
    let ord_type = match (is_complex, double) {
        (false, false) => 2,
        (false, true) => 4,
        (true, false) => 5,
        (true, true) => 6,
    };
    let n = ds.data.len();
    let x = ds.x();
    let mut values = Vec::with_capacity(3 * n);
    for i in 0..n {
        if !even {
            values.push(x[i]);
        }
        match &ds.data {
            Ordinate::Real(v) => values.push(v[i]),
            Ordinate::Complex(v) => {
                values.push(v[i].re);
                values.push(v[i].im);
            }
        }
    }
    let mut s = String::new();
    let _ = write!(s, "{:>6}\n{:>6}", -1, 58);
    if binary {
        let n_bytes = values.len() * 8;
        let _ = writeln!(
            s,
            "b{:>6}{:>6}{:>12}{:>12}{:>6}{:>6}{:>12}{:>12}",
            1, 2, 11, n_bytes, 0, 0, 0, 0
        );
    } else {
        let _ = writeln!(s, "{:>74}", " ");
    }
    for id in &ds.id {
        let _ = writeln!(s, "{:<80}", if id.is_empty() { "NONE" } else { id });
    }
    let name = |e: &str| {
        if e.is_empty() {
            "NONE".to_string()
        } else {
            e.to_string()
        }
    };
    let _ = writeln!(
        s,
        "{:>5}{:>10}{:>5}{:>10} {:>10}{:>10}{:>4} {:>10}{:>10}{:>4}",
        ds.func_type,
        ds.func_id,
        ds.version,
        ds.load_case,
        name(&ds.response_entity),
        ds.response_node,
        ds.response_dir,
        name(&ds.reference_entity),
        ds.reference_node,
        ds.reference_dir
    );
    let (min, inc) = match ds.abscissa {
        Abscissa::Even { min, inc } => (min, inc),
        Abscissa::Uneven(_) => (0.0, 0.0),
    };
    let _ = writeln!(
        s,
        "{:>10}{:>10}{:>10}{}{}{}",
        ord_type,
        n,
        i32::from(even),
        fmt_e(min, 13, 5),
        fmt_e(inc, 13, 5),
        fmt_e(ds.z_axis_value, 13, 5)
    );
    for a in &ds.axes {
        let _ = writeln!(
            s,
            "{:>10}{:>5}{:>5}{:>5} {:<20} {:<20}",
            a.spec_data_type,
            a.len_unit_exp,
            a.force_unit_exp,
            a.temp_unit_exp,
            name(&a.label),
            name(&a.units_label)
        );
    }
    let mut out = s.into_bytes();
    if binary {
        for v in &values {
            out.extend_from_slice(&v.to_le_bytes());
        }
    } else {
        let mut body = String::new();
        let (widths, prec, per_line): (&[usize], &[usize], usize) = match (double, even, is_complex) {
            (false, _, _) => (&[13], &[5], 6),
            (true, true, _) => (&[20], &[11], 4),
            (true, false, false) => (&[13, 20], &[5, 11], 4),
            (true, false, true) => (&[13, 20, 20], &[5, 11, 11], 3),
        };
        for (i, v) in values.iter().enumerate() {
            let k = i % widths.len();
            body.push_str(&fmt_e(*v, widths[k], prec[k]));
            if (i + 1) % per_line == 0 || i + 1 == values.len() {
                body.push('\n');
            }
        }
        out.extend_from_slice(body.as_bytes());
    }
    out.extend_from_slice(format!("{:>6}\n", -1).as_bytes());
    out
}

/// UFF direction code of an axis (1 X, 2 Y, 3 Z).
pub fn direction_code(axis: Axis) -> i32 {
    match axis {
        Axis::X => 1,
        Axis::Y => 2,
        Axis::Z => 3,
    }
}

fn axis_of(code: i32, dataset_line: &str) -> Result<Axis> {
    match code.abs() {
        1 => Ok(Axis::X),
        2 => Ok(Axis::Y),
        3 => Ok(Axis::Z),
        c => Err(ModalError::BadUff {
            dataset: 58,
            line: 0,
            reason: format!("{dataset_line}: direction {c} is not a translation"),
        }),
    }
}

/// Node number of a point id: its trailing digits (`p7` -> 7), else its position in `points` + 1.
pub fn node_number(point: &PointId, points: &[PointId]) -> i64 {
    let digits: String = point
        .0
        .chars()
        .rev()
        .take_while(|c| c.is_ascii_digit())
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    digits
        .parse()
        .unwrap_or_else(|_| points.iter().position(|p| p == point).map_or(0, |i| i as i64 + 1))
}

fn axis_record(spec: i32, len: i32, force: i32, label: &str, units: &str) -> UffAxis {
    UffAxis {
        spec_data_type: spec,
        len_unit_exp: len,
        force_unit_exp: force,
        temp_unit_exp: 0,
        label: label.into(),
        units_label: units.into(),
    }
}

/// Datasets 58 (function type 4, FRF) for every channel of `frfs`.
pub fn uff58_from_frfs(frfs: &FrfData, title: &str) -> Vec<Uff58> {
    let mut points: Vec<PointId> = frfs
        .channels
        .iter()
        .flat_map(|c| [c.response.point.clone(), c.reference.point.clone()])
        .collect();
    points.sort();
    points.dedup();
    let inc = if frfs.freq_hz.len() > 1 {
        frfs.freq_hz[1] - frfs.freq_hz[0]
    } else {
        0.0
    };
    let even = frfs
        .freq_hz
        .windows(2)
        .all(|w| ((w[1] - w[0]) - inc).abs() <= 1e-9 * inc.abs().max(1.0));
    let (spec, len, units) = match frfs.kind {
        FrfKind::Receptance => (8, 1, "m"),
        FrfKind::Mobility => (11, 1, "m/s"),
        FrfKind::Accelerance => (12, 1, "m/s^2"),
    };
    frfs.channels
        .iter()
        .map(|c| Uff58 {
            id: [
                title.to_string(),
                format!("{}/{}", c.response, c.reference),
                String::new(),
                String::new(),
                String::new(),
            ],
            func_type: 4,
            func_id: 0,
            version: 0,
            load_case: 0,
            response_entity: c.response.point.0.chars().take(10).collect(),
            response_node: node_number(&c.response.point, &points),
            response_dir: direction_code(c.response.axis),
            reference_entity: c.reference.point.0.chars().take(10).collect(),
            reference_node: node_number(&c.reference.point, &points),
            reference_dir: direction_code(c.reference.axis),
            double: true,
            abscissa: if even {
                Abscissa::Even {
                    min: frfs.freq_hz[0],
                    inc,
                }
            } else {
                Abscissa::Uneven(frfs.freq_hz.clone())
            },
            z_axis_value: 0.0,
            axes: [
                axis_record(18, 0, 0, "Frequency", "Hz"),
                axis_record(spec, len, 0, "Response", units),
                axis_record(13, 0, 1, "Force", "N"),
                axis_record(0, 0, 0, "NONE", "NONE"),
            ],
            data: Ordinate::Complex(c.h.clone()),
        })
        .collect()
}

/// Writes all FRFs of `frfs` as consecutive datasets 58 (or 58b).
pub fn write_frfs_uff58(frfs: &FrfData, title: &str, binary: bool) -> Vec<u8> {
    uff58_from_frfs(frfs, title)
        .iter()
        .flat_map(|d| write_uff58(d, binary))
        .collect()
}

/// FRFs (function type 4) of UFF datasets as one set; point ids are the node numbers.
pub fn frfs_from_uff58(datasets: &[Uff58]) -> Result<FrfData> {
    let frf: Vec<&Uff58> = datasets.iter().filter(|d| d.func_type == 4).collect();
    let first = frf.first().ok_or(ModalError::BadUff {
        dataset: 58,
        line: 0,
        reason: "no FRF (function type 4) dataset".into(),
    })?;
    let freq_hz = first.x();
    let kind = match first.axes[1].spec_data_type {
        8 => FrfKind::Receptance,
        11 => FrfKind::Mobility,
        12 => FrfKind::Accelerance,
        t => {
            return Err(ModalError::UnknownUnit {
                channel: first.id[1].clone(),
                unit: format!("UFF ordinate specific data type {t}"),
            })
        }
    };
    let mut channels = Vec::new();
    for d in frf {
        let name = format!(
            "{}:{}/{}:{}",
            d.response_node, d.response_dir, d.reference_node, d.reference_dir
        );
        let Ordinate::Complex(h) = &d.data else {
            return Err(ModalError::BadUff {
                dataset: 58,
                line: 0,
                reason: format!("FRF {name} has real ordinates"),
            });
        };
        if h.len() != freq_hz.len() {
            return Err(ModalError::FrfShape {
                channel: name,
                len: h.len(),
                expected: freq_hz.len(),
            });
        }
        channels.push(FrfChannel {
            response: ChannelId {
                point: PointId(d.response_node.to_string()),
                axis: axis_of(d.response_dir, &name)?,
            },
            reference: ChannelId {
                point: PointId(d.reference_node.to_string()),
                axis: axis_of(d.reference_dir, &name)?,
            },
            h: h.clone(),
            coherence: None,
        });
    }
    let data = FrfData {
        freq_hz,
        kind,
        channels,
        added_decay_per_s: 0.0,
        force_autospectrum: None,
    };
    data.validate()?;
    Ok(data)
}

/// A recording from time-series datasets 58 (function type 1): the force is
/// the one with ordinate type 13 (excitation force), responses type 12
/// (acceleration, m/s^2) or 0/1 with a `g` or `m/s^2` units label.
pub fn recording_from_uff58(name: &str, datasets: &[Uff58]) -> Result<Recording> {
    let series: Vec<&Uff58> = datasets.iter().filter(|d| d.func_type == 1).collect();
    let mut force: Option<(Channel, ChannelId)> = None;
    let mut responses = Vec::new();
    let mut rate: Option<(f64, String)> = None;
    for d in series {
        let label = format!(
            "{}:{}{}",
            name,
            d.response_node,
            match d.response_dir {
                1 | -1 => "x",
                2 | -2 => "y",
                _ => "z",
            }
        );
        let inc = match d.abscissa {
            Abscissa::Even { inc, .. } if inc > 0.0 => inc,
            _ => {
                return Err(ModalError::IrregularTime {
                    row: 0,
                    dt_s: f64::NAN,
                    expected_s: f64::NAN,
                })
            }
        };
        let fs = 1.0 / inc;
        match &rate {
            Some((r, _)) if (r - fs).abs() > 1e-6 * r => {
                return Err(ModalError::SampleRateMismatch {
                    channel: label,
                    rate_hz: fs,
                    expected_hz: *r,
                })
            }
            None => rate = Some((fs, label.clone())),
            _ => {}
        }
        let Ordinate::Real(v) = &d.data else {
            return Err(ModalError::BadUff {
                dataset: 58,
                line: 0,
                reason: format!("time series {label} is complex"),
            });
        };
        let sign = if d.response_dir < 0 { -1.0 } else { 1.0 };
        let samples: Vec<f64> = v.iter().map(|x| x * sign).collect();
        let units = d.axes[1].units_label.trim();
        let id = ChannelId {
            point: PointId(d.response_node.to_string()),
            axis: axis_of(d.response_dir, &label)?,
        };
        match d.axes[1].spec_data_type {
            13 => {
                let unit = if units.is_empty() || units == "NONE" {
                    SignalUnit::Newton
                } else {
                    SignalUnit::parse(&label, units)?
                };
                force = Some((
                    Channel {
                        name: label,
                        unit,
                        sensitivity_mv_per_unit: None,
                        samples,
                    },
                    id,
                ));
            }
            12 | 0 | 1 => {
                let unit = if units.is_empty() || units == "NONE" {
                    if d.axes[1].spec_data_type == 12 {
                        SignalUnit::MetrePerSecond2
                    } else {
                        return Err(ModalError::UnknownUnit {
                            channel: label,
                            unit: "no units label".into(),
                        });
                    }
                } else {
                    SignalUnit::parse(&label, units)?
                };
                responses.push(ResponseChannel {
                    id,
                    channel: Channel {
                        name: label,
                        unit,
                        sensitivity_mv_per_unit: None,
                        samples,
                    },
                });
            }
            t => {
                return Err(ModalError::UnknownUnit {
                    channel: label,
                    unit: format!("UFF ordinate specific data type {t}"),
                })
            }
        }
    }
    let (force, reference) = force.ok_or(ModalError::MissingForceChannel)?;
    let rec = Recording {
        name: name.to_string(),
        sample_rate_hz: rate.map_or(0.0, |r| r.0),
        force,
        reference,
        responses,
        blows: None,
    };
    rec.validate()?;
    rec.into_physical()
}

/// Dataset 55 (data at nodes) for each identified mode: analysis type 3
/// (complex eigenvalue), 3 translations per node, complex residues as the
/// shape, eigenvalue lambda_r in record 8. Node numbers as `node_number`.
pub fn write_uff55(fit: &LsfdResult, title: &str) -> String {
    let mut points: Vec<PointId> = fit.channels.iter().map(|(r, _)| r.point.clone()).collect();
    points.sort();
    points.dedup();
    let mut s = String::new();
    for (r, lambda) in fit.poles.iter().enumerate() {
        let _ = writeln!(s, "{:>6}\n{:>6}{:>74}", -1, 55, " ");
        for id in [
            title.to_string(),
            format!("mode {}", r + 1),
            "NONE".into(),
            "NONE".into(),
            "NONE".into(),
        ] {
            let _ = writeln!(s, "{id:<80}");
        }
        let _ = writeln!(s, "{:>10}{:>10}{:>10}{:>10}{:>10}{:>10}", 1, 3, 2, 8, 5, 3);
        let _ = writeln!(s, "{:>10}{:>10}{:>10}{:>10}", 2, 6, 1, r + 1);
        let _ = writeln!(
            s,
            "{}{}{}{}{}{}",
            fmt_e(lambda.re, 13, 5),
            fmt_e(lambda.im, 13, 5),
            fmt_e(0.0, 13, 5),
            fmt_e(0.0, 13, 5),
            fmt_e(0.0, 13, 5),
            fmt_e(0.0, 13, 5)
        );
        for p in &points {
            let mut v = [C64::new(0.0, 0.0); 3];
            for (c, (resp, _)) in fit.channels.iter().enumerate() {
                if &resp.point == p {
                    v[direction_code(resp.axis) as usize - 1] = fit.residues[r][c];
                }
            }
            let _ = writeln!(s, "{:>10}", node_number(p, &points));
            let _ = writeln!(
                s,
                "{}",
                v.iter()
                    .map(|c| fmt_e(c.re, 13, 5) + &fmt_e(c.im, 13, 5))
                    .collect::<String>()
            );
        }
        let _ = writeln!(s, "{:>6}", -1);
    }
    s
}
