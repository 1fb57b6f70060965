//! P6 in one interior-point run (`method: gauss_newton`): a primal-dual interior point on
//! the true problem
//! ```text
//! min  sum_j T_j |L2_j - m r_j x rdot_j|^2 + alpha_4, alpha_5 terms      (eqs. 30, 55)
//! s.t. dynamics, boundary conditions (equalities), cones and CoM box (inequalities)
//! ```
//! whose constraints are linear and whose objective is a nonlinear least squares. Its
//! Gauss-Newton Hessian is exactly the paper's linearisation of r x rdot (eq. 37) taken at
//! the current primal iterate, so each Newton step solves the KKT system of the QP that
//! the sequence would solve around that iterate, but only once, not to 1e-10: the
//! linearisation is refreshed at every step. The Hessian is positive semidefinite (a sum
//! of J'J and the quadratic alpha terms), so no inertia correction is needed; the
//! proximal weights alpha_1, alpha_2 centred at the current iterate damp the step as
//! Levenberg-Marquardt does and vanish at convergence (their gradient is zero there).
//!
//! Mehrotra's predictor-corrector, one factorisation of the condensed KKT (`kkt.rs`) per
//! Newton step, from the (infeasible) cubic Hermite start of eq. 31 or a warm start.
//! The linear constraints make feasibility simple: a primal step of length alpha scales
//! the equality and inequality residuals by (1 - alpha), so after the first full primal
//! step the equalities hold exactly and every later step keeps them, with the slacks (the
//! cone rows' margins) strictly positive. From then on every iterate is dynamically
//! feasible, verified and handed out (the anytime property of the paper, every Newton
//! step instead of every QP).
//!
//! Stopping rule (README, "The Gauss-Newton interior point"; the `tolerance` setting):
//! converged when the primal iterate is feasible, the complementarity gap s'z is below
//! `GAP_TOLERANCE` of the objective plus `GAP_FLOOR` of the floor
//! `T (tolerance x REFERENCE_SPEED)^2` the sequence's momentum test uses, and one of:
//! the dual residual (the gradient of the Lagrangian) below `DUAL_TOLERANCE` relative
//! to its terms; the Newton step moving no CoM knot by more than `tolerance` (m); the
//! sequence's momentum test on the Newton step or on the step just taken.

use super::kkt::{CondensedKkt, KktStats, NewtonSystem};
use super::multipliers::{inequality_labels, ConeMultipliers};
use super::p6::{max_com_step, max_momentum_step, Planner, VERIFICATION_TOLERANCE};
use super::result::{Iterate, IterationRecord, KeepIterates, PlanResult, PlanStatus};
use super::riccati::RiccatiKkt;
use super::stop::StopSignal;
use crate::transcription::layout::{COM, L2, VEL};
use crate::transcription::VariableLayout;
use std::ops::ControlFlow;
use std::time::Instant;

pub use crate::model::settings::NEWTON_STEPS_PER_ITERATION;
/// Largest equality or inequality residual (scaled units) of a feasible iterate, the
/// first one handed out included. The residual shrinks by (1 - alpha) per step, so a
/// tight bound costs little: 1e-10 instead of 1e-8 changes no cold solve's Newton steps
/// on the shipped scenarios and adds at most one to a warm replan
/// (`examples/gn_trace.rs`, `WARM=0.3`), while 1e-8 let a replan's knot 0 sit 5e-8
/// kg m^2/s off the measured momentum (scaled per unit mass, times 50 kg).
const PRIMAL_TOLERANCE: f64 = 1e-10;
/// s'z below this fraction of (objective + floor).
const GAP_TOLERANCE: f64 = 1e-7;
/// ... plus this fraction of the floor: the objective's uncertainty the complementarity
/// leaves is then a tenth of what the stopping rule treats as noise.
const GAP_FLOOR: f64 = 0.1;
/// The dual residual relative to the largest of its terms.
const DUAL_TOLERANCE: f64 = 1e-6;
/// See `p6::OBJECTIVE_CHANGE`: the objective change below this fraction of the
/// objective (plus the floor) is no progress.
const OBJECTIVE_CHANGE: f64 = 1e-5;
/// The settled test (stopping rule) only counts steps at least this long.
const SETTLED_STEP: f64 = 0.9;
/// See `p6::REFERENCE_SPEED`: the tolerance (m) times this speed is the momentum (per
/// unit mass) the stopping rules treat as noise.
const REFERENCE_SPEED: f64 = 1.0;
/// The step goes at most this fraction of the way to the boundary of the slacks and the
/// multipliers.
const STEP_TO_BOUNDARY: f64 = 0.995;

/// See `GaussNewtonOptions::warm_margin`.
const WARM_MARGIN: f64 = 1e-6;
/// See `GaussNewtonOptions::warm_slack_margin`.
const WARM_SLACK_MARGIN: f64 = 3e-5;

/// Tunables of the interior point, exposed for the bench.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussNewtonOptions {
    pub step_to_boundary: f64,
    /// Factor on alpha_1, alpha_2 (the Levenberg-Marquardt damping).
    pub damping: f64,
    pub gap_tolerance: f64,
    pub dual_tolerance: f64,
    /// Initial slack and multiplier scale.
    pub initial_slack: f64,
    pub initial_multiplier: f64,
    /// Print one line per Newton step on stderr.
    pub trace: bool,
    pub linear_solver: LinearSolver,
    /// The Riccati solve's refinement: steps at most per solve, and conjugate gradients
    /// (true) or stationary refinement (`RiccatiKkt::solve_refined`). Stationary by
    /// default, by measurement: with 4 steps per solve, conjugate gradients (the more
    /// exact Newton step) take 21 instead of 25 Newton steps on the vertical wall run but
    /// 62 instead of 27 on the wall run and 106 instead of 39 on the double wall run,
    /// whose flat optima (L near 0) the exact step crosses in short steps cut by the
    /// cones' boundary (`examples/gn_trace.rs`, `CG=1`).
    pub refinement_steps: usize,
    pub conjugate_gradient: bool,
    /// Stationary refinement's relaxation (`RiccatiKkt::relaxation`; the last step
    /// of a solve is plain). 1.8 with 3 steps by measurement (`scripts/gn-variants.sh`
    /// at time steps 0.016, 0.02, 0.025 and at 0.01, 0.03, 0.04: 48 plans): 1062
    /// Newton steps and a lower geometric-mean objective (2.52e-2 and 2.49e-2 against
    /// 2.60e-2 and 2.56e-2), against 1097 for plain refinement with 4 steps, with 8
    /// instead of 10 sweeps per Newton step. Plain refinement with 3 steps took 1058
    /// and higher objectives (2.70e-2, 2.73e-2); 1.8 with 4 steps 1005, 1.9 with 3
    /// steps 1039. On the L = 0 plans a count moves by chance (their endgame), so the
    /// sums, not single plans, decide.
    pub relaxation: f64,
    /// Stationary refinement's residuals from the cross-knot pairs alone
    /// (`RiccatiKkt::coupling_residual`).
    pub coupling_residual: bool,
    /// A warm start's slacks and multipliers (`Planner::warm_start_multipliers`) are
    /// kept at least this far from 0 (scaled units), so that the first steps, which
    /// absorb the new initial state, are not cut short by the boundary.
    pub warm_margin: f64,
    /// The same for a warm start's slacks (the cone rows' margins at the previous
    /// trajectory), kept apart from the multipliers' bound: a replan's first step
    /// moves the state to the measured one, and a slack at 1e-6 cuts it short while a
    /// multiplier raised that far starts the rows it should not have active as active.
    /// Measured (`examples/gn_trace.rs WARM=0.3`, the shipped scenarios at three time
    /// steps, Newton steps summed over PERTURB 0.1 / 1 / 3): 216 / 239 / 298 with both at
    /// 1e-6, 224 / 238 / 307 with both at 1e-5, 203 / 227 / 266 with the slacks at 3e-5;
    /// the node's closed loop (replans 1 us apart from slightly different states)
    /// 8.1 -> 7.0 steps per replan.
    pub warm_slack_margin: f64,
}

/// How the Newton system is factorised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinearSolver {
    /// Stage-wise Riccati recursion (`riccati.rs`): stable, linear in the knots.
    Riccati,
    /// Clarabel's QDLDL on the condensed KKT (`kkt.rs`): general, for comparison.
    SparseLdl,
}

impl Default for GaussNewtonOptions {
    fn default() -> Self {
        GaussNewtonOptions {
            step_to_boundary: STEP_TO_BOUNDARY,
            damping: 1.0,
            gap_tolerance: GAP_TOLERANCE,
            dual_tolerance: DUAL_TOLERANCE,
            initial_slack: 1.0,
            initial_multiplier: 1e-2,
            trace: false,
            linear_solver: LinearSolver::Riccati,
            refinement_steps: 3,
            conjugate_gradient: false,
            relaxation: 1.8,
            coupling_residual: true,
            warm_margin: WARM_MARGIN,
            warm_slack_margin: WARM_SLACK_MARGIN,
        }
    }
}

/// The largest alpha in (0, 1] with v + alpha dv >= 0 (before the fraction to the
/// boundary).
fn max_step(v: &[f64], dv: &[f64]) -> f64 {
    let mut alpha = 1.0f64;
    for (&vi, &di) in v.iter().zip(dv) {
        if di < 0.0 {
            alpha = alpha.min(-vi / di);
        }
    }
    alpha
}

fn norm_inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// The primal-dual iterate and its residuals.
struct State {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    s: Vec<f64>,
}

impl Planner {
    /// P6 by the Gauss-Newton interior point (module docs). Same contract as
    /// [`Planner::solve_with`]: every iterate handed to `on_iterate` is feasible and
    /// verified; a stop or the deadline returns the best of them.
    pub(crate) fn solve_gauss_newton(
        &self,
        stop: &StopSignal,
        options: &GaussNewtonOptions,
        mut on_iterate: impl FnMut(&Iterate) -> ControlFlow<()>,
    ) -> PlanResult {
        let (start, deadline) = self.clock();
        let mut result = self.empty_result();
        if let Some(early) = self.refuse_outside_box(start) {
            return early;
        }
        let problem = &self.problem;
        let layout = &problem.layout;
        let (n, n_eq, m) = (problem.n_vars(), problem.n_eq, problem.n_ineq);
        let a = &problem.a;
        let b = &problem.b;

        let mut cost = self.cost();
        cost.set_proximal_factor(options.damping);
        let x0 = self.starting_iterate();
        let system: Result<Box<dyn NewtonSystem>, String> = match options.linear_solver {
            LinearSolver::Riccati => RiccatiKkt::new(problem, &self.plan, cost.p()).map(|mut k| {
                k.max_refinement_steps = options.refinement_steps;
                k.conjugate_gradient = options.conjugate_gradient;
                k.coupling_residual = options.coupling_residual;
                k.relaxation = options.relaxation;
                Box::new(k) as Box<dyn NewtonSystem>
            }),
            LinearSolver::SparseLdl => {
                CondensedKkt::new(cost.p(), a, n_eq).map(|k| Box::new(k) as Box<dyn NewtonSystem>)
            }
        };
        let mut kkt = match system {
            Ok(k) => k,
            Err(e) => {
                self.fail(&mut result, e);
                result.solve_time = start.elapsed().as_secs_f64();
                return result;
            }
        };

        // Slacks at the start's margins, raised to `initial_slack` where it is closer to
        // (or beyond) the boundary; multipliers uniform. A warm start with multipliers
        // keeps its margins and the previous multipliers instead, at least
        // `warm_slack_margin` and `warm_margin`, on the rows it has multipliers for.
        let labels = inequality_labels(problem);
        let products = ConstraintProducts::new(a, n_eq);
        let mut ax = vec![0.0; n_eq + m];
        products.all(&x0, &mut ax);
        let ax0 = &ax;
        let warm = match (&self.warm_multipliers, &self.warm_start) {
            (Some(z), Some((_, offset))) => Some((z, *offset)),
            _ => None,
        };
        let times = &problem.schedule.times;
        let mut s0 = Vec::with_capacity(m);
        let mut z0 = Vec::with_capacity(m);
        for (i, label) in labels.iter().enumerate() {
            let margin = b[n_eq + i] - ax0[n_eq + i];
            let previous = warm.and_then(|(z, offset)| {
                times.get(label.knot).and_then(|&t| z.at(label, t + offset))
            });
            match previous {
                Some(zi) if zi.is_finite() => {
                    s0.push(margin.max(options.warm_slack_margin));
                    z0.push(zi.max(options.warm_margin));
                }
                _ => {
                    s0.push(margin.max(options.initial_slack));
                    z0.push(options.initial_multiplier);
                }
            }
        }
        let mut it = State {
            x: x0,
            y: vec![0.0; n_eq],
            z: z0,
            s: s0,
        };

        let duration = problem.schedule.times.last().copied().unwrap_or(0.0);
        // The sequence's objective floor in the interior point's units (the SI objective
        // divided by m^2): T (tolerance x speed)^2.
        let floor = duration * (self.settings.tolerance * REFERENCE_SPEED).powi(2);
        let max_steps = self.settings.iterate_limit();
        let mut objective_scale = None;
        let mut previous_feasible: Option<Vec<f64>> = None;
        let mut previous_objective = f64::INFINITY;
        // (objective change, largest momentum change per unit mass, primal step length)
        // of the last step between two feasible iterates.
        let mut last_change: Option<(f64, f64, f64)> = None;
        let mut interrupted: Option<&str> = None;
        let mut last_summary = String::from("no Newton step taken");

        // Work vectors.
        let mut rhs = vec![0.0; n + n_eq];
        let mut w = vec![0.0; m];
        let mut dz = vec![0.0; m];
        let mut ds = vec![0.0; m];
        let mut corr = vec![0.0; m];
        let (mut r_eq, mut r_in) = (vec![0.0; n_eq], vec![0.0; m]);
        let (mut aty, mut atz, mut r_d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut work = DirectionWork {
            t: vec![0.0; m],
            at: vec![0.0; n],
            adx: vec![0.0; m],
        };

        for k in 1..=max_steps {
            if let Some(what) = self.interruption(stop, deadline) {
                interrupted = Some(what);
                break;
            }
            let step_start = Instant::now();
            cost.update(&it.x);
            let c = *objective_scale.get_or_insert_with(|| {
                let largest = cost
                    .p()
                    .nzval
                    .iter()
                    .chain(cost.q())
                    .fold(0.0f64, |m, v| m.max(v.abs()));
                1.0 / largest.max(1.0)
            });
            // Residuals of the true problem at the current iterate.
            products.all(&it.x, &mut ax);
            for i in 0..n_eq {
                r_eq[i] = ax[i] - b[i];
            }
            for i in 0..m {
                r_in[i] = ax[n_eq + i] + it.s[i] - b[n_eq + i];
            }
            products.transpose_equalities(&it.y, &mut aty);
            products.transpose_inequalities(&it.z, &mut atz);
            let q = cost.q();
            for i in 0..n {
                r_d[i] = c * q[i] + aty[i] + atz[i];
            }
            let gap: f64 = it.s.iter().zip(&it.z).map(|(s, z)| s * z).sum();
            let mu = gap / m.max(1) as f64;
            let primal = norm_inf(&r_eq).max(norm_inf(&r_in));
            let dual = norm_inf(&r_d);
            let dual_scale = norm_inf(q)
                .mul_add(c, 0.0)
                .max(norm_inf(&aty))
                .max(norm_inf(&atz));
            let objective = cost.objective(&it.x) / (self.plan.mass * self.plan.mass);

            // The Newton system.
            for ((wi, zi), si) in w.iter_mut().zip(&it.z).zip(&it.s) {
                *wi = zi / si;
            }
            if let Err(e) = kkt.factor(&cost.p().nzval, c, &w) {
                self.fail(&mut result, format!("Newton step {k}: {e}"));
                break;
            }
            // Predictor: r_c = -s z.
            for ((ci, zi), si) in corr.iter_mut().zip(&it.z).zip(&it.s) {
                *ci = -si * zi;
            }
            newton_direction(
                kkt.as_mut(),
                &products,
                n,
                n_eq,
                &r_d,
                &r_eq,
                &r_in,
                &it,
                &w,
                &corr,
                Direction::Predictor,
                &mut work,
                &mut rhs,
                &mut dz,
                &mut ds,
            );
            let alpha_p = max_step(&it.s, &ds);
            let alpha_d = max_step(&it.z, &dz);
            let mu_aff: f64 = (0..m)
                .map(|i| (it.s[i] + alpha_p * ds[i]) * (it.z[i] + alpha_d * dz[i]))
                .sum::<f64>()
                / m.max(1) as f64;
            let sigma = if mu > 0.0 {
                (mu_aff / mu).powi(3).min(1.0)
            } else {
                0.0
            };
            // Corrector: r_c = sigma mu - s z - ds_aff dz_aff.
            for (i, ci) in corr.iter_mut().enumerate() {
                *ci = sigma * mu - it.s[i] * it.z[i] - ds[i] * dz[i];
            }
            newton_direction(
                kkt.as_mut(),
                &products,
                n,
                n_eq,
                &r_d,
                &r_eq,
                &r_in,
                &it,
                &w,
                &corr,
                Direction::Corrector,
                &mut work,
                &mut rhs,
                &mut dz,
                &mut ds,
            );
            let (dx, dy) = rhs.split_at(n);
            let newton_com_step = max_com_of_step(dx, layout);
            // What the full Newton step changes: the momentum per unit mass (linearised,
            // eq. 37) at every knot, and the objective in the Gauss-Newton model.
            let momentum_step = max_linearized_momentum_step(&it.x, dx, layout);
            let predicted_change = {
                let p = cost.p();
                let mut quad = 0.0;
                for col in 0..p.n {
                    for kk in p.colptr[col]..p.colptr[col + 1] {
                        let row = p.rowval[kk];
                        let v = p.nzval[kk] * dx[row] * dx[col];
                        quad += if row == col { 0.5 * v } else { v };
                    }
                }
                q.iter().zip(dx).map(|(a, b)| a * b).sum::<f64>() + quad
            };

            // Converged at the current iterate?
            let feasible_now = primal <= PRIMAL_TOLERANCE;
            let gap_ok = gap <= c * (options.gap_tolerance * objective + GAP_FLOOR * floor);
            let dual_ok = dual <= options.dual_tolerance * dual_scale.max(1e-300);
            let step_ok = newton_com_step < self.settings.tolerance;
            // The sequence's momentum test on the Newton step: in flat directions (the
            // L = 0 plans, redistributed wrenches) the step can stay large while neither
            // L nor the objective changes.
            let flat_ok = momentum_step < self.settings.tolerance * REFERENCE_SPEED
                && predicted_change.abs() < OBJECTIVE_CHANGE * objective + floor;
            // ... or on the step just taken, as the sequence tests it between its QPs:
            // the momentum and the objective changed by less than the same bounds, over
            // a step that was not cut short by the boundary.
            let settled = last_change.is_some_and(|(objective_change, momentum_change, alpha)| {
                alpha >= SETTLED_STEP
                    && momentum_change < self.settings.tolerance * REFERENCE_SPEED
                    && objective_change.abs() < OBJECTIVE_CHANGE * objective + floor
            });
            if options.trace {
                eprintln!(
                    "gn {k:>3}  obj {objective:>12.5e}  primal {primal:>8.1e}  dual {dual:>8.1e} ({:>8.1e})  mu {mu:>8.1e}  sigma {sigma:>7.1e}  com step {newton_com_step:>8.1e}",
                    dual / dual_scale.max(1e-300)
                );
                eprintln!(
                    "       Newton step: momentum {momentum_step:.1e} m^2/s, objective {predicted_change:.1e} (floor {:.1e}); refinement steps so far {}",
                    OBJECTIVE_CHANGE * objective + floor,
                    kkt.stats().refinement_steps
                );
            }
            if feasible_now
                && gap_ok
                && (dual_ok || step_ok || flat_ok || settled)
                && previous_feasible.is_some()
            {
                result.status = PlanStatus::Converged;
                result.message = format!(
                    "converged after {} Newton steps (feasible, gap {gap:.1e}; dual residual {:.1e} relative, Newton step: CoM {newton_com_step:.1e} m, momentum {:.1e} kg m^2/s, objective {:.1e})",
                    k - 1,
                    dual / dual_scale.max(1e-300),
                    momentum_step * self.plan.mass,
                    predicted_change * self.plan.mass * self.plan.mass,
                );
                if let Some(best) = result.best.as_mut() {
                    best.converged = true;
                }
                if let Some(last) = result.iterates.last_mut() {
                    last.converged = true;
                }
                break;
            }

            let alpha_p = (options.step_to_boundary * max_step(&it.s, &ds)).min(1.0);
            let alpha_d = (options.step_to_boundary * max_step(&it.z, &dz)).min(1.0);
            if options.trace {
                eprintln!("       alpha primal {alpha_p:.3e} dual {alpha_d:.3e}");
            }
            for (xi, d) in it.x.iter_mut().zip(dx) {
                *xi += alpha_p * d;
            }
            for (si, d) in it.s.iter_mut().zip(&ds) {
                *si += alpha_p * d;
            }
            for (zi, d) in it.z.iter_mut().zip(&dz) {
                *zi += alpha_d * d;
            }
            for (yi, d) in it.y.iter_mut().zip(dy) {
                *yi += alpha_d * d;
            }
            let step_time = step_start.elapsed().as_secs_f64();
            last_summary = format!(
                "Newton step {k}: primal residual {primal:.1e}, gap {gap:.1e}, dual residual {:.1e} relative",
                dual / dual_scale.max(1e-300)
            );

            // A feasible iterate: the residuals after the step are (1 - alpha) times
            // those before, the slacks positive.
            let primal_after = primal * (1.0 - alpha_p);
            if primal_after > PRIMAL_TOLERANCE {
                continue;
            }
            let trajectory = self.decode(&it.x);
            let verification = self.verify(&trajectory);
            if !verification.passes(VERIFICATION_TOLERANCE) {
                continue;
            }
            let objective_after = cost.objective(&it.x);
            let record = IterationRecord {
                iteration: k,
                cost: trajectory.angular_momentum_cost,
                objective: objective_after,
                predicted_objective: f64::NAN,
                step: previous_feasible
                    .as_ref()
                    .map_or(f64::INFINITY, |p| max_com_step(p, &it.x, layout)),
                momentum_step: previous_feasible.as_ref().map_or(f64::INFINITY, |p| {
                    max_momentum_step(p, &it.x, layout, self.plan.mass)
                }),
                proximal_factor: options.damping,
                qp_tolerance: f64::NAN,
                build_time: 0.0,
                qp_time: step_time,
                qp_iterations: 1,
            };
            let iterate = Iterate {
                iteration: k,
                trajectory,
                step: record.step,
                converged: false,
                build_time: 0.0,
                qp_time: step_time,
                qp_iterations: 1,
                qp_status: format!("Newton step (alpha primal {alpha_p:.3}, dual {alpha_d:.3})"),
                verification,
            };
            last_change = previous_feasible.as_ref().map(|p| {
                let m2 = self.plan.mass * self.plan.mass;
                (
                    (objective_after - previous_objective) / m2,
                    max_momentum_step(p, &it.x, layout, 1.0),
                    alpha_p,
                )
            });
            previous_objective = objective_after;
            previous_feasible = Some(it.x.clone());
            let flow = on_iterate(&iterate);
            result.history.push(record);
            // Once feasible, the newest iterate is the answer: the interior point does
            // not promise a monotone objective, but its last iterate is the closest to
            // the KKT point.
            match self.keep {
                KeepIterates::All => {
                    result.best = Some(iterate.clone());
                    result.iterates.push(iterate);
                }
                KeepIterates::Best => result.best = Some(iterate),
            }
            if flow.is_break() {
                result.message = format!(
                    "stopped by the caller after Newton step {k}{}",
                    self.best_note(&result)
                );
                break;
            }
        }
        let stats: KktStats = kkt.stats();
        result.newton_steps = stats.factorizations;
        if result.best.is_some() {
            result.multipliers = Some(ConeMultipliers::new(problem, &labels, &it.z));
        }
        if result.best.is_none()
            && matches!(
                result.status,
                PlanStatus::SolverError | PlanStatus::IterationLimit
            )
            && interrupted.is_none()
        {
            // No feasible iterate: the plan may be infeasible, which an interior point
            // without a homogeneous embedding cannot certify. The sequence's first QP
            // can (Clarabel's Farkas certificate, `infeasibility.rs`): its answer is the
            // plan's, with the Newton steps spent here counted.
            let why = if result.message.is_empty() {
                format!("{max_steps} Newton steps without a feasible iterate")
            } else {
                result.message.clone()
            };
            let mut fallback = self.solve_sequence(stop, on_iterate);
            fallback.message = format!(
                "{} (gauss_newton found no feasible iterate: {why}; solved by the sequence)",
                fallback.message
            );
            fallback.newton_steps += stats.factorizations;
            fallback.solve_time = start.elapsed().as_secs_f64();
            return fallback;
        }
        if let Some(what) = interrupted {
            let reason = match what {
                "deadline" => format!(
                    "max_solve_time = {} s reached after {} Newton steps",
                    self.settings.max_solve_time, stats.factorizations
                ),
                _ => format!("stopped after {} Newton steps", stats.factorizations),
            };
            if result.best.is_some() {
                result.status = PlanStatus::IterationLimit;
                result.message = format!("{reason}{}", self.best_note(&result));
            } else {
                result.status = PlanStatus::SolverError;
                result.message = format!("{reason}, before any feasible iterate");
            }
        }
        if result.status == PlanStatus::IterationLimit && result.message.is_empty() {
            result.message = match result.best {
                Some(_) => format!(
                    "{max_steps} Newton steps (max_iterations = {} x {NEWTON_STEPS_PER_ITERATION}) reached; {last_summary}{}",
                    self.settings.max_iterations,
                    self.best_note(&result)
                ),
                None => {
                    result.status = PlanStatus::SolverError;
                    format!("{max_steps} Newton steps reached before any feasible iterate; {last_summary}")
                }
            };
        }
        result.solve_time = start.elapsed().as_secs_f64();
        result
    }
}

/// Work vectors of a Newton direction, allocated once per solve.
struct DirectionWork {
    /// S^-1 (r_c + Z r_in) (m), A_in' of it (n), A_in dx (m).
    t: Vec<f64>,
    at: Vec<f64>,
    adx: Vec<f64>,
}

/// Which of Mehrotra's two directions a solve is for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Direction {
    /// Sets the centring and the corrector's second-order term:
    /// `NewtonSystem::solve_predictor`. Measured: one refinement step instead of the
    /// full refinement saves a fifth of the solve time but costs 3 to 12 more Newton
    /// steps on five of the eight shipped scenarios, so it gets the full refinement.
    Predictor,
    /// The step taken.
    Corrector,
}

/// Solves the Newton system for the complementarity right-hand side `corr` (r_c) and
/// recovers dz, ds; dx and dy are `rhs[..n]` and `rhs[n..]` afterwards.
#[allow(clippy::too_many_arguments)]
fn newton_direction(
    kkt: &mut dyn NewtonSystem,
    products: &ConstraintProducts,
    n: usize,
    n_eq: usize,
    r_d: &[f64],
    r_eq: &[f64],
    r_in: &[f64],
    it: &State,
    w: &[f64],
    corr: &[f64],
    direction: Direction,
    work: &mut DirectionWork,
    rhs: &mut [f64],
    dz: &mut [f64],
    ds: &mut [f64],
) {
    let m = it.s.len();
    for i in 0..m {
        work.t[i] = (corr[i] + it.z[i] * r_in[i]) / it.s[i];
    }
    products.transpose_inequalities(&work.t, &mut work.at);
    for i in 0..n {
        rhs[i] = -r_d[i] - work.at[i];
    }
    for i in 0..n_eq {
        rhs[n + i] = -r_eq[i];
    }
    match direction {
        Direction::Predictor => kkt.solve_predictor(rhs, usize::MAX),
        Direction::Corrector => kkt.solve(rhs, usize::MAX),
    }
    products.inequalities(&rhs[..n], &mut work.adx);
    for i in 0..m {
        let a_in_dx = work.adx[i];
        dz[i] = work.t[i] + w[i] * a_in_dx;
        ds[i] = -r_in[i] - a_in_dx;
    }
}

/// The products with A = [A_eq; A_in] the interior point needs, without a filter on
/// the rows: in each CSC column of A the equality rows come first (the triplets are
/// sorted by row), so `split[col]` divides the column's entries into its A_eq and A_in
/// parts. Sums run in the same order as a row-filtered pass over the whole column.
struct ConstraintProducts<'a> {
    a: &'a clarabel::algebra::CscMatrix<f64>,
    n_eq: usize,
    split: Vec<usize>,
}

impl<'a> ConstraintProducts<'a> {
    fn new(a: &'a clarabel::algebra::CscMatrix<f64>, n_eq: usize) -> Self {
        let split = (0..a.n)
            .map(|col| {
                let (lo, hi) = (a.colptr[col], a.colptr[col + 1]);
                lo + a.rowval[lo..hi].partition_point(|&row| row < n_eq)
            })
            .collect();
        ConstraintProducts { a, n_eq, split }
    }

    /// out = A x (every row).
    fn all(&self, x: &[f64], out: &mut [f64]) {
        let a = self.a;
        out.fill(0.0);
        for (col, &xc) in x.iter().enumerate().take(a.n) {
            if xc == 0.0 {
                continue;
            }
            for k in a.colptr[col]..a.colptr[col + 1] {
                out[a.rowval[k]] += a.nzval[k] * xc;
            }
        }
    }

    /// out = A_in x (indexed by inequality row).
    fn inequalities(&self, x: &[f64], out: &mut [f64]) {
        let a = self.a;
        out.fill(0.0);
        for (col, &xc) in x.iter().enumerate().take(a.n) {
            if xc == 0.0 {
                continue;
            }
            for k in self.split[col]..a.colptr[col + 1] {
                out[a.rowval[k] - self.n_eq] += a.nzval[k] * xc;
            }
        }
    }

    /// out = A_eq' y (y indexed by equality row).
    fn transpose_equalities(&self, y: &[f64], out: &mut [f64]) {
        let a = self.a;
        for (col, o) in out.iter_mut().enumerate().take(a.n) {
            let mut acc = 0.0;
            for k in a.colptr[col]..self.split[col] {
                acc += a.nzval[k] * y[a.rowval[k]];
            }
            *o = acc;
        }
    }

    /// out = A_in' z (z indexed by inequality row).
    fn transpose_inequalities(&self, z: &[f64], out: &mut [f64]) {
        let a = self.a;
        for (col, o) in out.iter_mut().enumerate().take(a.n) {
            let mut acc = 0.0;
            for k in self.split[col]..a.colptr[col + 1] {
                acc += a.nzval[k] * z[a.rowval[k] - self.n_eq];
            }
            *o = acc;
        }
    }
}

/// max over knots of |dr_j| of a step.
fn max_com_of_step(d: &[f64], layout: &VariableLayout) -> f64 {
    (0..layout.knots)
        .map(|j| {
            let s = layout.state(j) + COM;
            (d[s].powi(2) + d[s + 1].powi(2) + d[s + 2].powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// max over knots of |J_j dx_j|: the linearised change of L / m (eq. 37).
fn max_linearized_momentum_step(x: &[f64], d: &[f64], layout: &VariableLayout) -> f64 {
    let v = |v: &[f64], i: usize| nalgebra::Vector3::new(v[i], v[i + 1], v[i + 2]);
    (0..layout.knots)
        .map(|j| {
            let s = layout.state(j);
            let (r, rd) = (v(x, s + COM), v(x, s + VEL));
            let (dl, dr, dv) = (v(d, s + L2), v(d, s + COM), v(d, s + VEL));
            (dl + rd.cross(&dr) - r.cross(&dv)).norm()
        })
        .fold(0.0, f64::max)
}
