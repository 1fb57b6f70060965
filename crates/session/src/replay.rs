//! `centroidal replay`: redoes a recorded session offline with the node's own code
//! (this crate: plan start, remaining plan, scheduling, warm starts, result messages),
//! reading and writing recordings with `centroidal_record`.
//!
//! Input: an MCAP file with ContactPlan and CentroidalState messages, ours or one that
//! `ros2 bag record` made of the same topics. Messages are recognised by their schema
//! name (`centroidal_msgs/msg/ContactPlan`, `.../CentroidalState`,
//! `.../CentroidalTrajectory`), whatever the topic, and decoded from CDR with the
//! crate's own mirrors. The settings in force at a time are the recorded ones (the
//! newest `centroidal` record whose `since_log_time_ns` is not later) overridden by
//! `--set`.
//!
//! Two ways, chosen by what the file holds ([`ReplayMode::Auto`]):
//!
//! - **Redo** (the file holds the node's answers): every recorded answer is solved
//!   again as the node solved it. Its header stamp and knot 0 say which recorded state
//!   it was planned from (the stamp is the state's, or T0 for a state shortly before
//!   the plan's start; knot 0 is the state itself), the newest plan of that `plan_id`
//!   logged before it is the plan, and replans of one plan are warm-started from the
//!   previous answer of the same plan, in the node's order. With the recorded settings
//!   the new trajectories equal the recorded ones (same iterations, CoM differences at
//!   round-off); solves the node abandoned for a newer plan left no final answer and
//!   are not redone.
//! - **Simulate** (inputs only): the node's [`Scheduler`] is driven by the log times:
//!   plans and states arrive when they were logged, unstamped states take their log
//!   time, replans are limited to `replan_rate` per second of log time, and the solver
//!   is busy, on that time line, for as long as each replayed solve takes here.
//!
//! The output holds the inputs as recorded and the new trajectories on
//! `/centroidal/trajectory`, in the recorder's format.

use crate::job::{self, SolveJob, WarmStart};
use crate::scheduler::Scheduler;
use crate::time::{ActivePlan, StampedState};
use crate::{NodeSettings, SettingOverride, SilentLog};
use centroidal_core::model::settings::SettingValue;
use centroidal_core::solve::PlanStatus;
use centroidal_msgs::{cdr, messages as msg, schema};
use centroidal_record::scan::{self, Event, ScanReport};
use centroidal_record::writer::{
    self, BagOptions, BagWriter, FileNaming, MessageTimes, Metadata, KEY_SINCE, METADATA_NAME,
    PARAMETER_PREFIX,
};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Where the replanned trajectories are written.
pub use crate::topics::TRAJECTORY_TOPIC;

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

/// How to replay.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ReplayMode {
    /// Redo when the file holds the node's answers, else simulate.
    #[default]
    Auto,
    /// Redo every recorded answer (an error when there is none).
    Redo,
    /// Simulate the node's scheduling from the log times, ignoring recorded answers
    /// (they are still compared where a new answer has the same plan and stamp).
    Simulate,
}

/// One solve (or one INVALID_PLAN answer on arrival), replayed.
#[derive(Debug, Clone)]
pub struct JobReplay {
    pub plan_id: String,
    /// Log time (ns) of the answer: the recorded one (redo) or the simulated one.
    pub log_time: u64,
    /// Log time (ns) the solve started at (redo: the answer's less its solve time).
    pub started: u64,
    /// Seconds into the plan the solve started at.
    pub plan_time: f64,
    /// The recorded final answer to the same solve, if the file has one.
    pub recorded: Option<TrajectorySummary>,
    pub replayed: TrajectorySummary,
    /// Largest |CoM_new(t) - CoM_recorded(t)| over the new knots (m); the recorded CoM is
    /// interpolated linearly where the knot times differ.
    pub max_com_difference: Option<f64>,
    /// Intermediate iterates published before the final answer: (recorded, replayed).
    pub iterates: (usize, usize),
    /// The new trajectory's message (solver message, or why it is INVALID_PLAN).
    pub message: String,
    /// The recorded answer's message.
    pub recorded_message: Option<String>,
    pub trajectory: msg::CentroidalTrajectory,
}

#[derive(Debug, Clone, Default)]
pub struct ReplayReport {
    /// Redo or Simulate: what was done.
    pub mode: ReplayMode,
    pub jobs: Vec<JobReplay>,
    pub scan: ScanReport,
    /// What was not replayed or applied, with the reason.
    pub notes: Vec<String>,
    pub output: Option<PathBuf>,
    pub plans: usize,
    pub states: usize,
}

#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// `--set NAME=VALUE` settings applied over the recorded ones.
    pub overrides: Vec<SettingOverride>,
    pub output: Option<PathBuf>,
    pub mode: ReplayMode,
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

/// A recorded trajectory, kept small: what finding its solve and comparing need.
struct RecordedTrajectory {
    log_time: u64,
    plan_id: String,
    stamp: msg::Time,
    intermediate: bool,
    summary: TrajectorySummary,
    message: String,
    times: Vec<f64>,
    com: Vec<[f64; 3]>,
    /// Knot 0 (CoM, velocity, angular momentum): the state it was planned from.
    start: Option<[f64; 9]>,
}

impl RecordedTrajectory {
    fn of(log_time: u64, t: msg::CentroidalTrajectory) -> Self {
        RecordedTrajectory {
            log_time,
            // A prefix: the node appends recording errors.
            intermediate: t.message.starts_with(job::INTERMEDIATE_ITERATE_MESSAGE),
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
            start: t.knots.first().map(knot_state),
            message: t.message,
            plan_id: t.plan_id,
            stamp: t.header.stamp,
        }
    }
}

fn knot_state(k: &msg::CentroidalKnot) -> [f64; 9] {
    [
        k.com.x,
        k.com.y,
        k.com.z,
        k.com_velocity.x,
        k.com_velocity.y,
        k.com_velocity.z,
        k.angular_momentum.x,
        k.angular_momentum.y,
        k.angular_momentum.z,
    ]
}

fn message_state(s: &msg::CentroidalState) -> [f64; 9] {
    [
        s.com.x,
        s.com.y,
        s.com.z,
        s.com_velocity.x,
        s.com_velocity.y,
        s.com_velocity.z,
        s.angular_momentum.x,
        s.angular_momentum.y,
        s.angular_momentum.z,
    ]
}

/// Refuses overrides that name no setting or give it a value it does not accept, before
/// anything is replayed.
fn check_overrides(overrides: &[SettingOverride]) -> Result<(), String> {
    NodeSettings::default().apply_overrides(overrides)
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

/// Everything read from the input file.
struct Session {
    inputs: Vec<Input>,
    trajectories: Vec<RecordedTrajectory>,
    parameter_records: Vec<(u64, BTreeMap<String, String>)>,
    scan: ScanReport,
    notes: Vec<String>,
}

fn read_session(input: &Path) -> Result<Session, String> {
    let mut inputs = Vec::new();
    let mut trajectories = Vec::new();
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
                            Ok(t) => trajectories.push(RecordedTrajectory::of(m.log_time, t)),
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
    // Log order; the sorts are stable, so equal times keep file order.
    inputs.sort_by_key(Input::log_time);
    trajectories.sort_by_key(|t| t.log_time);
    parameter_records.sort_by_key(|(since, _)| *since);
    Ok(Session {
        inputs,
        trajectories,
        parameter_records,
        scan: scan_report,
        notes,
    })
}

/// Writes the inputs in log order up to a time, then the new trajectories, so the
/// output is in log order as far as the replay's times allow.
struct Output<'a> {
    bag: Option<BagWriter>,
    inputs: &'a [Input],
    written: usize,
    last_parameters: Option<BTreeMap<String, String>>,
}

impl Output<'_> {
    fn inputs_until(&mut self, log_time: u64) -> Result<(), String> {
        while let Some(item) = self.inputs.get(self.written) {
            if item.log_time() > log_time {
                break;
            }
            if let Some(bag) = self.bag.as_mut() {
                let (topic, type_name, payload, times) = match item {
                    Input::Plan(p) => (&p.topic, schema::CONTACT_PLAN, &p.payload, p.times),
                    Input::State(s) => (&s.topic, schema::CENTROIDAL_STATE, &s.payload, s.times),
                };
                bag.write(topic, type_name, payload, times)
                    .map_err(|e| e.to_string())?;
            }
            self.written += 1;
        }
        Ok(())
    }

    fn parameters(&mut self, settings: &NodeSettings, log_time: u64) -> Result<(), String> {
        let texts = settings.parameter_texts();
        if let Some(bag) = self.bag.as_mut() {
            if self.last_parameters.as_ref() != Some(&texts) {
                bag.write_parameters(texts.clone(), log_time)
                    .map_err(|e| e.to_string())?;
            }
        }
        self.last_parameters = Some(texts);
        Ok(())
    }

    fn trajectory(&mut self, t: &msg::CentroidalTrajectory, log_time: u64) -> Result<(), String> {
        self.inputs_until(log_time)?;
        if let Some(bag) = self.bag.as_mut() {
            bag.write(
                TRAJECTORY_TOPIC,
                schema::CENTROIDAL_TRAJECTORY,
                &cdr::to_cdr(t),
                MessageTimes {
                    log_time,
                    publish_time: log_time,
                },
            )
            .map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    fn finish(mut self) -> Result<(), String> {
        self.inputs_until(u64::MAX)?;
        if let Some(bag) = self.bag {
            bag.finish().map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

/// Replays `input` (see the module documentation). `progress(done, total)` is called
/// after each solve.
pub fn replay(
    input: &Path,
    options: &ReplayOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ReplayReport, String> {
    check_overrides(&options.overrides)?;
    let overrides = &options.overrides;
    let session = read_session(input)?;
    let finals = session
        .trajectories
        .iter()
        .filter(|t| !t.intermediate)
        .count();
    let mode = match options.mode {
        ReplayMode::Auto if finals > 0 => ReplayMode::Redo,
        ReplayMode::Auto => ReplayMode::Simulate,
        ReplayMode::Redo if finals == 0 => {
            return Err(format!(
                "{}: no recorded trajectories to redo (use the simulation of the node's scheduling instead)",
                input.display()
            ))
        }
        other => other,
    };
    let mut bag = match &options.output {
        Some(path) => Some(
            BagWriter::create(BagOptions::new(FileNaming::Single(path.clone())))
                .map_err(|e| e.to_string())?,
        ),
        None => None,
    };
    if let Some(bag) = bag.as_mut() {
        let replay_record = Metadata {
            name: "centroidal_replay".into(),
            metadata: BTreeMap::from([
                ("source".to_string(), input.display().to_string()),
                (
                    "overrides".to_string(),
                    options
                        .overrides
                        .iter()
                        .map(ToString::to_string)
                        .collect::<Vec<_>>()
                        .join(" "),
                ),
                (
                    "mode".to_string(),
                    match mode {
                        ReplayMode::Redo => "redo",
                        _ => "simulate",
                    }
                    .to_string(),
                ),
            ]),
        };
        bag.write_metadata(&replay_record)
            .map_err(|e| e.to_string())?;
    }
    let mut report = ReplayReport {
        mode,
        scan: session.scan.clone(),
        output: options.output.clone(),
        notes: session.notes.clone(),
        plans: session
            .inputs
            .iter()
            .filter(|i| matches!(i, Input::Plan(_)))
            .count(),
        states: session
            .inputs
            .iter()
            .filter(|i| matches!(i, Input::State(_)))
            .count(),
        ..Default::default()
    };
    let mut out = Output {
        bag,
        inputs: &session.inputs,
        written: 0,
        last_parameters: None,
    };
    let settings_at = |log_time: u64, notes: &mut Vec<String>| {
        settings_at(&session.parameter_records, log_time, overrides, notes)
    };
    match mode {
        ReplayMode::Redo => redo(&session, &settings_at, &mut out, &mut report, progress)?,
        _ => simulate(&session, &settings_at, &mut out, &mut report, progress)?,
    }
    out.finish()?;
    Ok(report)
}

type SettingsAt<'a> = dyn Fn(u64, &mut Vec<String>) -> NodeSettings + 'a;

fn add_note(notes: &mut Vec<String>, note: String) {
    if !notes.contains(&note) {
        notes.push(note);
    }
}

/// The plans of a session in log order, each with the generation the node gave it
/// (every plan message, valid or not, starts a new one).
fn plan_generations(session: &Session) -> Vec<(u64, &Recorded<msg::ContactPlan>)> {
    session
        .inputs
        .iter()
        .filter_map(|i| match i {
            Input::Plan(p) => Some(p),
            _ => None,
        })
        .zip(1..)
        .map(|(p, g)| (g, p))
        .collect()
}

fn redo(
    session: &Session,
    settings_at: &SettingsAt,
    out: &mut Output,
    report: &mut ReplayReport,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(), String> {
    let plans = plan_generations(session);
    let states: Vec<&Recorded<msg::CentroidalState>> = session
        .inputs
        .iter()
        .filter_map(|i| match i {
            Input::State(s) => Some(s),
            _ => None,
        })
        .collect();
    // The plan being followed per generation, with the start a zero stamp got.
    let mut active: HashMap<u64, ActivePlan> = HashMap::new();
    let mut warm = WarmStart::default();
    let finals: Vec<&RecordedTrajectory> = session
        .trajectories
        .iter()
        .filter(|t| !t.intermediate)
        .collect();
    let mut previous_final = 0u64;
    for (done, recorded) in finals.iter().enumerate() {
        let intermediates: Vec<&RecordedTrajectory> = session
            .trajectories
            .iter()
            .filter(|t| {
                t.intermediate
                    && t.log_time >= previous_final
                    && t.log_time <= recorded.log_time
                    && t.plan_id == recorded.plan_id
                    && t.stamp == recorded.stamp
            })
            .collect();
        previous_final = recorded.log_time;
        let Some(&(generation, plan)) = plans.iter().rev().find(|(_, p)| {
            p.message.plan_id == recorded.plan_id && p.times.log_time <= recorded.log_time
        }) else {
            add_note(
                &mut report.notes,
                format!(
                    "answer for plan '{}' at log time {}: its plan is not in the file; not redone",
                    recorded.plan_id, recorded.log_time
                ),
            );
            continue;
        };
        // The node took the settings when the solve started.
        let started = recorded
            .log_time
            .saturating_sub((recorded.summary.solve_time.max(0.0) * 1e9) as u64);
        let settings = settings_at(started, &mut report.notes);
        out.parameters(&settings, started)?;
        let mut published = Vec::new();
        let plan_time;
        let a = match active.entry(generation) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(e) => {
                match ActivePlan::from_message(&plan.message, &settings.planner) {
                    Ok(a) => e.insert(a),
                    Err(err) => {
                        // Refused on arrival: the answer the node published at once.
                        let answer =
                            job::invalid_plan_message(&plan.message, &err, recorded.stamp.ns());
                        out.trajectory(&answer, recorded.log_time)?;
                        report
                            .jobs
                            .push(job_report(recorded, answer, 0.0, intermediates.len(), 0));
                        progress(done + 1, finals.len());
                        continue;
                    }
                }
            }
        };
        let Some(state) = recorded_state(recorded, a, &states, &settings) else {
            add_note(
                &mut report.notes,
                format!(
                    "answer for plan '{}' stamped {:.9}: no recorded state matches it; not redone",
                    recorded.plan_id,
                    recorded.stamp.seconds()
                ),
            );
            continue;
        };
        match SolveJob::plan(a, &state, generation, &settings) {
            Ok(job) => {
                plan_time = job.plan_time;
                job::solve_job(
                    job,
                    &mut warm,
                    &centroidal_core::solve::StopSignal::new(),
                    &mut |m| published.push(m),
                    &SilentLog,
                );
            }
            Err(_) => {
                add_note(
                    &mut report.notes,
                    format!(
                        "answer for plan '{}' stamped {:.9}: the recorded state does not plan it with these settings; not redone",
                        recorded.plan_id,
                        recorded.stamp.seconds()
                    ),
                );
                continue;
            }
        }
        let Some(last) = published.pop() else {
            continue;
        };
        for (m, r) in published.iter().zip(
            intermediates
                .iter()
                .map(|r| r.log_time)
                .chain(std::iter::repeat(recorded.log_time)),
        ) {
            out.trajectory(m, r)?;
        }
        out.trajectory(&last, recorded.log_time)?;
        report.jobs.push(job_report(
            recorded,
            last,
            plan_time,
            intermediates.len(),
            published.len(),
        ));
        progress(done + 1, finals.len());
    }
    Ok(())
}

fn job_report(
    recorded: &RecordedTrajectory,
    trajectory: msg::CentroidalTrajectory,
    plan_time: f64,
    recorded_iterates: usize,
    replayed_iterates: usize,
) -> JobReplay {
    JobReplay {
        plan_id: trajectory.plan_id.clone(),
        log_time: recorded.log_time,
        started: recorded
            .log_time
            .saturating_sub((recorded.summary.solve_time.max(0.0) * 1e9) as u64),
        plan_time,
        recorded: Some(recorded.summary.clone()),
        replayed: TrajectorySummary::of(&trajectory),
        max_com_difference: Some(max_com_difference(recorded, &trajectory)),
        iterates: (recorded_iterates, replayed_iterates),
        message: trajectory.message.clone(),
        recorded_message: Some(recorded.message.clone()),
        trajectory,
    }
}

/// The recorded state an answer was planned from: logged before the answer, with the
/// answer's header stamp as its time (or, for a stamp equal to T0, any time in
/// [T0 - max_state_age, T0]), the one closest to the answer's knot 0.
fn recorded_state(
    answer: &RecordedTrajectory,
    plan: &ActivePlan,
    states: &[&Recorded<msg::CentroidalState>],
    settings: &NodeSettings,
) -> Option<StampedState> {
    let stamp = answer.stamp.ns();
    let at_start = plan.start.is_some_and(|t0| t0.ns() == stamp);
    let window = centroidal_msgs::time::seconds_to_ns(settings.max_state_age);
    // Unstamped states got the node's receive time, a little after they were logged.
    let near = |log_time: u64| (log_time as i64 - stamp).abs() <= 1_000_000_000;
    let candidates = states.iter().filter(|s| {
        s.times.log_time <= answer.log_time && {
            let own = s.message.header.stamp;
            if own.is_zero() {
                near(s.times.log_time) || (at_start && (s.times.log_time as i64) <= stamp)
            } else if at_start {
                (stamp - window..=stamp).contains(&own.ns())
            } else {
                own.ns() == stamp
            }
        }
    });
    let distance = |s: &&&Recorded<msg::CentroidalState>| -> f64 {
        match answer.start {
            Some(k0) => message_state(&s.message)
                .iter()
                .zip(k0)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max),
            None => 0.0,
        }
    };
    // The closest; among equals the newest (the node plans from the newest).
    let best = candidates.min_by(|a, b| {
        distance(a)
            .total_cmp(&distance(b))
            .then(b.times.log_time.cmp(&a.times.log_time))
    })?;
    let receive = if best.message.header.stamp.is_zero() {
        stamp
    } else {
        0
    };
    StampedState::from_message(&best.message, receive).ok()
}

fn simulate(
    session: &Session,
    settings_at: &SettingsAt,
    out: &mut Output,
    report: &mut ReplayReport,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(), String> {
    let log = SilentLog;
    let mut scheduler = Scheduler::new();
    let mut warm = WarmStart::default();
    // When the simulated solver is free again (log time, ns).
    let mut solver_free_at: Option<u64> = None;
    let total = report.plans;
    let mut plans_seen = 0;
    let seconds = |ns: u64| ns as f64 * 1e-9;

    // Runs what the node would do at `now`: finish the solve, start the next one.
    let mut step = |now: u64,
                    scheduler: &mut Scheduler,
                    solver_free_at: &mut Option<u64>,
                    out: &mut Output,
                    report: &mut ReplayReport|
     -> Result<(), String> {
        if solver_free_at.is_some_and(|t| t <= now) {
            scheduler.on_solver_done();
            *solver_free_at = None;
        }
        let settings = settings_at(now, &mut report.notes);
        let Some(job) = scheduler.next_job(seconds(now), &settings, &log) else {
            return Ok(());
        };
        out.parameters(&settings, now)?;
        let plan_time = job.plan_time;
        let started = Instant::now();
        let mut published = Vec::new();
        job::solve_job(
            job,
            &mut warm,
            &centroidal_core::solve::StopSignal::new(),
            &mut |m| published.push(m),
            &log,
        );
        let busy = (started.elapsed().as_secs_f64() * 1e9) as u64;
        let done = now.saturating_add(busy.max(1));
        *solver_free_at = Some(done);
        let Some(last) = published.pop() else {
            return Ok(());
        };
        for m in &published {
            out.trajectory(m, now + (m.solve_time.max(0.0) * 1e9) as u64)?;
        }
        out.trajectory(&last, done)?;
        let recorded = session
            .trajectories
            .iter()
            .find(|r| !r.intermediate && r.plan_id == last.plan_id && r.stamp == last.header.stamp);
        report.jobs.push(JobReplay {
            plan_id: last.plan_id.clone(),
            log_time: done,
            started: now,
            plan_time,
            recorded: recorded.map(|r| r.summary.clone()),
            replayed: TrajectorySummary::of(&last),
            max_com_difference: recorded.map(|r| max_com_difference(r, &last)),
            iterates: (0, published.len()),
            message: last.message.clone(),
            recorded_message: recorded.map(|r| r.message.clone()),
            trajectory: last,
        });
        Ok(())
    };
    // The times at which the node acts on its own between messages: when the solver
    // finishes and when the replan rate allows the next replan.
    let next_internal = |scheduler: &Scheduler, solver_free_at: Option<u64>, now: u64| {
        let settings = settings_at(now, &mut Vec::new());
        let rate = scheduler
            .wait_before_replan(seconds(now), &settings)
            // 1 us later than due, so that the f64 seconds of the rate check agree.
            .map(|w| now + (w * 1e9).ceil() as u64 + 1_000);
        solver_free_at.into_iter().chain(rate).min()
    };
    let mut now = 0u64;
    for item in &session.inputs {
        let t = item.log_time();
        while let Some(at) = next_internal(&scheduler, solver_free_at, now) {
            if at > t || at < now {
                break;
            }
            now = at;
            step(now, &mut scheduler, &mut solver_free_at, out, report)?;
            if next_internal(&scheduler, solver_free_at, now) == Some(now) {
                break; // nothing can happen before the next message
            }
        }
        now = now.max(t);
        let settings = settings_at(now, &mut report.notes);
        match item {
            Input::Plan(p) => {
                plans_seen += 1;
                match ActivePlan::from_message(&p.message, &settings.planner) {
                    Ok(plan) => scheduler.on_plan(plan, &log),
                    Err(e) => {
                        scheduler.on_invalid_plan();
                        let answer = job::invalid_plan_message(&p.message, &e, now as i64);
                        out.trajectory(&answer, now)?;
                        report.jobs.push(JobReplay {
                            plan_id: answer.plan_id.clone(),
                            log_time: now,
                            started: now,
                            plan_time: 0.0,
                            recorded: None,
                            replayed: TrajectorySummary::of(&answer),
                            max_com_difference: None,
                            iterates: (0, 0),
                            message: answer.message.clone(),
                            recorded_message: None,
                            trajectory: answer,
                        });
                    }
                }
                progress(plans_seen, total);
            }
            Input::State(s) => match StampedState::from_message(&s.message, now as i64) {
                Ok(state) => {
                    let verdict = scheduler.on_state(state, Some(now as i64), &settings);
                    if let Some(reason) = verdict.reason(&settings) {
                        add_note(&mut report.notes, format!("state: {reason}"));
                    }
                }
                Err(e) => add_note(&mut report.notes, format!("ignoring a state: {e}")),
            },
        }
        step(now, &mut scheduler, &mut solver_free_at, out, report)?;
    }
    // After the last message: the due replans and the last solve.
    while let Some(at) = next_internal(&scheduler, solver_free_at, now) {
        if at < now {
            break;
        }
        now = at;
        let jobs = report.jobs.len();
        step(now, &mut scheduler, &mut solver_free_at, out, report)?;
        // A step that started nothing ends the session only if nothing is due later: a
        // replan held back by replan_rate when the solver finished still runs, from the
        // newest state, as the node's timer would run it.
        if report.jobs.len() == jobs
            && next_internal(&scheduler, solver_free_at, now).is_none_or(|t| t <= now)
        {
            break;
        }
    }
    if scheduler.has_plan() && report.jobs.is_empty() {
        add_note(
            &mut report.notes,
            "no plan was solved: no state to plan from".into(),
        );
    }
    Ok(())
}

/// The settings in force at `log_time`: defaults, the newest recorded parameters whose
/// `since` is not later, then the overrides.
fn settings_at(
    records: &[(u64, BTreeMap<String, String>)],
    log_time: u64,
    overrides: &[SettingOverride],
    notes: &mut Vec<String>,
) -> NodeSettings {
    let mut settings = NodeSettings::default();
    if let Some((_, params)) = records.iter().rev().find(|(since, _)| *since <= log_time) {
        for (name, text) in params {
            if let Err(e) = settings.set(name, &parameter_value(text)) {
                add_note(notes, format!("recorded parameter not applied: {e}"));
            }
        }
    }
    settings
        .apply_overrides(overrides)
        .expect("overrides were checked in check_overrides");
    settings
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

impl JobReplay {
    /// The recorded and the replayed final answers agree: same status, iterations and
    /// knots, CoM within `tolerance` (m), and for INVALID_PLAN the same message.
    pub fn reproduces(&self, tolerance: f64) -> bool {
        let Some(r) = &self.recorded else {
            return false;
        };
        let invalid = r.status == PlanStatus::InvalidPlan.code();
        r.status == self.replayed.status
            && r.iteration == self.replayed.iteration
            && r.knots == self.replayed.knots
            && self.max_com_difference.is_some_and(|d| d <= tolerance)
            // The recorded one may end with "; recording stopped: ...".
            && (!invalid
                || self
                    .recorded_message
                    .as_ref()
                    .is_some_and(|m| m.starts_with(&self.message)))
    }

    /// Whether the replayed answer is a plan (CONVERGED or ITERATION_LIMIT).
    pub fn solved(&self) -> bool {
        self.replayed.status == PlanStatus::Converged.code()
            || self.replayed.status == PlanStatus::IterationLimit.code()
    }
}
