//! Plain-text FRF exports of acquisition systems (e.g. Data Physics
//! SignalCalc `Hxysv*.txt`): header lines, then one line per frequency with
//! frequency, real and imaginary part, separated by tabs, commas, semicolons
//! or blanks; CRLF or LF; any 8-bit encoding (bytes that are not UTF-8 are
//! read as Latin-1). The FRF kind is taken from the header's units when it
//! names them.

use crate::error::{ModalError, Result};
use crate::frf::{FrfChannel, FrfData, FrfKind, C64};
use crate::recording::ChannelId;

/// One FRF read from a text export.
#[derive(Debug, Clone, PartialEq)]
pub struct TextFrf {
    /// Header lines before the data, decoded.
    pub header: Vec<String>,
    /// FRF kind named by the header units, if recognised.
    pub kind: Option<FrfKind>,
    /// Frequency lines, Hz.
    pub freq_hz: Vec<f64>,
    /// FRF values.
    pub h: Vec<C64>,
}

fn decode(bytes: &[u8]) -> String {
    match std::str::from_utf8(bytes) {
        Ok(s) => s.trim_start_matches('\u{feff}').to_string(),
        Err(_) => bytes.iter().map(|&b| b as char).collect(),
    }
}

fn numbers(line: &str) -> Option<Vec<f64>> {
    let fields: Vec<&str> = line
        .split(|c: char| c == '\t' || c == ',' || c == ';' || c.is_whitespace())
        .filter(|f| !f.is_empty())
        .collect();
    if fields.is_empty() {
        return None;
    }
    fields.iter().map(|f| f.parse::<f64>().ok()).collect()
}

fn kind_from_header(header: &[String]) -> Option<FrfKind> {
    let text = header.join(" ").to_lowercase().replace(' ', "");
    if ["m/s²", "m/s^2", "m/s2", "ms-2", "(m/s²)"]
        .iter()
        .any(|p| text.contains(p))
        || text.contains("g/n")
    {
        Some(FrfKind::Accelerance)
    } else if text.contains("m/s") {
        Some(FrfKind::Mobility)
    } else if text.contains("m/n") || text.contains("(m)(n)") {
        Some(FrfKind::Receptance)
    } else {
        None
    }
}

/// Parses one text FRF export.
pub fn parse_frf_text(bytes: &[u8]) -> Result<TextFrf> {
    let text = decode(bytes);
    let mut header = Vec::new();
    let mut freq_hz = Vec::new();
    let mut h = Vec::new();
    for (i, raw) in text.split('\n').enumerate() {
        let line = raw.trim_end_matches('\r').trim();
        if line.is_empty() {
            continue;
        }
        match numbers(line) {
            Some(v) if v.len() >= 3 => {
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(ModalError::NonFinite {
                        channel: format!("line {}", i + 1),
                        index: freq_hz.len(),
                    });
                }
                if let Some(&last) = freq_hz.last() {
                    if v[0] <= last {
                        return Err(ModalError::Parse {
                            line: i + 1,
                            field: "frequency".into(),
                            reason: format!("{} Hz does not increase after {} Hz", v[0], last),
                        });
                    }
                }
                freq_hz.push(v[0]);
                h.push(C64::new(v[1], v[2]));
            }
            Some(v) if !freq_hz.is_empty() => {
                return Err(ModalError::Parse {
                    line: i + 1,
                    field: "data".into(),
                    reason: format!("{} numbers, expected frequency, real, imaginary", v.len()),
                });
            }
            _ if !freq_hz.is_empty() => {
                return Err(ModalError::Parse {
                    line: i + 1,
                    field: "data".into(),
                    reason: format!("`{line}` is not a data line"),
                });
            }
            _ => header.push(line.to_string()),
        }
    }
    if freq_hz.is_empty() {
        return Err(ModalError::Parse {
            line: header.len(),
            field: "data".into(),
            reason: "no data lines".into(),
        });
    }
    let kind = kind_from_header(&header);
    Ok(TextFrf {
        header,
        kind,
        freq_hz,
        h,
    })
}

/// Assembles text FRFs (with their response and reference channels) into one
/// set; all must share the frequency axis. `kind` overrides the headers.
pub fn frf_data_from_text(frfs: Vec<(ChannelId, ChannelId, TextFrf)>, kind: Option<FrfKind>) -> Result<FrfData> {
    let Some((_, _, first)) = frfs.first() else {
        return Err(ModalError::InvalidParameter {
            name: "frfs".into(),
            reason: "no FRFs".into(),
        });
    };
    let freq_hz = first.freq_hz.clone();
    let kind = kind.or(first.kind).unwrap_or(FrfKind::Accelerance);
    let mut channels = Vec::with_capacity(frfs.len());
    for (response, reference, t) in frfs {
        if t.freq_hz.len() != freq_hz.len()
            || t.freq_hz
                .iter()
                .zip(&freq_hz)
                .any(|(a, b)| (a - b).abs() > 1e-9 * b.abs().max(1.0))
        {
            return Err(ModalError::FrfShape {
                channel: format!("{response}/{reference}"),
                len: t.freq_hz.len(),
                expected: freq_hz.len(),
            });
        }
        if let Some(k) = t.kind {
            if k != kind {
                return Err(ModalError::UnknownUnit {
                    channel: format!("{response}/{reference}"),
                    unit: format!("{k:?} among {kind:?} FRFs"),
                });
            }
        }
        channels.push(FrfChannel {
            response,
            reference,
            h: t.h,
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
