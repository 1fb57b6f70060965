//! P6 (eq. 55): the sequence of QPs with the cost linearised around the last iterate.
//! Only the cost (P, q) and, because each QP is posed in the step, the right-hand side
//! change between iterations; the constraint matrix is built once.

use super::infeasibility;
use super::initial_guess::{initial_iterate, iterate_from_trajectory};
use super::qp::{QpOptions, QpOutcome, QpSequence};
use super::result::{Iterate, PlanResult, PlanStatus, ProblemSize};
use super::trajectory::Trajectory;
use super::verify::{verify, VerificationReport};
use crate::model::{CentroidalState, ContactPlan, PlanError, PlannerSettings};
use crate::transcription::layout::COM;
use crate::transcription::VariableLayout;
use crate::transcription::{AngularMomentumLinearization, TranscribedProblem};
use std::ops::ControlFlow;
use std::time::Instant;

/// Scaled residual above which an iterate is not trusted as dynamically feasible.
pub const VERIFICATION_TOLERANCE: f64 = 1e-6;

pub struct Planner {
    pub plan: ContactPlan,
    pub state: CentroidalState,
    pub settings: PlannerSettings,
    pub problem: TranscribedProblem,
    pub transcription_time: f64,
    /// Clarabel's options (the defaults are the documented choice; the bench varies them).
    pub qp_options: QpOptions,
    /// Start the sequence from this trajectory, read this many seconds later, instead of
    /// the cubic of eq. 31 (see [`Planner::warm_start`]).
    warm_start: Option<(Trajectory, f64)>,
}

impl Planner {
    /// Transcribes the plan; refuses it (INVALID_PLAN) before allocating when it needs
    /// more knots than `settings.max_knots`.
    pub fn new(
        plan: ContactPlan,
        state: CentroidalState,
        settings: PlannerSettings,
    ) -> Result<Self, PlanError> {
        let start = Instant::now();
        let problem = TranscribedProblem::new(&plan, &state, &settings)?;
        Ok(Planner {
            plan,
            state,
            settings,
            problem,
            transcription_time: start.elapsed().as_secs_f64(),
            qp_options: QpOptions::default(),
            warm_start: None,
        })
    }

    /// Replanning: start from `previous` (planned for the same contacts), read
    /// `time_offset` seconds into it, rather than from the cubic. Every iterate is still
    /// feasible and the converged result is the same local optimum when the previous
    /// trajectory was near it; it saves outer iterations.
    pub fn warm_start(&mut self, previous: &Trajectory, time_offset: f64) {
        if previous.knots() >= 2
            && previous.contact_names.len() == self.plan.contacts.len()
            && time_offset.is_finite()
        {
            self.warm_start = Some((previous.clone(), time_offset));
        }
    }

    pub fn size(&self) -> ProblemSize {
        ProblemSize {
            knots: self.problem.schedule.knots(),
            variables: self.problem.n_vars(),
            equalities: self.problem.n_eq,
            inequalities: self.problem.n_ineq,
            nonzeros: self.problem.a.nzval.len(),
        }
    }

    pub fn verify(&self, trajectory: &Trajectory) -> VerificationReport {
        let layout = &self.problem.layout;
        let active = |j: usize| self.plan.phases[layout.knot_phase(j)].active.clone();
        verify(
            &self.plan,
            &self.state,
            self.settings.integrator,
            &active,
            trajectory,
        )
    }

    fn decode(&self, x: &[f64]) -> Trajectory {
        let p = &self.problem;
        Trajectory::decode(&self.plan, &p.schedule, &p.layout, &p.scaling, x)
    }

    /// Runs the sequence. `on_iterate` sees every feasible iterate as soon as it exists
    /// and may stop the sequence with `ControlFlow::Break`.
    pub fn solve(&self, mut on_iterate: impl FnMut(&Iterate) -> ControlFlow<()>) -> PlanResult {
        let start = Instant::now();
        let mut result = PlanResult {
            status: PlanStatus::IterationLimit,
            message: String::new(),
            iterates: Vec::new(),
            size: self.size(),
            transcription_time: self.transcription_time,
            solve_time: 0.0,
        };
        if let Some(msg) = self.initial_state_outside_box() {
            result.status = PlanStatus::Infeasible;
            result.message = msg;
            result.solve_time = start.elapsed().as_secs_f64();
            return result;
        }
        let problem = &self.problem;
        let layout = &problem.layout;
        let mut x = match &self.warm_start {
            Some((previous, offset)) => iterate_from_trajectory(
                &self.plan,
                previous,
                *offset,
                &problem.schedule,
                layout,
                &problem.scaling,
            ),
            None => initial_iterate(&self.plan, &self.state, &problem.schedule, layout),
        };
        let mut cost = AngularMomentumLinearization::new(
            &self.plan,
            &problem.schedule,
            layout,
            &problem.scaling,
            &self.settings,
        );
        let mut qps = QpSequence::new(problem, self.qp_options.clone());

        for k in 1..=self.settings.max_iterations {
            let build = Instant::now();
            cost.update(&x);
            let rhs = problem.residual_rhs(&x);
            let build_time = build.elapsed().as_secs_f64();
            let mut attempt = self.attempt(&mut qps, &cost, &rhs, &x, k, build_time);
            if !attempt.as_ref().is_ok_and(Attempt::is_ok) && qps.options() != &QpOptions::robust()
            {
                // The fast settings failed on this QP: solve it again the safe way and
                // stay safe for the rest of the sequence.
                qps.switch_to(QpOptions::robust());
                attempt = self.attempt(&mut qps, &cost, &rhs, &x, k, build_time);
            }
            let (next, iterate) = match attempt {
                Ok(Attempt::Feasible { next, iterate }) => (next, *iterate),
                Ok(Attempt::Infeasible { outcome }) if k == 1 => {
                    let culprits = infeasibility::culprits(problem, &self.plan, &outcome.z);
                    result.status = PlanStatus::Infeasible;
                    result.message = infeasibility::message(&culprits);
                    break;
                }
                Ok(Attempt::Infeasible { outcome }) | Ok(Attempt::Failed { outcome }) => {
                    self.fail(
                        &mut result,
                        k,
                        format!("QP {k} ended with Clarabel status {:?}", outcome.status),
                    );
                    break;
                }
                Ok(Attempt::Unverified { verification }) => {
                    let e = format!(
                        "QP {k} returned a trajectory that fails verification ({verification:?})"
                    );
                    self.fail(&mut result, k, e);
                    break;
                }
                Err(e) => {
                    self.fail(&mut result, k, e);
                    break;
                }
            };
            let step = iterate.step;
            x = next;
            let converged = iterate.converged;
            let flow = on_iterate(&iterate);
            result.iterates.push(iterate);
            if converged {
                result.status = PlanStatus::Converged;
                result.message = format!(
                    "converged in {k} iterations (step {step:.2e} m < tolerance {:.1e})",
                    self.settings.tolerance
                );
                break;
            }
            if flow.is_break() {
                result.message = format!("stopped by the caller after iteration {k}");
                break;
            }
        }
        if result.status == PlanStatus::IterationLimit && result.message.is_empty() {
            let step = result.iterates.last().map(|i| i.step).unwrap_or(f64::NAN);
            result.message = format!(
                "max_iterations = {} reached; last step {step:.2e} m >= tolerance {:.1e}",
                self.settings.max_iterations, self.settings.tolerance
            );
        }
        result.solve_time = start.elapsed().as_secs_f64();
        result
    }

    /// Solves one QP of the sequence and checks its iterate.
    fn attempt(
        &self,
        qps: &mut QpSequence,
        cost: &AngularMomentumLinearization,
        rhs: &[f64],
        x: &[f64],
        k: u32,
        build_time: f64,
    ) -> Result<Attempt, String> {
        let outcome = qps.solve(cost.p(), cost.q(), &self.problem.a, rhs)?;
        if outcome.infeasible() {
            return Ok(Attempt::Infeasible { outcome });
        }
        if !outcome.solved() {
            return Ok(Attempt::Failed { outcome });
        }
        let next: Vec<f64> = x.iter().zip(&outcome.x).map(|(a, d)| a + d).collect();
        let step = max_com_step(x, &next, &self.problem.layout);
        let trajectory = self.decode(&next);
        let verification = self.verify(&trajectory);
        if !verification.passes(VERIFICATION_TOLERANCE) {
            return Ok(Attempt::Unverified { verification });
        }
        let iterate = make_iterate(
            k,
            trajectory,
            step,
            step < self.settings.tolerance,
            build_time,
            &outcome,
            verification,
        );
        Ok(Attempt::Feasible {
            next,
            iterate: Box::new(iterate),
        })
    }

    /// A failed QP after feasible iterates keeps them (anytime property) and says so;
    /// with none, the plan is a solver error.
    fn fail(&self, result: &mut PlanResult, k: u32, error: String) {
        if result.iterates.is_empty() {
            result.status = PlanStatus::SolverError;
            result.message = error;
        } else {
            result.status = PlanStatus::IterationLimit;
            result.message = format!("{error}; returning the feasible iterate {}", k - 1);
        }
    }

    fn initial_state_outside_box(&self) -> Option<String> {
        let (lo, hi) = self.plan.com_box?;
        let r = self.state.com;
        (0..3).find(|&k| r[k] < lo[k] || r[k] > hi[k]).map(|k| {
            let axis = ["x", "y", "z"][k];
            format!(
                "the initial CoM (state.com.{axis} = {}) is outside the CoM box [{}, {}]",
                r[k], lo[k], hi[k]
            )
        })
    }
}

enum Attempt {
    Feasible {
        next: Vec<f64>,
        iterate: Box<Iterate>,
    },
    Infeasible {
        outcome: QpOutcome,
    },
    Failed {
        outcome: QpOutcome,
    },
    Unverified {
        verification: VerificationReport,
    },
}

impl Attempt {
    fn is_ok(&self) -> bool {
        matches!(self, Attempt::Feasible { .. })
    }
}

fn make_iterate(
    k: u32,
    trajectory: Trajectory,
    step: f64,
    converged: bool,
    build_time: f64,
    qp: &QpOutcome,
    verification: VerificationReport,
) -> Iterate {
    Iterate {
        iteration: k,
        trajectory,
        step,
        converged,
        build_time,
        qp_time: qp.seconds,
        qp_iterations: qp.iterations,
        qp_status: format!("{:?}", qp.status),
        verification,
    }
}

fn max_com_step(a: &[f64], b: &[f64], layout: &VariableLayout) -> f64 {
    (0..layout.knots)
        .map(|j| {
            let s = layout.state(j) + COM;
            ((a[s] - b[s]).powi(2) + (a[s + 1] - b[s + 1]).powi(2) + (a[s + 2] - b[s + 2]).powi(2))
                .sqrt()
        })
        .fold(0.0, f64::max)
}

/// Plans from a plan and a state: INVALID_PLAN comes back as the error.
pub fn plan(
    plan: ContactPlan,
    state: CentroidalState,
    settings: PlannerSettings,
    on_iterate: impl FnMut(&Iterate) -> ControlFlow<()>,
) -> Result<PlanResult, PlanError> {
    let planner = Planner::new(plan, state, settings)?;
    Ok(planner.solve(on_iterate))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failing_fast_qp_is_solved_again_with_the_robust_settings() {
        let (plan, state) = crate::test_plans::jump();
        let mut planner = Planner::new(plan, state, PlannerSettings::default()).unwrap();
        // Two interior-point iterations cannot solve anything: every fast attempt fails.
        planner.qp_options.max_iterations = 2;
        let result = planner.solve(|_| ControlFlow::Continue(()));
        assert_eq!(result.status, PlanStatus::Converged, "{}", result.message);
        // Only the fallback can have run more than two iterations.
        assert!(result.iterates.iter().all(|i| i.qp_iterations > 2));
    }
}
