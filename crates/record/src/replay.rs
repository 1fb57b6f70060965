//! `centroidal replay`: replans a recorded session offline.
//!
//! Input: an MCAP file with ContactPlan and CentroidalState messages, ours or one that
//! `ros2 bag record` made of the same topics. Messages are recognised by their schema
//! name (`centroidal_msgs/msg/ContactPlan`, `.../CentroidalState`, `.../CentroidalTrajectory`),
//! whatever the topic, and decoded from CDR with the crate's own mirrors.
//!
//! In log order, as the node does: each plan is solved from the newest state received
//! before it (a plan that arrives before any state waits for the next one), over what
//! remains of it at the state's time when the plan's stamp is set. The settings are the
//! recorded ones (the newest `centroidal` metadata record in force at the plan's log
//! time) overridden by `--set`. The output holds the inputs as recorded and the new
//! trajectories on `/centroidal/trajectory`, in the same format as the recorder's.

use super::scan::{self, Event, ScanReport};
use super::schema;
use super::writer::{
    self, BagOptions, BagWriter, FileNaming, MessageTimes, KEY_SINCE, METADATA_NAME,
    PARAMETER_PREFIX,
};
use centroidal_core::model::settings::SettingValue;
use centroidal_core::model::PlannerSettings;
use centroidal_core::solve::{PlanStatus, Planner};
use centroidal_msgs::{cdr, convert, messages as msg};
use centroidal_session::NodeSettings;
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

/// Where the replanned trajectories are written.
pub use centroidal_session::topics::TRAJECTORY_TOPIC;

/// What a trajectory message says, for the comparison table.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectorySummary {
    pub iteration: u32,
    pub status: u8,
    pub cost: f64,
    pub solve_time: f64,
    pub knots: usize,
}

impl TrajectorySummary {
    fn of(m: &msg::CentroidalTrajectory) -> Self {
        TrajectorySummary {
            iteration: m.iteration,
            status: m.status,
            cost: m.angular_momentum_cost,
            solve_time: m.solve_time,
            knots: m.knots.len(),
        }
    }
}

/// One replanned plan.
#[derive(Debug, Clone)]
pub struct PlanReplay {
    pub plan_id: String,
    /// Log time (ns) of the message that started the solve (the plan, or the first state
    /// after it).
    pub log_time: u64,
    /// The recorded final trajectory of the same solve, if the file has one.
    pub recorded: Option<TrajectorySummary>,
    pub replayed: TrajectorySummary,
    /// Largest |CoM_new(t) - CoM_recorded(t)| over the new knots (m); the recorded CoM is
    /// interpolated linearly where the knot times differ.
    pub max_com_difference: Option<f64>,
    /// The new trajectory's message (solver message, or why it is INVALID_PLAN).
    pub message: String,
    pub trajectory: msg::CentroidalTrajectory,
}

#[derive(Debug, Clone, Default)]
pub struct ReplayReport {
    pub plans: Vec<PlanReplay>,
    pub scan: ScanReport,
    /// Plans not solved, and recorded parameters that were not applied, with the reason.
    pub notes: Vec<String>,
    pub output: Option<PathBuf>,
    pub states: usize,
}

#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// `name=value` solver settings applied over the recorded ones.
    pub overrides: Vec<String>,
    pub output: Option<PathBuf>,
}

struct Recorded<T> {
    topic: String,
    times: MessageTimes,
    payload: Vec<u8>,
    message: T,
}

enum Input {
    Plan(Recorded<msg::ContactPlan>),
    State(Recorded<msg::CentroidalState>),
}

impl Input {
    fn log_time(&self) -> u64 {
        match self {
            Input::Plan(p) => p.times.log_time,
            Input::State(s) => s.times.log_time,
        }
    }
}

/// The recorded trajectories, kept small: what the comparison needs.
struct RecordedTrajectory {
    log_time: u64,
    plan_id: String,
    stamp: msg::Time,
    intermediate: bool,
    summary: TrajectorySummary,
    times: Vec<f64>,
    com: Vec<[f64; 3]>,
}

/// A state with the time the node would give it: its stamp, or the receive time.
#[derive(Clone)]
struct TimedState {
    stamp: msg::Time,
    time: f64,
    message: msg::CentroidalState,
}

fn parse_overrides(overrides: &[String]) -> Result<Vec<(String, SettingValue)>, String> {
    let mut parsed = Vec::new();
    let mut check = NodeSettings::default();
    for o in overrides {
        let Some((name, value)) = o.split_once('=') else {
            return Err(format!("--set {o}: expected NAME=VALUE"));
        };
        let value = SettingValue::parse(value);
        check
            .set(name.trim(), &value)
            .map_err(|e| format!("--set: {e}"))?;
        parsed.push((name.trim().to_string(), value));
    }
    Ok(parsed)
}

/// The recorded text of a parameter as a setting value (texts may carry YAML quotes).
fn parameter_value(text: &str) -> SettingValue {
    let t = text.trim();
    let unquoted = t
        .strip_prefix('"')
        .and_then(|s| s.strip_suffix('"'))
        .unwrap_or(t);
    SettingValue::parse(unquoted)
}

/// Replays `input` (see the module documentation). `progress(done, total)` is called
/// after each plan.
pub fn replay(
    input: &Path,
    options: &ReplayOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ReplayReport, String> {
    let overrides = parse_overrides(&options.overrides)?;
    let mut inputs = Vec::new();
    let mut recorded_trajectories = Vec::new();
    let mut parameter_records: Vec<(u64, BTreeMap<String, String>)> = Vec::new();
    let mut notes = Vec::new();
    let mut undecodable = 0usize;
    let scan_report = scan::scan(input, |event| {
        match event {
            Event::Metadata(m) if m.name == METADATA_NAME => {
                let since = m
                    .metadata
                    .get(KEY_SINCE)
                    .and_then(|s| s.parse().ok())
                    .unwrap_or(0);
                let params = m
                    .metadata
                    .iter()
                    .filter_map(|(k, v)| {
                        k.strip_prefix(PARAMETER_PREFIX)
                            .map(|name| (name.to_string(), v.clone()))
                    })
                    .collect();
                parameter_records.push((since, params));
            }
            Event::Message(m) => {
                let Some(schema) = &m.channel.schema else {
                    return Ok(());
                };
                if m.channel.message_encoding != writer::MESSAGE_ENCODING {
                    return Ok(());
                }
                let times = MessageTimes {
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                };
                let topic = m.channel.topic.clone();
                match schema.name.as_str() {
                    schema::CONTACT_PLAN => match cdr::from_cdr::<msg::ContactPlan>(&m.data) {
                        Ok(message) => inputs.push(Input::Plan(Recorded {
                            topic,
                            times,
                            payload: m.data.into_owned(),
                            message,
                        })),
                        Err(_) => undecodable += 1,
                    },
                    schema::CENTROIDAL_STATE => {
                        match cdr::from_cdr::<msg::CentroidalState>(&m.data) {
                            Ok(message) => inputs.push(Input::State(Recorded {
                                topic,
                                times,
                                payload: m.data.into_owned(),
                                message,
                            })),
                            Err(_) => undecodable += 1,
                        }
                    }
                    schema::CENTROIDAL_TRAJECTORY => {
                        match cdr::from_cdr::<msg::CentroidalTrajectory>(&m.data) {
                            Ok(t) => recorded_trajectories.push(RecordedTrajectory {
                                log_time: m.log_time,
                                // A prefix: the node appends recording errors.
                                intermediate: t.message.starts_with(
                                    centroidal_session::planning::INTERMEDIATE_ITERATE_MESSAGE,
                                ),
                                summary: TrajectorySummary::of(&t),
                                times: t
                                    .knots
                                    .iter()
                                    .map(|k| k.time_from_start.seconds())
                                    .collect(),
                                com: t
                                    .knots
                                    .iter()
                                    .map(|k| [k.com.x, k.com.y, k.com.z])
                                    .collect(),
                                plan_id: t.plan_id,
                                stamp: t.header.stamp,
                            }),
                            Err(_) => undecodable += 1,
                        }
                    }
                    _ => {}
                }
            }
            _ => {}
        }
        Ok(())
    })
    .map_err(|e| e.to_string())?;
    if let Some(reason) = &scan_report.stopped {
        notes.push(format!(
            "{}: read up to byte {} only: {reason}",
            input.display(),
            scan_report.valid_bytes
        ));
    }
    if undecodable > 0 {
        notes.push(format!(
            "{undecodable} message(s) did not decode and were skipped"
        ));
    }
    // Log order; the sort is stable, so equal times keep file order.
    inputs.sort_by_key(Input::log_time);
    recorded_trajectories.sort_by_key(|t| t.log_time);
    parameter_records.sort_by_key(|(since, _)| *since);

    let mut out = match &options.output {
        Some(path) => Some(
            BagWriter::create(BagOptions::new(FileNaming::Single(path.clone())))
                .map_err(|e| e.to_string())?,
        ),
        None => None,
    };
    if let Some(out) = out.as_mut() {
        let replay_record = mcap::records::Metadata {
            name: "centroidal_replay".into(),
            metadata: BTreeMap::from([
                ("source".to_string(), input.display().to_string()),
                ("overrides".to_string(), options.overrides.join(" ")),
            ]),
        };
        out.write_metadata(&replay_record)
            .map_err(|e| e.to_string())?;
    }
    let total_plans = inputs
        .iter()
        .filter(|i| matches!(i, Input::Plan(_)))
        .count();
    let mut report = ReplayReport {
        scan: scan_report,
        output: options.output.clone(),
        ..Default::default()
    };
    let mut newest_state: Option<TimedState> = None;
    let mut waiting_plan: Option<Recorded<msg::ContactPlan>> = None;
    let mut last_parameters: Option<BTreeMap<String, String>> = None;
    let mut done = 0;
    for item in inputs {
        let log_time = item.log_time();
        let plan = match item {
            Input::State(s) => {
                write_input(
                    &mut out,
                    &s.topic,
                    schema::CENTROIDAL_STATE,
                    &s.payload,
                    s.times,
                )?;
                report.states += 1;
                let time = if s.message.header.stamp.is_zero() {
                    log_time as f64 * 1e-9
                } else {
                    s.message.header.stamp.seconds()
                };
                let stamp = if s.message.header.stamp.is_zero() {
                    msg::Time::from_seconds(time)
                } else {
                    s.message.header.stamp
                };
                newest_state = Some(TimedState {
                    stamp,
                    time,
                    message: s.message,
                });
                match waiting_plan.take() {
                    Some(p) => p,
                    None => continue,
                }
            }
            Input::Plan(p) => {
                write_input(
                    &mut out,
                    &p.topic,
                    schema::CONTACT_PLAN,
                    &p.payload,
                    p.times,
                )?;
                if newest_state.is_none() {
                    if let Some(old) = waiting_plan.replace(p) {
                        notes.push(format!(
                            "plan '{}' was replaced before any state arrived",
                            old.message.plan_id
                        ));
                        done += 1;
                        progress(done, total_plans);
                    }
                    continue;
                }
                p
            }
        };
        let state = newest_state.clone().expect("a state exists here");
        let (settings, parameters) =
            settings_at(&parameter_records, log_time, &overrides, &mut notes);
        if let Some(out) = out.as_mut() {
            if last_parameters.as_ref() != Some(&parameters) {
                out.write_parameters(parameters.clone(), log_time)
                    .map_err(|e| e.to_string())?;
                last_parameters = Some(parameters);
            }
        }
        done += 1;
        match solve(&plan.message, &state, settings) {
            Ok(trajectory) => {
                let recorded = find_recorded(&recorded_trajectories, &trajectory, log_time);
                let max_com_difference = recorded.map(|r| max_com_difference(r, &trajectory));
                if let Some(out) = out.as_mut() {
                    let payload = cdr::to_cdr(&trajectory);
                    out.write(
                        TRAJECTORY_TOPIC,
                        schema::CENTROIDAL_TRAJECTORY,
                        &payload,
                        MessageTimes {
                            log_time,
                            publish_time: log_time,
                        },
                    )
                    .map_err(|e| e.to_string())?;
                }
                report.plans.push(PlanReplay {
                    plan_id: trajectory.plan_id.clone(),
                    log_time,
                    recorded: recorded.map(|r| r.summary.clone()),
                    replayed: TrajectorySummary::of(&trajectory),
                    max_com_difference,
                    message: trajectory.message.clone(),
                    trajectory,
                });
            }
            Err(reason) => notes.push(format!("plan '{}': {reason}", plan.message.plan_id)),
        }
        progress(done, total_plans);
    }
    if let Some(p) = waiting_plan {
        notes.push(format!(
            "plan '{}' never got a state; not solved",
            p.message.plan_id
        ));
    }
    if let Some(out) = out {
        out.finish().map_err(|e| e.to_string())?;
    }
    report.notes = notes;
    Ok(report)
}

fn write_input(
    out: &mut Option<BagWriter>,
    topic: &str,
    type_name: &str,
    payload: &[u8],
    times: MessageTimes,
) -> Result<(), String> {
    match out.as_mut() {
        Some(out) => out
            .write(topic, type_name, payload, times)
            .map_err(|e| e.to_string()),
        None => Ok(()),
    }
}

/// The settings in force at `log_time`: defaults, the newest recorded parameters whose
/// `since` is not later, then the overrides. Also returns them as parameter texts.
fn settings_at(
    records: &[(u64, BTreeMap<String, String>)],
    log_time: u64,
    overrides: &[(String, SettingValue)],
    notes: &mut Vec<String>,
) -> (PlannerSettings, BTreeMap<String, String>) {
    let mut settings = NodeSettings::default();
    if let Some((_, params)) = records.iter().rev().find(|(since, _)| *since <= log_time) {
        for (name, text) in params {
            if let Err(e) = settings.set(name, &parameter_value(text)) {
                let note = format!("recorded parameter not applied: {e}");
                if !notes.contains(&note) {
                    notes.push(note);
                }
            }
        }
    }
    for (name, value) in overrides {
        settings
            .set(name, value)
            .expect("overrides were validated in parse_overrides");
    }
    let parameters = settings.parameter_texts();
    (settings.planner, parameters)
}

/// Solves a plan from a state as the node would; INVALID_PLAN and solver failures come
/// back as trajectories (with their status), a finished plan as an error.
fn solve(
    plan: &msg::ContactPlan,
    state: &TimedState,
    settings: PlannerSettings,
) -> Result<msg::CentroidalTrajectory, String> {
    let header = msg::Header {
        stamp: state.stamp,
        frame_id: centroidal_session::planning::frame_id(plan),
    };
    let invalid = |e: &dyn std::fmt::Display| {
        convert::empty_trajectory_message(
            header.clone(),
            &plan.plan_id,
            PlanStatus::InvalidPlan,
            &e.to_string(),
            0.0,
        )
    };
    let model = match convert::contact_plan(plan) {
        Ok(m) => m,
        Err(e) => return Ok(invalid(&e)),
    };
    let initial = match convert::centroidal_state(&state.message) {
        Ok(s) => s,
        Err(e) => return Ok(invalid(&e)),
    };
    let start = if plan.header.stamp.is_zero() {
        state.time
    } else {
        plan.header.stamp.seconds()
    };
    let plan_time = (state.time - start).max(0.0);
    let Some(remaining) = model.remaining_after(plan_time) else {
        return Err(format!(
            "over at the state's time ({plan_time:.3} s into a {:.3} s plan); not solved",
            model.duration()
        ));
    };
    let planner = match Planner::new(remaining, initial, settings) {
        Ok(p) => p,
        Err(e) => return Ok(invalid(&e)),
    };
    let result = planner.solve(|_| ControlFlow::Continue(()));
    Ok(match result.best() {
        Some(best) => convert::trajectory_message(
            &best.trajectory,
            header,
            &plan.plan_id,
            best.iteration,
            result.status,
            &result.message,
            result.solve_time,
        ),
        None => convert::empty_trajectory_message(
            header,
            &plan.plan_id,
            result.status,
            &result.message,
            result.solve_time,
        ),
    })
}

/// The recorded final trajectory of the same solve: same plan_id and header stamp (the
/// state's), the last one logged; failing that (a state without stamp, whose stamp the
/// node took from its own clock), the first final one of that plan_id logged after
/// `log_time`.
fn find_recorded<'a>(
    recorded: &'a [RecordedTrajectory],
    new: &msg::CentroidalTrajectory,
    log_time: u64,
) -> Option<&'a RecordedTrajectory> {
    let same_plan = |r: &&RecordedTrajectory| r.plan_id == new.plan_id && !r.intermediate;
    recorded
        .iter()
        .filter(same_plan)
        .rfind(|r| r.stamp == new.header.stamp)
        .or_else(|| {
            recorded
                .iter()
                .filter(same_plan)
                .find(|r| r.log_time >= log_time)
        })
}

/// max over the new knots of |CoM_new - CoM_recorded|, the recorded CoM linearly
/// interpolated at the new knot times (exact where the knots coincide).
fn max_com_difference(recorded: &RecordedTrajectory, new: &msg::CentroidalTrajectory) -> f64 {
    if recorded.times.is_empty() || new.knots.is_empty() {
        return if recorded.times.is_empty() && new.knots.is_empty() {
            0.0
        } else {
            f64::INFINITY
        };
    }
    let at = |t: f64| -> [f64; 3] {
        let times = &recorded.times;
        let k = times.partition_point(|&x| x <= t);
        if k == 0 {
            return recorded.com[0];
        }
        if k >= times.len() {
            return recorded.com[times.len() - 1];
        }
        let (t0, t1) = (times[k - 1], times[k]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        let (a, b) = (recorded.com[k - 1], recorded.com[k]);
        [
            a[0] + w * (b[0] - a[0]),
            a[1] + w * (b[1] - a[1]),
            a[2] + w * (b[2] - a[2]),
        ]
    };
    new.knots
        .iter()
        .map(|k| {
            let r = at(k.time_from_start.seconds());
            ((k.com.x - r[0]).powi(2) + (k.com.y - r[1]).powi(2) + (k.com.z - r[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}
