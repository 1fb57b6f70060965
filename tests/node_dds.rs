//! The node end to end over DDS on loopback, as a child process (`centroidal node`):
//!
//! - against an independent DDS implementation (Python `cyclonedds`,
//!   tests/python/dds_peer.py): plan, state, replan, INVALID_PLAN, plan again;
//! - against a ros2-client peer: a SetParameters call (what `ros2 param set` sends)
//!   changes `time_step`, and the next trajectory's knot spacing with it; an invalid
//!   value is refused with the settings' reason.
//!
//! Each test uses its own random ROS_DOMAIN_ID so that concurrent runs do not talk to
//! each other, and ends the node with SIGTERM, expecting a clean exit.

use centroidal_msgs::messages as msg;
use centroidal_session::Scenario;
use ros2_client::ParameterValue;
use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod node_support;
use node_support::{
    planner_client_with, python, random_domain, repo, wait_for_planner, NodeProcess, CYCLONEDDS_URI,
};

/// SIGTERM and a clean exit, saying so in the log.
fn terminate_cleanly(node: NodeProcess) -> String {
    let log = node.terminate(Duration::from_secs(15));
    assert!(
        log.contains("SIGTERM received") && log.contains("shutting down"),
        "{log}"
    );
    log
}

#[test]
fn node_serves_an_independent_cyclone_dds_peer() {
    let domain = random_domain(0);
    let node = NodeProcess::start(domain, "cyclone", &[]);
    let scenario = repo().join("scenarios/capture_double_support.yaml");
    let mut peer = Command::new(python())
        .arg(repo().join("tests/python/dds_peer.py"))
        .arg(&scenario)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("CYCLONEDDS_URI", CYCLONEDDS_URI)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the Python peer starts");
    let limit = Duration::from_secs(180);
    let start = Instant::now();
    let status = loop {
        if let Some(s) = peer.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > limit {
            let _ = peer.kill();
            panic!("the peer did not finish within {limit:?}:\n{}", node.log());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut out = String::new();
    peer.stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    let mut err = String::new();
    peer.stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(
        status.success() && out.contains("PASS"),
        "the peer failed ({status:?}):\n{out}\n{err}\nnode log:\n{}",
        node.log()
    );
    eprintln!("{out}");
    let log = terminate_cleanly(node);
    assert!(log.contains("INVALID_PLAN"), "{log}");
}

fn knot_spacing(t: &msg::CentroidalTrajectory) -> f64 {
    t.knots[1].time_from_start.seconds() - t.knots[0].time_from_start.seconds()
}

#[test]
fn set_parameters_changes_the_next_trajectory_knot_spacing() {
    let domain = random_domain(1);
    let params =
        std::env::temp_dir().join(format!("centroidal-params-{}.yaml", std::process::id()));
    // The parameters file sets the starting time step (0.025 instead of the default).
    std::fs::write(
        &params,
        "centroidal_planner:\n  ros__parameters:\n    time_step: 0.025\n    replan_rate: 0.0\n",
    )
    .unwrap();
    let node = NodeProcess::start(
        domain,
        "params",
        &["--params-file", params.to_str().unwrap()],
    );

    let (client, ()) = planner_client_with(domain, "param_test_peer", None, true, |_| Ok(()));
    wait_for_planner(&client, &node, Duration::from_secs(30));

    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let mut state = scenario.state.clone();
    state.header.stamp = msg::Time {
        sec: 500,
        nanosec: 0,
    };

    // The final answer; the client repeats the state until the first answer, as an
    // estimator would (replan_rate 0: no replans from it).
    let solve = |plan_id: &str| -> msg::CentroidalTrajectory {
        let mut plan = scenario.plan.clone();
        plan.plan_id = plan_id.into();
        let answers = client
            .plan(&plan, &state, Duration::from_secs(60), |_| {})
            .unwrap_or_else(|e| panic!("{e}:\n{}", node.log()));
        answers.into_iter().last().unwrap()
    };

    // Independently of the planner: knot 0 at the state, exact dynamics, cones.
    let check_physics = |t: &msg::CentroidalTrajectory| {
        use node_support::physics::*;
        assert!(start_error(t, &state) < 1e-8, "knot 0 is not the state");
        let r = dynamics_residual(t, &scenario.plan);
        assert!(r < 1e-6, "dynamics residual {r:e}");
        let c = cone_violation(t, &scenario.plan);
        assert!(c < 1e-6, "cone violation {c:e} body weights");
    };

    let first = solve("spacing_from_params_file");
    assert_eq!(
        first.status,
        msg::CentroidalTrajectory::CONVERGED,
        "{}",
        first.message
    );
    assert!(
        (knot_spacing(&first) - 0.025).abs() < 1e-9,
        "{}",
        knot_spacing(&first)
    );
    assert_eq!(first.knots.len(), 41);
    check_physics(&first);

    // SetParameters, as `ros2 param set /centroidal_planner time_step 0.05` sends it.
    let set = |name: &str, value: ParameterValue| -> (bool, String) {
        client
            .set_parameter(name, value, Duration::from_secs(30))
            .unwrap_or_else(|e| panic!("{e}:\n{}", node.log()))
    };
    let (ok, reason) = set("time_step", ParameterValue::Double(-1.0));
    assert!(!ok, "a negative time_step was accepted");
    assert!(reason.contains("time_step"), "{reason}");
    let (ok, reason) = set("integrator", ParameterValue::String("rk4".into()));
    assert!(!ok && reason.contains("exact"), "{reason}");
    let (ok, reason) = set("time_step", ParameterValue::Double(0.05));
    assert!(ok, "time_step 0.05 refused: {reason}");

    let second = solve("spacing_after_set_parameters");
    assert_eq!(
        second.status,
        msg::CentroidalTrajectory::CONVERGED,
        "{}",
        second.message
    );
    assert!(
        (knot_spacing(&second) - 0.05).abs() < 1e-9,
        "{}",
        knot_spacing(&second)
    );
    assert_eq!(second.knots.len(), 21);
    check_physics(&second);

    drop(client);
    terminate_cleanly(node);
    let _ = std::fs::remove_file(params);
}

/// `centroidal demo`: the node in process and its peer, the ros crate's PlannerClient
/// (discovery, plan and state out, iterates and the answer in): CONVERGED, with its
/// iterates before it, and the session recorded.
#[test]
fn the_demo_plans_through_the_planner_client() {
    let domain = random_domain(2);
    let dir = std::env::temp_dir().join(format!("centroidal-demo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bag = dir.join("demo.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_centroidal"))
        .args(["demo", "--record"])
        .arg(&bag)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("status: CONVERGED"), "{stdout}");
    let received: usize = stdout
        .lines()
        .find_map(|l| l.strip_prefix("received "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{stdout}"));
    // The demo publishes its iterates: more than the answer came over DDS.
    assert!(received >= 2, "{stdout}");
    assert!(bag.exists() && std::fs::metadata(&bag).unwrap().len() > 0);
    let _ = std::fs::remove_dir_all(&dir);
}
