//! Sessions recorded by the node (`centroidal node --record`, the `record_path`
//! parameter) and replayed, end to end: the real node binary on loopback with an
//! independent Cyclone DDS peer (tests/python/mcap_node_session.py) or a ros2-client
//! peer in this process.
//!
//! - a recorded session is a complete rosbag2 MCAP file that the Python `mcap` +
//!   `mcap-ros2-support` and `rosbags` readers decode from its stored schemas, holding
//!   exactly what the peer sent and received over DDS, with the physics intact;
//! - a node killed with SIGKILL leaves a file readable up to its last closed chunk, and
//!   `centroidal recover` makes it valid;
//! - an unwritable target (/dev/full, a path under a regular file) never stops the
//!   planning, and every trajectory then says that recording stopped; changing
//!   `record_path` at runtime closes one file and opens the next;
//! - `centroidal replay` of every file in bags/ reproduces its trajectories, and
//!   `--set time_step=0.01` changes the knot count;
//! - `centroidal replay --realtime` drives a running node at the recorded pace.

mod node_support;
use node_support::*;

use centroidal_core::solve::Planner;
use centroidal_msgs::{cdr, messages as msg};
use centroidal_record::scan::{self, Event};
use centroidal_record::writer::MessageTimes;
use centroidal_record::{schema, BagOptions, FileNaming, Recorder, RecorderOptions};
use centroidal_ros::client::{ClientOptions, PlannerClient};
use centroidal_session::replay;
use centroidal_session::{convert, Scenario};
use ros2_client::{ParameterValue, Subscription};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// A ROS domain per test of this binary: one random base, distinct offsets, so tests
/// running at the same time never share a domain.
fn domain(offset: u16) -> u16 {
    static BASE: OnceLock<u16> = OnceLock::new();
    *BASE.get_or_init(|| 100 + (random_domain(0) - 100) % 100) + offset
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("centroidal-record-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn scenario_path() -> PathBuf {
    repo().join("scenarios/capture_double_support.yaml")
}

/// A params file: no replans from repeated states unless `replan_rate` says otherwise.
fn params_file(dir: &Path, body: &str) -> PathBuf {
    let path = dir.join("params.yaml");
    std::fs::write(
        &path,
        format!("centroidal_planner:\n  ros__parameters:\n{body}"),
    )
    .unwrap();
    path
}

fn wait_until(what: &str, limit: Duration, log: &dyn Fn() -> String, mut f: impl FnMut() -> bool) {
    let start = Instant::now();
    while !f() {
        assert!(
            start.elapsed() < limit,
            "{what}: not within {limit:?}:\n{}",
            log()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A ros2-client peer (a [`PlannerClient`]): writes plans and states, reads
/// trajectories, sets parameters.
struct Peer {
    client: PlannerClient,
    /// The stamp of every state published, in order (repeats included).
    sent_states: std::cell::RefCell<Vec<msg::Time>>,
}

impl Peer {
    fn new(domain: u16) -> Peer {
        let client = PlannerClient::with_options(
            domain,
            "record_test_peer",
            ClientOptions {
                trajectory_depth: 100,
                capture_region: false,
                parameters_of: Some("/centroidal_planner".into()),
            },
        )
        .unwrap();
        Peer {
            client,
            sent_states: Default::default(),
        }
    }

    fn reader(&self) -> &Subscription<msg::CentroidalTrajectory> {
        &self.client.trajectory_reader
    }

    fn wait_for_node(&self, log: &dyn Fn() -> String) {
        wait_until(
            "the node's state reader matched",
            Duration::from_secs(30),
            log,
            || {
                self.client
                    .state_writer
                    .get_subscription_count(&self.client.node)
                    > 0
            },
        );
    }

    /// Sends `plan` (renamed `plan_id`) and keeps sending `state` every 0.2 s (a state
    /// sent before the node's reader matched us is lost) until a trajectory of this
    /// plan arrives.
    fn solve(
        &self,
        scenario: &Scenario,
        plan_id: &str,
        state: &msg::CentroidalState,
        log: &dyn Fn() -> String,
    ) -> msg::CentroidalTrajectory {
        let mut plan = scenario.plan.clone();
        plan.plan_id = plan_id.into();
        self.client.plan_writer.publish(plan).unwrap();
        let mut got = None;
        let mut last_state = Instant::now() - Duration::from_secs(1);
        wait_until(
            &format!("a trajectory for {plan_id}"),
            Duration::from_secs(60),
            log,
            || {
                if last_state.elapsed() > Duration::from_millis(200) {
                    self.publish_state(state.clone());
                    last_state = Instant::now();
                }
                // The answer, not an iterate published on the way (`publish_iterations`):
                // those can arrive alone, before the solve has ended.
                while let Ok(Some((t, _))) = self.reader().take() {
                    if t.plan_id == plan_id
                        && !t
                            .message
                            .starts_with(centroidal_session::job::INTERMEDIATE_ITERATE_MESSAGE)
                    {
                        got = Some(t);
                    }
                }
                got.is_some()
            },
        );
        got.unwrap()
    }

    fn publish_state(&self, state: msg::CentroidalState) {
        self.sent_states.borrow_mut().push(state.header.stamp);
        self.client.state_writer.publish(state).unwrap();
    }

    /// SetParameters, as `ros2 param set` sends it ([`PlannerClient::set_parameter`]:
    /// waits for the service by discovery, resends until answered). Returns
    /// (successful, reason).
    fn set(&self, name: &str, value: ParameterValue) -> (bool, String) {
        self.client
            .set_parameter(name, value, Duration::from_secs(30))
            .unwrap_or_else(|e| panic!("SetParameters {name}: {e}"))
    }
}

fn stamped_state(scenario: &Scenario, seconds: f64) -> msg::CentroidalState {
    let mut state = scenario.state.clone();
    state.header.stamp = msg::Time::from_seconds(seconds);
    state.header.frame_id = "world".into();
    state
}

/// Messages of a file per topic, and its `centroidal` parameter records, read with the
/// crate's walker (which also reads killed writers' files).
struct Scanned {
    report: scan::ScanReport,
    messages: Vec<(String, u64, Vec<u8>)>,
    parameters: Vec<std::collections::BTreeMap<String, String>>,
}

fn scanned(path: &Path) -> Scanned {
    let mut messages = Vec::new();
    let mut parameters = Vec::new();
    let report = scan::scan(path, |e| {
        match e {
            Event::Message(m) => {
                messages.push((m.channel.topic.clone(), m.log_time, m.data.into_owned()))
            }
            Event::Metadata(m) if m.name == "centroidal" => parameters.push(m.metadata),
            _ => {}
        }
        Ok(())
    })
    .unwrap();
    Scanned {
        report,
        messages,
        parameters,
    }
}

impl Scanned {
    fn count(&self, topic: &str) -> usize {
        self.messages.iter().filter(|(t, _, _)| t == topic).count()
    }

    fn decoded<T: serde::de::DeserializeOwned>(&self, topic: &str) -> Vec<(u64, T)> {
        self.messages
            .iter()
            .filter(|(t, _, _)| t == topic)
            .map(|(_, log_time, data)| (*log_time, cdr::from_cdr(data).unwrap()))
            .collect()
    }
}

fn python_json(
    script: &str,
    args: &[&str],
    domain: u16,
    log: &dyn Fn() -> String,
) -> serde_json::Value {
    let (ok, out, err) = run_python(script, args, domain, Duration::from_secs(120));
    assert!(
        ok,
        "{script} {args:?} failed:\n{out}\n{err}\nnode log:\n{}",
        log()
    );
    serde_json::from_str(out.lines().last().unwrap_or(""))
        .unwrap_or_else(|e| panic!("no JSON summary from {script} ({e}):\n{out}\n{err}"))
}

#[test]
fn a_recorded_session_decodes_independently_and_holds_what_the_peer_received() {
    let domain = domain(0);
    let dir = tmp("session");
    let file = dir.join("session.mcap");
    let node = NodeProcess::start(
        domain,
        "record-session",
        &["--record", file.to_str().unwrap()],
    );
    let peer_json = dir.join("peer.json");
    let log = || node.log();
    let peer = python_json(
        "mcap_node_session.py",
        &[
            "peer",
            scenario_path().to_str().unwrap(),
            peer_json.to_str().unwrap(),
        ],
        domain,
        &log,
    );
    eprintln!("peer: {peer}");
    let log = node.terminate(Duration::from_secs(15));
    assert!(log.contains("recording closed"), "{log}");

    // Complete: DataEnd, summary, footer (what SIGTERM must leave).
    let bytes = std::fs::read(&file).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert!(scanned(&file).report.complete);
    eprintln!("{} bytes, {:?}", bytes.len(), summary.stats);

    let result = python_json(
        "mcap_node_session.py",
        &[
            "check",
            file.to_str().unwrap(),
            peer_json.to_str().unwrap(),
            file.to_str().unwrap(),
        ],
        domain,
        &|| log.clone(),
    );
    eprintln!("check: {result}");
    assert_eq!(
        result["replanned_from"],
        serde_json::json!([0.0, 0.3]),
        "{result}"
    );
    assert!(
        result["dynamics_residual"].as_f64().unwrap() < 1e-6,
        "{result}"
    );
    assert!(
        result["cone_violation"].as_f64().unwrap() < 1e-6,
        "{result}"
    );
}

#[test]
fn a_killed_node_leaves_its_closed_chunks_and_recover_makes_the_file_valid() {
    let domain = domain(1);
    let dir = tmp("killed");
    let file = dir.join("killed.mcap");
    let params = params_file(&dir, "    replan_rate: 10.0\n");
    let mut node = NodeProcess::start(
        domain,
        "record-killed",
        &[
            "--record",
            file.to_str().unwrap(),
            "--params-file",
            params.to_str().unwrap(),
        ],
    );
    let log = || node.log();
    let scenario = Scenario::load(&scenario_path()).unwrap();
    let peer = Peer::new(domain);
    peer.wait_for_node(&log);
    let t0 = 1_700_000_200.0;
    let first = peer.solve(
        &scenario,
        "killed_session",
        &stamped_state(&scenario, t0),
        &log,
    );
    assert_eq!(first.status, msg::CentroidalTrajectory::CONVERGED);

    // States at 50 Hz (replanned at 10 Hz) until the file on disk holds, in closed
    // chunks, at least 25 of them and a trajectory: the recorder closes a chunk at
    // least every second while messages flow, so those are safe when the node dies.
    // Waiting on the file, not on a clock, keeps this right on a loaded machine.
    let start = Instant::now();
    let mut k = 0;
    loop {
        k += 1;
        peer.publish_state(stamped_state(&scenario, t0 + 0.004 * k as f64));
        if k % 10 == 0 && file.exists() {
            // The file as a reader sees it now: what is in its closed chunks.
            let (mut states, mut trajectories) = (0, 0);
            let _ = scan::scan(&file, |e| {
                if let Event::Message(m) = e {
                    match m.channel.topic.as_str() {
                        "/centroidal/state" => states += 1,
                        "/centroidal/trajectory" => trajectories += 1,
                        _ => {}
                    }
                }
                Ok(())
            });
            if states >= 25 && trajectories >= 1 {
                break;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no 25 states in closed chunks:\n{}",
            node.log()
        );
        // The pace of a state estimator (50 Hz), not a wait for the node.
        std::thread::sleep(Duration::from_millis(20));
    }
    while let Ok(Some(_)) = peer.reader().take() {}
    node.assert_alive();
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(
        unsafe { libc::kill(node.pid() as libc::pid_t, libc::SIGKILL) },
        0
    );
    drop(node); // reaps it

    let killed = scanned(&file);
    assert!(!killed.report.complete, "{:?}", killed.report);
    let n = killed.messages.len();
    let states: Vec<(u64, msg::CentroidalState)> = killed.decoded("/centroidal/state");
    let trajectories: Vec<(u64, msg::CentroidalTrajectory)> =
        killed.decoded("/centroidal/trajectory");
    eprintln!(
        "killed file: {n} messages in {} closed chunks ({} states, {} trajectories); {:?}",
        killed.report.chunks,
        states.len(),
        trajectories.len(),
        killed.report.stopped
    );
    // The states are the ones sent, in the order sent (the first one is sent again
    // until the node answers, so it may be recorded more than once; the reader may
    // drop some), and cover at least half a second of the 2.5 s: a whole second of
    // chunks was closed.
    let recorded: Vec<msg::Time> = states.iter().map(|(_, s)| s.header.stamp).collect();
    let sent = peer.sent_states.borrow().clone();
    let mut remaining = sent.iter().copied();
    for stamp in &recorded {
        assert!(
            remaining.any(|s| s == *stamp),
            "recorded state {stamp:?} not sent in this order"
        );
    }
    assert!(
        recorded.len() >= 25,
        "only {} states survived",
        recorded.len()
    );
    assert!(killed.count("/centroidal/contact_plan") == 1 && !trajectories.is_empty());
    // What the node answered, checked on its own: each converged answer starts at the
    // recorded state it is stamped with, with exact dynamics and wrenches in their cones.
    let plan = &killed.decoded::<msg::ContactPlan>("/centroidal/contact_plan")[0].1;
    for t in trajectories.iter().map(|(_, t)| t).chain([&first]) {
        if t.status != msg::CentroidalTrajectory::CONVERGED {
            continue;
        }
        let (_, state) = states
            .iter()
            .find(|(_, s)| s.header.stamp == t.header.stamp)
            .expect("an answer stamped with a recorded state");
        assert!(physics::start_error(t, state) < 1e-8);
        assert!(physics::dynamics_residual(t, plan) < 1e-6);
        assert!(physics::cone_violation(t, plan) < 1e-6);
    }

    // Independently: the seeking reader refuses the file, the streaming one reads the
    // same N messages; then recover, and the result is a valid file of N messages.
    let count = n.to_string();
    let result = python_json(
        "mcap_check.py",
        &["truncated", file.to_str().unwrap(), &count],
        domain,
        &String::new,
    );
    assert_eq!(result["streamed_messages"], n, "{result}");
    let recovered = dir.join("recovered.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_centroidal"))
        .args([
            "recover",
            file.to_str().unwrap(),
            recovered.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains(&format!("recovered {n} messages")),
        "{stdout}"
    );
    let result = python_json(
        "mcap_check.py",
        &["recovered", recovered.to_str().unwrap(), &count],
        domain,
        &String::new,
    );
    assert_eq!(result["summary_messages"], n, "{result}");
    assert_eq!(result["centroidal_metadata"], true, "{result}");
    let again = scanned(&recovered);
    assert!(again.report.complete);
    assert_eq!(again.messages, killed.messages);
}

#[test]
fn an_unwritable_target_never_stops_planning_and_record_path_switches_files() {
    let domain = domain(2);
    let dir = tmp("unwritable");
    let params = params_file(&dir, "    replan_rate: 0.0\n");
    let node = NodeProcess::start(
        domain,
        "record-unwritable",
        &[
            "--record",
            "/dev/full",
            "--params-file",
            params.to_str().unwrap(),
        ],
    );
    let log = || node.log();
    let scenario = Scenario::load(&scenario_path()).unwrap();
    let peer = Peer::new(domain);
    peer.wait_for_node(&log);
    let state = stamped_state(&scenario, 1_700_000_300.0);

    // A full disk: the plan is solved all the same, and the trajectory says so.
    let t = peer.solve(&scenario, "full_disk", &state, &log);
    assert_eq!(
        t.status,
        msg::CentroidalTrajectory::CONVERGED,
        "{}",
        t.message
    );
    assert_eq!(t.knots.len(), 51);
    assert!(t.message.starts_with("converged"), "{}", t.message);
    assert!(
        t.message.contains("; recording stopped: ")
            && t.message.contains("/dev/full")
            && t.message.contains("No space left on device"),
        "{}",
        t.message
    );

    // A path under a regular file: the same, with its own reason.
    let regular = dir.join("regular_file");
    std::fs::write(&regular, "not a directory").unwrap();
    let under = regular.join("sub/session.mcap");
    let (ok, reason) = peer.set(
        "record_path",
        ParameterValue::String(under.display().to_string()),
    );
    assert!(ok, "{reason}");
    // The recorder thread fails to open it and logs why (once).
    wait_until(
        "the recorder's failure under a file",
        Duration::from_secs(30),
        &log,
        || {
            log()
                .lines()
                .any(|l| l.contains("recording stopped") && l.contains("regular_file"))
        },
    );
    let t = peer.solve(&scenario, "under_a_file", &state, &log);
    assert_eq!(
        t.status,
        msg::CentroidalTrajectory::CONVERGED,
        "{}",
        t.message
    );
    assert!(
        t.message.contains("recording stopped")
            && t.message.contains("regular_file")
            && t.message.contains("Not a directory"),
        "{}",
        t.message
    );

    // The split limits are validated like every parameter.
    let (ok, reason) = peer.set("record_max_bytes", ParameterValue::Integer(-1));
    assert!(!ok && reason.contains("record_max_bytes"), "{reason}");
    let (ok, reason) = peer.set("record_max_seconds", ParameterValue::Double(-1.0));
    assert!(!ok && reason.contains("record_max_seconds"), "{reason}");

    // A writable path: recording again, and a parameter change is recorded.
    let good = dir.join("good.mcap");
    let (ok, reason) = peer.set(
        "record_path",
        ParameterValue::String(good.display().to_string()),
    );
    assert!(ok, "{reason}");
    // The recorder thread has opened it.
    wait_until("good.mcap created", Duration::from_secs(30), &log, || {
        good.exists()
    });
    let t = peer.solve(&scenario, "recorded", &state, &log);
    assert!(!t.message.contains("recording"), "{}", t.message);
    let (ok, reason) = peer.set("time_step", ParameterValue::Double(0.025));
    assert!(ok, "{reason}");
    let t = peer.solve(&scenario, "recorded_after_change", &state, &log);
    assert_eq!(t.knots.len(), 41);
    assert!(!t.message.contains("recording"), "{}", t.message);

    // Empty: the file is finished while the node goes on.
    let (ok, reason) = peer.set("record_path", ParameterValue::String(String::new()));
    assert!(ok, "{reason}");
    wait_until("good.mcap finished", Duration::from_secs(10), &log, || {
        std::fs::read(&good)
            .ok()
            .and_then(|b| mcap::Summary::read(&b).ok().flatten())
            .is_some()
    });
    let t = peer.solve(&scenario, "not_recorded", &state, &log);
    assert_eq!(t.status, msg::CentroidalTrajectory::CONVERGED);
    assert!(!t.message.contains("recording"), "{}", t.message);

    let recording = scanned(&good);
    assert!(recording.report.complete);
    let plans: Vec<(u64, msg::ContactPlan)> = recording.decoded("/centroidal/contact_plan");
    let ids: Vec<&str> = plans.iter().map(|(_, p)| p.plan_id.as_str()).collect();
    assert_eq!(ids, ["recorded", "recorded_after_change"]);
    let trajectories: Vec<(u64, msg::CentroidalTrajectory)> =
        recording.decoded("/centroidal/trajectory");
    let knots: Vec<usize> = trajectories.iter().map(|(_, t)| t.knots.len()).collect();
    assert_eq!(knots, [51, 41]);
    assert_eq!(recording.count("/centroidal/com_path"), 2);
    assert_eq!(recording.count("/centroidal/markers"), 2);
    assert!(recording.count("/centroidal/state") >= 2);
    let time_steps: Vec<&str> = recording
        .parameters
        .iter()
        .map(|p| p["parameter.time_step"].as_str())
        .collect();
    assert_eq!(time_steps.first(), Some(&"0.02"), "{time_steps:?}");
    assert!(time_steps.contains(&"0.025"), "{time_steps:?}");
    assert_eq!(
        recording.parameters[0]["parameter.record_path"],
        good.display().to_string()
    );

    let log = node.terminate(Duration::from_secs(15));
    // Each failure is logged once, however many messages were dropped after it.
    let errors = log
        .lines()
        .filter(|l| l.starts_with("[ERROR]") && l.contains("recording stopped"))
        .count();
    assert_eq!(errors, 2, "{log}");
}

/// Knots of a plan at `time_step`, counted from the phase durations alone: each phase
/// split into steps of at most `time_step`, plus the initial knot.
fn expected_knots(plan: &msg::ContactPlan, time_step: f64) -> usize {
    1 + plan
        .phases
        .iter()
        .map(|p| ((p.duration / time_step) - 1e-6).ceil().max(1.0) as usize)
        .sum::<usize>()
}

#[test]
fn replay_of_every_bag_reproduces_its_trajectories() {
    let mut bags: Vec<PathBuf> = std::fs::read_dir(repo().join("bags"))
        .expect("bags/ exists (scripts/make-bags.sh)")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    bags.sort();
    let names: Vec<String> = bags
        .iter()
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    for scenario in std::fs::read_dir(repo().join("scenarios")).unwrap() {
        let path = scenario.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if path.extension().is_some_and(|e| e == "yaml") && name != "infeasible_slope" {
            assert!(
                names.contains(&name),
                "no bag of scenarios/{name}.yaml in {names:?}"
            );
        }
    }
    let readme = std::fs::read_to_string(repo().join("bags/README.md")).unwrap();
    let mut progress = |_: usize, _: usize| {};
    for bag in &bags {
        let contents = scanned(bag);
        let plans: Vec<(u64, msg::ContactPlan)> = contents.decoded("/centroidal/contact_plan");
        assert_eq!(plans.len(), 1, "{}", bag.display());
        let plan = &plans[0].1;
        let same = replay::replay(bag, &Default::default(), &mut progress).unwrap();
        assert!(same.notes.is_empty(), "{}: {:?}", bag.display(), same.notes);
        assert_eq!(same.jobs.len(), 1, "{}", bag.display());
        let p = &same.jobs[0];
        let recorded = p.recorded.as_ref().expect("the recorded final trajectory");
        assert_eq!(p.replayed.status, recorded.status, "{}", bag.display());
        assert_eq!(p.replayed.status, msg::CentroidalTrajectory::CONVERGED);
        assert_eq!(p.replayed.knots, recorded.knots);
        assert_eq!(p.replayed.knots, expected_knots(plan, 0.02));
        // The solver's tolerance on the CoM step (default 1e-4 m); on the machine that
        // made the bags the replay is bit for bit.
        let difference = p.max_com_difference.unwrap();
        assert!(
            difference <= 1e-4,
            "{}: CoM differs by {difference:.3e} m",
            bag.display()
        );

        let finer = replay::replay(
            bag,
            &replay::ReplayOptions {
                overrides: vec!["time_step=0.01".parse().unwrap()],
                ..Default::default()
            },
            &mut progress,
        )
        .unwrap();
        let q = &finer.jobs[0];
        assert_eq!(q.replayed.status, msg::CentroidalTrajectory::CONVERGED);
        assert_eq!(
            q.replayed.knots,
            expected_knots(plan, 0.01),
            "{}",
            bag.display()
        );
        assert!(q.replayed.knots > recorded.knots);
        // bags/README.md says what the file holds, as the replay reports it.
        let file = bag.file_name().unwrap().to_string_lossy();
        let row = readme
            .lines()
            .find(|l| l.starts_with(&format!("| `{file}` |")))
            .unwrap_or_else(|| panic!("bags/README.md has no row for {file}"));
        let trajectories = contents.count("/centroidal/trajectory");
        assert_eq!(trajectories, recorded.iteration as usize, "{file}");
        let said = format!(
            ", {} knots, {trajectories} iterates ({} messages) |",
            recorded.knots,
            contents.messages.len()
        );
        assert!(
            row.ends_with(&said),
            "bags/README.md: {row}\nthe file: {said}"
        );
        eprintln!(
            "{}: {} knots, dCoM {difference:.1e} m; time_step 0.01: {} knots",
            bag.display(),
            recorded.knots,
            q.replayed.knots
        );
    }
    // The command line agrees (one bag is enough for the CLI's part).
    let out = Command::new(env!("CARGO_BIN_EXE_centroidal"))
        .args([
            "replay",
            "bags/capture_double_support.mcap",
            "--set",
            "time_step=0.01",
        ])
        .current_dir(repo())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(
        stdout.contains("CONV/CONV") && stdout.contains("51/101"),
        "{stdout}"
    );
}

#[test]
fn realtime_replay_drives_a_running_node_at_the_recorded_pace() {
    let domain = domain(3);
    let dir = tmp("realtime");
    // A recording made with the Recorder: a plan, then states 0.05, 0.45 and 0.85 s later
    // (0.8 s into the 1 s plan at the last).
    let scenario = Scenario::load(&scenario_path()).unwrap();
    let input = dir.join("input.mcap");
    let t0 = 1_700_000_400.0;
    let gaps = [0.0, 0.05, 0.45, 0.85];
    // Logged after the states' stamps, as a recorder receives them.
    let base_ns = 1_700_000_400_500_000_000u64;
    let at = |s: f64| MessageTimes {
        log_time: base_ns + (s * 1e9) as u64,
        publish_time: base_ns + (s * 1e9) as u64,
    };
    let recorder = Recorder::start(
        RecorderOptions::new(BagOptions::new(FileNaming::Single(input.clone()))),
        None,
    )
    .unwrap();
    let mut plan = scenario.plan.clone();
    plan.plan_id = "realtime".into();
    assert!(recorder.record(
        "/centroidal/contact_plan",
        schema::CONTACT_PLAN,
        &plan,
        at(gaps[0])
    ));
    let stamps: Vec<msg::Time> = gaps[1..]
        .iter()
        .map(|g| msg::Time::from_seconds(t0 + g - gaps[1]))
        .collect();
    // The later states are where the plan says the CoM is then, so that what remains
    // of the plan is feasible from them (the knots of an offline solve, 0.02 s apart).
    let planned = {
        let planner = Planner::new(
            convert::contact_plan(&scenario.plan).unwrap(),
            convert::centroidal_state(&scenario.state).unwrap(),
            centroidal_session::settings::planner_settings(&scenario).unwrap(),
        )
        .unwrap();
        let result = planner.solve(|_| std::ops::ControlFlow::Continue(()));
        let best = result.best().unwrap();
        convert::trajectory_message(
            &best.trajectory,
            msg::Header::default(),
            "offline",
            best.iteration,
            result.status,
            "",
            0.0,
        )
    };
    for (gap, stamp) in gaps[1..].iter().zip(&stamps) {
        let mut state = stamped_state(&scenario, 0.0);
        state.header.stamp = *stamp;
        let knot = &planned.knots[((gap - gaps[1]) / 0.02).round() as usize];
        state.com = knot.com;
        state.com_velocity = knot.com_velocity;
        state.angular_momentum = knot.angular_momentum;
        assert!(recorder.record(
            "/centroidal/state",
            schema::CENTROIDAL_STATE,
            &state,
            at(*gap)
        ));
    }
    assert_eq!(recorder.close().error, None);

    let output = dir.join("node.mcap");
    let node = NodeProcess::start(
        domain,
        "record-realtime",
        &["--record", output.to_str().unwrap()],
    );
    let log = || node.log();
    let peer = Peer::new(domain);
    // Our reader first: the trajectory topic is latched with depth 1, so a late reader
    // would see only the last trajectory.
    wait_until(
        "the node's trajectory writer matched",
        Duration::from_secs(30),
        &log,
        || peer.reader().get_publisher_count(&peer.client.node) > 0,
    );
    let started = Instant::now();
    let replay = Command::new(env!("CARGO_BIN_EXE_centroidal"))
        .args(["replay", "--realtime", input.to_str().unwrap()])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&replay.stdout);
    let stderr = String::from_utf8_lossy(&replay.stderr);
    assert!(replay.status.success(), "{stdout}\n{stderr}\n{}", log());
    assert!(
        stdout.contains("published 1 plans and 3 states"),
        "{stdout}"
    );
    assert!(
        started.elapsed() >= Duration::from_millis(1200),
        "faster than recorded"
    );

    // Trajectories from the replayed states, the last one always (a state that arrives
    // while the solver is still busy with an earlier one is superseded by the next, so
    // on a loaded machine the middle one may get none; that is the node's rule).
    let mut got: Vec<msg::CentroidalTrajectory> = Vec::new();
    let last = *stamps.last().unwrap();
    wait_until(
        "a trajectory from the last replayed state",
        Duration::from_secs(60),
        &log,
        || {
            while let Ok(Some((t, _))) = peer.reader().take() {
                if t.plan_id == "realtime" {
                    got.push(t);
                }
            }
            got.iter().any(|t| t.header.stamp == last)
        },
    );
    for t in &got {
        assert!(
            stamps.contains(&t.header.stamp),
            "not from a replayed state"
        );
    }
    eprintln!(
        "trajectories from {} of the {} replayed states",
        stamps
            .iter()
            .filter(|s| got.iter().any(|t| t.header.stamp == **s))
            .count(),
        stamps.len()
    );
    for t in &got {
        assert_eq!(
            t.status,
            msg::CentroidalTrajectory::CONVERGED,
            "{}",
            t.message
        );
    }
    let log = node.terminate(Duration::from_secs(15));

    // The node received the inputs at the recorded pace: its receive times keep the gaps.
    let recorded = scanned(&output);
    let received: Vec<u64> = recorded
        .messages
        .iter()
        .filter(|(t, _, _)| t == "/centroidal/state")
        .map(|(_, log_time, _)| *log_time)
        .collect();
    assert_eq!(received.len(), 3, "{log}");
    for (k, pair) in received.windows(2).enumerate() {
        let got = (pair[1] - pair[0]) as f64 * 1e-9;
        let want = gaps[k + 2] - gaps[k + 1];
        assert!(
            (got - want).abs() < 0.15,
            "gap {k}: {got:.3} s, recorded {want:.3} s"
        );
    }
    // The first solve (the plan from the first state) is the offline replay's.
    let offline = replay::replay(&input, &Default::default(), &mut |_, _| {}).unwrap();
    let first = got.iter().find(|t| t.header.stamp == stamps[0]).unwrap();
    let expected = &offline.jobs[0].trajectory;
    assert_eq!(first.knots.len(), expected.knots.len());
    let worst = first
        .knots
        .iter()
        .zip(&expected.knots)
        .map(|(a, b)| {
            (a.com.x - b.com.x)
                .abs()
                .max((a.com.y - b.com.y).abs())
                .max((a.com.z - b.com.z).abs())
        })
        .fold(0.0, f64::max);
    assert!(worst <= 1e-4, "CoM differs by {worst:.3e} m");
}

/// A session with many replans, recorded by the node, then redone offline: every
/// recorded trajectory (the final answer of each solve and its intermediate iterates)
/// comes back with the same iterations, status and knots, the CoM equal to round-off,
/// including replans warm-started from the previous answer and a parameter change
/// mid-session. The same inputs without the trajectories are replanned by the
/// simulation of the node's scheduling: each answer from a recorded state, at most
/// replan_rate per second of log time, with exact dynamics.
#[test]
fn replay_redoes_a_session_with_many_replans() {
    let domain = domain(4);
    let dir = tmp("replans");
    let file = dir.join("replans.mcap");
    let params = params_file(
        &dir,
        "    replan_rate: 10.0\n    publish_iterations: true\n    time_step: 0.05\n",
    );
    let node = NodeProcess::start(
        domain,
        "record-replans",
        &[
            "--record",
            file.to_str().unwrap(),
            "--params-file",
            params.to_str().unwrap(),
        ],
    );
    let log = || node.log();
    let mut scenario = Scenario::load(&scenario_path()).unwrap();
    scenario.plan.phases[0].duration = 4.0;
    scenario.state.com_velocity = msg::Vector3 {
        x: 0.05,
        y: 0.02,
        z: 0.0,
    };
    let peer = Peer::new(domain);
    peer.wait_for_node(&log);
    let t0 = wall_time();
    let first = peer.solve(
        &scenario,
        "many_replans",
        &stamped_state(&scenario, t0),
        &log,
    );
    assert_eq!(
        first.status,
        msg::CentroidalTrajectory::CONVERGED,
        "{}",
        first.message
    );

    // 50 Hz states along the answers (pushed a little each time), for as long as it
    // takes to get 12 replans; halfway a parameter changes.
    let mut latest = first;
    let mut finals = 0;
    let mut changed = false;
    let start = Instant::now();
    let mut k = 0u32;
    while finals < 12 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "{finals} replans:\n{}",
            log()
        );
        k += 1;
        let now = wall_time();
        let at = (now - latest.header.stamp.seconds()).max(0.0);
        let knot = latest
            .knots
            .iter()
            .rfind(|kn| kn.time_from_start.seconds() <= at)
            .unwrap();
        let mut state = stamped_state(&scenario, now);
        state.com = knot.com;
        state.com_velocity = knot.com_velocity;
        state.com_velocity.y += 0.002 * (k as f64 * 0.7).sin();
        state.angular_momentum = knot.angular_momentum;
        let sent = state.header.stamp;
        peer.publish_state(state);
        let take = |finals: &mut i32, latest: &mut msg::CentroidalTrajectory| {
            while let Ok(Some((t, _))) = peer.reader().take() {
                if t.plan_id == "many_replans"
                    && !t
                        .message
                        .starts_with(centroidal_session::job::INTERMEDIATE_ITERATE_MESSAGE)
                {
                    *finals += 1;
                    *latest = t;
                }
            }
        };
        take(&mut finals, &mut latest);
        if finals >= 6 && !changed {
            // The change is made while the solver is idle (the answer to the newest
            // state is in): replay takes the settings in force at a solve's start from
            // the log, where a start is the answer's log time less its solve time, so a
            // change during a solve's set-up would be attributed to it.
            wait_until(
                "the answer to the newest state",
                Duration::from_secs(60),
                &log,
                || {
                    take(&mut finals, &mut latest);
                    latest.header.stamp == sent
                },
            );
            let (ok, reason) = peer.set("weight_com_tracking", ParameterValue::Double(2e-3));
            assert!(ok, "{reason}");
            changed = true;
        }
        // The pace of a 50 Hz state estimator, not a wait for the node.
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(peer);
    let node_log = node.terminate(Duration::from_secs(15));
    assert!(node_log.contains("recording closed"), "{node_log}");

    let report = replay::replay(&file, &Default::default(), &mut |_, _| {}).unwrap();
    assert_eq!(report.mode, replay::ReplayMode::Redo);
    assert!(report.notes.is_empty(), "{:?}", report.notes);
    let recorded: Vec<(u64, msg::CentroidalTrajectory)> =
        scanned(&file).decoded("/centroidal/trajectory");
    let recorded_finals = recorded
        .iter()
        .filter(|(_, t)| {
            !t.message
                .starts_with(centroidal_session::job::INTERMEDIATE_ITERATE_MESSAGE)
        })
        .count();
    assert_eq!(report.jobs.len(), recorded_finals, "every answer redone");
    // What the node sent, checked on its own: each answer starts at the recorded state
    // it is stamped with, with exact dynamics and wrenches in their cones.
    let sent_states: Vec<(u64, msg::CentroidalState)> = scanned(&file).decoded("/centroidal/state");
    let sent_plan = &scanned(&file).decoded::<msg::ContactPlan>("/centroidal/contact_plan")[0].1;
    for (_, t) in recorded.iter().filter(|(_, t)| {
        !t.message
            .starts_with(centroidal_session::job::INTERMEDIATE_ITERATE_MESSAGE)
    }) {
        assert_eq!(
            t.status,
            msg::CentroidalTrajectory::CONVERGED,
            "{}",
            t.message
        );
        let (_, state) = sent_states
            .iter()
            .find(|(_, s)| s.header.stamp == t.header.stamp)
            .expect("an answer stamped with a recorded state");
        assert!(physics::start_error(t, state) < 1e-8);
        assert!(physics::dynamics_residual(t, sent_plan) < 1e-6);
        assert!(physics::cone_violation(t, sent_plan) < 1e-6);
    }
    let replans = report.jobs.iter().filter(|j| j.plan_time > 0.0).count();
    assert!(replans >= 10, "{replans} replans");
    for job in &report.jobs {
        let old = job.recorded.as_ref().unwrap();
        let d = job.max_com_difference.unwrap();
        eprintln!(
            "from {:.3} s: iterations {}/{}, iterates {:?}, dCoM {d:.1e} m",
            job.plan_time, old.iteration, job.replayed.iteration, job.iterates
        );
        assert!(job.reproduces(1e-9), "not reproduced: {job:?}");
        assert_eq!(job.iterates.0, job.iterates.1, "intermediate iterates");
        assert!((job.replayed.cost - old.cost).abs() <= 1e-9 * old.cost.abs().max(1.0));
    }
    let parameters = scanned(&file).parameters;
    assert!(
        parameters
            .iter()
            .any(|p| p["parameter.weight_com_tracking"] == "0.002"),
        "the change is recorded"
    );

    // The inputs alone, as `ros2 bag record` of the input topics would hold them.
    let inputs = dir.join("inputs.mcap");
    let mut bag =
        centroidal_record::BagWriter::create(BagOptions::new(FileNaming::Single(inputs.clone())))
            .unwrap();
    scan::scan(&file, |e| {
        if let Event::Message(m) = e {
            let ty = m.channel.schema.as_ref().unwrap().name.clone();
            if ty == schema::CONTACT_PLAN || ty == schema::CENTROIDAL_STATE {
                bag.write(
                    &m.channel.topic,
                    &ty,
                    &m.data,
                    MessageTimes {
                        log_time: m.log_time,
                        publish_time: m.publish_time,
                    },
                )
                .unwrap();
            }
        }
        Ok(())
    })
    .unwrap();
    bag.finish().unwrap();
    let states: Vec<(u64, msg::CentroidalState)> = scanned(&inputs).decoded("/centroidal/state");
    let plan: msg::ContactPlan = scanned(&inputs)
        .decoded::<msg::ContactPlan>("/centroidal/contact_plan")[0]
        .1
        .clone();
    let simulated = replay::replay(&inputs, &Default::default(), &mut |_, _| {}).unwrap();
    assert_eq!(simulated.mode, replay::ReplayMode::Simulate);
    assert!(simulated.notes.is_empty(), "{:?}", simulated.notes);
    for job in &simulated.jobs {
        eprintln!(
            "simulated: started {} ns, done {} ns, from {:.3} s, {} iterations",
            job.started, job.log_time, job.plan_time, job.replayed.iteration
        );
    }
    // How many solves fit depends on how fast this machine solves now (the simulation
    // times its own solves), so the count is not asserted; what is asserted is that the
    // simulated node never idles when the node would have worked: each solve starts as
    // soon as the solver is free, a newer state has arrived and the rate allows it, from
    // the newest state that has arrived, and the last one is from the newest state.
    assert!(simulated.jobs.len() >= 3, "{} solves", simulated.jobs.len());
    let arrived = |stamp: &msg::Time| {
        states
            .iter()
            .find(|(_, s)| s.header.stamp == *stamp)
            .map(|(t, _)| *t)
            .expect("planned from a recorded state")
    };
    let stamp_ns = |s: &msg::CentroidalState| physics::ns(&s.header.stamp);
    for (j, job) in simulated.jobs.iter().enumerate() {
        let t = &job.trajectory;
        assert_eq!(
            t.status,
            msg::CentroidalTrajectory::CONVERGED,
            "{}",
            t.message
        );
        let (_, state) = states
            .iter()
            .find(|(_, s)| s.header.stamp == t.header.stamp)
            .unwrap();
        assert!(physics::start_error(t, state) < 1e-8);
        assert!(physics::dynamics_residual(t, &plan) < 1e-6);
        assert!(physics::cone_violation(t, &plan) < 1e-6);
        let newest_arrived = states
            .iter()
            .filter(|(at, _)| *at <= job.started)
            .map(|(_, s)| stamp_ns(s))
            .max()
            .unwrap();
        assert_eq!(
            physics::ns(&t.header.stamp),
            newest_arrived,
            "solve {j} not from the newest state that had arrived"
        );
        if j == 0 {
            continue;
        }
        let p = &simulated.jobs[j - 1];
        let p_ns = physics::ns(&p.trajectory.header.stamp);
        let newer = states
            .iter()
            .filter(|(_, s)| stamp_ns(s) > p_ns)
            .map(|(at, _)| *at)
            .min()
            .expect("a newer state");
        // The first solve of a plan is not rate-limited; replans are 1 / replan_rate
        // (0.1 s) apart, plus the 1 us the simulation adds to the due time.
        let rate = if j >= 2 { p.started + 100_000_000 } else { 0 };
        let due = p.log_time.max(newer).max(rate);
        assert!(
            job.started >= due && job.started <= due + 5_000,
            "solve {j} started at {} ns, due at {due} ns",
            job.started
        );
        assert!(arrived(&t.header.stamp) <= job.started);
    }
    let newest = states.iter().map(|(_, s)| stamp_ns(s)).max().unwrap();
    let last = &simulated.jobs.last().unwrap().trajectory;
    assert_eq!(
        physics::ns(&last.header.stamp),
        newest,
        "the newest state planned from"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
