//! Phases -> modes -> knots (paper III.D, eqs. 50-51).

use crate::model::{ContactPlan, PlanError};

/// Relative slack so that a duration that is a multiple of the time step up to
/// rounding (0.1 / 0.02 = 5.000000000000001) does not get a spurious tiny last step.
const STEP_SLACK: f64 = 1e-6;

/// Knot times and which mode (phase) each knot interval belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// t_0 = 0 < t_1 < ... < t_p: every switching time is a knot.
    pub times: Vec<f64>,
    /// Phase of interval [t_j, t_j+1], for j < p (at a switching knot, the new phase's).
    pub interval_phase: Vec<usize>,
}

pub(crate) fn steps_in_phase(duration: f64, time_step: f64) -> usize {
    ((duration / time_step) - STEP_SLACK).ceil().max(1.0) as usize
}

/// The refusal of a plan that needs `knots` knots, more than `max_knots`.
pub(crate) fn too_many_knots(
    plan: &ContactPlan,
    knots: f64,
    time_step: f64,
    max_knots: usize,
) -> PlanError {
    PlanError::new(
        "plan.phases",
        format!("{} phases over {:.3} s", plan.phases.len(), plan.duration()),
        format!(
            "needs {knots:.0} knots at time_step {time_step} s, more than max_knots = {max_knots}"
        ),
    )
}

impl Schedule {
    /// Number of knots (p + 1) the plan needs, computed without allocating.
    pub fn knot_count(plan: &ContactPlan, time_step: f64) -> usize {
        plan.phases
            .iter()
            .map(|p| steps_in_phase(p.duration, time_step))
            .fold(1usize, |a, b| a.saturating_add(b))
    }

    /// Full steps of `time_step`, with a shorter last step where a phase is not a multiple.
    pub fn new(plan: &ContactPlan, time_step: f64, max_knots: usize) -> Result<Self, PlanError> {
        let knots = Self::knot_count(plan, time_step);
        if knots > max_knots {
            // The admission check (budget::admit) refuses such a plan in these words
            // before a schedule is built.
            return Err(too_many_knots(plan, knots as f64, time_step, max_knots));
        }
        let mut times = Vec::with_capacity(knots);
        let mut interval_phase = Vec::with_capacity(knots - 1);
        times.push(0.0);
        let mut phase_start = 0.0;
        for (i, phase) in plan.phases.iter().enumerate() {
            let n = steps_in_phase(phase.duration, time_step);
            for k in 1..n {
                times.push(phase_start + k as f64 * time_step);
                interval_phase.push(i);
            }
            phase_start += phase.duration;
            times.push(phase_start);
            interval_phase.push(i);
        }
        Ok(Schedule {
            times,
            interval_phase,
        })
    }

    /// p: the index of the last knot.
    pub fn last(&self) -> usize {
        self.times.len() - 1
    }

    pub fn knots(&self) -> usize {
        self.times.len()
    }

    pub fn step(&self, j: usize) -> f64 {
        self.times[j + 1] - self.times[j]
    }

    /// Phase whose contacts a knot's wrench belongs to: the interval's phase, and the
    /// last phase for the final knot (which carries the static wrench of eq. 29).
    pub fn knot_phase(&self, j: usize) -> usize {
        if j < self.interval_phase.len() {
            self.interval_phase[j]
        } else {
            *self.interval_phase.last().unwrap_or(&0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ContactPhase, FinalCondition};
    use nalgebra::Vector3;

    fn plan(durations: &[f64]) -> ContactPlan {
        ContactPlan {
            plan_id: String::new(),
            mass: 1.0,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            contacts: vec![],
            phases: durations
                .iter()
                .map(|&d| ContactPhase {
                    duration: d,
                    active: vec![],
                })
                .collect(),
            final_condition: FinalCondition::AtRest { com_hint: None },
            com_box: None,
        }
    }

    #[test]
    fn switching_times_are_knots_with_a_shorter_last_step() {
        let s = Schedule::new(&plan(&[0.1, 0.25, 0.03]), 0.02, 1000).unwrap();
        // 5 + 13 + 2 intervals
        assert_eq!(s.knots(), 21);
        assert!((s.times[5] - 0.1).abs() < 1e-15);
        assert!((s.times[18] - 0.35).abs() < 1e-15);
        assert!((s.step(17) - 0.01).abs() < 1e-12);
        assert!((s.times[20] - 0.38).abs() < 1e-15);
        assert_eq!(s.interval_phase[4], 0);
        assert_eq!(s.interval_phase[5], 1);
        assert_eq!(s.interval_phase[19], 2);
        assert_eq!(s.knot_phase(20), 2);
        assert!(s.times.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn too_many_knots_is_refused_before_allocating() {
        // 1e300 s: the count saturates instead of wrapping around.
        assert_eq!(Schedule::knot_count(&plan(&[1e300, 1.0]), 0.02), usize::MAX);
        let e = Schedule::new(&plan(&[1e300]), 0.02, 10_000).unwrap_err();
        assert_eq!(e.field, "plan.phases");
        let e = Schedule::new(&plan(&[1e9]), 0.02, 10_000).unwrap_err();
        assert_eq!(e.field, "plan.phases");
        assert!(e.reason.contains("max_knots"));
    }
}
