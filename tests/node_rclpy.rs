//! The node's own users: rclpy robot stacks. ROS 2 Jazzy's rclpy with its default
//! middleware (rmw_fastrtps_cpp, Fast DDS 2.14) from PyPI's ros-jazzy-* wheels, and
//! centroidal_msgs built from msg/ for it with cmake and make (scripts/rclpy-env.sh),
//! against `centroidal node` on loopback (tests/python/rclpy_peer.py):
//!
//! - examples/rclpy_planner_client.py gets CONVERGED, then exits 0 without a traceback
//!   on SIGTERM and on Ctrl-C (SIGINT);
//! - every shipped scenario's plan and state from rclpy come back as a trajectory equal
//!   to the planner's in-process answer field by field, physics-checked (dynamics
//!   residual, cones, initial state, rest), with the CoM path and markers equal to what
//!   the trajectory gives, through VOLATILE and TRANSIENT_LOCAL subscriptions; late
//!   TRANSIENT_LOCAL subscriptions get the last of each;
//! - the node started after the rclpy process has published: the latched plan is
//!   answered all the same;
//! - parameters listed, got, set and refused through rclpy's AsyncParameterClient; the
//!   node, its topics' types and its endpoints' QoS as rclpy's graph API reports them.
//!
//! If the rclpy stack cannot be installed, scripts/rclpy-env.sh fails and so does every
//! test here. No timing is asserted; scripts/rclpy-latency.sh measures first-plan and
//! first-service latency.

mod node_support;

use centroidal_core::solve::Planner;
use centroidal_msgs::messages as msg;
use centroidal_ros::visualization::{self, MarkerArray, Path as ComPath};
use centroidal_session::{convert, Scenario};
use node_support::*;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The interpreter of the pip ROS 2 venv: `$CENTROIDAL_RCLPY_PYTHON` (scripts/test.sh)
/// or what scripts/rclpy-env.sh installs and prints.
fn rclpy_python() -> PathBuf {
    installed_path("CENTROIDAL_RCLPY_PYTHON", "scripts/rclpy-env.sh")
}

fn rclpy_command(domain: u16, script: &Path) -> Command {
    let mut command = Command::new(rclpy_python());
    command
        .arg(script)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("RMW_IMPLEMENTATION")
        .env("PYTHONUNBUFFERED", "1");
    command
}

fn peer_script() -> PathBuf {
    repo().join("tests/python/rclpy_peer.py")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("centroidal-rclpy-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The example client: CONVERGED printed, then `signal`, then exit 0 with no traceback.
fn example_until_converged_then(domain: u16, node: &NodeProcess, signal: libc::c_int) {
    let mut child = rclpy_command(domain, &repo().join("examples/rclpy_planner_client.py"))
        .arg(repo().join("scenarios/capture_double_support.yaml"))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the example starts");
    let stdout = child.stdout.take().unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut stderr, &mut s);
        s
    });
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let start = Instant::now();
    let mut out = String::new();
    loop {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(line) => {
                out.push_str(&line);
                out.push('\n');
                if line.contains("CONVERGED") && line.contains("'capture_double_support'") {
                    break;
                }
            }
            Err(_) => {
                if start.elapsed() > Duration::from_secs(60) {
                    let _ = child.kill();
                    panic!(
                        "no CONVERGED from the example within 60 s:\n{out}\n{}\nnode log:\n{}",
                        err.join().unwrap(),
                        node.log()
                    );
                }
            }
        }
    }
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, signal) }, 0);
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(15) {
            let _ = child.kill();
            panic!("the example did not exit within 15 s of signal {signal}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let err = err.join().unwrap();
    assert!(
        status.success() && !err.contains("Traceback") && !err.contains("Exception"),
        "signal {signal}: the example exited with {status:?}:\n{out}\n{err}"
    );
}

#[test]
fn rclpy_example_converges_then_exits_cleanly_on_sigterm_and_ctrl_c() {
    let domain = random_domain(0);
    let node = NodeProcess::start(domain, "rclpy-example", &[]);
    example_until_converged_then(domain, &node, libc::SIGTERM);
    example_until_converged_then(domain, &node, libc::SIGINT);
    node.terminate(Duration::from_secs(15));
}

fn load_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn typed<T: serde::de::DeserializeOwned>(v: &Value, what: &str) -> T {
    serde_json::from_value(v.clone()).unwrap_or_else(|e| panic!("{what} as rclpy gave it: {e}"))
}

/// Every difference between two JSON values, numbers compared to `tol` (absolute plus
/// relative), keys in `skip` ignored at any depth.
fn differences(a: &Value, b: &Value, tol: f64, skip: &[&str], at: &str, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            if (x - y).abs() > tol * (1.0 + x.abs().max(y.abs())) {
                out.push(format!("{at}: {x} != {y}"));
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            if x.len() != y.len() {
                out.push(format!("{at}: {} elements != {}", x.len(), y.len()));
            } else {
                for (i, (p, q)) in x.iter().zip(y).enumerate() {
                    differences(p, q, tol, skip, &format!("{at}[{i}]"), out);
                }
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            for key in x.keys().chain(y.keys().filter(|k| !x.contains_key(*k))) {
                if skip.contains(&key.as_str()) {
                    continue;
                }
                match (x.get(key), y.get(key)) {
                    (Some(p), Some(q)) => differences(p, q, tol, skip, &format!("{at}.{key}"), out),
                    _ => out.push(format!("{at}.{key}: only on one side")),
                }
            }
        }
        _ if a != b => out.push(format!("{at}: {a} != {b}")),
        _ => {}
    }
}

fn assert_same(what: &str, got: &Value, want: &Value, tol: f64, skip: &[&str]) {
    let mut diff = Vec::new();
    differences(got, want, tol, skip, what, &mut diff);
    assert!(
        diff.is_empty(),
        "{what}: {} differences, the first: {:#?}",
        diff.len(),
        &diff[..diff.len().min(10)]
    );
}

/// Checks what rclpy received for one scenario (OUT/<stem>.json of `rclpy_peer.py
/// plans`); returns the trajectory.
fn check_scenario(file: &Path, scenario_path: &Path) -> msg::CentroidalTrajectory {
    let stem = scenario_path.file_stem().unwrap().to_str().unwrap();
    let got = load_json(file);
    let traj: msg::CentroidalTrajectory = typed(&got["trajectory"], "the trajectory");
    let t0: msg::Time = typed(&got["plan_stamp"], "the plan stamp");
    let state: msg::CentroidalState = typed(&got["state"], "the state");

    // What the planner answers in process for the same plan and state.
    let scenario = Scenario::load(scenario_path).unwrap();
    let mut plan_msg = scenario.plan.clone();
    plan_msg.plan_id = stem.into();
    let plan = convert::contact_plan(&plan_msg).unwrap();
    let planner = Planner::new(
        plan.clone(),
        convert::centroidal_state(&state).unwrap(),
        centroidal_session::settings::planner_settings(&scenario).unwrap(),
    )
    .unwrap();
    let result = planner.solve(|_| std::ops::ControlFlow::Continue(()));
    let header = msg::Header {
        stamp: t0,
        frame_id: "world".into(),
    };
    let want = match result.best() {
        Some(best) => convert::trajectory_message(
            &best.trajectory,
            header,
            stem,
            best.iteration,
            result.status,
            &result.message,
            0.0,
        ),
        None => {
            convert::empty_trajectory_message(header, stem, result.status, &result.message, 0.0)
        }
    };
    assert_same(
        &format!("{stem}: trajectory"),
        &got["trajectory"],
        &serde_json::to_value(&want).unwrap(),
        1e-9,
        &["solve_time"],
    );
    assert!(
        traj.solve_time > 0.0,
        "{stem}: solve_time {}",
        traj.solve_time
    );

    if traj.status == msg::CentroidalTrajectory::INFEASIBLE {
        assert!(stem.starts_with("infeasible"), "{stem}: {}", traj.message);
        assert!(
            traj.knots.is_empty() && traj.message.contains("conflict"),
            "{}",
            traj.message
        );
    } else {
        use node_support::physics::*;
        assert_eq!(
            traj.status,
            msg::CentroidalTrajectory::CONVERGED,
            "{stem}: {}",
            traj.message
        );
        assert_eq!(traj.header.stamp, t0, "{stem}: knot 0 is not at T0");
        let e = start_error(&traj, &state);
        assert!(e < 1e-8, "{stem}: knot 0 is {e:e} from the state sent");
        let r = dynamics_residual(&traj, &plan_msg);
        assert!(r < 1e-6, "{stem}: dynamics residual {r:e}");
        let c = cone_violation(&traj, &plan_msg);
        assert!(c < 1e-6, "{stem}: cone violation {c:e} body weights");
        if plan_msg.final_condition == msg::ContactPlan::FINAL_AT_REST {
            let v = final_speed(&traj);
            assert!(v < 1e-6, "{stem}: final speed {v:e} m/s");
        }
    }

    // The path and markers, as both subscriptions got them, are what the trajectory gives.
    let path = serde_json::to_value(visualization::com_path(&traj)).unwrap();
    let markers = serde_json::to_value(visualization::markers(&traj, Some(&plan), 0.0)).unwrap();
    for kind in ["volatile", "latched"] {
        let _: ComPath = typed(&got[format!("path_{kind}")], "the path");
        let _: MarkerArray = typed(&got[format!("markers_{kind}")], "the markers");
        assert_same(
            &format!("{stem}: com_path ({kind})"),
            &got[format!("path_{kind}")],
            &path,
            1e-12,
            &[],
        );
        assert_same(
            &format!("{stem}: markers ({kind})"),
            &got[format!("markers_{kind}")],
            &markers,
            1e-12,
            &[],
        );
    }
    traj
}

fn run_plans(domain: u16, out: &Path, scenarios: &[PathBuf], node: &NodeProcess) -> String {
    let mut command = rclpy_command(domain, &peer_script());
    command.arg("plans").arg(out).args(scenarios);
    let (status, stdout, stderr) = run_to_completion(command, Duration::from_secs(300));
    assert!(
        status.is_some_and(|s| s.success()) && stdout.contains("PASS"),
        "rclpy_peer.py plans: {status:?}\n{stdout}\n{stderr}\nnode log:\n{}",
        node.log()
    );
    stdout
}

fn shipped_scenarios() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(repo().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    v.sort();
    v
}

#[test]
fn rclpy_plans_every_shipped_scenario_with_path_markers_and_late_joiners() {
    let domain = random_domain(1);
    let node = NodeProcess::start(domain, "rclpy-plans", &[]);
    let out = scratch("plans");
    let scenarios = shipped_scenarios();
    assert!(scenarios.len() >= 9, "{scenarios:?}");
    let stdout = run_plans(domain, &out, &scenarios, &node);
    eprintln!("{stdout}");
    let mut last = None;
    for s in &scenarios {
        let stem = s.file_stem().unwrap().to_str().unwrap();
        last = Some(check_scenario(&out.join(format!("{stem}.json")), s));
    }
    assert!(scenarios
        .iter()
        .any(|s| s.to_string_lossy().contains("infeasible")));

    // Late TRANSIENT_LOCAL subscribers get the last trajectory, path and markers: the
    // last sample each received in 2 s. (RustDDS sends a late joiner every sample its
    // writer still holds, and it trims a writer's history to the depth only every 4 s
    // (CACHE_CLEAN_PERIOD), so older ones may come first: counted, not failed.)
    let last = last.unwrap();
    let late = load_json(&out.join("late.json"));
    let latest = |key: &str| -> Value {
        let all = late[key].as_array().unwrap();
        eprintln!("late {key}: {} samples", all.len());
        all.last()
            .unwrap_or_else(|| panic!("no late {key}"))
            .clone()
    };
    assert_same(
        "late trajectory",
        &latest("trajectory"),
        &serde_json::to_value(&last).unwrap(),
        0.0,
        &[],
    );
    assert_same(
        "late com_path",
        &latest("path"),
        &serde_json::to_value(visualization::com_path(&last)).unwrap(),
        1e-12,
        &[],
    );
    let markers: MarkerArray = typed(&latest("markers"), "the late markers");
    assert!(
        markers.markers.len() > 1
            && markers
                .markers
                .iter()
                .all(|m| m.header.stamp == last.header.stamp),
        "late markers are not those of '{}'",
        last.plan_id
    );
    node.terminate(Duration::from_secs(15));
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn node_started_after_rclpy_answers_its_latched_plan() {
    let domain = random_domain(2);
    let out = scratch("late-node");
    let scenario = repo().join("scenarios/capture_double_support.yaml");
    let mut command = rclpy_command(domain, &peer_script());
    command.arg("plans").arg(&out).arg(&scenario);
    let peer = std::thread::spawn(move || run_to_completion(command, Duration::from_secs(180)));
    // The rclpy endpoints exist (and the plan goes out right after) before the node does.
    let start = Instant::now();
    while !out.join("ready").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "rclpy_peer.py not ready"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(1));
    let node = NodeProcess::start(domain, "rclpy-late-node", &[]);
    let (status, stdout, stderr) = peer.join().unwrap();
    assert!(
        status.is_some_and(|s| s.success()) && stdout.contains("PASS"),
        "rclpy_peer.py plans: {status:?}\n{stdout}\n{stderr}\nnode log:\n{}",
        node.log()
    );
    check_scenario(&out.join("capture_double_support.json"), &scenario);
    node.terminate(Duration::from_secs(15));
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn rclpy_parameter_client_and_graph_see_the_node() {
    let domain = random_domain(3);
    let node = NodeProcess::start(domain, "rclpy-params", &[]);
    let mut command = rclpy_command(domain, &peer_script());
    command.arg("params");
    let (status, stdout, stderr) = run_to_completion(command, Duration::from_secs(120));
    assert!(
        status.is_some_and(|s| s.success()),
        "rclpy_peer.py params: {status:?}\n{stdout}\n{stderr}\nnode log:\n{}",
        node.log()
    );
    let got: Value = serde_json::from_str(stdout.lines().last().unwrap_or("")).unwrap();
    eprintln!("{got}");

    // list: every parameter the node declares, use_sim_time included.
    let defaults =
        centroidal_ros::params::declarations(&centroidal_session::NodeSettings::default());
    let mut want: Vec<String> = defaults.iter().map(|(n, _)| n.clone()).collect();
    if !want.iter().any(|n| n == "use_sim_time") {
        want.push("use_sim_time".into());
    }
    want.sort();
    let listed: Vec<String> = typed(&got["list"], "the parameter list");
    assert_eq!(listed, want);
    // get: the defaults.
    assert_eq!(got["get"], serde_json::json!([0.02, "exact", 30]));
    // set: one accepted, four refused with the node's reasons; the accepted one holds.
    let set = got["set"].as_array().unwrap();
    let result = |i: usize| (set[i][2].as_bool().unwrap(), set[i][3].as_str().unwrap());
    assert_eq!(result(0), (true, ""), "time_step 0.025");
    assert!(
        !result(1).0 && result(1).1.contains("time_step"),
        "{:?}",
        result(1)
    );
    assert!(
        !result(2).0 && result(2).1.contains("exact"),
        "{:?}",
        result(2)
    );
    assert!(
        !result(3).0 && result(3).1.contains("undeclared"),
        "{:?}",
        result(3)
    );
    assert!(
        !result(4).0 && result(4).1.contains("type"),
        "{:?}",
        result(4)
    );
    assert_eq!(got["time_step_after"], 0.025);

    // The graph.
    let nodes: Vec<String> = typed(&got["nodes"], "the node names");
    assert!(
        nodes.contains(&"/centroidal_planner".to_string()),
        "{nodes:?}"
    );
    let types = [
        (
            "/centroidal/contact_plan",
            "centroidal_msgs/msg/ContactPlan",
        ),
        ("/centroidal/state", "centroidal_msgs/msg/CentroidalState"),
        (
            "/centroidal/trajectory",
            "centroidal_msgs/msg/CentroidalTrajectory",
        ),
        ("/centroidal/com_path", "nav_msgs/msg/Path"),
        ("/centroidal/markers", "visualization_msgs/msg/MarkerArray"),
    ];
    for (topic, ty) in types {
        assert_eq!(got["topics"][topic], serde_json::json!([ty]), "{topic}");
    }
    let endpoint = |kind: &str, topic: &str| -> (String, String, String) {
        let list = got[kind][topic].as_array().unwrap();
        let e = list
            .iter()
            .find(|e| e["node"] == "centroidal_planner")
            .unwrap_or_else(|| panic!("no {kind} of the node on {topic}: {list:?}"));
        let s = |k: &str| e[k].as_str().unwrap().to_string();
        (s("type"), s("reliability"), s("durability"))
    };
    for topic in [
        "/centroidal/trajectory",
        "/centroidal/com_path",
        "/centroidal/markers",
    ] {
        let (ty, reliability, durability) = endpoint("publishers", topic);
        assert_eq!(got["topics"][topic][0].as_str().unwrap(), ty);
        assert_eq!(
            (reliability.as_str(), durability.as_str()),
            ("RELIABLE", "TRANSIENT_LOCAL"),
            "{topic}"
        );
    }
    let (_, reliability, durability) = endpoint("subscriptions", "/centroidal/contact_plan");
    assert_eq!(
        (reliability.as_str(), durability.as_str()),
        ("RELIABLE", "TRANSIENT_LOCAL")
    );
    let (_, reliability, durability) = endpoint("subscriptions", "/centroidal/state");
    assert_eq!(
        (reliability.as_str(), durability.as_str()),
        ("BEST_EFFORT", "VOLATILE")
    );
    node.terminate(Duration::from_secs(15));
}

#[test]
fn demo_delivers_to_an_rclpy_subscriber_already_up() {
    let domain = random_domain(4);
    let out = scratch("demo");
    let mut command = rclpy_command(domain, &peer_script());
    command.arg("listen").arg(&out).arg("10");
    let listener = std::thread::spawn(move || run_to_completion(command, Duration::from_secs(60)));
    let start = Instant::now();
    while !out.join("ready").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "listener not ready"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(1));
    let demo = Command::new(env!("CARGO_BIN_EXE_centroidal"))
        .arg("demo")
        .env("ROS_DOMAIN_ID", domain.to_string())
        .output()
        .expect("the demo runs");
    assert!(
        demo.status.success(),
        "{}",
        String::from_utf8_lossy(&demo.stderr)
    );
    let (status, stdout, stderr) = listener.join().unwrap();
    assert!(
        status.is_some_and(|s| s.success()),
        "listener: {status:?}\n{stdout}\n{stderr}"
    );
    let got: Vec<msg::CentroidalTrajectory> =
        typed(&load_json(&out.join("listened.json")), "the trajectories");
    // The demo's default is the wall run; its answer (its last trajectory) reached
    // rclpy. Another test's node may share the random domain, so only the wall run's
    // trajectories count.
    let last = got
        .iter()
        .rfind(|t| t.plan_id == "wall_run")
        .unwrap_or_else(|| {
            panic!(
                "the demo delivered nothing to rclpy:\n{}",
                String::from_utf8_lossy(&demo.stdout)
            )
        });
    assert_eq!(last.plan_id, "wall_run");
    assert_eq!(
        last.status,
        msg::CentroidalTrajectory::CONVERGED,
        "{}",
        last.message
    );
    let scenario = Scenario::load(&repo().join("scenarios/wall_run.yaml")).unwrap();
    use node_support::physics::*;
    let e = start_error(last, &scenario.state);
    assert!(e < 1e-8, "knot 0 is {e:e} from the scenario's state");
    let r = dynamics_residual(last, &scenario.plan);
    assert!(r < 1e-6, "dynamics residual {r:e}");
    let c = cone_violation(last, &scenario.plan);
    assert!(c < 1e-6, "cone violation {c:e}");
    let _ = std::fs::remove_dir_all(out);
}

/// A freshly started rclpy process's first plan and first service request, timed by
/// tests/python/rclpy_peer.py. Generous bounds: with RustDDS's preemptive ACKNACK of
/// base 1, Fast DDS left such a first sample to its next periodic heartbeat, 3 s; with
/// the patch (vendor/README.md) they take 1-120 ms here (scripts/rclpy-latency.sh
/// measures them). 1.5 s is far from both.
#[test]
fn fresh_rclpy_process_first_plan_and_service_answered_within_1_5_s() {
    let domain = random_domain(5);
    let node = NodeProcess::start(domain, "rclpy-latency", &[]);
    std::thread::sleep(Duration::from_millis(500));
    let scenario = repo().join("scenarios/capture_double_support.yaml");
    for round in 0..3 {
        for (mode, key) in [
            ("latency-plan", "first_plan_s"),
            ("latency-service", "first_service_s"),
        ] {
            let mut command = rclpy_command(domain, &peer_script());
            command.arg(mode);
            if mode == "latency-plan" {
                command.arg(&scenario);
            }
            let (status, stdout, stderr) = run_to_completion(command, Duration::from_secs(60));
            assert!(
                status.is_some_and(|s| s.success()),
                "{mode}: {status:?}\n{stdout}\n{stderr}\nnode log:\n{}",
                node.log()
            );
            let got: Value = serde_json::from_str(stdout.lines().last().unwrap_or("")).unwrap();
            let seconds = got[key].as_f64().unwrap();
            eprintln!("round {round}: {key} = {seconds:.3} s");
            assert!(seconds < 1.5, "{mode}: {key} = {seconds:.3} s\n{got}");
        }
    }
    node.terminate(Duration::from_secs(15));
}
