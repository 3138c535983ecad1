//! Datasets 58 to and from FRF sets and time-data recordings; node numbers
//! and direction codes of points and axes.

use super::{write::write_uff58, Abscissa, Ordinate, Uff58, UffAxis};
use crate::error::{ModalError, Result};
use crate::frf::{FrfChannel, FrfData, FrfKind};
use crate::recording::{Axis, Channel, ChannelId, PointId, Recording, ResponseChannel, SignalUnit};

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
                return Err(ModalError::BadUff {
                    dataset: 58,
                    line: 0,
                    reason: format!("time series {label} is not evenly sampled"),
                })
            }
        };
        let fs = 1.0 / inc;
        match &rate {
            Some((r, first)) if !crate::timing::same_rate(*r, fs) => {
                return Err(ModalError::SampleRateMismatch {
                    channel: label,
                    rate_hz: fs,
                    expected_hz: *r,
                    expected_from: first.clone(),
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
        timing: None,
    };
    rec.validate()?;
    rec.into_physical()
}
