//! Bad input the node must survive, from an independent Cyclone DDS peer
//! (tests/python/dds_robustness.py): every INVALID_PLAN case, plans over the knot
//! budget and over the phase limit (refused on arrival, the node's memory staying
//! flat), NaN states, a flood of states and plans, and a peer killed mid-stream whose
//! successor gets the latched trajectory and fresh answers. After each the node
//! answers the next good plan, and it exits cleanly at the end without a panic.

mod node_support;

use node_support::*;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Rounds of the four oversized plans (see the memory check: a warm-up, then a window).
const OVERSIZED_ROUNDS: usize = 26;

/// A Python peer whose stdout is read line by line as it comes; at each `SYNC name`
/// line the node's RSS is sampled at once.
struct LivePeer {
    child: Child,
    lines: mpsc::Receiver<(String, Option<u64>)>,
    seen: Vec<String>,
}

impl LivePeer {
    fn start(args: &[&str], domain: u16, node_pid: u32) -> LivePeer {
        let mut child = Command::new(python())
            .arg(repo().join("tests/python/dds_robustness.py"))
            .args(args)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("CYCLONEDDS_URI", CYCLONEDDS_URI)
            .env("OVERSIZED_ROUNDS", OVERSIZED_ROUNDS.to_string())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("the Python peer starts");
        let stdout = child.stdout.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let rss = line
                    .starts_with("SYNC ")
                    .then(|| rss_kb(node_pid))
                    .flatten();
                if tx.send((line, rss)).is_err() {
                    break;
                }
            }
        });
        LivePeer {
            child,
            lines,
            seen: vec![],
        }
    }

    /// Lines until one starts with `prefix` (returned), or the peer ends / times out.
    fn until(&mut self, prefix: &str, limit: Duration) -> Option<(String, Option<u64>)> {
        let start = Instant::now();
        while start.elapsed() < limit {
            match self.lines.recv_timeout(Duration::from_millis(100)) {
                Ok((line, rss)) => {
                    self.seen.push(line.clone());
                    if line.starts_with(prefix) {
                        return Some((line, rss));
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => return None,
            }
        }
        None
    }

    fn output(&self) -> String {
        self.seen.join("\n")
    }

    fn wait(mut self, limit: Duration) -> (bool, String) {
        let start = Instant::now();
        loop {
            // Keep draining so that the pipe never fills.
            while let Ok((line, _)) = self.lines.try_recv() {
                self.seen.push(line);
            }
            if let Some(status) = self.child.try_wait().unwrap() {
                while let Ok((line, _)) = self.lines.recv_timeout(Duration::from_millis(200)) {
                    self.seen.push(line);
                }
                return (status.success(), self.output());
            }
            if start.elapsed() > limit {
                let _ = self.child.kill();
                let _ = self.child.wait();
                return (
                    false,
                    format!("{}\n(timed out after {limit:?})", self.output()),
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn kill(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn node_survives_bad_input_and_keeps_its_memory_flat() {
    let domain = random_domain(0);
    let mut node = NodeProcess::start(domain, "robustness", &[]);
    let scenario = repo().join("scenarios/capture_double_support.yaml");
    let mut peer = LivePeer::start(
        &["bad-input", scenario.to_str().unwrap()],
        domain,
        node.pid(),
    );
    let started = Instant::now();
    // Before the oversized plans: the node's RSS once the flood is over.
    let Some((_, before)) = peer.until("SYNC flood_done", Duration::from_secs(300)) else {
        let (_, out) = peer.wait(Duration::from_secs(5));
        panic!(
            "the peer stopped before the flood ended:\n{out}\nnode log:\n{}",
            node.log()
        );
    };
    let before = before.expect("the node's VmRSS") as i64;
    let mut oversized_rss = vec![];
    let mut largest = 0i64;
    for round in 1..=OVERSIZED_ROUNDS {
        let Some((line, rss)) = peer.until(
            &format!("SYNC oversized_{round} "),
            Duration::from_secs(300),
        ) else {
            let (_, out) = peer.wait(Duration::from_secs(5));
            panic!(
                "the peer stopped before round {round}:\n{out}\nnode log:\n{}",
                node.log()
            );
        };
        let bytes: i64 = line.rsplit(' ').next().unwrap().parse().unwrap();
        largest = largest.max(bytes);
        oversized_rss.push(rss.expect("the node's VmRSS") as i64);
        node.assert_alive();
    }
    let (ok, out) = peer.wait(Duration::from_secs(120));
    assert!(
        ok && out.contains("PASS"),
        "the peer failed:\n{out}\nnode log:\n{}",
        node.log()
    );
    eprintln!("{out}\nbad input took {:?}", started.elapsed());
    let mb = |kb: i64| (kb as f64 / 102.4).round() / 10.0;
    eprintln!(
        "node VmRSS before the oversized plans {} MB, after each round (MB): {:?}; largest plan {:.2} MB of CDR",
        mb(before),
        oversized_rss.iter().map(|&k| mb(k)).collect::<Vec<_>>(),
        largest as f64 / 1e6
    );
    // The node holds at most 2 samples per input topic (its readers' DDS cache depth)
    // and decodes one plan at a time, so what it may legitimately hold for these plans
    // is reached in the first rounds. Anything kept per refused plan would instead add
    // at least one plan's bytes every round, in every window of rounds after the
    // warm-up: 10 rounds = 10 x the largest plan. An allocator step (an arena grown
    // once, seen at ~1 MB) shows in one window only, so the test asks that some window
    // grows by less than 2 plans' bytes; no sample is timed.
    const WARM_UP: usize = 6;
    let windows = [WARM_UP..16, 16..OVERSIZED_ROUNDS];
    let growth: Vec<i64> = windows
        .iter()
        .map(|w| {
            let before = *oversized_rss[..w.start].iter().max().unwrap();
            let peak = *oversized_rss[w.clone()].iter().max().unwrap();
            (peak - before).max(0) * 1024
        })
        .collect();
    eprintln!(
        "growth in rounds {:?}: {:?} bytes; 2 plans: {} bytes",
        windows,
        growth,
        2 * largest
    );
    assert!(
        growth.iter().any(|&g| g < 2 * largest),
        "VmRSS grows in every window after the warm-up, {growth:?} bytes (a leak of one plan \
         per round would be {:.1} MB per window): {:?}",
        10.0 * largest as f64 / 1e6,
        oversized_rss
    );
    let late_peak = *oversized_rss.iter().max().unwrap();
    // Overall: the 2 cached samples and the one being decoded, each at most 4 times its
    // CDR bytes in memory (received bytes, decoded phases of 32 bytes for 16 of CDR).
    let total_growth = (late_peak - before) * 1024;
    assert!(
        total_growth < 12 * largest,
        "VmRSS grew by {:.1} MB from before the oversized plans: {:?}",
        total_growth as f64 / 1e6,
        oversized_rss
    );
    let log = node.terminate(Duration::from_secs(15));
    assert!(log.contains("INVALID_PLAN"), "{log}");
}

#[test]
fn a_peer_killed_mid_stream_is_replaced_by_a_new_one() {
    let domain = random_domain(1);
    let mut node = NodeProcess::start(domain, "disappearing", &[]);
    let scenario = repo().join("scenarios/capture_double_support.yaml");
    let mut first = LivePeer::start(&["stream", scenario.to_str().unwrap()], domain, node.pid());
    let Some((line, _)) = first.until("STREAMING", Duration::from_secs(120)) else {
        let (_, out) = first.wait(Duration::from_secs(5));
        panic!(
            "the streaming peer never streamed:\n{out}\nnode log:\n{}",
            node.log()
        );
    };
    let t0 = line.split_whitespace().nth(1).unwrap().to_string();
    // Mid-stream (the node has answered a streamed state with a replan): no goodbye, no
    // unregistering, the node's writers still match it.
    if first.until("REPLANNED", Duration::from_secs(60)).is_none() {
        let (_, out) = first.wait(Duration::from_secs(5));
        panic!(
            "the node never replanned from the streamed states:\n{out}\nnode log:\n{}",
            node.log()
        );
    }
    first.kill();
    std::thread::sleep(Duration::from_millis(300));
    node.assert_alive();
    let second = LivePeer::start(
        &[
            "rejoin",
            scenario.to_str().unwrap(),
            "disappearing_peer",
            &t0,
        ],
        domain,
        node.pid(),
    );
    let (ok, out) = second.wait(Duration::from_secs(120));
    assert!(
        ok && out.contains("PASS"),
        "the new peer failed:\n{out}\nnode log:\n{}",
        node.log()
    );
    eprintln!("{out}");
    node.terminate(Duration::from_secs(15));
}
