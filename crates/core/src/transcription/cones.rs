//! Every active contact's wrench inside its contact wrench cone at every knot interval
//! (eqs. 25, 52), and the final knot's static wrench inside the last mode's cones.
//! Inactive contacts have no variables at all (P6), which is eq. 48 by construction.

use super::constraint_set::{ConstraintSet, GroupKind, Scaling};
use super::layout::VariableLayout;
use crate::model::{ContactPlan, LinearCone};

pub fn add_contact_wrench_cones(
    set: &mut ConstraintSet,
    plan: &ContactPlan,
    cones: &[LinearCone],
    layout: &VariableLayout,
    scaling: &Scaling,
) {
    let last = layout.knots - 1;
    let unit = scaling.wrench();
    let _ = plan;
    for j in 0..layout.knots {
        let phase = Some(layout.knot_phase(j));
        for (contact, col, dim) in layout.wrenches(j) {
            let cone = &cones[contact];
            let kind = if j == last {
                GroupKind::StaticWrenchCone(contact)
            } else {
                GroupKind::ContactWrenchCone(contact)
            };
            let row = set.inequalities(cone.a.nrows(), kind, phase);
            for r in 0..cone.a.nrows() {
                for k in 0..dim {
                    set.ineq.push(row + r, col + k, cone.a[(r, k)]);
                }
                set.ineq_rhs[row + r] = cone.b[r] / unit;
            }
        }
    }
}
