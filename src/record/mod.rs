//! Sessions recorded to MCAP as rosbag2 records them, and replayed offline.
//!
//! - [`schema`]: the `ros2msg` schema texts of the recorded types.
//! - [`writer`]: [`BagWriter`] (synchronous, split files) and [`Recorder`] (the node's
//!   non-blocking recorder: a bounded queue in front of an I/O thread).
//! - [`scan`]: a record-by-record reader that also walks files whose writer was killed.
//! - [`recover`]: `centroidal recover`, a killed writer's file made valid again.
//! - [`replay`]: `centroidal replay`, replanning a recording's plans offline (with
//!   `--realtime` the inputs go back on DDS instead: [`crate::ros::realtime_replay`]).
//!
//! Nothing here depends on DDS: the node hands over CDR payloads and times.

pub mod recover;
pub mod replay;
pub mod scan;
pub mod schema;
pub mod writer;

pub use writer::{
    BagOptions, BagWriter, FileNaming, MessageTimes, RecordError, Recorder, RecorderOptions,
    RecorderStatus,
};

/// Topic names of INTERFACE.md, as recorded (absolute).
pub const CONTACT_PLAN_TOPIC: &str = "/centroidal/contact_plan";
pub const STATE_TOPIC: &str = "/centroidal/state";
pub const TRAJECTORY_TOPIC: &str = "/centroidal/trajectory";
pub const COM_PATH_TOPIC: &str = "/centroidal/com_path";
pub const MARKERS_TOPIC: &str = "/centroidal/markers";

#[cfg(test)]
mod tests {
    #[test]
    fn topics_match_the_node() {
        use crate::ros::*;
        assert_eq!(
            super::CONTACT_PLAN_TOPIC,
            format!("{TOPIC_NAMESPACE}/{CONTACT_PLAN_TOPIC}")
        );
        assert_eq!(
            super::STATE_TOPIC,
            format!("{TOPIC_NAMESPACE}/{STATE_TOPIC}")
        );
        assert_eq!(
            super::TRAJECTORY_TOPIC,
            format!("{TOPIC_NAMESPACE}/{TRAJECTORY_TOPIC}")
        );
        assert_eq!(super::replay::TRAJECTORY_TOPIC, super::TRAJECTORY_TOPIC);
    }
}
