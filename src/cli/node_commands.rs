//! `centroidal node` (the ROS 2 node) and `centroidal demo` (the node and a peer in one
//! process, over DDS on this machine, with no ROS install needed).

use super::{EXIT_BAD_INPUT, EXIT_NO_PLAN, EXIT_OK};
use centroidal_core::model;
use centroidal_core::solve::{self, Iterate, PlanResult, PlanStatus, Trajectory};
use centroidal_msgs::messages as msg;
use centroidal_ros::client::PlannerClient;
use centroidal_ros::node::{NodeConfig, PlannerNode, ShutdownHandle};
use centroidal_ros::params::{self, NodeSettings};
use centroidal_ros::visualization::active_at;
use centroidal_ros::{self as ros};
use centroidal_session::{convert, Scenario};
use std::path::Path;
use std::time::Duration;

/// The scenario the demo plays when none is given.
pub const DEMO_SCENARIO: &str = include_str!("../../scenarios/wall_run.yaml");
/// How long the demo waits for the final trajectory.
const DEMO_TIMEOUT: Duration = Duration::from_secs(120);

/// Stops the node on SIGINT and SIGTERM: a thread waits for the signals and wakes the
/// node's loop, which then shuts down in order.
fn stop_on_signals(handle: ShutdownHandle) -> Result<(), String> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])
        .map_err(|e| format!("cannot install signal handlers: {e}"))?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            if let Some(signal) = signals.forever().next() {
                eprintln!(
                    "[INFO] [{}] {} received",
                    ros::NODE_NAME,
                    if signal == SIGINT {
                        "SIGINT"
                    } else {
                        "SIGTERM"
                    }
                );
                handle.request();
            }
        })
        .map_err(|e| format!("cannot start the signal thread: {e}"))?;
    Ok(())
}

fn node_config(
    namespace: &str,
    params_file: Option<&Path>,
    remaps: &[ros::Remap],
    enclave: Option<&str>,
) -> Result<NodeConfig, String> {
    let namespace = if namespace.is_empty() { "/" } else { namespace };
    if !namespace.starts_with('/') {
        return Err(format!("--namespace {namespace:?}: must start with '/'"));
    }
    let fully_qualified = if namespace == "/" {
        format!("/{}", ros::NODE_NAME)
    } else {
        format!("{}/{}", namespace.trim_end_matches('/'), ros::NODE_NAME)
    };
    let mut settings = NodeSettings::default();
    if let Some(p) = params_file {
        params::apply_params_file(p, &fully_qualified, &mut settings)?;
    }
    let trimmed = namespace.trim_end_matches('/');
    Ok(NodeConfig {
        namespace: if trimmed.is_empty() {
            "/".into()
        } else {
            trimmed.into()
        },
        domain_id: ros::domain_id_from_env()?,
        settings,
        remaps: remaps.to_vec(),
        enclave: enclave.map(str::to_string),
    })
}

/// Help text for the `--remap` option of `centroidal node`.
pub const REMAP_HELP: &str = "Rename one of the node's topics, FROM:=TO with absolute names, e.g. \
--remap /centroidal/state:=/robot/centroidal_state (repeatable; the last one for a name wins). \
Topics: /centroidal/contact_plan, /centroidal/state, /centroidal/trajectory, \
/centroidal/com_path, /centroidal/markers";

/// `centroidal node ... [--remap FROM:=TO]... [--record FILE]`.
pub fn node_with_options(
    namespace: &str,
    params_file: Option<&Path>,
    remaps: &[ros::Remap],
    record: Option<&Path>,
    enclave: Option<&str>,
) -> i32 {
    let mut config = match node_config(namespace, params_file, remaps, enclave) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_INPUT;
        }
    };
    // The command line wins over the parameters file.
    if let Some(file) = record {
        config.settings.record_path = file.display().to_string();
    }
    let node = match PlannerNode::new(config) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_NO_PLAN;
        }
    };
    if let Err(e) = stop_on_signals(node.shutdown_handle()) {
        eprintln!("error: {e}");
        return EXIT_NO_PLAN;
    }
    match node.run() {
        Ok(()) => EXIT_OK,
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_NO_PLAN
        }
    }
}

/// The node's settings for a scenario: its `solver:` mapping, and every iterate
/// published so that the demo shows the sequence arriving.
fn demo_settings(scenario: &Scenario) -> Result<NodeSettings, String> {
    // No replans: the demo's peer repeats its one state until the node answers.
    let mut settings = NodeSettings::from_scenario(scenario, &[])?;
    settings.publish_iterations = true;
    settings.replan_rate = 0.0;
    Ok(settings)
}

/// Rebuilds the planner's trajectory from a received message (L2 = L + m r x rdot).
fn trajectory_from_message(plan: &model::ContactPlan, m: &msg::CentroidalTrajectory) -> Trajectory {
    let com: Vec<nalgebra::Vector3<f64>> =
        m.knots.iter().map(|k| convert::point_of(&k.com)).collect();
    let com_velocity: Vec<nalgebra::Vector3<f64>> = m
        .knots
        .iter()
        .map(|k| convert::vector_of(&k.com_velocity))
        .collect();
    let angular_momentum: Vec<nalgebra::Vector3<f64>> = m
        .knots
        .iter()
        .map(|k| convert::vector_of(&k.angular_momentum))
        .collect();
    let angular_momentum_origin = (0..m.knots.len())
        .map(|j| angular_momentum[j] + plan.mass * com[j].cross(&com_velocity[j]))
        .collect();
    Trajectory {
        times: m
            .knots
            .iter()
            .map(|k| k.time_from_start.seconds())
            .collect(),
        com,
        com_velocity,
        angular_momentum_origin,
        angular_momentum,
        contact_names: m.contact_names.clone(),
        wrenches: m
            .knots
            .iter()
            .map(|k| {
                k.wrenches
                    .iter()
                    .map(|w| solve::trajectory::Wrench {
                        force: convert::vector_of(&w.force),
                        torque: convert::vector_of(&w.torque),
                    })
                    .collect()
            })
            .collect(),
        angular_momentum_cost: m.angular_momentum_cost,
    }
}

/// `centroidal demo [--scenario FILE] [--plot DIR] [--record FILE]`: with `--record`
/// the node records the session (what it receives and publishes) to FILE.
pub fn demo_with_record(
    scenario_path: Option<&Path>,
    plot: Option<&Path>,
    record: Option<&Path>,
    enclave: Option<&str>,
    peer_enclave: &str,
) -> i32 {
    match run_demo(scenario_path, plot, record, enclave, peer_enclave) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_BAD_INPUT
        }
    }
}

/// How long the demo keeps its node up after the answer (docs/cli.md, `demo`).
const DEMO_LINGER: std::time::Duration = std::time::Duration::from_secs(1);

fn run_demo(
    scenario_path: Option<&Path>,
    plot: Option<&Path>,
    record: Option<&Path>,
    enclave: Option<&str>,
    peer_enclave: &str,
) -> Result<i32, String> {
    let (scenario, source) = match scenario_path {
        Some(p) => (
            Scenario::load(p).map_err(|e| e.to_string())?,
            p.display().to_string(),
        ),
        None => (
            Scenario::parse(DEMO_SCENARIO).map_err(|e| e.to_string())?,
            "the built-in scenario".to_string(),
        ),
    };
    let (plan_model, state_model) = scenario
        .validate()
        .map_err(|e| format!("INVALID_PLAN: {e}"))?;
    if scenario.gravity.is_some() {
        eprintln!(
            "warning: the node plans with standard gravity; the scenario's gravity is ignored"
        );
    }
    let mut settings = demo_settings(&scenario)?;
    if let Some(file) = record {
        settings.record_path = file.display().to_string();
    }
    let domain_id = ros::domain_id_from_env()?;
    println!(
        "demo: plan '{}' from {source}, ROS domain {domain_id}",
        scenario.plan.plan_id
    );

    // The node, in this process, on its own thread.
    let config = NodeConfig {
        domain_id,
        settings: settings.clone(),
        enclave: enclave.map(str::to_string),
        ..Default::default()
    };
    let (handle_tx, handle_rx) = std::sync::mpsc::channel();
    let node_thread = std::thread::spawn(move || -> Result<(), String> {
        let node = PlannerNode::new(config)?;
        let _ = handle_tx.send(node.shutdown_handle());
        node.run()
    });
    let Ok(shutdown) = handle_rx.recv() else {
        let e = node_thread
            .join()
            .unwrap_or_else(|_| Err("the node panicked".into()))
            .err()
            .unwrap_or_default();
        return Err(format!("the node did not start: {e}"));
    };
    let outcome = demo_peer(&scenario, domain_id, peer_enclave);
    if outcome.is_ok() {
        // Subscribers already on the domain (an rclpy viewer, `ros2 topic echo`) match
        // the node's writers only once discovery has run its course, which the
        // interior point's answer (tens of ms) can beat; the trajectory topic is
        // transient local, so they get the answer if the node is still up then.
        std::thread::sleep(DEMO_LINGER);
    }
    shutdown.request();
    let node_result = node_thread
        .join()
        .unwrap_or_else(|_| Err("the node panicked".into()));
    let received = outcome?;
    node_result?;
    if let Some(file) = record {
        // The node says so in every trajectory once recording has stopped.
        if let Some(last) = received.last() {
            if let Some(at) = last.message.find("recording stopped") {
                return Err(format!("{}: {}", file.display(), &last.message[at..]));
            }
        }
        // The node finished the file when it stopped.
        println!("recorded the session to {}", file.display());
    }

    let last = received.last().ok_or("no trajectory received")?;
    let status = match last.status {
        0 => PlanStatus::Converged,
        1 => PlanStatus::IterationLimit,
        2 => PlanStatus::Infeasible,
        3 => PlanStatus::InvalidPlan,
        _ => PlanStatus::SolverError,
    };
    println!("received {} trajectories over DDS", received.len());
    println!("status: {}", status.name());
    if !last.message.is_empty() {
        println!("message: {}", last.message);
    }
    println!("iterations: {}", last.iteration);
    println!("angular momentum cost: {:.6e}", last.angular_momentum_cost);
    println!("solve time: {:.1} ms", last.solve_time * 1e3);
    println!(
        "knots: {} over {:.3} s",
        last.knots.len(),
        last.knots
            .last()
            .map_or(0.0, |k| k.time_from_start.seconds())
    );

    // Check what came over the wire against the physics, independently of the node.
    let iterates: Vec<Iterate> = received
        .iter()
        .filter(|m| !m.knots.is_empty())
        .map(|m| {
            let trajectory = trajectory_from_message(&plan_model, m);
            let times = trajectory.times.clone();
            let verification = solve::verify(
                &plan_model,
                &state_model,
                settings.planner.integrator,
                &|j| active_at(&plan_model, &times, j),
                &trajectory,
            );
            Iterate {
                iteration: m.iteration,
                trajectory,
                step: f64::NAN,
                converged: m.status == msg::CentroidalTrajectory::CONVERGED,
                build_time: 0.0,
                qp_time: 0.0,
                qp_iterations: 0,
                qp_status: String::new(),
                verification,
            }
        })
        .collect();
    if let Some(best) = iterates.last() {
        let v = &best.verification;
        println!(
            "verification of the received trajectory: dynamics {:.1e}, cones {:.1e}, boundary {:.1e}, CoM box {:.1e} (scaled)",
            v.dynamics_residual, v.cone_violation, v.boundary_error, v.com_box_violation
        );
    }
    if let Some(dir) = plot {
        let result = PlanResult {
            status,
            message: last.message.clone(),
            best: iterates.last().cloned(),
            iterates,
            history: Vec::new(),
            size: Default::default(),
            transcription_time: 0.0,
            solve_time: last.solve_time,
            // What the node did is not in its messages.
            method: centroidal_core::model::Method::Sequence,
            newton_steps: 0,
            qp_count: 0,
            multipliers: None,
        };
        match super::plot::write_plots(dir, &plan_model, &result) {
            Ok(files) => {
                for f in files {
                    println!("wrote {}", f.display());
                }
            }
            Err(e) => return Err(format!("cannot write plots to {}: {e}", dir.display())),
        }
    }
    Ok(match status {
        PlanStatus::Converged | PlanStatus::IterationLimit => EXIT_OK,
        PlanStatus::InvalidPlan => EXIT_BAD_INPUT,
        _ => EXIT_NO_PLAN,
    })
}

/// The peer: a [`PlannerClient`] that publishes the plan and the state and collects
/// the trajectories of this plan until the final one.
fn demo_peer(
    scenario: &Scenario,
    domain_id: u16,
    enclave: &str,
) -> Result<Vec<msg::CentroidalTrajectory>, String> {
    // SROS2: the peer's own enclave when security is on (docs/topics.md).
    let (options, _) = ros::security::context_options_from_env(
        domain_id,
        Some(enclave),
        &ros::Logger::stderr_only(),
    )
    .map_err(|e| format!("demo peer: {e}"))?;
    let client = PlannerClient::from_context_options(
        options,
        "centroidal_demo",
        centroidal_ros::client::ClientOptions::default(),
    )
    .map_err(|e| e.to_string())?;
    client
        .wait_for_planner(Duration::from_secs(20))
        .map_err(|e| format!("demo peer: {e}"))?;
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0);
    let mut state = scenario.state.clone();
    if state.header.stamp.is_zero() {
        state.header.stamp = msg::Time::from_seconds(now);
    }
    println!("publishing the state and the plan; waiting for trajectories");
    client
        .plan(&scenario.plan, &state, DEMO_TIMEOUT, |m| {
            println!(
                "  iterate {:>3}: {:<15} cost {:.6e}  {} knots  {:.1} ms",
                m.iteration,
                status_name(m.status),
                m.angular_momentum_cost,
                m.knots.len(),
                m.solve_time * 1e3
            );
        })
        .map_err(|e| e.to_string())
}

fn status_name(code: u8) -> &'static str {
    match code {
        0 => "CONVERGED",
        1 => "ITERATION_LIMIT",
        2 => "INFEASIBLE",
        3 => "INVALID_PLAN",
        4 => "SOLVER_ERROR",
        _ => "unknown",
    }
}
