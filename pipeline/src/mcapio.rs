//! Time series through the `mcap` crate: ROS 2 `sensor_msgs/msg/JointState`
//! (CDR) for joint trajectories, `geometry_msgs/msg/PoseStamped` (CDR) for
//! tool poses, `tf2_msgs/msg/TFMessage` (CDR) for link transforms,
//! `std_msgs/msg/String` for the URDF, `foxglove.SceneUpdate` (JSON) for
//! scene geometry, spindle's JSON samples for hammer-test recordings
//! (schemas in `schemas/src/mcap.rs`).
//!
//! Files are written under a temporary name and renamed after an explicit
//! `finish()` (the writer's Drop swallows errors), so a killed run never
//! leaves a truncated MCAP file.

use crate::tableio::TempPath;
use mcap::records::MessageHeader;
use serde::{Deserialize, Serialize};
use spindle_schemas::mcap as schema;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Cursor, Seek, Write};
use std::path::Path;

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
struct Time {
    sec: i32,
    nanosec: u32,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
struct Header {
    stamp: Time,
    frame_id: String,
}

impl Header {
    fn at(t_ns: u64, frame_id: &str) -> Self {
        Self {
            stamp: Time {
                sec: (t_ns / 1_000_000_000) as i32,
                nanosec: (t_ns % 1_000_000_000) as u32,
            },
            frame_id: frame_id.to_string(),
        }
    }

    fn stamp_ns(&self) -> u64 {
        self.stamp.sec as u64 * 1_000_000_000 + u64::from(self.stamp.nanosec)
    }
}

/// A ROS 2 `sensor_msgs/msg/JointState`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct JointState {
    header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions [rad].
    pub position: Vec<f64>,
    /// Velocities [rad/s].
    pub velocity: Vec<f64>,
    /// Efforts [N m] (empty when unknown).
    pub effort: Vec<f64>,
}

impl JointState {
    /// A joint state at time `t_ns` (nanoseconds from the start of the file's clock).
    pub fn new(t_ns: u64, frame_id: &str, name: Vec<String>, position: Vec<f64>, velocity: Vec<f64>) -> Self {
        Self {
            header: Header::at(t_ns, frame_id),
            name,
            position,
            velocity,
            effort: Vec::new(),
        }
    }

    /// CDR (little-endian, with encapsulation header) encoding.
    pub fn to_cdr(&self) -> Result<Vec<u8>, String> {
        cdr::serialize::<_, _, cdr::CdrLe>(self, cdr::Infinite).map_err(|e| e.to_string())
    }

    /// Decodes a CDR payload.
    pub fn from_cdr(bytes: &[u8]) -> Result<Self, String> {
        cdr::deserialize::<Self>(bytes).map_err(|e| e.to_string())
    }

    /// The stamp in nanoseconds.
    pub fn stamp_ns(&self) -> u64 {
        self.header.stamp_ns()
    }
}

#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
struct Point {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
struct Pose {
    position: Point,
    orientation: Quaternion,
}

/// A ROS 2 `geometry_msgs/msg/PoseStamped`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct PoseStamped {
    header: Header,
    pose: Pose,
}

impl PoseStamped {
    /// A pose at time `t_ns` in `frame_id`: position [m] and unit quaternion `[x, y, z, w]`.
    pub fn new(t_ns: u64, frame_id: &str, position_m: [f64; 3], orientation_xyzw: [f64; 4]) -> Self {
        let [x, y, z] = position_m;
        let [qx, qy, qz, qw] = orientation_xyzw;
        Self {
            header: Header::at(t_ns, frame_id),
            pose: Pose {
                position: Point { x, y, z },
                orientation: Quaternion {
                    x: qx,
                    y: qy,
                    z: qz,
                    w: qw,
                },
            },
        }
    }

    /// Position [m].
    pub fn position_m(&self) -> [f64; 3] {
        let p = self.pose.position;
        [p.x, p.y, p.z]
    }

    /// Orientation as a unit quaternion `[x, y, z, w]`.
    pub fn orientation_xyzw(&self) -> [f64; 4] {
        let q = self.pose.orientation;
        [q.x, q.y, q.z, q.w]
    }

    /// The frame the pose is expressed in.
    pub fn frame_id(&self) -> &str {
        &self.header.frame_id
    }

    /// The stamp in nanoseconds.
    pub fn stamp_ns(&self) -> u64 {
        self.header.stamp_ns()
    }

    /// CDR (little-endian, with encapsulation header) encoding.
    pub fn to_cdr(&self) -> Result<Vec<u8>, String> {
        cdr::serialize::<_, _, cdr::CdrLe>(self, cdr::Infinite).map_err(|e| e.to_string())
    }

    /// Decodes a CDR payload.
    pub fn from_cdr(bytes: &[u8]) -> Result<Self, String> {
        cdr::deserialize::<Self>(bytes).map_err(|e| e.to_string())
    }
}

#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
struct Transform {
    translation: Vector3,
    rotation: Quaternion,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
struct TransformStamped {
    header: Header,
    child_frame_id: String,
    transform: Transform,
}

/// A ROS 2 `tf2_msgs/msg/TFMessage`: a list of stamped parent -> child transforms.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct TfMessage {
    transforms: Vec<TransformStamped>,
}

impl TfMessage {
    /// Adds `parent_from_child` at `t_ns`: translation [m] and unit quaternion `[x, y, z, w]`.
    pub fn push(&mut self, t_ns: u64, parent: &str, child: &str, translation_m: [f64; 3], rotation_xyzw: [f64; 4]) {
        let [x, y, z] = translation_m;
        let [qx, qy, qz, qw] = rotation_xyzw;
        self.transforms.push(TransformStamped {
            header: Header::at(t_ns, parent),
            child_frame_id: child.to_string(),
            transform: Transform {
                translation: Vector3 { x, y, z },
                rotation: Quaternion {
                    x: qx,
                    y: qy,
                    z: qz,
                    w: qw,
                },
            },
        });
    }

    /// The transforms as (parent, child, translation [m], quaternion `[x, y, z, w]`).
    pub fn transforms(&self) -> impl Iterator<Item = (&str, &str, [f64; 3], [f64; 4])> {
        self.transforms.iter().map(|t| {
            let (p, r) = (t.transform.translation, t.transform.rotation);
            (
                t.header.frame_id.as_str(),
                t.child_frame_id.as_str(),
                [p.x, p.y, p.z],
                [r.x, r.y, r.z, r.w],
            )
        })
    }

    /// CDR (little-endian, with encapsulation header) encoding.
    pub fn to_cdr(&self) -> Result<Vec<u8>, String> {
        cdr::serialize::<_, _, cdr::CdrLe>(self, cdr::Infinite).map_err(|e| e.to_string())
    }

    /// Decodes a CDR payload.
    pub fn from_cdr(bytes: &[u8]) -> Result<Self, String> {
        cdr::deserialize::<Self>(bytes).map_err(|e| e.to_string())
    }
}

/// A ROS 2 `std_msgs/msg/String`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
struct StringMessage {
    data: String,
}

/// An MCAP writer over any seekable sink, with one channel per topic.
pub struct McapWriter<W: Write + Seek> {
    writer: mcap::Writer<W>,
    origin: String,
    schemas: BTreeMap<&'static str, u16>,
    channels: BTreeMap<String, (u16, u32)>,
}

impl<W: Write + Seek> McapWriter<W> {
    /// Starts writing to `sink`; `origin` names it in messages.
    pub fn new(sink: W, origin: &str) -> Result<Self, String> {
        let writer = mcap::WriteOptions::new()
            .library(concat!("spindle ", env!("CARGO_PKG_VERSION")))
            .profile("ros2")
            .create(sink)
            .map_err(|e| format!("{origin}: {e}"))?;
        Ok(Self {
            writer,
            origin: origin.to_string(),
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
        })
    }

    fn channel(
        &mut self,
        topic: &str,
        schema_name: &'static str,
        schema_encoding: &str,
        schema_data: &[u8],
        message_encoding: &str,
    ) -> Result<(), String> {
        if self.channels.contains_key(topic) {
            return Ok(());
        }
        let schema_id = match self.schemas.get(schema_name) {
            Some(id) => *id,
            None => {
                let id = self
                    .writer
                    .add_schema(schema_name, schema_encoding, schema_data)
                    .map_err(|e| e.to_string())?;
                self.schemas.insert(schema_name, id);
                id
            }
        };
        let id = self
            .writer
            .add_channel(schema_id, topic, message_encoding, &BTreeMap::new())
            .map_err(|e| e.to_string())?;
        self.channels.insert(topic.to_string(), (id, 0));
        Ok(())
    }

    fn write(&mut self, topic: &str, t_ns: u64, data: &[u8]) -> Result<(), String> {
        let (channel_id, seq) = self.channels.get_mut(topic).expect("channel added");
        *seq += 1;
        let header = MessageHeader {
            channel_id: *channel_id,
            sequence: *seq,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| format!("{}: {e}", self.origin))
    }

    /// Writes a joint state on `topic`.
    pub fn joint_state(&mut self, topic: &str, state: &JointState) -> Result<(), String> {
        self.channel(
            topic,
            schema::JOINT_STATE_SCHEMA_NAME,
            schema::ROS2_SCHEMA_ENCODING,
            schema::JOINT_STATE_DEFINITION.as_bytes(),
            schema::CDR_MESSAGE_ENCODING,
        )?;
        let bytes = state.to_cdr()?;
        self.write(topic, state.stamp_ns(), &bytes)
    }

    /// Writes a stamped pose on `topic`.
    pub fn pose_stamped(&mut self, topic: &str, pose: &PoseStamped) -> Result<(), String> {
        self.channel(
            topic,
            schema::POSE_STAMPED_SCHEMA_NAME,
            schema::ROS2_SCHEMA_ENCODING,
            schema::POSE_STAMPED_DEFINITION.as_bytes(),
            schema::CDR_MESSAGE_ENCODING,
        )?;
        let bytes = pose.to_cdr()?;
        self.write(topic, pose.stamp_ns(), &bytes)
    }

    /// Writes a JSON samples message on `topic`.
    pub fn samples(&mut self, topic: &str, t_ns: u64, message: &serde_json::Value) -> Result<(), String> {
        self.json(
            topic,
            schema::SAMPLES_SCHEMA_NAME,
            schema::SAMPLES_JSON_SCHEMA,
            t_ns,
            message,
        )
    }

    /// Writes a `foxglove.SceneUpdate` (JSON) on `topic`.
    pub fn scene_update(&mut self, topic: &str, t_ns: u64, message: &serde_json::Value) -> Result<(), String> {
        self.json(
            topic,
            schema::SCENE_UPDATE_SCHEMA_NAME,
            schema::SCENE_UPDATE_JSON_SCHEMA,
            t_ns,
            message,
        )
    }

    fn json(
        &mut self,
        topic: &str,
        schema_name: &'static str,
        json_schema: &str,
        t_ns: u64,
        message: &serde_json::Value,
    ) -> Result<(), String> {
        self.channel(
            topic,
            schema_name,
            schema::JSONSCHEMA_ENCODING,
            json_schema.as_bytes(),
            schema::JSON_ENCODING,
        )?;
        let bytes = serde_json::to_vec(message).map_err(|e| e.to_string())?;
        self.write(topic, t_ns, &bytes)
    }

    /// Writes link transforms on `topic` (stamped with the first transform's time, 0 when empty).
    pub fn tf(&mut self, topic: &str, message: &TfMessage) -> Result<(), String> {
        self.channel(
            topic,
            schema::TF_MESSAGE_SCHEMA_NAME,
            schema::ROS2_SCHEMA_ENCODING,
            schema::TF_MESSAGE_DEFINITION.as_bytes(),
            schema::CDR_MESSAGE_ENCODING,
        )?;
        let t_ns = message.transforms.first().map_or(0, |t| t.header.stamp_ns());
        let bytes = message.to_cdr()?;
        self.write(topic, t_ns, &bytes)
    }

    /// Writes a `std_msgs/msg/String` on `topic` at `t_ns`.
    pub fn string(&mut self, topic: &str, t_ns: u64, data: &str) -> Result<(), String> {
        self.channel(
            topic,
            schema::STRING_SCHEMA_NAME,
            schema::ROS2_SCHEMA_ENCODING,
            schema::STRING_DEFINITION.as_bytes(),
            schema::CDR_MESSAGE_ENCODING,
        )?;
        let message = StringMessage { data: data.to_string() };
        let bytes = cdr::serialize::<_, _, cdr::CdrLe>(&message, cdr::Infinite).map_err(|e| e.to_string())?;
        self.write(topic, t_ns, &bytes)
    }

    /// Writes the summary and index (explicitly: Drop would swallow errors) and returns the sink.
    pub fn finish_into(mut self) -> Result<W, String> {
        self.writer.finish().map_err(|e| format!("{}: {e}", self.origin))?;
        Ok(self.writer.into_inner())
    }
}

/// An MCAP file being written atomically.
pub struct McapFile {
    inner: McapWriter<BufWriter<File>>,
    path: TempPath,
}

impl McapFile {
    /// Starts a file at `dest` (written as a temporary file until [`finish`](Self::finish)).
    pub fn create(dest: &Path) -> Result<Self, String> {
        let (path, file) = TempPath::create(dest)?;
        let inner = McapWriter::new(BufWriter::new(file), &dest.display().to_string())?;
        Ok(Self { inner, path })
    }

    /// Writes a joint state on `topic`.
    pub fn joint_state(&mut self, topic: &str, state: &JointState) -> Result<(), String> {
        self.inner.joint_state(topic, state)
    }

    /// Writes a JSON samples message on `topic`.
    pub fn samples(&mut self, topic: &str, t_ns: u64, message: &serde_json::Value) -> Result<(), String> {
        self.inner.samples(topic, t_ns, message)
    }

    /// Finishes the file (summary, index) and renames it into place.
    pub fn finish(self) -> Result<(), String> {
        let origin = self.inner.origin.clone();
        let buffered = self.inner.finish_into()?;
        let file = buffered.into_inner().map_err(|e| format!("{origin}: {e}"))?;
        self.path.persist(file)
    }
}

/// An MCAP file built in memory (for side files of stage items).
pub type McapBuffer = McapWriter<Cursor<Vec<u8>>>;

impl McapWriter<Cursor<Vec<u8>>> {
    /// An empty in-memory MCAP file.
    pub fn in_memory() -> Result<Self, String> {
        Self::new(Cursor::new(Vec::new()), "in-memory MCAP")
    }

    /// Finishes and returns the bytes.
    pub fn finish(self) -> Result<Vec<u8>, String> {
        Ok(self.finish_into()?.into_inner())
    }
}

/// One message read back: topic, schema name, log time and payload.
pub struct ReadMessage {
    /// Channel topic.
    pub topic: String,
    /// Schema name of the channel.
    pub schema: String,
    /// Log time [ns].
    pub log_time_ns: u64,
    /// Payload bytes.
    pub data: Vec<u8>,
}

/// Reads every message of an MCAP file, in file order.
pub fn read_messages(origin: &str, bytes: &[u8]) -> Result<Vec<ReadMessage>, String> {
    let stream = mcap::MessageStream::new(bytes).map_err(|e| format!("{origin}: not a readable MCAP file: {e}"))?;
    let mut out = Vec::new();
    for m in stream {
        let m = m.map_err(|e| format!("{origin}: truncated or corrupt MCAP: {e}"))?;
        out.push(ReadMessage {
            topic: m.channel.topic.clone(),
            schema: m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
            log_time_ns: m.log_time,
            data: m.data.into_owned(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_state_cdr_layout_is_ros2() {
        let s = JointState::new(1_500_000_000, "base", vec!["j1".into()], vec![0.5], vec![]);
        let b = s.to_cdr().unwrap();
        assert_eq!(&b[..4], &[0, 1, 0, 0], "CDR little-endian encapsulation");
        assert_eq!(i32::from_le_bytes(b[4..8].try_into().unwrap()), 1);
        assert_eq!(u32::from_le_bytes(b[8..12].try_into().unwrap()), 500_000_000);
        assert_eq!(u32::from_le_bytes(b[12..16].try_into().unwrap()), 5, "'base' + NUL");
        assert_eq!(JointState::from_cdr(&b).unwrap(), s);
    }

    #[test]
    fn pose_stamped_cdr_layout_is_ros2() {
        let p = PoseStamped::new(2_250_000_000, "world", [0.5, -0.25, 1.0], [0.0, 0.0, 0.6, 0.8]);
        let b = p.to_cdr().unwrap();
        assert_eq!(&b[..4], &[0, 1, 0, 0], "CDR little-endian encapsulation");
        assert_eq!(i32::from_le_bytes(b[4..8].try_into().unwrap()), 2);
        assert_eq!(u32::from_le_bytes(b[8..12].try_into().unwrap()), 250_000_000);
        assert_eq!(u32::from_le_bytes(b[12..16].try_into().unwrap()), 6, "'world' + NUL");
        assert_eq!(&b[16..22], b"world\0");
        // Doubles align to 8 bytes from the end of the encapsulation header: 18 -> 24.
        let f = |k: usize| f64::from_le_bytes(b[28 + 8 * k..36 + 8 * k].try_into().unwrap());
        assert_eq!(
            [f(0), f(1), f(2), f(3), f(4), f(5), f(6)],
            [0.5, -0.25, 1.0, 0.0, 0.0, 0.6, 0.8]
        );
        assert_eq!(b.len(), 28 + 7 * 8);
        assert_eq!(PoseStamped::from_cdr(&b).unwrap(), p);
    }

    #[test]
    fn tf_message_cdr_layout_is_ros2() {
        let mut m = TfMessage::default();
        m.push(3_000_000_001, "world", "base", [1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0]);
        let b = m.to_cdr().unwrap();
        assert_eq!(&b[..4], &[0, 1, 0, 0], "CDR little-endian encapsulation");
        assert_eq!(u32::from_le_bytes(b[4..8].try_into().unwrap()), 1, "sequence length");
        assert_eq!(i32::from_le_bytes(b[8..12].try_into().unwrap()), 3);
        assert_eq!(u32::from_le_bytes(b[12..16].try_into().unwrap()), 1);
        assert_eq!(&b[20..26], b"world\0");
        assert_eq!(u32::from_le_bytes(b[28..32].try_into().unwrap()), 5, "'base' + NUL");
        assert_eq!(&b[32..37], b"base\0");
        // Doubles align to 8 from the end of the encapsulation header: 33 -> 40.
        assert_eq!(f64::from_le_bytes(b[44..52].try_into().unwrap()), 1.0);
        assert_eq!(b.len(), 44 + 7 * 8);
        let back = TfMessage::from_cdr(&b).unwrap();
        assert_eq!(back, m);
        let (parent, child, t, q) = back.transforms().next().unwrap();
        assert_eq!(
            (parent, child, t, q),
            ("world", "base", [1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0])
        );
    }

    #[test]
    fn mcap_round_trip_and_atomic_finish() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("m.mcap");
        let mut f = McapFile::create(&dest).unwrap();
        for i in 0..3u64 {
            let s = JointState::new(
                i * 10_000_000,
                "base",
                vec!["j1".into(), "j2".into()],
                vec![i as f64, 0.0],
                vec![0.0, 0.0],
            );
            f.joint_state("/joint_states", &s).unwrap();
        }
        assert!(!dest.exists(), "not in place before finish");
        f.finish().unwrap();
        let bytes = std::fs::read(&dest).unwrap();
        let msgs = read_messages("m.mcap", &bytes).unwrap();
        assert_eq!(msgs.len(), 3);
        assert_eq!(msgs[2].schema, "sensor_msgs/msg/JointState");
        assert_eq!(JointState::from_cdr(&msgs[2].data).unwrap().position[0], 2.0);
        let truncated = &bytes[..bytes.len() / 2];
        assert!(read_messages("t.mcap", truncated).is_err());
    }
}
