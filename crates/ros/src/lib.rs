//! The ROS 2 node: the planner behind the topics of docs/topics.md, over DDS with
//! ros2-client.
//!
//! - [`node`]: DDS wiring (context, topics, QoS, the event loop, shutdown on signals).
//! - [`graph`]: the node's topics (name, message type, direction, QoS) in one table.
//! - [`params`]: the node's ROS parameters (the solver settings plus node settings),
//!   validated by [`PlannerSettings::set`](centroidal_core::model::PlannerSettings::set), and the
//!   ROS-style parameters YAML (`--params-file`).
//! - `centroidal_session` (`time`, `scheduler`, `job`): what to solve when, without DDS
//!   (shared with replay).
//! - [`visualization`]: `nav_msgs/Path` and `visualization_msgs/MarkerArray` of every
//!   trajectory, for rviz2 and Foxglove.
//! - [`recording`]: the `record_path` parameter: what the node receives and publishes,
//!   recorded to MCAP without ever blocking the planning.
//! - [`capture_region`]: `/centroidal/capture_region`, the capture region of the latest
//!   solve as `geometry_msgs/PolygonStamped` (the `capture_region_rate` parameter).
//! - [`realtime_replay`]: `centroidal replay --realtime`, a recording's inputs published
//!   again on DDS at their recorded pace.
//! - [`client`]: [`client::PlannerClient`], the node's peer for Rust users (plans and
//!   states out, trajectories and capture regions in, waits by discovery events).
//! - [`security`]: SROS2 (ROS_SECURITY_* and `--enclave`): the enclave found, checked and
//!   given to a secure participant.
//! - [`clock`]: the node's ROS clock (wall, or `/clock` with `use_sim_time`).
//! - [`wire`]: received samples as the bytes that came off the wire; input topics with
//!   a bounded DDS cache.
//!
//! The planner core (`model`, `transcription`, `solve`) knows nothing of this module.

pub mod capture_region;
pub mod client;
pub mod clock;
pub mod graph;
pub mod node;
pub mod params;
pub mod realtime_replay;
pub mod recording;
pub mod security;
pub mod visualization;
pub mod wire;

#[cfg(any(
    all(feature = "humble", feature = "jazzy"),
    all(feature = "humble", feature = "kilted"),
    all(feature = "jazzy", feature = "kilted")
))]
compile_error!(
    "choose one ROS 2 distribution: `--no-default-features --features humble` (or kilted); jazzy is the default"
);

/// The ROS 2 distribution this build speaks to (the `humble`, `jazzy` or `kilted`
/// feature), as recordings name it in `ros_distro`.
pub const ROS_DISTRO: &str = ros2_client::distributions::COMPILED_ROS_DISTRO.as_str();

use ros2_client::log::LogLevel;
use ros2_client::rosout::NodeLoggingHandle;
use ros2_client::{rosout, MessageTypeName};

pub use centroidal_session::topics::{default_topic, MESSAGE_PACKAGE, NODE_NAME, TOPIC_NAMESPACE};

/// A topic remapping `FROM:=TO` of the command line (`--remap`), both absolute names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    pub from: String,
    pub to: String,
}

impl std::str::FromStr for Remap {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let Some((from, to)) = text.split_once(":=") else {
            return Err(format!("--remap {text:?}: expected FROM:=TO, e.g. /centroidal/state:=/robot/centroidal_state"));
        };
        for name in [from, to] {
            split_topic_name(name).map_err(|e| format!("--remap {text:?}: {e}"))?;
        }
        Ok(Remap {
            from: from.trim_end_matches('/').into(),
            to: to.trim_end_matches('/').into(),
        })
    }
}

/// The name a topic gets after the remappings (the last matching one wins, as with
/// ROS 2's `--ros-args -r`); names that match none stay.
pub fn remapped(name: &str, remaps: &[Remap]) -> String {
    remaps
        .iter()
        .rev()
        .find(|r| r.from == name)
        .map_or_else(|| name.to_string(), |r| r.to.clone())
}

/// Splits an absolute topic name into ros2-client's (namespace, base name): absolute
/// because a relative name on a root-namespace node becomes `rt//name`.
pub fn split_topic_name(name: &str) -> Result<(String, String), String> {
    let name = name.trim_end_matches('/');
    if !name.starts_with('/') {
        return Err(format!(
            "topic {name:?}: must be an absolute name (start with '/')"
        ));
    }
    let (namespace, base) = name.rsplit_once('/').unwrap_or(("", name));
    let valid = |part: &str| {
        !part.is_empty()
            && !part.starts_with(|c: char| c.is_ascii_digit())
            && part.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    if !valid(base) || !namespace.split('/').skip(1).all(valid) {
        return Err(format!(
            "topic {name:?}: each part must be letters, digits and '_', not starting with a digit"
        ));
    }
    Ok((
        if namespace.is_empty() {
            "/".into()
        } else {
            namespace.into()
        },
        base.into(),
    ))
}

/// The DDS type name of a message, from its package and name
/// ([`centroidal_msgs::RosMessage`], where every type name of the node is kept).
pub fn message_type<M: centroidal_msgs::RosMessage>() -> MessageTypeName {
    MessageTypeName::new(M::PACKAGE, M::NAME)
}

/// The DDS type name of a `centroidal_msgs` message by its name, e.g. `ContactPlan`.
pub fn type_name(message: &str) -> MessageTypeName {
    MessageTypeName::new(MESSAGE_PACKAGE, message)
}

/// QoS of the topics ([`graph`] says which topic has which).
pub mod qos {
    use ros2_client::qos::{Durability, History, WhenFull};
    use ros2_client::QosProfile;
    use std::time::Duration;

    /// How long a reliable publish may wait for a full send window before giving up.
    pub const RELIABLE_WAIT: Duration = Duration::from_millis(100);

    /// `/centroidal/contact_plan` and `/centroidal/trajectory`: reliable, keep last 1,
    /// transient local, so that a late joiner still gets the latest plan or trajectory.
    pub const fn latched() -> QosProfile {
        QosProfile::publisher_default()
            .reliability_reliable(WhenFull::Wait(RELIABLE_WAIT))
            .durability(Durability::TransientLocal)
            .history(History::KeepLast { depth: 1 })
    }

    /// `/centroidal/state` as the node reads it: best effort, so that both best-effort
    /// (sensor-style) and reliable writers match; keep last 1 because only the newest
    /// state matters.
    pub const fn state_reader() -> QosProfile {
        QosProfile::subscription_default()
            .reliability_best_effort()
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 1 })
    }

    /// A state writer (the demo, tests): reliable, volatile, keep last 1.
    pub const fn state_writer() -> QosProfile {
        QosProfile::publisher_default()
            .reliability_reliable(WhenFull::Wait(RELIABLE_WAIT))
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 1 })
    }
}

/// `ROS_DOMAIN_ID` as ROS 2 reads it (ros2-client itself always uses domain 0).
/// Unset or empty means 0; anything else must be a number in 0..=232.
pub fn domain_id_from_env() -> Result<u16, String> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(text) if text.trim().is_empty() => Ok(0),
        Ok(text) => match text.trim().parse::<u16>() {
            // 232 is the largest domain whose RTPS ports (7400 + 250 d + ...) fit in u16.
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(format!(
                "ROS_DOMAIN_ID={text:?}: expected an integer in 0..=232"
            )),
        },
    }
}

/// Logs to stderr and, when the node has one, to `/rosout`. Cheap to clone; usable
/// from any thread.
#[derive(Clone, Default)]
pub struct Logger {
    rosout: Option<std::sync::Arc<NodeLoggingHandle>>,
}

impl centroidal_session::Log for Logger {
    fn info(&self, text: &str) {
        self.log(LogLevel::Info, text)
    }
    fn warn(&self, text: &str) {
        self.log(LogLevel::Warn, text)
    }
}

impl Logger {
    pub fn stderr_only() -> Self {
        Logger { rosout: None }
    }

    pub fn with_rosout(handle: NodeLoggingHandle) -> Self {
        Logger {
            rosout: Some(std::sync::Arc::new(handle)),
        }
    }

    pub fn log(&self, level: LogLevel, text: &str) {
        let tag = match level {
            LogLevel::Fatal => "FATAL",
            LogLevel::Error => "ERROR",
            LogLevel::Warn => "WARN",
            LogLevel::Info => "INFO",
            LogLevel::Debug => "DEBUG",
        };
        eprintln!("[{tag}] [{NODE_NAME}] {text}");
        if let Some(handle) = &self.rosout {
            rosout!(**handle, level, "{}", text);
        }
    }

    pub fn info(&self, text: &str) {
        self.log(LogLevel::Info, text)
    }
    pub fn warn(&self, text: &str) {
        self.log(LogLevel::Warn, text)
    }
    pub fn error(&self, text: &str) {
        self.log(LogLevel::Error, text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remaps_parse_and_apply_last_match_wins() {
        let r: Remap = "/centroidal/state:=/robot/centroidal_state"
            .parse()
            .unwrap();
        assert_eq!(
            split_topic_name(&r.to).unwrap(),
            ("/robot".into(), "centroidal_state".into())
        );
        let again: Remap = "/centroidal/state:=/x".parse().unwrap();
        assert_eq!(
            remapped("/centroidal/state", std::slice::from_ref(&r)),
            "/robot/centroidal_state"
        );
        assert_eq!(remapped("/centroidal/state", &[r.clone(), again]), "/x");
        assert_eq!(
            remapped("/centroidal/trajectory", &[r]),
            "/centroidal/trajectory"
        );
        assert_eq!(split_topic_name("/x").unwrap(), ("/".into(), "x".into()));
        for bad in ["state:=/x", "/a:=b", "/a", "/a:=/b c", "/a:=/1b", "/a:=//b"] {
            assert!(bad.parse::<Remap>().is_err(), "{bad}");
        }
    }
}
