//! Reading UFF datasets 58/58b (other datasets are skipped by number).

use super::{Abscissa, Ordinate, Uff58, UffAxis, UffDataset};
use crate::error::{ModalError, Result};
use crate::frf::C64;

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
