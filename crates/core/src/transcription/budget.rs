//! The problem-size budget: what a plan will cost, from its phases and contacts alone,
//! before anything is allocated per knot. A peer can send a valid plan whose QP does not
//! fit the robot's computer (hundreds of contacts active for thousands of knots); the
//! knot count alone does not bound that, the number of nonzeros does. So the
//! transcription refuses a plan whose estimated peak memory exceeds `max_memory_mb`, as
//! INVALID_PLAN naming the cause, in time linear in the number of phases.
//!
//! The counts are exact upper bounds of what `TranscribedProblem` and the cost build
//! (the same rows per constraint group, the cones' own row counts). The memory model
//! turns them into bytes with coefficients measured on the planner's real heap peak
//! (`cargo bench --bench memory_budget` prints estimate against measurement for plans
//! from 50 to 5000 knots and 2 to 64 contacts; the coefficients are set above the
//! largest measured ratio so that the estimate bounds the peak).

use super::layout::{POINT_WRENCH_DIM, STATE_DIM, SURFACE_WRENCH_DIM};
use super::schedule::{steps_in_phase, too_many_knots, Schedule};
use crate::model::{
    contact_wrench_cone, ContactKind, ContactPlan, CostQuadrature, PlanError, PlannerSettings,
};

/// Rows and nonzeros the transcription builds, and what they imply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SizeEstimate {
    pub knots: f64,
    pub variables: f64,
    pub equalities: f64,
    pub inequalities: f64,
    /// Nonzeros of the constraint matrix A.
    pub constraint_nonzeros: f64,
    /// Nonzeros of the cost matrix P (upper triangle).
    pub cost_nonzeros: f64,
    /// Estimated peak heap of one P6 solve, bytes.
    pub peak_bytes: f64,
}

/// Bytes of heap per nonzero of the KKT system (A, P and their factor, the solver's
/// copies and equilibration) and per row or column of it (vectors, iterates, the
/// trajectory): measured (see the module docs), with margin.
pub const BYTES_PER_NONZERO: f64 = 160.0;
pub const BYTES_PER_DIMENSION: f64 = 400.0;
/// What any solve allocates whatever its size.
pub const BYTES_FIXED: f64 = 2.0 * 1024.0 * 1024.0;

/// Nonzeros of one interval's dynamics rows on the states (identities on x_j+1 and x_j,
/// the two gravity cross-product blocks, T on rdot), as `dynamics.rs` writes them.
const DYNAMICS_STATE_NONZEROS: f64 = 9.0 + 9.0 + 6.0 + 6.0 + 3.0;
/// Per contact force column block: the 3x3 moment block, and T on r and rdot.
const DYNAMICS_FORCE_NONZEROS: f64 = 9.0 + 3.0 + 3.0;
const DYNAMICS_TORQUE_NONZEROS: f64 = 3.0;
/// The final rest rows on the state (rdot, L2, the moment of gravity about r_p).
const FINAL_REST_STATE_NONZEROS: f64 = 3.0 + 3.0 + 6.0;
/// The final force and moment balance per force block (torques add 3).
const FINAL_REST_FORCE_NONZEROS: f64 = 3.0 + 9.0;
/// The dense upper triangle of a knot's state block in P.
const COST_STATE_NONZEROS: f64 = (STATE_DIM * (STATE_DIM + 1) / 2) as f64;

/// Per contact: wrench dimension, cone rows, cone nonzeros.
fn contact_sizes(plan: &ContactPlan) -> Vec<(f64, f64, f64)> {
    plan.contacts
        .iter()
        .map(|c| {
            let cone = contact_wrench_cone(c);
            let nonzeros = cone.a.iter().filter(|v| **v != 0.0).count();
            let dim = match c.kind {
                ContactKind::Point => POINT_WRENCH_DIM,
                ContactKind::Surface => SURFACE_WRENCH_DIM,
            };
            (dim as f64, cone.a.nrows() as f64, nonzeros as f64)
        })
        .collect()
}

/// Counts in floating point, so that an absurd plan (1e300 s) gives an absurd number
/// instead of wrapping.
pub fn estimate(plan: &ContactPlan, settings: &PlannerSettings) -> SizeEstimate {
    let sizes = contact_sizes(plan);
    let simpson = settings.cost_quadrature == CostQuadrature::Simpson;
    let mut e = SizeEstimate {
        knots: 1.0,
        variables: 0.0,
        equalities: STATE_DIM as f64,
        inequalities: 0.0,
        constraint_nonzeros: STATE_DIM as f64,
        cost_nonzeros: 0.0,
        peak_bytes: 0.0,
    };
    let box_rows = if plan.com_box.is_some() { 6.0 } else { 0.0 };
    // One knot's wrenches: (variables, cone rows, cone nonzeros, dynamics nonzeros).
    let block = |active: &[usize]| {
        active.iter().fold((0.0, 0.0, 0.0, 0.0), |acc, &c| {
            let (dim, rows, nnz) = sizes[c];
            let dynamics = DYNAMICS_FORCE_NONZEROS
                + if dim > POINT_WRENCH_DIM as f64 {
                    DYNAMICS_TORQUE_NONZEROS
                } else {
                    0.0
                };
            (acc.0 + dim, acc.1 + rows, acc.2 + nnz, acc.3 + dynamics)
        })
    };
    for phase in &plan.phases {
        let raw = phase.duration / settings.time_step;
        let intervals = if raw < 1e15 {
            steps_in_phase(phase.duration, settings.time_step) as f64
        } else {
            raw
        };
        let (w, rows, cone_nnz, dyn_nnz) = block(&phase.active);
        e.knots += intervals;
        e.variables += intervals * (STATE_DIM as f64 + w);
        e.equalities += intervals * STATE_DIM as f64;
        e.inequalities += intervals * (rows + box_rows);
        e.constraint_nonzeros +=
            intervals * (DYNAMICS_STATE_NONZEROS + dyn_nnz + cone_nnz + box_rows);
        // The state block, and on the wrenches a diagonal (alpha_3, alpha_4) and the
        // coupling with the next interval's (a wrench rate term): 2 w bounds both. With
        // simpson the knot's state and wrenches are coupled densely.
        e.cost_nonzeros += intervals
            * if simpson {
                (STATE_DIM as f64 + w) * (STATE_DIM as f64 + w + 1.0) / 2.0
            } else {
                COST_STATE_NONZEROS + 2.0 * w
            };
    }
    // The final knot: its state, the static wrench in the last phase's cones, at rest.
    let last = plan
        .phases
        .last()
        .map(|p| p.active.as_slice())
        .unwrap_or(&[]);
    let (w, rows, cone_nnz, _) = block(last);
    let forces = last.len() as f64;
    e.variables += STATE_DIM as f64 + w;
    e.equalities += 12.0 + 3.0;
    e.inequalities += rows + box_rows;
    e.constraint_nonzeros += FINAL_REST_STATE_NONZEROS
        + forces * (FINAL_REST_FORCE_NONZEROS + DYNAMICS_TORQUE_NONZEROS)
        + 3.0
        + cone_nnz
        + box_rows;
    e.cost_nonzeros += COST_STATE_NONZEROS + w;
    let dimensions = e.variables + e.equalities + e.inequalities;
    e.peak_bytes = BYTES_FIXED
        + BYTES_PER_NONZERO * (e.constraint_nonzeros + e.cost_nonzeros)
        + BYTES_PER_DIMENSION * dimensions;
    e
}

/// The admission check, the one place that decides whether a plan's problem may be
/// built: refuses (INVALID_PLAN) a plan that needs more knots than `settings.max_knots`
/// at `settings.time_step` (field `plan.phases`), then one whose QP would take more than
/// `settings.max_memory_mb`. It counts from the phase durations and the contacts, with
/// nothing allocated per knot, so a hostile plan costs only its message.
/// `TranscribedProblem::new` (hence `Planner::new`) runs it before building anything,
/// and the node runs it on a plan's arrival, so that it never adopts a plan the solver
/// would refuse on every state.
pub fn admit(plan: &ContactPlan, settings: &PlannerSettings) -> Result<SizeEstimate, PlanError> {
    let e = estimate(plan, settings);
    // Counted in floating point first, so that a phase of 1e300 s gives a huge count
    // instead of wrapping one.
    let knots = if e.knots < 1e15 {
        Schedule::knot_count(plan, settings.time_step) as f64
    } else {
        e.knots
    };
    if knots > settings.max_knots as f64 {
        return Err(too_many_knots(
            plan,
            knots,
            settings.time_step,
            settings.max_knots,
        ));
    }
    refuse_above_memory(plan, settings, e)
}

/// Refuses a plan whose estimated peak memory exceeds `settings.max_memory_mb` (the
/// second half of [`admit`]).
pub fn check_budget(
    plan: &ContactPlan,
    settings: &PlannerSettings,
) -> Result<SizeEstimate, PlanError> {
    refuse_above_memory(plan, settings, estimate(plan, settings))
}

fn refuse_above_memory(
    plan: &ContactPlan,
    settings: &PlannerSettings,
    e: SizeEstimate,
) -> Result<SizeEstimate, PlanError> {
    let mb = e.peak_bytes / (1024.0 * 1024.0);
    // NaN (it cannot be, but) is refused too.
    if mb.is_nan() || mb > settings.max_memory_mb {
        let busiest = plan
            .phases
            .iter()
            .map(|p| p.active.len())
            .max()
            .unwrap_or(0);
        return Err(PlanError::new(
            "plan",
            format!(
                "{} phases over {:.3} s, up to {busiest} active contacts",
                plan.phases.len(),
                plan.duration()
            ),
            format!(
                "the QP would have {:.3e} variables, {:.3e} constraints and {:.3e} nonzeros \
                 ({:.0} knots at time_step {} s), an estimated {mb:.0} MB, more than \
                 max_memory_mb = {}; use a longer time_step, fewer contacts or a shorter plan",
                e.variables,
                e.equalities + e.inequalities,
                e.constraint_nonzeros + e.cost_nonzeros,
                e.knots,
                settings.time_step,
                settings.max_memory_mb
            ),
        ));
    }
    Ok(e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transcription::TranscribedProblem;

    #[test]
    fn plans_over_the_knot_budget_are_refused_before_anything_is_built() {
        let (mut plan, _) = crate::test_plans::capture_double_support();
        let settings = PlannerSettings::default();
        assert!(admit(&plan, &settings).is_ok());
        for duration in [1e5, 1e300, f64::MAX] {
            plan.phases[0].duration = duration;
            let e = admit(&plan, &settings).unwrap_err();
            assert_eq!(e.field, "plan.phases");
            assert!(e.reason.contains("max_knots = 5000"), "{e}");
        }
        // Exactly at the budget is allowed: one phase of 1 s at 0.02 s is 51 knots.
        plan.phases.truncate(1);
        plan.phases[0].duration = 1.0;
        let tight = PlannerSettings {
            max_knots: 51,
            ..PlannerSettings::default()
        };
        assert!(admit(&plan, &tight).is_ok());
        let tighter = PlannerSettings {
            max_knots: 50,
            ..PlannerSettings::default()
        };
        let e = admit(&plan, &tighter).unwrap_err();
        assert_eq!(
            e.reason,
            "needs 51 knots at time_step 0.02 s, more than max_knots = 50"
        );
    }

    /// The counts bound what the transcription really builds.
    #[test]
    fn the_estimate_bounds_the_transcribed_problem() {
        for (plan, state) in [
            crate::test_plans::capture_double_support(),
            crate::test_plans::jump(),
        ] {
            for time_step in [0.1, 0.02, 0.013] {
                let settings = PlannerSettings {
                    time_step,
                    ..PlannerSettings::default()
                };
                let e = estimate(&plan, &settings);
                let p = TranscribedProblem::new(&plan, &state, &settings).unwrap();
                assert_eq!(e.knots as usize, p.schedule.knots(), "{}", plan.plan_id);
                assert_eq!(e.variables as usize, p.n_vars(), "{}", plan.plan_id);
                assert!(e.equalities as usize >= p.n_eq);
                assert!(e.equalities as usize <= p.n_eq + 3);
                assert_eq!(e.inequalities as usize, p.n_ineq);
                assert!(e.constraint_nonzeros as usize >= p.a.nzval.len());
                assert!(
                    (e.constraint_nonzeros as usize) < 2 * p.a.nzval.len(),
                    "{} vs {}",
                    e.constraint_nonzeros,
                    p.a.nzval.len()
                );
            }
        }
    }

    #[test]
    fn absurd_plans_are_refused_by_size_not_by_overflow() {
        let (mut plan, _) = crate::test_plans::jump();
        plan.phases[0].duration = 1e300;
        let e = check_budget(&plan, &PlannerSettings::default()).unwrap_err();
        assert_eq!(e.field, "plan");
        assert!(e.reason.contains("max_memory_mb"), "{e}");
        let (plan, _) = crate::test_plans::jump();
        assert!(check_budget(&plan, &PlannerSettings::default()).is_ok());
    }
}
