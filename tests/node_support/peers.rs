//! The peers of the node's DDS tests and benches, in one place for both: the tests reach
//! it as `node_support::peers` (tests/node_support/mod.rs), the benches with
//! `#[path = "../tests/node_support/peers.rs"] mod peers;`. It uses nothing else of
//! node_support.
//!
//! - [`PeerProcess`]: a peer process (tests/fastdds/peer.cpp, the Python listeners) whose
//!   standard input is held open, since closing it ends the peer, with its stdout lines
//!   handed to a closure on a thread of their own;
//! - [`fastdds`], [`cyclone_listener`], [`rclpy_listener`]: the commands that start them
//!   on a domain (a Fast DDS one with an SROS2 enclave, for DDS-Security);
//! - [`lossy_loopback`]: the packet loss of the lossy tests and benches;
//! - [`RosPeer`]: a ros2-client participant of its own (secure with an enclave) with
//!   writers and readers of the node's topics, spinning on a thread.
#![allow(dead_code)] // each test crate and bench uses its own subset

use std::ffi::OsStr;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Loopback only, discovery by unicast to 127.0.0.1 (no multicast needed).
pub const CYCLONEDDS_URI: &str = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/></Interfaces></General><Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>";

/// `$variable` when set (scripts/test.sh sets it), else the path that `script` (a setup
/// script of scripts/, installing what is missing) prints on its last line.
pub fn installed_path(variable: &str, script: &str) -> PathBuf {
    if let Ok(p) = std::env::var(variable) {
        return PathBuf::from(p);
    }
    let out = Command::new(repo().join(script))
        .stderr(Stdio::inherit())
        .output()
        .unwrap_or_else(|e| panic!("{script} does not run: {e}"));
    assert!(out.status.success(), "{script} failed");
    PathBuf::from(
        String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .last()
            .unwrap_or_else(|| panic!("{script} printed no path"))
            .trim(),
    )
}

/// The Fast DDS 2.9 peer (tests/fastdds/peer.cpp): $CENTROIDAL_FASTDDS_PEER
/// (scripts/test.sh sets it), else built now by scripts/fastdds-peer.sh.
pub fn fastdds_peer() -> PathBuf {
    installed_path("CENTROIDAL_FASTDDS_PEER", "scripts/fastdds-peer.sh")
}

/// Shell commands that give the loopback of a private network namespace the MTU `mtu`
/// and make it drop `loss_percent` % of the UDP datagrams it receives, at random and
/// silently as a network would (an nftables rule: this kernel has no netem).
pub fn lossy_loopback(loss_percent: u32, mtu: u32) -> String {
    format!(
        "ip link set lo mtu {mtu} up; \
         nft add table inet lossy; \
         nft add chain inet lossy in '{{ type filter hook input priority 0; }}'; \
         nft add rule inet lossy in meta l4proto udp numgen random mod 100 '<' {loss_percent} counter drop"
    )
}

/// A shell command printing `packets N`: the datagrams [`lossy_loopback`]'s rule dropped.
pub const DROPPED_DATAGRAMS: &str = "nft list chain inet lossy in | grep -o 'packets [0-9]*'";

/// The Fast DDS peer in mode `args` on `domain`; with an SROS2 enclave directory, a
/// secure participant (Fast DDS's builtin DDS-Security plugins, the enclave's files).
pub fn fastdds<S: AsRef<OsStr>>(args: &[S], domain: u16, enclave: Option<&Path>) -> Command {
    let mut command = Command::new(fastdds_peer());
    command.args(args).env("ROS_DOMAIN_ID", domain.to_string());
    if let Some(dir) = enclave {
        command.env("CENTROIDAL_FASTDDS_ENCLAVE", dir);
    }
    command
}

/// The Cyclone DDS listener (Python `cyclonedds`, tests/python/dds_listen.py) on
/// `domain`, run by `python` (scripts/python-env.sh's).
pub fn cyclone_listener(python: &Path, domain: u16) -> Command {
    let mut command = Command::new(python);
    command
        .arg(repo().join("tests/python/dds_listen.py"))
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("CYCLONEDDS_URI", CYCLONEDDS_URI)
        .env("PYTHONPATH", repo().join("tests/python"));
    command
}

/// rclpy on ROS 2 Jazzy's rmw_fastrtps_cpp (Fast DDS 2.14), the node's own users
/// (tests/python/rclpy_peer.py `dds-listen`, run by `python`, scripts/rclpy-env.sh's),
/// with its default transports (shared memory and UDPv4) but a /dev/shm of its own (a
/// private mount namespace, so it needs root): Fast DDS 2.9 and 2.14 name their
/// shared-memory segments alike (`fastrtps_port<port>`, the domain's ports) in
/// incompatible layouts, and the 2.9 peer, opening the one 2.14 had made, aborted
/// (boost::interprocess `segment_manager` assertion). A host runs one Fast DDS version;
/// the node, which speaks only UDP, is not involved.
pub fn rclpy_listener(python: &Path, domain: u16) -> Command {
    let mut command = Command::new("unshare");
    command
        .args([
            "-m",
            "sh",
            "-c",
            "mount -t tmpfs tmpfs /dev/shm && exec \"$@\"",
            "sh",
        ])
        .arg(python)
        .arg(repo().join("tests/python/rclpy_peer.py"))
        .arg("dds-listen")
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("RMW_IMPLEMENTATION")
        .env("PYTHONUNBUFFERED", "1");
    command
}

/// A peer process whose standard input is held open (the peers end when it closes) and
/// whose stdout lines go, each as it comes, to a closure on a thread of their own.
/// Dropped, it closes the input, gives the peer 5 s to end, then kills it.
pub struct PeerProcess {
    child: Child,
    stdin: Option<ChildStdin>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl PeerProcess {
    /// Starts `command` (`name` for the messages), stderr inherited.
    pub fn start(
        name: &str,
        mut command: Command,
        mut on_line: impl FnMut(String) + Send + 'static,
    ) -> PeerProcess {
        let mut child = command
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap_or_else(|e| panic!("the {name} peer does not start: {e}"));
        let stdout = child.stdout.take().unwrap();
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                on_line(line);
            }
        });
        let stdin = child.stdin.take();
        PeerProcess {
            child,
            stdin,
            reader: Some(reader),
        }
    }

    /// Starts `command` with its stdout lines sent to the receiver returned.
    pub fn with_lines(name: &str, command: Command) -> (PeerProcess, mpsc::Receiver<String>) {
        let (tx, lines) = mpsc::channel();
        let peer = PeerProcess::start(name, command, move |line| {
            let _ = tx.send(line);
        });
        (peer, lines)
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Closes the peer's input and waits for it to end (killed after 5 s), and for the
    /// last of its lines to be handed on.
    pub fn finish(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        drop(self.stdin.take());
        let start = Instant::now();
        let ended = loop {
            if let Ok(Some(_)) = self.child.try_wait() {
                break true;
            }
            if start.elapsed() > Duration::from_secs(5) {
                break false;
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        if !ended {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        if let Some(reader) = self.reader.take() {
            let _ = reader.join();
        }
    }
}

impl Drop for PeerProcess {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The lines received so far, without waiting (what a peer said, for a failure's
/// message).
pub fn said(lines: &mpsc::Receiver<String>) -> String {
    lines.try_iter().collect::<Vec<_>>().join("\n")
}

/// Waits for a line for which `want` holds, up to `limit`; the lines before it are
/// passed over. None when none came in time (or the peer ended).
pub fn wait_line(
    lines: &mpsc::Receiver<String>,
    limit: Duration,
    mut want: impl FnMut(&str) -> bool,
) -> Option<String> {
    let deadline = Instant::now() + limit;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match lines.recv_timeout(left) {
            Ok(line) if want(&line) => return Some(line),
            Ok(_) => {}
            Err(_) => return None,
        }
    }
}

/// ContextOptions on `domain`; with an SROS2 enclave directory, a secure participant.
pub fn participant_options(domain: u16, enclave: Option<&Path>) -> ros2_client::ContextOptions {
    let options = ros2_client::ContextOptions::new().domain_id(domain);
    match enclave {
        Some(dir) => options.enable_security(dir, String::new()),
        None => options,
    }
}

/// A ros2-client participant of its own with one node (no rosout, no parameter
/// services), for writers and readers of the node's topics (/centroidal/...) with
/// their QoS (`qos::latched()`). [`RosPeer::spin`] once they are made: the spinner keeps
/// the matched counts ([`RosPeer::wait_subscribers`]), and entities made after it
/// starts are not announced to the ROS graph (`PlannerClient::with_entities`).
pub struct RosPeer {
    pub node: ros2_client::Node,
    // Last, so that the node and its endpoints are dropped before the context.
    _context: ros2_client::Context,
}

impl RosPeer {
    /// On `domain`, secure with `enclave` (an SROS2 enclave directory) when given.
    pub fn new(domain: u16, enclave: Option<&Path>, name: &str) -> RosPeer {
        let context =
            ros2_client::Context::with_options(participant_options(domain, enclave)).unwrap();
        let node = context
            .new_node(
                ros2_client::NodeName::new("/", name).unwrap(),
                ros2_client::NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .unwrap();
        RosPeer {
            node,
            _context: context,
        }
    }

    fn topic<M: centroidal_msgs::RosMessage>(
        &mut self,
        topic: &str,
    ) -> ros2_client::dds::rustdds::Topic {
        self.node
            .create_topic(
                &ros2_client::Name::new("/centroidal", topic).unwrap(),
                centroidal_ros::message_type::<M>(),
                &centroidal_ros::qos::latched(),
            )
            .unwrap()
    }

    /// A writer of /centroidal/`topic`, of message type `M`, with the node's QoS.
    pub fn writer<M>(&mut self, topic: &str) -> ros2_client::Publisher<M>
    where
        M: centroidal_msgs::RosMessage + serde::Serialize,
    {
        let topic = self.topic::<M>(topic);
        self.node.create_publisher(&topic, None).unwrap()
    }

    /// A reader of /centroidal/`topic`, of message type `M`, with the node's QoS but a
    /// history `depth` deep.
    pub fn reader<M>(&mut self, topic: &str, depth: usize) -> ros2_client::Subscription<M>
    where
        M: centroidal_msgs::RosMessage + serde::de::DeserializeOwned + 'static,
    {
        let topic = self.topic::<M>(topic);
        let qos =
            centroidal_ros::qos::latched().history(ros2_client::qos::History::KeepLast { depth });
        self.node.create_subscription(&topic, Some(qos)).unwrap()
    }

    /// Runs the node's spinner on a thread of its own.
    pub fn spin(&mut self) {
        let spinner = self.node.spinner().unwrap();
        std::thread::spawn(move || futures::executor::block_on(spinner.spin()));
    }

    /// Waits until `writer` has matched `n` readers (the node's discovery: their
    /// announcements and, under DDS-Security, the authentication and the key exchange);
    /// Err with the count after `limit`.
    pub fn wait_subscribers<M: serde::Serialize>(
        &self,
        writer: &ros2_client::Publisher<M>,
        n: usize,
        limit: Duration,
    ) -> Result<(), String> {
        let start = Instant::now();
        loop {
            let matched = writer.get_subscription_count(&self.node);
            if matched >= n {
                return Ok(());
            }
            if start.elapsed() > limit {
                return Err(format!(
                    "the writer matched {matched} of {n} readers within {limit:?}"
                ));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}
