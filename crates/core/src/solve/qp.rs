//! Clarabel, configured once for every QP and LP of the planner. [`QpSequence`] is the
//! one place P6 calls a QP solver.

use super::stop::StopSignal;
use crate::transcription::TranscribedProblem;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultInfo, DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus,
    SupportedConeT,
};
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Interior-point tolerances. The QPs are posed in the step from the last iterate, so
/// the gap and residuals are measured on the changes, not on the large constants. The
/// objective is the SI one divided by m^2 and |objective| < 1, so Clarabel's gap test is
/// absolute: 1e-10 resolves the SI objective to about 1e-10 m^2 (4e-7 (kg m^2/s)^2 s at
/// 60 kg). At 1e-8 the QP solutions are noisy by millimetres in the directions the
/// proximal terms alone decide (those of the SI weights are m^2 times weaker than the
/// momentum term's scale), and the L = 0 plans oscillate instead of converging: 1e-10
/// takes 10 to 30% more interior-point iterations per QP and fewer QPs in all
/// (README, "Convergence"). The equality residual, i.e. the dynamics, stays far below
/// the 1e-6 the verification asks for.
pub const TOL_GAP: f64 = 1e-10;
pub const TOL_FEAS: f64 = 1e-10;
pub const MAX_IPM_ITERATIONS: u32 = 200;

/// The Clarabel knobs that matter for speed, exposed for the benchmark.
#[derive(Debug, Clone, PartialEq)]
pub struct QpOptions {
    pub tol_gap: f64,
    pub tol_feas: f64,
    pub equilibrate: bool,
    /// Clarabel's `direct_solve_method` ("qdldl" by default).
    pub linear_solver: String,
    /// Reuse one Clarabel instance across the sequence (data-update path).
    pub reuse: bool,
    /// Iterative refinement of each KKT solve: at most this many steps, stopping at
    /// this relative / absolute residual.
    pub refinement_max_iter: u32,
    pub refinement_reltol: f64,
    pub refinement_abstol: f64,
    /// Threads for the `faer` linear solver (a build with clarabel's `faer-sparse`).
    pub faer_threads: u32,
    /// Interior-point iterations per QP at most.
    pub max_iterations: u32,
    /// Inexact early QPs: the first QP of P6 to this gap tolerance, each next one 100
    /// times tighter down to `tol_gap`. Off by default: it costs more outer iterations
    /// than it saves interior-point ones (`cargo bench --bench planner -- options`).
    pub early_gap_tolerance: Option<f64>,
}

/// The default skips iterative refinement of the KKT solves: on the shipped scenarios
/// it costs 35-40% of the CPU time and changes neither the IPM nor the outer iteration
/// counts (`cargo bench --bench planner -- options`). A QP that then fails, or whose
/// iterate fails verification, is solved again with `QpOptions::robust()`.
impl Default for QpOptions {
    fn default() -> Self {
        QpOptions {
            refinement_max_iter: 0,
            ..Self::robust()
        }
    }
}

impl QpOptions {
    /// Clarabel's own defaults for refinement: slower, the fallback.
    pub fn robust() -> Self {
        QpOptions {
            tol_gap: TOL_GAP,
            tol_feas: TOL_FEAS,
            equilibrate: true,
            linear_solver: "qdldl".into(),
            reuse: true,
            refinement_max_iter: 10,
            refinement_reltol: 1e-13,
            refinement_abstol: 1e-12,
            faer_threads: 1,
            max_iterations: MAX_IPM_ITERATIONS,
            early_gap_tolerance: None,
        }
    }
}

pub fn clarabel_settings(options: &QpOptions) -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(options.max_iterations)
        .tol_gap_abs(options.tol_gap)
        .tol_gap_rel(options.tol_gap)
        .tol_feas(options.tol_feas)
        .equilibrate_enable(options.equilibrate)
        .direct_solve_method(options.linear_solver.clone())
        // With no refinement step allowed Clarabel still computes the refinement's
        // residual after every KKT solve (13% of a QP's time on the wall run, issue 15):
        // refinement is switched off instead, with the same iterates.
        .iterative_refinement_enable(options.refinement_max_iter > 0)
        .iterative_refinement_max_iter(options.refinement_max_iter)
        .iterative_refinement_reltol(options.refinement_reltol)
        .iterative_refinement_abstol(options.refinement_abstol)
        .max_threads(options.faer_threads)
        // Required for the data-update path between P6 iterations.
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .build()
        .expect("static Clarabel settings are valid")
}

/// Why a QP ended before Clarabel's own termination test said so.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EarlyEnd {
    /// Solved to the looser gap tolerance asked for this QP ([`QpLimits::gap_tolerance`]).
    LooseTolerance,
    /// The caller's [`StopSignal`].
    Stopped,
    /// The deadline passed.
    Deadline,
}

/// What bounds one QP: its accuracy and when it must give up.
#[derive(Debug, Clone, Default)]
pub struct QpLimits {
    /// Accept the solution once the duality gap (absolute or relative) and the dual
    /// residual are below this, if it is looser than the solver's settings; the primal
    /// residual (the dynamics) is always held to the settings' `tol_feas`.
    pub gap_tolerance: Option<f64>,
    pub stop: StopSignal,
    pub deadline: Option<Instant>,
}

/// What one QP returned.
#[derive(Debug, Clone)]
pub struct QpOutcome {
    pub status: SolverStatus,
    /// Set when the termination callback ended the QP.
    pub early_end: Option<EarlyEnd>,
    pub x: Vec<f64>,
    /// Duals; a Farkas certificate when the status is infeasible.
    pub z: Vec<f64>,
    pub iterations: u32,
    pub seconds: f64,
}

impl QpOutcome {
    pub fn solved(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) || self.early_end == Some(EarlyEnd::LooseTolerance)
    }

    /// Stopped by the caller or the deadline: not a failure of the QP.
    pub fn interrupted(&self) -> bool {
        matches!(self.early_end, Some(EarlyEnd::Stopped | EarlyEnd::Deadline))
    }
    pub fn infeasible(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
        )
    }
}

/// One Clarabel instance reused across the QP sequence: A and the cones never change,
/// P, q and b are overwritten in place, so the KKT pattern, its ordering and symbolic
/// factorisation and the equilibration are computed once.
pub struct QpSequence {
    solver: Option<DefaultSolver<f64>>,
    cones: Vec<SupportedConeT<f64>>,
    options: QpOptions,
}

impl QpSequence {
    pub fn new(problem: &TranscribedProblem, options: QpOptions) -> Self {
        QpSequence {
            solver: None,
            cones: vec![
                SupportedConeT::ZeroConeT(problem.n_eq),
                SupportedConeT::NonnegativeConeT(problem.n_ineq),
            ],
            options,
        }
    }

    /// Drops the solver and continues with `options` (the fallback path).
    pub fn switch_to(&mut self, options: QpOptions) {
        self.solver = None;
        self.options = options;
    }

    pub fn options(&self) -> &QpOptions {
        &self.options
    }

    /// Solves to the settings' tolerances, without a stop or a deadline.
    pub fn solve(
        &mut self,
        p: &CscMatrix<f64>,
        q: &[f64],
        a: &CscMatrix<f64>,
        b: &[f64],
    ) -> Result<QpOutcome, String> {
        self.solve_within(p, q, a, b, &QpLimits::default())
    }

    /// Solves within `limits`: a looser accuracy, a stop signal, a deadline.
    pub fn solve_within(
        &mut self,
        p: &CscMatrix<f64>,
        q: &[f64],
        a: &CscMatrix<f64>,
        b: &[f64],
        limits: &QpLimits,
    ) -> Result<QpOutcome, String> {
        let start = Instant::now();
        // The objective divided by its largest coefficient when that is above 1: the same
        // minimiser, but weights at the top of their range (1e6 on the wrenches, against
        // momentum terms of order T) otherwise leave Clarabel's answer 1e-4 off the
        // dynamics. Objectives of the usual size are passed unchanged.
        let largest = p.nzval.iter().chain(q).fold(0.0f64, |m, v| m.max(v.abs()));
        let objective_scale = if largest > 1.0 { 1.0 / largest } else { 1.0 };
        let scaled_p;
        let (p, q): (&CscMatrix<f64>, Vec<f64>) = if objective_scale == 1.0 {
            (p, q.to_vec())
        } else {
            let mut m = p.clone();
            m.nzval.iter_mut().for_each(|v| *v *= objective_scale);
            scaled_p = m;
            (&scaled_p, q.iter().map(|v| v * objective_scale).collect())
        };
        let q = q.as_slice();
        let fresh = !self.options.reuse || self.solver.is_none();
        if fresh {
            let solver =
                DefaultSolver::new(p, q, a, b, &self.cones, clarabel_settings(&self.options))
                    .map_err(|e| format!("Clarabel setup failed: {e}"))?;
            self.solver = Some(solver);
        } else {
            let solver = self.solver.as_mut().expect("checked above");
            solver
                .update_P(&p.nzval)
                .and_then(|_| solver.update_q(&q.to_vec()))
                .and_then(|_| solver.update_b(&b.to_vec()))
                .map_err(|e| format!("Clarabel data update failed: {e}"))?;
        }
        let solver = self.solver.as_mut().expect("set above");
        // Called by Clarabel once per interior-point iteration, before its own test.
        let early = Arc::new(AtomicU8::new(0));
        let reason = Arc::clone(&early);
        let stop = limits.stop.clone();
        let deadline = limits.deadline;
        let loose = limits
            .gap_tolerance
            .filter(|&t| t > self.options.tol_gap)
            .map(|t| (t, self.options.tol_feas));
        solver.set_termination_callback(move |info: &DefaultInfo<f64>| {
            let code = if stop.is_stopped() {
                2
            } else if deadline.is_some_and(|d| Instant::now() >= d) {
                3
            } else if loose.is_some_and(|(gap, feas)| {
                // Clarabel's own test of `is_solved`, with the gap and the dual residual
                // at the looser tolerance.
                info.ktratio <= 1.0
                    && (info.gap_abs < gap || info.gap_rel < gap)
                    && info.res_primal < feas
                    && info.res_dual < gap
            }) {
                1
            } else {
                0
            };
            reason.store(code, Ordering::Relaxed);
            code != 0
        });
        solver.solve();
        solver.unset_termination_callback();
        let early_end = match early.load(Ordering::Relaxed) {
            _ if solver.solution.status != SolverStatus::CallbackTerminated => None,
            1 => Some(EarlyEnd::LooseTolerance),
            2 => Some(EarlyEnd::Stopped),
            _ => Some(EarlyEnd::Deadline),
        };
        let sol = &solver.solution;
        Ok(QpOutcome {
            status: sol.status,
            early_end,
            x: sol.x.clone(),
            z: sol.z.clone(),
            iterations: sol.iterations,
            seconds: start.elapsed().as_secs_f64(),
        })
    }
}
