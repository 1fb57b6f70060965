//! A 100 Hz state stream into `centroidal node`, as a state estimator would send it,
//! for at least 10 s and 20 replans: replans come from the states sent (knot 0 is a
//! state that was sent, stamps increase), each converged one with exact dynamics and
//! wrenches in their cones, and the node's VmRSS stays flat. The delays from a state to
//! its trajectory are printed, not asserted (benches/node_latency measures them).

mod node_support;

use centroidal_msgs::messages as msg;
use centroidal_session::Scenario;
use node_support::physics::{cone_violation, dynamics_residual, start_error};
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
    // A 30 s plan at 0.25 s knots (121 knots at first, fewer as it is consumed): long
    // enough for 20 replans even on a loaded machine, short enough to replan at 10 Hz.
    std::fs::write(
        &params,
        "centroidal_planner:\n  ros__parameters:\n    time_step: 0.25\n    replan_rate: 10.0\n",
    )
    .unwrap();
    let node = NodeProcess::start(
        domain,
        "stream",
        &["--params-file", params.to_str().unwrap()],
    );

    let planner_peer = planner_client(domain, "stream_test_peer", Some(20));
    let centroidal_ros::client::PlannerClient {
        plan_writer,
        state_writer,
        trajectory_reader: reader,
        ..
    } = &planner_peer;
    // The node's readers matched ours and its trajectory writer our reader (by
    // discovery events); states sent before its best-effort state reader matched our
    // writer are lost, which a stream does not mind.
    if let Err(e) = planner_peer.wait_for_planner(Duration::from_secs(30)) {
        panic!("{e}:\n{}", node.log());
    }

    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let mut plan = scenario.plan.clone();
    plan.plan_id = "stream".into();
    plan.phases[0].duration = 30.0;
    plan_writer.publish(plan.clone()).unwrap();

    // Every state sent: stamp -> (when it was sent, the state).
    let mut sent: HashMap<(i32, u32), (Instant, msg::CentroidalState)> = HashMap::new();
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
    // Until both 10 s of stream (for the memory samples) and 20 replans, however long
    // a loaded machine takes for them (within the plan).
    while stream_start.elapsed() < STREAM || replans < 20 {
        assert!(
            stream_start.elapsed() < Duration::from_secs(28),
            "only {replans} replans before the plan ends:\n{}",
            node.log()
        );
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
            sent.insert(key, (now, state.clone()));
            newest_sent = now;
            state_writer.publish(state).unwrap();
            next_state += PERIOD;
        }
        while let Ok(Some((t, _))) = reader.take() {
            let received = Instant::now();
            let key = (t.header.stamp.sec, t.header.stamp.nanosec);
            let Some((sent_at, state)) = sent.get(&key) else {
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
            let err = start_error(&t, state);
            assert!(err < 1e-8, "knot 0 is not the state (error {err:e})");
            if t.status == msg::CentroidalTrajectory::CONVERGED {
                let r = dynamics_residual(&t, &plan);
                assert!(r < 1e-6, "dynamics residual {r:e}");
                let c = cone_violation(&t, &plan);
                assert!(c < 1e-6, "cone violation {c:e} body weights");
            }
            replans += 1;
            delays.push((received - *sent_at).as_secs_f64());
            // How far behind the newest state sent this replan's state was.
            ages.push((newest_sent - *sent_at).as_secs_f64());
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
        "{k} states at 100 Hz over {:.1?}: {replans} replans; state -> trajectory delay p50 {:.1} ms, p95 {:.1} ms, max {:.1} ms; replanned state behind the newest sent: p50 {:.1} ms, max {:.1} ms",
        stream_start.elapsed(),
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
