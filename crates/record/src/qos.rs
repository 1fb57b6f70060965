//! The QoS profiles a recording stores per topic (`offered_qos_profiles` in each
//! channel's metadata and in rosbag2's `serialized_metadata`), so that `ros2 bag play`
//! republishes a latched topic as transient local.
//!
//! rosbag2 parses the YAML by the BagMetadata version of the file's `rosbag2` record
//! (`rosbag2_storage/qos.cpp`): up to version 8 the enums are the integers of
//! `rmw_qos_profile_t`, from 9 on they are strings, and a reader given the wrong kind
//! fails. We write version 8 with integers: Humble's MCAP plugin (which reads no
//! version from the file and parses integers) and every later one (which takes the
//! version from `serialized_metadata`) then agree, and rosbags accepts either.

/// `rmw_qos_history_policy_t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum History {
    KeepLast(u32),
    KeepAll,
    /// What discovery reports for a remote writer: DDS does not announce history.
    Unknown,
}

/// `rmw_qos_reliability_policy_t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    Reliable,
    BestEffort,
    Unknown,
}

/// `rmw_qos_durability_policy_t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    TransientLocal,
    Volatile,
    Unknown,
}

/// `rmw_qos_liveliness_policy_t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveliness {
    Automatic,
    /// DDS MANUAL_BY_PARTICIPANT (rmw's deprecated MANUAL_BY_NODE).
    ManualByNode,
    ManualByTopic,
    Unknown,
}

/// One publisher's QoS as rosbag2 records it. Durations in ns; `None` = infinite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OfferedQos {
    pub history: History,
    pub reliability: Reliability,
    pub durability: Durability,
    pub deadline_ns: Option<u64>,
    pub lifespan_ns: Option<u64>,
    pub liveliness: Liveliness,
    pub liveliness_lease_ns: Option<u64>,
}

impl OfferedQos {
    /// Reliable, transient local, keep last 1, infinite durations: the node's published
    /// topics (docs/topics.md: the trajectory's QoS, also the path's and the markers').
    pub const fn latched() -> Self {
        OfferedQos {
            history: History::KeepLast(1),
            reliability: Reliability::Reliable,
            durability: Durability::TransientLocal,
            deadline_ns: None,
            lifespan_ns: None,
            liveliness: Liveliness::Automatic,
            liveliness_lease_ns: None,
        }
    }

    /// The profile as version 8 writes it.
    fn to_v8(self) -> ProfileV8 {
        let (history, depth) = match self.history {
            History::KeepLast(depth) => (1, depth),
            History::KeepAll => (2, 0),
            History::Unknown => (3, 0),
        };
        ProfileV8 {
            history,
            depth,
            reliability: match self.reliability {
                Reliability::Reliable => 1,
                Reliability::BestEffort => 2,
                Reliability::Unknown => 3,
            },
            durability: match self.durability {
                Durability::TransientLocal => 1,
                Durability::Volatile => 2,
                Durability::Unknown => 3,
            },
            deadline: RmwDuration::from_ns(self.deadline_ns),
            lifespan: RmwDuration::from_ns(self.lifespan_ns),
            liveliness: match self.liveliness {
                Liveliness::Automatic => 1,
                Liveliness::ManualByNode => 2,
                Liveliness::ManualByTopic => 3,
                Liveliness::Unknown => 4,
            },
            liveliness_lease_duration: RmwDuration::from_ns(self.liveliness_lease_ns),
            avoid_ros_namespace_conventions: false,
        }
    }
}

/// One profile in the keys and order of rosbag2's `convert<rclcpp::QoS>` (qos.cpp) up
/// to version 8: the enums as the integers of `rmw_qos_profile_t`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ProfileV8 {
    history: u8,
    depth: u32,
    reliability: u8,
    durability: u8,
    deadline: RmwDuration,
    lifespan: RmwDuration,
    liveliness: u8,
    liveliness_lease_duration: RmwDuration,
    avoid_ros_namespace_conventions: bool,
}

/// `rmw_time_t` as rosbag2 writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RmwDuration {
    sec: u64,
    nsec: u64,
}

impl RmwDuration {
    /// `RMW_DURATION_INFINITE` as rosbag2 writes it for `None`: INT64_MAX ns split into
    /// sec and nsec.
    fn from_ns(ns: Option<u64>) -> Self {
        let (sec, nsec) = ns.map_or((9_223_372_036, 854_775_807), |ns| {
            (ns / 1_000_000_000, ns % 1_000_000_000)
        });
        RmwDuration { sec, nsec }
    }
}

/// The profiles as the YAML sequence of BagMetadata version 8 (integer enums); the
/// empty string for none, which rosbag2 reads as "no recorded profiles".
pub fn profiles_yaml(profiles: &[OfferedQos]) -> String {
    if profiles.is_empty() {
        return String::new();
    }
    let v8: Vec<ProfileV8> = profiles.iter().map(|q| q.to_v8()).collect();
    // Integers and booleans only: nothing serde_norway can refuse.
    serde_norway::to_string(&v8).expect("QoS profiles serialize")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_are_rosbag2_version_8_yaml() {
        let remote = OfferedQos {
            history: History::Unknown,
            reliability: Reliability::BestEffort,
            durability: Durability::Volatile,
            deadline_ns: Some(1_500_000_000),
            ..OfferedQos::latched()
        };
        let yaml = profiles_yaml(&[OfferedQos::latched(), remote]);
        let v: serde_norway::Value = serde_norway::from_str(&yaml).unwrap();
        let first = &v[0];
        assert_eq!(first["history"].as_u64(), Some(1));
        assert_eq!(first["depth"].as_u64(), Some(1));
        assert_eq!(first["reliability"].as_u64(), Some(1));
        assert_eq!(first["durability"].as_u64(), Some(1));
        assert_eq!(first["deadline"]["sec"].as_u64(), Some(9_223_372_036));
        assert_eq!(first["deadline"]["nsec"].as_u64(), Some(854_775_807));
        assert_eq!(
            first["avoid_ros_namespace_conventions"].as_bool(),
            Some(false)
        );
        let second = &v[1];
        assert_eq!(second["history"].as_u64(), Some(3));
        assert_eq!(second["reliability"].as_u64(), Some(2));
        assert_eq!(second["durability"].as_u64(), Some(2));
        assert_eq!(second["deadline"]["sec"].as_u64(), Some(1));
        assert_eq!(second["deadline"]["nsec"].as_u64(), Some(500_000_000));
        assert_eq!(profiles_yaml(&[]), "");
        // Every key of rosbag2's version 8 profile, and no other.
        let back: Vec<ProfileV8> = serde_norway::from_str(&yaml).unwrap();
        assert_eq!(back, vec![OfferedQos::latched().to_v8(), remote.to_v8()]);
    }

    #[test]
    fn a_profile_as_rosbag2_writes_it_reads_back() {
        // An rclpy default publisher (reliable, volatile) as rosbag2 records a remote
        // writer (history unknown), in version 8's keys and yaml-cpp's block style,
        // written by hand from qos.cpp's encode.
        let rosbag2 = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false\n";
        let theirs: Vec<ProfileV8> = serde_norway::from_str(rosbag2).unwrap();
        let ours = OfferedQos {
            history: History::Unknown,
            durability: Durability::Volatile,
            ..OfferedQos::latched()
        };
        assert_eq!(theirs, vec![ours.to_v8()]);
        assert_eq!(profiles_yaml(&[ours]), rosbag2);
    }
}
