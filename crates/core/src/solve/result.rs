use super::trajectory::Trajectory;
use super::verify::VerificationReport;

/// Outcome of a plan, with the codes of CentroidalTrajectory.msg.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanStatus {
    Converged = 0,
    IterationLimit = 1,
    Infeasible = 2,
    InvalidPlan = 3,
    SolverError = 4,
}

impl PlanStatus {
    pub fn code(&self) -> u8 {
        *self as u8
    }
    pub fn name(&self) -> &'static str {
        match self {
            PlanStatus::Converged => "CONVERGED",
            PlanStatus::IterationLimit => "ITERATION_LIMIT",
            PlanStatus::Infeasible => "INFEASIBLE",
            PlanStatus::InvalidPlan => "INVALID_PLAN",
            PlanStatus::SolverError => "SOLVER_ERROR",
        }
    }
}

/// One QP of the sequence and the feasible trajectory it produced.
#[derive(Debug, Clone)]
pub struct Iterate {
    /// 1 for the first QP's solution.
    pub iteration: u32,
    pub trajectory: Trajectory,
    /// max over knots of |R_k+1 - R_k| (m), against the previous iterate (the cubic
    /// initial guess for iteration 1).
    pub step: f64,
    pub converged: bool,
    /// Seconds to refresh the cost (P, q, b) for this QP.
    pub build_time: f64,
    /// Seconds inside Clarabel (setup and solve).
    pub qp_time: f64,
    pub qp_iterations: u32,
    pub qp_status: String,
    pub verification: VerificationReport,
}

/// Sizes of the transcribed problem.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ProblemSize {
    pub knots: usize,
    pub variables: usize,
    pub equalities: usize,
    pub inequalities: usize,
    pub nonzeros: usize,
}

/// Everything a plan produced: status, every iterate, timings.
#[derive(Debug, Clone)]
pub struct PlanResult {
    pub status: PlanStatus,
    pub message: String,
    pub iterates: Vec<Iterate>,
    pub size: ProblemSize,
    /// Seconds spent transcribing the constraints.
    pub transcription_time: f64,
    /// Wall seconds from the start of the solve to the end.
    pub solve_time: f64,
}

impl PlanResult {
    /// The last (best) iterate, if any QP succeeded.
    pub fn best(&self) -> Option<&Iterate> {
        self.iterates.last()
    }
}
