//! The node against Fast DDS, the middleware of most ROS 2 stacks (rmw_fastrtps), on
//! loopback. The peer is tests/fastdds/peer.cpp, built by scripts/fastdds-peer.sh with
//! Debian's Fast DDS 2.9 and fastddsgen from the types in msg/ (rmw_fastrtps' names,
//! default transports):
//!
//! - `node_serves_a_fast_dds_peer`: the exchange of the Cyclone peer (plan, state,
//!   trajectory checked against the physics, replan, INVALID_PLAN, plan again) plus a
//!   SetParameters call with rmw_fastrtps' request/reply mapping, which changes the next
//!   trajectory's knot spacing (and a refused value, with its reason);
//! - `large_trajectories_reach_fast_dds_and_cyclone_intact`: trajectories of 0.5 to 2 MB
//!   from the node's publisher reach a Fast DDS 2.9 reader, an rclpy reader (ROS 2
//!   Jazzy's rmw_fastrtps_cpp, Fast DDS 2.14, the pip venv of scripts/rclpy-env.sh) and a
//!   Cyclone DDS reader at once, each equal, field by field, to what was published (each
//!   listener serializes the value it decoded again and the test decodes that with its
//!   own CDR reader);
//! - `large_trajectories_survive_packet_loss`: the same reliable delivery, to the three
//!   at once, with 5% of the UDP datagrams dropped at random, inside
//!   a private network namespace (`unshare -n`, loss by an nftables rule, since this
//!   kernel has no netem), with loopback's MTU of 65536 and with an Ethernet MTU of 1500:
//!   trajectories of 10 and 200 kB, each within 1 s of publication (issue 16's bound);
//!   `largest_trajectories_survive_packet_loss` the same for 1 and 2 MB, within the hang
//!   guard;
//! - `readers_back_after_their_lease_expired_get_the_next_sample`: the three listeners
//!   stopped (SIGSTOP) past their participants' leases, then continued, get the next
//!   sample.
//!
//! How fast they arrive is measured by benches/dds_delivery.rs, not here: but for that
//! bound, the only time limits in these tests are hang guards (minutes), far above any
//! delivery time.
//!
//! A missing tool (Fast DDS, the rclpy venv, unshare, nft) is a failure, not a skip: CI
//! installs them.

use centroidal_msgs::{cdr, messages as msg};
use centroidal_session::Scenario;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::mpsc;
use std::time::{Duration, Instant};

mod node_support;
use node_support::peers::{self, PeerProcess, RosPeer};
use node_support::trajectories::big_trajectory;
use node_support::{
    assert_intact, installed_path, python, random_domain, repo, run_to_completion, NodeProcess,
};

/// The interpreter of the pip ROS 2 Jazzy venv: $CENTROIDAL_RCLPY_PYTHON (scripts/test.sh
/// sets it), else installed now by scripts/rclpy-env.sh.
fn rclpy_python() -> PathBuf {
    installed_path("CENTROIDAL_RCLPY_PYTHON", "scripts/rclpy-env.sh")
}

#[test]
fn node_serves_a_fast_dds_peer() {
    let domain = random_domain(0);
    let node = NodeProcess::start(domain, "fastdds", &[]);
    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let dir = std::env::temp_dir().join(format!("centroidal-fastdds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (plan, state) = (dir.join("plan.cdr"), dir.join("state.cdr"));
    std::fs::write(&plan, cdr::to_cdr(&scenario.plan)).unwrap();
    std::fs::write(&state, cdr::to_cdr(&scenario.state)).unwrap();

    let mut peer = peers::fastdds(&["session"], domain, None);
    peer.args([&plan, &state]);
    let limit = Duration::from_secs(180);
    let (status, out, err) = run_to_completion(peer, limit);
    let Some(status) = status else {
        panic!(
            "the peer did not finish within {limit:?}:\n{out}\nnode log:\n{}",
            node.log()
        );
    };
    assert!(
        status.success() && out.contains("\nPASS"),
        "the Fast DDS peer failed ({status:?}):\n{out}\n{err}\nnode log:\n{}",
        node.log()
    );
    eprintln!("{out}");
    let log = node.terminate(Duration::from_secs(15));
    assert!(log.contains("INVALID_PLAN"), "{log}");
    assert!(log.contains("parameter time_step"), "{log}");
    let _ = std::fs::remove_dir_all(dir);
}

/// A subscriber process printing "RECV plan_id unix_ns knots" and "MATCHED n" lines.
struct Listener(PeerProcess);

/// (listener name, plan_id or "MATCHED n", unix ns, knots)
type Event = (&'static str, String, i128, usize);

impl Listener {
    fn start(name: &'static str, command: Command, events: mpsc::Sender<Event>) -> Listener {
        Listener(PeerProcess::start(name, command, move |line| {
            let p: Vec<&str> = line.split_whitespace().collect();
            let event = match p.as_slice() {
                ["RECV", id, ns, knots] => (
                    name,
                    id.to_string(),
                    ns.parse().unwrap(),
                    knots.parse().unwrap(),
                ),
                ["MATCHED", n] => (name, format!("MATCHED {n}"), 0, 0),
                _ => return,
            };
            let _ = events.send(event);
        }))
    }

    /// Each listener writes every sample it decoded, serialized again, to
    /// `dump/<plan_id>.cdr` before reporting it (CENTROIDAL_LISTEN_DUMP).
    fn fastdds(domain: u16, events: mpsc::Sender<Event>, dump: &Path) -> Listener {
        let mut c = peers::fastdds(&["listen"], domain, None);
        c.env("CENTROIDAL_LISTEN_DUMP", dump);
        Listener::start("fastdds", c, events)
    }

    /// rclpy (ROS 2 Jazzy, Fast DDS 2.14) with a /dev/shm of its own
    /// ([`peers::rclpy_listener`] says why).
    fn rclpy(domain: u16, events: mpsc::Sender<Event>, dump: &Path) -> Listener {
        let mut c = peers::rclpy_listener(&rclpy_python(), domain);
        c.env("CENTROIDAL_LISTEN_DUMP", dump);
        Listener::start("rclpy", c, events)
    }

    fn cyclone(domain: u16, events: mpsc::Sender<Event>, dump: &Path) -> Listener {
        let mut c = peers::cyclone_listener(&python(), domain);
        c.env("CENTROIDAL_LISTEN_DUMP", dump);
        Listener::start("cyclone", c, events)
    }
}

impl Listener {
    /// Stops the listener's process (SIGSTOP) for `d`, then lets it go on (SIGCONT): a
    /// participant that falls silent, as a stalled process or a cut link does.
    fn pause(&self, d: Duration) {
        let pid = self.0.pid() as libc::pid_t;
        // SAFETY: kill(2) on our own child's pid.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGSTOP) }, 0);
        std::thread::sleep(d);
        assert_eq!(unsafe { libc::kill(pid, libc::SIGCONT) }, 0);
    }
}

fn unix_ns() -> i128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as i128
}

/// The node's trajectory publisher (its participant settings and QoS), on `domain`.
struct Publisher {
    publisher: ros2_client::Publisher<msg::CentroidalTrajectory>,
    peer: RosPeer,
}

impl Publisher {
    fn new(domain: u16) -> Publisher {
        let mut peer = RosPeer::new(domain, None, "fastdds_delivery_test");
        let publisher = peer.writer("trajectory");
        peer.spin();
        Publisher { publisher, peer }
    }

    /// Waits until the writer has matched `n` readers. Under packet loss a sample
    /// published before that was seen to reach neither reader within 120 s (1 run in
    /// 4, though the topic is transient local): that is discovery, not the delivery of
    /// large samples these tests are about, so they wait for both sides of the match.
    fn wait_subscribers(&self, n: usize) {
        if let Err(e) = self
            .peer
            .wait_subscribers(&self.publisher, n, Duration::from_secs(60))
        {
            panic!("{e}");
        }
    }
}

/// A Fast DDS 2.9, an rclpy (Fast DDS 2.14) and a Cyclone DDS listener and the node's
/// publisher on a domain of their own, matched on both sides.
struct DeliveryRig {
    publisher: Publisher,
    events: mpsc::Receiver<Event>,
    dumps: HashMap<&'static str, PathBuf>,
    listeners: [Listener; 3],
}

impl DeliveryRig {
    fn start(test: &str) -> DeliveryRig {
        let domain = random_domain(1);
        let names = ["fastdds", "rclpy", "cyclone"];
        let dumps = dump_dirs(test, &names);
        let (tx, events) = mpsc::channel();
        let listeners = [
            Listener::fastdds(domain, tx.clone(), &dumps["fastdds"]),
            Listener::rclpy(domain, tx.clone(), &dumps["rclpy"]),
            Listener::cyclone(domain, tx, &dumps["cyclone"]),
        ];
        let publisher = Publisher::new(domain);
        wait_matched(&events, &names);
        publisher.wait_subscribers(names.len());
        DeliveryRig {
            publisher,
            events,
            dumps,
            listeners,
        }
    }
}

/// A fresh directory per listener for the samples it writes back.
fn dump_dirs(test: &str, names: &[&'static str]) -> HashMap<&'static str, PathBuf> {
    names
        .iter()
        .map(|&name| {
            let dir = std::env::temp_dir()
                .join(format!("centroidal-{test}-{}-{name}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            (name, dir)
        })
        .collect()
}

/// Waits until every listener in `names` reported a match (the reader's side; the
/// writer's is [`Publisher::wait_subscribers`]).
fn wait_matched(events: &mpsc::Receiver<Event>, names: &[&str]) {
    let mut matched = std::collections::HashSet::new();
    let start = Instant::now();
    while matched.len() < names.len() {
        let left = Duration::from_secs(60).saturating_sub(start.elapsed());
        match events.recv_timeout(left) {
            Ok((who, what, _, _)) if what.starts_with("MATCHED") && what != "MATCHED 0" => {
                matched.insert(who);
            }
            Ok(_) => {}
            Err(_) => panic!("not matched within 60 s: {matched:?} of {names:?}"),
        }
    }
}

/// Checks the sample `who` wrote back against the one published: decoded by this
/// crate's CDR reader, equal in every field (the knots' floats bit for bit).
fn check_intact(who: &str, dir: &Path, sent: &msg::CentroidalTrajectory) {
    let path = dir.join(format!("{}.cdr", sent.plan_id));
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{who}: {path:?}: {e}"));
    let got: msg::CentroidalTrajectory = cdr::from_cdr(&bytes)
        .unwrap_or_else(|e| panic!("{who}: {} does not decode: {e}", sent.plan_id));
    assert_intact(who, &got, sent);
    std::fs::remove_file(&path).unwrap();
}

/// Publishes each trajectory once every listener has the previous one and checks each
/// listener's copy with `check_intact`; returns the delivery times (s) per listener
/// and size, for information only. `limit` is a hang guard: a listener that has not
/// reported a sample by then fails the test.
fn deliver(
    publisher: &Publisher,
    events: &mpsc::Receiver<Event>,
    dumps: &HashMap<&'static str, PathBuf>,
    sizes: &[usize],
    reps: usize,
    limit: Duration,
) -> HashMap<(String, usize), Vec<f64>> {
    let names: Vec<&str> = dumps.keys().copied().collect();
    let mut times: HashMap<(String, usize), Vec<f64>> = HashMap::new();
    for &size in sizes {
        for rep in 0..reps {
            let plan_id = format!("delivery_{size}_{rep}");
            let t = big_trajectory(&plan_id, size, 6);
            let knots = t.knots.len();
            let sent = unix_ns();
            publisher.publisher.publish(t.clone()).unwrap();
            let mut got = HashMap::new();
            let deadline = Instant::now() + limit;
            while got.len() < names.len() {
                let left = deadline.saturating_duration_since(Instant::now());
                match events.recv_timeout(left) {
                    Ok((who, id, at, n)) if id == plan_id => {
                        assert_eq!(n, knots, "{who}: {plan_id} arrived with {n} knots");
                        got.insert(who, at);
                    }
                    Ok(_) => {}
                    Err(_) => panic!("{plan_id} ({size} B): only {got:?} within {limit:?}"),
                }
            }
            for (who, at) in got {
                check_intact(who, &dumps[who], &t);
                let dt = (at - sent) as f64 * 1e-9;
                eprintln!("{who}: {size} B in {:.1} ms", dt * 1e3);
                times.entry((who.into(), size)).or_default().push(dt);
            }
        }
    }
    times
}

#[test]
fn large_trajectories_reach_fast_dds_and_cyclone_intact() {
    let rig = DeliveryRig::start("intact");
    let (publisher, events, dumps) = (&rig.publisher, &rig.events, &rig.dumps);
    // The sizes where RustDDS 0.15.1's burst overflowed Fast DDS's socket buffer and
    // the sample had to be repaired (vendor/README.md), twice each so that the second
    // follows a completed one.
    let sizes = [500_000, 700_000, 1_000_000, 1_500_000, 2_000_000];
    deliver(
        publisher,
        events,
        dumps,
        &sizes,
        2,
        Duration::from_secs(120),
    );
    for dir in dumps.values() {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// Readers whose participants fell silent for longer than their lease (Cyclone DDS's is
/// 10 s, Fast DDS's 20 s) and then came back, with the same GUIDs, as a stalled process
/// or a cut link does: the writer's participant dropped them at the lease's end and
/// must match them again when they announce themselves. Every listener gets the next
/// sample (the topic is transient local, so one matched again late still gets it; the
/// hang guard fails a reader never matched again).
#[test]
fn readers_back_after_their_lease_expired_get_the_next_sample() {
    let rig = DeliveryRig::start("lease");
    let (publisher, events, dumps) = (&rig.publisher, &rig.events, &rig.dumps);
    deliver(
        publisher,
        events,
        dumps,
        &[10_000],
        1,
        Duration::from_secs(120),
    );
    std::thread::scope(|s| {
        for listener in &rig.listeners {
            s.spawn(|| listener.pause(Duration::from_secs(23)));
        }
    });
    deliver(
        publisher,
        events,
        dumps,
        &[20_000],
        1,
        Duration::from_secs(120),
    );
    for dir in dumps.values() {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// Runs `inner` (an ignored test of this binary) in a private network namespace
/// (`unshare -n`, which needs root) after the shell commands `setup` (and before
/// `after`, either may be empty), with the variables `env`; returns what it all
/// printed, `inner` having passed.
fn in_namespace(inner: &str, setup: &str, after: &str, env: &[(&str, PathBuf)]) -> String {
    let run = format!("\"$0\" --exact {inner} --ignored --nocapture --test-threads 1");
    let script = ["set -e", setup, &run, after]
        .into_iter()
        .filter(|part| !part.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    let out = Command::new("unshare")
        .args(["-n", "sh", "-c", &script])
        .arg(std::env::current_exe().unwrap())
        .envs(env.iter().cloned())
        .output()
        .expect("unshare runs (util-linux; needs root)");
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success() && text.contains("1 passed"), "{text}");
    text
}

/// Runs `inner` in a private network namespace whose loopback drops `loss_percent` %
/// of UDP datagrams at random on input and has the given MTU
/// ([`peers::lossy_loopback`]).
fn in_lossy_namespace(inner: &str, loss_percent: u32, mtu: u32) {
    let text = in_namespace(
        inner,
        &peers::lossy_loopback(loss_percent, mtu),
        peers::DROPPED_DATAGRAMS,
        &[
            ("CENTROIDAL_FASTDDS_PEER", peers::fastdds_peer()),
            ("CENTROIDAL_PYTHON", python()),
            ("CENTROIDAL_RCLPY_PYTHON", rclpy_python()),
        ],
    );
    let dropped: u64 = text
        .rsplit("packets ")
        .next()
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    eprintln!("{text}\n{dropped} datagrams dropped");
    assert!(dropped > 0, "the loss rule dropped nothing:\n{text}");
}

// Trajectories up to 200 kB (the documented bound) under 5 % loss at the loopback MTU and
// at 1500. Once a known failure: a 10 kB sample that Cyclone got was not repaired to Fast
// DDS within 120 s, because the writer's SEDP locators named a port that Fast DDS, started
// at the same moment, could hold, so Fast DDS's NACK_FRAGs went to its own socket
// (vendor/rustdds-0.15.1-writer-locators.patch).
#[test]
fn large_trajectories_survive_packet_loss() {
    in_lossy_namespace("lossy_delivery_inner", 5, 65536);
    in_lossy_namespace("lossy_delivery_inner", 5, 1500);
}

// 1 and 2 MB under the same loss, within the hang guard. Once a known failure: a 2 MB
// sample never reached Cyclone DDS (1 run in 10, then the first run of two loops once
// rclpy was added): the Cyclone listener, busy with the sample before,
// sent no SPDP past its lease, and RustDDS never matched it again when it came back
// (vendor/rustdds-0.15.1-rediscovery-after-lease.patch; deterministically,
// readers_back_after_their_lease_expired_get_the_next_sample).
#[test]
fn largest_trajectories_survive_packet_loss() {
    in_lossy_namespace("lossy_large_delivery_inner", 5, 65536);
    in_lossy_namespace("lossy_large_delivery_inner", 5, 1500);
}

#[test]
#[ignore = "run by large_trajectories_survive_packet_loss inside a lossy network namespace"]
fn lossy_delivery_inner() {
    lossy_delivery(&[10_000, 200_000]);
}

#[test]
#[ignore = "run by largest_trajectories_survive_packet_loss inside a lossy network namespace"]
fn lossy_large_delivery_inner() {
    lossy_delivery(&[1_000_000, 2_000_000]);
}

/// In a network namespace whose only interface is loopback (where the packet-loss tests
/// run, and any host without a network), a participant's writer reaches a reader of the
/// same participant. Such a participant advertises only 127.0.0.1 locators, which RustDDS
/// used only for a participant seen sending from a loopback address, never its own: the
/// reader got nothing and never acknowledged, and the writer sent HEARTBEATs at its fast
/// period to every reader for good (the node's ros_discovery_info writer, which its own
/// Context reads, 10 a second to an rclpy reader that had acknowledged everything;
/// vendor/rustdds-0.15.1-own-participant-loopback.patch).
#[test]
fn own_participant_reader_is_reached_on_a_loopback_only_host() {
    in_namespace("own_participant_reader_inner", "ip link set lo up", "", &[]);
}

#[test]
#[ignore = "run by own_participant_reader_is_reached_on_a_loopback_only_host in a namespace"]
fn own_participant_reader_inner() {
    use centroidal_ros::{qos, type_name};
    use ros2_client::{Context, ContextOptions, Name, NodeName, NodeOptions};
    let context = Context::with_options(ContextOptions::new().domain_id(random_domain(2))).unwrap();
    let mut node = context
        .new_node(
            NodeName::new("/", "own_participant_reader_test").unwrap(),
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .unwrap();
    let topic = node
        .create_topic(
            &Name::new("/centroidal", "trajectory").unwrap(),
            type_name("CentroidalTrajectory"),
            &qos::latched(),
        )
        .unwrap();
    let subscription = node
        .create_subscription::<msg::CentroidalTrajectory>(&topic, None)
        .unwrap();
    let publisher = node.create_publisher(&topic, None).unwrap();
    // Transient local and reliable: the reader gets it once its writer has matched it.
    let sent = big_trajectory("own_participant", 10_000, 6);
    publisher.publish(sent.clone()).unwrap();
    let limit = Duration::from_secs(60); // a hang guard; on loopback it takes milliseconds
    let start = Instant::now();
    let got = loop {
        if let Some((t, _)) = subscription.take().unwrap() {
            break t;
        }
        assert!(
            start.elapsed() < limit,
            "a reader of the writer's own participant got nothing within {limit:?} (loopback only)"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(got, sent);
}

/// Three trajectories of each size under loss: every one arrives, intact, at both
/// listeners (the hang guard fails a stall), those up to 200 kB within 1 s.
fn lossy_delivery(sizes: &[usize]) {
    let rig = DeliveryRig::start("lossy");
    let (publisher, events, dumps) = (&rig.publisher, &rig.events, &rig.dumps);
    let times = deliver(publisher, events, dumps, sizes, 3, Duration::from_secs(120));
    for dir in dumps.values() {
        let _ = std::fs::remove_dir_all(dir);
    }
    let mut summary: Vec<_> = times.iter().collect();
    summary.sort_by(|a, b| a.0.cmp(b.0));
    let mut late = Vec::new();
    for ((who, size), t) in summary {
        let max = t.iter().cloned().fold(0.0, f64::max);
        eprintln!("under loss: {who} {size} B: max {:.1} ms", max * 1e3);
        // Issue 16's bound: every reliable sample up to 200 kB within 1 s of publication.
        if *size <= 200_000 && max > 1.0 {
            late.push(format!("{who} {size} B: {:.0} ms", max * 1e3));
        }
    }
    assert!(late.is_empty(), "later than 1 s under loss: {late:?}");
}
