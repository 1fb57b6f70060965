//! The public contract as plain data: Rust mirrors of the `centroidal_msgs` messages
//! (field order and types exactly as in `msg/*.msg`, so that serde's CDR serializer
//! writes what rclpy writes), the scenario file format that embeds them, and the
//! conversion into the validated planner model.
//!
//! Nothing here knows about DDS: the same structs are read from YAML scenarios,
//! written as JSON trajectories, serialized to CDR for DDS and MCAP.

pub mod cdr;
pub mod convert;
pub mod messages;
pub mod scenario;

pub use messages::*;
pub use scenario::Scenario;
