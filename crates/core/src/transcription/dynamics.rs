//! The affine centroidal dynamics in L2 = L + m r x rdot (eq. 15a), discretised per
//! knot interval with the wrenches held constant: `exact` (zero-order hold) or the
//! paper's forward Euler (eqs. 20-21). Only the active contacts of the interval's
//! mode contribute (B_delta of eq. 52).

use super::constraint_set::{ConstraintSet, GroupKind, Scaling};
use super::layout::{VariableLayout, COM, FORCE, L2, STATE_DIM, SURFACE_WRENCH_DIM, TORQUE, VEL};
use super::schedule::Schedule;
use crate::model::{ContactPlan, Integrator};
use nalgebra::{Matrix3, Vector3};

/// Skew matrix: `skew(a) * b = a x b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Nine rows per interval, in scaled units (l = L2/m, wrenches w / (m s)):
/// ```text
/// l+ - l - T s sum(tau_i + p_i x f_i) + [g]x (T r + c T^2/2 v + c T^3/6 s sum f_i) = 0
/// r+ - r - T v - c T^2/2 s sum f_i = c T^2/2 g
/// v+ - v - T s sum f_i = T g
/// ```
/// with c = 1 for `exact` and c = 0 for `euler`.
pub fn add_dynamics(
    set: &mut ConstraintSet,
    plan: &ContactPlan,
    schedule: &Schedule,
    layout: &VariableLayout,
    integrator: Integrator,
    scaling: &Scaling,
) {
    let g = plan.gravity;
    let gx = skew(&g);
    let s = scaling.accel;
    let c = match integrator {
        Integrator::Exact => 1.0,
        Integrator::Euler => 0.0,
    };
    for j in 0..schedule.last() {
        let t = schedule.step(j);
        let row = set.equalities(STATE_DIM, GroupKind::Dynamics, Some(layout.knot_phase(j)));
        let (x0, x1) = (layout.state(j), layout.state(j + 1));
        let eq = &mut set.eq;
        // l row
        eq.push_identity3(row + L2, x1 + L2, 1.0);
        eq.push_identity3(row + L2, x0 + L2, -1.0);
        eq.push_block3(row + L2, x0 + COM, &(gx * t));
        eq.push_block3(row + L2, x0 + VEL, &(gx * (c * t * t / 2.0)));
        // r row
        eq.push_identity3(row + COM, x1 + COM, 1.0);
        eq.push_identity3(row + COM, x0 + COM, -1.0);
        eq.push_identity3(row + COM, x0 + VEL, -t);
        // v row
        eq.push_identity3(row + VEL, x1 + VEL, 1.0);
        eq.push_identity3(row + VEL, x0 + VEL, -1.0);
        for (contact, col, dim) in layout.wrenches(j) {
            let p = plan.contacts[contact].position;
            // force columns
            let l_f = -skew(&p) * (t * s) + gx * (c * t * t * t / 6.0 * s);
            eq.push_block3(row + L2, col + FORCE, &l_f);
            eq.push_identity3(row + COM, col + FORCE, -c * t * t / 2.0 * s);
            eq.push_identity3(row + VEL, col + FORCE, -t * s);
            if dim == SURFACE_WRENCH_DIM {
                eq.push_identity3(row + L2, col + TORQUE, -t * s);
            }
        }
        let rhs = &mut set.eq_rhs;
        for k in 0..3 {
            rhs[row + COM + k] = c * t * t / 2.0 * g[k];
            rhs[row + VEL + k] = t * g[k];
        }
    }
}
