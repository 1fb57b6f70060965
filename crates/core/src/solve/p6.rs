//! P6 (eq. 55): the sequence of QPs with the cost linearised around the last iterate.
//! Only the cost (P, q) and, because each QP is posed in the step, the right-hand side
//! change between iterations; the constraint matrix is built once.
//!
//! Every iterate is feasible, so the sequence is anytime: a deadline (`max_solve_time`),
//! a [`StopSignal`] (a superseded plan, SIGTERM) or a failing QP ends it with the best
//! feasible iterate so far.

use super::gauss_newton::GaussNewtonOptions;
use super::infeasibility;
use super::initial_guess::{initial_iterate, iterate_from_trajectory};
use super::multipliers::ConeMultipliers;
use super::qp::{QpLimits, QpOptions, QpOutcome, QpSequence};
use super::result::{Iterate, IterationRecord, KeepIterates, PlanResult, PlanStatus, ProblemSize};
use super::stop::StopSignal;
use super::trajectory::Trajectory;
use super::verify::{verify, VerificationReport};
use crate::model::{
    CentroidalState, ContactPlan, Method, PlanError, PlannerSettings, QpSolverKind,
};
use crate::transcription::layout::{COM, L2, VEL};
use crate::transcription::VariableLayout;
use crate::transcription::{AngularMomentumLinearization, TranscribedProblem};
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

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
    /// Which iterates the result keeps with their trajectories (the answer only, by
    /// default, so memory does not grow with `max_iterations`).
    pub keep: KeepIterates,
    /// Start the sequence from this trajectory, read this many seconds later, instead of
    /// the cubic of eq. 31 (see [`Planner::warm_start`]).
    pub(crate) warm_start: Option<(Trajectory, f64)>,
    /// The previous solve's inequality multipliers, read at the warm start's offset
    /// (`gauss_newton` only; see [`Planner::warm_start_multipliers`]).
    pub(crate) warm_multipliers: Option<ConeMultipliers>,
    /// The interior point's tunables for `method: gauss_newton` (the bench varies them).
    pub gauss_newton: GaussNewtonOptions,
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
            keep: KeepIterates::Best,
            warm_start: None,
            warm_multipliers: None,
            gauss_newton: GaussNewtonOptions::default(),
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

    /// With [`Planner::warm_start`]: the interior point (`gauss_newton`) also starts
    /// from the previous solve's multipliers (`PlanResult::multipliers`), read at the
    /// same offset, and from the warm start's own slacks, kept at least
    /// `GaussNewtonOptions::warm_margin` and `warm_slack_margin` from the boundary.
    /// Rows the previous solve did not have (a contact that was not active then) start
    /// as from the cubic.
    pub fn warm_start_multipliers(&mut self, multipliers: &ConeMultipliers) {
        if !multipliers.is_empty() {
            self.warm_multipliers = Some(multipliers.clone());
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

    pub(crate) fn decode(&self, x: &[f64]) -> Trajectory {
        let p = &self.problem;
        Trajectory::decode(&self.plan, &p.schedule, &p.layout, &p.scaling, x)
    }

    /// Runs the sequence. `on_iterate` sees every feasible iterate as soon as it exists
    /// and may stop the sequence with `ControlFlow::Break`.
    pub fn solve(&self, on_iterate: impl FnMut(&Iterate) -> ControlFlow<()>) -> PlanResult {
        self.solve_with(&StopSignal::new(), on_iterate)
    }

    /// [`Planner::solve`] that also ends, within one interior-point iteration of the
    /// running QP (or one Newton step), once `stop` is raised; the answer is then the
    /// best feasible iterate (ITERATION_LIMIT), as at the `max_solve_time` deadline.
    pub fn solve_with(
        &self,
        stop: &StopSignal,
        on_iterate: impl FnMut(&Iterate) -> ControlFlow<()>,
    ) -> PlanResult {
        match self.settings.method {
            Method::Sequence => self.solve_sequence(stop, on_iterate),
            Method::GaussNewton => {
                let options = self.gauss_newton.clone();
                self.solve_gauss_newton(stop, &options, on_iterate)
            }
        }
    }

    /// The solve's start and its deadline (`max_solve_time`).
    pub(crate) fn clock(&self) -> (Instant, Option<Instant>) {
        let start = Instant::now();
        let deadline = (self.settings.max_solve_time > 0.0)
            .then(|| start + Duration::from_secs_f64(self.settings.max_solve_time));
        (start, deadline)
    }

    /// INFEASIBLE at once when the measured CoM is outside the CoM box.
    pub(crate) fn refuse_outside_box(&self, start: Instant) -> Option<PlanResult> {
        let msg = self.initial_state_outside_box()?;
        let mut result = self.empty_result();
        result.status = PlanStatus::Infeasible;
        result.message = msg;
        result.solve_time = start.elapsed().as_secs_f64();
        Some(result)
    }

    /// The first iterate: the warm start read at its offset, or the cubic of eq. 31.
    pub(crate) fn starting_iterate(&self) -> Vec<f64> {
        let problem = &self.problem;
        match &self.warm_start {
            Some((previous, offset)) => iterate_from_trajectory(
                &self.plan,
                previous,
                *offset,
                &problem.schedule,
                &problem.layout,
                &problem.scaling,
            ),
            None => initial_iterate(&self.plan, &self.state, &problem.schedule, &problem.layout),
        }
    }

    /// The objective and its linearisation (eq. 37) for this plan.
    pub(crate) fn cost(&self) -> AngularMomentumLinearization {
        let problem = &self.problem;
        AngularMomentumLinearization::new(
            &self.plan,
            &problem.schedule,
            &problem.layout,
            &problem.scaling,
            &self.settings,
        )
    }

    /// A result with nothing in it yet: ITERATION_LIMIT until something else is known.
    pub(crate) fn empty_result(&self) -> PlanResult {
        PlanResult {
            status: PlanStatus::IterationLimit,
            message: String::new(),
            best: None,
            iterates: Vec::new(),
            history: Vec::new(),
            size: self.size(),
            transcription_time: self.transcription_time,
            solve_time: 0.0,
            method: self.settings.method,
            newton_steps: 0,
            qp_count: 0,
            multipliers: None,
        }
    }

    /// The paper's P6: one QP per linearisation, each solved by `qp_solver`.
    pub(crate) fn solve_sequence(
        &self,
        stop: &StopSignal,
        mut on_iterate: impl FnMut(&Iterate) -> ControlFlow<()>,
    ) -> PlanResult {
        let (start, deadline) = self.clock();
        let mut result = self.empty_result();
        if let Some(early) = self.refuse_outside_box(start) {
            return early;
        }
        let problem = &self.problem;
        let layout = &problem.layout;
        let mut x = self.starting_iterate();
        let mut cost = self.cost();
        let mut qps = match self.settings.qp_solver {
            QpSolverKind::Clarabel => QpSequence::new(problem, self.qp_options.clone()),
        };
        let mut limits = QpLimits {
            gap_tolerance: None,
            stop: stop.clone(),
            deadline,
        };
        let mut test = ConvergenceTest::new(
            &self.settings,
            &self.plan,
            &problem.schedule,
            &self.qp_options,
        );
        test.start(cost.objective(&x));
        let mut best_objective = f64::INFINITY;
        let mut work = (0u32, 0u32);
        // Why the sequence ended early, if it did: (what, QP number).
        let mut interrupted: Option<(&str, u32)> = None;

        for k in 1..=self.settings.max_iterations {
            if let Some(what) = self.interruption(stop, deadline) {
                interrupted = Some((what, k));
                break;
            }
            let build = Instant::now();
            cost.update(&x);
            let rhs = problem.residual_rhs(&x);
            let build_time = build.elapsed().as_secs_f64();
            limits.gap_tolerance = test.qp_gap_tolerance();
            let mut attempt = self.attempt(&mut qps, &cost, &rhs, &x, &limits, &mut work);
            if let Ok(Attempt::Interrupted) = attempt {
                interrupted = Some((self.interruption(stop, deadline).unwrap_or("stop"), k));
                break;
            }
            if !attempt.as_ref().is_ok_and(Attempt::is_ok) && qps.options() != &QpOptions::robust()
            {
                // The fast settings failed on this QP: solve it again the safe way, to
                // the full tolerance, and stay safe for the rest of the sequence.
                qps.switch_to(QpOptions::robust());
                limits.gap_tolerance = None;
                attempt = self.attempt(&mut qps, &cost, &rhs, &x, &limits, &mut work);
                if let Ok(Attempt::Interrupted) = attempt {
                    interrupted = Some((self.interruption(stop, deadline).unwrap_or("stop"), k));
                    break;
                }
            }
            let (next, outcome, verification) = match attempt {
                Ok(Attempt::Feasible {
                    next,
                    outcome,
                    verification,
                }) => (next, outcome, verification),
                Ok(Attempt::Infeasible { outcome }) if k == 1 => {
                    let culprits = infeasibility::culprits(problem, &self.plan, &outcome.z);
                    result.status = PlanStatus::Infeasible;
                    result.message = infeasibility::message(&culprits);
                    break;
                }
                Ok(Attempt::Infeasible { outcome }) | Ok(Attempt::Failed { outcome }) => {
                    self.fail(
                        &mut result,
                        format!("QP {k} ended with Clarabel status {:?}", outcome.status),
                    );
                    break;
                }
                Ok(Attempt::Unverified { verification }) => {
                    let e = format!(
                        "QP {k} returned a trajectory that fails verification ({verification:?})"
                    );
                    self.fail(&mut result, e);
                    break;
                }
                Ok(Attempt::Interrupted) => unreachable!("handled above"),
                Err(e) => {
                    self.fail(&mut result, e);
                    break;
                }
            };
            let trajectory = self.decode(&next);
            let record = IterationRecord {
                iteration: k,
                cost: trajectory.angular_momentum_cost,
                objective: cost.objective(&next),
                predicted_objective: cost.model_objective(&x, &outcome.x),
                step: max_com_step(&x, &next, layout),
                momentum_step: max_momentum_step(&x, &next, layout, self.plan.mass),
                proximal_factor: cost.proximal_factor(),
                qp_tolerance: limits.gap_tolerance.unwrap_or(qps.options().tol_gap),
                build_time,
                qp_time: outcome.seconds,
                qp_iterations: outcome.iterations,
            };
            let verdict = test.judge(&record);
            cost.set_proximal_factor(test.proximal_factor());
            let iterate = Iterate {
                iteration: k,
                trajectory,
                step: record.step,
                converged: verdict.is_some(),
                build_time,
                qp_time: outcome.seconds,
                qp_iterations: outcome.iterations,
                qp_status: format!("{:?}", outcome.status),
                verification,
            };
            x = next;
            let flow = on_iterate(&iterate);
            result.history.push(record);
            let better = verdict.is_some() || record.objective < best_objective;
            if better {
                best_objective = record.objective;
            }
            match (self.keep, better) {
                (KeepIterates::All, true) => {
                    result.best = Some(iterate.clone());
                    result.iterates.push(iterate);
                }
                (KeepIterates::All, false) => result.iterates.push(iterate),
                (KeepIterates::Best, true) => result.best = Some(iterate),
                (KeepIterates::Best, false) => {}
            }
            if let Some(why) = verdict {
                result.status = PlanStatus::Converged;
                result.message = format!("converged in {k} iterations ({why})");
                break;
            }
            if flow.is_break() {
                result.message = format!(
                    "stopped by the caller after iteration {k}{}",
                    self.best_note(&result)
                );
                break;
            }
        }
        if let Some((what, k)) = interrupted {
            let done = k - 1;
            let reason = match what {
                "deadline" => format!(
                    "max_solve_time = {} s reached during QP {k}",
                    self.settings.max_solve_time
                ),
                _ => format!("stopped during QP {k}"),
            };
            if result.best.is_some() {
                result.status = PlanStatus::IterationLimit;
                result.message = format!("{reason}{}", self.best_note(&result));
            } else {
                result.status = PlanStatus::SolverError;
                result.message =
                    format!("{reason}, before any feasible iterate ({done} QPs finished)");
            }
        }
        if result.status == PlanStatus::IterationLimit && result.message.is_empty() {
            result.message = format!(
                "max_iterations = {} reached; {}{}",
                self.settings.max_iterations,
                test.describe_last(),
                self.best_note(&result)
            );
        }
        (result.newton_steps, result.qp_count) = work;
        result.solve_time = start.elapsed().as_secs_f64();
        result
    }

    /// "; returning the best feasible iterate k (cost c)" for an unconverged answer.
    pub(crate) fn best_note(&self, result: &PlanResult) -> String {
        match result.best() {
            Some(b) => format!(
                "; returning the best feasible iterate {} (angular_momentum_cost {:.6e})",
                b.iteration, b.trajectory.angular_momentum_cost
            ),
            None => String::new(),
        }
    }

    /// Whether the caller's stop or the deadline ends the sequence now.
    pub(crate) fn interruption(
        &self,
        stop: &StopSignal,
        deadline: Option<Instant>,
    ) -> Option<&'static str> {
        if stop.is_stopped() {
            Some("stop")
        } else if deadline.is_some_and(|d| Instant::now() >= d) {
            Some("deadline")
        } else {
            None
        }
    }

    /// Solves one QP of the sequence and checks its iterate.
    fn attempt(
        &self,
        qps: &mut QpSequence,
        cost: &AngularMomentumLinearization,
        rhs: &[f64],
        x: &[f64],
        limits: &QpLimits,
        work: &mut (u32, u32),
    ) -> Result<Attempt, String> {
        let outcome = qps.solve_within(cost.p(), cost.q(), &self.problem.a, rhs, limits)?;
        // (KKT factorisations, QPs): every interior-point iteration of every QP solved.
        work.0 += outcome.iterations;
        work.1 += 1;
        if outcome.interrupted() {
            return Ok(Attempt::Interrupted);
        }
        if outcome.infeasible() {
            return Ok(Attempt::Infeasible { outcome });
        }
        if !outcome.solved() {
            return Ok(Attempt::Failed { outcome });
        }
        let next: Vec<f64> = x.iter().zip(&outcome.x).map(|(a, d)| a + d).collect();
        let verification = self.verify(&self.decode(&next));
        if !verification.passes(VERIFICATION_TOLERANCE) {
            return Ok(Attempt::Unverified { verification });
        }
        Ok(Attempt::Feasible {
            next,
            outcome,
            verification,
        })
    }

    /// A failed QP after feasible iterates keeps the best of them (anytime property) and
    /// says so; with none, the plan is a solver error.
    pub(crate) fn fail(&self, result: &mut PlanResult, error: String) {
        if result.best.is_none() {
            result.status = PlanStatus::SolverError;
            result.message = error;
        } else {
            result.status = PlanStatus::IterationLimit;
            result.message = format!("{error}{}", self.best_note(result));
        }
    }

    pub(crate) fn initial_state_outside_box(&self) -> Option<String> {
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
        outcome: QpOutcome,
        verification: VerificationReport,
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
    /// The stop signal or the deadline ended the QP.
    Interrupted,
}

impl Attempt {
    fn is_ok(&self) -> bool {
        matches!(self, Attempt::Feasible { .. })
    }
}

/// The proximal weights of the second QP, in multiples of alpha_1, alpha_2 (the first
/// runs at the settings' weights, 1x): the first QP's answer, from the cubic of eq. 31,
/// is still far from the optimum, where the linearisation of r x rdot is poor, so the
/// next steps are held back; the factor then follows the model's agreement with the
/// true objective, as a trust region's radius does (`ConvergenceTest::judge`). Measured
/// on the shipped and test scenarios (README, "Convergence"): 100 against 1 (the SI
/// weights throughout) takes 1 to 4 fewer QPs on the plans whose optimum has L = 0, where
/// weak proximal terms let the QP noise in their flat directions through, and the same
/// number where L != 0; giving the 100x to the first QP instead measured worse.
const INITIAL_PROXIMAL_FACTOR: f64 = 100.0;
/// Agreement ratio (actual / predicted decrease of the objective) below which the step
/// went too far: the factor grows by `PROXIMAL_GROWTH`.
const POOR_AGREEMENT: f64 = 0.25;
const PROXIMAL_GROWTH: f64 = 10.0;
/// Above this the model is trusted further: the factor shrinks by `PROXIMAL_SHRINK`,
/// down to 1 (the settings' weights; never weaker).
const GOOD_AGREEMENT: f64 = 0.75;
const PROXIMAL_SHRINK: f64 = 3.0;
/// Relative changes below this are QP noise, not progress: the sequence has stalled and
/// the factor grows, which quenches the noise in flat directions so the step shrinks.
const STALL: f64 = 1e-7;
/// The objective-change half of the momentum test is relative to the objective.
const OBJECTIVE_CHANGE: f64 = 1e-5;
/// Converts the tolerance (m) into angular momentum per unit mass (m^2/s): a CoM step of
/// `tolerance` across a velocity of this speed changes L / m by `tolerance` x this.
const REFERENCE_SPEED: f64 = 1.0;

/// The stopping rule (docs/settings.md, "Stopping rule") and the trust-region control of the
/// proximal weights. Converged at iteration k+1 when either
///
/// - the step test: max_j |R_k+1,j - R_k,j| < tolerance; or
/// - the momentum test, which noise in the QP's flat directions (redistributed wrenches,
///   CoM moves that leave L unchanged) cannot defeat: every knot's angular momentum
///   changed by less than `m tolerance REFERENCE_SPEED` (what a CoM step of the
///   tolerance changes it by at 1 m/s), and the objective by less than
///   `OBJECTIVE_CHANGE J + J_floor`, with `J_floor = T (m tolerance REFERENCE_SPEED)^2`
///   the cost of that momentum held over the whole plan.
///
/// The step test alone is fooled where the QP's minimiser is not unique: its solutions
/// move by millimetres from one QP to the next in directions that change neither L nor
/// the cost (measured on the capture: steps of 2e-4 to 8e-4 m for ten iterations while
/// L changes by 1e-5 kg m^2/s and the cost by 1e-7 relative).
struct ConvergenceTest {
    tolerance: f64,
    mass: f64,
    /// The objective of the current iterate X_k.
    objective: f64,
    floor: f64,
    factor: f64,
    last: Option<IterationRecord>,
    /// The gap tolerance of the next QP, where early QPs are solved loosely.
    gap: Option<f64>,
    final_gap: f64,
}

impl ConvergenceTest {
    fn new(
        settings: &PlannerSettings,
        plan: &ContactPlan,
        schedule: &crate::transcription::Schedule,
        qp: &QpOptions,
    ) -> Self {
        let duration = schedule.times.last().copied().unwrap_or(0.0);
        ConvergenceTest {
            tolerance: settings.tolerance,
            mass: plan.mass,
            objective: f64::INFINITY,
            floor: duration * (plan.mass * settings.tolerance * REFERENCE_SPEED).powi(2),
            factor: INITIAL_PROXIMAL_FACTOR,
            last: None,
            gap: qp.early_gap_tolerance.filter(|&g| g > qp.tol_gap),
            final_gap: qp.tol_gap,
        }
    }

    /// The objective of the starting iterate (the cubic or the warm start).
    fn start(&mut self, objective: f64) {
        self.objective = objective;
    }

    fn proximal_factor(&self) -> f64 {
        self.factor
    }

    /// The gap tolerance of the next QP; `None` = the solver's settings.
    fn qp_gap_tolerance(&self) -> Option<f64> {
        self.gap
    }

    /// Some(reason) when `record` is converged; adapts the proximal factor for the next QP.
    fn judge(&mut self, record: &IterationRecord) -> Option<String> {
        let actual = self.objective - record.objective;
        let predicted = self.objective - record.predicted_objective;
        let noise = STALL * (record.objective + self.floor);
        // The first QP starts from the initial guess, which is not feasible: its
        // objective is no reference.
        if record.iteration > 1 {
            if actual.abs() <= noise && predicted.abs() <= noise {
                self.factor *= PROXIMAL_GROWTH;
            } else if predicted > 0.0 {
                let agreement = actual / predicted;
                if agreement < POOR_AGREEMENT {
                    self.factor *= PROXIMAL_GROWTH;
                } else if agreement > GOOD_AGREEMENT {
                    self.factor = (self.factor / PROXIMAL_SHRINK).max(1.0);
                }
            }
        }
        if let Some(g) = self.gap.as_mut() {
            *g = (*g * 0.01).max(self.final_gap);
        }
        let change = actual.abs();
        self.objective = record.objective;
        self.last = Some(*record);
        let momentum_tolerance = self.mass * self.tolerance * REFERENCE_SPEED;
        let objective_tolerance = OBJECTIVE_CHANGE * record.objective + self.floor;
        if record.step < self.tolerance {
            Some(format!(
                "step {:.2e} m < tolerance {:.1e}",
                record.step, self.tolerance
            ))
        } else if record.momentum_step < momentum_tolerance && change < objective_tolerance {
            Some(format!(
                "step {:.2e} m, but the angular momentum changed by {:.2e} < {:.1e} kg m^2/s and the objective by {:.2e} < {:.1e}",
                record.step, record.momentum_step, momentum_tolerance, change, objective_tolerance
            ))
        } else {
            None
        }
    }

    fn describe_last(&self) -> String {
        match &self.last {
            Some(r) => format!(
                "last step {:.2e} m >= tolerance {:.1e}, angular momentum change {:.2e} kg m^2/s",
                r.step, self.tolerance, r.momentum_step
            ),
            None => "no feasible iterate".into(),
        }
    }
}

/// max over knots of |R_b - R_a| (m).
pub(crate) fn max_com_step(a: &[f64], b: &[f64], layout: &VariableLayout) -> f64 {
    (0..layout.knots)
        .map(|j| {
            let s = layout.state(j) + COM;
            ((a[s] - b[s]).powi(2) + (a[s + 1] - b[s + 1]).powi(2) + (a[s + 2] - b[s + 2]).powi(2))
                .sqrt()
        })
        .fold(0.0, f64::max)
}

/// max over knots of |L_b - L_a| in kg m^2/s, with L = m (l - r x rdot) exactly.
pub(crate) fn max_momentum_step(a: &[f64], b: &[f64], layout: &VariableLayout, mass: f64) -> f64 {
    let momentum = |x: &[f64], s: usize| {
        let v = |i: usize| nalgebra::Vector3::new(x[i], x[i + 1], x[i + 2]);
        v(s + L2) - v(s + COM).cross(&v(s + VEL))
    };
    (0..layout.knots)
        .map(|j| {
            let s = layout.state(j);
            (momentum(b, s) - momentum(a, s)).norm() * mass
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

    fn sequence() -> PlannerSettings {
        PlannerSettings {
            method: crate::model::Method::Sequence,
            ..PlannerSettings::default()
        }
    }

    #[test]
    fn a_failing_fast_qp_is_solved_again_with_the_robust_settings() {
        let (plan, state) = crate::test_plans::jump();
        let mut planner = Planner::new(plan, state, sequence()).unwrap();
        // Two interior-point iterations cannot solve anything: every fast attempt fails.
        planner.qp_options.max_iterations = 2;
        let result = planner.solve(|_| ControlFlow::Continue(()));
        assert_eq!(result.status, PlanStatus::Converged, "{}", result.message);
        // Only the fallback can have run more than two iterations.
        assert!(result.history.iter().all(|i| i.qp_iterations > 2));
    }

    /// The stop is polled by Clarabel's callback: a signal that turns true at its Nth poll
    /// ends the sequence inside a QP, with the best earlier iterate as the answer.
    #[test]
    fn a_stop_raised_inside_a_qp_ends_it_and_keeps_the_best_iterate() {
        use std::sync::atomic::{AtomicU32, Ordering};
        use std::sync::Arc;
        let (plan, state) = crate::test_plans::jump();
        let planner = Planner::new(plan, state, sequence()).unwrap();
        let full = planner.solve(|_| ControlFlow::Continue(()));
        assert_eq!(full.status, PlanStatus::Converged, "{}", full.message);
        let first_qp = full.history[0].qp_iterations;
        // Polls: one before QP 1, one per interior-point iteration of QP 1 (and perhaps
        // one more before Clarabel's own termination test), one before QP 2, then QP 2's.
        let polls = Arc::new(AtomicU32::new(0));
        let counter = Arc::clone(&polls);
        let limit = first_qp + 5;
        let stop = StopSignal::when(move || counter.fetch_add(1, Ordering::SeqCst) >= limit);
        let mut seen = Vec::new();
        let result = planner.solve_with(&stop, |it| {
            seen.push(it.iteration);
            ControlFlow::Continue(())
        });
        assert_eq!(
            result.status,
            PlanStatus::IterationLimit,
            "{}",
            result.message
        );
        assert!(
            result.message.contains("stopped during QP 2"),
            "{}",
            result.message
        );
        assert_eq!(seen, vec![1]);
        let best = result.best().expect("iterate 1 is kept");
        assert_eq!(best.iteration, 1);
        assert!(best.verification.passes(VERIFICATION_TOLERANCE));
        // It stopped within QP 2, not after it: far fewer polls than a full second QP.
        let used = polls.load(Ordering::SeqCst);
        assert!(used <= limit + 2, "{used} polls for a stop at {limit}");
    }

    #[test]
    fn a_deadline_before_any_iterate_is_a_solver_error_that_says_so() {
        let (plan, state) = crate::test_plans::jump();
        let settings = PlannerSettings {
            max_solve_time: 1e-9,
            ..PlannerSettings::default()
        };
        let planner = Planner::new(plan, state, settings).unwrap();
        let result = planner.solve(|_| ControlFlow::Continue(()));
        assert_eq!(result.status, PlanStatus::SolverError, "{}", result.message);
        assert!(
            result.message.contains("max_solve_time"),
            "{}",
            result.message
        );
        assert!(result.best().is_none());
    }

    #[test]
    fn only_the_answer_is_kept_unless_all_iterates_are_asked_for() {
        let (plan, state) = crate::test_plans::jump();
        let mut planner = Planner::new(plan, state, PlannerSettings::default()).unwrap();
        let best_only = planner.solve(|_| ControlFlow::Continue(()));
        assert!(best_only.iterates.is_empty());
        assert!(best_only.history.len() > 1);
        planner.keep = KeepIterates::All;
        let all = planner.solve(|_| ControlFlow::Continue(()));
        assert_eq!(all.iterates.len(), all.history.len());
        let (a, b) = (best_only.best().unwrap(), all.best().unwrap());
        assert_eq!(a.iteration, b.iteration);
        assert_eq!(a.trajectory.com, b.trajectory.com);
    }
}
