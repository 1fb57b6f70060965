//! The names of docs/topics.md: the node, its message package and its topics.

/// The node's name in the ROS graph.
pub const NODE_NAME: &str = "centroidal_planner";
/// The ROS package of the messages: DDS type `centroidal_msgs::msg::dds_::<Type>_`.
pub const MESSAGE_PACKAGE: &str = "centroidal_msgs";

/// Topic namespace and base names. Absolute on purpose: with ros2-client a relative
/// name on a root-namespace node becomes `rt//name`, which no ROS 2 peer matches.
pub const TOPIC_NAMESPACE: &str = "/centroidal";
pub const CONTACT_PLAN: &str = "contact_plan";
pub const STATE: &str = "state";
pub const TRAJECTORY: &str = "trajectory";
pub const COM_PATH: &str = "com_path";
pub const MARKERS: &str = "markers";

/// The full default names, as recorded.
pub const CONTACT_PLAN_TOPIC: &str = "/centroidal/contact_plan";
pub const STATE_TOPIC: &str = "/centroidal/state";
pub const TRAJECTORY_TOPIC: &str = "/centroidal/trajectory";
pub const COM_PATH_TOPIC: &str = "/centroidal/com_path";
pub const MARKERS_TOPIC: &str = "/centroidal/markers";

/// The full name of one of the node's topics, e.g. `/centroidal/state`.
pub fn default_topic(base: &str) -> String {
    format!("{TOPIC_NAMESPACE}/{base}")
}

/// The frame trajectories are given in when a plan's header names none.
pub const DEFAULT_FRAME: &str = "world";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_names_are_the_namespace_and_the_base() {
        assert_eq!(CONTACT_PLAN_TOPIC, default_topic(CONTACT_PLAN));
        assert_eq!(STATE_TOPIC, default_topic(STATE));
        assert_eq!(TRAJECTORY_TOPIC, default_topic(TRAJECTORY));
        assert_eq!(COM_PATH_TOPIC, default_topic(COM_PATH));
        assert_eq!(MARKERS_TOPIC, default_topic(MARKERS));
    }
}
