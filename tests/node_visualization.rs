//! The node's visualization topics (src/ros/visualization.rs):
//!
//! - the serde mirrors of nav_msgs/Path and visualization_msgs/MarkerArray against
//!   rosbags' ROS 2 Jazzy typestore (the upstream definitions), byte for byte in both
//!   directions (tests/python/dds_visualization.py `cdr`);
//! - the node publishing them to an independent Cyclone DDS peer, which checks them
//!   against the trajectory, at a `marker_time` set by a parameters file, and as a late
//!   joiner (latched) (tests/python/dds_visualization.py `peer`).

mod node_support;

use centroidal_core::solve::{PlanStatus, Planner};
use centroidal_msgs::cdr::{from_cdr, to_cdr};
use centroidal_msgs::messages as msg;
use centroidal_ros::visualization::{self, *};
use centroidal_session::{convert, Scenario};
use node_support::*;
use serde::{de::DeserializeOwned, Serialize};
use serde_json::json;
use std::path::{Path as FsPath, PathBuf};
use std::process::Command;
use std::time::Duration;

fn solved_markers(scenario: &str, marker_time: f64) -> (visualization::Path, MarkerArray) {
    let s = Scenario::load(&repo().join("scenarios").join(scenario)).unwrap();
    let plan = convert::contact_plan(&s.plan).unwrap();
    let state = convert::centroidal_state(&s.state).unwrap();
    let planner = Planner::new(
        plan.clone(),
        state,
        centroidal_session::settings::planner_settings(&s).unwrap(),
    )
    .unwrap();
    let result = planner.solve(|_| std::ops::ControlFlow::Continue(()));
    let best = result.best().unwrap();
    let trajectory = convert::trajectory_message(
        &best.trajectory,
        msg::Header {
            stamp: msg::Time {
                sec: 1_700_000_000,
                nanosec: 987_654_321,
            },
            frame_id: "world".into(),
        },
        &plan.plan_id,
        best.iteration,
        PlanStatus::Converged,
        "",
        0.0,
    );
    (
        visualization::com_path(&trajectory),
        visualization::markers(&trajectory, Some(&plan), marker_time),
    )
}

/// A marker with every field set, the Jazzy texture and mesh fields included.
fn full_marker() -> Marker {
    Marker {
        header: msg::Header {
            stamp: msg::Time {
                sec: -5,
                nanosec: 7,
            },
            frame_id: "base_link".into(),
        },
        ns: "every_field".into(),
        id: -123_456,
        marker_type: Marker::TRIANGLE_LIST,
        action: Marker::DELETE,
        pose: msg::Pose {
            position: msg::Point {
                x: 1.0,
                y: -2.5,
                z: 1e-300,
            },
            orientation: msg::Quaternion {
                x: 0.5,
                y: -0.5,
                z: 0.5,
                w: 0.5,
            },
        },
        scale: msg::Vector3 {
            x: 0.1,
            y: 0.2,
            z: 0.3,
        },
        color: ColorRGBA {
            r: 0.1,
            g: 1.0 / 3.0,
            b: f32::MIN_POSITIVE,
            a: 1.0,
        },
        lifetime: msg::Duration {
            sec: 3,
            nanosec: 999_999_999,
        },
        frame_locked: true,
        points: vec![
            msg::Point {
                x: 1.0,
                y: 2.0,
                z: 3.0
            };
            3
        ],
        colors: vec![
            ColorRGBA {
                r: 0.0,
                g: -0.0,
                b: 1e-40,
                a: 65504.0,
            };
            2
        ],
        texture_resource: "embedded://texture.png".into(),
        texture: CompressedImage {
            header: msg::Header {
                stamp: msg::Time { sec: 1, nanosec: 2 },
                frame_id: "cam".into(),
            },
            format: "png".into(),
            data: vec![0x89, b'P', b'N', b'G', 0, 255, 7],
        },
        uv_coordinates: vec![
            UVCoordinate { u: 0.25, v: 0.75 },
            UVCoordinate { u: 1.0, v: 0.0 },
            UVCoordinate { u: 0.5, v: 0.125 },
        ],
        text: "Öl 🦿".into(),
        mesh_resource: "package://robot/mesh.dae".into(),
        mesh_file: MeshFile {
            filename: "mesh.stl".into(),
            data: (0..=40).collect(),
        },
        mesh_use_embedded_materials: true,
    }
}

struct Cases {
    dir: PathBuf,
    manifest: Vec<serde_json::Value>,
}

impl Cases {
    fn write<T: Serialize>(&mut self, name: &str, ty: &str, bytes_of: &T, value: &T, expect: &str) {
        std::fs::write(self.dir.join(format!("{name}.cdr")), to_cdr(bytes_of)).unwrap();
        std::fs::write(
            self.dir.join(format!("{name}.yaml")),
            serde_norway::to_string(value).unwrap(),
        )
        .unwrap();
        self.manifest.push(
            json!({"name": name, "type": ty, "cdr": format!("{name}.cdr"),
            "yaml": format!("{name}.yaml"), "expect": expect}),
        );
    }
}

/// A rosbags-written case decodes here (both byte orders) to the YAML's value (compared
/// through Debug: -0.0 differs from 0.0, NaN equals NaN) and re-serializes to the same
/// little-endian bytes.
fn check_python_case<T: Serialize + DeserializeOwned + std::fmt::Debug>(
    dir: &FsPath,
    case: &serde_json::Value,
) -> Vec<String> {
    let file = |key: &str| dir.join(case[key].as_str().unwrap());
    let name = case["name"].as_str().unwrap();
    let expected: T = match serde_norway::from_str(&std::fs::read_to_string(file("yaml")).unwrap())
    {
        Ok(v) => v,
        Err(e) => return vec![format!("{name}: YAML does not fit the Rust type: {e}")],
    };
    let want = format!("{expected:?}");
    let mut problems = vec![];
    for order in ["le", "be"] {
        match from_cdr::<T>(&std::fs::read(file(order)).unwrap()) {
            Ok(got) if format!("{got:?}") == want => {}
            Ok(got) => problems.push(format!("{name} ({order}): {got:.300?} != {want:.300}")),
            Err(e) => problems.push(format!("{name} ({order}): decode failed: {e}")),
        }
    }
    if to_cdr(&expected) != std::fs::read(file("le")).unwrap() {
        problems.push(format!("{name}: Rust's bytes differ from rosbags'"));
    }
    problems
}

#[test]
fn path_and_marker_array_match_rosbags_jazzy_byte_for_byte() {
    let work = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("node_visualization_cdr");
    let _ = std::fs::remove_dir_all(&work);
    let rust_dir = work.join("rust");
    std::fs::create_dir_all(&rust_dir).unwrap();
    let mut cases = Cases {
        dir: rust_dir.clone(),
        manifest: vec![],
    };
    const PATH: &str = "nav_msgs/msg/Path";
    const MARKERS: &str = "visualization_msgs/msg/MarkerArray";
    for (scenario, t) in [("capture_double_support.yaml", 0.0), ("wall_run.yaml", 0.4)] {
        let (path, markers) = solved_markers(scenario, t);
        let stem = scenario.trim_end_matches(".yaml");
        assert!(path.poses.len() > 10 && markers.markers.len() > 5);
        cases.write(&format!("path_{stem}"), PATH, &path, &path, "match");
        cases.write(
            &format!("markers_{stem}"),
            MARKERS,
            &markers,
            &markers,
            "match",
        );
    }
    let full = MarkerArray {
        markers: vec![full_marker(), Marker::default(), full_marker()],
    };
    cases.write("markers_every_field", MARKERS, &full, &full, "match");
    cases.write(
        "path_empty",
        PATH,
        &visualization::Path::default(),
        &visualization::Path::default(),
        "match",
    );
    // Controls: the checker must see a one-field difference, here in the last field.
    let mut flipped = full.clone();
    flipped.markers[2].mesh_use_embedded_materials = false;
    cases.write("control_last_field", MARKERS, &flipped, &full, "mismatch");
    let mut texture = full.clone();
    texture.markers[0].texture.data.push(1);
    cases.write("control_texture", MARKERS, &texture, &full, "mismatch");
    let constants: Vec<_> = [
        ("ARROW", Marker::ARROW),
        ("CUBE", Marker::CUBE),
        ("SPHERE", Marker::SPHERE),
        ("CYLINDER", Marker::CYLINDER),
        ("LINE_STRIP", Marker::LINE_STRIP),
        ("LINE_LIST", Marker::LINE_LIST),
        ("CUBE_LIST", Marker::CUBE_LIST),
        ("SPHERE_LIST", Marker::SPHERE_LIST),
        ("POINTS", Marker::POINTS),
        ("TEXT_VIEW_FACING", Marker::TEXT_VIEW_FACING),
        ("MESH_RESOURCE", Marker::MESH_RESOURCE),
        ("TRIANGLE_LIST", Marker::TRIANGLE_LIST),
        ("ARROW_STRIP", Marker::ARROW_STRIP),
        ("ADD", Marker::ADD),
        ("MODIFY", Marker::MODIFY),
        ("DELETE", Marker::DELETE),
        ("DELETEALL", Marker::DELETEALL),
    ]
    .iter()
    .map(|(n, v)| json!({"name": n, "value": v}))
    .collect();
    std::fs::write(
        rust_dir.join("manifest.json"),
        serde_json::to_vec(&json!({"cases": cases.manifest, "marker_constants": constants}))
            .unwrap(),
    )
    .unwrap();

    let output = Command::new(python())
        .arg(repo().join("tests/python/dds_visualization.py"))
        .arg("cdr")
        .arg("--rust-dir")
        .arg(&rust_dir)
        .arg("--python-dir")
        .arg(work.join("python"))
        .output()
        .expect("python runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stdout}\n{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(stdout.lines().last().unwrap_or("")).unwrap();
    assert_eq!(summary["rust_cases_checked"], 6, "{summary}");
    assert_eq!(summary["mismatches_detected"], 2, "{summary}");
    eprintln!("rosbags: {summary}");

    let python_dir = work.join("python");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(python_dir.join("manifest.json")).unwrap()).unwrap();
    let mut problems = vec![];
    let mut decoded = 0;
    for case in manifest["cases"].as_array().unwrap() {
        problems.extend(match case["type"].as_str().unwrap() {
            PATH => check_python_case::<visualization::Path>(&python_dir, case),
            MARKERS => check_python_case::<MarkerArray>(&python_dir, case),
            other => vec![format!("unexpected type {other}")],
        });
        decoded += 1;
    }
    assert_eq!(decoded, 20);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn node_publishes_path_and_markers_to_a_cyclone_peer() {
    let domain = random_domain(0);
    let params = std::env::temp_dir().join(format!(
        "centroidal-visualization-{}.yaml",
        std::process::id()
    ));
    // Markers at 0.5 s into each trajectory instead of the default 0.
    std::fs::write(
        &params,
        "centroidal_planner:\n  ros__parameters:\n    marker_time: 0.5\n",
    )
    .unwrap();
    let node = NodeProcess::start(
        domain,
        "visualization",
        &["--params-file", params.to_str().unwrap()],
    );
    let scenario = repo().join("scenarios/capture_double_support.yaml");
    let (ok, out, err) = run_python(
        "dds_visualization.py",
        &["peer", scenario.to_str().unwrap(), "0.5"],
        domain,
        Duration::from_secs(120),
    );
    assert!(
        ok && out.contains("PASS"),
        "the peer failed:\n{out}\n{err}\nnode log:\n{}",
        node.log()
    );
    eprintln!("{out}");
    node.terminate(Duration::from_secs(15));
    let _ = std::fs::remove_file(params);
}
