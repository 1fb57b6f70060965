//! When the node (re)plans: the scheduling state of its main loop.
//!
//! - A state stamped more than `clock_tolerance` after the node's clock is refused; one
//!   older than the newest state already planned from is ignored ([`Scheduler::on_state`]).
//! - A new plan is solved as soon as a state allows it (the Time rules, [`crate::time`]).
//! - A later state replans over what remains of the plan, at most `replan_rate` times
//!   per second and always from the newest state: states arriving while the solver is
//!   busy or too soon overwrite each other, so there is never a queue.
//!
//! Its clocks are plain numbers, so that replay ([`crate::replay`]) drives it from a
//! recording's log times.

use crate::job::SolveJob;
use crate::settings::NodeSettings;
use crate::time::{ActivePlan, NotPlanned, StampedState};
use crate::Log;
use centroidal_msgs::time::{ns_to_seconds, seconds_to_ns};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{active, scenario, stamped, state_at, CLOCK};
    use centroidal_msgs::messages as msg;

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
}
