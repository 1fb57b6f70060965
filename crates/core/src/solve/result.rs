use super::trajectory::Trajectory;
use super::verify::VerificationReport;
use crate::model::Method;

/// Outcome of a plan, with the codes of CentroidalTrajectory.msg.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "SCREAMING_SNAKE_CASE")
)]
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
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Iterate {
    /// 1 for the first QP's solution.
    pub iteration: u32,
    pub trajectory: Trajectory,
    /// max over knots of |R_k+1 - R_k| (m), against the previous iterate (the cubic
    /// initial guess for iteration 1; infinite for the first of `gauss_newton`, stored
    /// as `null` with the `serde` feature).
    #[cfg_attr(
        feature = "serde",
        serde(with = "crate::serde_float::infinity_as_none")
    )]
    pub step: f64,
    pub converged: bool,
    /// Seconds to refresh the cost (P, q, b) for this QP.
    pub build_time: f64,
    /// Seconds inside the QP solver (setup and solve).
    pub qp_time: f64,
    pub qp_iterations: u32,
    pub qp_status: String,
    pub verification: VerificationReport,
}

/// What one QP of the sequence gave, without its trajectory: kept for every iteration
/// (a few dozen bytes each), so that the history does not cost memory per knot.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct IterationRecord {
    pub iteration: u32,
    /// angular_momentum_cost of the iterate (SI).
    pub cost: f64,
    /// The objective of the true problem (SI): the cost plus the alpha_4 and alpha_5
    /// terms, which change the optimum; the proximal terms are not part of it.
    pub objective: f64,
    /// What the QP predicted the objective to be (the momentum linearised at the last
    /// iterate): the objective's change against this is the trust-region ratio. NaN
    /// where there is no QP (`gauss_newton`); stored as `null` with the `serde` feature.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_float::nan_as_none"))]
    pub predicted_objective: f64,
    /// max over knots of |R_k+1 - R_k| (m); infinite for the first iterate of
    /// `gauss_newton` (no previous one), stored as `null` with the `serde` feature.
    #[cfg_attr(
        feature = "serde",
        serde(with = "crate::serde_float::infinity_as_none")
    )]
    pub step: f64,
    /// max over knots of |L_k+1 - L_k| (kg m^2/s); infinite as `step`.
    #[cfg_attr(
        feature = "serde",
        serde(with = "crate::serde_float::infinity_as_none")
    )]
    pub momentum_step: f64,
    /// The factor on alpha_1 and alpha_2 this QP ran with.
    pub proximal_factor: f64,
    /// The QP solver's gap and feasibility tolerance for this QP; NaN where there is
    /// no QP (`gauss_newton`), stored as `null` with the `serde` feature.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_float::nan_as_none"))]
    pub qp_tolerance: f64,
    pub build_time: f64,
    pub qp_time: f64,
    pub qp_iterations: u32,
}

/// Which iterates a solve keeps with their trajectories.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum KeepIterates {
    /// Only the answer ([`PlanResult::best`]): memory does not grow with the iterations.
    #[default]
    Best,
    /// Every iterate, in [`PlanResult::iterates`] (plots, `--all-iterates`, tests).
    All,
}

/// Sizes of the transcribed problem.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ProblemSize {
    pub knots: usize,
    pub variables: usize,
    pub equalities: usize,
    pub inequalities: usize,
    pub nonzeros: usize,
}

/// Everything a plan produced: status, the answer, the history, timings.
#[derive(Debug, Clone)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct PlanResult {
    pub status: PlanStatus,
    pub message: String,
    /// The answer: the converged iterate, or else the feasible iterate of lowest
    /// objective (anytime: a deadline, a stop or a failing QP keeps it).
    pub best: Option<Iterate>,
    /// Every iterate with its trajectory, in order, with [`KeepIterates::All`]; empty
    /// otherwise.
    pub iterates: Vec<Iterate>,
    /// One record per feasible iterate, in order, whatever is kept.
    pub history: Vec<IterationRecord>,
    pub size: ProblemSize,
    /// Seconds spent transcribing the constraints.
    pub transcription_time: f64,
    /// Wall seconds from the start of the solve to the end.
    pub solve_time: f64,
    /// The method that produced it.
    pub method: Method,
    /// KKT factorisations over the whole solve: every interior-point iteration of every
    /// QP (`sequence`, failed and retried QPs included), every Newton step
    /// (`gauss_newton`).
    pub newton_steps: u32,
    /// QPs solved (`sequence`); 0 for `gauss_newton`.
    pub qp_count: u32,
    /// The interior point's inequality multipliers at the answer (`gauss_newton`), for
    /// a replan to start from ([`crate::solve::Planner::warm_start_multipliers`]).
    pub multipliers: Option<crate::solve::ConeMultipliers>,
}

impl PlanResult {
    /// The answer, if any QP succeeded.
    pub fn best(&self) -> Option<&Iterate> {
        self.best.as_ref()
    }

    /// How many feasible iterates the sequence produced.
    pub fn iterations(&self) -> usize {
        self.history.len()
    }
}
