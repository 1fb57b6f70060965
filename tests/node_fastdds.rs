//! The node against Fast DDS, the middleware of most ROS 2 stacks (rmw_fastrtps), on
//! loopback. The peer is tests/fastdds/peer.cpp, built by scripts/fastdds-peer.sh with
//! Debian's Fast DDS 2.9 and fastddsgen from the types in msg/ (rmw_fastrtps' names,
//! default transports):
//!
//! - `node_serves_a_fast_dds_peer`: the exchange of the Cyclone peer (plan, state,
//!   trajectory checked against the physics, replan, INVALID_PLAN, plan again) plus a
//!   SetParameters call with rmw_fastrtps' request/reply mapping, which changes the next
//!   trajectory's knot spacing (and a refused value, with its reason);
//!
//! A missing tool (Fast DDS) is a failure, not a skip: CI installs it.

use centroidal::interface::{cdr, Scenario};
use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod node_support;
use node_support::{random_domain, repo, NodeProcess};

/// The Fast DDS peer: $CENTROIDAL_FASTDDS_PEER (scripts/test.sh sets it), else built now.
fn fastdds_peer() -> PathBuf {
    if let Ok(p) = std::env::var("CENTROIDAL_FASTDDS_PEER") {
        return PathBuf::from(p);
    }
    let out = Command::new(repo().join("scripts/fastdds-peer.sh"))
        .stderr(Stdio::inherit())
        .output()
        .expect("scripts/fastdds-peer.sh runs");
    assert!(out.status.success(), "scripts/fastdds-peer.sh failed");
    PathBuf::from(
        String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .last()
            .unwrap()
            .trim(),
    )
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

    let mut peer = Command::new(fastdds_peer())
        .arg("session")
        .args([&plan, &state])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the Fast DDS peer starts");
    let mut out_pipe = peer.stdout.take().unwrap();
    let mut err_pipe = peer.stderr.take().unwrap();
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
    let limit = Duration::from_secs(180);
    let start = Instant::now();
    let status = loop {
        if let Some(s) = peer.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > limit {
            let _ = peer.kill();
            let _ = peer.wait();
            panic!(
                "the peer did not finish within {limit:?}:\n{}\nnode log:\n{}",
                out.join().unwrap(),
                node.log()
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let (out, err) = (out.join().unwrap(), err.join().unwrap());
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
