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

    fn history_value(&self) -> (u8, u32) {
        match self.history {
            History::KeepLast(depth) => (1, depth),
            History::KeepAll => (2, 0),
            History::Unknown => (3, 0),
        }
    }
}

/// `RMW_DURATION_INFINITE` as rosbag2 writes it: INT64_MAX ns split into sec and nsec.
const INFINITE: (u64, u64) = (9_223_372_036, 854_775_807);

fn duration(ns: Option<u64>) -> String {
    let (sec, nsec) = ns.map_or(INFINITE, |ns| (ns / 1_000_000_000, ns % 1_000_000_000));
    format!("\n    sec: {sec}\n    nsec: {nsec}")
}

/// The profiles as the YAML sequence of BagMetadata version 8 (integer enums); the
/// empty string for none, which rosbag2 reads as "no recorded profiles".
pub fn profiles_yaml(profiles: &[OfferedQos]) -> String {
    let mut yaml = String::new();
    for q in profiles {
        let (history, depth) = q.history_value();
        let reliability = match q.reliability {
            Reliability::Reliable => 1,
            Reliability::BestEffort => 2,
            Reliability::Unknown => 3,
        };
        let durability = match q.durability {
            Durability::TransientLocal => 1,
            Durability::Volatile => 2,
            Durability::Unknown => 3,
        };
        let liveliness = match q.liveliness {
            Liveliness::Automatic => 1,
            Liveliness::ManualByNode => 2,
            Liveliness::ManualByTopic => 3,
            Liveliness::Unknown => 4,
        };
        yaml.push_str(&format!(
            "- history: {history}\n  depth: {depth}\n  reliability: {reliability}\n  durability: {durability}\n  deadline:{}\n  lifespan:{}\n  liveliness: {liveliness}\n  liveliness_lease_duration:{}\n  avoid_ros_namespace_conventions: false\n",
            duration(q.deadline_ns),
            duration(q.lifespan_ns),
            duration(q.liveliness_lease_ns),
        ));
    }
    yaml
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
    }
}
