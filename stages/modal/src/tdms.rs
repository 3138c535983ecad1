//! NI TDMS files (LabVIEW, DAQmx loggers), read from bytes: segments of
//! lead-in, metadata (objects `/'group'/'channel'` with properties and raw
//! data indices, carried over between segments unless a new object list
//! starts) and raw data chunks, contiguous or interleaved, little- or
//! big-endian, numeric channels of any integer or float type. Our own
//! reader: the crates.io readers open paths (this crate does no file IO)
//! and stop silently at a truncated segment, which must be an error here.
//! DAQmx raw (unscaled) data is refused with a message.
//!
//! A hammer test in TDMS: one group per blow (or one group, a continuous
//! record), channels named as in [`crate::lab`], channel properties
//! `unit_string`, `wf_increment` (sample step, s) and optionally
//! `sensitivity_mv_per_unit` (or `NI_Sensitivity`, mV per unit).

use crate::error::{ModalError, Result};
use crate::lab::{recording_from_lab, LabChannel};
use crate::recording::Recording;
use crate::sidecar::Sidecar;
use crate::timing::same_rate;

const TOC_META: u32 = 1 << 1;
const TOC_NEW_OBJ_LIST: u32 = 1 << 2;
const TOC_RAW: u32 = 1 << 3;
const TOC_INTERLEAVED: u32 = 1 << 5;
const TOC_BIG_ENDIAN: u32 = 1 << 6;
const TOC_DAQMX: u32 = 1 << 7;

/// A property value.
#[derive(Debug, Clone, PartialEq)]
pub enum Property {
    /// Any integer or float type, as f64.
    Number(f64),
    /// A string.
    Text(String),
    /// A boolean.
    Bool(bool),
    /// A timestamp: seconds since 1904-01-01 UTC.
    Time(f64),
}

/// One object (root, group or channel) of a TDMS file with its data.
#[derive(Debug, Clone, PartialEq)]
pub struct TdmsObject {
    /// Group name (`None` for the root).
    pub group: Option<String>,
    /// Channel name (`None` for the root and groups).
    pub channel: Option<String>,
    /// Properties, in file order (later segments overwrite).
    pub properties: Vec<(String, Property)>,
    /// Raw data converted to f64.
    pub data: Vec<f64>,
}

impl TdmsObject {
    /// A property by name.
    pub fn property(&self, name: &str) -> Option<&Property> {
        self.properties.iter().find(|(n, _)| n == name).map(|(_, p)| p)
    }

    fn number(&self, name: &str) -> Option<f64> {
        match self.property(name)? {
            Property::Number(v) => Some(*v),
            Property::Text(s) => s.trim().parse().ok(),
            _ => None,
        }
    }

    fn text(&self, name: &str) -> Option<String> {
        match self.property(name)? {
            Property::Text(s) => Some(s.clone()),
            _ => None,
        }
    }
}

struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
    end: usize,
    big: bool,
    segment: usize,
}

impl Cursor<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8]> {
        if self.pos + n > self.end {
            return Err(truncated(self.segment, self.pos, format!("{n} more bytes expected")));
        }
        self.pos += n;
        Ok(&self.bytes[self.pos - n..self.pos])
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N]> {
        let mut a: [u8; N] = self.take(N)?.try_into().expect("take returns N bytes");
        if self.big {
            a.reverse();
        }
        Ok(a)
    }

    fn u32(&mut self) -> Result<u32> {
        self.array().map(u32::from_le_bytes)
    }

    fn u64(&mut self) -> Result<u64> {
        self.array().map(u64::from_le_bytes)
    }

    fn string(&mut self) -> Result<String> {
        let n = self.u32()? as usize;
        Ok(String::from_utf8_lossy(self.take(n)?).into_owned())
    }

    /// One value of numeric type `t` as f64.
    fn number(&mut self, t: u32) -> Result<f64> {
        Ok(match t {
            1 => i8::from_le_bytes(self.array()?) as f64,
            2 => i16::from_le_bytes(self.array()?) as f64,
            3 => i32::from_le_bytes(self.array()?) as f64,
            4 => i64::from_le_bytes(self.array()?) as f64,
            5 => u8::from_le_bytes(self.array()?) as f64,
            6 => u16::from_le_bytes(self.array()?) as f64,
            7 => u32::from_le_bytes(self.array()?) as f64,
            8 => u64::from_le_bytes(self.array()?) as f64,
            9 | 0x19 => f32::from_le_bytes(self.array()?) as f64,
            10 | 0x1A => f64::from_le_bytes(self.array()?),
            _ => return Err(bad(self.segment, format!("data type {t:#x} is not numeric"))),
        })
    }
}

fn truncated(segment: usize, pos: usize, reason: String) -> ModalError {
    ModalError::TruncatedTdms {
        segment,
        byte: pos,
        reason,
    }
}

fn bad(segment: usize, reason: String) -> ModalError {
    ModalError::BadTdms { segment, reason }
}

/// Size in bytes of one value of numeric type `t`.
fn type_size(t: u32) -> Option<usize> {
    match t {
        1 | 5 => Some(1),
        2 | 6 => Some(2),
        3 | 7 | 9 | 0x19 => Some(4),
        4 | 8 | 10 | 0x1A => Some(8),
        _ => None,
    }
}

/// Splits `/'group'/'channel'` (quotes doubled inside names) into its names.
fn split_path(path: &str) -> Vec<String> {
    let mut names = Vec::new();
    let mut chars = path.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '\'' {
            continue;
        }
        let mut name = String::new();
        while let Some(c) = chars.next() {
            if c == '\'' {
                if chars.peek() == Some(&'\'') {
                    chars.next();
                    name.push('\'');
                } else {
                    break;
                }
            } else {
                name.push(c);
            }
        }
        names.push(name);
    }
    names
}

/// Raw-data layout of an object in the current segment.
#[derive(Clone, Copy, PartialEq)]
struct Index {
    data_type: u32,
    values: u64,
}

/// Parses every object of a TDMS file with its data.
pub fn parse_tdms(bytes: &[u8]) -> Result<Vec<TdmsObject>> {
    let mut objects: Vec<TdmsObject> = Vec::new();
    let mut last_index: Vec<Option<Index>> = Vec::new();
    // Objects of the current raw-data list: (object, index) in order.
    let mut list: Vec<(usize, Option<Index>)> = Vec::new();
    let mut pos = 0;
    let mut segment = 0;
    while pos < bytes.len() {
        segment += 1;
        let mut lead = Cursor {
            bytes,
            pos,
            end: bytes.len(),
            big: false,
            segment,
        };
        if lead.take(4)? != b"TDSm" {
            return Err(bad(segment, format!("no `TDSm` tag at byte {pos}")));
        }
        let toc = lead.u32()?;
        lead.big = toc & TOC_BIG_ENDIAN != 0;
        let _version = lead.u32()?;
        let next = lead.u64()?;
        let raw_offset = lead.u64()?;
        let start = pos + 28;
        let end = start
            .checked_add(usize::try_from(next).unwrap_or(usize::MAX))
            .filter(|&e| next != u64::MAX && e <= bytes.len())
            .ok_or_else(|| {
                truncated(
                    segment,
                    pos,
                    format!(
                        "segment of {next} bytes after its lead-in, file has {}",
                        bytes.len() - start
                    ),
                )
            })?;
        if toc & TOC_DAQMX != 0 {
            return Err(bad(segment, "DAQmx raw data; log scaled data instead".into()));
        }
        let mut c = Cursor {
            bytes,
            pos: start,
            end,
            big: lead.big,
            segment,
        };
        if toc & TOC_NEW_OBJ_LIST != 0 {
            list.clear();
        }
        if toc & TOC_META != 0 {
            let n = c.u32()?;
            for _ in 0..n {
                let path = c.string()?;
                let names = split_path(&path);
                let k = match objects.iter().position(|o| {
                    o.group.as_deref() == names.first().map(String::as_str)
                        && o.channel.as_deref() == names.get(1).map(String::as_str)
                }) {
                    Some(k) => k,
                    None => {
                        objects.push(TdmsObject {
                            group: names.first().cloned(),
                            channel: names.get(1).cloned(),
                            properties: Vec::new(),
                            data: Vec::new(),
                        });
                        last_index.push(None);
                        objects.len() - 1
                    }
                };
                let index = match c.u32()? {
                    0xFFFF_FFFF => None,
                    0 => last_index[k],
                    0x6912_0000 | 0x6913_0000 => {
                        return Err(bad(segment, format!("{path}: DAQmx raw data; log scaled data instead")))
                    }
                    _ => {
                        let data_type = c.u32()?;
                        let _dimension = c.u32()?;
                        let values = c.u64()?;
                        if type_size(data_type).is_none() {
                            return Err(bad(segment, format!("{path}: data type {data_type:#x} is not numeric")));
                        }
                        Some(Index { data_type, values })
                    }
                };
                last_index[k] = index.or(last_index[k]);
                match list.iter_mut().find(|(o, _)| *o == k) {
                    Some(entry) => entry.1 = index,
                    None => list.push((k, index)),
                }
                let n_props = c.u32()?;
                for _ in 0..n_props {
                    let name = c.string()?;
                    let t = c.u32()?;
                    let value = match t {
                        0x20 => Property::Text(c.string()?),
                        0x21 => Property::Bool(c.take(1)?[0] != 0),
                        0x44 => {
                            // Little-endian: fractions, then seconds; big-endian: seconds first.
                            let (fraction, seconds) = if c.big {
                                let seconds = i64::from_le_bytes(c.array()?);
                                (c.u64()?, seconds)
                            } else {
                                (c.u64()?, i64::from_le_bytes(c.array()?))
                            };
                            Property::Time(seconds as f64 + fraction as f64 / 2f64.powi(64))
                        }
                        t if type_size(t).is_some() => Property::Number(c.number(t)?),
                        t => {
                            return Err(bad(
                                segment,
                                format!("{path}: property `{name}` of unknown type {t:#x}"),
                            ))
                        }
                    };
                    let props = &mut objects[k].properties;
                    match props.iter_mut().find(|(n, _)| *n == name) {
                        Some(p) => p.1 = value,
                        None => props.push((name, value)),
                    }
                }
            }
        }
        if toc & TOC_RAW != 0 {
            let raw_start = start + usize::try_from(raw_offset).unwrap_or(usize::MAX);
            if raw_start > end {
                return Err(truncated(segment, pos, "raw data starts past the segment's end".into()));
            }
            let with_data: Vec<(usize, Index)> = list.iter().filter_map(|&(o, i)| Some((o, i?))).collect();
            let chunk: usize = with_data
                .iter()
                .map(|(_, i)| i.values as usize * type_size(i.data_type).unwrap_or(0))
                .sum();
            let raw_len = end - raw_start;
            if chunk > 0 {
                if raw_len % chunk != 0 {
                    return Err(truncated(
                        segment,
                        raw_start,
                        format!("{raw_len} bytes of raw data are not whole chunks of {chunk}"),
                    ));
                }
                let mut r = Cursor {
                    bytes,
                    pos: raw_start,
                    end,
                    big: lead.big,
                    segment,
                };
                for _ in 0..raw_len / chunk {
                    if toc & TOC_INTERLEAVED != 0 {
                        let n = with_data.iter().map(|(_, i)| i.values).max().unwrap_or(0);
                        for _ in 0..n {
                            for (o, i) in &with_data {
                                let v = r.number(i.data_type)?;
                                objects[*o].data.push(v);
                            }
                        }
                    } else {
                        for (o, i) in &with_data {
                            for _ in 0..i.values {
                                let v = r.number(i.data_type)?;
                                objects[*o].data.push(v);
                            }
                        }
                    }
                }
            }
        }
        pos = end;
    }
    Ok(objects)
}

/// A hammer-test recording from a TDMS file (see the module doc).
pub fn recording_from_tdms(name: &str, bytes: &[u8], sidecar: Option<&Sidecar>) -> Result<Recording> {
    let objects = parse_tdms(bytes)?;
    let channels: Vec<&TdmsObject> = objects.iter().filter(|o| o.channel.is_some()).collect();
    let mut groups: Vec<&str> = Vec::new();
    for c in &channels {
        let g = c.group.as_deref().unwrap_or_default();
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    let Some(first_group) = groups.first() else {
        return Err(ModalError::NoForceChannel { found: String::new() });
    };
    let names: Vec<&str> = channels
        .iter()
        .filter(|c| c.group.as_deref() == Some(first_group))
        .filter_map(|c| c.channel.as_deref())
        .collect();
    let mut rate: Option<(f64, String)> = None;
    let mut lab = Vec::new();
    for n in &names {
        let mut blocks = Vec::new();
        let mut meta: Option<&TdmsObject> = None;
        for g in &groups {
            let c = channels
                .iter()
                .find(|c| c.group.as_deref() == Some(g) && c.channel.as_deref() == Some(n))
                .ok_or_else(|| ModalError::BadColumn {
                    column: format!("{g}/{n}"),
                    reason: format!("channel `{n}` of group `{first_group}` is missing from group `{g}`"),
                })?;
            let dt = c.number("wf_increment").ok_or_else(|| ModalError::MissingColumn {
                column: format!("wf_increment property of channel {g}/{n}"),
            })?;
            let fs = 1.0 / dt;
            match &rate {
                Some((r, from)) if !same_rate(*r, fs) => {
                    return Err(ModalError::SampleRateMismatch {
                        channel: format!("{g}/{n}"),
                        rate_hz: fs,
                        expected_hz: *r,
                        expected_from: from.clone(),
                    })
                }
                None => rate = Some((fs, format!("{g}/{n}"))),
                _ => {}
            }
            blocks.push(c.data.clone());
            meta = meta.or(Some(c));
        }
        let meta = meta.expect("at least one group");
        lab.push(LabChannel {
            name: n.to_string(),
            unit: meta.text("unit_string").unwrap_or_default(),
            sensitivity_mv_per_unit: meta
                .number("sensitivity_mv_per_unit")
                .or_else(|| meta.number("NI_Sensitivity")),
            blocks,
        });
    }
    let (rate, _) = rate.expect("a group with channels has a rate");
    recording_from_lab(name, rate, None, lab, sidecar)
}
