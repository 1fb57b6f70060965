//! One solve: the job the scheduler hands the solver thread, and its work
//! ([`solve_job`]), publishing what docs/messages.md promises.
//!
//! The solver runs on its own thread; a new plan makes the solve of the previous one stop
//! inside its running QP (a [`StopSignal`]). Replans of the same plan start from its last
//! trajectory ([`WarmStart`]). Results become messages here ([`result_message`],
//! [`invalid_plan_message`]), for the node, `centroidal plan` and replay alike.

use crate::convert;
use crate::settings::NodeSettings;
use crate::time::{frame_id, ActivePlan, NotPlanned, PlanStart, StampedState};
use crate::Log;
use centroidal_core::model::{self, PlannerSettings};
use centroidal_core::solve::{
    ConeMultipliers, PlanResult, PlanStatus, Planner, StopSignal, Trajectory,
};
use centroidal_msgs::messages as msg;
use std::ops::ControlFlow;
use std::time::Instant;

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
///
/// With `method: gauss_newton` the replan also starts from the interior point's
/// multipliers at that answer ([`Planner::warm_start_multipliers`]), which is what saves
/// its Newton steps; the trajectory alone does not.
#[derive(Debug, Default)]
pub struct WarmStart {
    last: Option<(u64, f64, Trajectory, Option<ConeMultipliers>)>,
}

impl WarmStart {
    fn apply(&self, planner: &mut Planner, job_generation: u64, plan_time: f64) -> bool {
        match &self.last {
            Some((generation, time, trajectory, multipliers))
                if *generation == job_generation && plan_time >= *time =>
            {
                planner.warm_start(trajectory, plan_time - time);
                if let Some(z) = multipliers {
                    planner.warm_start_multipliers(z);
                }
                true
            }
            _ => false,
        }
    }

    fn remember(
        &mut self,
        generation: u64,
        plan_time: f64,
        trajectory: &Trajectory,
        multipliers: Option<&ConeMultipliers>,
    ) {
        self.last = Some((
            generation,
            plan_time,
            trajectory.clone(),
            multipliers.cloned(),
        ));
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
                warm.remember(
                    generation,
                    job.plan_time,
                    &best.trajectory,
                    result.multipliers.as_ref(),
                );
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
    use crate::fixtures::{active, scenario, state_at, CLOCK};
    use crate::scheduler::Scheduler;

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
        // `sequence`: one iterate per QP, numbered 1, 2, ... (gauss_newton's stride is
        // the next test's).
        let mut settings = NodeSettings {
            publish_iterations: true,
            ..Default::default()
        };
        settings.planner.method = model::Method::Sequence;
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
