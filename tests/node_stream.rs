//! A 100 Hz state stream into `centroidal node`, as a state estimator would send it,
//! for 10 s: replans arrive at the node's replan_rate from the newest states (knot 0 is
//! a state that was sent, stamps increase), with a bounded delay from the state to its
//! trajectory, and the node's VmRSS stays flat.

mod node_support;

use centroidal_msgs::{messages as msg, Scenario};
use node_support::*;
use std::collections::HashMap;
use std::time::{Duration, Instant};

const STREAM: Duration = Duration::from_secs(10);
const PERIOD: Duration = Duration::from_millis(10);

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

#[test]
fn a_100_hz_state_stream_is_replanned_from_the_newest_states() {
    let domain = random_domain(0);
    let params =
        std::env::temp_dir().join(format!("centroidal-stream-{}.yaml", std::process::id()));
    // A 12 s plan at 0.1 s knots (121 knots at first, fewer as it is consumed): long
    // enough for the whole stream, short enough to replan at 10 Hz on a loaded machine.
    std::fs::write(
        &params,
        "centroidal_planner:\n  ros__parameters:\n    time_step: 0.1\n    replan_rate: 10.0\n",
    )
    .unwrap();
    let node = NodeProcess::start(
        domain,
        "stream",
        &["--params-file", params.to_str().unwrap()],
    );

    let mut planner_peer = PlannerPeer::new(domain, "stream_test_peer", Some(20));
    planner_peer.spin();
    let PlannerPeer {
        node: peer,
        plan_writer,
        state_writer,
        reader,
        ..
    } = &planner_peer;
    let start = Instant::now();
    while state_writer.get_subscription_count(peer) == 0 {
        assert!(start.elapsed() < Duration::from_secs(30), "{}", node.log());
        std::thread::sleep(Duration::from_millis(20));
    }
    // The node's reader may match our writer a little after ours matched it.
    std::thread::sleep(Duration::from_millis(300));

    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let mut plan = scenario.plan.clone();
    plan.plan_id = "stream".into();
    plan.phases[0].duration = 12.0;
    plan_writer.publish(plan).unwrap();

    // Every state sent: stamp -> (when it was sent, its CoM).
    let mut sent: HashMap<(i32, u32), (Instant, msg::Point)> = HashMap::new();
    let mut delays = vec![];
    let mut ages = vec![];
    let mut last_stamp = (i32::MIN, 0u32);
    let mut replans = 0usize;
    let mut rss = vec![];
    let mut next_rss = Instant::now() + Duration::from_secs(2);
    let stream_start = Instant::now();
    let mut next_state = stream_start;
    let mut k = 0u64;
    let mut newest_sent = stream_start;
    while stream_start.elapsed() < STREAM {
        let now = Instant::now();
        if now >= next_state {
            k += 1;
            let mut state = scenario.state.clone();
            state.header.stamp = msg::Time::from_seconds(wall_time());
            // A little different each time, so each replan is a real one.
            // Standing with small sway, rather than the scenario's push, so that a solve
            // converges in a few iterations and fits between replans.
            state.com.x += 0.002 * (k as f64 * 0.7).sin();
            state.com_velocity = msg::Vector3 {
                x: 0.01 * (k as f64 * 0.3).cos(),
                y: 0.01 * (k as f64 * 0.5).sin(),
                z: 0.0,
            };
            let key = (state.header.stamp.sec, state.header.stamp.nanosec);
            sent.insert(key, (now, state.com));
            newest_sent = now;
            state_writer.publish(state).unwrap();
            next_state += PERIOD;
        }
        while let Ok(Some((t, _))) = reader.take() {
            let received = Instant::now();
            let key = (t.header.stamp.sec, t.header.stamp.nanosec);
            let Some(&(sent_at, com)) = sent.get(&key) else {
                continue; // the first solve may be from a state before the plan
            };
            // ITERATION_LIMIT is a feasible trajectory too (every iterate is).
            assert!(
                t.status <= msg::CentroidalTrajectory::ITERATION_LIMIT && !t.knots.is_empty(),
                "status {}: {}",
                t.status,
                t.message
            );
            assert!(
                key > last_stamp,
                "stamps must increase: {key:?} after {last_stamp:?}"
            );
            last_stamp = key;
            let k0 = &t.knots[0];
            let err = (k0.com.x - com.x).abs().max((k0.com.y - com.y).abs());
            assert!(err < 1e-9, "knot 0 is not the state's CoM (error {err:e})");
            replans += 1;
            delays.push((received - sent_at).as_secs_f64());
            // How far behind the newest state sent this replan's state was.
            ages.push((newest_sent - sent_at).as_secs_f64());
        }
        if now >= next_rss {
            rss.push(node.rss_kb());
            next_rss += Duration::from_secs(1);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    delays.sort_by(f64::total_cmp);
    ages.sort_by(f64::total_cmp);
    assert!(!delays.is_empty(), "no replans:\n{}", node.log());
    let ms = |s: f64| s * 1e3;
    eprintln!(
        "{k} states at 100 Hz over {STREAM:?}: {replans} replans; state -> trajectory delay p50 {:.1} ms, p95 {:.1} ms, max {:.1} ms; replanned state behind the newest sent: p50 {:.1} ms, max {:.1} ms",
        ms(percentile(&delays, 0.5)),
        ms(percentile(&delays, 0.95)),
        ms(*delays.last().unwrap()),
        ms(percentile(&ages, 0.5)),
        ms(*ages.last().unwrap()),
    );
    eprintln!(
        "node VmRSS each second from 2 s (MB): {:?}",
        rss.iter()
            .map(|&kb| (kb as f64 / 102.4).round() / 10.0)
            .collect::<Vec<_>>()
    );
    // 10 Hz nominal; a loaded machine gets fewer, never none.
    assert!(replans >= 20, "only {replans} replans in {STREAM:?}");
    assert!(
        percentile(&delays, 0.95) < 1.0,
        "p95 delay {:.3} s",
        percentile(&delays, 0.95)
    );
    // Always from a recent state: never one more than 1 s older than the newest.
    assert!(*ages.last().unwrap() < 1.0, "{ages:?}");
    // Flat memory: the last samples may not exceed the first ones by more than 8 MB.
    let first = *rss[..3].iter().min().unwrap() as i64;
    let last = *rss[rss.len() - 3..].iter().max().unwrap() as i64;
    assert!(
        last - first < 8 * 1024,
        "VmRSS grew by {} kB over the stream: {rss:?}",
        last - first
    );
    drop(planner_peer);
    node.terminate(Duration::from_secs(15));
    let _ = std::fs::remove_file(params);
}
