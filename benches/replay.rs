//! `cargo bench --bench replay`: throughput of `centroidal replay` in plans per second
//! on a long recording.
//!
//! The recording is made here with the node's own recorder (`centroidal_record::Recorder`):
//! 200 rounds of a CentroidalState then a ContactPlan (scenarios/capture_double_support,
//! one 1 s phase, 51 knots; each round's state moved a little so that every solve is a
//! real one), 10 ms apart in log time, plus a recorded final trajectory per plan as the
//! node would have published it, for replay to compare against. Then the `centroidal`
//! binary replays it, once with only the comparison table and once also writing the
//! output MCAP (`--output`); both are timed from process start to exit.
//!
//! In the benches' smoke mode (benches/support/smoke.rs: `CENTROIDAL_BENCH_SMOKE=1`, or
//! no `--bench` argument as under `cargo test --all-targets`) only 3 plans.

use centroidal_core::solve::Planner;
use centroidal_msgs::messages as msg;
use centroidal_record::writer::MessageTimes;
use centroidal_record::{
    schema, BagOptions, FileNaming, Recorder, RecorderOptions, CONTACT_PLAN_TOPIC, STATE_TOPIC,
    TRAJECTORY_TOPIC,
};
use centroidal_session::NodeSettings;
use centroidal_session::{convert, Scenario};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

#[path = "support/smoke.rs"]
mod smoke;

const T0: u64 = 1_700_000_000_000_000_000;
const MS: u64 = 1_000_000;

/// Writes `plans` rounds (state, plan, trajectory) to `path`; returns the seconds the
/// recorder took to accept them (the node's side of recording).
fn record_session(path: &Path, plans: usize) -> f64 {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let scenario = Scenario::load(&repo.join("scenarios/capture_double_support.yaml")).unwrap();
    let settings = centroidal_session::settings::planner_settings(&scenario).unwrap();
    let model = convert::contact_plan(&scenario.plan).unwrap();
    let mut options = BagOptions::new(FileNaming::Single(path.to_path_buf()));
    options.parameters = NodeSettings {
        planner: settings.clone(),
        ..Default::default()
    }
    .parameter_texts();
    let recorder = Recorder::start(RecorderOptions::new(options), None).unwrap();
    let mut queued = Duration::ZERO;
    for k in 0..plans {
        let mut state = scenario.state.clone();
        state.header.stamp = msg::Time::from_seconds(1_000_000.0 + k as f64);
        state.header.frame_id = "world".into();
        state.com.x += 5e-4 * (k as f64 * 0.37).sin();
        state.com_velocity.y += 5e-3 * (k as f64 * 0.11).cos();
        let mut plan = scenario.plan.clone();
        plan.plan_id = format!("plan_{k:03}");
        // What the node would have published: the solve of this plan from this state.
        let planner = Planner::new(
            model.clone(),
            convert::centroidal_state(&state).unwrap(),
            settings.clone(),
        )
        .unwrap();
        let result = planner.solve(|_| std::ops::ControlFlow::Continue(()));
        let best = result.best().expect("the capture solves");
        let trajectory = convert::trajectory_message(
            &best.trajectory,
            msg::Header {
                stamp: state.header.stamp,
                frame_id: "world".into(),
            },
            &plan.plan_id,
            best.iteration,
            result.status,
            &result.message,
            result.solve_time,
        );
        let at = |ms: u64| MessageTimes {
            log_time: T0 + (10 * k as u64 + ms) * MS,
            publish_time: T0 + (10 * k as u64 + ms) * MS,
        };
        let start = Instant::now();
        assert!(recorder.record(STATE_TOPIC, schema::CENTROIDAL_STATE, &state, at(0)));
        assert!(recorder.record(CONTACT_PLAN_TOPIC, schema::CONTACT_PLAN, &plan, at(1)));
        assert!(recorder.record(
            TRAJECTORY_TOPIC,
            schema::CENTROIDAL_TRAJECTORY,
            &trajectory,
            at(5)
        ));
        queued += start.elapsed();
    }
    let status = recorder.close();
    assert_eq!(status.error, None);
    assert_eq!(status.written, 3 * plans as u64);
    queued.as_secs_f64()
}

/// Runs `centroidal replay` and returns its wall time; checks every plan reproduced.
fn time_replay(input: &Path, plans: usize, output: Option<&Path>) -> f64 {
    let mut command = Command::new(env!("CARGO_BIN_EXE_centroidal"));
    command.arg("replay").arg(input);
    if let Some(out) = output {
        command.arg("--output").arg(out);
    }
    let start = Instant::now();
    let result = command.output().expect("the centroidal binary runs");
    let elapsed = start.elapsed().as_secs_f64();
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(
        stdout.starts_with(&format!("{plans} plans, {plans} states")),
        "{stdout}"
    );
    assert_eq!(
        stdout.matches("CONV/CONV").count(),
        plans,
        "every plan converged again:\n{stdout}"
    );
    elapsed
}

fn main() {
    let measuring = !smoke::smoke();
    let plans = if measuring { 200 } else { 3 };
    let dir = std::env::temp_dir().join(format!("centroidal-replay-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("long.mcap");
    let queued = record_session(&input, plans);
    let size = std::fs::metadata(&input).unwrap().len();
    let table = time_replay(&input, plans, None);
    let output = dir.join("replayed.mcap");
    let written = time_replay(&input, plans, Some(&output));
    let _ = std::fs::remove_dir_all(&dir);
    if !measuring {
        smoke::done("replay", &format!("{plans} plans replayed in {table:.2} s"));
        return;
    }
    println!(
        "\n## centroidal replay, {plans} plans of capture_double_support (51 knots), {:.1} MB recording",
        size as f64 / 1e6
    );
    println!(
        "recording them (Recorder::record, caller's side): {:.1} us per message",
        queued / (3 * plans) as f64 * 1e6
    );
    println!(
        "replay (comparison table only): {:.2} s, {:.0} plans/s",
        table,
        plans as f64 / table
    );
    println!(
        "replay --output (MCAP written): {:.2} s, {:.0} plans/s",
        written,
        plans as f64 / written
    );
}
