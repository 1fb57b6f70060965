//! The node's `/centroidal/capture_region` (geometry_msgs/PolygonStamped) over DDS on
//! loopback: with `capture_region_rate` > 0 a ros2-client peer that sends a plan and a
//! state receives the capture region of that plan and state, the same polygon the
//! library computes; it is recorded, and the recording decodes with the Python
//! `mcap` + `mcap-ros2-support` reader from the schema stored in the file.

mod node_support;
use node_support::*;

use centroidal_core::solve::capture_region::CaptureRegionOptions;
use centroidal_core::solve::{capture_region_with, Slice};
use centroidal_msgs::{cdr, messages as msg};
use centroidal_record::scan::{self, Event};
use centroidal_ros::capture_region::{PolygonStamped, MAX_LPS, TOLERANCE};
use centroidal_ros::qos;
use centroidal_session::Scenario;
use ros2_client::{Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions};
use std::process::Command;
use std::time::{Duration, Instant};

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!(
        "centroidal-capture-node-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

struct Session {
    received: Vec<PolygonStamped>,
    state: msg::CentroidalState,
    node_log: String,
}

/// Starts a node with `params`, sends the scenario's plan and a state stamped now, and
/// collects capture regions until `until` says enough or `limit` passes.
fn session(
    domain: u16,
    name: &str,
    params: &str,
    record: Option<&std::path::Path>,
    limit: Duration,
    until: impl Fn(&[PolygonStamped]) -> bool,
) -> Session {
    // Test-local: one peer per session.
    let dir = tmp(name);
    let params_path = dir.join("params.yaml");
    std::fs::write(
        &params_path,
        format!("centroidal_planner:\n  ros__parameters:\n{params}"),
    )
    .unwrap();
    let mut args = vec![
        "--params-file".to_string(),
        params_path.to_string_lossy().into_owned(),
    ];
    if let Some(file) = record {
        args.push("--record".into());
        args.push(file.to_string_lossy().into_owned());
    }
    let args: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    let node = NodeProcess::start(domain, name, &args);

    let peer = planner_client(domain, &format!("{name}_peer"), None);
    // A second participant for the polygon, as rviz2 would subscribe.
    let context = Context::with_options(ContextOptions::new().domain_id(domain)).unwrap();
    let mut viewer = context
        .new_node(
            NodeName::new("/", &format!("{name}_viewer")).unwrap(),
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .unwrap();
    let topic = viewer
        .create_topic(
            &Name::new("/centroidal", "capture_region").unwrap(),
            MessageTypeName::new("geometry_msgs", "PolygonStamped"),
            &qos::latched(),
        )
        .unwrap();
    let polygons = viewer
        .create_subscription::<PolygonStamped>(&topic, None)
        .unwrap();

    wait_for_planner(&peer, &node, Duration::from_secs(30));
    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let mut state = scenario.state.clone();
    state.header.stamp = msg::Time::from_seconds(wall_time());
    state.header.frame_id = "world".into();
    peer.state_writer.publish(state.clone()).unwrap();
    peer.plan_writer.publish(scenario.plan.clone()).unwrap();

    // The trajectory answers the plan: after it, the region (started with the same
    // solve) is on its way or here.
    let mut received = Vec::new();
    let mut answered = false;
    let start = Instant::now();
    let mut sent = Instant::now();
    while start.elapsed() < limit && !until(&received) {
        if let Ok(Some((_, _))) = peer.trajectory_reader.take() {
            answered = true;
        }
        // States are volatile: one written while the node's reader is still matching
        // our writer can be lost, so the same state (a repeat, ignored once one has
        // arrived) goes again until the plan is answered.
        if !answered && sent.elapsed() > Duration::from_millis(300) {
            peer.state_writer.publish(state.clone()).unwrap();
            sent = Instant::now();
        }
        while let Ok(Some((p, _))) = polygons.take() {
            received.push(p);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        answered || !received.is_empty(),
        "no answer at all:\n{}",
        node.log()
    );
    let node_log = node.terminate(Duration::from_secs(20));
    Session {
        received,
        state,
        node_log,
    }
}

#[test]
fn the_node_publishes_and_records_the_capture_region_of_its_plan() {
    let domain = random_domain(0);
    let dir = tmp("record");
    let file = dir.join("session.mcap");
    let s = session(
        domain,
        "capture_region",
        "    capture_region_rate: 2.0\n    time_step: 0.05\n    replan_rate: 0.0\n",
        Some(&file),
        Duration::from_secs(60),
        |r| !r.is_empty(),
    );
    let polygon = s
        .received
        .first()
        .unwrap_or_else(|| panic!("no capture region received:\n{}", s.node_log));

    // The library's region for the same plan and state (the plan starts at the state).
    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let (plan, state) = scenario.validate().unwrap();
    let mut settings = centroidal_session::settings::planner_settings(&scenario).unwrap();
    settings.time_step = 0.05;
    let expected = capture_region_with(
        &plan,
        &state,
        &settings,
        Slice::COM_XY,
        &CaptureRegionOptions {
            tolerance: TOLERANCE,
            max_lps: MAX_LPS,
            ..CaptureRegionOptions::default()
        },
    )
    .unwrap();
    assert!(
        expected.converged && !expected.empty,
        "{}",
        expected.message
    );
    assert_eq!(polygon.polygon.points.len(), expected.inner.len());
    for (p, q) in polygon.polygon.points.iter().zip(&expected.inner) {
        assert!(
            (p.x as f64 - q[0]).abs() < 1e-5 && (p.y as f64 - q[1]).abs() < 1e-5,
            "{p:?} vs {q:?}"
        );
        assert_eq!(p.z, state.com.z as f32, "at the CoM height");
    }
    assert_eq!(
        polygon.header.stamp, s.state.header.stamp,
        "stamped with the state"
    );
    assert_eq!(polygon.header.frame_id, "world");

    // Recorded, with the schema, as published.
    let mut recorded = Vec::new();
    let mut schema_name = String::new();
    scan::scan(&file, |e| {
        if let Event::Message(m) = e {
            if m.channel.topic == "/centroidal/capture_region" {
                schema_name = m
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default();
                recorded.push(cdr::from_cdr::<PolygonStamped>(&m.data).unwrap());
            }
        }
        Ok(())
    })
    .unwrap();
    assert_eq!(schema_name, "geometry_msgs/msg/PolygonStamped");
    assert_eq!(recorded.first(), Some(polygon), "recorded = published");

    // An independent reader decodes it from the schema in the file.
    let script = r#"
import sys
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
with open(sys.argv[1], "rb") as f:
    for schema, channel, message, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/centroidal/capture_region"]):
        print(schema.name, len(decoded.polygon.points), decoded.polygon.points[0].x, decoded.polygon.points[0].y, decoded.header.frame_id)
        break
"#;
    let out = Command::new(python())
        .args(["-c", script, file.to_str().unwrap()])
        .output()
        .expect("python runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fields: Vec<&str> = text.split_whitespace().collect();
    assert_eq!(fields[0], "geometry_msgs/msg/PolygonStamped", "{text}");
    assert_eq!(fields[1].parse::<usize>().unwrap(), expected.inner.len());
    let x: f64 = fields[2].parse().unwrap();
    assert!(
        (x - polygon.polygon.points[0].x as f64).abs() < 1e-6,
        "{text}"
    );
    assert_eq!(fields[4], "world");
}
