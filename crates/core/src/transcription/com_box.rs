//! Kinematic limits as a world-frame box on the CoM at every knot (eq. 26).

use super::constraint_set::{ConstraintSet, GroupKind};
use super::layout::{VariableLayout, COM};
use nalgebra::Vector3;

pub fn add_com_box(
    set: &mut ConstraintSet,
    layout: &VariableLayout,
    lower: &Vector3<f64>,
    upper: &Vector3<f64>,
) {
    for j in 0..layout.knots {
        let row = set.inequalities(6, GroupKind::ComBox, Some(layout.knot_phase(j)));
        let x = layout.state(j) + COM;
        for k in 0..3 {
            set.ineq.push(row + k, x + k, 1.0);
            set.ineq_rhs[row + k] = upper[k];
            set.ineq.push(row + 3 + k, x + k, -1.0);
            set.ineq_rhs[row + 3 + k] = -lower[k];
        }
    }
}
