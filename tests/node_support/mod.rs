//! Shared by the node's end-to-end tests (tests/node_*.rs): the node as a child process
//! on a random ROS domain, its memory, the Python environment; the DDS peers (Fast DDS,
//! Cyclone DDS, rclpy, ros2-client participants), which the benches share too, are in
//! [`peers`], and the trajectories they send in [`trajectories`].
#![allow(dead_code)] // each test crate uses its own subset

use std::io::Read;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub mod peers;
pub use peers::{installed_path, repo, CYCLONEDDS_URI};
pub mod trajectories;

/// A domain in 100..=219: one random base per test process (the clock and the process
/// id), plus the test's offset, so that the tests of one binary, which run in parallel,
/// never share a domain as long as their offsets differ (node_dds.rs uses 0, 1, 2).
/// Drawing a fresh base per call, as before, let two offsets meet (one test's base + 2
/// was another's + 4), and one test's node answered the other's peers.
pub fn random_domain(offset: u16) -> u16 {
    static BASE: std::sync::OnceLock<u16> = std::sync::OnceLock::new();
    let base = *BASE.get_or_init(|| {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .subsec_nanos();
        ((nanos as u64 ^ (std::process::id() as u64).wrapping_mul(2_654_435_761)) % 120) as u16
    });
    100 + (base + offset) % 120
}

pub fn python() -> PathBuf {
    installed_path("CENTROIDAL_PYTHON", "scripts/python-env.sh")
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

/// The `centroidal` binary the tests start: this build's, or `$CENTROIDAL_NODE_EXE` when
/// set (to measure another build of the node against the same tests and peers).
pub fn node_exe() -> PathBuf {
    std::env::var_os("CENTROIDAL_NODE_EXE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_centroidal")))
}

/// The node under test; killed (SIGKILL) if a test fails before stopping it.
pub struct NodeProcess {
    child: Option<Child>,
    log: PathBuf,
}

impl NodeProcess {
    pub fn start(domain: u16, name: &str, extra: &[&str]) -> NodeProcess {
        NodeProcess::start_with_env(domain, name, extra, &[])
    }

    /// With these environment variables set too (e.g. ROS_SECURITY_*).
    pub fn start_with_env(
        domain: u16,
        name: &str,
        extra: &[&str],
        env: &[(&str, &str)],
    ) -> NodeProcess {
        let log =
            std::env::temp_dir().join(format!("centroidal-{name}-{}.log", std::process::id()));
        let file = std::fs::File::create(&log).unwrap();
        let child = Command::new(node_exe())
            .arg("node")
            .args(extra)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .envs(env.iter().copied())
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
    let mut command = Command::new(python());
    command
        .arg(repo().join("tests/python").join(script))
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("CYCLONEDDS_URI", CYCLONEDDS_URI);
    let (status, out, err) = run_to_completion(command, limit);
    match status {
        Some(s) => (s.success(), out, err),
        None => (false, out, format!("{err}\n(timed out after {limit:?})")),
    }
}

/// Runs a peer process to completion, killing it after `limit`; returns its exit status
/// (None when killed), stdout and stderr. The pipes are drained on threads, so a chatty
/// peer cannot block on a full pipe.
pub fn run_to_completion(
    mut command: Command,
    limit: Duration,
) -> (Option<std::process::ExitStatus>, String, String) {
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{command:?} does not start: {e}"));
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
    (status, out.join().unwrap(), err.join().unwrap())
}

/// The ros crate's planner client (it spins itself) on `domain`, whose trajectory
/// reader keeps `reader_depth` samples (the node's writer's depth, 1, when `None`).
#[allow(dead_code)]
pub fn planner_client(
    domain: u16,
    name: &str,
    reader_depth: Option<usize>,
) -> centroidal_ros::client::PlannerClient {
    planner_client_with(domain, name, reader_depth, false, |_| Ok(())).0
}

/// [`planner_client`], with a client of the node's `set_parameters` service when
/// `parameters` (`PlannerClient::set_parameter`), and with entities of the test's own
/// on its node (a /clock writer), made before its spinner starts
/// (`PlannerClient::with_entities` says why).
pub fn planner_client_with<T>(
    domain: u16,
    name: &str,
    reader_depth: Option<usize>,
    parameters: bool,
    make: impl FnOnce(&mut ros2_client::Node) -> Result<T, ros2_client::CreateError>,
) -> (centroidal_ros::client::PlannerClient, T) {
    use centroidal_ros::client::{ClientOptions, PlannerClient};
    PlannerClient::with_entities(
        ros2_client::ContextOptions::new().domain_id(domain),
        name,
        ClientOptions {
            trajectory_depth: reader_depth.unwrap_or(1),
            capture_region: false,
            parameters_of: parameters.then(|| "/centroidal_planner".to_string()),
        },
        make,
    )
    .unwrap()
}

/// Waits (by discovery events) until `node` and `client` match both ways, or fails
/// with the node's log.
pub fn wait_for_planner(
    client: &centroidal_ros::client::PlannerClient,
    node: &NodeProcess,
    limit: Duration,
) {
    if let Err(e) = client.wait_for_planner(limit) {
        panic!("{e}:\n{}", node.log());
    }
}

/// A `/clock` writer (rosgraph_msgs/Clock, best effort as rclcpp's ClockQoS), for
/// [`planner_client_with`].
pub fn clock_writer(
    node: &mut ros2_client::Node,
) -> Result<ros2_client::Publisher<centroidal_ros::clock::Clock>, ros2_client::CreateError> {
    let topic = node.create_topic(
        &ros2_client::Name::new("/", "clock").unwrap(),
        ros2_client::MessageTypeName::new("rosgraph_msgs", "Clock"),
        &centroidal_ros::qos::state_writer(),
    )?;
    node.create_publisher(&topic, None)
}

// node_sros2 keeps this peer: its participants are made with DDS-Security options and
// it names the entity a permissions file forbids. Like the client, it makes its
// entities before it spins (`PlannerClient::with_entities` says why).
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
        PlannerPeer::try_with_options(
            ros2_client::ContextOptions::new().domain_id(domain),
            name,
            reader_depth,
        )
        .unwrap()
    }

    /// A participant with these options (e.g. DDS-Security); Err names the entity that
    /// could not be created (a secure participant's permissions may forbid one).
    pub fn try_with_options(
        options: ros2_client::ContextOptions,
        name: &str,
        reader_depth: Option<usize>,
    ) -> Result<PlannerPeer, String> {
        use centroidal_msgs::messages as msg;
        use centroidal_ros::{qos, type_name};
        use ros2_client::{Context, Name, NodeName, NodeOptions};
        let context = Context::with_options(options).map_err(|e| format!("participant: {e:?}"))?;
        let mut node = context
            .new_node(
                NodeName::new("/", name).unwrap(),
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| format!("node: {e:?}"))?;
        let topic =
            |node: &mut ros2_client::Node, base: &str, ty: &str, q: &ros2_client::QosProfile| {
                node.create_topic(&Name::new("/centroidal", base).unwrap(), type_name(ty), q)
                    .map_err(|e| format!("topic {base}: {e:?}"))
            };
        let plan_topic = topic(&mut node, "contact_plan", "ContactPlan", &qos::latched())?;
        let state_topic = topic(&mut node, "state", "CentroidalState", &qos::state_writer())?;
        let trajectory_topic = topic(
            &mut node,
            "trajectory",
            "CentroidalTrajectory",
            &qos::latched(),
        )?;
        let plan_writer = node
            .create_publisher::<msg::ContactPlan>(&plan_topic, None)
            .map_err(|e| format!("plan writer: {e:?}"))?;
        let state_writer = node
            .create_publisher::<msg::CentroidalState>(&state_topic, None)
            .map_err(|e| format!("state writer: {e:?}"))?;
        let reader_qos = reader_depth
            .map(|depth| qos::latched().history(ros2_client::qos::History::KeepLast { depth }));
        let reader = node
            .create_subscription::<msg::CentroidalTrajectory>(&trajectory_topic, reader_qos)
            .map_err(|e| format!("trajectory reader: {e:?}"))?;
        Ok(PlannerPeer {
            node,
            plan_writer,
            state_writer,
            reader,
            _context: context,
        })
    }

    /// Runs the participant's spinner (graph, services) on a thread of its own.
    pub fn spin(&mut self) {
        let spinner = self.node.spinner().unwrap();
        std::thread::spawn(move || futures::executor::block_on(spinner.spin()));
    }
}

/// `got` equal to `sent` in every field (the knots' floats bit for bit).
pub fn assert_intact(
    who: &str,
    got: &centroidal_msgs::messages::CentroidalTrajectory,
    sent: &centroidal_msgs::messages::CentroidalTrajectory,
) {
    assert_eq!(
        got.knots.len(),
        sent.knots.len(),
        "{who}: {} knots",
        sent.plan_id
    );
    if let Some(k) = (0..sent.knots.len()).find(|&k| got.knots[k] != sent.knots[k]) {
        panic!(
            "{who}: {} knot {k} differs:\n got {:?}\nsent {:?}",
            sent.plan_id, got.knots[k], sent.knots[k]
        );
    }
    let (mut got_rest, mut sent_rest) = (got.clone(), sent.clone());
    got_rest.knots.clear();
    sent_rest.knots.clear();
    assert_eq!(
        got_rest, sent_rest,
        "{who}: {} outside the knots",
        sent.plan_id
    );
}

/// Independent checks of a received trajectory against docs/conventions.md,
/// written here from the formulas (not with the planner's own verification).
pub mod physics {
    use centroidal_msgs::messages as msg;

    type V = [f64; 3];
    const G: V = [0.0, 0.0, -9.81];

    fn v(p: &msg::Point) -> V {
        [p.x, p.y, p.z]
    }
    fn w(p: &msg::Vector3) -> V {
        [p.x, p.y, p.z]
    }
    fn add(a: V, b: V) -> V {
        [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
    }
    fn sub(a: V, b: V) -> V {
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }
    fn scale(s: f64, a: V) -> V {
        [s * a[0], s * a[1], s * a[2]]
    }
    fn cross(a: V, b: V) -> V {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    }
    fn max_abs(a: V) -> f64 {
        a.iter().fold(0.0f64, |m, x| m.max(x.abs()))
    }

    /// Rotates a world vector into the frame of the quaternion (x, y, z, w).
    fn to_local(q: &msg::Quaternion, a: V) -> V {
        // Normalised first, as the planner does: scenario quaternions have six digits
        // (|q| - 1 up to 3e-7), and an optimum on a cone's boundary would otherwise
        // seem to leave it by 1e-6 body weights.
        let n = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
        let (x, y, z, s) = (q.x / n, q.y / n, q.z / n, q.w / n);
        // Rows of R (body axes in world coordinates) applied as R^T a.
        let r = [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - s * z),
                2.0 * (x * z + s * y),
            ],
            [
                2.0 * (x * y + s * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - s * x),
            ],
            [
                2.0 * (x * z - s * y),
                2.0 * (y * z + s * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ];
        [
            r[0][0] * a[0] + r[1][0] * a[1] + r[2][0] * a[2],
            r[0][1] * a[0] + r[1][1] * a[1] + r[2][1] * a[2],
            r[0][2] * a[0] + r[1][2] * a[1] + r[2][2] * a[2],
        ]
    }

    /// Largest mismatch between each knot and the exact (zero-order hold) integration
    /// of the previous one: m, m/s, and L2 per unit mass.
    pub fn dynamics_residual(t: &msg::CentroidalTrajectory, plan: &msg::ContactPlan) -> f64 {
        let m = plan.mass;
        let centre = |name: &str| {
            plan.contacts
                .iter()
                .find(|c| c.name == name)
                .map(|c| v(&c.pose.position))
                .expect("a contact of the plan")
        };
        let positions: Vec<V> = t.contact_names.iter().map(|n| centre(n)).collect();
        let mut worst = 0.0f64;
        for pair in t.knots.windows(2) {
            let (k0, k1) = (&pair[0], &pair[1]);
            let dt = k1.time_from_start.seconds() - k0.time_from_start.seconds();
            let (r, rd) = (v(&k0.com), w(&k0.com_velocity));
            let l2 = add(w(&k0.angular_momentum), scale(m, cross(r, rd)));
            let mut force = [0.0; 3];
            let mut torque = [0.0; 3];
            for (wr, p) in k0.wrenches.iter().zip(&positions) {
                force = add(force, w(&wr.force));
                torque = add(torque, add(w(&wr.torque), cross(*p, w(&wr.force))));
            }
            let a = add(scale(1.0 / m, force), G);
            let r1 = add(add(r, scale(dt, rd)), scale(dt * dt / 2.0, a));
            let rd1 = add(rd, scale(dt, a));
            let lever = add(
                add(scale(dt, r), scale(dt * dt / 2.0, rd)),
                scale(dt * dt * dt / 6.0, a),
            );
            let l21 = add(add(l2, scale(dt, torque)), scale(m, cross(lever, G)));
            let (gr, grd) = (v(&k1.com), w(&k1.com_velocity));
            let gl2 = add(w(&k1.angular_momentum), scale(m, cross(gr, grd)));
            worst = worst
                .max(max_abs(sub(r1, gr)))
                .max(max_abs(sub(rd1, grd)))
                .max(max_abs(sub(l21, gl2)) / m);
        }
        worst
    }

    /// Largest violation, in body weights, of the linear friction pyramid (mu / sqrt 2)
    /// and of the centre-of-pressure bounds of each rectangle, over all wrenches.
    pub fn cone_violation(t: &msg::CentroidalTrajectory, plan: &msg::ContactPlan) -> f64 {
        let weight = plan.mass * 9.81;
        let mut worst = 0.0f64;
        for knot in &t.knots {
            for (name, wr) in t.contact_names.iter().zip(&knot.wrenches) {
                let c = plan.contacts.iter().find(|c| &c.name == name).unwrap();
                let q = &c.pose.orientation;
                let f = to_local(q, w(&wr.force));
                let tau = to_local(q, w(&wr.torque));
                let mu = c.friction_coefficient / 2f64.sqrt();
                let mut rows = vec![-f[2], f[0].abs() - mu * f[2], f[1].abs() - mu * f[2]];
                if c.contact_type == msg::Contact::SURFACE {
                    rows.push(tau[0].abs() - c.half_length_y * f[2]);
                    rows.push(tau[1].abs() - c.half_length_x * f[2]);
                }
                for r in rows {
                    worst = worst.max(r / weight);
                }
            }
        }
        worst
    }

    /// Nanoseconds of a ROS time.
    pub fn ns(t: &msg::Time) -> i64 {
        t.sec as i64 * 1_000_000_000 + t.nanosec as i64
    }

    /// Nanoseconds of a duration.
    pub fn duration_ns(d: &msg::Duration) -> i64 {
        d.sec as i64 * 1_000_000_000 + d.nanosec as i64
    }

    /// Largest difference between knot 0 and a state (CoM, velocity, momentum).
    pub fn start_error(t: &msg::CentroidalTrajectory, s: &msg::CentroidalState) -> f64 {
        let k = &t.knots[0];
        max_abs(sub(v(&k.com), v(&s.com)))
            .max(max_abs(sub(w(&k.com_velocity), w(&s.com_velocity))))
            .max(max_abs(sub(w(&k.angular_momentum), w(&s.angular_momentum))))
    }

    /// The CoM velocity of the last knot (the plan ends at rest).
    pub fn final_speed(t: &msg::CentroidalTrajectory) -> f64 {
        max_abs(w(&t.knots.last().unwrap().com_velocity))
    }
}

impl NodeProcess {
    /// Waits until the node's log contains `needle` (the log is the node's stderr, a
    /// file); returns the log. Panics with the log after `limit`.
    pub fn wait_for_log(&mut self, needle: &str, limit: Duration) -> String {
        let start = Instant::now();
        loop {
            let log = self.log();
            if log.contains(needle) {
                return log;
            }
            self.assert_alive();
            assert!(
                start.elapsed() < limit,
                "no {needle:?} in the node's log within {limit:?}:\n{log}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}
