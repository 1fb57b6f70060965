//! P1 (eq. 28): can the state be brought to rest over the plan? The same constraints as
//! P6 with a zero cost, so an LP: 0-step capturability with one phase, n-step with several.
//!
//! Capturability is a safety decision, so "don't know" never reads as "no". There are
//! three answers, each backed by something checkable:
//! - capturable: the LP's point, decoded into a trajectory, passes the same physical
//!   verification as every P6 iterate (dynamics, cones, boundary, CoM box);
//! - not capturable: the solver's Farkas certificate, checked here (A'z = 0 and b'z < 0
//!   with z in the dual cone, to a relative tolerance), names the conflicting constraints;
//! - unknown: anything else (solver failure, an inaccurate answer that fails its check,
//!   a status such as AlmostSolved whose point does not verify), with the reason.
//!
//! An attempt that gives neither a verified point nor a valid certificate is repeated
//! with Clarabel's robust settings (iterative refinement) before answering "unknown".

use super::infeasibility;
use super::p6::VERIFICATION_TOLERANCE;
use super::qp::{QpOptions, QpOutcome, QpSequence};
use super::trajectory::Trajectory;
use super::verify::{verify, VerificationReport};
use crate::model::{CentroidalState, ContactPlan, PlanError, PlannerSettings};
use crate::transcription::TranscribedProblem;
use clarabel::algebra::CscMatrix;
use std::time::Instant;

/// P1's answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum CaptureAnswer {
    Capturable,
    NotCapturable,
    /// The solver could not decide (the message says why).
    Unknown,
}

impl CaptureAnswer {
    pub fn name(&self) -> &'static str {
        match self {
            CaptureAnswer::Capturable => "capturable",
            CaptureAnswer::NotCapturable => "not capturable",
            CaptureAnswer::Unknown => "unknown",
        }
    }
}

#[derive(Debug, Clone)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Capturability {
    pub answer: CaptureAnswer,
    /// Why not (the conflicting constraints), or why unknown.
    pub message: String,
    /// A verified feasible trajectory when capturable (any one: P1 has no cost).
    pub trajectory: Option<Trajectory>,
    /// The verification of the LP's point, where there was one.
    pub verification: Option<VerificationReport>,
    /// LP attempts made (2 when the robust settings were needed).
    pub attempts: u32,
    pub seconds: f64,
}

impl Capturability {
    pub fn capturable(&self) -> bool {
        self.answer == CaptureAnswer::Capturable
    }
}

/// Relative tolerance of the Farkas certificate check: |A'z|_inf <= this * |z|_inf * |A|,
/// once z is scaled so that b'z = -1. Far above the solver's 1e-8 feasibility tolerance
/// and far below anything an accidental ray reaches.
const CERTIFICATE_TOLERANCE: f64 = 1e-6;

/// What one LP attempt established.
enum Attempt {
    Verified(Trajectory, VerificationReport),
    Certified(String),
    Undecided(String, Option<VerificationReport>),
}

pub fn capturability(
    plan: &ContactPlan,
    state: &CentroidalState,
    settings: &PlannerSettings,
) -> Result<Capturability, PlanError> {
    let start = Instant::now();
    let problem = TranscribedProblem::new(plan, state, settings)?;
    let mut attempts = 0;
    let mut last = Attempt::Undecided("no attempt".into(), None);
    for options in [QpOptions::default(), QpOptions::robust()] {
        attempts += 1;
        last = attempt(plan, state, settings, &problem, options);
        if !matches!(last, Attempt::Undecided(..)) {
            break;
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    Ok(match last {
        Attempt::Verified(trajectory, report) => Capturability {
            answer: CaptureAnswer::Capturable,
            message: "capturable: a verified trajectory to rest exists".into(),
            trajectory: Some(trajectory),
            verification: Some(report),
            attempts,
            seconds,
        },
        Attempt::Certified(why) => Capturability {
            answer: CaptureAnswer::NotCapturable,
            message: why,
            trajectory: None,
            verification: None,
            attempts,
            seconds,
        },
        Attempt::Undecided(why, verification) => Capturability {
            answer: CaptureAnswer::Unknown,
            message: format!("capturability unknown: {why}"),
            trajectory: None,
            verification,
            attempts,
            seconds,
        },
    })
}

fn attempt(
    plan: &ContactPlan,
    state: &CentroidalState,
    settings: &PlannerSettings,
    problem: &TranscribedProblem,
    options: QpOptions,
) -> Attempt {
    let n = problem.n_vars();
    let p = CscMatrix::zeros((n, n));
    let q = vec![0.0; n];
    let mut lp = QpSequence::new(problem, options);
    let outcome = match lp.solve(&p, &q, &problem.a, &problem.b) {
        Ok(o) => o,
        Err(e) => return Attempt::Undecided(e, None),
    };
    if outcome.solved() {
        let trajectory = Trajectory::decode(
            plan,
            &problem.schedule,
            &problem.layout,
            &problem.scaling,
            &outcome.x,
        );
        let layout = &problem.layout;
        let active = |j: usize| plan.phases[layout.knot_phase(j)].active.clone();
        let report = verify(plan, state, settings.integrator, &active, &trajectory);
        if report.passes(VERIFICATION_TOLERANCE) {
            return Attempt::Verified(trajectory, report);
        }
        return Attempt::Undecided(
            format!(
                "the LP solver reported {:?} but its trajectory fails verification \
                 (largest scaled residual {:.1e} > {VERIFICATION_TOLERANCE:e})",
                outcome.status,
                report.max()
            ),
            Some(report),
        );
    }
    if outcome.infeasible() {
        return match certificate_residual(problem, &outcome) {
            Ok(_) => {
                let culprits = infeasibility::culprits(problem, plan, &outcome.z);
                Attempt::Certified(format!(
                    "not capturable: {}",
                    infeasibility::message(&culprits)
                ))
            }
            Err(why) => Attempt::Undecided(
                format!(
                    "the LP solver reported {:?} but its certificate does not hold: {why}",
                    outcome.status
                ),
                None,
            ),
        };
    }
    Attempt::Undecided(
        format!(
            "the LP solver ended with {:?} after {} iterations",
            outcome.status, outcome.iterations
        ),
        None,
    )
}

/// Checks the Farkas certificate of `A x + s = b, s in {0}^n_eq x R+^n_ineq` being
/// empty: z with z_ineq >= 0, A'z = 0 and b'z < 0. Returns the relative residual of A'z.
pub fn certificate_residual(
    problem: &TranscribedProblem,
    outcome: &QpOutcome,
) -> Result<f64, String> {
    let z = &outcome.z;
    if z.len() != problem.b.len() || z.iter().any(|v| !v.is_finite()) {
        return Err("the certificate is missing or not finite".into());
    }
    let btz: f64 = problem.b.iter().zip(z).map(|(b, z)| b * z).sum();
    if btz >= 0.0 {
        return Err(format!("b'z = {btz:e} is not negative"));
    }
    // Scale so that b'z = -1; then the ray must be "flat" in A.
    let scale = -1.0 / btz;
    let zmax = z.iter().fold(0.0f64, |m, v| m.max(v.abs())) * scale;
    let negative = z[problem.n_eq..]
        .iter()
        .map(|v| -v * scale)
        .fold(0.0f64, f64::max);
    if negative > CERTIFICATE_TOLERANCE * zmax {
        return Err(format!(
            "an inequality multiplier is negative ({:e})",
            -negative
        ));
    }
    let a = &problem.a;
    let amax = a.nzval.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1.0);
    let mut worst = 0.0f64;
    for col in 0..a.n {
        let mut s = 0.0;
        for k in a.colptr[col]..a.colptr[col + 1] {
            s += a.nzval[k] * z[a.rowval[k]] * scale;
        }
        worst = worst.max(s.abs());
    }
    let relative = worst / (amax * zmax.max(1.0));
    if relative > CERTIFICATE_TOLERANCE {
        return Err(format!(
            "|A'z| = {relative:.1e} (relative) is above {CERTIFICATE_TOLERANCE:e}"
        ));
    }
    Ok(relative)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pushed_biped_in_double_support_is_capturable_with_a_verified_trajectory() {
        let (plan, state) = crate::test_plans::capture_double_support();
        let c = capturability(&plan, &state, &PlannerSettings::default()).unwrap();
        assert_eq!(c.answer, CaptureAnswer::Capturable, "{}", c.message);
        assert!(c.verification.unwrap().passes(VERIFICATION_TOLERANCE));
        let t = c.trajectory.unwrap();
        // At rest at the end, from the measured state.
        assert!(t.com_velocity.last().unwrap().norm() < 1e-6);
        assert!((t.com[0] - state.com).norm() < 1e-8);
    }

    #[test]
    fn a_push_too_strong_for_one_second_is_certified_not_capturable() {
        let (plan, mut state) = crate::test_plans::capture_double_support();
        // 3 m/s sideways cannot be absorbed inside the CoM box in 1 s.
        state.com_velocity.y = 3.0;
        let c = capturability(&plan, &state, &PlannerSettings::default()).unwrap();
        assert_eq!(c.answer, CaptureAnswer::NotCapturable, "{}", c.message);
        assert!(c.message.contains("not capturable"), "{}", c.message);
        assert!(c.trajectory.is_none());
    }

    #[test]
    fn no_certificate_and_no_point_is_unknown_not_no() {
        // Two interior-point iterations decide nothing; the robust retry is capped the
        // same way through a problem the LP cannot finish: force both attempts to fail.
        let (plan, state) = crate::test_plans::capture_double_support();
        let problem = TranscribedProblem::new(&plan, &state, &PlannerSettings::default()).unwrap();
        let options = QpOptions {
            max_iterations: 2,
            ..QpOptions::robust()
        };
        match attempt(
            &plan,
            &state,
            &PlannerSettings::default(),
            &problem,
            options,
        ) {
            Attempt::Undecided(why, _) => assert!(why.contains("MaxIterations"), "{why}"),
            Attempt::Verified(..) => panic!("2 iterations cannot give a verified point"),
            Attempt::Certified(why) => panic!("2 iterations cannot certify: {why}"),
        }
    }
}
