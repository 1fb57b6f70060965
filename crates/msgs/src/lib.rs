//! Every message the `centroidal_planner` node sends or receives, as plain data: Rust
//! mirrors of the `centroidal_msgs` messages (field order and types exactly as in
//! `msg/*.msg`, so that serde's CDR serializer writes what rclpy writes) and of the
//! standard ROS messages the node uses, their type names and `ros2msg` schemas, the
//! node's topic names, ROS time and its conversions, and CDR.
//!
//! - [`messages`]: `centroidal_msgs`, `std_msgs/Header`, `geometry_msgs`,
//!   `rosgraph_msgs/Clock`; [`visualization`]: `nav_msgs/Path`, `visualization_msgs`.
//! - [`schema`]: [`RosMessage`] (each type's package and name, hence its rosbag2 and DDS
//!   names) and the `ros2msg` schema texts of the recorded types.
//! - [`time`]: `builtin_interfaces/Time` and `Duration`, nanoseconds, seconds, log times.
//! - [`topics`]: the node's name and topic names (docs/topics.md).
//! - [`cdr`]: the CDR wire format, with its encapsulation header.
//!
//! Nothing here knows about the planner or DDS: the same structs are read from YAML
//! scenarios, written as JSON trajectories, serialized to CDR for DDS and MCAP.
//! Validation into the planner's model is `centroidal_session::convert`.

pub mod cdr;
pub mod messages;
pub mod schema;
pub mod time;
pub mod topics;
pub mod visualization;

pub use messages::*;
pub use schema::RosMessage;
