//! Mirrors of the ROS 2 messages of `msg/` and their standard dependencies.
//!
//! Every struct lists its fields in `.msg` order; constants are associated consts
//! (constants are not serialized). `#[serde(default)]` everywhere because a
//! `ros2 topic pub` style YAML may omit any field, which then takes the ROS default.

use serde::{Deserialize, Serialize};

/// builtin_interfaces/Time
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

/// builtin_interfaces/Duration
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    pub fn from_seconds(t: f64) -> Self {
        let (sec, nanosec) = split_seconds(t);
        Time { sec, nanosec }
    }
    pub fn seconds(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
    pub fn is_zero(&self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }
}

impl Duration {
    pub fn from_seconds(t: f64) -> Self {
        let (sec, nanosec) = split_seconds(t);
        Duration { sec, nanosec }
    }
    pub fn seconds(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

/// Splits seconds into (sec, nanosec) with 0 <= nanosec < 1e9, as rclpy's Duration does
/// (negative values carry a negative `sec` and a positive `nanosec`).
fn split_seconds(t: f64) -> (i32, u32) {
    if !t.is_finite() {
        return (0, 0);
    }
    let total_ns = (t * 1e9).round();
    let total_ns = total_ns.clamp(i32::MIN as f64 * 1e9, i32::MAX as f64 * 1e9) as i64;
    let sec = total_ns.div_euclid(1_000_000_000);
    let ns = total_ns.rem_euclid(1_000_000_000);
    (sec as i32, ns as u32)
}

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

impl From<nalgebra::Vector3<f64>> for Vector3 {
    fn from(v: nalgebra::Vector3<f64>) -> Self {
        Vector3 {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}
impl From<nalgebra::Vector3<f64>> for Point {
    fn from(v: nalgebra::Vector3<f64>) -> Self {
        Point {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}
impl From<Vector3> for nalgebra::Vector3<f64> {
    fn from(v: Vector3) -> Self {
        nalgebra::Vector3::new(v.x, v.y, v.z)
    }
}
impl From<Point> for nalgebra::Vector3<f64> {
    fn from(v: Point) -> Self {
        nalgebra::Vector3::new(v.x, v.y, v.z)
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_split_like_rclpy() {
        assert_eq!(
            Duration::from_seconds(1.25),
            Duration {
                sec: 1,
                nanosec: 250_000_000
            }
        );
        assert_eq!(
            Duration::from_seconds(-0.5),
            Duration {
                sec: -1,
                nanosec: 500_000_000
            }
        );
        assert_eq!(Duration::from_seconds(0.02 * 3.0).nanosec, 60_000_000);
        assert_eq!(Time::from_seconds(f64::NAN), Time::default());
    }
}
