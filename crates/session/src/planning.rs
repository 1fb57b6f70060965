//! What the node solves and when, free of DDS so that it can be tested alone.
//!
//! - A new plan is solved from the latest state; with no state yet it waits (logged
//!   once).
//! - A new state replans over what remains of the current plan from the state's time
//!   ([`model::ContactPlan::remaining_after`]); a plan whose header stamp is zero starts at the
//!   time of the first state it is solved from.
//! - Replans from states happen at most `replan_rate` times per second and always from
//!   the newest state: states arriving while the solver is busy or too soon overwrite
//!   each other, so there is never a queue.
//! - The solver runs on its own thread ([`solve_job`] is its work); a new plan makes the
//!   solve of the previous one stop inside its running QP (a [`StopSignal`]).

use crate::settings::NodeSettings;
use crate::Log;
use centroidal_core::model::{self, PlannerSettings};
use centroidal_core::solve::{PlanResult, PlanStatus, Planner, StopSignal, Trajectory};
use centroidal_msgs::{convert, messages as msg};
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// A validated state with the time it was measured at.
#[derive(Debug, Clone)]
pub struct StampedState {
    pub stamp: msg::Time,
    /// `stamp` in seconds (the receive time when the stamp is zero).
    pub time: f64,
    pub state: model::CentroidalState,
}

impl StampedState {
    /// Validates a state message; a zero stamp means "now" (`receive_time`).
    pub fn from_message(
        message: &msg::CentroidalState,
        receive_time: f64,
    ) -> Result<Self, model::PlanError> {
        let state = convert::centroidal_state(message)?;
        let stamp = message.header.stamp;
        if stamp.is_zero() {
            Ok(StampedState {
                stamp: msg::Time::from_seconds(receive_time),
                time: receive_time,
                state,
            })
        } else {
            Ok(StampedState {
                stamp,
                time: stamp.seconds(),
                state,
            })
        }
    }
}

/// The plan the node is following.
#[derive(Debug, Clone)]
pub struct ActivePlan {
    pub plan_id: String,
    pub frame_id: String,
    pub plan: model::ContactPlan,
    /// When `phases[0]` starts; `None` until the first solve for a zero header stamp.
    pub start: Option<f64>,
}

/// One solve for the solver thread: a plan (already cut to what remains) from a state.
#[derive(Debug, Clone)]
pub struct SolveJob {
    /// Bumped by every new plan; a job whose generation is not current is stale.
    pub generation: u64,
    pub plan_id: String,
    /// Header of every trajectory of this job: stamp = time of knot 0 = the state's.
    pub header: msg::Header,
    pub plan: model::ContactPlan,
    pub state: model::CentroidalState,
    pub settings: PlannerSettings,
    pub publish_iterations: bool,
    /// Seconds into the plan at which this solve starts (0 for a new plan).
    pub plan_time: f64,
    /// The knot the markers show (the `marker_time` parameter).
    pub marker_time: f64,
}

/// The scheduling state of the node's main loop.
#[derive(Default)]
pub struct Scheduler {
    state: Option<StampedState>,
    plan: Option<ActivePlan>,
    /// The current plan has not been solved yet: solve as soon as there is a state.
    first_solve_due: bool,
    /// A state arrived since the last solve started.
    replan_due: bool,
    solver_busy: bool,
    last_replan: Option<Instant>,
    waiting_logged: bool,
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

    /// A new valid plan replaces the current one.
    pub fn on_plan(&mut self, plan: ActivePlan, log: &dyn Log) {
        self.generation += 1;
        log.info(&format!(
            "plan '{}': {} phases, {:.3} s{}",
            plan.plan_id,
            plan.plan.phases.len(),
            plan.plan.duration(),
            if self.state.is_none() {
                "; waiting for a state on /centroidal/state"
            } else {
                ""
            }
        ));
        self.waiting_logged = self.state.is_none();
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

    pub fn on_state(&mut self, state: StampedState) {
        self.state = Some(state);
        if self.plan.is_some() && !self.first_solve_due {
            self.replan_due = true;
        }
    }

    pub fn on_solver_done(&mut self) {
        self.solver_busy = false;
    }

    /// How long until a due replan is allowed, if one is due but rate-limited.
    pub fn wait_before_replan(&self, now: Instant, replan_rate: f64) -> Option<Duration> {
        if !self.replan_due || self.solver_busy || replan_rate <= 0.0 {
            return None;
        }
        let last = self.last_replan?;
        let period = Duration::from_secs_f64(1.0 / replan_rate);
        Some((last + period).saturating_duration_since(now))
    }

    /// The next solve, if one is due, the solver is free and the rate allows it. The job
    /// is built now, so it always starts from the newest state.
    pub fn next_job(
        &mut self,
        now: Instant,
        settings: &NodeSettings,
        log: &dyn Log,
    ) -> Option<SolveJob> {
        if self.solver_busy || self.plan.is_none() {
            return None;
        }
        let Some(state) = self.state.clone() else {
            if self.first_solve_due && !self.waiting_logged {
                log.info("plan received; waiting for a state on /centroidal/state");
                self.waiting_logged = true;
            }
            return None;
        };
        let new_plan = self.first_solve_due;
        if !new_plan {
            if !self.replan_due || settings.replan_rate <= 0.0 {
                return None;
            }
            let period = Duration::from_secs_f64(1.0 / settings.replan_rate);
            if self.last_replan.is_some_and(|t| now < t + period) {
                return None;
            }
        }
        let active = self.plan.as_mut()?;
        let start = *active.start.get_or_insert(state.time);
        let plan_time = (state.time - start).max(0.0);
        self.first_solve_due = false;
        self.replan_due = false;
        let Some(plan) = active.plan.remaining_after(plan_time) else {
            if !self.finished_logged {
                log.info(&format!(
                    "plan '{}' is over (state at {plan_time:.3} s into a {:.3} s plan); not replanning",
                    active.plan_id,
                    active.plan.duration()
                ));
                self.finished_logged = true;
            }
            return None;
        };
        if !new_plan {
            self.last_replan = Some(now);
        }
        self.solver_busy = true;
        Some(SolveJob {
            generation: self.generation,
            plan_id: active.plan_id.clone(),
            header: msg::Header {
                stamp: state.stamp,
                frame_id: active.frame_id.clone(),
            },
            plan,
            state: state.state,
            settings: settings.planner.clone(),
            publish_iterations: settings.publish_iterations,
            plan_time,
            marker_time: settings.marker_time,
        })
    }
}

/// Refuses, on arrival, a plan that needs more knots than `max_knots` at the current
/// `time_step` (field `plan.phases`, worded as the transcription's own refusal). The
/// count comes from the phase durations, with nothing allocated per knot, so a hostile
/// plan costs only its message; without this the node would adopt the plan and have
/// the solver refuse it again on every state.
pub fn check_knot_budget(
    plan: &model::ContactPlan,
    settings: &PlannerSettings,
) -> Result<(), model::PlanError> {
    use centroidal_core::transcription::Schedule;
    let time_step = settings.time_step;
    // In floating point first: `Schedule::knot_count` saturates each phase's steps but
    // then adds 1, which wraps to 0 for a phase of, say, 1e300 s.
    let estimate = 1.0
        + plan
            .phases
            .iter()
            .map(|p| (p.duration / time_step).ceil().max(1.0))
            .sum::<f64>();
    let knots = if estimate < 1e15 {
        Schedule::knot_count(plan, time_step) as f64
    } else {
        estimate
    };
    if knots > settings.max_knots as f64 {
        return Err(model::PlanError::new(
            "plan.phases",
            format!("{} phases over {:.3} s", plan.phases.len(), plan.duration()),
            format!(
                "needs {knots:.0} knots at time_step {time_step} s, more than max_knots = {}",
                settings.max_knots
            ),
        ));
    }
    Ok(())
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

/// The INVALID_PLAN answer to a plan message that does not validate.
pub fn invalid_plan_message(
    plan: &msg::ContactPlan,
    error: &model::PlanError,
    now: f64,
) -> msg::CentroidalTrajectory {
    let stamp = if plan.header.stamp.is_zero() {
        msg::Time::from_seconds(now)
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

/// Solves one job, publishing what INTERFACE.md promises: with `publish_iterations`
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
    let max_iterations = job.settings.max_iterations;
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
            if publish_iterations && !it.converged && it.iteration < max_iterations {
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
    use centroidal_msgs::Scenario;

    fn scenario() -> Scenario {
        Scenario::parse(include_str!(
            "../../../scenarios/capture_double_support.yaml"
        ))
        .unwrap()
    }

    fn active(s: &Scenario) -> ActivePlan {
        ActivePlan {
            plan_id: s.plan.plan_id.clone(),
            frame_id: frame_id(&s.plan),
            plan: convert::contact_plan(&s.plan).unwrap(),
            start: None,
        }
    }

    fn state_at(s: &Scenario, t: f64) -> StampedState {
        let mut m = s.state.clone();
        m.header.stamp = msg::Time::from_seconds(t);
        StampedState::from_message(&m, 0.0).unwrap()
    }

    #[test]
    fn plans_wait_for_a_state_and_replans_coalesce_at_the_rate() {
        let s = scenario();
        let log = crate::StderrLog;
        let settings = NodeSettings {
            replan_rate: 5.0,
            ..Default::default()
        };
        let mut sched = Scheduler::new();
        let t0 = Instant::now();
        sched.on_plan(active(&s), &log);
        assert!(
            sched.next_job(t0, &settings, &log).is_none(),
            "no state yet"
        );
        sched.on_state(state_at(&s, 100.0));
        let job = sched
            .next_job(t0, &settings, &log)
            .expect("new plan solves at once");
        assert_eq!(job.plan_time, 0.0);
        assert_eq!(job.header.stamp, msg::Time::from_seconds(100.0));
        // Busy: states pile up into one pending replan from the newest state.
        for k in 1..=5 {
            sched.on_state(state_at(&s, 100.0 + 0.1 * k as f64));
        }
        assert!(sched.next_job(t0, &settings, &log).is_none(), "solver busy");
        sched.on_solver_done();
        let job = sched.next_job(t0, &settings, &log).expect("replan due");
        assert!((job.plan_time - 0.5).abs() < 1e-9, "{}", job.plan_time);
        assert!((job.plan.duration() - 0.5).abs() < 1e-9);
        sched.on_solver_done();
        // Rate limit: the next replan waits 1/5 s after the last one.
        sched.on_state(state_at(&s, 100.6));
        assert!(sched.next_job(t0, &settings, &log).is_none());
        let wait = sched.wait_before_replan(t0, 5.0).unwrap();
        assert!(wait > Duration::from_millis(150), "{wait:?}");
        let later = t0 + Duration::from_millis(201);
        let job = sched
            .next_job(later, &settings, &log)
            .expect("allowed again");
        assert!((job.plan_time - 0.6).abs() < 1e-9);
        sched.on_solver_done();
        // Past the end of the plan: nothing to solve.
        sched.on_state(state_at(&s, 101.5));
        let much_later = later + Duration::from_secs(1);
        assert!(sched.next_job(much_later, &settings, &log).is_none());
        // A new plan supersedes and is solved from the newest state at once.
        let g = sched.generation();
        sched.on_plan(active(&s), &log);
        assert!(sched.generation() > g);
        let job = sched.next_job(much_later, &settings, &log).unwrap();
        assert_eq!(job.plan_time, 0.0);
        assert_eq!(job.header.stamp, msg::Time::from_seconds(101.5));
    }

    #[test]
    fn plans_over_the_knot_budget_are_refused_on_arrival() {
        let s = scenario();
        let settings = PlannerSettings::default();
        let mut plan = convert::contact_plan(&s.plan).unwrap();
        assert!(check_knot_budget(&plan, &settings).is_ok());
        for duration in [1e5, 1e300, f64::MAX] {
            plan.phases[0].duration = duration;
            let e = check_knot_budget(&plan, &settings).unwrap_err();
            assert_eq!(e.field, "plan.phases");
            assert!(e.reason.contains("max_knots = 5000"), "{e}");
        }
        // Exactly at the budget is allowed: 1 s at 0.02 s is 51 knots.
        plan.phases[0].duration = 1.0;
        let tight = PlannerSettings {
            max_knots: 51,
            ..PlannerSettings::default()
        };
        assert!(check_knot_budget(&plan, &tight).is_ok());
        let tighter = PlannerSettings {
            max_knots: 50,
            ..PlannerSettings::default()
        };
        assert!(check_knot_budget(&plan, &tighter).is_err());
    }

    #[test]
    fn a_job_publishes_iterates_then_the_converged_trajectory() {
        let s = scenario();
        let log = crate::StderrLog;
        let settings = NodeSettings {
            publish_iterations: true,
            ..Default::default()
        };
        let mut sched = Scheduler::new();
        sched.on_plan(active(&s), &log);
        sched.on_state(state_at(&s, 5.0));
        let job = sched.next_job(Instant::now(), &settings, &log).unwrap();
        let mut published = Vec::new();
        let outcome = solve_job(
            job,
            &mut WarmStart::default(),
            &StopSignal::new(),
            &mut |m| published.push(m),
            &log,
        );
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
        sched.on_state(state_at(&s, 5.0));
        let job = sched.next_job(Instant::now(), &settings, &log).unwrap();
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
    fn replans_of_the_same_plan_start_from_the_last_trajectory() {
        let s = scenario();
        let log = crate::StderrLog;
        let settings = NodeSettings::default();
        let mut sched = Scheduler::new();
        sched.on_plan(active(&s), &log);
        sched.on_state(state_at(&s, 5.0));
        let job = sched.next_job(Instant::now(), &settings, &log).unwrap();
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
        sched.on_state(StampedState::from_message(&m, 0.0).unwrap());
        let later = Instant::now() + Duration::from_secs(1);
        let job = sched.next_job(later, &settings, &log).unwrap();
        assert!((job.plan_time - 0.3).abs() < 1e-9);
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
