//! rosbag2's BagMetadata (what `ros2 bag record` writes to `metadata.yaml`, and the
//! MCAP plugin to the `serialized_metadata` of a file's `rosbag2` record) as serde
//! types, laid out as version 8 of rosbag2 (`rosbag2_storage/yaml.hpp`: the field names
//! and nesting of `convert<BagMetadata>`, `TopicInformation`, `TopicMetadata`,
//! `FileInformation` and the two time types). Written with serde_norway, read back the
//! same way by the tests.
//!
//! Why version 8: see [`super::writer::ROSBAG2_METADATA_VERSION`].

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// `rosbag2_storage::BagMetadata`, version 8 (Iron): every field that version writes,
/// in the order rosbag2 writes them.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BagMetadata {
    pub version: u32,
    pub storage_identifier: String,
    pub duration: Duration,
    pub starting_time: Time,
    pub message_count: u64,
    pub topics_with_message_count: Vec<TopicInformation>,
    pub compression_format: String,
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    pub files: Vec<FileInformation>,
    pub custom_data: BTreeMap<String, String>,
    pub ros_distro: String,
}

/// `std::chrono::nanoseconds` as rosbag2 writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Duration {
    pub nanoseconds: u64,
}

/// A `time_point` as rosbag2 writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    pub nanoseconds_since_epoch: u64,
}

/// `rosbag2_storage::TopicInformation`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopicInformation {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

/// `rosbag2_storage::TopicMetadata` of version 8: `offered_qos_profiles` is one string
/// holding a YAML list ([`super::qos::profiles_yaml`]), `type_description_hash` the
/// RIHS01 hash or empty (unknown).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    pub offered_qos_profiles: String,
    pub type_description_hash: String,
}

/// `rosbag2_storage::FileInformation`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileInformation {
    pub path: String,
    pub starting_time: Time,
    pub duration: Duration,
    pub message_count: u64,
}

impl BagMetadata {
    /// The YAML document rosbag2 reads.
    pub fn to_yaml(&self) -> String {
        // Strings, integers, sequences and string maps: nothing serde_norway can refuse.
        serde_norway::to_string(self).expect("BagMetadata serializes")
    }

    pub fn from_yaml(text: &str) -> Result<Self, serde_norway::Error> {
        serde_norway::from_str(text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A one-topic, one-file `metadata.yaml` in rosbag2's version 8 layout, written by
    /// hand from `rosbag2_storage/yaml.hpp` (the keys and nesting of its `encode`s,
    /// yaml-cpp's block style, `~` for an empty `custom_data`); the hash is illustrative.
    const ROSBAG2_V8: &str = r#"rosbag2_bagfile_information:
  version: 8
  storage_identifier: mcap
  duration:
    nanoseconds: 1500000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 2
  topics_with_message_count:
    - topic_metadata:
        name: /chatter
        type: std_msgs/msg/String
        serialization_format: cdr
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: RIHS01_0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef
      message_count: 2
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - rosbag2_0.mcap
  files:
    - path: rosbag2_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1700000000000000000
      duration:
        nanoseconds: 1500000000
      message_count: 2
  custom_data: ~
  ros_distro: iron
"#;

    #[test]
    fn rosbag2s_own_metadata_reads_into_these_types_and_back() {
        // metadata.yaml wraps the document in one key; serialized_metadata does not.
        let outer: BTreeMap<String, serde_norway::Value> =
            serde_norway::from_str(ROSBAG2_V8).unwrap();
        let inner = serde_norway::to_string(&outer["rosbag2_bagfile_information"]).unwrap();
        // yaml-cpp writes an empty map as `~`: rosbag2 reads either.
        let inner = inner.replace("custom_data: null", "custom_data: {}");
        let bag = BagMetadata::from_yaml(&inner).unwrap();
        assert_eq!(bag.version, 8);
        assert_eq!(bag.duration.nanoseconds, 1_500_000_000);
        let topic = &bag.topics_with_message_count[0];
        assert_eq!(topic.topic_metadata.type_name, "std_msgs/msg/String");
        assert!(topic
            .topic_metadata
            .offered_qos_profiles
            .contains("depth: 0"));
        assert_eq!(bag.files[0].path, "rosbag2_0.mcap");
        assert_eq!(bag.ros_distro, "iron");
        // Ours, written and read back, is the same document with the same names.
        let written = bag.to_yaml();
        assert_eq!(BagMetadata::from_yaml(&written).unwrap(), bag);
        let ours: serde_norway::Value = serde_norway::from_str(&written).unwrap();
        let theirs: serde_norway::Value = serde_norway::from_str(&inner).unwrap();
        assert_eq!(ours, theirs);
    }

    #[test]
    fn a_misnamed_or_missing_field_is_refused() {
        let bag = BagMetadata {
            version: 8,
            storage_identifier: "mcap".into(),
            duration: Duration { nanoseconds: 0 },
            starting_time: Time {
                nanoseconds_since_epoch: 0,
            },
            message_count: 0,
            topics_with_message_count: Vec::new(),
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: vec!["a.mcap".into()],
            files: Vec::new(),
            custom_data: BTreeMap::new(),
            ros_distro: "jazzy".into(),
        };
        let yaml = bag.to_yaml();
        assert!(yaml.contains("topics_with_message_count: []"), "{yaml}");
        assert!(BagMetadata::from_yaml(&yaml.replace("ros_distro", "distro")).is_err());
        assert!(BagMetadata::from_yaml(&yaml.replace("ros_distro: jazzy\n", "")).is_err());
    }
}
