//! What the session's unit tests share: the capture scenario as plans and states.

use crate::time::{ActivePlan, StampedState};
use crate::Scenario;
use centroidal_core::model::PlannerSettings;
use centroidal_msgs::messages as msg;

pub fn scenario() -> Scenario {
    Scenario::parse(include_str!(
        "../../../scenarios/capture_double_support.yaml"
    ))
    .unwrap()
}

pub fn active(s: &Scenario) -> ActivePlan {
    ActivePlan::from_message(&s.plan, &PlannerSettings::default()).unwrap()
}

pub fn stamped(s: &Scenario, t: f64) -> ActivePlan {
    let mut m = s.plan.clone();
    m.header.stamp = msg::Time::from_seconds(t);
    ActivePlan::from_message(&m, &PlannerSettings::default()).unwrap()
}

pub fn state_at(s: &Scenario, t: f64) -> StampedState {
    let mut m = s.state.clone();
    m.header.stamp = msg::Time::from_seconds(t);
    StampedState::from_message(&m, 0).unwrap()
}

/// A clock far ahead of every stamp used here.
pub const CLOCK: Option<i64> = Some(1 << 60);
