//! Shared by the node's end-to-end tests (tests/node_*.rs): the node as a child process
//! on a random ROS domain, its memory, the Python environment, Cyclone's loopback
//! configuration.
#![allow(dead_code)] // each test crate uses its own subset

use std::io::Read;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Loopback only, discovery by unicast to 127.0.0.1 (no multicast needed).
pub const CYCLONEDDS_URI: &str = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/></Interfaces></General><Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>";

/// A domain in 100..=219 from the clock and the process id, offset per test (the
/// offsets of one test binary must differ; node_dds.rs uses 0 and 1).
pub fn random_domain(offset: u16) -> u16 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    let mix = (nanos as u64 ^ (std::process::id() as u64).wrapping_mul(2_654_435_761)) % 55;
    100 + 2 * mix as u16 + offset
}

pub fn python() -> PathBuf {
    if let Ok(p) = std::env::var("CENTROIDAL_PYTHON") {
        return PathBuf::from(p);
    }
    let out = Command::new(repo().join("scripts/python-env.sh"))
        .output()
        .expect("scripts/python-env.sh runs");
    assert!(
        out.status.success(),
        "scripts/python-env.sh failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    PathBuf::from(
        String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .last()
            .unwrap()
            .trim(),
    )
}

/// Seconds since the Unix epoch.
pub fn wall_time() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

/// Resident memory of a process in kB (VmRSS of /proc/PID/status).
pub fn rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// The node under test; killed (SIGKILL) if a test fails before stopping it.
pub struct NodeProcess {
    child: Option<Child>,
    log: PathBuf,
}

impl NodeProcess {
    pub fn start(domain: u16, name: &str, extra: &[&str]) -> NodeProcess {
        let log =
            std::env::temp_dir().join(format!("centroidal-{name}-{}.log", std::process::id()));
        let file = std::fs::File::create(&log).unwrap();
        let child = Command::new(env!("CARGO_BIN_EXE_centroidal"))
            .arg("node")
            .args(extra)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .stdin(Stdio::null())
            .stdout(file.try_clone().unwrap())
            .stderr(file)
            .spawn()
            .expect("the node starts");
        NodeProcess {
            child: Some(child),
            log,
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().unwrap().id()
    }

    pub fn rss_kb(&self) -> u64 {
        rss_kb(self.pid()).unwrap_or_else(|| panic!("node gone:\n{}", self.log()))
    }

    pub fn assert_alive(&mut self) {
        let child = self.child.as_mut().unwrap();
        assert!(
            child.try_wait().unwrap().is_none(),
            "the node died:\n{}",
            std::fs::read_to_string(&self.log).unwrap_or_default()
        );
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// SIGTERM, then expect a clean exit within `limit`; returns the log.
    pub fn terminate(mut self, limit: Duration) -> String {
        self.assert_alive();
        let mut child = self.child.take().unwrap();
        let pid = child.id() as libc::pid_t;
        // SAFETY: kill(2) on our own child's pid; no memory is involved.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGTERM) }, 0);
        let start = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if start.elapsed() > limit {
                let _ = child.kill();
                panic!(
                    "the node did not exit within {limit:?} of SIGTERM:\n{}",
                    self.log()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let log = self.log();
        assert!(status.success(), "unclean exit {status:?}:\n{log}");
        assert!(!log.contains("panicked"), "the node panicked:\n{log}");
        let _ = std::fs::remove_file(&self.log);
        log
    }
}

impl Drop for NodeProcess {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
            eprintln!("node log:\n{}", self.log());
        }
    }
}

/// Runs a Python script of tests/python to completion (within `limit`) on `domain`;
/// returns (success, stdout, stderr).
pub fn run_python(
    script: &str,
    args: &[&str],
    domain: u16,
    limit: Duration,
) -> (bool, String, String) {
    let mut child = Command::new(python())
        .arg(repo().join("tests/python").join(script))
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("CYCLONEDDS_URI", CYCLONEDDS_URI)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the Python peer starts");
    // Drain the pipes on threads, so a chatty peer cannot block on a full pipe.
    let mut out_pipe = child.stdout.take().unwrap();
    let mut err_pipe = child.stderr.take().unwrap();
    let out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out_pipe.read_to_string(&mut s);
        s
    });
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err_pipe.read_to_string(&mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let (out, err) = (out.join().unwrap(), err.join().unwrap());
    match status {
        Some(s) => (s.success(), out, err),
        None => (false, out, format!("{err}\n(timed out after {limit:?})")),
    }
}

/// A ros2-client participant speaking the node's topics: plan and state writers and a
/// trajectory reader with the node's QoS (the reader's history depth may be raised).
pub struct PlannerPeer {
    pub node: ros2_client::Node,
    pub plan_writer: ros2_client::Publisher<centroidal_msgs::messages::ContactPlan>,
    pub state_writer: ros2_client::Publisher<centroidal_msgs::messages::CentroidalState>,
    pub reader: ros2_client::Subscription<centroidal_msgs::messages::CentroidalTrajectory>,
    // Last, so that the node and its endpoints are dropped before the context.
    _context: ros2_client::Context,
}

impl PlannerPeer {
    pub fn new(domain: u16, name: &str, reader_depth: Option<usize>) -> PlannerPeer {
        use centroidal_msgs::messages as msg;
        use centroidal_ros::{qos, type_name};
        use ros2_client::{Context, ContextOptions, Name, NodeName, NodeOptions};
        let context = Context::with_options(ContextOptions::new().domain_id(domain)).unwrap();
        let mut node = context
            .new_node(
                NodeName::new("/", name).unwrap(),
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .unwrap();
        let topic = |base: &str, ty: &str, q: &ros2_client::QosProfile| {
            node.create_topic(&Name::new("/centroidal", base).unwrap(), type_name(ty), q)
                .unwrap()
        };
        let plan_topic = topic("contact_plan", "ContactPlan", &qos::latched());
        let state_topic = topic("state", "CentroidalState", &qos::state_writer());
        let trajectory_topic = topic("trajectory", "CentroidalTrajectory", &qos::latched());
        let plan_writer = node
            .create_publisher::<msg::ContactPlan>(&plan_topic, None)
            .unwrap();
        let state_writer = node
            .create_publisher::<msg::CentroidalState>(&state_topic, None)
            .unwrap();
        let reader_qos = reader_depth
            .map(|depth| qos::latched().history(ros2_client::qos::History::KeepLast { depth }));
        let reader = node
            .create_subscription::<msg::CentroidalTrajectory>(&trajectory_topic, reader_qos)
            .unwrap();
        PlannerPeer {
            node,
            plan_writer,
            state_writer,
            reader,
            _context: context,
        }
    }

    /// Runs the participant's spinner (graph, services) on a thread of its own.
    pub fn spin(&mut self) {
        let spinner = self.node.spinner().unwrap();
        std::thread::spawn(move || futures::executor::block_on(spinner.spin()));
    }
}
