//! MCAP channel and message schemas.
//!
//! Joint trajectories are written as ROS 2 `sensor_msgs/msg/JointState` in
//! CDR so that ROS 2 tools and Foxglove open them as they are, tool poses as
//! `geometry_msgs/msg/PoseStamped`. Hammer-test
//! recordings use spindle's own JSON-encoded message, described by a JSON
//! Schema embedded in the file, one channel per sensor. Scenes for
//! Foxglove's 3D panel add the link transforms (`tf2_msgs/msg/TFMessage`),
//! the URDF (`std_msgs/msg/String`) and geometry as `foxglove.SceneUpdate`
//! (JSON).

/// Schema name of ROS 2 joint states.
pub const JOINT_STATE_SCHEMA_NAME: &str = "sensor_msgs/msg/JointState";
/// Schema encoding of ROS 2 message definitions.
pub const ROS2_SCHEMA_ENCODING: &str = "ros2msg";
/// Message encoding of ROS 2 CDR payloads.
pub const CDR_MESSAGE_ENCODING: &str = "cdr";

/// The full ROS 2 message definition of `sensor_msgs/msg/JointState`, with
/// its dependencies, as ROS 2 bag writers embed it.
pub const JOINT_STATE_DEFINITION: &str = "\
std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
";

/// Schema name of ROS 2 stamped poses.
pub const POSE_STAMPED_SCHEMA_NAME: &str = "geometry_msgs/msg/PoseStamped";

/// The full ROS 2 message definition of `geometry_msgs/msg/PoseStamped`, with
/// its dependencies, as ROS 2 bag writers embed it.
pub const POSE_STAMPED_DEFINITION: &str = "\
std_msgs/Header header
geometry_msgs/Pose pose
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
";

/// Schema name of a block of hammer-test samples from one sensor channel.
pub const SAMPLES_SCHEMA_NAME: &str = "spindle.modal.Samples";
/// Schema and message encoding of the samples message.
pub const JSON_ENCODING: &str = "json";
/// Schema encoding of the samples schema.
pub const JSONSCHEMA_ENCODING: &str = "jsonschema";

/// JSON Schema of `spindle.modal.Samples`: one block of uniformly sampled
/// values of one sensor channel. A recording holds one channel per sensor
/// (topic `/hammer/force` or `/acc/<point>/<axis>`), one message per blow.
pub const SAMPLES_JSON_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "spindle.modal.Samples",
  "type": "object",
  "additionalProperties": false,
  "required": ["sensor_id", "quantity", "unit", "sample_rate_hz", "blow", "values"],
  "properties": {
    "sensor_id": {"type": "string", "description": "sensor id, e.g. 'hammer' or 'acc_p3_z'"},
    "quantity": {"enum": ["force", "acceleration"], "description": "what the sensor measures"},
    "point": {"type": "string", "description": "measurement point id (responses only)"},
    "axis": {"enum": ["x", "y", "z"], "description": "measurement direction (responses only)"},
    "unit": {"enum": ["N", "m/s^2", "V"], "description": "unit of `values`; V means raw volts converted with `sensitivity_mv_per_unit`"},
    "sensitivity_mv_per_unit": {"type": "number", "exclusiveMinimum": 0, "description": "mV/N or mV/(m/s^2); required when unit is V"},
    "sample_rate_hz": {"type": "number", "exclusiveMinimum": 0},
    "blow": {"type": "integer", "minimum": 1, "description": "1-based blow number"},
    "values": {"type": "array", "items": {"type": "number"}}
  }
}"#;

/// Schema name of ROS 2 transform lists (`/tf`).
pub const TF_MESSAGE_SCHEMA_NAME: &str = "tf2_msgs/msg/TFMessage";

/// The full ROS 2 message definition of `tf2_msgs/msg/TFMessage`, with its
/// dependencies, as ROS 2 bag writers embed it.
pub const TF_MESSAGE_DEFINITION: &str = "\
geometry_msgs/TransformStamped[] transforms
================================================================================
MSG: geometry_msgs/TransformStamped
std_msgs/Header header
string child_frame_id
geometry_msgs/Transform transform
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Transform
geometry_msgs/Vector3 translation
geometry_msgs/Quaternion rotation
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
";

/// Schema name of a ROS 2 string message (`/robot_description`).
pub const STRING_SCHEMA_NAME: &str = "std_msgs/msg/String";

/// The ROS 2 message definition of `std_msgs/msg/String`.
pub const STRING_DEFINITION: &str = "string data\n";

/// Schema name of Foxglove's scene entities message.
pub const SCENE_UPDATE_SCHEMA_NAME: &str = "foxglove.SceneUpdate";

/// JSON Schema of `foxglove.SceneUpdate`, as published by Foxglove
/// (`@foxglove/schemas` 2.1.0, MIT): Foxglove's 3D panel draws messages of
/// this name in JSON encoding with it.
pub const SCENE_UPDATE_JSON_SCHEMA: &str = include_str!("foxglove_scene_update.json");
