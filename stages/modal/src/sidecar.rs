//! Sensor sidecar (TOML): hammer and accelerometer positions, directions,
//! units and sensitivities of one recording, so raw volts can be converted
//! and mode shapes placed in space. Parsed from `&str`; no file IO.

use serde::{Deserialize, Serialize};

use crate::error::{ModalError, Result};
use crate::recording::{Axis, ChannelId, PointId};

/// The sidecar of one recording.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    /// Sample rate stated by the acquisition; checked against the time column.
    #[serde(default)]
    pub sample_rate_hz: Option<f64>,
    /// The hammer.
    #[serde(default)]
    pub force: ForceSensor,
    /// Default sensitivity of every accelerometer channel, mV/(m/s^2).
    #[serde(default)]
    pub accelerometer_sensitivity_mv_per_ms2: Option<f64>,
    /// Measurement points and their positions.
    #[serde(default, rename = "point")]
    pub points: Vec<PointSpec>,
    /// Per-channel overrides (direction, sensitivity).
    #[serde(default, rename = "channel")]
    pub channels: Vec<ChannelSpec>,
}

/// The impact hammer.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceSensor {
    /// Point hit by the hammer.
    #[serde(default)]
    pub point: Option<PointId>,
    /// Unit vector of the blow direction.
    #[serde(default)]
    pub direction: Option<[f64; 3]>,
    /// Hammer sensitivity in mV/N (PCB 086C01: 0.2549).
    #[serde(default)]
    pub sensitivity_mv_per_n: Option<f64>,
}

/// One measurement point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    /// Point id as used in the channel names.
    pub id: PointId,
    /// Position in the structure's frame, metres.
    pub position_m: [f64; 3],
}

/// One response channel's metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    /// Point of the sensor.
    pub point: PointId,
    /// Axis of the channel.
    pub axis: Axis,
    /// Unit vector of the sensing direction in the structure's frame (default: the axis).
    #[serde(default)]
    pub direction: Option<[f64; 3]>,
    /// Sensitivity in mV/(m/s^2) (PCB 356A17: 50.5).
    #[serde(default)]
    pub sensitivity_mv_per_ms2: Option<f64>,
}

impl Sidecar {
    /// Parses a sidecar from TOML text.
    pub fn from_toml(text: &str) -> Result<Sidecar> {
        toml::from_str(text).map_err(|e| ModalError::Sidecar {
            reason: e.to_string().trim().to_string(),
        })
    }

    /// Serialises the sidecar to TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("sidecar is plain data")
    }

    /// Sensitivity of a response channel: its own entry, else the default.
    pub fn response_sensitivity(&self, id: &ChannelId) -> Option<f64> {
        self.channel(id)
            .and_then(|c| c.sensitivity_mv_per_ms2)
            .or(self.accelerometer_sensitivity_mv_per_ms2)
    }

    /// The channel entry of `id`, if any.
    pub fn channel(&self, id: &ChannelId) -> Option<&ChannelSpec> {
        self.channels.iter().find(|c| c.point == id.point && c.axis == id.axis)
    }

    /// Position of a point, if listed.
    pub fn position_m(&self, point: &PointId) -> Option<[f64; 3]> {
        self.points.iter().find(|p| &p.id == point).map(|p| p.position_m)
    }

    /// The FRFs' reference: the hammer point and the axis closest to its direction.
    pub fn reference(&self) -> ChannelId {
        let point = self.force.point.clone().unwrap_or_else(|| default_reference().point);
        let axis = match self.force.direction {
            Some(d) => {
                let a = [d[0].abs(), d[1].abs(), d[2].abs()];
                if a[0] >= a[1] && a[0] >= a[2] {
                    Axis::X
                } else if a[1] >= a[2] {
                    Axis::Y
                } else {
                    Axis::Z
                }
            }
            None => Axis::Z,
        };
        ChannelId { point, axis }
    }

    /// Sensing direction of a channel: listed direction, else its axis.
    pub fn direction(&self, id: &ChannelId) -> [f64; 3] {
        self.channel(id)
            .and_then(|c| c.direction)
            .unwrap_or_else(|| id.axis.unit_vector())
    }
}

/// Reference used when nothing says where the hammer hit: point `ref`, axis z.
pub fn default_reference() -> ChannelId {
    ChannelId::new("ref", Axis::Z)
}

/// Where one response channel sits and what it senses: a row of `sensors.parquet`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorRow {
    /// Channel id.
    pub channel: ChannelId,
    /// Position of its point, metres (`None` when the sidecar does not list it).
    pub position_m: Option<[f64; 3]>,
    /// Unit sensing direction in the structure's frame.
    pub direction: [f64; 3],
    /// Sensitivity the samples were converted with, mV per unit (`None`: recorded in physical units).
    pub sensitivity_mv_per_unit: Option<f64>,
}

/// The sensor rows of `channels` (with their sensitivities), positioned by `sidecar` when there is one.
pub fn sensor_rows(channels: &[(ChannelId, Option<f64>)], sidecar: Option<&Sidecar>) -> Vec<SensorRow> {
    channels
        .iter()
        .map(|(id, sens)| SensorRow {
            channel: id.clone(),
            position_m: sidecar.and_then(|s| s.position_m(&id.point)),
            direction: sidecar.map_or_else(|| id.axis.unit_vector(), |s| s.direction(id)),
            sensitivity_mv_per_unit: *sens,
        })
        .collect()
}
