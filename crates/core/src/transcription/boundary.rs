//! Boundary conditions: the measured initial state (eq. 22) and the end at rest, either
//! anywhere the last mode holds statically (eq. 29 with L2 = 0, eq. 18) or at a given
//! CoM (eq. 23).

use super::constraint_set::{ConstraintSet, GroupKind, Scaling};
use super::dynamics::skew;
use super::layout::{VariableLayout, COM, FORCE, L2, STATE_DIM, SURFACE_WRENCH_DIM, TORQUE, VEL};
use super::schedule::Schedule;
use crate::model::{CentroidalState, ContactPlan, FinalCondition};

/// x_0 = x_init with L2 = L + m r x rdot (eq. 10), per unit mass.
pub fn add_initial_state(
    set: &mut ConstraintSet,
    layout: &VariableLayout,
    state: &CentroidalState,
    mass: f64,
) {
    let row = set.equalities(STATE_DIM, GroupKind::InitialState, Some(0));
    let x0 = layout.state(0);
    let l2 = state.angular_momentum / mass + state.com.cross(&state.com_velocity);
    for k in 0..3 {
        set.eq.push(row + L2 + k, x0 + L2 + k, 1.0);
        set.eq.push(row + COM + k, x0 + COM + k, 1.0);
        set.eq.push(row + VEL + k, x0 + VEL + k, 1.0);
        set.eq_rhs[row + L2 + k] = l2[k];
        set.eq_rhs[row + COM + k] = state.com[k];
        set.eq_rhs[row + VEL + k] = state.com_velocity[k];
    }
}

/// The final knot p is a fixed point of the dynamics (eq. 29): rdot_p = 0, L2_p = 0,
/// and its static wrench (in the last phase's cones) cancels gravity and its moment:
/// ```text
/// s sum f_i = -g,   s sum(tau_i + p_i x f_i) - [g]x r_p = 0
/// ```
/// FINAL_FIXED adds r_p = r_f (eq. 23).
///
/// Rows of the final rest group, in order: rdot_p = 0, L2_p = 0, force balance, moment
/// balance about the origin.
pub const REST_VELOCITY: usize = 0;
pub const REST_MOMENTUM: usize = 3;
pub const REST_FORCE_BALANCE: usize = 6;
pub const REST_MOMENT_BALANCE: usize = 9;
pub const FINAL_REST_ROWS: usize = 12;

pub fn add_final_condition(
    set: &mut ConstraintSet,
    plan: &ContactPlan,
    schedule: &Schedule,
    layout: &VariableLayout,
    scaling: &Scaling,
) {
    let p = schedule.last();
    let xp = layout.state(p);
    let s = scaling.accel;
    let g = plan.gravity;
    let phase = Some(layout.knot_phase(p));
    let row = set.equalities(FINAL_REST_ROWS, GroupKind::FinalRest, phase);
    for k in 0..3 {
        set.eq.push(row + REST_VELOCITY + k, xp + VEL + k, 1.0);
        set.eq.push(row + REST_MOMENTUM + k, xp + L2 + k, 1.0);
        set.eq_rhs[row + REST_FORCE_BALANCE + k] = -g[k];
    }
    set.eq
        .push_block3(row + REST_MOMENT_BALANCE, xp + COM, &(-skew(&g)));
    for (contact, col, dim) in layout.wrenches(p) {
        let pos = plan.contacts[contact].position;
        set.eq
            .push_identity3(row + REST_FORCE_BALANCE, col + FORCE, s);
        set.eq
            .push_block3(row + REST_MOMENT_BALANCE, col + FORCE, &(skew(&pos) * s));
        if dim == SURFACE_WRENCH_DIM {
            set.eq
                .push_identity3(row + REST_MOMENT_BALANCE, col + TORQUE, s);
        }
    }
    if let FinalCondition::Fixed { com } = plan.final_condition {
        let row = set.equalities(3, GroupKind::FinalCom, phase);
        for k in 0..3 {
            set.eq.push(row + k, xp + COM + k, 1.0);
            set.eq_rhs[row + k] = com[k];
        }
    }
}
