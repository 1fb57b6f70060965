//! What the node's writers keep and announce, as subscribers see it (issue 16, parts 3
//! and 5; vendor/rustdds-0.15.1-writer-history-heartbeat.patch):
//!
//! - every writer keeps at most its QoS depth: after fast replanning with a best-effort
//!   trajectory subscriber present (a viewer, which never acknowledges), a robot stack
//!   that subscribes late (reliable, TRANSIENT_LOCAL) gets at most `depth` old
//!   trajectories before the answer to its own plan, and the node's memory stays flat;
//! - samples published right behind a large trajectory reach a subscriber whose
//!   socket buffer the trajectory overflows (Linux's default, as Fast DDS keeps it)
//!   promptly, without waiting for a later publication: the writer sends a HEARTBEAT
//!   soon after each write while a reader has not acknowledged.
//!
//! The figures (backlog, answer time, memory, delays) are printed; the README's
//! "Writer history and heartbeats" gives them before and after the patch.

mod node_support;

use centroidal_msgs::messages as msg;
use centroidal_ros::client::PlannerClient;
use centroidal_ros::{qos, type_name, visualization};
use centroidal_session::Scenario;
use node_support::*;
use ros2_client::qos::{Durability, History};
use ros2_client::{Context, ContextOptions, Name, NodeName, NodeOptions, QosProfile};
use std::time::{Duration, Instant};

/// The history depth of the node's trajectory, CoM path and markers writers (all
/// `qos::latched()`, crates/ros/src/node.rs).
fn node_depth() -> usize {
    match qos::latched().history {
        History::KeepLast { depth } => depth,
        History::KeepAll => panic!("the node's latched QoS is KEEP_LAST"),
    }
}

fn params_file(name: &str, text: &str) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("centroidal-{name}-{}.yaml", std::process::id()));
    std::fs::write(
        &path,
        format!("centroidal_planner:\n  ros__parameters:\n{text}"),
    )
    .unwrap();
    path
}

fn new_node(context: &Context, name: &str) -> ros2_client::Node {
    context
        .new_node(
            NodeName::new("/", name).unwrap(),
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .unwrap()
}

/// The robot stack's client once the node and it match both ways (by discovery events).
fn matched_client(domain: u16, name: &str, node: &NodeProcess) -> PlannerClient {
    let client = planner_client(domain, name, None);
    wait_for_planner(&client, node, Duration::from_secs(30));
    client
}

fn state_now(scenario: &Scenario, k: u64) -> msg::CentroidalState {
    let mut state = scenario.state.clone();
    state.header.stamp = msg::Time::from_seconds(wall_time());
    // A little different each time, so that each replan is a real one; standing
    // with a small sway, so that a solve converges in a few iterations.
    state.com.x += 0.002 * (k as f64 * 0.7).sin();
    state.com_velocity = msg::Vector3 {
        x: 0.01 * (k as f64 * 0.3).cos(),
        y: 0.01 * (k as f64 * 0.5).sin(),
        z: 0.0,
    };
    state
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// How long the node replans fast: 20 s, or `$CENTROIDAL_HISTORY_STREAM_S` seconds (the
/// README's memory figures use 60).
fn replan_stream() -> Duration {
    Duration::from_secs_f64(
        std::env::var("CENTROIDAL_HISTORY_STREAM_S")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(20.0),
    )
}

#[test]
fn late_transient_local_subscriber_gets_at_most_depth_old_trajectories_after_fast_replanning() {
    let domain = random_domain(0);
    // A plan that outlasts the stream, in 40 knots: a solve takes a few ms, so that the
    // node can replan at 50 Hz.
    let stream = replan_stream();
    let plan_seconds = stream.as_secs_f64() + 10.0;
    let params = params_file(
        "history",
        &format!(
            "    time_step: {}\n    replan_rate: 50.0\n",
            plan_seconds / 40.0
        ),
    );
    let node = NodeProcess::start(
        domain,
        "history",
        &["--params-file", params.to_str().unwrap()],
    );
    let depth = node_depth();

    // A viewer: best-effort subscriptions to the trajectory, the CoM path and the
    // markers, which never acknowledge anything.
    let viewer_context = Context::with_options(ContextOptions::new().domain_id(domain)).unwrap();
    let mut viewer = new_node(&viewer_context, "history_viewer");
    let best_effort = QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1 });
    let viewer_topic = |base: &str, ty: ros2_client::MessageTypeName| {
        viewer
            .create_topic(&Name::new("/centroidal", base).unwrap(), ty, &best_effort)
            .unwrap()
    };
    let t = viewer_topic("trajectory", type_name("CentroidalTrajectory"));
    let p = viewer_topic(
        "com_path",
        ros2_client::MessageTypeName::new("nav_msgs", "Path"),
    );
    let m = viewer_topic(
        "markers",
        ros2_client::MessageTypeName::new("visualization_msgs", "MarkerArray"),
    );
    let viewer_trajectory = viewer
        .create_subscription::<msg::CentroidalTrajectory>(&t, None)
        .unwrap();
    let _viewer_path = viewer
        .create_subscription::<visualization::Path>(&p, None)
        .unwrap();
    let _viewer_markers = viewer
        .create_subscription::<visualization::MarkerArray>(&m, None)
        .unwrap();

    // The robot stack streaming states (reliable trajectory reader of depth 1).
    let stack = matched_client(domain, "history_stack", &node);
    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let mut plan = scenario.plan.clone();
    plan.plan_id = "fast".into();
    plan.phases[0].duration = plan_seconds;
    stack.plan_writer.publish(plan.clone()).unwrap();

    // States at 100 Hz; the node replans at most 50 times a second.
    let start = Instant::now();
    let mut next_state = start;
    let mut k = 0u64;
    let mut published = 0usize;
    let mut viewed = 0usize;
    let mut rss = vec![];
    let mut next_rss = start + Duration::from_secs(2);
    while start.elapsed() < stream {
        let now = Instant::now();
        if now >= next_state {
            k += 1;
            stack.state_writer.publish(state_now(&scenario, k)).unwrap();
            next_state += Duration::from_millis(10);
        }
        while let Ok(Some(_)) = stack.trajectory_reader.take() {
            published += 1;
        }
        while let Ok(Some(_)) = viewer_trajectory.take() {
            viewed += 1;
        }
        if now >= next_rss {
            rss.push(node.rss_kb());
            next_rss += Duration::from_secs(1);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    // The last solves end and reach the stack.
    std::thread::sleep(Duration::from_millis(1500));
    while let Ok(Some(_)) = stack.trajectory_reader.take() {
        published += 1;
    }
    eprintln!(
        "{k} states over {stream:?}: the stack received {published} trajectories ({:.1}/s), the best-effort viewer {viewed}",
        published as f64 / stream.as_secs_f64()
    );
    assert!(
        published as f64 > 10.0 * stream.as_secs_f64(),
        "only {published} replans:\n{}",
        node.log()
    );
    eprintln!(
        "node VmRSS each second from 2 s (MB): {:?}",
        rss.iter()
            .map(|&kb| (kb as f64 / 102.4).round() / 10.0)
            .collect::<Vec<_>>()
    );

    // A second robot stack subscribes late (reliable, TRANSIENT_LOCAL; a deep reader
    // queue, so that it keeps all it is sent) and sends a plan of its own at once.
    let subscribed = Instant::now();
    let late = planner_client(domain, "history_late", Some(10_000));
    // The plan is latched (the node's reader gets it whenever it matches) and the
    // states are repeated below until the answer.
    wait_for_planner(&late, &node, Duration::from_secs(30));
    // The latched trajectory first: a match says the writer knows the reader, not that
    // its history has been sent, and an answer published before that replaces the one
    // sample a keep-last-1 writer keeps (measured: the answer 5 ms after the plan, and
    // no old trajectory, in 1 of the fresh-clone runs). No replan happens meanwhile:
    // the first stack's states have stopped.
    let mut old = 0usize;
    let mut first_old = None;
    while old == 0 && subscribed.elapsed() < Duration::from_secs(10) {
        while let Ok(Some(_)) = late.trajectory_reader.take() {
            old += 1;
            first_old.get_or_insert(subscribed.elapsed());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut own = plan.clone();
    own.plan_id = "late".into();
    late.plan_writer.publish(own).unwrap();
    let sent = Instant::now();
    let mut answer = None;
    let mut next_state = sent;
    while answer.is_none() {
        assert!(
            sent.elapsed() < Duration::from_secs(60),
            "no answer to the late stack's plan within 60 s ({old} old trajectories first):\n{}",
            node.log()
        );
        if Instant::now() >= next_state {
            k += 1;
            late.state_writer.publish(state_now(&scenario, k)).unwrap();
            next_state += Duration::from_millis(100);
        }
        while let Ok(Some((t, _))) = late.trajectory_reader.take() {
            if t.plan_id == "late" {
                answer = Some((sent.elapsed(), t.solve_time));
                break;
            }
            old += 1;
            first_old.get_or_insert(subscribed.elapsed());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let (answer, solve_time) = answer.unwrap();
    eprintln!(
        "late TRANSIENT_LOCAL subscriber: {old} old trajectories (the first {:?} after it was created), then its own answer {:.3} s after its plan (solve {:.3} s)",
        first_old,
        answer.as_secs_f64(),
        solve_time
    );
    assert!(
        old <= depth,
        "the late subscriber got {old} old trajectories, the writer's depth is {depth}"
    );
    assert!(
        old >= 1,
        "the latched trajectory did not reach the late subscriber within 10 s of matching"
    );

    // Flat memory over the stream: the last samples exceed the first ones by less
    // than 8 MB.
    let first = *rss[..3].iter().min().unwrap() as i64;
    let last = *rss[rss.len() - 3..].iter().max().unwrap() as i64;
    assert!(
        last - first < 8 * 1024,
        "VmRSS grew by {} kB over the stream: {rss:?}",
        last - first
    );
    drop(late);
    drop(stack);
    drop(viewer);
    node.terminate(Duration::from_secs(15));
    let _ = std::fs::remove_file(params);
}

/// Kernel receive buffer of the slow subscriber, as requested (the kernel doubles it):
/// `$CENTROIDAL_HISTORY_RCVBUF` or 48000 bytes, room for one datagram of the writer's
/// largest (64 KiB) and little more, so that the trajectory's burst overflows it
/// however fast the subscriber drains it (a RustDDS subscriber drains a 212992-byte
/// buffer, the one Fast DDS keeps, faster than the node fills it here).
fn small_rcvbuf_request() -> usize {
    std::env::var("CENTROIDAL_HISTORY_RCVBUF")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(48_000)
}
/// Rounds of one plan and one state (one trajectory, one CoM path, one markers).
const ROUNDS: usize = 10;
const PLAN_SECONDS: f64 = 6.0;

#[test]
fn samples_right_behind_a_large_trajectory_arrive_without_a_later_publication() {
    let domain = random_domain(1);
    // A 6 s plan at 5 ms knots: 1201 knots, a trajectory of about 300 kB, solved by
    // gauss_newton in about 2 s.
    let params = params_file(
        "behind",
        "    time_step: 0.005\n    method: gauss_newton\n    replan_rate: 1.0\n",
    );
    let node = NodeProcess::start(
        domain,
        "behind",
        &["--params-file", params.to_str().unwrap()],
    );

    // The subscriber with the default socket buffer: reliable, as rclpy subscribes to
    // latched topics.
    let participant = ros2_client::dds::rustdds::DomainParticipantBuilder::new(domain)
        .socket_receive_buffer_size(small_rcvbuf_request())
        .build()
        .unwrap();
    let slow_context = Context::from_domain_participant(participant).unwrap();
    let mut slow = new_node(&slow_context, "behind_viewer");
    let latched = qos::latched().history(History::KeepLast { depth: 10 });
    let slow_topic = |base: &str, ty: ros2_client::MessageTypeName| {
        slow.create_topic(&Name::new("/centroidal", base).unwrap(), ty, &latched)
            .unwrap()
    };
    let t = slow_topic("trajectory", type_name("CentroidalTrajectory"));
    let p = slow_topic(
        "com_path",
        ros2_client::MessageTypeName::new("nav_msgs", "Path"),
    );
    let m = slow_topic(
        "markers",
        ros2_client::MessageTypeName::new("visualization_msgs", "MarkerArray"),
    );
    let trajectory = slow
        .create_subscription::<msg::CentroidalTrajectory>(&t, None)
        .unwrap();
    let path = slow
        .create_subscription::<visualization::Path>(&p, None)
        .unwrap();
    let markers = slow
        .create_subscription::<visualization::MarkerArray>(&m, None)
        .unwrap();

    let stack = matched_client(domain, "behind_stack", &node);
    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    // Each round below sends one state: first make sure the node's state reader has
    // matched the stack's writer (discovery may say so later on the node's side than on
    // ours), by a plan whose state is repeated until it is answered.
    let mut handshake = scenario.plan.clone();
    handshake.plan_id = "behind-handshake".into();
    stack
        .plan(
            &handshake,
            &state_now(&scenario, 0),
            Duration::from_secs(60),
            |_| {},
        )
        .unwrap_or_else(|e| panic!("{e}:\n{}", node.log()));

    let delay_of = |info: &ros2_client::MessageInfo| {
        let source = info
            .source_timestamp()
            .expect("a source timestamp")
            .to_nanos();
        wall_time() - source as f64 * 1e-9
    };
    let mut delays: [Vec<f64>; 3] = Default::default();
    let mut sizes = vec![];
    let mut k = 0u64;
    for round in 0..ROUNDS {
        let mut plan = scenario.plan.clone();
        plan.plan_id = format!("behind-{round}");
        plan.phases[0].duration = PLAN_SECONDS;
        while let Ok(Some(_)) = trajectory.take() {}
        while let Ok(Some(_)) = path.take() {}
        while let Ok(Some(_)) = markers.take() {}
        stack.plan_writer.publish(plan).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        k += 1;
        stack.state_writer.publish(state_now(&scenario, k)).unwrap();
        // One publication of each; nothing else is published until the next round.
        let start = Instant::now();
        let mut got = [false; 3];
        while start.elapsed() < Duration::from_secs(30) && !got.iter().all(|g| *g) {
            while let Ok(Some((t, info))) = trajectory.take() {
                if t.plan_id == format!("behind-{round}") {
                    got[0] = true;
                    delays[0].push(delay_of(&info));
                    sizes.push(centroidal_msgs::cdr::to_cdr(&t).len());
                }
            }
            while let Ok(Some((_, info))) = path.take() {
                if !got[1] {
                    got[1] = true;
                    delays[1].push(delay_of(&info));
                }
            }
            while let Ok(Some((_, info))) = markers.take() {
                if !got[2] {
                    got[2] = true;
                    delays[2].push(delay_of(&info));
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        assert!(
            got.iter().all(|g| *g),
            "round {round}: received trajectory, path, markers = {got:?} within 30 s:\n{}",
            node.log()
        );
        while let Ok(Some(_)) = stack.trajectory_reader.take() {}
        // The node's next publication comes with the next round.
        std::thread::sleep(Duration::from_millis(500));
    }
    let names = ["trajectory", "com_path", "markers"];
    for (name, d) in names.iter().zip(delays.iter_mut()) {
        d.sort_by(f64::total_cmp);
        eprintln!(
            "{name}: publication to delivery over {ROUNDS} rounds, ms: median {:.1}, max {:.1}, all {:?}",
            percentile(d, 0.5) * 1e3,
            d.last().unwrap() * 1e3,
            d.iter().map(|s| (s * 1e4).round() / 10.0).collect::<Vec<_>>()
        );
    }
    eprintln!("trajectory CDR bytes: {sizes:?}");
    // The property: no sample waits for the next publication (0.5 s later). A lost
    // datagram is repaired by the HEARTBEAT 20 ms after the write or the 100 ms period
    // after it (about 0.13 s on a loaded machine); the unpatched writer took up to 1 s.
    // The median is printed, not asserted: it depends on how many rounds lost one.
    for (name, d) in names.iter().zip(&delays).skip(1) {
        assert!(
            *d.last().unwrap() < 0.5,
            "{name} behind a large trajectory: delays {d:?} s"
        );
    }
    drop(stack);
    drop(slow);
    node.terminate(Duration::from_secs(15));
    let _ = std::fs::remove_file(params);
}

/// Peers that subscribe (reliable, TRANSIENT_LOCAL, as the late robot stack) and die
/// without a goodbye (SIGKILL).
const DEAD_PEERS: usize = 40;
/// RustDDS announces a participant lease of 50 s (5 x its 10 s SPDP period); the node
/// forgets a silent peer some seconds after that.
const AFTER_LEASE: Duration = Duration::from_secs(62);

/// The time from a plan to its trajectory at `stack`, less the solve: the median of
/// five plans, in seconds.
fn answer_delay(stack: &PlannerClient, scenario: &Scenario, tag: &str, k: &mut u64) -> f64 {
    let mut delays = vec![];
    for i in 0..5 {
        let mut plan = scenario.plan.clone();
        plan.plan_id = format!("{tag}-{i}");
        while let Ok(Some(_)) = stack.trajectory_reader.take() {}
        stack.plan_writer.publish(plan.clone()).unwrap();
        let sent = Instant::now();
        let mut next_state = sent;
        let delay = loop {
            assert!(
                sent.elapsed() < Duration::from_secs(30),
                "no answer to {tag}-{i}"
            );
            if Instant::now() >= next_state {
                *k += 1;
                stack.state_writer.publish(state_now(scenario, *k)).unwrap();
                next_state += Duration::from_millis(200);
            }
            if let Ok(Some((t, _))) = stack.trajectory_reader.take() {
                if t.plan_id == plan.plan_id {
                    break sent.elapsed().as_secs_f64() - t.solve_time;
                }
                continue;
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        delays.push(delay);
        std::thread::sleep(Duration::from_millis(300));
    }
    delays.sort_by(f64::total_cmp);
    eprintln!("{tag}: plan to trajectory less the solve, s: {delays:.3?}");
    delays[2]
}

/// Run as a child process by `dead_peers_cost_nothing_once_their_lease_expires`: a
/// subscriber of the node's outputs until killed. Does nothing unless
/// `CENTROIDAL_HISTORY_PEER_DOMAIN` is set.
#[test]
#[ignore = "a child process of dead_peers_cost_nothing_once_their_lease_expires"]
fn dead_peer_inner() {
    let Some(domain) = std::env::var("CENTROIDAL_HISTORY_PEER_DOMAIN")
        .ok()
        .and_then(|d| d.parse().ok())
    else {
        return;
    };
    let peer = planner_client(domain, &format!("dead_{}", std::process::id()), Some(10));
    // Matched both ways, and the node's latched trajectory delivered: all that a live
    // subscriber costs the node (the parent waits for this line).
    peer.wait_for_planner(Duration::from_secs(60)).unwrap();
    peer.next_trajectory(Duration::from_secs(60)).unwrap();
    println!("dead peer up");
    std::thread::sleep(Duration::from_secs(600));
}

#[test]
fn dead_peers_cost_nothing_once_their_lease_expires() {
    let domain = random_domain(2);
    let node = NodeProcess::start(domain, "dead-peers", &[]);
    let stack = matched_client(domain, "dead_peers_stack", &node);
    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let mut k = 0u64;
    let alone = answer_delay(&stack, &scenario, "alone", &mut k);

    let mut peers: Vec<std::process::Child> = (0..DEAD_PEERS)
        .map(|_| {
            std::process::Command::new(std::env::current_exe().unwrap())
                .args([
                    "--ignored",
                    "--exact",
                    "dead_peer_inner",
                    "--test-threads=1",
                    "--nocapture",
                ])
                .env("CENTROIDAL_HISTORY_PEER_DOMAIN", domain.to_string())
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    // Discovery both ways, and the latched trajectory delivered to each: each says so
    // (or exits, failing, within its own timeouts).
    for p in &mut peers {
        use std::io::BufRead;
        let up = std::io::BufReader::new(p.stdout.take().unwrap())
            .lines()
            .map_while(Result::ok)
            .any(|line| line.contains("dead peer up"));
        assert!(up, "a dead peer never matched the node:\n{}", node.log());
    }
    let rss_alive = node.rss_kb();
    for p in &mut peers {
        let _ = p.kill();
        let _ = p.wait();
    }
    let killed = Instant::now();
    let dead = answer_delay(&stack, &scenario, "dead-in-lease", &mut k);
    // Replanning goes on while the lease runs out, as a robot stack's would.
    while killed.elapsed() < AFTER_LEASE {
        k += 1;
        stack.state_writer.publish(state_now(&scenario, k)).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        while let Ok(Some(_)) = stack.trajectory_reader.take() {}
    }
    let expired = answer_delay(&stack, &scenario, "dead-lease-expired", &mut k);
    let rss_expired = node.rss_kb();
    eprintln!(
        "{DEAD_PEERS} peers killed: answer delay alone {:.1} ms, within their lease {:.1} ms, after it {:.1} ms; node VmRSS {:.1} MB with them, {:.1} MB after",
        alone * 1e3,
        dead * 1e3,
        expired * 1e3,
        rss_alive as f64 / 1024.0,
        rss_expired as f64 / 1024.0
    );
    assert!(
        expired < alone + 0.05,
        "after the dead peers' lease: {expired:.3} s against {alone:.3} s alone"
    );
    drop(stack);
    node.terminate(Duration::from_secs(15));
}
