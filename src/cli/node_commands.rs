//! `centroidal node` (the ROS 2 node) and `centroidal demo` (the node and a peer in one
//! process, over DDS on this machine, with no ROS install needed).

use super::{EXIT_BAD_INPUT, EXIT_NO_PLAN, EXIT_OK};
use centroidal_core::model;
use centroidal_core::solve::{self, Iterate, PlanResult, PlanStatus, Trajectory};
use centroidal_msgs::{messages as msg, Scenario};
use centroidal_ros::node::{NodeConfig, PlannerNode, ShutdownHandle};
use centroidal_ros::params::{self, NodeSettings};
use centroidal_ros::visualization::active_at;
use centroidal_ros::{self as ros, qos, type_name, TOPIC_NAMESPACE};
use centroidal_session::topics;
use ros2_client::{Context, Name, NodeName, NodeOptions};
use std::path::Path;
use std::time::{Duration, Instant};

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
    remaps: &[String],
    enclave: Option<&str>,
) -> Result<NodeConfig, String> {
    let remaps = remaps
        .iter()
        .map(|r| r.parse::<ros::Remap>())
        .collect::<Result<Vec<_>, _>>()?;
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
        remaps,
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
    remaps: &[String],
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
    let com: Vec<nalgebra::Vector3<f64>> = m.knots.iter().map(|k| k.com.into()).collect();
    let com_velocity: Vec<nalgebra::Vector3<f64>> =
        m.knots.iter().map(|k| k.com_velocity.into()).collect();
    let angular_momentum: Vec<nalgebra::Vector3<f64>> =
        m.knots.iter().map(|k| k.angular_momentum.into()).collect();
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
                        force: w.force.into(),
                        torque: w.torque.into(),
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

/// The peer: a second participant that publishes the plan and the state and collects
/// the trajectories of this plan until the final one.
fn demo_peer(
    scenario: &Scenario,
    domain_id: u16,
    enclave: &str,
) -> Result<Vec<msg::CentroidalTrajectory>, String> {
    let dds = |e: ros2_client::CreateError| format!("demo peer: {e:?}");
    let (options, _) = ros::security::context_options_from_env(
        domain_id,
        Some(enclave),
        &ros::Logger::stderr_only(),
    )
    .map_err(|e| format!("demo peer: {e}"))?;
    let context = Context::with_options(options).map_err(dds)?;
    let mut node = context
        .new_node(
            NodeName::new("/", "centroidal_demo").map_err(|e| format!("{e:?}"))?,
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(|e| format!("demo peer: {e:?}"))?;
    let name = |base: &str| Name::new(TOPIC_NAMESPACE, base).map_err(|e| format!("{e:?}"));
    let plan_topic = node
        .create_topic(
            &name(topics::CONTACT_PLAN)?,
            type_name("ContactPlan"),
            &qos::latched(),
        )
        .map_err(dds)?;
    let state_topic = node
        .create_topic(
            &name(topics::STATE)?,
            type_name("CentroidalState"),
            &qos::state_writer(),
        )
        .map_err(dds)?;
    let trajectory_topic = node
        .create_topic(
            &name(topics::TRAJECTORY)?,
            type_name("CentroidalTrajectory"),
            &qos::latched(),
        )
        .map_err(dds)?;
    let plan_writer = node
        .create_publisher::<msg::ContactPlan>(&plan_topic, None)
        .map_err(dds)?;
    let state_writer = node
        .create_publisher::<msg::CentroidalState>(&state_topic, None)
        .map_err(dds)?;
    // Deeper than the writer's history so that iterates arriving in a burst are kept.
    let reader_qos = qos::latched().history(ros2_client::qos::History::KeepLast { depth: 100 });
    let trajectory_reader = node
        .create_subscription::<msg::CentroidalTrajectory>(&trajectory_topic, Some(reader_qos))
        .map_err(dds)?;

    // The spinner keeps track of matched readers (get_subscription_count); it stops
    // when `node` is dropped at the end of this function.
    let spinner = node.spinner().map_err(dds)?;
    std::thread::spawn(move || futures::executor::block_on(spinner.spin()));

    let started = Instant::now();
    // The state topic is volatile: publish only once the node's reader has matched,
    // or the sample is lost.
    while state_writer.get_subscription_count(&node) == 0 {
        if started.elapsed() > Duration::from_secs(20) {
            return Err("the node's state subscription was not discovered within 20 s".into());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0);
    let mut state = scenario.state.clone();
    if state.header.stamp.is_zero() {
        state.header.stamp = msg::Time::from_seconds(now);
    }
    let plan = scenario.plan.clone();
    let mut received = Vec::new();
    let mut last_state: Option<Instant> = None;
    let mut plan_sent = false;
    loop {
        // Our writer may match the node's reader before that reader matches us, and a
        // state sent in between is lost: repeat it until the node answers, as a state
        // estimator would keep publishing.
        if received.is_empty()
            && last_state.is_none_or(|t| t.elapsed() > Duration::from_millis(200))
        {
            state_writer
                .publish(state.clone())
                .map_err(|e| format!("cannot publish the state: {e:?}"))?;
            last_state = Some(Instant::now());
        }
        // The plan after the first state, so that the node can solve it at once.
        if !plan_sent {
            plan_writer
                .publish(plan.clone())
                .map_err(|e| format!("cannot publish the plan: {e:?}"))?;
            plan_sent = true;
            println!("published the state and the plan; waiting for trajectories");
        }
        if started.elapsed() > DEMO_TIMEOUT {
            return Err(format!(
                "no final trajectory within {} s ({} intermediate ones received)",
                DEMO_TIMEOUT.as_secs(),
                received.len()
            ));
        }
        match trajectory_reader.take() {
            Ok(Some((m, _))) => {
                if m.plan_id != plan.plan_id {
                    continue;
                }
                println!(
                    "  iterate {:>3}: {:<15} cost {:.6e}  {} knots  {:.1} ms",
                    m.iteration,
                    status_name(m.status),
                    m.angular_momentum_cost,
                    m.knots.len(),
                    m.solve_time * 1e3
                );
                // Prefix: a recording error is appended to every message.
                let is_final = !m.message.starts_with(INTERMEDIATE);
                received.push(m);
                if is_final {
                    break;
                }
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => return Err(format!("cannot read a trajectory: {e:?}")),
        }
    }
    Ok(received)
}

/// The message text of intermediate iterates (see `ros::planning::solve_job`).
const INTERMEDIATE: &str = centroidal_session::planning::INTERMEDIATE_ITERATE_MESSAGE;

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
