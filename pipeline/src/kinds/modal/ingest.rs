//! Reading hammer-test files for the modal stages (thesis 5.2.1): CSV
//! recordings with their optional sidecar (`<stem>.toml` next to the CSV),
//! MCAP recordings of `spindle.modal.Samples` messages (one channel per
//! sensor, one message per blow), UFF 58/58b (time series or FRFs),
//! plain-text FRF exports, NI TDMS and LabVIEW LVM (with an optional
//! `<stem>.toml` sidecar like CSV), each optionally gzip-compressed (`.gz`). The
//! parsing itself is the `spindle-modal` crate's; this module owns the file
//! IO, the MCAP mapping and the messages that name the file.

use crate::mcapio::{read_messages, McapFile};
use serde::Deserialize;
use spindle_modal::frf_text::{frf_data_from_text, parse_frf_text};
use spindle_modal::recording::{Channel, ResponseChannel, SignalUnit};
use spindle_modal::sidecar::{default_reference, Sidecar};
use spindle_modal::uff::{frfs_from_uff58, parse_uff, recording_from_uff58, Abscissa, UffDataset};
use spindle_modal::{Axis, ChannelId, FrfData, Recording};
use spindle_schemas::mcap::SAMPLES_SCHEMA_NAME;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

/// The file formats a recording may come in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// CSV time data (`blow`?, `time_s`, `force_n`, `acc_<point>_<axis>`).
    Csv,
    /// MCAP with `spindle.modal.Samples` messages.
    Mcap,
    /// UFF 58/58b: time series or FRFs.
    Uff,
    /// Plain-text FRF export (frequency, real, imaginary).
    Text,
    /// NI TDMS time data (one group per blow).
    Tdms,
    /// LabVIEW Measurement text (one segment per blow).
    Lvm,
}

impl Format {
    /// Whether the format's time data may have a `<stem>.toml` sensor sidecar.
    pub fn has_sidecar(self) -> bool {
        matches!(self, Format::Csv | Format::Tdms | Format::Lvm)
    }
}

/// What a file holds once read.
pub enum Loaded {
    /// Time data, in SI units, to turn into FRFs.
    Time(Recording),
    /// FRFs measured by another system, passed through.
    Measured(FrfData),
}

/// The name of a file without `.gz` and its format extension.
pub fn stem(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = name.strip_suffix(".gz").unwrap_or(&name);
    match name.rsplit_once('.') {
        Some((s, _)) if !s.is_empty() => s.to_string(),
        _ => name.to_string(),
    }
}

/// The format of a recording file by its extension (after an optional `.gz`).
pub fn format_of(path: &Path) -> Option<Format> {
    let name = path.file_name()?.to_string_lossy().to_ascii_lowercase();
    let name = name.strip_suffix(".gz").unwrap_or(&name);
    match name.rsplit_once('.')?.1 {
        "csv" => Some(Format::Csv),
        "mcap" => Some(Format::Mcap),
        "uff" | "unv" => Some(Format::Uff),
        "txt" => Some(Format::Text),
        "tdms" => Some(Format::Tdms),
        "lvm" => Some(Format::Lvm),
        _ => None,
    }
}

/// The format named by a source's `format` key.
pub fn format_named(name: &str) -> Option<Format> {
    match name {
        "csv" => Some(Format::Csv),
        "mcap" => Some(Format::Mcap),
        "uff" => Some(Format::Uff),
        "txt" => Some(Format::Text),
        "tdms" => Some(Format::Tdms),
        "lvm" => Some(Format::Lvm),
        _ => None,
    }
}

/// The recording files of a source: the file itself, or every recording
/// file below a folder (sorted; sidecars and other files skipped), only
/// those of format `only` when given (a folder of text FRF exports may hold
/// a setup CSV that is no recording).
pub fn recording_files(path: &Path, only: Option<Format>) -> Result<Vec<PathBuf>, String> {
    if !path.is_dir() {
        if format_of(path).is_none() {
            return Err(format!(
                "{}: not a recording (expected .csv, .mcap, .uff, .unv, .txt, .tdms or .lvm, optionally .gz)",
                path.display()
            ));
        }
        return Ok(vec![path.to_path_buf()]);
    }
    let mut files = Vec::new();
    crate::data::collect_files(path, &mut files).map_err(|e| format!("{}: {e}", path.display()))?;
    files.retain(|f| format_of(f).is_some_and(|k| only.is_none_or(|o| o == k)));
    files.sort();
    if files.is_empty() {
        return Err(format!(
            "{}: no recording files (.csv, .mcap, .uff, .unv, .txt, .tdms, .lvm) in this folder",
            path.display()
        ));
    }
    Ok(files)
}

/// A file's bytes, decompressed when it ends in `.gz`.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, String> {
    let raw = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if path.extension().is_some_and(|e| e == "gz") {
        let mut out = Vec::new();
        flate2::read::GzDecoder::new(raw.as_slice())
            .read_to_end(&mut out)
            .map_err(|e| format!("{}: not a readable gzip file: {e}", path.display()))?;
        Ok(out)
    } else {
        Ok(raw)
    }
}

/// The sidecar of a CSV recording: `<stem>.toml` in the same folder.
pub fn sidecar_path(path: &Path) -> PathBuf {
    path.with_file_name(format!("{}.toml", stem(path)))
}

/// Reads the sidecar next to a CSV, if there is one.
pub fn read_sidecar(path: &Path) -> Result<Option<Sidecar>, String> {
    let side = sidecar_path(path);
    if !side.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&side).map_err(|e| format!("{}: {e}", side.display()))?;
    Sidecar::from_toml(&text)
        .map(Some)
        .map_err(|e| format!("{}: {e}", side.display()))
}

/// The sample rate a time-data file states (the least-squares fit over a
/// CSV's time stamps, else its sidecar; the first message of an MCAP, the first
/// time series of a UFF file); `None` for FRF files and when the file is too malformed to say (its full read
/// then reports the problem).
pub fn stated_sample_rate(path: &Path, bytes: &[u8]) -> Option<f64> {
    match format_of(path)? {
        Format::Csv => std::str::from_utf8(bytes)
            .ok()
            .and_then(|t| spindle_modal::csv::csv_sample_rate(t).ok())
            .or_else(|| read_sidecar(path).ok().flatten()?.sample_rate_hz),
        Format::Mcap => {
            let messages = read_messages("", bytes).ok()?;
            let m = messages.iter().find(|m| m.schema == SAMPLES_SCHEMA_NAME)?;
            serde_json::from_slice::<Samples>(&m.data)
                .ok()
                .map(|s| s.sample_rate_hz)
        }
        Format::Uff => parse_uff(bytes).ok()?.into_iter().find_map(|d| match d {
            UffDataset::Function(f) if f.func_type == 1 => match f.abscissa {
                Abscissa::Even { inc, .. } if inc > 0.0 => Some(1.0 / inc),
                _ => None,
            },
            _ => None,
        }),
        Format::Text => None,
        Format::Tdms | Format::Lvm => match load(path, "", bytes) {
            Ok(Loaded::Time(rec)) => Some(rec.sample_rate_hz),
            _ => None,
        },
    }
}

/// Reads one recording file. `name` is the recording name used in tables
/// and messages; every error names the file.
pub fn load(path: &Path, name: &str, bytes: &[u8]) -> Result<Loaded, String> {
    let origin = path.display().to_string();
    let at = |e: spindle_modal::ModalError| format!("{origin}: {e}");
    match format_of(path).ok_or_else(|| format!("{origin}: not a recording file"))? {
        Format::Csv => {
            let sidecar = read_sidecar(path)?;
            let text = std::str::from_utf8(bytes).map_err(|_| format!("{origin}: not UTF-8 text"))?;
            spindle_modal::csv::parse_csv_recording(name, text, sidecar.as_ref())
                .map(Loaded::Time)
                .map_err(at)
        }
        Format::Mcap => recording_from_mcap(&origin, name, bytes).map(Loaded::Time),
        Format::Tdms => {
            let sidecar = read_sidecar(path)?;
            spindle_modal::tdms::recording_from_tdms(name, bytes, sidecar.as_ref())
                .map(Loaded::Time)
                .map_err(at)
        }
        Format::Lvm => {
            let sidecar = read_sidecar(path)?;
            let text = std::str::from_utf8(bytes).map_err(|_| format!("{origin}: not UTF-8 text"))?;
            spindle_modal::lab::parse_lvm(name, text, sidecar.as_ref())
                .map(Loaded::Time)
                .map_err(at)
        }
        Format::Uff => {
            let datasets: Vec<_> = parse_uff(bytes)
                .map_err(at)?
                .into_iter()
                .filter_map(|d| match d {
                    UffDataset::Function(f) => Some(*f),
                    UffDataset::Other(_) => None,
                })
                .collect();
            if datasets.iter().any(|d| d.func_type == 4) {
                frfs_from_uff58(&datasets).map(Loaded::Measured).map_err(at)
            } else if datasets.iter().any(|d| d.func_type == 1) {
                recording_from_uff58(name, &datasets).map(Loaded::Time).map_err(at)
            } else {
                Err(format!("{origin}: no dataset 58 time series (type 1) or FRF (type 4)"))
            }
        }
        Format::Text => {
            let t = parse_frf_text(bytes).map_err(at)?;
            // One FRF per export: the file is its own reference (roving hammer); with a
            // single FRF per file, pLSCF treats outputs and references alike.
            let reference = ChannelId::new(stem(path), Axis::Z);
            let response = ChannelId::new("resp", Axis::Z);
            frf_data_from_text(vec![(response, reference, t)], None)
                .map(Loaded::Measured)
                .map_err(at)
        }
    }
}

/// One `spindle.modal.Samples` message (schema in `schemas/src/mcap.rs`).
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Samples {
    /// Sensor id.
    pub sensor_id: String,
    /// `force` or `acceleration`.
    pub quantity: String,
    /// Measurement point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<String>,
    /// Measurement axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<String>,
    /// Unit of `values`.
    pub unit: String,
    /// Sensitivity for volts, mV per unit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensitivity_mv_per_unit: Option<f64>,
    /// Sample rate [Hz].
    pub sample_rate_hz: f64,
    /// 1-based blow number.
    pub blow: u32,
    /// The samples.
    pub values: Vec<f64>,
}

/// Topic of the hammer channel.
pub const FORCE_TOPIC: &str = "/hammer/force";

fn unit_of(channel: &str, unit: &str) -> Result<SignalUnit, String> {
    SignalUnit::parse(channel, unit).map_err(|e| e.to_string())
}

/// Builds a recording from the samples messages of an MCAP file: one
/// channel per topic, blows in blow order; a channel with one message is a
/// continuous record (blows found by trigger).
pub fn recording_from_mcap(origin: &str, name: &str, bytes: &[u8]) -> Result<Recording, String> {
    // Channels keep the order in which they first appear in the file.
    let mut topics: Vec<(String, Vec<Samples>)> = Vec::new();
    let mut index: BTreeMap<String, usize> = BTreeMap::new();
    for m in read_messages(origin, bytes)? {
        if m.schema != SAMPLES_SCHEMA_NAME {
            continue;
        }
        let s: Samples = serde_json::from_slice(&m.data)
            .map_err(|e| format!("{origin}: topic {}: not a {SAMPLES_SCHEMA_NAME} message: {e}", m.topic))?;
        let i = *index.entry(m.topic.clone()).or_insert_with(|| {
            topics.push((m.topic.clone(), Vec::new()));
            topics.len() - 1
        });
        topics[i].1.push(s);
    }
    if topics.is_empty() {
        return Err(format!("{origin}: no {SAMPLES_SCHEMA_NAME} messages"));
    }
    let mut rate: Option<(f64, String)> = None;
    let mut force: Option<(Channel, ChannelId, Vec<usize>)> = None;
    let mut responses = Vec::new();
    let mut lengths: Option<(Vec<usize>, String)> = None;
    for (topic, mut blocks) in topics {
        blocks.sort_by_key(|b| b.blow);
        let first = &blocks[0];
        for b in &blocks {
            match &rate {
                Some((r, _)) if !spindle_modal::timing::same_rate(b.sample_rate_hz, *r) => {
                    return Err(format!(
                        "{origin}: channel {topic} blow {}: sample rate {} Hz, expected {r} Hz",
                        b.blow, b.sample_rate_hz
                    ))
                }
                None => rate = Some((b.sample_rate_hz, topic.clone())),
                _ => {}
            }
            if b.unit != first.unit || b.sensitivity_mv_per_unit != first.sensitivity_mv_per_unit {
                return Err(format!(
                    "{origin}: channel {topic} blow {}: unit or sensitivity changes between blows",
                    b.blow
                ));
            }
        }
        let lens: Vec<usize> = blocks.iter().map(|b| b.values.len()).collect();
        match &lengths {
            Some((l, other)) if *l != lens => {
                return Err(format!(
                    "{origin}: channel {topic}: blows of {lens:?} samples, channel {other} has {l:?}"
                ))
            }
            None => lengths = Some((lens.clone(), topic.clone())),
            _ => {}
        }
        let unit = unit_of(&topic, &first.unit).map_err(|e| format!("{origin}: {e}"))?;
        let channel = Channel {
            name: topic.clone(),
            unit,
            sensitivity_mv_per_unit: first.sensitivity_mv_per_unit,
            samples: blocks.iter().flat_map(|b| b.values.iter().copied()).collect(),
        };
        let id = match (&first.point, &first.axis) {
            (Some(p), Some(a)) => Some(ChannelId::new(
                p.clone(),
                Axis::parse(a).ok_or_else(|| format!("{origin}: channel {topic}: axis '{a}' is not x, y or z"))?,
            )),
            _ => None,
        };
        match first.quantity.as_str() {
            "force" => {
                if force.is_some() {
                    return Err(format!("{origin}: channel {topic}: more than one force channel"));
                }
                force = Some((channel, id.unwrap_or_else(default_reference), lens));
            }
            "acceleration" => {
                let id = id.ok_or_else(|| format!("{origin}: channel {topic}: a response needs 'point' and 'axis'"))?;
                responses.push(ResponseChannel { id, channel });
            }
            q => {
                return Err(format!(
                    "{origin}: channel {topic}: quantity '{q}' is not force or acceleration"
                ))
            }
        }
    }
    let (force, reference, lens) =
        force.ok_or_else(|| format!("{origin}: {}", spindle_modal::ModalError::MissingForceChannel))?;
    let blows = (lens.len() > 1).then(|| {
        let mut start = 0;
        lens.iter()
            .map(|&l| {
                let r = start..start + l;
                start += l;
                r
            })
            .collect()
    });
    let rec = Recording {
        name: name.to_string(),
        sample_rate_hz: rate.map_or(0.0, |r| r.0),
        force,
        reference,
        responses,
        blows,
        timing: None,
    };
    rec.validate().map_err(|e| format!("{origin}: {e}"))?;
    rec.into_physical().map_err(|e| format!("{origin}: {e}"))
}

/// Writes a recording as MCAP: topic `/hammer/force` and `/acc/<point>/<axis>`,
/// one `spindle.modal.Samples` message per channel and blow, log time = the
/// blow's first sample on a continuous clock.
pub fn write_mcap(rec: &Recording, dest: &Path) -> Result<(), String> {
    let whole = 0..rec.len();
    let blows: Vec<std::ops::Range<usize>> = rec.blows.clone().unwrap_or_else(|| vec![whole]);
    let mut file = McapFile::create(dest)?;
    let unit_name = |u: SignalUnit| match u {
        SignalUnit::Newton => "N",
        SignalUnit::MetrePerSecond2 => "m/s^2",
        SignalUnit::StandardGravity => "g",
        SignalUnit::Volt => "V",
    };
    for (b, range) in blows.iter().enumerate() {
        let t_ns = (range.start as f64 / rec.sample_rate_hz * 1e9).round() as u64;
        let mut write = |topic: &str, s: Samples| -> Result<(), String> {
            let v = serde_json::to_value(&s).map_err(|e| e.to_string())?;
            file.samples(topic, t_ns, &v)
        };
        write(
            FORCE_TOPIC,
            Samples {
                sensor_id: "hammer".into(),
                quantity: "force".into(),
                point: Some(rec.reference.point.0.clone()),
                axis: Some(rec.reference.axis.letter().to_string()),
                unit: unit_name(rec.force.unit).into(),
                sensitivity_mv_per_unit: rec.force.sensitivity_mv_per_unit,
                sample_rate_hz: rec.sample_rate_hz,
                blow: b as u32 + 1,
                values: rec.force.samples[range.clone()].to_vec(),
            },
        )?;
        for r in &rec.responses {
            write(
                &format!("/acc/{}/{}", r.id.point, r.id.axis.letter()),
                Samples {
                    sensor_id: r.id.to_string(),
                    quantity: "acceleration".into(),
                    point: Some(r.id.point.0.clone()),
                    axis: Some(r.id.axis.letter().to_string()),
                    unit: unit_name(r.channel.unit).into(),
                    sensitivity_mv_per_unit: r.channel.sensitivity_mv_per_unit,
                    sample_rate_hz: rec.sample_rate_hz,
                    blow: b as u32 + 1,
                    values: r.channel.samples[range.clone()].to_vec(),
                },
            )?;
        }
    }
    file.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_formats_see_through_gzip() {
        let p = Path::new("a/Hxysv00001.txt.gz");
        assert_eq!((stem(p), format_of(p)), ("Hxysv00001".to_string(), Some(Format::Text)));
        assert_eq!(format_of(Path::new("t1.toml")), None, "sidecars are not recordings");
        assert_eq!(sidecar_path(Path::new("d/t1.csv")), Path::new("d/t1.toml"));
    }

    #[test]
    fn mcap_writer_and_reader_round_trip_a_recording() {
        let csv = "blow,time_s,force_n,acc_p1_z\n1,0,0,0\n1,0.001,50,0.1\n1,0.002,0,0.2\n1,0.003,0,-0.1\n\
                   2,0,0,0\n2,0.001,60,0.3\n2,0.002,0,0.1\n2,0.003,0,0.0\n";
        let rec = spindle_modal::csv::parse_csv_recording("r", csv, None).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("r.mcap");
        write_mcap(&rec, &dest).unwrap();
        let back = recording_from_mcap("r.mcap", "r", &std::fs::read(&dest).unwrap()).unwrap();
        assert_eq!(back.blows, rec.blows);
        assert_eq!(back.force.samples, rec.force.samples);
        assert_eq!(back.responses[0].id, rec.responses[0].id);
        assert_eq!(back.responses[0].channel.samples, rec.responses[0].channel.samples);
        assert_eq!(back.reference, rec.reference);
    }
}
