//! Recording to MCAP, checked by readers that know nothing of this crate: the Python
//! `mcap` + `mcap-ros2-support` and `rosbags` packages decode every message from the
//! schemas stored in the file alone (tests/python/mcap_check.py), and check the decoded
//! trajectory's physics. Also: killed writers and `centroidal recover`, unwritable
//! targets, file splitting, flushing while messages flow, and `centroidal replay`.

mod common;
use common::*;

use centroidal_core::solve::PlanStatus;
use centroidal_msgs::{cdr, messages as msg};
use centroidal_record::scan::{self, Event};
use centroidal_record::writer::MessageTimes;
use centroidal_record::{
    recover, schema, BagOptions, BagWriter, FileNaming, Recorder, RecorderOptions,
};
use centroidal_record::{
    COM_PATH_TOPIC, CONTACT_PLAN_TOPIC, MARKERS_TOPIC, STATE_TOPIC, TRAJECTORY_TOPIC,
};
use centroidal_session::NodeSettings;
use centroidal_session::{convert, replay, Scenario};
use serde::Serialize;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Runs tests/python/mcap_check.py; panics with its output unless it succeeds. Returns
/// the JSON summary it prints last.
fn mcap_check(args: &[&dyn AsRef<std::ffi::OsStr>]) -> serde_json::Value {
    let mut command = Command::new(python());
    command.arg(repo().join("tests/python/mcap_check.py"));
    for a in args {
        command.arg(a);
    }
    let output = command
        .output()
        .expect("cannot start the Python interpreter");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "mcap_check.py failed ({}):\n{stdout}\n{stderr}",
        output.status
    );
    serde_json::from_str(stdout.lines().last().unwrap_or(""))
        .unwrap_or_else(|e| panic!("no summary from mcap_check.py ({e}):\n{stdout}\n{stderr}"))
}

/// The revision a recording must carry (docs/recordings.md "The `centroidal` record"),
/// found independently of the recorder: a CENTROIDAL_GIT_REVISION given at build time,
/// else `git rev-parse HEAD` of the checkout holding these sources, else (built outside
/// git) the crate version.
fn expected_revision() -> String {
    if let Some(revision) = option_env!("CENTROIDAL_GIT_REVISION") {
        return revision.to_string();
    }
    let git = |args: &[&str]| {
        Command::new("git")
            .args(args)
            .current_dir(repo().join("crates/record"))
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match (
        git(&["ls-files", "--error-unmatch", "Cargo.toml"]),
        git(&["rev-parse", "HEAD"]),
    ) {
        (Some(_), Some(head)) => {
            assert_eq!(head.len(), 40, "git rev-parse HEAD gave {head:?}");
            head
        }
        _ => env!("CARGO_PKG_VERSION").to_string(),
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("centroidal-mcap-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

// Mirrors of nav_msgs/Path and visualization_msgs/MarkerArray (Humble and later), field
// order as upstream: what the node's visualisation topics carry. The Python readers
// decode them from the stored schemas, which checks those schemas against these bytes.

#[derive(Serialize, Clone)]
struct PoseStamped {
    header: msg::Header,
    pose: msg::Pose,
}

#[derive(Serialize, Clone)]
struct NavPath {
    header: msg::Header,
    poses: Vec<PoseStamped>,
}

#[derive(Serialize, Clone, Copy)]
struct ColorRgba {
    r: f32,
    g: f32,
    b: f32,
    a: f32,
}

#[derive(Serialize, Clone)]
struct CompressedImage {
    header: msg::Header,
    format: String,
    data: Vec<u8>,
}

#[derive(Serialize, Clone)]
struct UvCoordinate {
    u: f32,
    v: f32,
}

#[derive(Serialize, Clone)]
struct MeshFile {
    filename: String,
    data: Vec<u8>,
}

#[derive(Serialize, Clone)]
struct Marker {
    header: msg::Header,
    ns: String,
    id: i32,
    #[serde(rename = "type")]
    marker_type: i32,
    action: i32,
    pose: msg::Pose,
    scale: msg::Vector3,
    color: ColorRgba,
    lifetime: msg::Duration,
    frame_locked: bool,
    points: Vec<msg::Point>,
    colors: Vec<ColorRgba>,
    texture_resource: String,
    texture: CompressedImage,
    uv_coordinates: Vec<UvCoordinate>,
    text: String,
    mesh_resource: String,
    mesh_file: MeshFile,
    mesh_use_embedded_materials: bool,
}

#[derive(Serialize, Clone)]
struct MarkerArray {
    markers: Vec<Marker>,
}

const T0: u64 = 1_700_000_000_000_000_000;
const MS: u64 = 1_000_000;

/// A planned scenario as the node would have seen and published it.
struct Session {
    scenario: Scenario,
    state: msg::CentroidalState,
    intermediate: msg::CentroidalTrajectory,
    trajectory: msg::CentroidalTrajectory,
    path: NavPath,
    markers: MarkerArray,
    parameters: std::collections::BTreeMap<String, String>,
}

fn planned_session() -> Session {
    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let settings = centroidal_session::settings::planner_settings(&scenario).unwrap();
    let (plan, state_model) = scenario.validate().unwrap();
    let (_, result) = solve(plan, state_model, settings.clone());
    assert_eq!(result.status, PlanStatus::Converged, "{}", result.message);
    let mut state = scenario.state.clone();
    state.header.stamp = msg::Time {
        sec: 1_700_000_000,
        nanosec: 10_000_000,
    };
    state.header.frame_id = "world".into();
    let header = msg::Header {
        stamp: state.header.stamp,
        frame_id: "world".into(),
    };
    let best = result.best().unwrap();
    let trajectory = convert::trajectory_message(
        &best.trajectory,
        header.clone(),
        &scenario.plan.plan_id,
        best.iteration,
        result.status,
        &result.message,
        result.solve_time,
    );
    let first = &result.iterates[0];
    let intermediate = convert::trajectory_message(
        &first.trajectory,
        header.clone(),
        &scenario.plan.plan_id,
        first.iteration,
        PlanStatus::IterationLimit,
        centroidal_session::job::INTERMEDIATE_ITERATE_MESSAGE,
        0.001,
    );
    let stamp_at = |t: f64| msg::Time::from_seconds(header.stamp.seconds() + t);
    let path = NavPath {
        header: header.clone(),
        poses: trajectory
            .knots
            .iter()
            .map(|k| PoseStamped {
                header: msg::Header {
                    stamp: stamp_at(k.time_from_start.seconds()),
                    frame_id: "world".into(),
                },
                pose: msg::Pose {
                    position: k.com,
                    orientation: msg::Quaternion::default(),
                },
            })
            .collect(),
    };
    let marker = |id: i32, c: &msg::Contact| Marker {
        header: header.clone(),
        ns: "contacts".into(),
        id,
        marker_type: 1, // CUBE
        action: 0,
        pose: c.pose,
        scale: msg::Vector3 {
            x: 2.0 * c.half_length_x,
            y: 2.0 * c.half_length_y,
            z: 0.01,
        },
        color: ColorRgba {
            r: 0.1,
            g: 0.6,
            b: 0.9,
            a: 0.8,
        },
        lifetime: msg::Duration::default(),
        frame_locked: false,
        points: vec![c.pose.position, trajectory.knots[0].com],
        colors: vec![],
        texture_resource: String::new(),
        texture: CompressedImage {
            header: msg::Header::default(),
            format: String::new(),
            data: vec![],
        },
        uv_coordinates: vec![UvCoordinate { u: 0.25, v: 0.5 }],
        text: c.name.clone(),
        mesh_resource: String::new(),
        mesh_file: MeshFile {
            filename: String::new(),
            data: vec![1, 2, 3],
        },
        mesh_use_embedded_materials: true,
    };
    let markers = MarkerArray {
        markers: scenario
            .plan
            .contacts
            .iter()
            .enumerate()
            .map(|(i, c)| marker(i as i32, c))
            .collect(),
    };
    Session {
        parameters: NodeSettings {
            planner: settings.clone(),
            ..Default::default()
        }
        .parameter_texts(),
        scenario,
        state,
        intermediate,
        trajectory,
        path,
        markers,
    }
}

/// Records the session through the Recorder (the node's path) into `path`.
fn record_session(session: &Session, path: &Path) {
    let mut options = BagOptions::new(FileNaming::Single(path.to_path_buf()));
    options.parameters = session.parameters.clone();
    let recorder = Recorder::start(RecorderOptions::new(options), None).unwrap();
    let at = |ms: u64| MessageTimes {
        log_time: T0 + ms * MS,
        publish_time: T0 + ms * MS - 200_000,
    };
    assert!(recorder.record(
        CONTACT_PLAN_TOPIC,
        schema::CONTACT_PLAN,
        &session.scenario.plan,
        at(0)
    ));
    assert!(recorder.record(
        STATE_TOPIC,
        schema::CENTROIDAL_STATE,
        &session.state,
        at(10)
    ));
    assert!(recorder.record(
        TRAJECTORY_TOPIC,
        schema::CENTROIDAL_TRAJECTORY,
        &session.intermediate,
        at(20)
    ));
    assert!(recorder.record(
        TRAJECTORY_TOPIC,
        schema::CENTROIDAL_TRAJECTORY,
        &session.trajectory,
        at(60)
    ));
    assert!(recorder.record(COM_PATH_TOPIC, schema::PATH, &session.path, at(61)));
    assert!(recorder.record(
        MARKERS_TOPIC,
        schema::MARKER_ARRAY,
        &session.markers,
        at(62)
    ));
    // An unknown type is refused at the call, not on the I/O thread.
    assert!(!recorder.record("/x", "std_msgs/msg/String", &0u8, at(63)));
    let status = recorder.close();
    assert_eq!(status.error, None);
    assert_eq!(status.written, 6);
    assert_eq!(status.dropped, 1);
    assert_eq!(status.files, vec![path.to_path_buf()]);
}

#[test]
fn a_recorded_session_decodes_from_the_stored_schemas_alone() {
    let dir = tmp("session");
    let session = planned_session();
    let file = dir.join("session.mcap");
    record_session(&session, &file);

    let expected = json!({
        "plan": session.scenario.plan,
        "state": session.state,
        "trajectory": session.trajectory,
        "intermediate": session.intermediate,
        "path": session.path,
        "markers": session.markers,
        "parameters": session.parameters,
        "version": env!("CARGO_PKG_VERSION"),
        "git_revision": expected_revision(),
        "topics": {
            "plan": CONTACT_PLAN_TOPIC, "state": STATE_TOPIC, "trajectory": TRAJECTORY_TOPIC,
            "path": COM_PATH_TOPIC, "markers": MARKERS_TOPIC,
        },
        "log_times": [T0, T0 + 10 * MS, T0 + 20 * MS, T0 + 60 * MS, T0 + 61 * MS, T0 + 62 * MS],
        "gravity": [0.0, 0.0, -9.81],
    });
    let expected_path = dir.join("expected.json");
    std::fs::write(&expected_path, serde_json::to_vec(&expected).unwrap()).unwrap();
    let summary = mcap_check(&[&"session", &file, &expected_path]);
    assert_eq!(summary["messages"], 6, "{summary}");
    assert_eq!(
        summary["readers"],
        json!(["mcap_ros2", "rosbags"]),
        "{summary}"
    );
    // The physics check ran on the decoded trajectory (values are in the summary).
    assert!(
        summary["dynamics_residual"].as_f64().unwrap() < 1e-6,
        "{summary}"
    );
    assert!(
        summary["cone_violation"].as_f64().unwrap() < 1e-6,
        "{summary}"
    );
}

/// Writes `messages` states through a BagWriter, flushing (closing a chunk) every
/// `per_chunk`, and returns the payloads.
fn write_states(bag: &mut BagWriter, messages: usize, per_chunk: usize) -> Vec<Vec<u8>> {
    let mut payloads = Vec::new();
    for k in 0..messages {
        let state = msg::CentroidalState {
            header: msg::Header {
                stamp: msg::Time::from_seconds(k as f64 * 0.01),
                frame_id: "world".into(),
            },
            com: msg::Point {
                x: k as f64,
                y: 0.0,
                z: 0.9,
            },
            ..Default::default()
        };
        let payload = cdr::to_cdr(&state);
        bag.write(
            STATE_TOPIC,
            schema::CENTROIDAL_STATE,
            &payload,
            MessageTimes {
                log_time: T0 + k as u64 * 10 * MS,
                publish_time: T0 + k as u64 * 10 * MS,
            },
        )
        .unwrap();
        payloads.push(payload);
        if (k + 1) % per_chunk == 0 {
            bag.flush().unwrap();
        }
    }
    payloads
}

fn scanned_messages(path: &Path) -> (Vec<Vec<u8>>, scan::ScanReport) {
    let mut payloads = Vec::new();
    let report = scan::scan(path, |e| {
        if let Event::Message(m) = e {
            payloads.push(m.data.into_owned());
        }
        Ok(())
    })
    .unwrap();
    (payloads, report)
}

#[test]
fn a_killed_writer_keeps_its_closed_chunks_and_recover_makes_the_file_valid() {
    let dir = tmp("killed");
    let live = dir.join("live.mcap");
    let mut options = BagOptions::new(FileNaming::Single(live.clone()));
    options.parameters = NodeSettings::default().parameter_texts();
    let mut bag = BagWriter::create(options).unwrap();
    let closed = write_states(&mut bag, 30, 10); // three closed chunks
                                                 // Messages of an open chunk: in the file only as a placeholder chunk header and
                                                 // partial compressed data (and in buffers that a SIGKILL loses).
    for k in 0..200 {
        let state = msg::CentroidalState {
            com: msg::Point {
                x: k as f64,
                y: 1.0,
                z: 2.0,
            },
            ..Default::default()
        };
        bag.write(
            STATE_TOPIC,
            schema::CENTROIDAL_STATE,
            &cdr::to_cdr(&state),
            MessageTimes {
                log_time: T0 + (400 + k) * MS,
                publish_time: T0,
            },
        )
        .unwrap();
    }
    // What a SIGKILL leaves on disk now: the bytes the process has written so far.
    let killed = dir.join("killed.mcap");
    std::fs::copy(&live, &killed).unwrap();
    // The live writer finishes normally; its file is complete.
    bag.finish().unwrap();

    let (payloads, report) = scanned_messages(&killed);
    assert!(!report.complete, "{report:?}");
    assert!(report.stopped.is_some());
    assert_eq!(
        payloads, closed,
        "every message of the closed chunks, nothing else"
    );

    let recovered = dir.join("recovered.mcap");
    let (code, stdout, stderr) = run_cli(&[
        "recover",
        killed.to_str().unwrap(),
        recovered.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(stdout.contains("recovered 30 messages"), "{stdout}");
    let bytes = std::fs::read(&recovered).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert_eq!(summary.stats.as_ref().unwrap().message_count, 30);
    let (again, report) = scanned_messages(&recovered);
    assert!(report.complete);
    assert_eq!(again, closed);

    // Independently: Python's seeking reader refuses the killed file but streams its
    // closed chunks, and reads the recovered one with a summary.
    let result = mcap_check(&[&"truncated", &killed, &"30"]);
    assert_eq!(result["streamed_messages"], 30, "{result}");
    let result = mcap_check(&[&"recovered", &recovered, &"30"]);
    assert_eq!(result["summary_messages"], 30, "{result}");
    assert_eq!(result["centroidal_metadata"], true, "{result}");

    // recover refuses to overwrite its input.
    let (code, _, stderr) = run_cli(&[
        "recover",
        killed.to_str().unwrap(),
        killed.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
}

/// Every prefix of a finished file (a kill at any byte) recovers without panicking, to
/// the messages of the chunks complete in that prefix.
#[test]
fn recovery_of_every_truncation_point_is_monotone() {
    let dir = tmp("prefixes");
    let full = dir.join("full.mcap");
    let mut bag = BagWriter::create(BagOptions::new(FileNaming::Single(full.clone()))).unwrap();
    let all = write_states(&mut bag, 24, 4);
    bag.finish().unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let prefix = dir.join("prefix.mcap");
    let out = dir.join("out.mcap");
    let mut previous = 0;
    let step = (bytes.len() / 300).max(1);
    for len in (0..bytes.len()).step_by(step).chain([bytes.len()]) {
        std::fs::write(&prefix, &bytes[..len]).unwrap();
        match recover::recover(&prefix, &out) {
            Ok(r) => {
                assert!(r.messages as usize >= previous, "at {len}: fewer messages");
                assert_eq!(r.messages % 4, 0, "at {len}: whole chunks only");
                previous = r.messages as usize;
                let (recovered, _) = scanned_messages(&out);
                assert_eq!(recovered, all[..recovered.len()]);
            }
            Err(e) => assert!(len < 8, "at {len}: {e}"), // no magic yet
        }
    }
    assert_eq!(previous, 24);
}

#[test]
fn an_unwritable_target_is_reported_once_and_never_blocks() {
    let dir = tmp("unwritable");
    let not_a_dir = dir.join("file");
    std::fs::write(&not_a_dir, b"x").unwrap();
    let targets = [
        FileNaming::Numbered(not_a_dir.join("session")), // parent is a regular file
        FileNaming::Single(PathBuf::from("/dev/full")),  // every write fails with ENOSPC
    ];
    for naming in targets {
        let calls = Arc::new(AtomicUsize::new(0));
        let texts = Arc::new(std::sync::Mutex::new(Vec::new()));
        let (c, t) = (calls.clone(), texts.clone());
        let recorder = Recorder::start(
            RecorderOptions::new(BagOptions::new(naming.clone())),
            Some(Box::new(move |text: &str| {
                c.fetch_add(1, Ordering::SeqCst);
                t.lock().unwrap().push(text.to_string());
            })),
        )
        .unwrap();
        let payload = cdr::to_cdr(&msg::CentroidalState::default());
        let started = Instant::now();
        let mut slowest = Duration::ZERO;
        for k in 0..20_000u64 {
            let t = Instant::now();
            recorder.record_cdr(
                STATE_TOPIC,
                schema::CENTROIDAL_STATE,
                payload.clone(),
                MessageTimes {
                    log_time: T0 + k,
                    publish_time: T0 + k,
                },
            );
            slowest = slowest.max(t.elapsed());
        }
        assert!(
            slowest < Duration::from_millis(50),
            "{naming:?}: a record call took {slowest:?}"
        );
        assert!(started.elapsed() < Duration::from_secs(5));
        let deadline = Instant::now() + Duration::from_secs(5);
        while recorder.status().error.is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        let closing = Instant::now();
        let status = recorder.close();
        assert!(closing.elapsed() < Duration::from_secs(5));
        let error = status
            .error
            .clone()
            .unwrap_or_else(|| panic!("{naming:?}: no error"));
        assert!(error.contains("cannot write"), "{error}");
        assert_eq!(
            calls.load(Ordering::SeqCst),
            1,
            "{:?}",
            texts.lock().unwrap()
        );
        assert_eq!(texts.lock().unwrap()[0], error);
        assert_eq!(status.written, 0, "{naming:?}");
        assert_eq!(status.dropped, 20_000, "{naming:?}");
    }
}

#[test]
fn files_split_by_duration_and_by_size_like_rosbag2() {
    let dir = tmp("split");
    let mut options = BagOptions::new(FileNaming::Numbered(dir.join("by_time")));
    options.max_seconds = 1.0;
    let mut bag = BagWriter::create(options).unwrap();
    let payloads = write_states(&mut bag, 350, 1000); // 3.5 s of log time at 100 Hz
    let files = bag.finish().unwrap();
    let names: Vec<_> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "by_time_0.mcap",
            "by_time_1.mcap",
            "by_time_2.mcap",
            "by_time_3.mcap"
        ]
    );
    let mut all = Vec::new();
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        let summary = mcap::Summary::read(&bytes)
            .unwrap()
            .expect("each file is complete");
        let stats = summary.stats.unwrap();
        assert!(stats.message_end_time - stats.message_start_time < 1_000_000_000);
        // Each file is self-contained: schema, channel and the parameters record.
        assert_eq!(summary.schemas.len(), 1);
        assert!(summary
            .metadata_indexes
            .iter()
            .any(|m| m.name == "centroidal"));
        assert!(summary.metadata_indexes.iter().any(|m| m.name == "rosbag2"));
        all.extend(scanned_messages(f).0);
    }
    assert_eq!(all, payloads);

    let mut options = BagOptions::new(FileNaming::Numbered(dir.join("by_size")));
    options.max_bytes = 4096;
    let mut bag = BagWriter::create(options).unwrap();
    let payloads = write_states(&mut bag, 600, 50);
    let files = bag.finish().unwrap();
    assert!(files.len() >= 3, "{files:?}");
    let mut all = Vec::new();
    for f in &files {
        let size = std::fs::metadata(f).unwrap().len();
        // The split happens at the first message after the file reached max_bytes,
        // so a file exceeds it by at most one chunk and the summary.
        assert!(size < 4096 + 8192, "{f:?}: {size} bytes");
        all.extend(scanned_messages(f).0);
    }
    assert_eq!(all, payloads);
}

#[test]
fn chunks_are_closed_within_the_flush_interval_while_the_recorder_runs() {
    let dir = tmp("flush");
    let file = dir.join("live.mcap");
    let mut options = RecorderOptions::new(BagOptions::new(FileNaming::Single(file.clone())));
    options.flush_interval = Duration::from_millis(300);
    let recorder = Recorder::start(options, None).unwrap();
    let payload = cdr::to_cdr(&msg::CentroidalState::default());
    for k in 0..5 {
        assert!(recorder.record_cdr(
            STATE_TOPIC,
            schema::CENTROIDAL_STATE,
            payload.clone(),
            MessageTimes {
                log_time: T0 + k,
                publish_time: T0 + k
            }
        ));
    }
    std::thread::sleep(Duration::from_millis(1000));
    // A copy now is what a SIGKILL would leave: the messages are in a closed chunk.
    let snapshot = dir.join("snapshot.mcap");
    std::fs::copy(&file, &snapshot).unwrap();
    let (messages, report) = scanned_messages(&snapshot);
    assert!(!report.complete);
    assert_eq!(messages.len(), 5, "{report:?}");
    // Parameter updates land as metadata records.
    assert!(recorder.update_parameters(
        [("time_step".to_string(), "0.01".to_string())].into(),
        T0 + 10
    ));
    assert!(recorder.flush_and_wait(Duration::from_secs(5)));
    let status = recorder.close();
    assert_eq!(status.written, 5);
    let mut records = Vec::new();
    scan::scan(&file, |e| {
        if let Event::Metadata(m) = e {
            records.push(m);
        }
        Ok(())
    })
    .unwrap();
    let ours: Vec<_> = records.iter().filter(|m| m.name == "centroidal").collect();
    assert_eq!(ours.len(), 2);
    assert_eq!(ours[1].metadata["parameter.time_step"], "0.01");
    assert_eq!(ours[1].metadata["since_log_time_ns"], (T0 + 10).to_string());
    assert_eq!(
        ours[0].metadata["centroidal_version"],
        env!("CARGO_PKG_VERSION")
    );
    // The revision of the sources built, not a placeholder: every file of every
    // recording says which code wrote it.
    assert_eq!(ours[0].metadata["git_revision"], expected_revision());
    assert_eq!(ours[1].metadata["git_revision"], expected_revision());
}

#[test]
fn replay_reproduces_the_recording_and_follows_overridden_settings() {
    let dir = tmp("replay");
    let session = planned_session();
    let file = dir.join("session.mcap");
    record_session(&session, &file);

    let report = replay::replay(&file, &replay::ReplayOptions::default(), &mut |_, _| {}).unwrap();
    assert_eq!(report.jobs.len(), 1, "{:?}", report.notes);
    let p = &report.jobs[0];
    let recorded = p
        .recorded
        .as_ref()
        .expect("the final recorded trajectory is found");
    assert_eq!(
        recorded.iteration, session.trajectory.iteration,
        "not the intermediate one"
    );
    assert_eq!(p.replayed.knots, session.trajectory.knots.len());
    let tolerance = session.parameters["tolerance"].parse::<f64>().unwrap();
    let difference = p.max_com_difference.unwrap();
    assert!(difference < tolerance, "CoM differs by {difference} m");
    assert_eq!(p.trajectory.header.stamp, session.state.header.stamp);

    // The CLI: a table and an output file in the recorder's format.
    let out = dir.join("replayed.mcap");
    let (code, stdout, stderr) = run_cli(&[
        "replay",
        file.to_str().unwrap(),
        "--output",
        out.to_str().unwrap(),
        "--set",
        "time_step=0.01",
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(stdout.contains("capture_double_support"), "{stdout}");
    let old = session.trajectory.knots.len();
    let new = 2 * (old - 1) + 1; // 1 s at 0.01 s instead of 0.02 s
    assert!(stdout.contains(&format!("{old}/{new}")), "{stdout}");
    let (_, report) = scanned_messages(&out);
    assert!(report.complete);
    let mut trajectories = Vec::new();
    let mut parameters = Vec::new();
    scan::scan(&out, |e| {
        match e {
            Event::Message(m) if m.channel.topic == TRAJECTORY_TOPIC => {
                trajectories.push(cdr::from_cdr::<msg::CentroidalTrajectory>(&m.data).unwrap())
            }
            Event::Metadata(m) if m.name == "centroidal" => parameters.push(m.metadata),
            _ => {}
        }
        Ok(())
    })
    .unwrap();
    assert_eq!(trajectories.len(), 1);
    assert_eq!(trajectories[0].knots.len(), new);
    assert_eq!(parameters.last().unwrap()["parameter.time_step"], "0.01");
    // The replay output is itself readable by the independent readers.
    let result = mcap_check(&[&"recovered", &out, &"3"]);
    assert_eq!(result["summary_messages"], 3, "{result}");

    // Bad overrides are refused before anything is read.
    let (code, _, stderr) = run_cli(&["replay", file.to_str().unwrap(), "--set", "time_step=-1"]);
    assert_eq!(code, 2, "{stderr}");
}

/// A file made by another rosbag2 writer (the `rosbags` package, as `ros2 bag record`
/// would lay it out) replays too: messages are matched by schema name.
#[test]
fn replay_reads_a_rosbag2_file_written_by_rosbags() {
    let dir = tmp("rosbags");
    let session = planned_session();
    let inputs = dir.join("inputs.json");
    std::fs::write(
        &inputs,
        serde_json::to_vec(&json!({
            "plan": session.scenario.plan,
            "state": session.state,
            "plan_topic": CONTACT_PLAN_TOPIC,
            "state_topic": STATE_TOPIC,
            "log_times": [T0 + 5 * MS, T0],
        }))
        .unwrap(),
    )
    .unwrap();
    let bag = dir.join("bag");
    let result = mcap_check(&[&"write-rosbags", &bag, &inputs, &repo().join("msg")]);
    let mcap_file = PathBuf::from(result["mcap"].as_str().unwrap());
    let report = replay::replay(
        &mcap_file,
        &replay::ReplayOptions::default(),
        &mut |_, _| {},
    )
    .unwrap();
    assert_eq!(report.jobs.len(), 1, "{:?}", report.notes);
    assert_eq!(report.states, 1);
    let p = &report.jobs[0];
    assert!(p.recorded.is_none());
    assert_eq!(p.replayed.status, PlanStatus::Converged.code());
    // Same inputs, same solver: the trajectory the session recorded.
    assert_eq!(p.trajectory.knots.len(), session.trajectory.knots.len());
    for (a, b) in p.trajectory.knots.iter().zip(&session.trajectory.knots) {
        let d = ((a.com.x - b.com.x).powi(2)
            + (a.com.y - b.com.y).powi(2)
            + (a.com.z - b.com.z).powi(2))
        .sqrt();
        assert!(d < 1e-4, "{d}");
    }
}
