//! Recordings in MCAP as rosbag2 writes them: written, scanned and recovered. Nothing of
//! the planner or the node: offline replay is `centroidal_session::replay`.
//!
//! - [`writer`]: [`BagWriter`] (synchronous, split files) and [`Recorder`] (the node's
//!   non-blocking recorder: a bounded queue in front of an I/O thread).
//! - [`qos`]: the QoS profiles stored per topic, in rosbag2's YAML.
//! - [`bag_metadata`]: rosbag2's BagMetadata (version 8) as serde types.
//! - [`scan`]: a record-by-record reader that also walks files whose writer was killed.
//! - [`recover`]: `centroidal recover`, a killed writer's file made valid again.
//!
//! Nothing here depends on DDS: the node hands over CDR payloads and times.

pub mod bag_metadata;
pub mod qos;
pub mod recover;
pub mod scan;
pub mod writer;

/// The type names and `ros2msg` schemas of the recorded types (`centroidal_msgs::schema`).
pub use centroidal_msgs::schema;

pub use writer::{
    BagOptions, BagWriter, FileNaming, MessageTimes, RecordError, Recorder, RecorderOptions,
    RecorderStatus,
};

/// The node's topic names (docs/topics.md), as recorded (absolute).
pub use centroidal_msgs::topics::{
    COM_PATH_TOPIC, CONTACT_PLAN_TOPIC, MARKERS_TOPIC, STATE_TOPIC, TRAJECTORY_TOPIC,
};
