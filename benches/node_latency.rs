//! `cargo bench --bench node_latency`: latency from a CentroidalState message to its
//! replanned CentroidalTrajectory through `centroidal node` over DDS on loopback,
//! against the same replans solved in this process with no DDS
//! (`centroidal_core::solve::Planner`).
//!
//! The node binary is spawned on a random ROS domain with `replan_rate` 1000 (so the
//! rate limit never delays a replan); a `PlannerClient` publishes 1000 states at
//! 50 Hz, each slightly different (a real replan each time), and matches each reply by
//! its header stamp (= the state's stamp). The plan is scenarios/capture_double_support
//! (one 1 s phase, 51 knots). The stamps advance 1 µs per state, so every replan solves
//! (nearly) the whole plan; the in-process baseline makes the same replans, warm-started
//! from the previous one as the node does. States arriving while the solver is busy
//! are coalesced by the node (it always plans from the newest state), so some states get
//! no reply of their own; their number is printed.
//!
//! The node runs twice in the same run, without and with recording (`--record`, to a
//! file in the temporary directory), and the ratio of the two shows what recording
//! costs on this path.
//!
//! `cargo bench --bench node_latency -- method=gauss_newton` runs both the node and the
//! in-process replans with that `method` (default: the node's default), and prints the
//! KKT factorisations per replan (`newton_steps`) of the in-process closed loop.
//!
//! In the benches' smoke mode (benches/support/smoke.rs: `CENTROIDAL_BENCH_SMOKE=1`, or
//! no `--bench` argument as under `cargo test --all-targets`) only a few states.

use centroidal_core::solve::Planner;
use centroidal_msgs::messages as msg;
use centroidal_ros::client::{ClientOptions, PlannerClient};
use centroidal_session::{convert, Scenario};
use std::collections::HashMap;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[path = "support/smoke.rs"]
mod smoke;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

struct Node(Child);

impl Drop for Node {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child's pid; SIGTERM lets it leave the DDS graph.
        unsafe { libc::kill(self.0.id() as libc::pid_t, libc::SIGTERM) };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(10) {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// The k-th state: the scenario's, moved a little (sub-millimetre, mm/s).
fn state(scenario: &Scenario, k: usize, base: f64) -> msg::CentroidalState {
    let mut s = scenario.state.clone();
    s.header.stamp = msg::Time::from_seconds(base + k as f64 * 1e-6);
    s.com.x += 5e-4 * (k as f64 * 0.37).sin();
    s.com.y += 5e-4 * (k as f64 * 0.23).cos();
    s.com_velocity.x += 5e-3 * (k as f64 * 0.11).sin();
    s
}

thread_local! {
    static SOLVE_TIMES: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

fn main() {
    let measuring = !smoke::smoke();
    let count = if measuring { 1000 } else { 5 };
    let period = Duration::from_millis(20); // 50 Hz
    let scenario = Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap();
    let mut settings = centroidal_session::settings::planner_settings(&scenario).unwrap();
    let method = std::env::args()
        .find_map(|a| a.strip_prefix("method=").map(str::to_string))
        .unwrap_or_else(|| settings.method.name().to_string());
    settings.method = match method.as_str() {
        "sequence" => centroidal_core::model::Method::Sequence,
        "gauss_newton" => centroidal_core::model::Method::GaussNewton,
        other => panic!("method={other}: expected sequence or gauss_newton"),
    };

    // In process, no DDS: the same replans as the node makes (the plan started 1 ms before
    // the first state, what remains of it from each state's stamp, warm-started from the
    // previous solve as the node does).
    let plan = convert::contact_plan(&scenario.plan).unwrap();
    // Twice: warm-started from the previous trajectory and the interior point's
    // multipliers (what the node does, `centroidal_session::job::WarmStart`), and from
    // the trajectory alone (what it did before), for the factorisation counts side by
    // side; the latencies are the first pass's.
    let closed_loop = |with_multipliers: bool| {
        let mut latency = Vec::with_capacity(count);
        let mut factorisations = Vec::with_capacity(count);
        let mut previous: Option<(
            f64,
            centroidal_core::solve::Trajectory,
            Option<centroidal_core::solve::ConeMultipliers>,
        )> = None;
        for k in 0..count {
            let s = convert::centroidal_state(&state(&scenario, k, 0.0)).unwrap();
            let plan_time = 1e-3 + k as f64 * 1e-6;
            let start = Instant::now();
            let remaining = plan.remaining_after(plan_time).unwrap();
            let mut planner = Planner::new(remaining, s, settings.clone()).unwrap();
            if let Some((t, trajectory, multipliers)) = &previous {
                planner.warm_start(trajectory, plan_time - t);
                if let (true, Some(z)) = (with_multipliers, multipliers) {
                    planner.warm_start_multipliers(z);
                }
            }
            let result = planner.solve(|_| std::ops::ControlFlow::Continue(()));
            latency.push(start.elapsed().as_secs_f64());
            factorisations.push(result.newton_steps);
            let best = result
                .best()
                .unwrap_or_else(|| panic!("{}", result.message));
            previous = Some((
                plan_time,
                best.trajectory.clone(),
                result.multipliers.clone(),
            ));
        }
        factorisations.sort_unstable();
        (latency, factorisations)
    };
    let (mut in_process, factorisations) = closed_loop(true);
    let (_, primal_only) = closed_loop(false);

    // Over DDS, without and then with recording (the same node binary, the same
    // states): what recording costs on the state -> trajectory path.
    let (plain, plain_overhead) = over_dds(&scenario, count, period, None, &method);
    let mut node_solve = SOLVE_TIMES.with(|v| std::mem::take(&mut *v.borrow_mut()));
    node_solve.sort_by(f64::total_cmp);
    let bag = std::env::temp_dir().join(format!("centroidal-latency-{}.mcap", std::process::id()));
    let (recorded, _) = over_dds(&scenario, count, period, Some(&bag), &method);
    // At 10 Hz the solver is idle when each state arrives: what remains is transport and
    // serialization alone.
    let slow_count = if measuring { 100 } else { 2 };
    let (_, idle_overhead) = over_dds(
        &scenario,
        slow_count,
        Duration::from_millis(100),
        None,
        &method,
    );
    let bag_size = std::fs::metadata(&bag).map(|m| m.len()).unwrap_or(0);
    let _ = std::fs::remove_file(&bag);

    in_process.sort_by(f64::total_cmp);
    if !measuring {
        for (what, latencies) in [("without recording", &plain), ("recording", &recorded)] {
            assert!(
                !latencies.is_empty(),
                "{what}: no trajectory answered any of {count} states"
            );
        }
        assert!(bag_size > 0, "the recording node wrote nothing");
        smoke::done(
            "node_latency",
            &format!(
                "{} and {} (recording) of {count} states answered over DDS",
                plain.len(),
                recorded.len()
            ),
        );
        return;
    }
    let ms = |s: f64| s * 1e3;
    let (d50, d99) = (percentile(&plain, 0.5), percentile(&plain, 0.99));
    let (r50, r99) = (percentile(&recorded, 0.5), percentile(&recorded, 0.99));
    let (p50, p99) = (percentile(&in_process, 0.5), percentile(&in_process, 0.99));
    println!("\n## State -> replanned trajectory, capture_double_support (51 knots), {count} states at 50 Hz, method {method}");
    println!(
        "over DDS (node process, loopback): p50 {:.2} ms, p99 {:.2} ms ({} of {count} states answered; the rest coalesced while the solver was busy)",
        ms(d50),
        ms(d99),
        plain.len()
    );
    println!(
        "over DDS, recording to MCAP:       p50 {:.2} ms, p99 {:.2} ms ({} of {count} answered; {:.1} MB recorded)",
        ms(r50),
        ms(r99),
        recorded.len(),
        bag_size as f64 / 1e6
    );
    println!(
        "over DDS, latency - node solve_time: p50 {:.2} ms, p99 {:.2} ms (transport, serialization, waiting for a busy solver)",
        ms(percentile(&plain_overhead, 0.5)),
        ms(percentile(&plain_overhead, 0.99))
    );
    println!(
        "over DDS, the node's solve_time:   p50 {:.2} ms, p99 {:.2} ms (the in-process replans' own work, in the node)",
        ms(percentile(&node_solve, 0.5)),
        ms(percentile(&node_solve, 0.99))
    );
    println!(
        "  the same at 10 Hz ({slow_count} states, solver idle): p50 {:.2} ms, p99 {:.2} ms",
        ms(percentile(&idle_overhead, 0.5)),
        ms(percentile(&idle_overhead, 0.99))
    );
    println!(
        "in process (Planner, no DDS):      p50 {:.2} ms, p99 {:.2} ms",
        ms(p50),
        ms(p99)
    );
    println!(
        "in process, KKT factorisations per warm-started replan: p50 {}, p99 {}, max {} (from the trajectory alone: p50 {}, p99 {}, max {})",
        factorisations[count / 2],
        factorisations[(count * 99) / 100],
        factorisations[count - 1],
        primal_only[count / 2],
        primal_only[(count * 99) / 100],
        primal_only[count - 1]
    );
    println!(
        "ratio recording / not recording:   p50 {:.3}, p99 {:.3}",
        r50 / d50,
        r99 / d99
    );
    println!(
        "ratio DDS / in process:            p50 {:.2}, p99 {:.2}",
        d50 / p50,
        d99 / p99
    );
}

/// Sorted latencies (s) of the replies to `count` states sent at `period` to a node
/// started for this run, recording to `record` if given.
fn over_dds(
    scenario: &Scenario,
    count: usize,
    period: Duration,
    record: Option<&std::path::Path>,
    method: &str,
) -> (Vec<f64>, Vec<f64>) {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    // The two runs on different domains, so nothing of the first reaches the second.
    let domain = 100 + ((nanos ^ std::process::id()) % 60) as u16 + 60 * record.is_some() as u16;
    let params =
        std::env::temp_dir().join(format!("centroidal-latency-{}.yaml", std::process::id()));
    std::fs::write(
        &params,
        format!("centroidal_planner:\n  ros__parameters:\n    replan_rate: 1000.0\n    method: {method}\n"),
    )
    .unwrap();
    let mut command = Command::new(env!("CARGO_BIN_EXE_centroidal"));
    command.args(["node", "--params-file", params.to_str().unwrap()]);
    if let Some(file) = record {
        command.arg("--record").arg(file);
    }
    let node = Node(
        command
            .env("ROS_DOMAIN_ID", domain.to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("the node binary starts"),
    );
    let client = PlannerClient::with_options(
        domain,
        "latency_bench",
        ClientOptions {
            trajectory_depth: 50,
            ..ClientOptions::default()
        },
    )
    .unwrap();
    client.wait_for_planner(Duration::from_secs(30)).unwrap();

    // The plan, then a warm-up state that it is solved from (repeated until answered:
    // the node's best-effort reader may match the client's writer after the client saw
    // the match); the plan's stamp is zero, so it starts at that state's time.
    let base = 1_000_000.0;
    let mut plan_message = scenario.plan.clone();
    plan_message.plan_id = "latency".into();
    let warm = state(scenario, 0, base - 1e-3);
    client
        .plan(&plan_message, &warm, Duration::from_secs(60), |_| {})
        .expect("an answer to the warm-up state");
    let key = |t: &msg::Time| (t.sec, t.nanosec);

    let mut sent: HashMap<(i32, u32), Instant> = HashMap::with_capacity(count);
    let mut latencies = Vec::with_capacity(count);
    // Latency less the node's own solve time (the message's `solve_time`): DDS,
    // serialization, and waiting for a busy solver.
    let mut overheads = Vec::with_capacity(count);
    let mut next = Instant::now();
    let mut k = 0;
    let mut deadline = None;
    loop {
        let now = Instant::now();
        if k < count && now >= next {
            let s = state(scenario, k + 1, base);
            sent.insert(key(&s.header.stamp), Instant::now());
            client.publish_state(&s).unwrap();
            k += 1;
            next += period;
            if k == count {
                deadline = Some(Instant::now() + Duration::from_secs(2));
            }
        }
        while let Ok(Some(t)) = client.take_trajectory() {
            if let Some(at) = sent.get(&key(&t.header.stamp)) {
                let latency = at.elapsed().as_secs_f64();
                latencies.push(latency);
                overheads.push(latency - t.solve_time);
                SOLVE_TIMES.with(|v| v.borrow_mut().push(t.solve_time));
            }
        }
        if deadline.is_some_and(|d| Instant::now() > d) {
            break;
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    drop(client);
    drop(node); // SIGTERM: a recording node finishes its file
    let _ = std::fs::remove_file(&params);
    latencies.sort_by(f64::total_cmp);
    overheads.sort_by(f64::total_cmp);
    (latencies, overheads)
}
