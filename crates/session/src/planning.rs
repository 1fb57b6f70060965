//! What the node solves and when, free of DDS so that the node and `centroidal replay`
//! run the same code.
//!
//! Time (docs/time.md): T0, a plan's start, is its header stamp; a zero stamp
//! means "the time of the first state it is planned from". A state's time is its stamp;
//! a zero stamp means its receive time on the node's clock. Times are kept as integer
//! nanoseconds so that plan times are exact to the nanosecond even 1.7e9 s after the
//! epoch, where an f64 of seconds resolves only 0.24 us.
//!
//! - A state stamped more than `clock_tolerance` after the node's clock is refused; one
//!   older than the newest state already planned from is ignored ([`Scheduler::on_state`]).
//! - A new plan is solved from the newest state, but never from one older than
//!   T0 - `max_state_age`: then it waits for a newer one and says why.
//! - A state with plan time in [-max_state_age, 0) is planned as the state at T0: the
//!   trajectory's header stamp (the time of knot 0) is T0, and the whole plan remains.
//! - A later state replans over what remains of the plan at its plan time
//!   ([`model::ContactPlan::remaining_after`]), at most `replan_rate` times per second
//!   and always from the newest state: states arriving while the solver is busy or too
//!   soon overwrite each other, so there is never a queue.
//! - The solver runs on its own thread ([`solve_job`] is its work); a new plan makes the
//!   solve of the previous one stop inside its running QP (a [`StopSignal`]). Replans
//!   of the same plan start from its last trajectory ([`WarmStart`]).

use crate::convert;
use crate::settings::NodeSettings;
use crate::Log;
use centroidal_core::model::{self, PlannerSettings};
use centroidal_core::solve::{PlanResult, PlanStatus, Planner, StopSignal, Trajectory};
use centroidal_msgs::messages as msg;
use centroidal_msgs::time::{ns_to_seconds, seconds_to_ns};
use std::ops::ControlFlow;
use std::time::Instant;

/// A validated state with the time the node gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct StampedState {
    /// The state's time as a ROS time: its stamp, or the receive time when unstamped.
    pub stamp: msg::Time,
    /// `stamp` in nanoseconds.
    pub time_ns: i64,
    /// The message carried a stamp (false: `stamp` is the receive time).
    pub stamped: bool,
    pub state: model::CentroidalState,
}

impl StampedState {
    /// Validates a state message; a zero stamp means "now" (`receive_time_ns` on the
    /// node's clock).
    pub fn from_message(
        message: &msg::CentroidalState,
        receive_time_ns: i64,
    ) -> Result<Self, model::PlanError> {
        let state = convert::centroidal_state(message)?;
        let stamp = message.header.stamp;
        Ok(if stamp.is_zero() {
            StampedState {
                stamp: msg::Time::from_ns(receive_time_ns),
                time_ns: receive_time_ns,
                stamped: false,
                state,
            }
        } else {
            StampedState {
                stamp,
                time_ns: stamp.ns(),
                stamped: true,
                state,
            }
        })
    }

    /// The state's time in seconds.
    pub fn time(&self) -> f64 {
        ns_to_seconds(self.time_ns)
    }
}

/// The plan the node is following.
#[derive(Debug, Clone)]
pub struct ActivePlan {
    pub plan_id: String,
    pub frame_id: String,
    pub plan: model::ContactPlan,
    /// T0, when `phases[0]` starts; `None` until the first solve for a zero header stamp.
    pub start: Option<msg::Time>,
}

/// Where a plan stands at a state's time.
#[derive(Debug, Clone)]
pub enum PlanStart {
    /// Plan from here: what remains at `plan_time`, stamped `header_stamp`.
    Planned {
        /// Seconds into the plan (0 for a state in [T0 - max_state_age, T0)).
        plan_time: f64,
        /// The time of knot 0: the state's, or T0 for a state shortly before it.
        header_stamp: msg::Time,
        remaining: model::ContactPlan,
    },
    /// The state is older than T0 - max_state_age: `before_start` s before T0.
    TooOld { before_start: f64 },
    /// Nothing of the plan is left at the state's time.
    Over { plan_time: f64 },
}

/// Why a state does not make a job (see [`PlanStart`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NotPlanned {
    TooOld { before_start: f64 },
    Over { plan_time: f64 },
}

impl ActivePlan {
    /// Validates a plan message into the plan to follow: the message's checks, then the
    /// planner's admission check at the current settings (knots, memory:
    /// [`centroidal_core::transcription::admit`], which `Planner::new` runs too).
    pub fn from_message(
        message: &msg::ContactPlan,
        settings: &PlannerSettings,
    ) -> Result<ActivePlan, model::PlanError> {
        let plan = convert::contact_plan(message)?;
        centroidal_core::transcription::admit(&plan, settings)?;
        Ok(ActivePlan {
            plan_id: message.plan_id.clone(),
            frame_id: frame_id(message),
            plan,
            start: (!message.header.stamp.is_zero()).then_some(message.header.stamp),
        })
    }

    /// The Time rules (docs/time.md) for planning this plan from `state`. A plan without
    /// a start takes the state's time as T0 (the caller stores it once it plans).
    pub fn start_at(&self, state: &StampedState, max_state_age: f64) -> PlanStart {
        let start = self.start.unwrap_or(state.stamp);
        let plan_time_ns = state.time_ns.saturating_sub(start.ns());
        if plan_time_ns < 0 {
            let before = -ns_to_seconds(plan_time_ns);
            if before > max_state_age {
                return PlanStart::TooOld {
                    before_start: before,
                };
            }
        }
        let (plan_time, header_stamp) = if plan_time_ns < 0 {
            (0.0, start)
        } else {
            (ns_to_seconds(plan_time_ns), state.stamp)
        };
        match self.plan.remaining_after(plan_time) {
            Some(remaining) => PlanStart::Planned {
                plan_time,
                header_stamp,
                remaining,
            },
            None => PlanStart::Over { plan_time },
        }
    }
}

/// One solve for the solver thread: a plan (already cut to what remains) from a state.
#[derive(Debug, Clone)]
pub struct SolveJob {
    /// Bumped by every new plan; a job whose generation is not current is stale.
    pub generation: u64,
    pub plan_id: String,
    /// Header of every trajectory of this job: stamp = time of knot 0 (the state's
    /// time, or T0 for a state shortly before the plan's start).
    pub header: msg::Header,
    /// The time of the state planned from (equals the header stamp unless the state
    /// was before T0).
    pub state_stamp: msg::Time,
    pub plan: model::ContactPlan,
    pub state: model::CentroidalState,
    pub settings: PlannerSettings,
    pub publish_iterations: bool,
    /// Seconds into the plan at which this solve starts (0 for a new plan).
    pub plan_time: f64,
    /// The knot the markers show (the `marker_time` parameter).
    pub marker_time: f64,
}

impl SolveJob {
    /// The job for `state` on `active`, if the plan can be planned from it; a plan
    /// without a start gets the state's time as T0. Shared by the scheduler and by
    /// replay, which rebuilds the node's jobs from a recording.
    pub fn plan(
        active: &mut ActivePlan,
        state: &StampedState,
        generation: u64,
        settings: &NodeSettings,
    ) -> Result<SolveJob, NotPlanned> {
        match active.start_at(state, settings.max_state_age) {
            PlanStart::Planned {
                plan_time,
                header_stamp,
                remaining,
            } => {
                active.start.get_or_insert(state.stamp);
                Ok(SolveJob {
                    generation,
                    plan_id: active.plan_id.clone(),
                    header: msg::Header {
                        stamp: header_stamp,
                        frame_id: active.frame_id.clone(),
                    },
                    state_stamp: state.stamp,
                    plan: remaining,
                    state: state.state,
                    settings: settings.planner.clone(),
                    publish_iterations: settings.publish_iterations,
                    plan_time,
                    marker_time: settings.marker_time,
                })
            }
            PlanStart::TooOld { before_start } => Err(NotPlanned::TooOld { before_start }),
            PlanStart::Over { plan_time } => Err(NotPlanned::Over { plan_time }),
        }
    }
}

/// What became of a received state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StateVerdict {
    /// The newest state: the next (re)plan starts from it.
    Accepted,
    /// The same time as the newest state held: nothing new to plan from.
    Repeated,
    /// Older than the newest state already planned from (or received): ignored.
    Older { behind: f64 },
    /// Stamped more than `clock_tolerance` after the node's clock: refused.
    Future { ahead: f64 },
    /// `use_sim_time` is set and no /clock has arrived: no time to judge it by.
    NoClock,
}

impl StateVerdict {
    /// Why a state was not taken, for the log (None when accepted or repeated).
    pub fn reason(&self, settings: &NodeSettings) -> Option<String> {
        match self {
            StateVerdict::Accepted | StateVerdict::Repeated => None,
            StateVerdict::Older { behind } => Some(format!(
                "ignoring a state {behind:.3} s older than the newest state already planned from or held"
            )),
            StateVerdict::Future { ahead } => Some(format!(
                "refusing a state stamped {ahead:.3} s after the node's clock (clock_tolerance = {} s): check the sender's clock{}",
                settings.clock_tolerance,
                if settings.use_sim_time { " and /clock" } else { "" }
            )),
            StateVerdict::NoClock => Some(
                "refusing a state: use_sim_time is true and no /clock (rosgraph_msgs/Clock) has arrived yet".into(),
            ),
        }
    }
}

/// The scheduling state of the node's main loop. Its clocks are plain numbers: `now`
/// (seconds of a monotonic clock, for the replan rate) and the node's ROS clock in ns
/// (for unstamped states and the future check), so that replay can drive it from a
/// recording's log times.
#[derive(Default)]
pub struct Scheduler {
    /// The newest accepted state (planned from already, or pending).
    state: Option<StampedState>,
    /// Time of the newest state planned from.
    newest_used_ns: Option<i64>,
    plan: Option<ActivePlan>,
    /// The current plan has not been solved yet: solve as soon as a state allows.
    first_solve_due: bool,
    /// A newer state arrived since the last solve started.
    replan_due: bool,
    solver_busy: bool,
    last_replan: Option<f64>,
    /// The last "waiting" line logged, so that it is said once per reason.
    waiting_logged: Option<String>,
    finished_logged: bool,
    generation: u64,
}

impl Scheduler {
    pub fn new() -> Self {
        Self::default()
    }

    /// The generation of the current plan (see [`SolveJob::generation`]).
    pub fn generation(&self) -> u64 {
        self.generation
    }

    pub fn solver_busy(&self) -> bool {
        self.solver_busy
    }

    pub fn has_plan(&self) -> bool {
        self.plan.is_some()
    }

    /// The newest accepted state.
    pub fn newest_state(&self) -> Option<&StampedState> {
        self.state.as_ref()
    }

    /// A new valid plan replaces the current one.
    pub fn on_plan(&mut self, plan: ActivePlan, log: &dyn Log) {
        self.generation += 1;
        log.info(&format!(
            "plan '{}': {} phases, {:.3} s, {}",
            plan.plan_id,
            plan.plan.phases.len(),
            plan.plan.duration(),
            match plan.start {
                Some(t) => format!("starting at {:.3}", t.seconds()),
                None => "starting at the time of the state it is planned from".into(),
            }
        ));
        self.waiting_logged = None;
        self.finished_logged = false;
        self.plan = Some(plan);
        self.first_solve_due = true;
        self.replan_due = false;
    }

    /// An invalid plan: the sender has abandoned the previous plan, so stop following
    /// it (the INVALID_PLAN trajectory is then the latest on the latched topic).
    pub fn on_invalid_plan(&mut self) {
        self.generation += 1;
        self.plan = None;
        self.first_solve_due = false;
        self.replan_due = false;
    }

    /// A valid state received when the node's ROS clock read `clock_ns` (`None`: no
    /// /clock yet under `use_sim_time`).
    pub fn on_state(
        &mut self,
        state: StampedState,
        clock_ns: Option<i64>,
        settings: &NodeSettings,
    ) -> StateVerdict {
        let Some(clock_ns) = clock_ns else {
            return StateVerdict::NoClock;
        };
        let ahead = state.time_ns.saturating_sub(clock_ns);
        if ahead > seconds_to_ns(settings.clock_tolerance) {
            return StateVerdict::Future {
                ahead: ns_to_seconds(ahead),
            };
        }
        let newest = self
            .state
            .as_ref()
            .map(|s| s.time_ns)
            .into_iter()
            .chain(self.newest_used_ns)
            .max();
        if let Some(newest) = newest {
            if state.time_ns < newest {
                return StateVerdict::Older {
                    behind: ns_to_seconds(newest - state.time_ns),
                };
            }
            if state.time_ns == newest {
                return StateVerdict::Repeated;
            }
        }
        self.state = Some(state);
        if self.plan.is_some() && !self.first_solve_due {
            self.replan_due = true;
        }
        StateVerdict::Accepted
    }

    /// The node's clock went back (a simulation restarted): the states held belong to
    /// another time line, so they are forgotten and the next ones accepted afresh.
    pub fn on_clock_reset(&mut self) {
        self.state = None;
        self.newest_used_ns = None;
        self.replan_due = false;
    }

    pub fn on_solver_done(&mut self) {
        self.solver_busy = false;
    }

    /// Seconds until a due replan is allowed, if one is due but rate-limited.
    pub fn wait_before_replan(&self, now: f64, settings: &NodeSettings) -> Option<f64> {
        if !self.replan_due || self.solver_busy || settings.replan_rate <= 0.0 {
            return None;
        }
        let last = self.last_replan?;
        Some((last + 1.0 / settings.replan_rate - now).max(0.0))
    }

    fn log_waiting(&mut self, text: String, log: &dyn Log) {
        if self.waiting_logged.as_ref() != Some(&text) {
            log.info(&text);
            self.waiting_logged = Some(text);
        }
    }

    /// The next solve, if one is due, the solver is free and the rate allows it, at
    /// `now` (seconds of a monotonic clock). The job is built now, so it always starts
    /// from the newest state.
    pub fn next_job(
        &mut self,
        now: f64,
        settings: &NodeSettings,
        log: &dyn Log,
    ) -> Option<SolveJob> {
        if self.solver_busy || self.plan.is_none() {
            return None;
        }
        let new_plan = self.first_solve_due;
        let Some(state) = self.state.clone() else {
            if new_plan {
                let id = self.plan.as_ref().map_or("", |p| p.plan_id.as_str());
                let text = format!("plan '{id}': waiting for a state");
                self.log_waiting(text, log);
            }
            return None;
        };
        if !new_plan {
            if !self.replan_due || settings.replan_rate <= 0.0 {
                return None;
            }
            if self
                .last_replan
                .is_some_and(|t| now < t + 1.0 / settings.replan_rate)
            {
                return None;
            }
        }
        let generation = self.generation;
        let active = self.plan.as_mut()?;
        match SolveJob::plan(active, &state, generation, settings) {
            Ok(job) => {
                self.first_solve_due = false;
                self.replan_due = false;
                if !new_plan {
                    self.last_replan = Some(now);
                }
                self.newest_used_ns = Some(state.time_ns);
                self.solver_busy = true;
                Some(job)
            }
            Err(NotPlanned::TooOld { before_start }) => {
                let start = active.start.map_or(0.0, |t| t.seconds());
                let text = format!(
                    "plan '{}' starts at {start:.3}: the newest state ({:.3}) is {before_start:.3} s before it, more than max_state_age = {} s; waiting for a newer state",
                    active.plan_id,
                    state.time(),
                    settings.max_state_age
                );
                self.replan_due = false;
                self.log_waiting(text, log);
                None
            }
            Err(NotPlanned::Over { plan_time }) => {
                self.first_solve_due = false;
                self.replan_due = false;
                if !self.finished_logged {
                    log.info(&format!(
                        "plan '{}' is over (state at {plan_time:.3} s into a {:.3} s plan); not replanning",
                        active.plan_id,
                        active.plan.duration()
                    ));
                    self.finished_logged = true;
                }
                None
            }
        }
    }
}

/// The frame of trajectories planned from `plan`: its header's, "world" if empty.
pub fn frame_id(plan: &msg::ContactPlan) -> String {
    if plan.header.frame_id.is_empty() {
        crate::topics::DEFAULT_FRAME.into()
    } else {
        plan.header.frame_id.clone()
    }
}

/// The final answer of a solve as a trajectory message: the best iterate with the
/// result's status and message, or a trajectory without knots when there is none
/// (INFEASIBLE, SOLVER_ERROR). The node, `centroidal plan` and replay all answer so.
pub fn result_message(
    result: &PlanResult,
    header: msg::Header,
    plan_id: &str,
    solve_time: f64,
) -> msg::CentroidalTrajectory {
    match result.best() {
        Some(best) => convert::trajectory_message(
            &best.trajectory,
            header,
            plan_id,
            best.iteration,
            result.status,
            &result.message,
            solve_time,
        ),
        None => convert::empty_trajectory_message(
            header,
            plan_id,
            result.status,
            &result.message,
            solve_time,
        ),
    }
}

/// The INVALID_PLAN answer to a plan message that does not validate, stamped with the
/// plan's stamp (or the node's clock `now_ns` for a zero stamp).
pub fn invalid_plan_message(
    plan: &msg::ContactPlan,
    error: &model::PlanError,
    now_ns: i64,
) -> msg::CentroidalTrajectory {
    let stamp = if plan.header.stamp.is_zero() {
        msg::Time::from_ns(now_ns)
    } else {
        plan.header.stamp
    };
    convert::empty_trajectory_message(
        msg::Header {
            stamp,
            frame_id: frame_id(plan),
        },
        &plan.plan_id,
        PlanStatus::InvalidPlan,
        &error.to_string(),
        0.0,
    )
}

/// The `message` of the iterates published while the solve goes on (status
/// ITERATION_LIMIT); the final trajectory carries the solver's own message instead.
pub const INTERMEDIATE_ITERATE_MESSAGE: &str = "intermediate iterate; the solve goes on";

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JobOutcome {
    /// The final trajectory (or the failure) was published.
    Published(PlanStatus),
    /// A newer plan arrived; nothing final was published.
    Superseded,
}

/// The last trajectory solved for the current plan: the next replan of the same plan
/// starts from it ([`Planner::warm_start`]) instead of the cubic, which saves most outer
/// iterations when the robot follows the plan.
#[derive(Debug, Default)]
pub struct WarmStart {
    last: Option<(u64, f64, Trajectory)>,
}

impl WarmStart {
    fn apply(&self, planner: &mut Planner, job_generation: u64, plan_time: f64) -> bool {
        match &self.last {
            Some((generation, time, trajectory))
                if *generation == job_generation && plan_time >= *time =>
            {
                planner.warm_start(trajectory, plan_time - time);
                true
            }
            _ => false,
        }
    }

    fn remember(&mut self, generation: u64, plan_time: f64, trajectory: &Trajectory) {
        self.last = Some((generation, plan_time, trajectory.clone()));
    }
}

/// Solves one job, publishing what docs/messages.md promises: with `publish_iterations`
/// every feasible iterate as it comes (ITERATION_LIMIT), then always the final result
/// (CONVERGED, ITERATION_LIMIT, INFEASIBLE, INVALID_PLAN or SOLVER_ERROR). Stops, within
/// an interior-point iteration of the running QP, when `superseded` is raised (e.g.
/// [`StopSignal::when`] a newer plan's generation is current). Never panics on a plan
/// that validated: a panic in the solver is caught and published as SOLVER_ERROR.
pub fn solve_job(
    job: SolveJob,
    warm: &mut WarmStart,
    superseded: &StopSignal,
    publish: &mut dyn FnMut(msg::CentroidalTrajectory),
    log: &dyn Log,
) -> JobOutcome {
    let generation = job.generation;
    let start = Instant::now();
    let header = job.header.clone();
    let plan_id = job.plan_id.clone();
    let publish_iterations = job.publish_iterations;
    let iterate_limit = job.settings.iterate_limit();
    // One published iterate per unit of `max_iterations`: every QP of the sequence, every
    // NEWTON_STEPS_PER_ITERATION-th Newton step of gauss_newton (counted from the first
    // feasible one, so that a replay of the same inputs publishes the same iterates).
    let stride = job.settings.method.steps_per_iteration();
    let mut last_published: Option<u32> = None;
    let mut stopped = false;
    let solved = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut planner = Planner::new(job.plan, job.state, job.settings)?;
        warm.apply(&mut planner, generation, job.plan_time);
        let result = planner.solve_with(superseded, |it| {
            if superseded.is_stopped() {
                return ControlFlow::Break(());
            }
            // The converged iterate and the last allowed one are published once, as the
            // final result below, with its message.
            let due = last_published.is_none_or(|last| it.iteration >= last + stride);
            if publish_iterations && !it.converged && it.iteration < iterate_limit && due {
                last_published = Some(it.iteration);
                publish(convert::trajectory_message(
                    &it.trajectory,
                    header.clone(),
                    &plan_id,
                    it.iteration,
                    PlanStatus::IterationLimit,
                    INTERMEDIATE_ITERATE_MESSAGE,
                    start.elapsed().as_secs_f64(),
                ));
            }
            ControlFlow::Continue(())
        });
        stopped = superseded.is_stopped();
        Ok::<_, model::PlanError>((planner.size(), result))
    }));
    if stopped {
        log.info(&format!(
            "plan '{plan_id}': solve stopped, a newer plan arrived"
        ));
        return JobOutcome::Superseded;
    }
    let elapsed = start.elapsed().as_secs_f64();
    let (message, status) = match solved {
        Ok(Err(e)) => (
            convert::empty_trajectory_message(
                header,
                &plan_id,
                PlanStatus::InvalidPlan,
                &e.to_string(),
                elapsed,
            ),
            PlanStatus::InvalidPlan,
        ),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            (
                convert::empty_trajectory_message(
                    header,
                    &plan_id,
                    PlanStatus::SolverError,
                    &format!("internal solver error: {what}"),
                    elapsed,
                ),
                PlanStatus::SolverError,
            )
        }
        Ok(Ok((size, result))) => {
            log.info(&format!(
                "plan '{plan_id}' from t = {:.3} s: {} after {} iterations, {} knots, cost {:.4e}, {:.1} ms{}",
                job.plan_time,
                result.status.name(),
                result.best().map_or(0, |b| b.iteration),
                size.knots,
                result.best().map_or(f64::NAN, |b| b.trajectory.angular_momentum_cost),
                elapsed * 1e3,
                if result.message.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", result.message)
                }
            ));
            if let Some(best) = result.best() {
                warm.remember(generation, job.plan_time, &best.trajectory);
            }
            let m = result_message(&result, header, &plan_id, elapsed);
            (m, result.status)
        }
    };
    if status != PlanStatus::Converged && status != PlanStatus::IterationLimit {
        log.warn(&format!(
            "plan '{plan_id}': {}: {}",
            status.name(),
            message.message
        ));
    }
    publish(message);
    JobOutcome::Published(status)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    fn scenario() -> Scenario {
        Scenario::parse(include_str!(
            "../../../scenarios/capture_double_support.yaml"
        ))
        .unwrap()
    }

    fn active(s: &Scenario) -> ActivePlan {
        ActivePlan::from_message(&s.plan, &PlannerSettings::default()).unwrap()
    }

    fn stamped(s: &Scenario, t: f64) -> ActivePlan {
        let mut m = s.plan.clone();
        m.header.stamp = msg::Time::from_seconds(t);
        ActivePlan::from_message(&m, &PlannerSettings::default()).unwrap()
    }

    fn state_at(s: &Scenario, t: f64) -> StampedState {
        let mut m = s.state.clone();
        m.header.stamp = msg::Time::from_seconds(t);
        StampedState::from_message(&m, 0).unwrap()
    }

    /// A clock far ahead of every stamp used here.
    const CLOCK: Option<i64> = Some(1 << 60);

    #[test]
    fn plans_wait_for_a_state_and_replans_coalesce_at_the_rate() {
        let s = scenario();
        let log = crate::StderrLog;
        let settings = NodeSettings {
            replan_rate: 5.0,
            ..Default::default()
        };
        let mut sched = Scheduler::new();
        let t0 = 10.0;
        sched.on_plan(active(&s), &log);
        assert!(sched.next_job(t0, &settings, &log).is_none(), "no state");
        let v = sched.on_state(state_at(&s, 100.0), CLOCK, &settings);
        assert_eq!(v, StateVerdict::Accepted);
        let job = sched.next_job(t0, &settings, &log).expect("solved at once");
        assert_eq!(job.plan_time, 0.0);
        assert_eq!(job.header.stamp, msg::Time::from_seconds(100.0));
        // Busy: states pile up into one pending replan from the newest state.
        for k in 1..=5 {
            sched.on_state(state_at(&s, 100.0 + 0.1 * k as f64), CLOCK, &settings);
        }
        assert!(sched.next_job(t0, &settings, &log).is_none(), "solver busy");
        sched.on_solver_done();
        let job = sched.next_job(t0, &settings, &log).expect("replan due");
        assert!((job.plan_time - 0.5).abs() < 1e-12, "{}", job.plan_time);
        assert!((job.plan.duration() - 0.5).abs() < 1e-12);
        sched.on_solver_done();
        // Rate limit: the next replan waits 1/5 s after the last one.
        sched.on_state(state_at(&s, 100.6), CLOCK, &settings);
        assert!(sched.next_job(t0, &settings, &log).is_none());
        let wait = sched.wait_before_replan(t0, &settings).unwrap();
        assert!((wait - 0.2).abs() < 1e-12, "{wait}");
        let job = sched.next_job(t0 + 0.201, &settings, &log).unwrap();
        assert!((job.plan_time - 0.6).abs() < 1e-12);
        sched.on_solver_done();
        // Past the end of the plan: nothing to solve.
        sched.on_state(state_at(&s, 101.5), CLOCK, &settings);
        assert!(sched.next_job(t0 + 2.0, &settings, &log).is_none());
        // A new plan supersedes and is solved from the newest state at once.
        let g = sched.generation();
        sched.on_plan(active(&s), &log);
        assert!(sched.generation() > g);
        let job = sched.next_job(t0 + 2.0, &settings, &log).unwrap();
        assert_eq!(job.plan_time, 0.0);
        assert_eq!(job.header.stamp, msg::Time::from_seconds(101.5));
    }

    #[test]
    fn stale_future_and_older_states_follow_the_time_rules() {
        let s = scenario();
        let log = crate::StderrLog;
        let settings = NodeSettings::default(); // max_state_age 0.5, clock_tolerance 0.5
        let clock = Some(seconds_to_ns(200.0));
        let mut sched = Scheduler::new();
        // The previous session's last state, 4 s before the new plan's T0.
        sched.on_state(state_at(&s, 196.0), clock, &settings);
        sched.on_plan(stamped(&s, 200.0), &log);
        assert!(sched.next_job(0.0, &settings, &log).is_none(), "too old");
        // A future stamp is refused and changes nothing.
        let v = sched.on_state(state_at(&s, 200.6), clock, &settings);
        assert!(matches!(v, StateVerdict::Future { ahead } if (ahead - 0.6).abs() < 1e-9));
        assert!(sched.next_job(0.0, &settings, &log).is_none());
        assert!(sched.on_state(state_at(&s, 200.4), clock, &settings) == StateVerdict::Accepted);
        // 87 ms before T0: planned as the state at T0, the whole plan, header T0.
        let mut sched2 = Scheduler::new();
        sched2.on_plan(stamped(&s, 200.0), &log);
        sched2.on_state(state_at(&s, 199.913), clock, &settings);
        let job = sched2.next_job(0.0, &settings, &log).unwrap();
        assert_eq!(job.header.stamp, msg::Time::from_seconds(200.0));
        assert_eq!(job.state_stamp, msg::Time::from_seconds(199.913));
        assert_eq!(job.plan_time, 0.0);
        assert_eq!(
            job.plan.duration(),
            s.plan.phases.iter().map(|p| p.duration).sum::<f64>()
        );
        sched2.on_solver_done();
        // Older than the one planned from: ignored; the same one again: nothing new.
        let v = sched2.on_state(state_at(&s, 199.9), clock, &settings);
        assert!(matches!(v, StateVerdict::Older { behind } if (behind - 0.013).abs() < 1e-9));
        assert_eq!(
            sched2.on_state(state_at(&s, 199.913), clock, &settings),
            StateVerdict::Repeated
        );
        assert!(sched2.next_job(100.0, &settings, &log).is_none());
        // 0.3 s in: the rest of the plan, ending at T0 + duration to the nanosecond.
        sched2.on_state(state_at(&s, 200.3), clock, &settings);
        let job = sched2.next_job(100.0, &settings, &log).unwrap();
        assert_eq!(job.header.stamp, msg::Time::from_seconds(200.3));
        let total: f64 = s.plan.phases.iter().map(|p| p.duration).sum();
        assert!((job.plan_time + job.plan.duration() - total).abs() < 1e-12);
        // Without /clock under sim time nothing is taken.
        assert_eq!(
            sched2.on_state(state_at(&s, 200.35), None, &settings),
            StateVerdict::NoClock
        );
        // A clock reset forgets the old time line.
        sched2.on_solver_done();
        sched2.on_clock_reset();
        assert_eq!(
            sched2.on_state(state_at(&s, 5.0), Some(seconds_to_ns(5.0)), &settings),
            StateVerdict::Accepted
        );
    }

    #[test]
    fn unstamped_states_take_the_receive_time() {
        let s = scenario();
        let mut m = s.state.clone();
        m.header.stamp = msg::Time::default();
        let st = StampedState::from_message(&m, 1_700_000_000_123_456_789).unwrap();
        assert!(!st.stamped);
        assert_eq!(
            st.stamp,
            msg::Time {
                sec: 1_700_000_000,
                nanosec: 123_456_789
            }
        );
        // A zero-stamped plan starts at the first state it is planned from.
        let log = crate::SilentLog;
        let settings = NodeSettings::default();
        let mut sched = Scheduler::new();
        sched.on_plan(active(&s), &log);
        sched.on_state(st.clone(), Some(st.time_ns), &settings);
        let job = sched.next_job(0.0, &settings, &log).unwrap();
        assert_eq!(job.header.stamp, st.stamp);
        assert_eq!(job.plan_time, 0.0);
    }

    #[test]
    fn plans_over_the_knot_budget_are_refused_on_arrival() {
        let s = scenario();
        let settings = PlannerSettings::default();
        assert!(ActivePlan::from_message(&s.plan, &settings).is_ok());
        for duration in [1e5, 1e300, f64::MAX] {
            let mut plan = s.plan.clone();
            plan.phases[0].duration = duration;
            let e = ActivePlan::from_message(&plan, &settings).unwrap_err();
            assert_eq!(e.field, "plan.phases");
            assert!(e.reason.contains("max_knots = 5000"), "{e}");
        }
    }

    /// The capture's job from a state at 5 s with `publish_iterations`, solved: its
    /// outcome and everything published.
    fn publishing_job(settings: &NodeSettings) -> (JobOutcome, Vec<msg::CentroidalTrajectory>) {
        let s = scenario();
        let log = crate::StderrLog;
        let mut sched = Scheduler::new();
        sched.on_plan(active(&s), &log);
        sched.on_state(state_at(&s, 5.0), CLOCK, settings);
        let job = sched.next_job(0.0, settings, &log).unwrap();
        let mut published = Vec::new();
        let outcome = solve_job(
            job,
            &mut WarmStart::default(),
            &StopSignal::new(),
            &mut |m| published.push(m),
            &log,
        );
        (outcome, published)
    }

    #[test]
    fn a_job_publishes_iterates_then_the_converged_trajectory() {
        let s = scenario();
        let log = crate::StderrLog;
        let settings = NodeSettings {
            publish_iterations: true,
            ..Default::default()
        };
        let (outcome, published) = publishing_job(&settings);
        assert_eq!(outcome, JobOutcome::Published(PlanStatus::Converged));
        let last = published.last().unwrap();
        assert_eq!(last.status, msg::CentroidalTrajectory::CONVERGED);
        assert!(published.len() >= 2, "iterates were published");
        for (k, m) in published.iter().enumerate() {
            assert_eq!(m.iteration as usize, k + 1);
            assert_eq!(m.header.stamp, msg::Time::from_seconds(5.0));
            assert!(m.knots[0].time_from_start.seconds() == 0.0);
        }
        for m in &published[..published.len() - 1] {
            assert_eq!(m.status, msg::CentroidalTrajectory::ITERATION_LIMIT);
        }
        // Superseded at once: nothing final is published.
        let mut sched = Scheduler::new();
        sched.on_plan(active(&s), &log);
        sched.on_state(state_at(&s, 5.0), CLOCK, &settings);
        let job = sched.next_job(0.0, &settings, &log).unwrap();
        let mut none = Vec::new();
        let stopped = StopSignal::new();
        stopped.stop();
        assert_eq!(
            solve_job(
                job,
                &mut WarmStart::default(),
                &stopped,
                &mut |m| none.push(m),
                &log
            ),
            JobOutcome::Superseded
        );
        assert!(none.is_empty());
    }

    #[test]
    fn gauss_newton_publishes_one_iterate_per_five_newton_steps() {
        let mut settings = NodeSettings {
            publish_iterations: true,
            ..Default::default()
        };
        settings.planner.method = model::Method::GaussNewton;
        let (outcome, published) = publishing_job(&settings);
        assert_eq!(outcome, JobOutcome::Published(PlanStatus::Converged));
        let (last, intermediate) = published.split_last().unwrap();
        assert_eq!(last.status, msg::CentroidalTrajectory::CONVERGED);
        assert!(!intermediate.is_empty(), "no iterate was published");
        let steps: Vec<u32> = intermediate.iter().map(|m| m.iteration).collect();
        for pair in steps.windows(2) {
            assert!(pair[1] >= pair[0] + 5, "iterates at Newton steps {steps:?}");
        }
        // Every fifth step from the first feasible one, until the answer.
        assert!(
            last.iteration < steps.last().unwrap() + 5 + 5,
            "steps {steps:?}, answer at {}",
            last.iteration
        );
        for m in intermediate {
            assert_eq!(m.status, msg::CentroidalTrajectory::ITERATION_LIMIT);
            assert!(!m.knots.is_empty());
        }
    }

    #[test]
    fn replans_of_the_same_plan_start_from_the_last_trajectory() {
        let s = scenario();
        let log = crate::StderrLog;
        let settings = NodeSettings::default();
        let mut sched = Scheduler::new();
        sched.on_plan(active(&s), &log);
        sched.on_state(state_at(&s, 5.0), CLOCK, &settings);
        let job = sched.next_job(0.0, &settings, &log).unwrap();
        let mut warm = WarmStart::default();
        let mut first = Vec::new();
        let go_on = StopSignal::new();
        solve_job(job, &mut warm, &go_on, &mut |m| first.push(m), &log);
        sched.on_solver_done();
        // The robot followed the plan for 0.3 s (knot 15), a little off it.
        let k = &first.last().unwrap().knots[15];
        let mut m = s.state.clone();
        m.header.stamp = msg::Time::from_seconds(5.3);
        m.com = msg::Point {
            x: k.com.x + 0.004,
            ..k.com
        };
        m.com_velocity = k.com_velocity;
        m.angular_momentum = k.angular_momentum;
        sched.on_state(StampedState::from_message(&m, 0).unwrap(), CLOCK, &settings);
        let job = sched.next_job(1.0, &settings, &log).unwrap();
        assert!((job.plan_time - 0.3).abs() < 1e-12);
        let (mut cold, mut warmed) = (Vec::new(), Vec::new());
        solve_job(
            job.clone(),
            &mut WarmStart::default(),
            &go_on,
            &mut |m| cold.push(m),
            &log,
        );
        solve_job(job, &mut warm, &go_on, &mut |m| warmed.push(m), &log);
        let (c, w) = (cold.last().unwrap(), warmed.last().unwrap());
        assert_eq!(w.status, msg::CentroidalTrajectory::CONVERGED);
        assert!(
            w.iteration < c.iteration,
            "warm {} vs cold {} iterations",
            w.iteration,
            c.iteration
        );
        // It starts at the measured state (to the QP's equality residual).
        let d = (w.knots[0].com.x - m.com.x).abs()
            + (w.knots[0].com.y - m.com.y).abs()
            + (w.knots[0].com.z - m.com.z).abs();
        assert!(d < 1e-8, "{d}");
    }
}
