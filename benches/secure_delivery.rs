//! `cargo bench --bench secure_delivery`: DDS-Security (SROS2, governance ENCRYPT, from
//! scripts/sros2-keystore.sh) against plain DDS, side by side, on loopback:
//!
//! 1. state -> replanned trajectory through `centroidal node` (the process, as deployed):
//!    capture_double_support with `time_step` 0.008 (126 knots), 200 states at 10 Hz
//!    (the solver idle when each arrives), p50 and p99 of the latency, and of the latency
//!    less the node's own solve time (transport, serialization, security);
//! 2. a 1 MB CentroidalTrajectory from one ros2-client participant to another in this
//!    process (reliable, the trajectory's QoS), 30 samples, p50 and p99 of publish ->
//!    take.
//!
//! 3. the same 1 MB trajectory from a secure ros2-client participant to a secure Fast DDS
//!    2.9 reader (tests/fastdds/peer.cpp `listen`, `CENTROIDAL_FASTDDS_PEER` or built by
//!    scripts/fastdds-peer.sh), publish -> the peer's `on_data_available`, p50 and p99,
//!    when the peer is there (skipped with a line saying so otherwise).
//!
//! Before vendor/rustdds-0.15.1-security-fragmented-samples.patch no sample above about
//! 64 kB arrived under security (the line then says NOT DELIVERED); `SROS2_DEBUG=1
//! SKIP_NODE=1 SMOKE_BYTES=70000 cargo test --release --bench secure_delivery` shows
//! RustDDS's warnings and errors for one size (vendor/README.md has what they were).
//!
//! The plain and secure runs alternate (plain, secure, plain, secure) so that a load
//! change on the machine shows as a difference between the two runs of one kind.
//! In the benches' smoke mode (benches/support/smoke.rs: `CENTROIDAL_BENCH_SMOKE=1`, or
//! no `--bench` argument, as under `cargo test --all-targets`) only a small run is done.

use centroidal_msgs::{cdr, messages as msg};
use centroidal_ros::{qos, type_name};
use centroidal_session::Scenario;
use ros2_client::{Context, Name, NodeName, NodeOptions};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[path = "support/smoke.rs"]
mod smoke;

#[path = "../tests/node_support/peers.rs"]
mod peers;
use peers::{participant_options as options, repo, PeerProcess, RosPeer};

#[path = "../tests/node_support/trajectories.rs"]
mod trajectories;

/// The samples' contacts: 4, as the knots of this bench's earlier generator had, so
/// that its numbers stay comparable with earlier runs'.
const CONTACTS: usize = 4;

struct Node(Child);

impl Drop for Node {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child's pid; SIGTERM lets it leave the DDS graph.
        unsafe { libc::kill(self.0.id() as libc::pid_t, libc::SIGTERM) };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(10) {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn domain(offset: u16) -> u16 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    100 + ((nanos ^ std::process::id()) % 30) as u16 * 4 + offset
}

/// Sorted (latency, latency - solve_time) of `count` states at `period`.
fn node_latency(
    scenario: &Scenario,
    keystore: Option<&Path>,
    count: usize,
    period: Duration,
    offset: u16,
) -> (Vec<f64>, Vec<f64>, usize) {
    let domain = domain(offset);
    let params =
        std::env::temp_dir().join(format!("centroidal-secure-{}.yaml", std::process::id()));
    std::fs::write(
        &params,
        "centroidal_planner:\n  ros__parameters:\n    replan_rate: 1000.0\n    time_step: 0.008\n",
    )
    .unwrap();
    let mut command = Command::new(env!("CARGO_BIN_EXE_centroidal"));
    command.args(["node", "--params-file", params.to_str().unwrap()]);
    if let Some(ks) = keystore {
        command
            .args(["--enclave", "/centroidal_planner"])
            .env("ROS_SECURITY_ENABLE", "true")
            .env("ROS_SECURITY_STRATEGY", "Enforce")
            .env("ROS_SECURITY_KEYSTORE", ks);
    }
    let node = Node(
        command
            .env("ROS_DOMAIN_ID", domain.to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(
                std::fs::File::create(
                    std::env::temp_dir().join(format!("centroidal-secure-bench-node-{offset}.log")),
                )
                .unwrap(),
            )
            .spawn()
            .expect("the node binary starts"),
    );
    let enclave = keystore.map(|k| k.join("enclaves/robot_stack"));
    let context = Context::with_options(options(domain, enclave.as_deref())).unwrap();
    let mut peer = context
        .new_node(
            NodeName::new("/", "secure_bench").unwrap(),
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .unwrap();
    let topic =
        |peer: &mut ros2_client::Node, base: &str, ty: &str, q: &ros2_client::QosProfile| {
            peer.create_topic(&Name::new("/centroidal", base).unwrap(), type_name(ty), q)
                .unwrap()
        };
    let plan_topic = topic(&mut peer, "contact_plan", "ContactPlan", &qos::latched());
    let state_topic = topic(&mut peer, "state", "CentroidalState", &qos::state_writer());
    let trajectory_topic = topic(
        &mut peer,
        "trajectory",
        "CentroidalTrajectory",
        &qos::latched(),
    );
    let plan_writer = peer
        .create_publisher::<msg::ContactPlan>(&plan_topic, None)
        .unwrap();
    let state_writer = peer
        .create_publisher::<msg::CentroidalState>(&state_topic, None)
        .unwrap();
    let reader = peer
        .create_subscription::<msg::CentroidalTrajectory>(
            &trajectory_topic,
            Some(qos::latched().history(ros2_client::qos::History::KeepLast { depth: 50 })),
        )
        .unwrap();
    let spinner = peer.spinner().unwrap();
    std::thread::spawn(move || futures::executor::block_on(spinner.spin()));

    let mut plan = scenario.plan.clone();
    plan.plan_id = "secure_bench".into();
    plan_writer.publish(plan).unwrap();
    let base = 1_000_000.0;
    let state = |k: usize| {
        let mut s = scenario.state.clone();
        s.header.stamp = msg::Time::from_seconds(base + k as f64 * 1e-6);
        s.com.x += 5e-4 * (k as f64 * 0.37).sin();
        s
    };
    let key = |t: &msg::Time| (t.sec, t.nanosec);
    // Warm-up: the first answer (discovery, and under security authentication and key
    // exchange, happen here).
    let start = Instant::now();
    let warm = state(0);
    let mut last = Instant::now() - Duration::from_secs(1);
    'warm: loop {
        assert!(start.elapsed() < Duration::from_secs(90), "no first answer");
        if last.elapsed() > Duration::from_millis(200) {
            let _ = state_writer.publish(warm.clone());
            last = Instant::now();
        }
        while let Ok(Some((t, _))) = reader.take() {
            if key(&t.header.stamp) == key(&warm.header.stamp) {
                break 'warm;
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let mut knots = 0;
    let mut sent = std::collections::HashMap::new();
    let (mut latencies, mut overheads) = (Vec::new(), Vec::new());
    let mut next = Instant::now();
    let mut k = 0;
    let mut deadline = None;
    loop {
        if k < count && Instant::now() >= next {
            let s = state(k + 1);
            sent.insert(key(&s.header.stamp), Instant::now());
            state_writer.publish(s).unwrap();
            k += 1;
            next += period;
            if k == count {
                deadline = Some(Instant::now() + Duration::from_secs(2));
            }
        }
        while let Ok(Some((t, _))) = reader.take() {
            if let Some(at) = sent.get(&key(&t.header.stamp)) {
                let latency = at.elapsed().as_secs_f64();
                latencies.push(latency);
                overheads.push(latency - t.solve_time);
                knots = t.knots.len();
            }
        }
        if deadline.is_some_and(|d| Instant::now() > d) {
            break;
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    drop(peer);
    drop(node);
    let _ = std::fs::remove_file(&params);
    latencies.sort_by(f64::total_cmp);
    overheads.sort_by(f64::total_cmp);
    (latencies, overheads, knots)
}

/// Sorted publish -> take latencies of `count` samples of about `bytes`, between two
/// participants of this process.
fn delivery(keystore: Option<&Path>, bytes: usize, count: usize, offset: u16) -> (Vec<f64>, usize) {
    let domain = domain(offset);
    let enclave = |name: &str| keystore.map(|k| k.join("enclaves").join(name));
    // The node's enclave may publish the trajectory, the robot's read it.
    let mut wp = RosPeer::new(
        domain,
        enclave("centroidal_planner").as_deref(),
        "secure_bench_writer",
    );
    let mut rp = RosPeer::new(
        domain,
        enclave("robot_stack").as_deref(),
        "secure_bench_reader",
    );
    let writer = wp.writer::<msg::CentroidalTrajectory>("trajectory");
    let reader = rp.reader::<msg::CentroidalTrajectory>("trajectory", 1);
    wp.spin();
    rp.spin();
    let mut sample = trajectories::big_trajectory("big", bytes, CONTACTS);
    let size = cdr::to_cdr(&sample).len();
    // Warm-up: until one sample arrives (matching, authentication, keys).
    let start = Instant::now();
    let mut last = Instant::now() - Duration::from_secs(1);
    'warm: loop {
        if start.elapsed() > Duration::from_secs(30) {
            // Known under DDS-Security with RustDDS 0.15.1: nothing above ~64 KB arrives.
            return (Vec::new(), size);
        }
        if last.elapsed() > Duration::from_millis(500) {
            sample.iteration = 0;
            let _ = writer.publish(sample.clone());
            last = Instant::now();
        }
        if let Ok(Some(_)) = reader.take() {
            break 'warm;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(300));
    while let Ok(Some(_)) = reader.take() {}
    let mut latencies = Vec::new();
    for i in 1..=count as u32 {
        sample.iteration = i;
        let sent = Instant::now();
        writer.publish(sample.clone()).unwrap();
        let limit = Instant::now() + Duration::from_secs(10);
        'wait: while Instant::now() < limit {
            while let Ok(Some((t, _))) = reader.take() {
                if t.iteration == i {
                    latencies.push(sent.elapsed().as_secs_f64());
                    break 'wait;
                }
            }
            std::thread::sleep(Duration::from_micros(100));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    latencies.sort_by(f64::total_cmp);
    (latencies, size)
}

/// The Fast DDS peer: `CENTROIDAL_FASTDDS_PEER`, else what scripts/fastdds-peer.sh
/// builds; `None` if neither gives one.
fn fastdds_peer() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("CENTROIDAL_FASTDDS_PEER") {
        return Some(PathBuf::from(p));
    }
    let out = Command::new(repo().join("scripts/fastdds-peer.sh"))
        .stderr(Stdio::null())
        .output()
        .ok()?;
    let text = String::from_utf8(out.stdout).ok()?;
    let path = PathBuf::from(text.lines().last()?.trim());
    (out.status.success() && path.exists()).then_some(path)
}

fn unix_ns() -> i128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as i128
}

/// Sorted publish -> `on_data_available` latencies of `count` samples of about
/// `bytes` from a ros2-client participant (the node's enclave) to the Fast DDS peer's
/// `listen` (the robot stack's), both secure or both plain.
fn fastdds_delivery(
    peer: &Path,
    keystore: Option<&Path>,
    bytes: usize,
    count: usize,
    offset: u16,
) -> (Vec<f64>, usize) {
    let domain = domain(offset);
    let enclave = |name: &str| keystore.map(|k| k.join("enclaves").join(name));
    let mut listen = Command::new(peer);
    listen
        .arg("listen")
        .env("ROS_DOMAIN_ID", domain.to_string());
    if let Some(e) = enclave("robot_stack") {
        listen.env("CENTROIDAL_FASTDDS_ENCLAVE", e);
    }
    let (child, lines) = PeerProcess::with_lines("Fast DDS", listen);
    let mut wp = RosPeer::new(
        domain,
        enclave("centroidal_planner").as_deref(),
        "secure_bench_fastdds_writer",
    );
    let writer = wp.writer::<msg::CentroidalTrajectory>("trajectory");
    wp.spin();
    let mut sample = trajectories::big_trajectory("big", bytes, CONTACTS);
    let size = cdr::to_cdr(&sample).len();
    let mut latencies = Vec::new();
    let start = Instant::now();
    let matched = loop {
        match lines.recv_timeout(Duration::from_secs(1)) {
            Ok(l) if l.starts_with("MATCHED") && l != "MATCHED 0" => break true,
            _ if start.elapsed() > Duration::from_secs(60) => break false,
            _ => {}
        }
    };
    if matched {
        let _ = wp.wait_subscribers(&writer, 1, Duration::from_secs(60));
        // The first sample (keys, the first repair) is not counted.
        for i in 0..=count {
            sample.plan_id = format!("fastdds_bench_{i}");
            let sent = unix_ns();
            writer.publish(sample.clone()).unwrap();
            let limit = Instant::now() + Duration::from_secs(10);
            while let Some(left) = limit.checked_duration_since(Instant::now()) {
                match lines.recv_timeout(left) {
                    Ok(l) => {
                        let p: Vec<&str> = l.split_whitespace().collect();
                        if let ["RECV", id, ns, _] = p.as_slice() {
                            if *id == sample.plan_id && i > 0 {
                                latencies.push((ns.parse::<i128>().unwrap() - sent) as f64 * 1e-9);
                            }
                            if *id == sample.plan_id {
                                break;
                            }
                        }
                    }
                    Err(_) => break,
                }
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    child.finish();
    latencies.sort_by(f64::total_cmp);
    (latencies, size)
}

/// `SROS2_DEBUG=1`: RustDDS's and ros2-client's warnings and errors on stderr.
struct DebugLog;
impl log::Log for DebugLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Warn
    }
    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) {
            eprintln!("{} {} {}", r.level(), r.target(), r.args());
        }
    }
    fn flush(&self) {}
}
static DEBUG_LOG: DebugLog = DebugLog;

fn main() {
    if std::env::var("SROS2_DEBUG").is_ok() {
        let _ = log::set_logger(&DEBUG_LOG);
        log::set_max_level(log::LevelFilter::Warn);
    }
    let measuring = !smoke::smoke();
    let root = std::env::temp_dir().join(format!("centroidal-secure-bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let keystore = root.join("keystore");
    let out = Command::new(repo().join("scripts/sros2-keystore.sh"))
        .arg(&keystore)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let (states, samples, bytes) = if measuring {
        (200, 30, 1_000_000)
    } else {
        (
            3,
            2,
            std::env::var("SMOKE_BYTES")
                .ok()
                .and_then(|b| b.parse().ok())
                .unwrap_or(100_000),
        )
    };
    let peer = fastdds_peer();
    let ms = |s: f64| s * 1e3;
    println!("\n## secure (SROS2, ENCRYPT) against plain DDS, loopback");
    for round in 0..2u16 {
        for (what, ks) in [("plain ", None), ("secure", Some(keystore.as_path()))] {
            let offset = round * 2 + ks.is_some() as u16;
            let (lat, over, knots) = if std::env::var("SKIP_NODE").is_ok() {
                (vec![0.0], vec![0.0], 0)
            } else {
                node_latency(&scenario, ks, states, Duration::from_millis(100), offset)
            };
            assert!(!lat.is_empty(), "{what}: no state answered");
            println!(
                "{what} state -> trajectory ({knots} knots, {} of {states} answered): p50 {:.2} ms, p99 {:.2} ms; less solve_time p50 {:.2} ms, p99 {:.2} ms",
                lat.len(),
                ms(percentile(&lat, 0.5)),
                ms(percentile(&lat, 0.99)),
                ms(percentile(&over, 0.5)),
                ms(percentile(&over, 0.99)),
            );
            let (lat, size) = delivery(ks, bytes, samples, offset + 8);
            if lat.is_empty() {
                println!(
                    "{what} {:.2} MB trajectory: NOT DELIVERED (none within 30 s)",
                    size as f64 / 1e6
                );
            } else {
                println!(
                    "{what} {:.2} MB trajectory ({} of {samples} delivered): p50 {:.2} ms, p99 {:.2} ms",
                    size as f64 / 1e6,
                    lat.len(),
                    ms(percentile(&lat, 0.5)),
                    ms(percentile(&lat, 0.99)),
                );
            }
            let Some(peer) = peer.as_deref() else {
                println!("{what} to Fast DDS: skipped (no Fast DDS peer: scripts/fastdds-peer.sh)");
                continue;
            };
            let (lat, size) = fastdds_delivery(peer, ks, bytes, samples, offset + 12);
            if lat.is_empty() {
                println!(
                    "{what} {:.2} MB trajectory to Fast DDS 2.9: NOT DELIVERED",
                    size as f64 / 1e6
                );
                assert!(measuring, "{what}: nothing reached the Fast DDS peer");
            } else {
                println!(
                    "{what} {:.2} MB trajectory to Fast DDS 2.9 ({} of {samples} delivered): p50 {:.2} ms, p99 {:.2} ms",
                    size as f64 / 1e6,
                    lat.len(),
                    ms(percentile(&lat, 0.5)),
                    ms(percentile(&lat, 0.99)),
                );
            }
        }
        if !measuring {
            break;
        }
    }
    let _ = std::fs::remove_dir_all(&root);
    if !measuring {
        smoke::done(
            "secure_delivery",
            "one round of each measurement, 3 states and 2 samples",
        );
    }
}
