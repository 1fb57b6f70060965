//! The Time rules of docs/time.md, over DDS, against the node binary: a ros2-client peer
//! in this process plays a robot stack (plans stamped T0, states stamped with their
//! measurement time, made from the node's own last trajectory, with a push), and
//! every refusal is followed by a good plan that is answered.
//!
//! - a new plan is not solved from a state older than T0 - max_state_age: the node
//!   waits and says so, and solves from the next fresh state;
//! - a state shortly before T0 is planned as the state at T0: header stamp T0, knot 0
//!   the state, the trajectory ending at T0 + duration (to the nanosecond);
//! - in the closed loop every trajectory is stamped with a state that was sent, starts
//!   at it (1e-8) and ends at T0 + duration, with exact dynamics and wrenches in their
//!   cones, and a push is replanned from;
//! - a state older than the one planned from is ignored, one stamped far in the future
//!   refused, both with a log line; an unstamped state means "now";
//! - with `use_sim_time` the clock is /clock (rosgraph_msgs/Clock): unstamped states
//!   take its time, stamps are judged by it, a jump back is noticed, and no state is
//!   taken before the first /clock.

mod node_support;

use centroidal_msgs::messages as msg;
use centroidal_ros::client::PlannerClient;
use centroidal_session::Scenario;
use node_support::physics::{
    cone_violation, duration_ns, dynamics_residual, final_speed, ns, start_error,
};
use node_support::*;
use std::collections::HashMap;
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(60);

/// The capture scenario standing almost still, so that a solve of a few seconds of plan
/// converges in a few iterations and the loop replans many times.
fn scenario() -> Scenario {
    let mut s = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    s.state.com_velocity = msg::Vector3 {
        x: 0.03,
        y: 0.01,
        z: 0.0,
    };
    s
}

fn params(name: &str, body: &str) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("centroidal-{name}-{}.yaml", std::process::id()));
    std::fs::write(
        &path,
        format!("centroidal_planner:\n  ros__parameters:\n{body}"),
    )
    .unwrap();
    path
}

fn stamped(scenario: &Scenario, seconds: f64) -> msg::CentroidalState {
    let mut s = scenario.state.clone();
    s.header.stamp = msg::Time::from_seconds(seconds);
    s.header.frame_id = "world".into();
    s
}

/// A plan of `scenario` renamed, `duration` s long, starting at `start` (0 = unset).
fn plan(scenario: &Scenario, id: &str, start: f64, duration: f64) -> msg::ContactPlan {
    let mut p = scenario.plan.clone();
    p.plan_id = id.into();
    p.phases[0].duration = duration;
    if start != 0.0 {
        p.header.stamp = msg::Time::from_seconds(start);
    }
    p.header.frame_id = "world".into();
    p
}

struct Loop<'a> {
    peer: &'a PlannerClient,
    node: &'a mut NodeProcess,
    received: Vec<msg::CentroidalTrajectory>,
}

impl Loop<'_> {
    /// Takes trajectories until one satisfies `done`, publishing `state` (if any) every
    /// 100 ms meanwhile: a volatile state sent before the node's reader matched ours is
    /// lost, and a state estimator keeps publishing anyway.
    fn until(
        &mut self,
        what: &str,
        state: Option<&msg::CentroidalState>,
        mut done: impl FnMut(&msg::CentroidalTrajectory) -> bool,
    ) -> msg::CentroidalTrajectory {
        let start = Instant::now();
        let mut last = None::<Instant>;
        loop {
            if let Some(s) = state {
                if last.is_none_or(|t| t.elapsed() > Duration::from_millis(100)) {
                    self.peer.state_writer.publish(s.clone()).unwrap();
                    last = Some(Instant::now());
                }
            }
            while let Ok(Some((t, _))) = self.peer.trajectory_reader.take() {
                self.received.push(t.clone());
                if done(&t) {
                    return t;
                }
            }
            self.node.assert_alive();
            assert!(
                start.elapsed() < LIMIT,
                "{what}: nothing within {LIMIT:?}:\n{}",
                self.node.log()
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Publishes `state` every 50 ms until the node's log contains `needle`.
    fn publish_until_log(&mut self, state: &msg::CentroidalState, needle: &str) {
        let start = Instant::now();
        while !self.node.log().contains(needle) {
            self.peer.state_writer.publish(state.clone()).unwrap();
            self.node.assert_alive();
            assert!(
                start.elapsed() < LIMIT,
                "no {needle:?} in the log:\n{}",
                self.node.log()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Publishes `plan` and returns its first answer (republishing `state` meanwhile).
    fn answer(
        &mut self,
        plan: &msg::ContactPlan,
        state: Option<&msg::CentroidalState>,
    ) -> msg::CentroidalTrajectory {
        self.peer.plan_writer.publish(plan.clone()).unwrap();
        let id = plan.plan_id.clone();
        self.until(&format!("an answer to {id}"), state, |t| t.plan_id == id)
    }
}

/// Physics and boundary checks every trajectory of these tests must pass.
fn check_physics(t: &msg::CentroidalTrajectory, plan: &msg::ContactPlan) {
    assert!(
        t.status <= msg::CentroidalTrajectory::ITERATION_LIMIT && t.knots.len() >= 2,
        "status {}: {}",
        t.status,
        t.message
    );
    let residual = dynamics_residual(t, plan);
    assert!(residual < 1e-6, "dynamics residual {residual:e}");
    let cone = cone_violation(t, plan);
    assert!(cone < 1e-6, "cone violation {cone:e} body weights");
    assert!(final_speed(t) < 1e-5, "does not end at rest");
}

/// The trajectory ends at T0 + duration: header stamp + last knot, in integer ns.
fn end_error_ns(t: &msg::CentroidalTrajectory, t0: &msg::Time, duration: f64) -> i64 {
    let end = ns(&t.header.stamp) + duration_ns(&t.knots.last().unwrap().time_from_start);
    (end - (ns(t0) + (duration * 1e9).round() as i64)).abs()
}

/// A state `at` seconds after `t`'s knot 0, linearly between its knots.
fn state_along(t: &msg::CentroidalTrajectory, at: f64, stamp: f64) -> msg::CentroidalState {
    let k = t
        .knots
        .windows(2)
        .position(|p| p[1].time_from_start.seconds() >= at)
        .unwrap_or(t.knots.len() - 2);
    let (a, b) = (&t.knots[k], &t.knots[k + 1]);
    let (ta, tb) = (a.time_from_start.seconds(), b.time_from_start.seconds());
    let s = ((at - ta) / (tb - ta)).clamp(0.0, 1.0);
    let mix = |x: f64, y: f64| x + s * (y - x);
    msg::CentroidalState {
        header: msg::Header {
            stamp: msg::Time::from_seconds(stamp),
            frame_id: "world".into(),
        },
        com: msg::Point {
            x: mix(a.com.x, b.com.x),
            y: mix(a.com.y, b.com.y),
            z: mix(a.com.z, b.com.z),
        },
        com_velocity: msg::Vector3 {
            x: mix(a.com_velocity.x, b.com_velocity.x),
            y: mix(a.com_velocity.y, b.com_velocity.y),
            z: mix(a.com_velocity.z, b.com_velocity.z),
        },
        angular_momentum: msg::Vector3 {
            x: mix(a.angular_momentum.x, b.angular_momentum.x),
            y: mix(a.angular_momentum.y, b.angular_momentum.y),
            z: mix(a.angular_momentum.z, b.angular_momentum.z),
        },
    }
}

#[test]
fn a_robot_stack_loop_follows_the_time_rules() {
    let domain = random_domain(0);
    let file = params(
        "time",
        "    time_step: 0.1\n    replan_rate: 20.0\n    max_state_age: 0.5\n    clock_tolerance: 0.5\n",
    );
    let mut node = NodeProcess::start(domain, "time", &["--params-file", file.to_str().unwrap()]);
    let peer = planner_client(domain, "time_test_peer", Some(50));
    wait_for_planner(&peer, &node, LIMIT);
    let s = scenario();
    let mut lp = Loop {
        peer: &peer,
        node: &mut node,
        received: Vec::new(),
    };

    // 1. The previous session's last state, 4 s before the new plan's T0: not planned
    //    from; the node says why and waits, then plans from a fresh state.
    let t0 = wall_time();
    let p1 = plan(&s, "after_an_old_state", t0, 4.0);
    peer.plan_writer.publish(p1.clone()).unwrap();
    let old = stamped(&s, t0 - 4.0);
    lp.publish_until_log(&old, "plan 'after_an_old_state' starts at");
    let log = lp.node.log();
    assert!(
        log.contains("more than max_state_age = 0.5 s; waiting for a newer state"),
        "{log}"
    );
    let fresh = stamped(&s, wall_time());
    let answer = lp.until("an answer from the fresh state", Some(&fresh), |t| {
        t.plan_id == p1.plan_id
    });
    assert_eq!(
        answer.header.stamp, fresh.header.stamp,
        "planned from the fresh state"
    );
    check_physics(&answer, &p1);
    assert!(start_error(&answer, &fresh) < 1e-8);
    assert!(end_error_ns(&answer, &p1.header.stamp, 4.0) <= 10);
    assert!(
        !lp.received
            .iter()
            .any(|t| t.header.stamp == old.header.stamp),
        "a trajectory from the old state"
    );

    // 2. A plan starting 0.3 s from now, and a state 87 ms before its start: planned as
    //    the state at T0, the whole plan, header stamp T0 (not shifted).
    let t0 = wall_time() + 0.3;
    let p2 = plan(&s, "closed_loop", t0, 4.0);
    let before = stamped(&s, t0 - 0.087);
    peer.plan_writer.publish(p2.clone()).unwrap();
    let first = lp.until("an answer to closed_loop", Some(&before), |t| {
        t.plan_id == p2.plan_id
    });
    assert_eq!(first.header.stamp, p2.header.stamp, "header stamp = T0");
    assert!(start_error(&first, &before) < 1e-8, "knot 0 is the state");
    assert_eq!(
        end_error_ns(&first, &p2.header.stamp, 4.0),
        0,
        "ends at T0 + 4 s"
    );
    assert_eq!(first.knots.len(), 41, "the whole plan at 0.1 s");
    check_physics(&first, &p2);

    // 3. The closed loop: 50 Hz states along the node's newest trajectory, a push of
    //    +0.08 m/s sideways at T0 + 0.6 s (its free motion added until the node has
    //    replanned from a pushed state).
    let push_at = t0 + 0.6;
    let push = 0.08;
    let mut sent: HashMap<(i32, u32), msg::CentroidalState> = HashMap::new();
    let mut latest = first.clone();
    let mut replans = 0;
    let mut from_pushed = 0;
    let deadline = t0 + 3.0;
    while wall_time() < deadline {
        let now = wall_time();
        if now >= t0 {
            let at = now - latest.header.stamp.seconds();
            let mut state = state_along(&latest, at, now);
            if now >= push_at && latest.header.stamp.seconds() < push_at {
                state.com_velocity.y += push;
                state.com.y += push * (now - push_at);
            }
            sent.insert(
                (state.header.stamp.sec, state.header.stamp.nanosec),
                state.clone(),
            );
            peer.state_writer.publish(state).unwrap();
        }
        while let Ok(Some((t, _))) = peer.trajectory_reader.take() {
            if t.plan_id != p2.plan_id || t.header.stamp == first.header.stamp {
                continue;
            }
            let key = (t.header.stamp.sec, t.header.stamp.nanosec);
            let state = sent
                .get(&key)
                .unwrap_or_else(|| panic!("trajectory stamped {key:?}: no state sent then"));
            let e = start_error(&t, state);
            assert!(e < 1e-8, "knot 0 is {e:e} from its state");
            assert!(end_error_ns(&t, &p2.header.stamp, 4.0) <= 10, "end shifted");
            check_physics(&t, &p2);
            assert!(t.header.stamp.seconds() > latest.header.stamp.seconds());
            if t.header.stamp.seconds() >= push_at {
                from_pushed += 1;
            }
            replans += 1;
            latest = t;
        }
        // The pace of a 50 Hz state estimator, not a wait for the node.
        std::thread::sleep(Duration::from_millis(20));
    }
    eprintln!("closed loop: {replans} replans, {from_pushed} from pushed states");
    assert!(
        replans >= 3 && from_pushed >= 1,
        "{replans} replans, {from_pushed} after the push:\n{}",
        lp.node.log()
    );
    // A replan from one of the last states sent can still be on its way: the newest
    // state the node planned from is that of the last trajectory it publishes, which
    // the stale state below must be 0.2 s older than.
    let settle = Instant::now();
    while settle.elapsed() < Duration::from_millis(500) {
        while let Ok(Some((t, _))) = peer.trajectory_reader.take() {
            if t.plan_id == p2.plan_id && t.header.stamp.seconds() > latest.header.stamp.seconds() {
                latest = t;
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }

    // From here each plan starts 0.6 s after the newest state sent, so that the node,
    // holding nothing recent enough, waits for the good state that follows (stamped
    // 0.4 s before T0: planned as the state at T0).
    let mut newest = wall_time().max(latest.header.stamp.seconds());
    let mut next_plan = |id: &str| {
        let t0 = newest + 0.6;
        newest = t0 - 0.4;
        (plan(&s, id, t0, 4.0), stamped(&s, t0 - 0.4))
    };

    // 4. Older than the state planned from: ignored, said so; then a good plan answers.
    let stale = stamped(&s, latest.header.stamp.seconds() - 0.2);
    lp.publish_until_log(&stale, "ignoring a state 0.2");
    let (p3, good) = next_plan("after_an_older_state");
    let answer = lp.answer(&p3, Some(&good));
    assert_eq!(answer.header.stamp, p3.header.stamp);
    assert!(start_error(&answer, &good) < 1e-8);
    check_physics(&answer, &p3);
    assert!(!lp
        .received
        .iter()
        .any(|t| t.header.stamp == stale.header.stamp));

    // 5. Stamped 10 s ahead of the node's clock: refused, said so; then answered.
    let future = stamped(&s, wall_time() + 10.0);
    lp.publish_until_log(&future, "after the node's clock (clock_tolerance = 0.5 s)");
    let (p4, good) = next_plan("after_a_future_state");
    let answer = lp.answer(&p4, Some(&good));
    assert_eq!(answer.header.stamp, p4.header.stamp);
    assert!(start_error(&answer, &good) < 1e-8);
    check_physics(&answer, &p4);
    assert!(!lp
        .received
        .iter()
        .any(|t| t.header.stamp == future.header.stamp));

    // 6. Unstamped: "now", the node's receive time, between sending and receiving; the
    //    plan of step 5 is replanned from it.
    let mut now_state = good.clone();
    now_state.header.stamp = msg::Time::default();
    now_state.com_velocity.x += 0.01;
    let sent_at = wall_time();
    let known: Vec<msg::Time> = lp.received.iter().map(|t| t.header.stamp).collect();
    let answer = lp.until("a replan from an unstamped state", Some(&now_state), |t| {
        t.plan_id == p4.plan_id && !known.contains(&t.header.stamp)
    });
    let got_at = wall_time();
    let stamp = answer.header.stamp.seconds();
    assert!(
        stamp >= sent_at - 1e-3 && stamp <= got_at,
        "{sent_at} <= {stamp} <= {got_at}"
    );
    assert!(start_error(&answer, &now_state) < 1e-8);
    assert!(end_error_ns(&answer, &p4.header.stamp, 4.0) <= 10);
    check_physics(&answer, &p4);

    // Every answer taken on the way, not only the ones asserted on above.
    for t in &lp.received {
        let plan = [&p1, &p2, &p3, &p4]
            .into_iter()
            .find(|p| p.plan_id == t.plan_id)
            .unwrap_or_else(|| panic!("an answer to an unknown plan {}", t.plan_id));
        check_physics(t, plan);
    }
    drop(lp);
    drop(peer);
    let log = node.terminate(Duration::from_secs(15));
    assert!(!log.contains("panicked"), "{log}");
    let _ = std::fs::remove_file(file);
}

#[test]
fn with_use_sim_time_the_clock_is_the_clock_topic() {
    use centroidal_ros::clock::Clock;
    let domain = random_domain(1);
    let file = params("simtime", "    use_sim_time: true\n");
    let mut node = NodeProcess::start(
        domain,
        "simtime",
        &["--params-file", file.to_str().unwrap()],
    );
    let (peer, clock) =
        planner_client_with(domain, "simtime_test_peer", Some(50), false, clock_writer);
    let s = scenario();
    wait_for_planner(&peer, &node, LIMIT);
    if let Err(e) = peer.wait_for(LIMIT, "the node's /clock reader did not match", |c| {
        clock.get_subscription_count(&c.node) > 0
    }) {
        panic!("{e}:\n{}", node.log());
    }
    let mut lp = Loop {
        peer: &peer,
        node: &mut node,
        received: Vec::new(),
    };
    // Before any /clock: no time to judge a state by.
    let early = stamped(&s, 1000.0);
    lp.publish_until_log(&early, "no /clock (rosgraph_msgs/Clock) has arrived yet");

    // Simulated time 1000.25 s: an unstamped state is planned at it.
    let tick = |t: f64| Clock {
        clock: msg::Time::from_seconds(t),
    };
    let begin = Instant::now();
    let p1 = plan(&s, "sim_unstamped", 0.0, 1.0);
    peer.plan_writer.publish(p1.clone()).unwrap();
    let mut unstamped = s.state.clone();
    unstamped.header.stamp = msg::Time::default();
    let answer = loop {
        clock.publish(tick(1000.25)).unwrap();
        peer.state_writer.publish(unstamped.clone()).unwrap();
        if let Ok(Some((t, _))) = peer.trajectory_reader.take() {
            if t.plan_id == p1.plan_id {
                break t;
            }
        }
        assert!(begin.elapsed() < LIMIT, "{}", lp.node.log());
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(
        answer.header.stamp,
        msg::Time::from_seconds(1000.25),
        "sim time"
    );
    check_physics(&answer, &p1);

    // A stamp 5 s ahead of the simulated clock is refused (it is long past the wall
    // clock); one just behind it is taken.
    let ahead = stamped(&s, 1005.25);
    lp.publish_until_log(&ahead, "5.000 s after the node's clock");
    let p2 = plan(&s, "sim_stamped", 0.0, 1.0);
    let behind = stamped(&s, 1000.2 + 0.06);
    // The plan may first be solved from the unstamped state held (at 1000.25) if it
    // arrives before `behind`; `behind` is then replanned from.
    lp.peer.plan_writer.publish(p2.clone()).unwrap();
    let answer = lp.until("an answer from the state just behind", Some(&behind), |t| {
        t.plan_id == p2.plan_id && t.header.stamp == behind.header.stamp
    });
    check_physics(&answer, &p2);
    assert!(!lp
        .received
        .iter()
        .any(|t| t.header.stamp == ahead.header.stamp));

    // The simulation restarts: the clock goes back to 3 s, and states of the new time
    // line are planned from (they are older than the ones held).
    let begin = Instant::now();
    while !lp.node.log().contains("/clock went back") {
        clock.publish(tick(3.0)).unwrap();
        assert!(begin.elapsed() < LIMIT, "{}", lp.node.log());
        std::thread::sleep(Duration::from_millis(50));
    }
    let p3 = plan(&s, "sim_restarted", 0.0, 1.0);
    let restarted = stamped(&s, 3.0);
    let answer = lp.answer(&p3, Some(&restarted));
    assert_eq!(answer.header.stamp, restarted.header.stamp);
    check_physics(&answer, &p3);

    for t in &lp.received {
        let plan = [&p1, &p2, &p3]
            .into_iter()
            .find(|p| p.plan_id == t.plan_id)
            .unwrap_or_else(|| panic!("an answer to an unknown plan {}", t.plan_id));
        check_physics(t, plan);
    }
    drop(lp);
    drop(clock);
    drop(peer);
    node.terminate(Duration::from_secs(15));
    let _ = std::fs::remove_file(file);
}
