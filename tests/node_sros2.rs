//! The node under SROS2 (DDS-Security), end to end on loopback, as a child process
//! (`centroidal node --enclave /centroidal_planner` with ROS_SECURITY_ENABLE=true,
//! ROS_SECURITY_STRATEGY=Enforce, ROS_SECURITY_KEYSTORE), against ros2-client peers
//! (RustDDS to RustDDS) and Fast DDS 2.9 peers (tests/fastdds/peer.cpp with Fast DDS's
//! builtin security plugins), keystores made by scripts/sros2-keystore.sh (openssl):
//!
//! - a peer with the robot stack's enclave plans through the node (plan and state in,
//!   trajectory out, checked) and sets a parameter through the parameter services;
//! - a peer without security, one whose certificate another CA signed, and one with
//!   an expired certificate get no trajectory, and their plans are not answered (the
//!   authorised peer sees no trajectory for their plan ids, the node logs none);
//! - a peer whose permissions do not allow publishing the plan, or reading the
//!   trajectory, cannot create that writer or reader (a Fast DDS one keeps the rest:
//!   its states and parameters are its to send, the plan of the one without the
//!   trajectory's permission is planned);
//! - on the wire (a capture of every interface), the authorised plan's id is never in
//!   plaintext under ENCRYPT, and is under SIGN (the capture's control);
//! - the node's recording holds the authorised peers' plans and their trajectories,
//!   decrypted, says the session was secured, and holds no key or certificate (RustDDS
//!   and Fast DDS robot stacks);
//! - fragmented samples (~100 kB and ~1 MB trajectories) arrive intact, field by field,
//!   from secure RustDDS to secure Fast DDS, Fast DDS to RustDDS, and RustDDS to RustDDS;
//!   so do fragmented MarkerArrays whose length is not a multiple of 4 (~150 kB, ~1 MB),
//!   RustDDS to Fast DDS and Fast DDS to RustDDS;
//! - the authentication handshake completes with a Fast DDS peer that answers late
//!   (stopped for 15 s right after RustDDS's request, past its ten fast resends);
//! - Enforce refuses bad enclaves at start, naming the file; Permissive starts
//!   unsecured and says so.

use centroidal_msgs::{cdr, messages as msg};
use centroidal_record::scan::{self, Event};
use centroidal_session::Scenario;
use ros2_client::rcl_interfaces::{SetParametersRequest, SetParametersResponse};
use ros2_client::{
    ContextOptions, Name, Parameter, ParameterValue, QosProfile, ServiceMapping, ServiceTypeName,
};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

mod node_support;
use node_support::peers::{self, said, wait_line, PeerProcess, RosPeer};
use node_support::trajectories::big_trajectory;
use node_support::{
    assert_intact, random_domain, repo, run_to_completion, NodeProcess, PlannerPeer,
};

/// Two keystores (the second has another CA) with the enclaves the tests use.
struct Keystores {
    root: PathBuf,
    main: PathBuf,
    other: PathBuf,
}

impl Keystores {
    fn new(tag: &str, protection: &str) -> Keystores {
        Keystores::with_metadata(tag, protection, protection)
    }

    fn with_metadata(tag: &str, protection: &str, metadata: &str) -> Keystores {
        let root =
            std::env::temp_dir().join(format!("centroidal-sros2-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let main = root.join("keystore");
        let other = root.join("other_ca");
        let script = repo().join("scripts/sros2-keystore.sh");
        let run = |args: &[&str]| {
            let out = Command::new(&script).args(args).output().unwrap();
            assert!(
                out.status.success(),
                "sros2-keystore.sh {args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        };
        let m = main.to_str().unwrap();
        let kinds = [
            "--protection",
            protection,
            "--metadata-protection",
            metadata,
        ];
        run(&[&kinds[..], &[m]].concat());
        run(&[&kinds[..], &[other.to_str().unwrap()]].concat());
        run(&["enclave", m, "/robot_no_plan", "robot_no_plan"]);
        run(&["enclave", m, "/robot_no_trajectory", "robot_no_trajectory"]);
        run(&["--expired", "enclave", m, "/expired", "robot"]);
        Keystores { root, main, other }
    }

    fn enclave(keystore: &Path, name: &str) -> PathBuf {
        keystore.join("enclaves").join(name.trim_start_matches('/'))
    }
}

impl Drop for Keystores {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

fn secure_env(keystore: &Path, strategy: &'static str) -> Vec<(&'static str, String)> {
    vec![
        ("ROS_SECURITY_ENABLE", "true".to_string()),
        ("ROS_SECURITY_STRATEGY", strategy.to_string()),
        ("ROS_SECURITY_KEYSTORE", keystore.display().to_string()),
    ]
}

fn start_node(domain: u16, name: &str, extra: &[&str], env: &[(&str, String)]) -> NodeProcess {
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    NodeProcess::start_with_env(domain, name, extra, &env)
}

fn secure_options(domain: u16, enclave_dir: &Path) -> ContextOptions {
    peers::participant_options(domain, Some(enclave_dir))
}

fn wait_for(node: &NodeProcess, what: &str, limit: Duration, mut f: impl FnMut() -> bool) {
    let start = Instant::now();
    while !f() {
        assert!(
            start.elapsed() < limit,
            "{what}: not within {limit:?}:\nnode log:\n{}",
            node.log()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn state(scenario: &Scenario) -> msg::CentroidalState {
    let mut state = scenario.state.clone();
    state.header.stamp = msg::Time {
        sec: 500,
        nanosec: 0,
    };
    state
}

/// Publishes the plan (as `plan_id`) and the state, repeating the state, for `limit`;
/// returns the trajectory for it if one came.
fn try_plan(
    peer: &PlannerPeer,
    scenario: &Scenario,
    plan_id: &str,
    limit: Duration,
) -> Option<msg::CentroidalTrajectory> {
    let mut plan = scenario.plan.clone();
    plan.plan_id = plan_id.into();
    let _ = peer.plan_writer.publish(plan);
    let start = Instant::now();
    let mut last_state = Instant::now() - Duration::from_secs(1);
    while start.elapsed() < limit {
        if last_state.elapsed() > Duration::from_millis(200) {
            let _ = peer.state_writer.publish(state(scenario));
            last_state = Instant::now();
        }
        while let Ok(Some((t, _))) = peer.reader.take() {
            if t.plan_id == plan_id {
                return Some(t);
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

/// SetParameters time_step = 0.05, retried each second for 30 s until answered.
fn set_time_step_over_security(
    client: &ros2_client::Client<SetParametersRequest, SetParametersResponse>,
    node: &NodeProcess,
) {
    let request = || SetParametersRequest {
        parameter: vec![Parameter {
            name: "time_step".into(),
            value: ParameterValue::Double(0.05),
        }
        .into()],
    };
    let start = Instant::now();
    let reply = 'outer: loop {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no SetParameters reply:\n{}",
            node.log()
        );
        let id = client.send_request(request()).unwrap();
        let sent = Instant::now();
        while sent.elapsed() < Duration::from_secs(1) {
            match client.receive_response() {
                Ok(Some((rid, response))) if rid == id => break 'outer response,
                Ok(Some((rid, _))) => eprintln!("reply to another request {rid:?}"),
                Ok(None) => {}
                Err(e) => eprintln!("SetParameters reply: {e:?}"),
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    };
    assert!(reply.results[0].successful, "{}", reply.results[0].reason);
}

/// Every packet on this machine's interfaces (loopback included) while it runs, searched
/// for a needle: a raw AF_PACKET socket (needs root or CAP_NET_RAW, as tcpdump does).
struct Capture {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<(usize, usize, usize)>>,
}

impl Capture {
    fn start(needle: &[u8]) -> Capture {
        use std::sync::atomic::{AtomicBool, Ordering};
        // SAFETY: plain socket(2)/setsockopt(2)/recv(2)/close(2) on a descriptor this
        // function owns, into a buffer of the length passed.
        let fd = unsafe {
            libc::socket(
                libc::AF_PACKET,
                libc::SOCK_RAW,
                (libc::ETH_P_ALL as u16).to_be() as i32,
            )
        };
        assert!(
            fd >= 0,
            "a raw packet socket for the capture needs root or CAP_NET_RAW: {}",
            std::io::Error::last_os_error()
        );
        let timeout = libc::timeval {
            tv_sec: 0,
            tv_usec: 100_000,
        };
        unsafe {
            libc::setsockopt(
                fd,
                libc::SOL_SOCKET,
                libc::SO_RCVTIMEO,
                &timeout as *const _ as *const libc::c_void,
                std::mem::size_of::<libc::timeval>() as u32,
            )
        };
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let stopped = std::sync::Arc::clone(&stop);
        let needle = needle.to_vec();
        let thread = std::thread::spawn(move || {
            let mut buffer = vec![0u8; 1 << 16];
            let (mut packets, mut bytes, mut hits) = (0, 0, 0);
            while !stopped.load(Ordering::SeqCst) {
                let n = unsafe {
                    libc::recv(
                        fd,
                        buffer.as_mut_ptr() as *mut libc::c_void,
                        buffer.len(),
                        0,
                    )
                };
                if n > 0 {
                    let packet = &buffer[..n as usize];
                    packets += 1;
                    bytes += packet.len();
                    if packet.windows(needle.len()).any(|w| w == needle.as_slice()) {
                        hits += 1;
                    }
                }
            }
            unsafe { libc::close(fd) };
            (packets, bytes, hits)
        });
        Capture {
            stop,
            thread: Some(thread),
        }
    }

    /// (packets, bytes, packets holding the needle)
    fn finish(mut self) -> (usize, usize, usize) {
        self.stop.store(true, std::sync::atomic::Ordering::SeqCst);
        self.thread.take().unwrap().join().unwrap()
    }
}

fn service_qos() -> QosProfile {
    QosProfile::publisher_default().history(ros2_client::qos::History::KeepLast { depth: 1 })
}

/// RustDDS's and ros2-client's log (info and above, with the secure discovery's debug
/// lines) on stderr with SROS2_DEBUG set; and, always, the remote participants to which
/// a participant of this process sent an authentication handshake request, and those
/// it authenticated ([`handshake_logged`]).
struct DebugLog;
const HANDSHAKE_REQUEST: &str = "Sending a handshake request message to remote participant ";
const AUTHENTICATED: &str = "Authenticated successfully Participant ";
static HANDSHAKE_LOG: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
impl log::Log for DebugLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Info
            || (m.target().contains("secure_discovery") && m.level() <= log::Level::Debug)
    }
    fn log(&self, r: &log::Record) {
        if !self.enabled(r.metadata()) {
            return;
        }
        if r.target().contains("secure_discovery") {
            let text = r.args().to_string();
            if text.starts_with(HANDSHAKE_REQUEST) || text.starts_with(AUTHENTICATED) {
                HANDSHAKE_LOG.lock().unwrap().push(text);
            }
        }
        if std::env::var("SROS2_DEBUG").is_ok() {
            eprintln!(
                "{:.3} {} {} {}",
                node_support::wall_time(),
                r.level(),
                r.target(),
                r.args()
            );
        }
    }
    fn flush(&self) {}
}
static DEBUG_LOG: DebugLog = DebugLog;

fn secure_node_serves_only_authorised_peers(protection: &str, offset: u16, set_parameters: bool) {
    secure_node_serves(protection, protection, offset, set_parameters)
}

/// Installs [`DebugLog`].
fn debug_log() {
    let _ = log::set_logger(&DEBUG_LOG);
    log::set_max_level(log::LevelFilter::Debug);
}

/// Whether a participant of this process has logged `what` ([`HANDSHAKE_REQUEST`] or
/// [`AUTHENTICATED`]) for the remote participant of this GUID prefix (24 hex digits,
/// RustDDS's form).
fn handshake_logged(what: &str, prefix: &str) -> bool {
    let line = format!("{what}{prefix}");
    HANDSHAKE_LOG.lock().unwrap().contains(&line)
}

fn secure_node_serves(protection: &str, metadata: &str, offset: u16, set_parameters: bool) {
    debug_log();
    let keys = Keystores::with_metadata(
        // Its own per test: the tests of this process run at once.
        &format!("{protection}-{metadata}-{offset}").to_lowercase(),
        protection,
        metadata,
    );
    let domain = random_domain(offset);
    // The plan's id travels in the plan and in every trajectory: on the wire it must
    // not be readable where the governance encrypts the data (it is where it only
    // signs, which shows that the capture sees the traffic).
    // Its own per test: the tests of this process run at once, and the capture sees
    // all of them (another test's SIGN traffic holds its own id in plaintext).
    let authorised_id = format!(
        "sros2_authorised_{}_{}_{offset}_{}",
        protection.to_lowercase(),
        metadata.to_lowercase(),
        std::process::id()
    );
    let capture = Capture::start(authorised_id.as_bytes());
    let record = keys.root.join("session.mcap");
    let node = start_node(
        domain,
        &format!("sros2-{protection}"),
        &[
            "--enclave",
            "/centroidal_planner",
            "--record",
            record.to_str().unwrap(),
        ],
        &secure_env(&keys.main, "Enforce"),
    );
    wait_for(
        &node,
        "the node's security line",
        Duration::from_secs(30),
        || {
            node.log()
                .contains("DDS-Security on (SROS2): enclave /centroidal_planner")
        },
    );
    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();

    // The authorised robot stack: plans, and sets a parameter.
    let mut robot = PlannerPeer::try_with_options(
        secure_options(domain, &Keystores::enclave(&keys.main, "/robot_stack")),
        "sros2_robot",
        Some(10),
    )
    .unwrap();
    let client = robot
        .node
        .create_client::<SetParametersRequest, SetParametersResponse>(
            ServiceMapping::Enhanced,
            &Name::new("/centroidal_planner", "set_parameters").unwrap(),
            &ServiceTypeName::new("rcl_interfaces", "SetParameters"),
            service_qos(),
            service_qos(),
        )
        .unwrap();
    robot.spin();
    wait_for(
        &node,
        "the node's state reader matched the robot",
        Duration::from_secs(60),
        || robot.state_writer.get_subscription_count(&robot.node) > 0,
    );
    let t = try_plan(&robot, &scenario, &authorised_id, Duration::from_secs(60))
        .unwrap_or_else(|| panic!("no trajectory for the authorised peer:\n{}", node.log()));
    assert_eq!(
        t.status,
        msg::CentroidalTrajectory::CONVERGED,
        "{}",
        t.message
    );
    {
        use node_support::physics::*;
        assert!(
            start_error(&t, &state(&scenario)) < 1e-8,
            "knot 0 is not the state"
        );
        assert!(dynamics_residual(&t, &scenario.plan) < 1e-6);
        assert!(cone_violation(&t, &scenario.plan) < 1e-6);
    }
    let (packets, bytes, hits) = capture.finish();
    eprintln!(
        "capture ({protection} data): {packets} packets, {bytes} bytes, {hits} with the plan id {authorised_id}"
    );
    assert!(packets > 0, "the capture saw nothing");
    if protection == "ENCRYPT" {
        assert_eq!(hits, 0, "the plan id in plaintext on the wire");
    } else {
        assert!(
            hits > 0,
            "SIGN leaves the data readable: the capture missed it"
        );
    }
    if set_parameters {
        set_time_step_over_security(&client, &node);
        let t = try_plan(
            &robot,
            &scenario,
            "sros2_after_set",
            Duration::from_secs(60),
        )
        .unwrap_or_else(|| panic!("no second trajectory:\n{}", node.log()));
        let spacing = t.knots[1].time_from_start.seconds() - t.knots[0].time_from_start.seconds();
        assert!(
            (spacing - 0.05).abs() < 1e-9,
            "time_step not applied: {spacing}"
        );
        return;
    }

    // Peers that must get nothing, each with plans of their own id.
    let intruders: Vec<(&str, ContextOptions)> = vec![
        ("unsecured", ContextOptions::new().domain_id(domain)),
        (
            "other_ca",
            secure_options(domain, &Keystores::enclave(&keys.other, "/robot_stack")),
        ),
        (
            "expired",
            secure_options(domain, &Keystores::enclave(&keys.main, "/expired")),
        ),
    ];
    let mut report = Vec::new();
    for (name, options) in intruders {
        let peer = match PlannerPeer::try_with_options(options, &format!("sros2_{name}"), Some(10))
        {
            Ok(p) => p,
            Err(e) => {
                // Refused locally: cannot be on the domain at all.
                report.push(format!("{name}: participant refused locally ({e})"));
                continue;
            }
        };
        let plan_id = format!("sros2_intruder_{name}");
        let got = try_plan(&peer, &scenario, &plan_id, Duration::from_secs(8));
        // Nor does the authorised peer see an answer to it.
        let mut answered = false;
        while let Ok(Some((t, _))) = robot.reader.take() {
            answered |= t.plan_id == plan_id;
        }
        let logged = node.log().contains(&plan_id);
        report.push(format!(
            "{name}: trajectory received {}, plan answered {}, matched the node's plan reader {}",
            got.is_some(),
            answered || logged,
            peer.plan_writer.get_subscription_count(&peer.node) > 0
        ));
        assert!(
            got.is_none() && !answered && !logged,
            "{name} got through:\n{}\nnode log:\n{}",
            report.join("\n"),
            node.log()
        );
    }
    // Authenticated, but the permissions lack the plan writer or the trajectory reader:
    // RustDDS refuses to create them.
    for (enclave, topic) in [
        ("/robot_no_plan", "rt/centroidal/contact_plan"),
        ("/robot_no_trajectory", "rt/centroidal/trajectory"),
    ] {
        match PlannerPeer::try_with_options(
            secure_options(domain, &Keystores::enclave(&keys.main, enclave)),
            &format!("sros2_{}", enclave.trim_start_matches('/')),
            None,
        ) {
            Ok(_) => panic!("{enclave}: {topic} was allowed"),
            Err(e) => {
                assert!(
                    e.contains("not allowed by security") && e.contains(topic),
                    "{enclave}: {e}"
                );
                report.push(format!("{enclave}: {e}"));
            }
        }
    }
    eprintln!("{protection}:\n{}", report.join("\n"));
    drop(client);
    drop(robot);
    let log = node.terminate(Duration::from_secs(15));
    assert!(log.contains("shutting down"), "{log}");

    // The recording: what the node received and sent, decrypted (the authorised plan
    // and its trajectory), its metadata saying the session was secured, and no key or
    // certificate in the file.
    let recorded = check_secure_recording(
        &record,
        &Keystores::enclave(&keys.main, "/centroidal_planner"),
    );
    assert!(recorded.plans.contains(&authorised_id), "{recorded:?}");
    assert!(
        recorded.trajectories.contains(&authorised_id),
        "{recorded:?}"
    );
    assert!(
        !recorded.plans.iter().any(|p| p.contains("intruder")),
        "{recorded:?}"
    );
}

/// The plan ids of the plans and trajectories a secure session recorded.
#[derive(Debug)]
struct Recorded {
    plans: Vec<String>,
    trajectories: Vec<String>,
}

/// The output of `openssl ARGS` (the enclave's key and certificate in DER, for the
/// recording's check).
fn openssl(args: &[&str]) -> Vec<u8> {
    let out = Command::new("openssl").args(args).output().unwrap();
    assert!(
        out.status.success(),
        "openssl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// Reads a recording of the secure node (enclave `enclave`): every record decodes, the
/// `centroidal` metadata say the session was secured, and nothing in it (messages,
/// metadata, attachments) holds PEM text, the enclave's certificate or private key in
/// DER, or the private key's 32-byte scalar.
fn check_secure_recording(record: &Path, enclave: &Path) -> Recorded {
    let key = enclave.join("key.pem");
    let cert = enclave.join("cert.pem");
    let key_der = openssl(&["pkey", "-in", key.to_str().unwrap(), "-outform", "DER"]);
    let cert_der = openssl(&["x509", "-in", cert.to_str().unwrap(), "-outform", "DER"]);
    // The EC private key's scalar: the 32 bytes after the OCTET STRING tag 04 20 of
    // its SEC1 form.
    let sec1 = openssl(&["ec", "-in", key.to_str().unwrap(), "-outform", "DER"]);
    let at = sec1
        .windows(2)
        .position(|w| w == [0x04, 0x20])
        .expect("an EC private key");
    let scalar = sec1[at + 2..at + 34].to_vec();
    let secrets: Vec<(&str, Vec<u8>)> = vec![
        ("PEM text", b"-----BEGIN".to_vec()),
        ("the private key (DER)", key_der),
        ("the certificate (DER)", cert_der),
        ("the private key's scalar", scalar),
    ];
    let mut found = Vec::new();
    let mut check = |what: &str, bytes: &[u8]| {
        for (name, secret) in &secrets {
            if bytes.windows(secret.len()).any(|w| w == secret.as_slice()) {
                found.push(format!("{name} in {what}"));
            }
        }
    };
    let mut recorded = Recorded {
        plans: Vec::new(),
        trajectories: Vec::new(),
    };
    let mut security = Vec::new();
    scan::scan(record, |e| {
        match &e {
            Event::Message(m) => check(&format!("a message on {}", m.channel.topic), &m.data),
            Event::Metadata(m) => {
                for (k, v) in &m.metadata {
                    check(&format!("metadata {} {k}", m.name), v.as_bytes());
                }
            }
            Event::Attachment(a) => check(&format!("attachment {}", a.name), &a.data),
            _ => {}
        }
        match e {
            Event::Message(m) if m.channel.topic == "/centroidal/contact_plan" => recorded
                .plans
                .push(cdr::from_cdr::<msg::ContactPlan>(&m.data).unwrap().plan_id),
            Event::Message(m) if m.channel.topic == "/centroidal/trajectory" => {
                recorded.trajectories.push(
                    cdr::from_cdr::<msg::CentroidalTrajectory>(&m.data)
                        .unwrap()
                        .plan_id,
                )
            }
            Event::Metadata(m) if m.name == "centroidal" => {
                security.push(m.metadata.get("dds_security").cloned())
            }
            _ => {}
        }
        Ok(())
    })
    .unwrap();
    assert!(
        !security.is_empty()
            && security.iter().all(|s| s.as_deref()
                == Some("SROS2 enclave /centroidal_planner (CN=/centroidal_planner): the messages are recorded decrypted")),
        "{security:?}"
    );
    assert!(found.is_empty(), "in the recording: {found:?}");
    recorded
}

#[test]
fn secure_node_encrypt_serves_only_authorised_peers() {
    secure_node_serves_only_authorised_peers("ENCRYPT", 0, false);
}

#[test]
fn secure_node_sign_serves_only_authorised_peers() {
    secure_node_serves_only_authorised_peers("SIGN", 1, false);
}

/// SetParameters over DDS-Security: the request reaches the node and is applied, and
/// the reply (a 17-byte CDR payload, not a multiple of 4) reaches the client. It did
/// not before the RustDDS patch rustdds-0.15.1-security-payload-padding.patch: the
/// client's participant took the DATA submessage's alignment padding for the end of
/// the CryptoFooter and refused every reply ("The ring crypto library gives
/// 'Unspecified' error"), ENCRYPT and SIGN alike.
#[test]
fn secure_set_parameters_reply_reaches_the_client() {
    secure_node_serves_only_authorised_peers("ENCRYPT", 4, true);
}

/// The same with the submessages unprotected (metadata_protection_kind NONE) and the
/// data still encrypted: the payload's own protection alone.
#[test]
fn secure_set_parameters_reply_without_metadata_protection() {
    secure_node_serves("ENCRYPT", "NONE", 5, true);
}

/// (plan answered, trajectory received, parameter set)
type Outcome = (bool, bool, bool);

/// The secure node against Fast DDS peers, each a process of its own: the authorised
/// robot stack runs the peer's whole session (plan and state in, trajectory checked,
/// replan, invalid plan, SetParameters refused and accepted, a plan at the new
/// spacing) while the wire is captured; then, all at once, peers that must not get
/// through probe the node for a few seconds (their plan under their own id, states,
/// SetParameters time_step with a value of their own).
fn secure_node_serves_fast_dds_peers(protection: &str, offset: u16) {
    let keys = Keystores::new(
        &format!("fastdds-{}", protection.to_lowercase()),
        protection,
    );
    let domain = random_domain(offset);
    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let (plan, state_file) = (keys.root.join("plan.cdr"), keys.root.join("state.cdr"));
    std::fs::write(&plan, cdr::to_cdr(&scenario.plan)).unwrap();
    std::fs::write(&state_file, cdr::to_cdr(&state(&scenario))).unwrap();
    let record = keys.root.join("session.mcap");
    let node = start_node(
        domain,
        &format!("sros2-fastdds-{protection}"),
        &[
            "--enclave",
            "/centroidal_planner",
            "--record",
            record.to_str().unwrap(),
        ],
        &secure_env(&keys.main, "Enforce"),
    );
    wait_for(
        &node,
        "the node's security line",
        Duration::from_secs(30),
        || {
            node.log()
                .contains("DDS-Security on (SROS2): enclave /centroidal_planner")
        },
    );

    // The authorised robot stack.
    // Its own per test (the capture sees the other tests of this process too).
    let suffix = format!(
        "_sros2_{}_{}",
        protection.to_lowercase(),
        std::process::id()
    );
    let needle = format!("fastdds_peer_good_1{suffix}");
    let capture = Capture::start(needle.as_bytes());
    let robot_stack = Keystores::enclave(&keys.main, "/robot_stack");
    let mut session = peers::fastdds(&["session"], domain, Some(&robot_stack));
    session
        .args([&plan, &state_file])
        .env("CENTROIDAL_FASTDDS_PLAN_SUFFIX", &suffix);
    let limit = Duration::from_secs(120);
    let (status, out, err) = run_to_completion(session, limit);
    let (packets, bytes, hits) = capture.finish();
    assert!(
        status.is_some_and(|s| s.success()) && out.contains("\nPASS"),
        "the authorised Fast DDS peer failed ({status:?}):\n{out}\n{err}\nnode log:\n{}",
        node.log()
    );
    eprintln!("{protection}, Fast DDS /robot_stack:\n{out}");
    eprintln!(
        "capture ({protection} data): {packets} packets, {bytes} bytes, {hits} with the plan id {needle}"
    );
    assert!(packets > 0, "the capture saw nothing");
    if protection == "ENCRYPT" {
        assert_eq!(hits, 0, "the plan id in plaintext on the wire");
    } else {
        assert!(
            hits > 0,
            "SIGN leaves the data readable: the capture missed it"
        );
    }

    // The others, at once. (name, enclave, what it may do: plan answered, trajectory
    // received, parameter set)
    let probes: Vec<(&str, Option<PathBuf>, Outcome)> = vec![
        ("unsecured", None, (false, false, false)),
        (
            "other_ca",
            Some(Keystores::enclave(&keys.other, "/robot_stack")),
            (false, false, false),
        ),
        (
            "expired",
            Some(Keystores::enclave(&keys.main, "/expired")),
            (false, false, false),
        ),
        // Authenticated, and allowed everything but publishing the plan (its states and
        // parameters are its to send).
        (
            "no_plan",
            Some(Keystores::enclave(&keys.main, "/robot_no_plan")),
            (false, false, true),
        ),
        // Allowed everything but reading the trajectory: its plan is planned, it cannot
        // see the answer.
        (
            "no_trajectory",
            Some(Keystores::enclave(&keys.main, "/robot_no_trajectory")),
            (true, false, true),
        ),
    ];
    // Six secure handshakes at once on two cores: in a full CI run (2026-12-22) the
    // no_trajectory probe had matched no endpoint after 10 s, so each gets 20.
    let seconds = 20;
    let probe = |i: usize, name: &str, enclave: Option<&Path>| {
        let mut c = peers::fastdds(&["probe"], domain, enclave);
        c.args([&plan, &state_file])
            .arg(format!("fastdds_probe_{name}{suffix}"))
            .arg(seconds.to_string())
            .arg(format!("{}", 0.041 + 0.001 * i as f64));
        c
    };
    let children: Vec<_> = probes
        .iter()
        .enumerate()
        .map(|(i, (name, enclave, _))| {
            let c = probe(i, name, enclave.as_deref());
            std::thread::spawn(move || run_to_completion(c, Duration::from_secs(60)))
        })
        .collect();
    let mut outputs: Vec<_> = children.into_iter().map(|c| c.join().unwrap()).collect();
    // An authenticated probe that matched none of the node's endpoints never completed
    // its handshake: twice in about twelve full CI runs (2026-12-22), always the
    // no_trajectory probe, whose permissions make Fast DDS refuse one of its own
    // readers while the six handshakes run. That stall is a defect of its own (issue 17,
    // not yet found); this test is about what authenticated peers may do, so such a
    // probe runs once more, alone, and the report says so. Its plan id and parameter
    // value are the same: with nothing matched, the node received nothing of the first.
    let mut retried = Vec::new();
    for (i, (name, enclave, expected)) in probes.iter().enumerate() {
        let unmatched = outputs[i]
            .1
            .lines()
            .any(|l| l.starts_with("PROBE matched=0 "));
        if (expected.0 || expected.2) && unmatched {
            retried.push(format!(
                "{protection} {name}: matched nothing of the node in {seconds} s with six handshakes at once; run again alone"
            ));
            outputs[i] =
                run_to_completion(probe(i, name, enclave.as_deref()), Duration::from_secs(60));
        }
    }
    let log = node.terminate(Duration::from_secs(15));
    let mut report = vec![format!(
        "{protection} /robot_stack (Fast DDS): plan answered true, trajectory received true, parameter set true"
    )];
    report.extend(retried);
    let mut wrong = Vec::new();
    for (i, ((name, _, expected), (status, out, err))) in probes.iter().zip(&outputs).enumerate() {
        let line = out
            .lines()
            .find(|l| l.starts_with("PROBE"))
            .unwrap_or_else(|| panic!("{name}: no PROBE line ({status:?}):\n{out}\n{err}"));
        let plan_id = format!("fastdds_probe_{name}{suffix}");
        let answered = log.contains(&plan_id);
        let trajectory = line.contains("trajectory=1");
        let value = format!("Double({})", 0.041 + 0.001 * i as f64);
        let set = log.contains(&format!("parameter time_step = {value}"));
        let refused: Vec<&str> = out.lines().filter(|l| l.starts_with("ENDPOINT")).collect();
        report.push(format!(
            "{protection} {name} (Fast DDS): plan answered {answered}, trajectory received {trajectory}, parameter set {set} [{line}; {}]",
            refused.join(", ")
        ));
        if (answered, trajectory, set) != *expected {
            wrong.push(format!("{name}: expected {expected:?}"));
        }
        // The endpoint that its permissions leave out, which Fast DDS's own access
        // control must refuse to create: the peer says so on a line of its own (a
        // refused participant has no endpoints to refuse, and is no such refusal).
        let denied = match *name {
            "no_plan" => Some("plan_writer"),
            "no_trajectory" => Some("trajectory_reader"),
            _ => None,
        };
        if let Some(endpoint) = denied {
            if line == "PROBE participant refused" {
                wrong.push(format!("{name}: its participant was refused"));
            } else if !refused.contains(&format!("ENDPOINT {endpoint} refused").as_str()) {
                wrong.push(format!("{name}: its {endpoint} was created"));
            }
        }
    }
    eprintln!("{}", report.join("\n"));
    assert!(
        wrong.is_empty(),
        "{}\n{}\nnode log:\n{log}",
        wrong.join("\n"),
        report.join("\n")
    );

    // The recording: the Fast DDS robot stack's plans and the node's trajectories for
    // them, decrypted; the plan of the one peer allowed to plan without reading the
    // trajectory, not those of the others; no key or certificate.
    let recorded = check_secure_recording(
        &record,
        &Keystores::enclave(&keys.main, "/centroidal_planner"),
    );
    for id in [
        "fastdds_peer_good_1",
        "fastdds_peer_invalid",
        "fastdds_peer_good_2",
    ] {
        let id = format!("{id}{suffix}");
        assert!(recorded.plans.contains(&id), "{id}: {recorded:?}");
        assert!(recorded.trajectories.contains(&id), "{id}: {recorded:?}");
    }
    for (name, _, (answered, _, _)) in &probes {
        let id = format!("fastdds_probe_{name}{suffix}");
        assert_eq!(
            recorded.plans.contains(&id),
            *answered,
            "{name}: its plan recorded: {recorded:?}"
        );
    }
}

#[test]
fn secure_node_encrypt_serves_only_authorised_fast_dds_peers() {
    secure_node_serves_fast_dds_peers("ENCRYPT", 6);
}

#[test]
fn secure_node_sign_serves_only_authorised_fast_dds_peers() {
    secure_node_serves_fast_dds_peers("SIGN", 7);
}

/// `centroidal node` with this environment; (exit status or None if still running
/// after `limit`, stderr).
fn run_node(env: &[(&str, String)], args: &[&str], limit: Duration) -> (Option<i32>, String) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_centroidal"));
    command
        .arg("node")
        .args(args)
        .env("ROS_DOMAIN_ID", random_domain(2).to_string())
        .envs(env.iter().map(|(k, v)| (*k, v.as_str())));
    let (status, out, err) = run_to_completion(command, limit);
    (status.and_then(|s| s.code()), format!("{out}{err}"))
}

#[test]
fn enforce_refuses_bad_enclaves_naming_the_file_permissive_starts_unsecured() {
    let keys = Keystores::new("refusals", "ENCRYPT");
    let planner = Keystores::enclave(&keys.main, "/centroidal_planner");
    let broken = |name: &str, file: &str, contents: &[u8]| {
        let dir = Keystores::enclave(&keys.main, name);
        std::fs::create_dir_all(&dir).unwrap();
        for f in centroidal_ros::security::ENCLAVE_FILES {
            std::fs::copy(planner.join(f), dir.join(f)).unwrap();
        }
        std::fs::write(dir.join(file), contents).unwrap();
    };
    let cert = std::fs::read(planner.join("cert.pem")).unwrap();
    broken("/truncated", "cert.pem", &cert[..cert.len() / 2]);
    broken(
        "/other_subject",
        "permissions.p7s",
        &std::fs::read(Keystores::enclave(&keys.main, "/robot_stack").join("permissions.p7s"))
            .unwrap(),
    );
    broken(
        "/wrong_signature",
        "governance.p7s",
        &std::fs::read(
            Keystores::enclave(&keys.other, "/centroidal_planner").join("governance.p7s"),
        )
        .unwrap(),
    );
    let enforce = secure_env(&keys.main, "Enforce");
    let limit = Duration::from_secs(20);
    for (enclave, needle) in [
        ("/nowhere", "no directory"),
        ("/truncated", "truncated/cert.pem: not a PEM certificate"),
        ("/other_subject", "other_subject/permissions.p7s: no grant for the subject of cert.pem (CN=/centroidal_planner)"),
        ("/wrong_signature", "wrong_signature/governance.p7s: the signature does not verify"),
        ("/expired", "expired/cert.pem: expired"),
    ] {
        let (code, log) = run_node(&enforce, &["--enclave", enclave], limit);
        assert!(code.is_some_and(|c| c != 0), "{enclave}: started ({code:?}):\n{log}");
        assert!(log.contains(needle), "{enclave}: {log}");
        assert!(!log.contains("panicked"), "{enclave}: {log}");
        eprintln!("{enclave}: {}", log.lines().find(|l| l.contains("error")).unwrap_or(""));
    }
    // No enclave at all: the default "/" has no files.
    let (code, log) = run_node(&enforce, &[], limit);
    assert!(
        code.is_some_and(|c| c != 0) && log.contains("cannot read"),
        "{log}"
    );
    // ROS_SECURITY_ENCLAVE_OVERRIDE wins over --enclave.
    let mut env = enforce.clone();
    env.push(("ROS_SECURITY_ENCLAVE_OVERRIDE", "/truncated".into()));
    let (code, log) = run_node(&env, &["--enclave", "/centroidal_planner"], limit);
    assert!(
        code.is_some_and(|c| c != 0) && log.contains("truncated/cert.pem"),
        "{log}"
    );

    // Permissive with a bad enclave: starts, unsecured, and says so.
    let permissive = secure_env(&keys.main, "Permissive");
    let domain = random_domain(3);
    let node = start_node(
        domain,
        "sros2-permissive",
        &["--enclave", "/truncated"],
        &permissive,
    );
    wait_for(&node, "the node's startup", Duration::from_secs(30), || {
        node.log().contains("ROS domain")
    });
    let log = node.terminate(Duration::from_secs(15));
    assert!(
        log.contains("Permissive: starting WITHOUT DDS-Security")
            && log.contains("truncated/cert.pem"),
        "{log}"
    );
}

/// A secure ros2-client participant (`enclave`) with a writer of /centroidal/`topic`
/// (the node's QoS, type `M`), matched with `readers` readers.
fn secure_writer<M>(
    domain: u16,
    enclave: &Path,
    name: &str,
    topic: &str,
    readers: usize,
) -> (RosPeer, ros2_client::Publisher<M>)
where
    M: centroidal_msgs::RosMessage + serde::Serialize,
{
    let mut peer = RosPeer::new(domain, Some(enclave), name);
    let writer = peer.writer::<M>(topic);
    peer.spin();
    if let Err(e) = peer.wait_subscribers(&writer, readers, Duration::from_secs(60)) {
        panic!("the secure writer {name}: {e}");
    }
    (peer, writer)
}

/// A secure ros2-client participant (`enclave`) with a reader of /centroidal/`topic`
/// (the node's QoS, a history 10 deep, type `M`).
fn secure_reader<M>(
    domain: u16,
    enclave: &Path,
    name: &str,
    topic: &str,
) -> (RosPeer, ros2_client::Subscription<M>)
where
    M: centroidal_msgs::RosMessage + serde::de::DeserializeOwned + 'static,
{
    let mut peer = RosPeer::new(domain, Some(enclave), name);
    let reader = peer.reader::<M>(topic, 10);
    peer.spin();
    (peer, reader)
}

/// The Fast DDS peer (tests/fastdds/peer.cpp, Debian's Fast DDS 2.9 with its builtin
/// security plugins) in mode `args`, secure with `enclave`, writing what it receives
/// to `dump` (CENTROIDAL_LISTEN_DUMP) when given, its stdout lines to the receiver.
fn fastdds_peer<S: AsRef<std::ffi::OsStr>>(
    args: &[S],
    domain: u16,
    enclave: &Path,
    dump: Option<&Path>,
) -> (PeerProcess, std::sync::mpsc::Receiver<String>) {
    let mut command = peers::fastdds(args, domain, Some(enclave));
    if let Some(dir) = dump {
        command.env("CENTROIDAL_LISTEN_DUMP", dir);
    }
    PeerProcess::with_lines("Fast DDS", command)
}

/// The Fast DDS peer publishing `files`: `mode` is `talk` or `talk-raw` with its
/// arguments (before the files), secure with `enclave`.
fn fastdds_talker(
    mode: &[&str],
    files: &[PathBuf],
    domain: u16,
    enclave: &Path,
) -> (PeerProcess, std::sync::mpsc::Receiver<String>) {
    let mut args: Vec<std::ffi::OsString> = mode.iter().map(|a| a.into()).collect();
    args.extend(files.iter().map(|f| f.clone().into_os_string()));
    fastdds_peer(&args, domain, enclave, None)
}

/// The sizes of the large-sample tests: one DATA_FRAG datagram's worth and more
/// (~100 kB, 2 datagrams), and ~1 MB (16 datagrams, hundreds of fragments).
const LARGE_SIZES: [usize; 2] = [100_000, 1_000_000];

/// Large trajectories from a secure RustDDS writer (the node's enclave) to a secure
/// Fast DDS 2.9 reader (the robot stack's; tests/fastdds/peer.cpp `listen`, which
/// writes each sample it decoded back to a file), compared field by field with what was
/// published.
fn secure_large_trajectories_reach_fast_dds(protection: &str, offset: u16) {
    debug_log();
    let keys = Keystores::new(
        &format!("large-fastdds-{}", protection.to_lowercase()),
        protection,
    );
    let domain = random_domain(offset);
    let dump = keys.root.join("dump");
    std::fs::create_dir_all(&dump).unwrap();
    let (listener, events) = fastdds_peer(
        &["listen"],
        domain,
        &Keystores::enclave(&keys.main, "/robot_stack"),
        Some(&dump),
    );
    let (_peer, writer) = secure_writer::<msg::CentroidalTrajectory>(
        domain,
        &Keystores::enclave(&keys.main, "/centroidal_planner"),
        "sros2_large_writer",
        "trajectory",
        1,
    );
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        for (i, &size) in LARGE_SIZES.iter().enumerate() {
            let sent = big_trajectory(&format!("sros2_large_{size}_{i}"), size, 4);
            let bytes = cdr::to_cdr(&sent).len();
            let start = Instant::now();
            writer.publish(sent.clone()).unwrap();
            let limit = Duration::from_secs(30);
            let recv = format!("RECV {} ", sent.plan_id);
            if wait_line(&events, limit, |l| l.starts_with(&recv)).is_none() {
                panic!(
                    "{protection}: {} ({bytes} B) did not reach the secure Fast DDS reader within {limit:?}",
                    sent.plan_id
                );
            }
            eprintln!(
                "{protection}: {bytes} B to Fast DDS in {:.1} ms",
                start.elapsed().as_secs_f64() * 1e3
            );
            let path = dump.join(format!("{}.cdr", sent.plan_id));
            let got: msg::CentroidalTrajectory =
                cdr::from_cdr(&std::fs::read(&path).unwrap()).unwrap();
            assert_intact("Fast DDS", &got, &sent);
        }
    }));
    listener.finish();
    if let Err(e) = result {
        std::panic::resume_unwind(e);
    }
}

#[test]
fn secure_large_trajectories_reach_fast_dds_encrypt() {
    secure_large_trajectories_reach_fast_dds("ENCRYPT", 8);
}

#[test]
fn secure_large_trajectories_reach_fast_dds_sign() {
    secure_large_trajectories_reach_fast_dds("SIGN", 9);
}

/// The same from one secure RustDDS participant to another (ros2-client both).
fn secure_large_trajectories_rustdds_to_rustdds(protection: &str, offset: u16) {
    debug_log();
    let keys = Keystores::new(
        &format!("large-rustdds-{}", protection.to_lowercase()),
        protection,
    );
    let domain = random_domain(offset);
    let (_reader_peer, reader) = secure_reader::<msg::CentroidalTrajectory>(
        domain,
        &Keystores::enclave(&keys.main, "/robot_stack"),
        "sros2_large_reader",
        "trajectory",
    );
    let (_writer_peer, writer) = secure_writer::<msg::CentroidalTrajectory>(
        domain,
        &Keystores::enclave(&keys.main, "/centroidal_planner"),
        "sros2_large_writer",
        "trajectory",
        1,
    );
    for (i, &size) in LARGE_SIZES.iter().enumerate() {
        let sent = big_trajectory(&format!("sros2_large_{size}_{i}"), size, 4);
        let bytes = cdr::to_cdr(&sent).len();
        let start = Instant::now();
        writer.publish(sent.clone()).unwrap();
        let got = loop {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "{protection}: {} ({bytes} B) did not reach the secure RustDDS reader within 30 s",
                sent.plan_id
            );
            match reader.take() {
                Ok(Some((t, _))) if t.plan_id == sent.plan_id => break t,
                _ => std::thread::sleep(Duration::from_millis(2)),
            }
        };
        eprintln!(
            "{protection}: {bytes} B to RustDDS in {:.1} ms",
            start.elapsed().as_secs_f64() * 1e3
        );
        assert_intact("RustDDS", &got, &sent);
    }
}

#[test]
fn secure_large_trajectories_rustdds_to_rustdds_encrypt() {
    secure_large_trajectories_rustdds_to_rustdds("ENCRYPT", 10);
}

#[test]
fn secure_large_trajectories_rustdds_to_rustdds_sign() {
    secure_large_trajectories_rustdds_to_rustdds("SIGN", 11);
}

/// Large trajectories from a secure Fast DDS 2.9 writer (the node's enclave;
/// tests/fastdds/peer.cpp `talk`) to a secure RustDDS reader (the robot stack's),
/// compared field by field with what the files held.
fn secure_large_trajectories_from_fast_dds(protection: &str, offset: u16) {
    debug_log();
    let keys = Keystores::new(
        &format!("large-from-fastdds-{}", protection.to_lowercase()),
        protection,
    );
    let domain = random_domain(offset);
    let sent: Vec<msg::CentroidalTrajectory> = LARGE_SIZES
        .iter()
        .enumerate()
        .map(|(i, &size)| big_trajectory(&format!("sros2_fastdds_large_{size}_{i}"), size, 4))
        .collect();
    let files: Vec<PathBuf> = sent
        .iter()
        .map(|t| {
            let f = keys.root.join(format!("{}.cdr", t.plan_id));
            std::fs::write(&f, cdr::to_cdr(t)).unwrap();
            f
        })
        .collect();
    let (_reader_peer, reader) = secure_reader::<msg::CentroidalTrajectory>(
        domain,
        &Keystores::enclave(&keys.main, "/robot_stack"),
        "sros2_large_reader",
        "trajectory",
    );
    let (talker, lines) = fastdds_talker(
        &["talk", "trajectory"],
        &files,
        domain,
        &Keystores::enclave(&keys.main, "/centroidal_planner"),
    );
    let start = Instant::now();
    let mut got = std::collections::HashMap::new();
    while got.len() < sent.len() && start.elapsed() < Duration::from_secs(90) {
        match reader.take() {
            Ok(Some((t, _))) => {
                eprintln!(
                    "{protection}: {} from Fast DDS after {:.1} s",
                    t.plan_id,
                    start.elapsed().as_secs_f64()
                );
                got.insert(t.plan_id.clone(), t);
            }
            _ => std::thread::sleep(Duration::from_millis(2)),
        }
    }
    talker.finish();
    let out = said(&lines);
    for t in &sent {
        let g = got.get(&t.plan_id).unwrap_or_else(|| {
            panic!(
                "{protection}: {} ({} B) from the secure Fast DDS writer did not reach the secure RustDDS reader within 90 s; the writer said:\n{out}",
                t.plan_id,
                cdr::to_cdr(t).len()
            )
        });
        assert_intact("RustDDS from Fast DDS", g, t);
    }
}

#[test]
fn secure_large_trajectories_from_fast_dds_encrypt() {
    secure_large_trajectories_from_fast_dds("ENCRYPT", 12);
}

#[test]
fn secure_large_trajectories_from_fast_dds_sign() {
    secure_large_trajectories_from_fast_dds("SIGN", 13);
}

/// The authentication handshake completes with a peer that answers late. The secure
/// RustDDS reader (the robot stack's enclave, whose GUID prefix is the lower, so it sends
/// the handshake request) and a secure Fast DDS 2.9 writer (peer.cpp `talk`, the node's
/// enclave); as soon as the reader has sent its request, the writer's process is stopped
/// (SIGSTOP) for 15 s, longer than RustDDS's ten resends at 1 s, then continued: it
/// answers the requests queued in its socket, and the trajectory must arrive. Before
/// rustdds-0.15.1-security-handshake-resend.patch, RustDDS had dropped its request after
/// the ten resends, refused the late reply as related to no message of its own, and sent
/// nothing more: the peer was never authenticated ("no reader ... matched within 60 s",
/// as in whole-suite runs on a loaded machine). When the writer answered before the stop
/// took effect (the reader authenticated it during the stall), the attempt shows nothing
/// and is made again with a new writer, up to 5 times.
#[test]
fn secure_handshake_completes_with_a_fast_dds_peer_stalled_past_the_resends() {
    debug_log();
    let keys = Keystores::new("stalled", "ENCRYPT");
    let domain = random_domain(20);
    let (_reader_peer, reader) = secure_reader::<msg::CentroidalTrajectory>(
        domain,
        &Keystores::enclave(&keys.main, "/robot_stack"),
        "sros2_stall_reader",
        "trajectory",
    );
    for attempt in 1..=5 {
        let sent = big_trajectory(&format!("sros2_after_stall_{attempt}"), 10_000, 4);
        let file = keys.root.join(format!("{}.cdr", sent.plan_id));
        std::fs::write(&file, cdr::to_cdr(&sent)).unwrap();
        let (talker, lines) = fastdds_talker(
            &["talk", "trajectory"],
            &[file],
            domain,
            &Keystores::enclave(&keys.main, "/centroidal_planner"),
        );
        let participant = wait_line(&lines, Duration::from_secs(60), |l| {
            l.starts_with("PARTICIPANT ")
        })
        .unwrap_or_else(|| panic!("the Fast DDS peer made no participant:\n{}", said(&lines)));
        let prefix = participant["PARTICIPANT ".len()..].to_string();
        let start = Instant::now();
        while !handshake_logged(HANDSHAKE_REQUEST, &prefix) {
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "no handshake request to {prefix} within 60 s (is the reader's GUID prefix still the lower?)"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
        let pid = talker.pid() as libc::pid_t;
        // SAFETY: kill(2) on our own child's pid.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGSTOP) }, 0);
        std::thread::sleep(Duration::from_secs(15));
        let answered_in_time = handshake_logged(AUTHENTICATED, &prefix);
        assert_eq!(unsafe { libc::kill(pid, libc::SIGCONT) }, 0);
        if answered_in_time {
            eprintln!("attempt {attempt}: {prefix} answered before it was stopped; again");
            talker.finish();
            continue;
        }
        let start = Instant::now();
        let got = loop {
            match reader.take() {
                Ok(Some((t, _))) if t.plan_id == sent.plan_id => break Some(t),
                _ if start.elapsed() > Duration::from_secs(90) => break None,
                _ => std::thread::sleep(Duration::from_millis(5)),
            }
        };
        talker.finish();
        let got = got.unwrap_or_else(|| {
            panic!(
                "nothing from the Fast DDS writer stalled during the handshake within 90 s of its return; it said:\n{}",
                said(&lines)
            )
        });
        eprintln!(
            "attempt {attempt}: the trajectory arrived {:.1} s after the stalled writer went on",
            start.elapsed().as_secs_f64()
        );
        assert_intact("RustDDS from the stalled Fast DDS writer", &got, &sent);
        return;
    }
    panic!("in 5 attempts the Fast DDS writer always answered before it was stopped");
}

/// A plan of ~100 kB (fragmented) from a secure Fast DDS 2.9 writer (the robot stack's
/// enclave; peer.cpp `talk plan`) reaches the secure node, which plans it: a RustDDS
/// robot stack sends the state and gets the trajectory for it. The scenario's plan is
/// ~1 kB; its plan_id is what makes it large (a real plan that size would have
/// thousands of phases), and the trajectory carries that id back (also fragmented).
fn secure_large_plan_from_fast_dds(protection: &str, offset: u16) {
    debug_log();
    let keys = Keystores::new(
        &format!("large-plan-{}", protection.to_lowercase()),
        protection,
    );
    let domain = random_domain(offset);
    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let mut plan = scenario.plan.clone();
    plan.plan_id = format!("sros2_large_plan_{}_", protection.to_lowercase());
    while plan.plan_id.len() < 100_000 {
        let n = plan.plan_id.len();
        plan.plan_id.push_str(&format!("{n:08}"));
    }
    let plan_file = keys.root.join("large_plan.cdr");
    let bytes = cdr::to_cdr(&plan);
    assert!(bytes.len() > 100_000);
    std::fs::write(&plan_file, &bytes).unwrap();
    let node = start_node(
        domain,
        &format!("sros2-large-plan-{protection}"),
        &["--enclave", "/centroidal_planner"],
        &secure_env(&keys.main, "Enforce"),
    );
    let mut robot = PlannerPeer::try_with_options(
        secure_options(domain, &Keystores::enclave(&keys.main, "/robot_stack")),
        "sros2_large_plan_robot",
        Some(10),
    )
    .unwrap();
    robot.spin();
    let (talker, lines) = fastdds_talker(
        &["talk", "plan"],
        std::slice::from_ref(&plan_file),
        domain,
        &Keystores::enclave(&keys.main, "/robot_stack"),
    );
    let start = Instant::now();
    let mut last_state = Instant::now() - Duration::from_secs(1);
    let mut got = None;
    while got.is_none() && start.elapsed() < Duration::from_secs(90) {
        if last_state.elapsed() > Duration::from_millis(200) {
            let _ = robot.state_writer.publish(state(&scenario));
            last_state = Instant::now();
        }
        while let Ok(Some((t, _))) = robot.reader.take() {
            if t.plan_id == plan.plan_id {
                got = Some(t);
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    talker.finish();
    let out = said(&lines);
    let log = node.terminate(Duration::from_secs(15));
    let t = got.unwrap_or_else(|| {
        panic!(
            "{protection}: no trajectory for the {} B plan from Fast DDS within 90 s; Fast DDS said:\n{out}\nnode log (cut):\n{}",
            bytes.len(),
            log.chars().take(4000).collect::<String>()
        )
    });
    assert_eq!(
        t.status,
        msg::CentroidalTrajectory::CONVERGED,
        "{}",
        t.message
    );
    use node_support::physics::*;
    assert!(start_error(&t, &state(&scenario)) < 1e-8);
    assert!(dynamics_residual(&t, &scenario.plan) < 1e-6);
    eprintln!(
        "{protection}: a {} B plan from Fast DDS answered with a {} B trajectory after {:.1} s",
        bytes.len(),
        cdr::to_cdr(&t).len(),
        start.elapsed().as_secs_f64()
    );
}

#[test]
fn secure_large_plan_from_fast_dds_encrypt() {
    secure_large_plan_from_fast_dds("ENCRYPT", 14);
}

#[test]
fn secure_large_plan_from_fast_dds_sign() {
    secure_large_plan_from_fast_dds("SIGN", 15);
}

/// A MarkerArray of about `bytes` serialized bytes whose length is not a multiple of 4
/// (a Marker ends in a bool; the text's length sets the rest): `markers` LINE_STRIPs of
/// distinct points, the last one's final bool true, so that a byte lost, misplaced or
/// padded at the end shows in the comparison.
fn odd_length_markers(id: &str, bytes: usize) -> centroidal_msgs::visualization::MarkerArray {
    use centroidal_msgs::visualization::{Marker, MarkerArray};
    let markers = 8;
    let per_marker = bytes / markers / 24;
    let mut array = MarkerArray {
        markers: (0..markers)
            .map(|m| Marker {
                ns: format!("{id}_{m}"),
                id: m as i32,
                marker_type: Marker::LINE_STRIP,
                points: (0..per_marker)
                    .map(|i| {
                        let a = (m * per_marker + i) as f64;
                        msg::Point {
                            x: a,
                            y: a.sin(),
                            z: -a,
                        }
                    })
                    .collect(),
                text: "t".repeat(m),
                frame_locked: m % 2 == 1,
                mesh_use_embedded_materials: m + 1 == markers,
                ..Default::default()
            })
            .collect(),
    };
    // One to three bytes past a multiple of 4.
    while cdr::to_cdr(&array).len().is_multiple_of(4) {
        array.markers[0].text.push('x');
    }
    array
}

const MARKERS_TYPE: &str = "visualization_msgs::msg::dds_::MarkerArray_";

/// Fragmented MarkerArrays whose length is not a multiple of 4 (~150 kB and ~1 MB) from
/// a secure RustDDS writer (the node's enclave, its markers topic) to a secure Fast DDS
/// 2.9 reader (peer.cpp `listen-raw`, the robot stack's enclave), each sample's bytes
/// as Fast DDS delivered them compared with what was published.
fn secure_odd_length_markers_reach_fast_dds(protection: &str, offset: u16) {
    debug_log();
    use centroidal_msgs::visualization::MarkerArray;
    let keys = Keystores::new(
        &format!("odd-to-fastdds-{}", protection.to_lowercase()),
        protection,
    );
    let domain = random_domain(offset);
    let dump = keys.root.join("dump");
    std::fs::create_dir_all(&dump).unwrap();
    let (listener, events) = fastdds_peer(
        &["listen-raw", "rt/centroidal/markers", MARKERS_TYPE],
        domain,
        &Keystores::enclave(&keys.main, "/robot_stack"),
        Some(&dump),
    );
    let (_peer, writer) = secure_writer::<MarkerArray>(
        domain,
        &Keystores::enclave(&keys.main, "/centroidal_planner"),
        "sros2_odd_writer",
        "markers",
        1,
    );
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        for (i, size) in [150_000, 1_000_000].into_iter().enumerate() {
            let sent = odd_length_markers(&format!("sros2_odd_{size}"), size);
            let bytes = cdr::to_cdr(&sent);
            assert!(bytes.len() > 100_000 && !bytes.len().is_multiple_of(4));
            let start = Instant::now();
            writer.publish(sent.clone()).unwrap();
            let limit = Duration::from_secs(30);
            let recv = format!("RECV {i} ");
            let line = wait_line(&events, limit, |l| l.starts_with(&recv)).unwrap_or_else(|| {
                panic!(
                    "{protection}: a {} B MarkerArray ({} mod 4) did not reach the secure Fast DDS reader within {limit:?}",
                    bytes.len(),
                    bytes.len() % 4
                )
            });
            eprintln!(
                "{protection}: {} B MarkerArray to Fast DDS in {:.1} ms ({line})",
                bytes.len(),
                start.elapsed().as_secs_f64() * 1e3
            );
            let got_bytes = std::fs::read(dump.join(format!("{i}.cdr"))).unwrap();
            let got: MarkerArray = cdr::from_cdr(&got_bytes).unwrap();
            assert!(
                got == sent,
                "{protection}: the MarkerArray Fast DDS got differs"
            );
            // Sent padded to a multiple of 4 (zeros, their count in the options).
            let padding = got_bytes.len().wrapping_sub(bytes.len());
            assert!(
                padding < 4
                    && got_bytes[..3] == bytes[..3]
                    && got_bytes[4..bytes.len()] == bytes[4..]
                    && got_bytes[bytes.len()..].iter().all(|&b| b == 0),
                "{protection}: Fast DDS's {} bytes are not the {} sent, padded",
                got_bytes.len(),
                bytes.len()
            );
        }
    }));
    listener.finish();
    if let Err(e) = result {
        std::panic::resume_unwind(e);
    }
}

#[test]
fn secure_odd_length_markers_reach_fast_dds_encrypt() {
    secure_odd_length_markers_reach_fast_dds("ENCRYPT", 16);
}

#[test]
fn secure_odd_length_markers_reach_fast_dds_sign() {
    secure_odd_length_markers_reach_fast_dds("SIGN", 17);
}

/// The same from a secure Fast DDS 2.9 writer (peer.cpp `talk-raw`, the node's enclave,
/// which sends the bytes as they are, unpadded) to a secure RustDDS reader (the robot
/// stack's).
fn secure_odd_length_markers_from_fast_dds(protection: &str, offset: u16) {
    debug_log();
    use centroidal_msgs::visualization::MarkerArray;
    let keys = Keystores::new(
        &format!("odd-from-fastdds-{}", protection.to_lowercase()),
        protection,
    );
    let domain = random_domain(offset);
    let sent: Vec<MarkerArray> = [150_000, 1_000_000]
        .into_iter()
        .map(|size| odd_length_markers(&format!("sros2_fastdds_odd_{size}"), size))
        .collect();
    let files: Vec<PathBuf> = sent
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let bytes = cdr::to_cdr(m);
            assert!(bytes.len() > 100_000 && !bytes.len().is_multiple_of(4));
            let f = keys.root.join(format!("markers_{i}.cdr"));
            std::fs::write(&f, bytes).unwrap();
            f
        })
        .collect();
    let (_reader_peer, reader) = secure_reader::<MarkerArray>(
        domain,
        &Keystores::enclave(&keys.main, "/robot_stack"),
        "sros2_odd_reader",
        "markers",
    );
    let (talker, lines) = fastdds_talker(
        &["talk-raw", "rt/centroidal/markers", MARKERS_TYPE],
        &files,
        domain,
        &Keystores::enclave(&keys.main, "/centroidal_planner"),
    );
    let start = Instant::now();
    let mut got = std::collections::HashMap::new();
    while got.len() < sent.len() && start.elapsed() < Duration::from_secs(90) {
        match reader.take() {
            Ok(Some((m, _))) => {
                let ns = m.markers.first().map(|m| m.ns.clone()).unwrap_or_default();
                eprintln!(
                    "{protection}: MarkerArray {ns} from Fast DDS after {:.1} s",
                    start.elapsed().as_secs_f64()
                );
                got.insert(ns, m);
            }
            _ => std::thread::sleep(Duration::from_millis(2)),
        }
    }
    talker.finish();
    let out = said(&lines);
    for m in &sent {
        let ns = &m.markers[0].ns;
        let g = got.get(ns).unwrap_or_else(|| {
            let bytes = cdr::to_cdr(m).len();
            panic!(
                "{protection}: the MarkerArray {ns} ({bytes} B, {} mod 4) from the secure Fast DDS writer did not reach the secure RustDDS reader within 90 s; the writer said:\n{out}",
                bytes % 4
            )
        });
        assert!(
            g == m,
            "{protection}: the MarkerArray {ns} RustDDS got differs"
        );
    }
}

#[test]
fn secure_odd_length_markers_from_fast_dds_encrypt() {
    secure_odd_length_markers_from_fast_dds("ENCRYPT", 18);
}

#[test]
fn secure_odd_length_markers_from_fast_dds_sign() {
    secure_odd_length_markers_from_fast_dds("SIGN", 19);
}
