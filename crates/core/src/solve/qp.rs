//! Clarabel, configured once for every QP and LP of the planner.

use crate::transcription::TranscribedProblem;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use std::time::Instant;

/// Interior-point tolerances. The QPs are posed in the step from the last iterate, so
/// the gap and residuals are measured on the changes, not on the large constants; 1e-8
/// then resolves the tracking terms (alpha ~ 1e-3) next to the momentum cost while
/// keeping the equality residual, i.e. the dynamics, far below the 1e-6 the
/// verification asks for. Looser values save an IPM iteration or two and cost outer
/// iterations where L = 0 is reachable (measured in `benches/planner.rs`).
pub const TOL_GAP: f64 = 1e-8;
pub const TOL_FEAS: f64 = 1e-8;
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

/// What one QP returned.
#[derive(Debug, Clone)]
pub struct QpOutcome {
    pub status: SolverStatus,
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
        )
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

    pub fn solve(
        &mut self,
        p: &CscMatrix<f64>,
        q: &[f64],
        a: &CscMatrix<f64>,
        b: &[f64],
    ) -> Result<QpOutcome, String> {
        let start = Instant::now();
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
        solver.solve();
        let sol = &solver.solution;
        Ok(QpOutcome {
            status: sol.status,
            x: sol.x.clone(),
            z: sol.z.clone(),
            iterations: sol.iterations,
            seconds: start.elapsed().as_secs_f64(),
        })
    }
}
