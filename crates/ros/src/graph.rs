//! The node's topics, as docs/topics.md's "Topics" table lists them: default name,
//! message type, direction and QoS. The node creates its readers and writers from these
//! entries and tests/docs.rs checks the table against [`node_topics`], so the documented
//! QoS cannot drift from the one peers meet.

use super::capture_region::CAPTURE_REGION_TOPIC;
use super::clock::CLOCK_TOPIC;
use super::qos;
use centroidal_msgs::messages as msg;
use centroidal_msgs::topics::{
    COM_PATH_TOPIC, CONTACT_PLAN_TOPIC, MARKERS_TOPIC, STATE_TOPIC, TRAJECTORY_TOPIC,
};
use centroidal_msgs::visualization::{MarkerArray, Path};
use centroidal_msgs::RosMessage;
use ros2_client::{MessageTypeName, QosProfile};
use std::marker::PhantomData;

/// Whether the node reads or writes a topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    In,
    Out,
}

/// One topic of the node, typed by its message so that a reader or writer made from it
/// cannot carry another type.
#[derive(Debug)]
pub struct Topic<M> {
    /// The default (absolute) name, before `--remap`.
    pub name: &'static str,
    pub direction: Direction,
    /// The parameter that has to be set for the node to use the topic at all.
    pub only_with: Option<&'static str>,
    /// The QoS of the node's reader or writer.
    pub qos: QosProfile,
    message: PhantomData<fn() -> M>,
}

impl<M: RosMessage> Topic<M> {
    const fn new(
        name: &'static str,
        direction: Direction,
        only_with: Option<&'static str>,
        qos: QosProfile,
    ) -> Self {
        Topic {
            name,
            direction,
            only_with,
            qos,
            message: PhantomData,
        }
    }

    /// The DDS type name of the topic's message.
    pub fn message_type(&self) -> MessageTypeName {
        MessageTypeName::new(M::PACKAGE, M::NAME)
    }

    /// The entry without its message type, as [`node_topics`] lists it.
    pub const fn info(self) -> TopicInfo {
        TopicInfo {
            name: self.name,
            package: M::PACKAGE,
            message: M::NAME,
            direction: self.direction,
            only_with: self.only_with,
            qos: self.qos,
        }
    }
}

/// A [`Topic`] with its message type as text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    pub name: &'static str,
    /// The message's ROS package, e.g. `centroidal_msgs`.
    pub package: &'static str,
    /// The message's name in its package, e.g. `ContactPlan`.
    pub message: &'static str,
    pub direction: Direction,
    pub only_with: Option<&'static str>,
    pub qos: QosProfile,
}

/// Latched, so that a node started after the plan was published still gets it.
pub const CONTACT_PLAN: Topic<msg::ContactPlan> =
    Topic::new(CONTACT_PLAN_TOPIC, Direction::In, None, qos::latched());
pub const STATE: Topic<msg::CentroidalState> =
    Topic::new(STATE_TOPIC, Direction::In, None, qos::state_reader());
pub const TRAJECTORY: Topic<msg::CentroidalTrajectory> =
    Topic::new(TRAJECTORY_TOPIC, Direction::Out, None, qos::latched());
/// The outputs for rviz2 and Foxglove are latched too: a display started after the
/// plan still shows it.
pub const COM_PATH: Topic<Path> = Topic::new(COM_PATH_TOPIC, Direction::Out, None, qos::latched());
pub const MARKERS: Topic<MarkerArray> =
    Topic::new(MARKERS_TOPIC, Direction::Out, None, qos::latched());
pub const CAPTURE_REGION: Topic<msg::PolygonStamped> = Topic::new(
    CAPTURE_REGION_TOPIC,
    Direction::Out,
    Some("capture_region_rate"),
    qos::latched(),
);
/// Best effort, so that both rclcpp's ClockQoS publishers and reliable ones match.
pub const CLOCK: Topic<msg::Clock> = Topic::new(
    CLOCK_TOPIC,
    Direction::In,
    Some("use_sim_time"),
    qos::state_reader(),
);

/// The node's log (`rcl_interfaces/Log`): written by ros2-client's own writer
/// (`NodeOptions::enable_rosout`), with the QoS ros2-client gives the topic (its
/// lifespan of 10 s is not in this entry), so the entry is read from there rather than
/// written again.
pub fn rosout() -> TopicInfo {
    TopicInfo {
        name: "/rosout",
        package: "rcl_interfaces",
        message: "Log",
        direction: Direction::Out,
        only_with: None,
        qos: QosProfile::from(&*ros2_client::builtin_topics::rosout::QOS),
    }
}

/// Every topic of the node, in docs/topics.md's order.
pub fn node_topics() -> Vec<TopicInfo> {
    vec![
        CONTACT_PLAN.info(),
        STATE.info(),
        TRAJECTORY.info(),
        COM_PATH.info(),
        MARKERS.info(),
        CAPTURE_REGION.info(),
        CLOCK.info(),
        rosout(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use centroidal_msgs::topics::default_topic;

    #[test]
    fn names_are_absolute_and_each_once() {
        let topics = node_topics();
        let mut names: Vec<_> = topics.iter().map(|t| t.name).collect();
        assert!(names.iter().all(|n| crate::split_topic_name(n).is_ok()));
        names.sort();
        names.dedup();
        assert_eq!(names.len(), topics.len());
        assert_eq!(
            CAPTURE_REGION.name,
            default_topic(crate::capture_region::CAPTURE_REGION)
        );
    }
}
