//! `cargo bench --bench dds_delivery`: how long a CentroidalTrajectory takes from the
//! node's publisher to a Fast DDS 2.9 subscriber, an rclpy subscriber (Fast DDS 2.14), a
//! Cyclone DDS subscriber and a RustDDS one, side by side, for trajectories from 10 kB
//! to 2 MB (transport only: no solve is involved).
//!
//! The publisher is the node's (ros2-client, default participant, the trajectory
//! topic's QoS `qos::latched()`: reliable, transient local, keep last 1). The
//! subscribers run on the same random ROS domain, all at once as in a mixed ROS 2 graph:
//! - Fast DDS 2.9 (tests/fastdds/peer.cpp `listen`, built by scripts/fastdds-peer.sh):
//!   types from msg/ under rmw_fastrtps' names, default transports (SHM + UDPv4);
//! - rclpy, ROS 2 Jazzy from PyPI with its default middleware rmw_fastrtps_cpp (Fast DDS
//!   2.14, default transports), centroidal_msgs built by scripts/rclpy-env.sh
//!   (tests/python/rclpy_peer.py `dds-listen`), with a /dev/shm of its own (a private
//!   mount namespace, so it needs root), since Fast DDS 2.9 aborts on 2.14's
//!   shared-memory segments of the same domain (tests/node_fastdds.rs);
//! - Cyclone DDS (Python `cyclonedds`, tests/python/dds_listen.py);
//! - RustDDS (ros2-client, a second participant in this process, over UDP like any
//!   other; its time includes decoding the sample, which the others exclude).
//!
//! Each subscriber takes the time when it has the sample, before decoding
//! (CLOCK_REALTIME, the same clock as the publisher's): Fast DDS and Cyclone in their
//! on_data_available listener, rclpy in a raw (serialized) subscription's callback,
//! after its executor's wake-up and take. So the figure is the time from `publish()` to
//! the sample being in the subscriber's hands: serialization, fragmentation, loopback,
//! reassembly and any reliable repair. Each size is published `--reps` times (default 5)
//! with the next publish only after every subscriber has the previous one; the table
//! gives the median and the maximum.
//!
//! Options: `--reps N`, `--sizes 10,20,...` (kB), `--label TEXT` (a heading, e.g. the
//! RustDDS revision the binary was built with), `--loss PERCENT` and `--mtu BYTES`: the
//! bench re-runs itself in a private network namespace (`unshare -n`, root) whose
//! loopback has that MTU (default 65536) and drops that share of UDP datagrams at random
//! (an nftables rule, as tests/node_fastdds.rs's packet-loss tests), and prints the count
//! dropped. In the benches' smoke mode (benches/support/smoke.rs:
//! `CENTROIDAL_BENCH_SMOKE=1`, or no `--bench` argument as under `cargo test
//! --all-targets`) one publish each of two sizes, without loss.

use centroidal_msgs::{cdr, messages as msg};
use std::collections::HashMap;
use std::io::Write;
use std::process::Command;
use std::sync::mpsc;
use std::time::{Duration, Instant};

#[path = "support/smoke.rs"]
mod smoke;

#[path = "../tests/node_support/peers.rs"]
mod peers;
use peers::{installed_path, PeerProcess, RosPeer};

#[path = "../tests/node_support/trajectories.rs"]
mod trajectories;
use trajectories::{knots_for, trajectory};

fn unix_ns() -> i128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as i128
}

/// One received sample: (subscriber, plan_id, unix ns).
type Event = (&'static str, String, i128);

/// A subscriber process printing "RECV plan_id unix_ns knots" and "MATCHED n" lines,
/// each sent as an [`Event`]; its stdin is held open (closing it ends the process).
fn subscriber(name: &'static str, command: Command, events: mpsc::Sender<Event>) -> PeerProcess {
    PeerProcess::start(name, command, move |line| {
        let parts: Vec<&str> = line.split_whitespace().collect();
        match parts.as_slice() {
            ["RECV", plan_id, ns, _knots] => {
                let _ = events.send((name, plan_id.to_string(), ns.parse().unwrap()));
            }
            ["MATCHED", n] => {
                let _ = events.send((name, format!("MATCHED {n}"), 0));
            }
            _ => eprintln!("[{name}] {line}"),
        }
    })
}

/// Six contacts: a biped with hands on two stepping stones and a rail.
const CONTACTS: usize = 6;

const SUBSCRIBERS: [&str; 4] = ["fastdds", "rclpy", "cyclone", "rustdds"];

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn arg<T: std::str::FromStr>(name: &str) -> Option<T> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
}

/// With `--loss P` (and `--mtu M`), runs this bench again, with the same arguments,
/// inside a private network namespace whose loopback has MTU M and drops P % of UDP
/// datagrams at random on input, and returns true (the caller is done). The run inside
/// is marked by CENTROIDAL_BENCH_NETNS.
fn ran_in_lossy_namespace() -> bool {
    let Some(loss) = arg::<u32>("--loss") else {
        return false;
    };
    if std::env::var_os("CENTROIDAL_BENCH_NETNS").is_some() {
        return false;
    }
    let mtu: u32 = arg("--mtu").unwrap_or(65536);
    let script = format!(
        "set -e; {}; \"$0\" \"$@\"; \
         echo \"$({}) UDP datagrams dropped ({loss}%, MTU {mtu})\"",
        peers::lossy_loopback(loss, mtu),
        peers::DROPPED_DATAGRAMS
    );
    let status = Command::new("unshare")
        .args(["-n", "sh", "-c", &script])
        .arg(std::env::current_exe().unwrap())
        .args(std::env::args().skip(1))
        .env("CENTROIDAL_BENCH_NETNS", "1")
        .status()
        .expect("unshare runs (util-linux; needs root)");
    assert!(
        status.success(),
        "the bench in the lossy namespace: {status}"
    );
    true
}

fn main() {
    if ran_in_lossy_namespace() {
        return;
    }
    let measuring = !smoke::smoke();
    let reps: usize = arg("--reps").unwrap_or(if measuring { 5 } else { 1 });
    let sizes_kb: Vec<usize> = arg::<String>("--sizes")
        .map(|s| s.split(',').map(|x| x.trim().parse().unwrap()).collect())
        .unwrap_or_else(|| {
            if measuring {
                vec![
                    10, 20, 50, 100, 150, 200, 250, 300, 400, 500, 700, 1000, 1500, 2000,
                ]
            } else {
                vec![10, 400]
            }
        });
    let label: String = arg("--label").unwrap_or_default();

    let python = installed_path("CENTROIDAL_PYTHON", "scripts/python-env.sh");
    let rclpy_python = installed_path("CENTROIDAL_RCLPY_PYTHON", "scripts/rclpy-env.sh");
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    let domain = 140 + (nanos as u16 ^ std::process::id() as u16) % 80;

    let (events_tx, events) = mpsc::channel::<Event>();
    let events_tx_rustdds = events_tx.clone();
    let _subscribers = [
        subscriber(
            "fastdds",
            peers::fastdds(&["listen"], domain, None),
            events_tx.clone(),
        ),
        subscriber(
            "rclpy",
            peers::rclpy_listener(&rclpy_python, domain),
            events_tx.clone(),
        ),
        subscriber(
            "cyclone",
            peers::cyclone_listener(&python, domain),
            events_tx,
        ),
    ];

    // The node's publisher.
    let mut node = RosPeer::new(domain, None, "dds_delivery_bench");
    let publisher = node.writer::<msg::CentroidalTrajectory>("trajectory");

    // A RustDDS subscriber: its own participant, over loopback UDP like the others.
    let mut rustdds = RosPeer::new(domain, None, "dds_delivery_rustdds_subscriber");
    let subscription = rustdds.reader::<msg::CentroidalTrajectory>("trajectory", 10);
    let rustdds_events = events_tx_rustdds;
    std::thread::spawn(move || {
        futures::executor::block_on(async {
            while let Ok((t, _)) = subscription.async_take().await {
                let now = unix_ns();
                if rustdds_events.send(("rustdds", t.plan_id, now)).is_err() {
                    break;
                }
            }
        })
    });

    // The three processes' subscribers matched (each says so once its reader matched
    // our writer).
    let mut matched: HashMap<&str, bool> = HashMap::new();
    let start = Instant::now();
    while matched.len() < 3 {
        let left = Duration::from_secs(60).saturating_sub(start.elapsed());
        match events.recv_timeout(left) {
            Ok((who, what, _)) if what.starts_with("MATCHED") && what != "MATCHED 0" => {
                matched.insert(who, true);
            }
            Ok(_) => {}
            Err(_) => panic!("the subscribers did not match within 60 s: {matched:?}"),
        }
    }
    // A small sample that every subscriber must have before the measured ones: the
    // topic is reliable and transient local, so a subscriber whose reader matches the
    // writer only now (its side of discovery) still gets it, and its arrival, not a
    // sleep, says that each one is matched both ways.
    publisher
        .publish(trajectory("warmup", 1, CONTACTS))
        .unwrap();
    let mut warm: HashMap<&str, bool> = HashMap::new();
    let start = Instant::now();
    while warm.len() < SUBSCRIBERS.len() {
        let left = Duration::from_secs(60).saturating_sub(start.elapsed());
        match events.recv_timeout(left) {
            Ok((who, id, _)) if id == "warmup" => {
                warm.insert(who, true);
            }
            Ok(_) => {}
            Err(_) => panic!("the warm-up sample reached only {warm:?} within 60 s"),
        }
    }
    std::thread::sleep(Duration::from_millis(500));

    if !label.is_empty() {
        println!("{label}");
    }
    println!(
        "{:>9} {:>6} | {:>12} {:>12} | {:>12} {:>12} | {:>12} {:>12} | {:>7} | {:>12} {:>12}",
        "size kB",
        "knots",
        "FastDDS med",
        "FastDDS max",
        "rclpy med",
        "rclpy max",
        "Cyclone med",
        "Cyclone max",
        "ratio",
        "RustDDS med",
        "RustDDS max"
    );
    println!("{}", "-".repeat(142));
    let mut worst_ratio: f64 = 0.0;
    for &kb in &sizes_kb {
        let knots = knots_for(kb * 1000, CONTACTS);
        let mut times: HashMap<&str, Vec<f64>> = HashMap::new();
        let mut bytes = 0;
        for rep in 0..reps {
            let plan_id = format!("bench_{kb}kB_{rep}");
            let t = trajectory(&plan_id, knots, CONTACTS);
            bytes = cdr::to_cdr(&t).len();
            let sent = unix_ns();
            publisher.publish(t).unwrap();
            let mut got: HashMap<&str, i128> = HashMap::new();
            let deadline = Instant::now() + Duration::from_secs(30);
            while got.len() < SUBSCRIBERS.len() {
                let left = deadline.saturating_duration_since(Instant::now());
                match events.recv_timeout(left) {
                    Ok((who, id, at)) if id == plan_id => {
                        got.insert(who, at);
                    }
                    Ok(_) => {}
                    Err(_) => panic!("{plan_id}: only {got:?} within 30 s"),
                }
            }
            for (who, at) in got {
                times
                    .entry(who)
                    .or_default()
                    .push((at - sent) as f64 * 1e-6);
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        let mut fast = times.remove("fastdds").unwrap();
        let mut py = times.remove("rclpy").unwrap();
        let mut cyc = times.remove("cyclone").unwrap();
        let mut rust = times.remove("rustdds").unwrap();
        let max = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
        let (fmax, pmax, cmax, rmax) = (max(&fast), max(&py), max(&cyc), max(&rust));
        let (fmed, pmed, cmed, rmed) = (
            median(&mut fast),
            median(&mut py),
            median(&mut cyc),
            median(&mut rust),
        );
        let ratio = fmed / cmed;
        worst_ratio = worst_ratio.max(ratio);
        println!(
            "{:>9.1} {:>6} | {:>9.2} ms {:>9.2} ms | {:>9.2} ms {:>9.2} ms | {:>9.2} ms {:>9.2} ms | {:>6.2}x | {:>9.2} ms {:>9.2} ms",
            bytes as f64 / 1000.0,
            knots,
            fmed,
            fmax,
            pmed,
            pmax,
            cmed,
            cmax,
            ratio,
            rmed,
            rmax
        );
        let _ = std::io::stdout().flush();
    }
    println!("worst median ratio Fast DDS / Cyclone: {worst_ratio:.2}x");
    if !measuring {
        smoke::done(
            "dds_delivery",
            &format!(
                "sizes {sizes_kb:?} kB reached Fast DDS 2.9, rclpy (Fast DDS 2.14), Cyclone DDS and RustDDS"
            ),
        );
    }
}
