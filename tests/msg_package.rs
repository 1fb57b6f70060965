//! The ROS 2 interface package in msg/ checked with ROS 2's own tools, as packaged by
//! Debian (installed by scripts/system-deps.sh): `rosidl translate --to idl` must accept
//! every .msg file (it is the step `rosidl_generate_interfaces` runs first), rosidl's
//! IDL parser must read the result, and the fields, types and constants must be those
//! of docs/messages.md and of the Rust mirrors in crates/msgs/src/messages.rs. package.xml is
//! parsed and validated by catkin_pkg, the parser colcon uses.
//!
//! A missing tool is a failure, not a skip: CI installs it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use centroidal_msgs::*;
use serde::Serialize;

const PACKAGE: &str = "centroidal_msgs";
/// Debian's rosidl Python modules live in the system interpreter's dist-packages.
const SYSTEM_PYTHON: &str = "/usr/bin/python3";
const INSTALL_HINT: &str = "install the ROS 2 IDL tools with scripts/system-deps.sh";

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run(command: &mut Command) -> Output {
    let program = command.get_program().to_string_lossy().into_owned();
    command
        .output()
        .unwrap_or_else(|e| panic!("cannot run {program} ({e}): {INSTALL_HINT}"))
}

fn system_python(script: &str, args: &[&Path]) -> String {
    let output = run(Command::new(SYSTEM_PYTHON).arg("-c").arg(script).args(args));
    assert!(
        output.status.success(),
        "{SYSTEM_PYTHON} failed ({INSTALL_HINT}):\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout).unwrap()
}

/// The messages of docs/messages.md: fields in order, with their .msg types.
fn contract() -> BTreeMap<&'static str, Vec<(&'static str, &'static str)>> {
    BTreeMap::from([
        (
            "Contact",
            vec![
                ("name", "string"),
                ("type", "uint8"),
                ("pose", "geometry_msgs/Pose"),
                ("half_length_x", "float64"),
                ("half_length_y", "float64"),
                ("friction_coefficient", "float64"),
                ("max_normal_force", "float64"),
            ],
        ),
        (
            "ContactPhase",
            vec![("duration", "float64"), ("active_contacts", "string[]")],
        ),
        (
            "ContactPlan",
            vec![
                ("header", "std_msgs/Header"),
                ("plan_id", "string"),
                ("mass", "float64"),
                ("contacts", "centroidal_msgs/Contact[]"),
                ("phases", "centroidal_msgs/ContactPhase[]"),
                ("final_condition", "uint8"),
                ("final_com", "geometry_msgs/Point"),
                ("com_lower_bound", "geometry_msgs/Point"),
                ("com_upper_bound", "geometry_msgs/Point"),
            ],
        ),
        (
            "CentroidalState",
            vec![
                ("header", "std_msgs/Header"),
                ("com", "geometry_msgs/Point"),
                ("com_velocity", "geometry_msgs/Vector3"),
                ("angular_momentum", "geometry_msgs/Vector3"),
            ],
        ),
        (
            "CentroidalKnot",
            vec![
                ("time_from_start", "builtin_interfaces/Duration"),
                ("com", "geometry_msgs/Point"),
                ("com_velocity", "geometry_msgs/Vector3"),
                ("angular_momentum", "geometry_msgs/Vector3"),
                ("wrenches", "geometry_msgs/Wrench[]"),
            ],
        ),
        (
            "CentroidalTrajectory",
            vec![
                ("header", "std_msgs/Header"),
                ("plan_id", "string"),
                ("iteration", "uint32"),
                ("status", "uint8"),
                ("message", "string"),
                ("angular_momentum_cost", "float64"),
                ("solve_time", "float64"),
                ("contact_names", "string[]"),
                ("knots", "centroidal_msgs/CentroidalKnot[]"),
            ],
        ),
    ])
}

/// The constants, as the Rust mirrors define them (uint8 each).
fn rust_constants() -> BTreeMap<&'static str, Vec<(&'static str, u8)>> {
    BTreeMap::from([
        (
            "Contact",
            vec![("POINT", Contact::POINT), ("SURFACE", Contact::SURFACE)],
        ),
        ("ContactPhase", vec![]),
        (
            "ContactPlan",
            vec![
                ("FINAL_AT_REST", ContactPlan::FINAL_AT_REST),
                ("FINAL_FIXED", ContactPlan::FINAL_FIXED),
            ],
        ),
        ("CentroidalState", vec![]),
        ("CentroidalKnot", vec![]),
        (
            "CentroidalTrajectory",
            vec![
                ("CONVERGED", CentroidalTrajectory::CONVERGED),
                ("ITERATION_LIMIT", CentroidalTrajectory::ITERATION_LIMIT),
                ("INFEASIBLE", CentroidalTrajectory::INFEASIBLE),
                ("INVALID_PLAN", CentroidalTrajectory::INVALID_PLAN),
                ("SOLVER_ERROR", CentroidalTrajectory::SOLVER_ERROR),
            ],
        ),
    ])
}

/// Field names of a Rust mirror in declaration order (serde's order, which is the CDR
/// order), read from its YAML form, whose mapping keeps the order.
fn rust_fields<T: Serialize + Default>() -> Vec<String> {
    match serde_norway::to_value(T::default()).unwrap() {
        serde_norway::Value::Mapping(mapping) => mapping
            .keys()
            .map(|k| k.as_str().unwrap().to_string())
            .collect(),
        other => panic!("not a struct: {other:?}"),
    }
}

fn rust_field_order() -> BTreeMap<&'static str, Vec<String>> {
    BTreeMap::from([
        ("Contact", rust_fields::<Contact>()),
        ("ContactPhase", rust_fields::<ContactPhase>()),
        ("ContactPlan", rust_fields::<ContactPlan>()),
        ("CentroidalState", rust_fields::<CentroidalState>()),
        ("CentroidalKnot", rust_fields::<CentroidalKnot>()),
        (
            "CentroidalTrajectory",
            rust_fields::<CentroidalTrajectory>(),
        ),
    ])
}

fn msg_files() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(repo().join("msg"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".msg"))
        .collect();
    names.sort();
    names
}

/// `rosidl translate --to idl` of one interface file, relative to `base`.
fn translate(base: &Path, relative: &str, out: &Path) -> Output {
    run(Command::new("rosidl")
        .args(["translate", "--to", "idl", "-o"])
        .arg(out)
        .arg(PACKAGE)
        .arg(relative)
        .current_dir(base))
}

/// Reads generated .idl files with rosidl_parser and prints, per message, its fields as
/// .msg types and its constants, as JSON.
const DESCRIBE_IDL: &str = r#"
import json, sys
from pathlib import Path
from rosidl_parser.parser import parse_idl_file
from rosidl_parser import definition as d

MSG_NAMES = {"double": "float64", "float": "float32", "octet": "byte", "boolean": "bool"}

def msg_type(t):
    if isinstance(t, d.BasicType):
        return MSG_NAMES.get(t.typename, t.typename)
    if isinstance(t, d.UnboundedString):
        return "string"
    if isinstance(t, d.NamespacedType):
        return f"{t.namespaces[0]}/{t.name}"
    if isinstance(t, d.UnboundedSequence):
        return msg_type(t.value_type) + "[]"
    return f"unsupported {type(t).__name__}"

base = Path(sys.argv[1])
out = {}
for path in sorted((base / "msg").glob("*.idl")):
    idl = parse_idl_file(d.IdlLocator(base, path.relative_to(base)))
    for message in idl.content.get_elements_of_type(d.Message):
        namespaced = message.structure.namespaced_type.namespaced_name()
        out[namespaced[-1]] = {
            "module": "::".join(namespaced),
            "fields": [[m.name, msg_type(m.type)] for m in message.structure.members],
            "constants": [[c.name, msg_type(c.type), c.value] for c in message.constants],
        }
print(json.dumps(out))
"#;

#[test]
fn every_msg_file_passes_rosidl_and_matches_the_contract() {
    let files = msg_files();
    let expected: Vec<String> = contract().keys().map(|t| format!("{t}.msg")).collect();
    let mut sorted_expected = expected.clone();
    sorted_expected.sort();
    assert_eq!(
        files, sorted_expected,
        "msg/ must hold exactly the contract's messages"
    );

    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("msg_package_idl");
    let _ = std::fs::remove_dir_all(&out);
    for file in &files {
        let output = translate(&repo(), &format!("msg/{file}"), &out);
        assert!(
            output.status.success(),
            "rosidl translate rejects msg/{file}:\n{}{}",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        );
        let idl = out.join("msg").join(file.replace(".msg", ".idl"));
        assert!(idl.is_file(), "rosidl wrote no {}", idl.display());
    }

    let described: serde_json::Value =
        serde_json::from_str(&system_python(DESCRIBE_IDL, &[&out])).unwrap();
    let rust_order = rust_field_order();
    let constants = rust_constants();
    for (message, fields) in contract() {
        let idl = &described[message];
        assert_eq!(idl["module"], format!("{PACKAGE}::msg::{message}"));
        let idl_fields: Vec<(String, String)> = idl["fields"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| (f[0].as_str().unwrap().into(), f[1].as_str().unwrap().into()))
            .collect();
        let contract_fields: Vec<(String, String)> = fields
            .iter()
            .map(|(n, t)| (n.to_string(), t.to_string()))
            .collect();
        assert_eq!(
            idl_fields, contract_fields,
            "{message}.msg vs docs/messages.md"
        );
        let names: Vec<String> = idl_fields.iter().map(|(n, _)| n.clone()).collect();
        assert_eq!(names, rust_order[message], "{message}.msg vs messages.rs");

        let idl_constants: Vec<(String, String, u64)> = idl["constants"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                (
                    c[0].as_str().unwrap().into(),
                    c[1].as_str().unwrap().into(),
                    c[2].as_u64().unwrap(),
                )
            })
            .collect();
        let rust: Vec<(String, String, u64)> = constants[message]
            .iter()
            .map(|(n, v)| (n.to_string(), "uint8".to_string(), u64::from(*v)))
            .collect();
        assert_eq!(
            idl_constants, rust,
            "{message}.msg constants vs messages.rs"
        );

        // docs/messages.md: depending only on std_msgs, geometry_msgs, builtin_interfaces.
        for (_, field_type) in fields {
            if let Some((package, _)) = field_type.split_once('/') {
                assert!(
                    [PACKAGE, "std_msgs", "geometry_msgs", "builtin_interfaces"].contains(&package),
                    "{message}: dependency on {package}"
                );
            }
        }
    }
}

/// The tool check itself can fail: rosidl rejects a malformed .msg file.
#[test]
fn rosidl_rejects_a_malformed_msg_file() {
    let base = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("msg_package_malformed");
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(base.join("msg")).unwrap();
    let out = base.join("out");
    // Accepted as a baseline, so the rejections below are about the content.
    std::fs::write(base.join("msg/Good.msg"), "float64 mass\nstring[] names\n").unwrap();
    assert!(translate(&base, "msg/Good.msg", &out).status.success());
    for (name, text) in [
        ("UpperCaseField", "float64 Mass\n"),
        ("BadType", "float65 mass\n"),
        ("BadConstant", "uint8 POINT=zero\nuint8 type\n"),
        ("MissingName", "float64\n"),
    ] {
        let file = format!("msg/{name}.msg");
        std::fs::write(base.join(&file), text).unwrap();
        let output = translate(&base, &file, &out);
        assert!(!output.status.success(), "rosidl accepted {text:?}");
    }
}

/// Package metadata read by catkin_pkg (the parser colcon and rosdep use).
const DESCRIBE_PACKAGE: &str = r#"
import json, sys
from catkin_pkg.package import parse_package
package = parse_package(sys.argv[1])
package.validate()
names = lambda deps: sorted(d.name for d in deps)
print(json.dumps({
    "name": package.name,
    "format": package.package_format,
    "build_type": package.get_build_type(),
    "buildtool_depends": names(package.buildtool_depends),
    "build_depends": names(package.build_depends),
    "build_export_depends": names(package.build_export_depends),
    "exec_depends": names(package.exec_depends),
    "groups": sorted(g.name for g in package.member_of_groups),
}))
"#;

#[test]
fn package_xml_and_cmakelists_declare_an_interface_package() {
    let msg_dir = repo().join("msg");
    let package: serde_json::Value = serde_json::from_str(&system_python(
        DESCRIBE_PACKAGE,
        &[&msg_dir.join("package.xml")],
    ))
    .unwrap();
    let deps = ["builtin_interfaces", "geometry_msgs", "std_msgs"];
    assert_eq!(package["name"], PACKAGE);
    assert_eq!(package["format"], 3);
    assert_eq!(package["build_type"], "ament_cmake");
    assert_eq!(
        package["buildtool_depends"],
        serde_json::json!(["ament_cmake", "rosidl_default_generators"])
    );
    assert_eq!(package["build_depends"], serde_json::json!(deps));
    assert_eq!(package["build_export_depends"], serde_json::json!(deps));
    assert_eq!(
        package["exec_depends"],
        serde_json::json!([
            "builtin_interfaces",
            "geometry_msgs",
            "rosidl_default_runtime",
            "std_msgs"
        ])
    );
    assert_eq!(
        package["groups"],
        serde_json::json!(["rosidl_interface_packages"])
    );

    // CMakeLists.txt: rosidl_generate_interfaces over exactly the .msg files, with the
    // package's dependencies.
    let cmake = std::fs::read_to_string(msg_dir.join("CMakeLists.txt")).unwrap();
    let code: String = cmake
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .collect::<Vec<_>>()
        .join("\n");
    assert!(code.contains(&format!("project({PACKAGE})")));
    assert!(code.contains("rosidl_generate_interfaces(${PROJECT_NAME}"));
    assert!(code.contains(&format!("DEPENDENCIES {}", deps.join(" "))));
    for dep in deps
        .iter()
        .chain(&["ament_cmake", "rosidl_default_generators"])
    {
        assert!(
            code.contains(&format!("find_package({dep} REQUIRED)")),
            "{dep}"
        );
    }
    let listed = code
        .split_once("set(msg_files")
        .and_then(|(_, rest)| rest.split_once(')'))
        .map(|(list, _)| {
            let mut files: Vec<String> = list.split_whitespace().map(String::from).collect();
            files.sort();
            files
        })
        .expect("CMakeLists.txt lists the .msg files in set(msg_files ...)");
    assert_eq!(listed, msg_files(), "CMakeLists.txt vs msg/*.msg");
    assert!(code.contains("ament_package()"));
}
