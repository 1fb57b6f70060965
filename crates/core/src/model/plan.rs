use super::contact::Contact;
use nalgebra::Vector3;
use std::fmt;

/// Shortest phase a plan may have (s): shorter ones only give the solver steps of
/// microseconds to resolve.
pub const MIN_PHASE_DURATION: f64 = 1e-4;

/// One hybrid mode (eq. 50): which contacts may push during `duration` seconds.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ContactPhase {
    pub duration: f64,
    /// Indices into `ContactPlan::contacts`; empty for a flight phase.
    pub active: Vec<usize>,
}

/// How the trajectory must end.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case", deny_unknown_fields)
)]
pub enum FinalCondition {
    /// At rest anywhere the last phase can hold statically (eq. 29 with L2 = 0);
    /// the optional point only seeds the initial iterate.
    AtRest { com_hint: Option<Vector3<f64>> },
    /// At rest at this CoM (eq. 23, plus the static wrench of eq. 29).
    Fixed { com: Vector3<f64> },
}

/// A validated contact plan: contacts, fixed switching times, end condition.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ContactPlan {
    pub plan_id: String,
    pub mass: f64,
    pub gravity: Vector3<f64>,
    pub contacts: Vec<Contact>,
    pub phases: Vec<ContactPhase>,
    pub final_condition: FinalCondition,
    /// Box on the CoM at every knot (eq. 26).
    pub com_box: Option<(Vector3<f64>, Vector3<f64>)>,
}

impl ContactPlan {
    pub fn duration(&self) -> f64 {
        self.phases.iter().map(|p| p.duration).sum()
    }

    /// Drops the part of the plan before time `t` (seconds from the plan's start): the
    /// receding horizon of online replanning. A remainder of the current phase shorter
    /// than [`MIN_PHASE_DURATION`] is dropped too (the next phase starts now), so that
    /// replanning never makes a degenerate phase. `None` when nothing is left.
    pub fn remaining_after(&self, t: f64) -> Option<ContactPlan> {
        let min_phase = MIN_PHASE_DURATION;
        let mut start = 0.0;
        let mut phases = Vec::new();
        for phase in &self.phases {
            let end = start + phase.duration;
            if end - t.max(start) >= min_phase {
                let duration = end - t.max(start);
                phases.push(ContactPhase {
                    duration,
                    active: phase.active.clone(),
                });
            }
            start = end;
        }
        if phases.is_empty() {
            return None;
        }
        Some(ContactPlan {
            phases,
            ..self.clone()
        })
    }
}

/// The measured state the plan starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct CentroidalState {
    pub com: Vector3<f64>,
    pub com_velocity: Vector3<f64>,
    /// About the CoM.
    pub angular_momentum: Vector3<f64>,
}

/// A plan or state that cannot be planned from, naming the offending field and value.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanError {
    /// Field path as in the message, e.g. `plan.contacts[1].friction_coefficient`.
    pub field: String,
    pub value: String,
    pub reason: String,
}

impl PlanError {
    pub fn new(
        field: impl Into<String>,
        value: impl fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        PlanError {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: {}", self.field, self.value, self.reason)
    }
}

impl std::error::Error for PlanError {}
