//! Mirrors of the ROS 2 messages of `msg/` and their standard dependencies, and of the
//! standard messages the node publishes or reads besides them (capture regions, `/clock`;
//! the visualization messages are in [`crate::visualization`]).
//!
//! Every struct lists its fields in `.msg` order; constants are associated consts
//! (constants are not serialized). `#[serde(default)]` everywhere because a
//! `ros2 topic pub` style YAML may omit any field, which then takes the ROS default.

use serde::{Deserialize, Serialize};

pub use crate::time::{Duration, Time};

/// std_msgs/Header
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// geometry_msgs/Point
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// geometry_msgs/Vector3
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// geometry_msgs/Quaternion (ROS default is the identity, w = 1)
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// geometry_msgs/Pose
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// geometry_msgs/Wrench
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Wrench {
    pub force: Vector3,
    pub torque: Vector3,
}

/// geometry_msgs/Point32
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Point32 {
    pub x: f32,
    pub y: f32,
    pub z: f32,
}

/// geometry_msgs/Polygon
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Polygon {
    pub points: Vec<Point32>,
}

/// geometry_msgs/PolygonStamped (the capture regions)
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolygonStamped {
    pub header: Header,
    pub polygon: Polygon,
}

/// rosgraph_msgs/Clock (`/clock`, the node's time under `use_sim_time`)
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}

/// centroidal_msgs/Contact
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Contact {
    pub name: String,
    #[serde(rename = "type")]
    pub contact_type: u8,
    pub pose: Pose,
    pub half_length_x: f64,
    pub half_length_y: f64,
    pub friction_coefficient: f64,
    pub max_normal_force: f64,
}

impl Contact {
    pub const POINT: u8 = 0;
    pub const SURFACE: u8 = 1;
}

/// centroidal_msgs/ContactPhase
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactPhase {
    pub duration: f64,
    pub active_contacts: Vec<String>,
}

/// centroidal_msgs/ContactPlan
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactPlan {
    pub header: Header,
    pub plan_id: String,
    pub mass: f64,
    pub contacts: Vec<Contact>,
    pub phases: Vec<ContactPhase>,
    pub final_condition: u8,
    pub final_com: Point,
    pub com_lower_bound: Point,
    pub com_upper_bound: Point,
}

impl ContactPlan {
    pub const FINAL_AT_REST: u8 = 0;
    pub const FINAL_FIXED: u8 = 1;
}

/// centroidal_msgs/CentroidalState
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CentroidalState {
    pub header: Header,
    pub com: Point,
    pub com_velocity: Vector3,
    pub angular_momentum: Vector3,
}

/// centroidal_msgs/CentroidalKnot
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CentroidalKnot {
    pub time_from_start: Duration,
    pub com: Point,
    pub com_velocity: Vector3,
    pub angular_momentum: Vector3,
    pub wrenches: Vec<Wrench>,
}

/// centroidal_msgs/CentroidalTrajectory
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CentroidalTrajectory {
    pub header: Header,
    pub plan_id: String,
    pub iteration: u32,
    pub status: u8,
    pub message: String,
    pub angular_momentum_cost: f64,
    pub solve_time: f64,
    pub contact_names: Vec<String>,
    pub knots: Vec<CentroidalKnot>,
}

impl CentroidalTrajectory {
    pub const CONVERGED: u8 = 0;
    pub const ITERATION_LIMIT: u8 = 1;
    pub const INFEASIBLE: u8 = 2;
    pub const INVALID_PLAN: u8 = 3;
    pub const SOLVER_ERROR: u8 = 4;
}
