//! P1 (eq. 28): can the state be brought to rest over the plan? The same constraints as
//! P6 with a zero cost, so an LP: 0-step capturability with one phase, n-step with several.

use super::infeasibility;
use super::qp::{QpOptions, QpSequence};
use super::trajectory::Trajectory;
use crate::model::{CentroidalState, ContactPlan, PlanError, PlannerSettings};
use crate::transcription::TranscribedProblem;
use clarabel::algebra::CscMatrix;

#[derive(Debug, Clone)]
pub struct Capturability {
    pub capturable: bool,
    /// Why not, from the certificate; or the solver's trouble.
    pub message: String,
    /// A feasible trajectory when capturable (any one: P1 has no cost).
    pub trajectory: Option<Trajectory>,
    pub seconds: f64,
}

pub fn capturability(
    plan: &ContactPlan,
    state: &CentroidalState,
    settings: &PlannerSettings,
) -> Result<Capturability, PlanError> {
    let problem = TranscribedProblem::new(plan, state, settings)?;
    let n = problem.n_vars();
    let p = CscMatrix::zeros((n, n));
    let q = vec![0.0; n];
    let mut qp = QpSequence::new(&problem, QpOptions::default());
    let outcome = qp.solve(&p, &q, &problem.a, &problem.b);
    let outcome = match outcome {
        Ok(o) => o,
        Err(e) => {
            return Ok(Capturability {
                capturable: false,
                message: e,
                trajectory: None,
                seconds: 0.0,
            })
        }
    };
    if outcome.solved() {
        let t = Trajectory::decode(
            plan,
            &problem.schedule,
            &problem.layout,
            &problem.scaling,
            &outcome.x,
        );
        Ok(Capturability {
            capturable: true,
            message: "capturable".into(),
            trajectory: Some(t),
            seconds: outcome.seconds,
        })
    } else if outcome.infeasible() {
        let culprits = infeasibility::culprits(&problem, plan, &outcome.z);
        Ok(Capturability {
            capturable: false,
            message: infeasibility::message(&culprits),
            trajectory: None,
            seconds: outcome.seconds,
        })
    } else {
        Ok(Capturability {
            capturable: false,
            message: format!("the LP solver ended with {:?}", outcome.status),
            trajectory: None,
            seconds: outcome.seconds,
        })
    }
}
