//! The names of the message types the node sends or receives, and the `ros2msg` schemas
//! stored in the recordings, in one place.
//!
//! [`RosMessage`] gives each message struct its package and name, from which every form
//! of its type name follows: rosbag2's and the schemas' `pkg/msg/Type` ([`CONTACT_PLAN`]
//! and the other constants), DDS's `pkg::msg::dds_::Type_` (what ros2-client's
//! `MessageTypeName` makes of the package and the name).
//!
//! The schemas are as rosbag2 writes them: the top-level `.msg` text, then every
//! dependency (transitively, once each), each after a line of 80 `=` and a line
//! `MSG: pkg/Type` (docs/recordings.md, "File layout"). Readers that decode from the file
//! alone (Foxglove, `mcap-ros2-support`, `rosbags`) need nothing else.
//!
//! The `centroidal_msgs` texts are the package's own files (`msg/*.msg`), so a recording
//! always describes exactly the messages the node was built with. The standard messages
//! are the upstream ROS 2 definitions (ros2/common_interfaces and ros2/rcl_interfaces,
//! Humble and Jazzy; comments stripped, constants kept). `visualization_msgs/Marker` is
//! the Humble-and-later layout with the texture and mesh fields, whose
//! `UVCoordinate` has `float32` fields in Humble and Jazzy.

use crate::messages as msg;
use crate::visualization;
use std::collections::BTreeSet;

/// A message type of the ROS graph: the package and the name it has there.
pub trait RosMessage {
    /// The ROS package, e.g. `centroidal_msgs`.
    const PACKAGE: &'static str;
    /// The type's name in the package, e.g. `ContactPlan`.
    const NAME: &'static str;
    /// rosbag2's (and the schemas') name, `pkg/msg/Type`.
    const TYPE_NAME: &'static str;
    /// The DDS type name, `pkg::msg::dds_::Type_`.
    const DDS_TYPE_NAME: &'static str;
}

macro_rules! ros_message {
    ($($message:ty => $package:literal, $name:literal;)*) => {$(
        impl RosMessage for $message {
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = $name;
            const TYPE_NAME: &'static str = concat!($package, "/msg/", $name);
            const DDS_TYPE_NAME: &'static str = concat!($package, "::msg::dds_::", $name, "_");
        }
    )*};
}

ros_message! {
    msg::ContactPlan => "centroidal_msgs", "ContactPlan";
    msg::CentroidalState => "centroidal_msgs", "CentroidalState";
    msg::CentroidalTrajectory => "centroidal_msgs", "CentroidalTrajectory";
    visualization::Path => "nav_msgs", "Path";
    visualization::MarkerArray => "visualization_msgs", "MarkerArray";
    msg::PolygonStamped => "geometry_msgs", "PolygonStamped";
    msg::Clock => "rosgraph_msgs", "Clock";
}

/// A message type of the recordings, by its rosbag2 name (`pkg/msg/Type`).
pub const CONTACT_PLAN: &str = <msg::ContactPlan as RosMessage>::TYPE_NAME;
pub const CENTROIDAL_STATE: &str = <msg::CentroidalState as RosMessage>::TYPE_NAME;
pub const CENTROIDAL_TRAJECTORY: &str = <msg::CentroidalTrajectory as RosMessage>::TYPE_NAME;
pub const PATH: &str = <visualization::Path as RosMessage>::TYPE_NAME;
pub const MARKER_ARRAY: &str = <visualization::MarkerArray as RosMessage>::TYPE_NAME;
pub const POLYGON_STAMPED: &str = <msg::PolygonStamped as RosMessage>::TYPE_NAME;

/// Every top-level type the recorder knows how to describe.
pub const RECORDED_TYPES: [&str; 6] = [
    CONTACT_PLAN,
    CENTROIDAL_STATE,
    CENTROIDAL_TRAJECTORY,
    PATH,
    MARKER_ARRAY,
    POLYGON_STAMPED,
];

/// Schema encoding of the MCAP Schema records (MCAP registry, rosbag2's default).
pub const SCHEMA_ENCODING: &str = "ros2msg";

const SEPARATOR: &str =
    "================================================================================";

/// The `.msg` text of every type a recorded type can reach, keyed `pkg/Type` (the form
/// of the `MSG:` lines).
const DEFINITIONS: &[(&str, &str)] = &[
    (
        "centroidal_msgs/Contact",
        include_str!("../../../msg/Contact.msg"),
    ),
    (
        "centroidal_msgs/ContactPhase",
        include_str!("../../../msg/ContactPhase.msg"),
    ),
    (
        "centroidal_msgs/ContactPlan",
        include_str!("../../../msg/ContactPlan.msg"),
    ),
    (
        "centroidal_msgs/CentroidalState",
        include_str!("../../../msg/CentroidalState.msg"),
    ),
    (
        "centroidal_msgs/CentroidalKnot",
        include_str!("../../../msg/CentroidalKnot.msg"),
    ),
    (
        "centroidal_msgs/CentroidalTrajectory",
        include_str!("../../../msg/CentroidalTrajectory.msg"),
    ),
    ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"),
    ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec\n"),
    (
        "std_msgs/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
    ),
    (
        "std_msgs/ColorRGBA",
        "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    ),
    ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
    ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
    (
        "geometry_msgs/Quaternion",
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    ),
    (
        "geometry_msgs/Pose",
        "Point position\nQuaternion orientation\n",
    ),
    (
        "geometry_msgs/PoseStamped",
        "std_msgs/Header header\nPose pose\n",
    ),
    ("geometry_msgs/Wrench", "Vector3 force\nVector3 torque\n"),
    ("geometry_msgs/Point32", "float32 x\nfloat32 y\nfloat32 z\n"),
    ("geometry_msgs/Polygon", "Point32[] points\n"),
    (
        "geometry_msgs/PolygonStamped",
        "std_msgs/Header header\nPolygon polygon\n",
    ),
    (
        "nav_msgs/Path",
        "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
    ),
    (
        "sensor_msgs/CompressedImage",
        "std_msgs/Header header\nstring format\nuint8[] data\n",
    ),
    ("visualization_msgs/UVCoordinate", "float32 u\nfloat32 v\n"),
    (
        "visualization_msgs/MeshFile",
        "string filename\nuint8[] data\n",
    ),
    ("visualization_msgs/MarkerArray", "Marker[] markers\n"),
    (
        "visualization_msgs/Marker",
        "int32 ARROW=0
int32 CUBE=1
int32 SPHERE=2
int32 CYLINDER=3
int32 LINE_STRIP=4
int32 LINE_LIST=5
int32 CUBE_LIST=6
int32 SPHERE_LIST=7
int32 POINTS=8
int32 TEXT_VIEW_FACING=9
int32 MESH_RESOURCE=10
int32 TRIANGLE_LIST=11
int32 ARROW_STRIP=12

int32 ADD=0
int32 MODIFY=0
int32 DELETE=2
int32 DELETEALL=3

std_msgs/Header header
string ns
int32 id
int32 type
int32 action
geometry_msgs/Pose pose
geometry_msgs/Vector3 scale
std_msgs/ColorRGBA color
builtin_interfaces/Duration lifetime
bool frame_locked

geometry_msgs/Point[] points
std_msgs/ColorRGBA[] colors

string texture_resource
sensor_msgs/CompressedImage texture
UVCoordinate[] uv_coordinates

string text

string mesh_resource
MeshFile mesh_file
bool mesh_use_embedded_materials
",
    ),
];

/// Field types that are not messages (rosidl's primitive types).
const PRIMITIVES: [&str; 17] = [
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring", "time", "duration",
];

fn definition(key: &str) -> Option<&'static str> {
    DEFINITIONS
        .iter()
        .find(|(name, _)| *name == key)
        .map(|(_, text)| *text)
}

/// `pkg/msg/Type` or `pkg/Type` -> `pkg/Type`.
fn short_name(type_name: &str) -> Option<String> {
    let mut parts = type_name.split('/');
    match (parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some(pkg), Some("msg"), Some(name), None) | (Some(pkg), Some(name), None, None) => {
            Some(format!("{pkg}/{name}"))
        }
        _ => None,
    }
}

/// The message types a `.msg` text uses, as `pkg/Type`, in field order. A type without a
/// package is in `package` (the rosidl rule); constants and primitives are skipped.
fn field_message_types(package: &str, text: &str) -> Vec<String> {
    let mut types = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let Some(field_type) = line.split_whitespace().next() else {
            continue;
        };
        // `T[]`, `T[N]`, `T[<=N]`, `string<=N`
        let base = field_type.split(['[', '<']).next().unwrap_or(field_type);
        if PRIMITIVES.contains(&base) {
            continue;
        }
        let full = if base.contains('/') {
            short_name(base).unwrap_or_else(|| base.to_string())
        } else {
            format!("{package}/{base}")
        };
        types.push(full);
    }
    types
}

/// The `ros2msg` schema text of a type (`pkg/msg/Type`), or `None` for a type this
/// module does not know. Dependencies come depth-first in field order.
pub fn ros2msg_schema(type_name: &str) -> Option<String> {
    let top = short_name(type_name)?;
    let mut text = definition(&top)?.to_string();
    let mut seen = BTreeSet::from([top.clone()]);
    let mut pending = dependencies_of(&top);
    pending.reverse();
    while let Some(dep) = pending.pop() {
        if !seen.insert(dep.clone()) {
            continue;
        }
        // Every dependency of a known type is itself in DEFINITIONS (a unit test checks
        // this for all recorded types), so this never drops a type silently.
        let body = definition(&dep)?;
        if !text.ends_with('\n') {
            text.push('\n');
        }
        text.push_str(SEPARATOR);
        text.push('\n');
        text.push_str("MSG: ");
        text.push_str(&dep);
        text.push('\n');
        text.push_str(body);
        let mut next = dependencies_of(&dep);
        next.reverse();
        pending.extend(next);
    }
    Some(text)
}

fn dependencies_of(short: &str) -> Vec<String> {
    let package = short.split('/').next().unwrap_or("");
    definition(short)
        .map(|text| field_message_types(package, text))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_type_names_follow_from_package_and_name() {
        assert_eq!(CONTACT_PLAN, "centroidal_msgs/msg/ContactPlan");
        assert_eq!(
            <msg::CentroidalTrajectory as RosMessage>::DDS_TYPE_NAME,
            "centroidal_msgs::msg::dds_::CentroidalTrajectory_"
        );
        assert_eq!(
            <msg::ContactPlan as RosMessage>::PACKAGE,
            crate::topics::MESSAGE_PACKAGE
        );
        assert_eq!(
            <msg::Clock as RosMessage>::TYPE_NAME,
            "rosgraph_msgs/msg/Clock"
        );
    }

    #[test]
    fn every_recorded_type_has_a_complete_schema() {
        for t in RECORDED_TYPES {
            let text = ros2msg_schema(t).unwrap_or_else(|| panic!("{t} has no schema"));
            let mut declared: BTreeSet<String> = text
                .lines()
                .filter_map(|l| l.strip_prefix("MSG: "))
                .map(str::to_string)
                .collect();
            declared.insert(short_name(t).unwrap());
            // Each MSG block appears once and every field type used is declared.
            assert_eq!(
                text.lines().filter(|l| l.starts_with("MSG: ")).count() + 1,
                declared.len(),
                "{t}: a dependency appears twice"
            );
            for block in text.split(SEPARATOR) {
                let name = block
                    .lines()
                    .find_map(|l| l.strip_prefix("MSG: "))
                    .map(str::to_string)
                    .unwrap_or_else(|| short_name(t).unwrap());
                let package = name.split('/').next().unwrap();
                let fields: String = block
                    .lines()
                    .filter(|l| !l.starts_with("MSG: "))
                    .map(|l| format!("{l}\n"))
                    .collect();
                for used in field_message_types(package, &fields) {
                    assert!(declared.contains(&used), "{t}: {used} not declared");
                }
            }
        }
    }

    #[test]
    fn trajectory_schema_starts_with_its_own_text_and_lists_dependencies() {
        let text = ros2msg_schema(CENTROIDAL_TRAJECTORY).unwrap();
        assert!(text.starts_with(include_str!("../../../msg/CentroidalTrajectory.msg")));
        for dep in [
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "centroidal_msgs/CentroidalKnot",
            "builtin_interfaces/Duration",
            "geometry_msgs/Point",
            "geometry_msgs/Vector3",
            "geometry_msgs/Wrench",
        ] {
            assert!(
                text.contains(&format!("{SEPARATOR}\nMSG: {dep}\n")),
                "{dep} missing"
            );
        }
        assert!(ros2msg_schema("centroidal_msgs/msg/NoSuch").is_none());
        assert!(ros2msg_schema("not a type").is_none());
    }

    #[test]
    fn marker_pulls_in_the_texture_and_mesh_types() {
        let text = ros2msg_schema(MARKER_ARRAY).unwrap();
        for dep in [
            "visualization_msgs/Marker",
            "sensor_msgs/CompressedImage",
            "visualization_msgs/UVCoordinate",
            "visualization_msgs/MeshFile",
            "std_msgs/ColorRGBA",
            "geometry_msgs/Quaternion",
        ] {
            assert!(text.contains(&format!("MSG: {dep}\n")), "{dep} missing");
        }
    }
}
