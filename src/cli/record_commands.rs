//! `centroidal recover` and `centroidal replay` (see [`crate::record`]).

use super::{EXIT_BAD_INPUT, EXIT_NO_PLAN, EXIT_OK};
use centroidal_core::solve::PlanStatus;
use centroidal_record::recover;
use centroidal_ros::realtime_replay::{self, RealtimeOptions};
use centroidal_session::replay;
use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

pub fn recover(input: &Path, output: &Path) -> i32 {
    match recover::recover(input, output) {
        Ok(r) => {
            if let Some(reason) = &r.scan.stopped {
                println!("{}: {reason}", input.display());
            } else {
                println!("{}: complete file", input.display());
            }
            if r.scan.damaged_chunks > 0 {
                println!("skipped {} damaged chunk(s)", r.scan.damaged_chunks);
            }
            println!(
                "recovered {} messages, {} schemas, {} channels, {} metadata records, {} attachments into {}",
                r.messages,
                r.schemas,
                r.channels,
                r.metadata,
                r.attachments,
                output.display()
            );
            EXIT_OK
        }
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_BAD_INPUT
        }
    }
}

fn status_name(code: u8) -> &'static str {
    [
        PlanStatus::Converged,
        PlanStatus::IterationLimit,
        PlanStatus::Infeasible,
        PlanStatus::InvalidPlan,
        PlanStatus::SolverError,
    ]
    .into_iter()
    .find(|s| s.code() == code)
    .map_or("?", |s| s.name())
}

pub fn replay(
    input: &Path,
    output: Option<&Path>,
    overrides: &[centroidal_session::SettingOverride],
    simulate: bool,
) -> i32 {
    let options = replay::ReplayOptions {
        overrides: overrides.to_vec(),
        output: output.map(Path::to_path_buf),
        mode: if simulate {
            replay::ReplayMode::Simulate
        } else {
            replay::ReplayMode::Auto
        },
    };
    // Progress on stderr at most twice a second, and only on long replays.
    let started = Instant::now();
    let mut last = started;
    let mut shown = false;
    let mut progress = |done: usize, total: usize| {
        let now = Instant::now();
        if now.duration_since(started) > Duration::from_secs(1)
            && (now.duration_since(last) > Duration::from_millis(500) || done == total)
        {
            eprint!("\rreplay: {done}/{total}");
            let _ = std::io::stderr().flush();
            last = now;
            shown = true;
        }
    };
    let report = match replay::replay(input, &options, &mut progress) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_INPUT;
        }
    };
    if shown {
        eprintln!();
    }
    for note in &report.notes {
        eprintln!("note: {note}");
    }
    println!(
        "{} plans, {} states read from {}; {} ({} solves)",
        report.plans,
        report.states,
        input.display(),
        match report.mode {
            replay::ReplayMode::Redo => "redid every recorded answer",
            _ => "simulated the node's scheduling from the log times",
        },
        report.jobs.len()
    );
    println!(
        "{:<24} {:>9} {:>15} {:>11} {:>11} {:>25} {:>17} {:>12}",
        "plan_id",
        "from [s]",
        "status old/new",
        "knots",
        "iterations",
        "cost old/new",
        "solve ms old/new",
        "max dCoM [m]"
    );
    let mut all_solved = true;
    for p in &report.jobs {
        let new = &p.replayed;
        let (status, knots, iterations, cost, time) = match &p.recorded {
            Some(old) => (
                format!("{}/{}", short_status(old.status), short_status(new.status)),
                format!("{}/{}", old.knots, new.knots),
                format!("{}/{}", old.iteration, new.iteration),
                format!("{:.4e}/{:.4e}", old.cost, new.cost),
                format!("{:.1}/{:.1}", old.solve_time * 1e3, new.solve_time * 1e3),
            ),
            None => (
                format!("-/{}", short_status(new.status)),
                format!("-/{}", new.knots),
                format!("-/{}", new.iteration),
                format!("-/{:.4e}", new.cost),
                format!("-/{:.1}", new.solve_time * 1e3),
            ),
        };
        let difference = p
            .max_com_difference
            .map_or("-".to_string(), |d| format!("{d:.3e}"));
        println!(
            "{:<24} {:>9.3} {status:>15} {knots:>11} {iterations:>11} {cost:>25} {time:>17} {difference:>12}",
            p.plan_id, p.plan_time
        );
        if !p.solved() {
            all_solved = false;
            println!("    {}: {}", status_name(new.status), p.message);
        }
    }
    if let Some(out) = &report.output {
        println!("wrote {}", out.display());
    }
    if all_solved {
        EXIT_OK
    } else {
        EXIT_NO_PLAN
    }
}

fn short_status(code: u8) -> &'static str {
    match code {
        0 => "CONV",
        1 => "ITER",
        2 => "INFEAS",
        3 => "INVALID",
        4 => "ERROR",
        _ => "?",
    }
}

/// `centroidal replay --realtime IN.mcap [--remap FROM:=TO]...`: the recorded inputs
/// on DDS at their recorded pace, for a running node.
pub fn replay_realtime(
    input: &Path,
    remaps: &[centroidal_ros::Remap],
    enclave: Option<&str>,
) -> i32 {
    let domain_id = match centroidal_ros::domain_id_from_env() {
        Ok(d) => d,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_INPUT;
        }
    };
    let options = RealtimeOptions {
        domain_id,
        remaps: remaps.to_vec(),
        enclave: enclave.map(str::to_string),
        ..Default::default()
    };
    match realtime_replay::replay_realtime(input, &options, &mut |line| eprintln!("replay: {line}"))
    {
        Ok(report) => {
            for note in &report.notes {
                eprintln!("note: {note}");
            }
            println!(
                "published {} plans and {} states from {} on {} over {:.3} s (recorded over {:.3} s; at most {:.1} ms late)",
                report.plans,
                report.states,
                input.display(),
                report.topics.join(", "),
                report.replayed_span.as_secs_f64(),
                report.recorded_span.as_secs_f64(),
                report.max_lateness.as_secs_f64() * 1e3
            );
            EXIT_OK
        }
        Err(e) => {
            eprintln!("error: {e}");
            // A file that cannot be read is bad input; no node to talk to is not.
            if e.starts_with("no subscriber") {
                EXIT_NO_PLAN
            } else {
                EXIT_BAD_INPUT
            }
        }
    }
}
