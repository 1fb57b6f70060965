//! The Time rules (docs/time.md): what time a state has and where a plan stands at it.
//!
//! T0, a plan's start, is its header stamp; a zero stamp means "the time of the first
//! state it is planned from". A state's time is its stamp; a zero stamp means its receive
//! time on the node's clock. Times are kept as integer nanoseconds
//! ([`centroidal_msgs::time`]) so that plan times are exact to the nanosecond even 1.7e9 s
//! after the epoch, where an f64 of seconds resolves only 0.24 us.
//!
//! - A new plan is solved from the newest state, but never from one older than
//!   T0 - `max_state_age` ([`PlanStart::TooOld`]): then it waits for a newer one.
//! - A state with plan time in [-max_state_age, 0) is planned as the state at T0: the
//!   trajectory's header stamp (the time of knot 0) is T0, and the whole plan remains.
//! - A later state plans what remains of the plan at its plan time
//!   ([`model::ContactPlan::remaining_after`]).
//!
//! Which state is planned from, and when, is the [`crate::scheduler`]'s.

use crate::convert;
use centroidal_core::model::{self, PlannerSettings};
use centroidal_msgs::messages as msg;
use centroidal_msgs::time::ns_to_seconds;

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

/// The frame of trajectories planned from `plan`: its header's, "world" if empty.
pub fn frame_id(plan: &msg::ContactPlan) -> String {
    if plan.header.frame_id.is_empty() {
        crate::topics::DEFAULT_FRAME.into()
    } else {
        plan.header.frame_id.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::scenario;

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
}
