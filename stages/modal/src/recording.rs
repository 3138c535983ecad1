//! The in-memory hammer-test recording that every ingest path fills (CSV
//! here, MCAP in the pipeline): sample rate, one force channel, response
//! channels named by point and axis, units and sensitivities. Also the unit
//! conversion of raw volts (mV/N, mV/(m/s^2)) to SI and the structural checks
//! (equal lengths, finite samples, non-zero force, one sample rate per test).

use std::fmt;
use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::error::{ModalError, Result};
use crate::timing::{same_rate, Timing};

/// Standard gravity, for sensors calibrated in g.
pub const STANDARD_GRAVITY_M_S2: f64 = 9.806_65;

/// Identifier of a measurement point on the structure (e.g. `"p3"`).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct PointId(pub String);

impl fmt::Display for PointId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// Measurement axis of a response channel, in the sensor's frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// x axis.
    X,
    /// y axis.
    Y,
    /// z axis.
    Z,
}

impl Axis {
    /// Parses `x`, `y` or `z` (case-insensitive).
    pub fn parse(s: &str) -> Option<Axis> {
        match s.to_ascii_lowercase().as_str() {
            "x" => Some(Axis::X),
            "y" => Some(Axis::Y),
            "z" => Some(Axis::Z),
            _ => None,
        }
    }

    /// Lower-case letter of the axis.
    pub fn letter(self) -> char {
        match self {
            Axis::X => 'x',
            Axis::Y => 'y',
            Axis::Z => 'z',
        }
    }

    /// Unit vector of the axis.
    pub fn unit_vector(self) -> [f64; 3] {
        match self {
            Axis::X => [1.0, 0.0, 0.0],
            Axis::Y => [0.0, 1.0, 0.0],
            Axis::Z => [0.0, 0.0, 1.0],
        }
    }
}

/// Identifier of a response channel: point and axis; prints as `acc_<point>_<axis>`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct ChannelId {
    /// Measurement point.
    pub point: PointId,
    /// Measurement axis.
    pub axis: Axis,
}

impl ChannelId {
    /// Builds a channel id from a point name and an axis.
    pub fn new(point: impl Into<String>, axis: Axis) -> ChannelId {
        ChannelId {
            point: PointId(point.into()),
            axis,
        }
    }
}

impl fmt::Display for ChannelId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "acc_{}_{}", self.point, self.axis.letter())
    }
}

/// Physical or electrical unit of a channel's samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SignalUnit {
    /// Force in newton.
    Newton,
    /// Acceleration in m/s^2.
    MetrePerSecond2,
    /// Acceleration in multiples of standard gravity.
    StandardGravity,
    /// Raw transducer voltage; needs a sensitivity.
    Volt,
}

impl SignalUnit {
    /// Parses the unit spellings accepted in sidecars and headers.
    pub fn parse(channel: &str, s: &str) -> Result<SignalUnit> {
        match s.trim() {
            "N" | "n" => Ok(SignalUnit::Newton),
            "m/s^2" | "m/s2" | "m/s²" | "ms2" | "m s^-2" => Ok(SignalUnit::MetrePerSecond2),
            "g" | "G" => Ok(SignalUnit::StandardGravity),
            "V" | "v" => Ok(SignalUnit::Volt),
            other => Err(ModalError::UnknownUnit {
                channel: channel.to_string(),
                unit: other.to_string(),
            }),
        }
    }
}

/// One sampled signal with its unit and optional transducer sensitivity.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// Channel name as it appeared in the source (column or topic).
    pub name: String,
    /// Unit of `samples`.
    pub unit: SignalUnit,
    /// Sensitivity in mV per physical unit (mV/N or mV/(m/s^2)); needed for volts.
    pub sensitivity_mv_per_unit: Option<f64>,
    /// The samples, equally spaced at the recording's sample rate.
    pub samples: Vec<f64>,
}

/// A response (accelerometer) channel.
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseChannel {
    /// Point and axis.
    pub id: ChannelId,
    /// Samples and unit.
    pub channel: Channel,
}

/// A hammer-test recording of one configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// Name of the recording (file stem or test id), used in error messages and tables.
    pub name: String,
    /// Sample rate in Hz.
    pub sample_rate_hz: f64,
    /// Hammer force channel.
    pub force: Channel,
    /// Point and direction hit by the hammer (the FRFs' reference).
    pub reference: ChannelId,
    /// Response channels.
    pub responses: Vec<ResponseChannel>,
    /// Sample ranges of the blows when the source segmented them; `None` for one continuous record.
    pub blows: Option<Vec<Range<usize>>>,
    /// The sample clock fitted to printed time stamps; `None` when the source states a rate instead.
    pub timing: Option<Timing>,
}

impl Recording {
    /// Number of samples of every channel.
    pub fn len(&self) -> usize {
        self.force.samples.len()
    }

    /// True when the recording holds no samples.
    pub fn is_empty(&self) -> bool {
        self.force.samples.is_empty()
    }

    /// Checks lengths, finiteness, force content and the sample rate.
    pub fn validate(&self) -> Result<()> {
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return Err(ModalError::InvalidParameter {
                name: "sample_rate_hz".into(),
                reason: format!("{} is not a positive rate", self.sample_rate_hz),
            });
        }
        let n = self.force.samples.len();
        check_finite(&self.force)?;
        for r in &self.responses {
            if r.channel.samples.len() != n {
                return Err(ModalError::UnequalLength {
                    channel: r.id.to_string(),
                    len: r.channel.samples.len(),
                    expected: n,
                });
            }
            check_finite(&r.channel)?;
        }
        if self.force.samples.iter().all(|&v| v == 0.0) {
            return Err(ModalError::AllZeroForce {
                channel: self.force.name.clone(),
            });
        }
        if let Some(blows) = &self.blows {
            for b in blows {
                if b.end > n || b.start >= b.end {
                    return Err(ModalError::InvalidParameter {
                        name: "blows".into(),
                        reason: format!("blow range {}..{} outside 0..{}", b.start, b.end, n),
                    });
                }
            }
        }
        Ok(())
    }

    /// Converts every channel to SI (N, m/s^2), using sensitivities for volts.
    pub fn into_physical(mut self) -> Result<Recording> {
        let force_name = self.force.name.clone();
        to_physical(&mut self.force, &force_name, true)?;
        for r in &mut self.responses {
            let name = r.id.to_string();
            to_physical(&mut r.channel, &name, false)?;
        }
        Ok(self)
    }
}

fn check_finite(c: &Channel) -> Result<()> {
    match c.samples.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(ModalError::NonFinite {
            channel: c.name.clone(),
            index,
        }),
        None => Ok(()),
    }
}

fn to_physical(c: &mut Channel, name: &str, is_force: bool) -> Result<()> {
    let scale = match (c.unit, is_force) {
        (SignalUnit::Newton, true) | (SignalUnit::MetrePerSecond2, false) => 1.0,
        (SignalUnit::StandardGravity, false) => STANDARD_GRAVITY_M_S2,
        (SignalUnit::Volt, _) => {
            let s = c
                .sensitivity_mv_per_unit
                .ok_or_else(|| ModalError::MissingSensitivity {
                    channel: name.to_string(),
                })?;
            if !(s.is_finite() && s > 0.0) {
                return Err(ModalError::InvalidParameter {
                    name: format!("{name}.sensitivity"),
                    reason: format!("{s} mV/unit is not positive"),
                });
            }
            1000.0 / s
        }
        (unit, _) => {
            return Err(ModalError::UnknownUnit {
                channel: name.to_string(),
                unit: format!("{unit:?} on a {} channel", if is_force { "force" } else { "response" }),
            })
        }
    };
    if scale != 1.0 {
        c.samples.iter_mut().for_each(|v| *v *= scale);
    }
    c.unit = if is_force {
        SignalUnit::Newton
    } else {
        SignalUnit::MetrePerSecond2
    };
    Ok(())
}

/// Checks that all recordings of one test share one sample rate (within `timing::RATE_REL_TOL`).
pub fn check_same_sample_rate(recordings: &[Recording]) -> Result<()> {
    let Some(first) = recordings.first() else {
        return Ok(());
    };
    for r in &recordings[1..] {
        if !same_rate(r.sample_rate_hz, first.sample_rate_hz) {
            return Err(ModalError::SampleRateMismatch {
                channel: format!("{}:{}", r.name, r.force.name),
                rate_hz: r.sample_rate_hz,
                expected_hz: first.sample_rate_hz,
                expected_from: first.name.clone(),
            });
        }
    }
    Ok(())
}
