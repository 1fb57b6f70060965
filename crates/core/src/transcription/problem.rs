//! The assembler: which constraint groups make P1 and P6, stacked as
//! `A X (=, <=) b` with the equalities (eq. 24) first and the inequalities (eq. 27) after.

use super::constraint_set::{ConstraintGroup, ConstraintSet, Scaling};
use super::layout::VariableLayout;
use super::schedule::Schedule;
use super::sparse::{csc_from_triplets, Triplets};
use super::{boundary, com_box, cones, dynamics};
use crate::model::{
    contact_wrench_cone, CentroidalState, ContactPlan, LinearCone, PlanError, PlannerSettings,
};
use clarabel::algebra::CscMatrix;

/// The constraints of P1 / P6 for one plan and initial state.
#[derive(Debug)]
pub struct TranscribedProblem {
    pub schedule: Schedule,
    pub layout: VariableLayout,
    pub scaling: Scaling,
    /// World-frame cones in physical units, one per contact of the plan.
    pub cones: Vec<LinearCone>,
    /// [A_eq; A_ineq] in CSC.
    pub a: CscMatrix<f64>,
    pub b: Vec<f64>,
    pub n_eq: usize,
    pub n_ineq: usize,
    pub groups: Vec<ConstraintGroup>,
}

impl TranscribedProblem {
    pub fn new(
        plan: &ContactPlan,
        state: &CentroidalState,
        settings: &PlannerSettings,
    ) -> Result<Self, PlanError> {
        // Before anything is allocated per knot: the knot count, then the memory the QP
        // of those knots would take.
        super::budget::admit(plan, settings)?;
        let schedule = Schedule::new(plan, settings.time_step, settings.max_knots)?;
        let layout = VariableLayout::new(plan, &schedule);
        let scaling = Scaling::new(plan);
        let cones: Vec<LinearCone> = plan.contacts.iter().map(contact_wrench_cone).collect();

        let mut set = ConstraintSet::default();
        let n = layout.n_vars();
        set.eq = Triplets::with_capacity(40 * n);
        set.ineq = Triplets::with_capacity(8 * n);

        boundary::add_initial_state(&mut set, &layout, state, plan.mass);
        dynamics::add_dynamics(
            &mut set,
            plan,
            &schedule,
            &layout,
            settings.integrator,
            &scaling,
        );
        boundary::add_final_condition(&mut set, plan, &schedule, &layout, &scaling);
        cones::add_contact_wrench_cones(&mut set, plan, &cones, &layout, &scaling);
        if let Some((lower, upper)) = plan.com_box {
            com_box::add_com_box(&mut set, &layout, &lower, &upper);
        }

        let n_eq = set.eq_rhs.len();
        let n_ineq = set.ineq_rhs.len();
        let (eq, eq_rhs, ineq, ineq_rhs, eq_groups, ineq_groups) = set.into_parts();
        let mut rows = eq.rows;
        let mut cols = eq.cols;
        let mut vals = eq.vals;
        rows.extend(ineq.rows.iter().map(|r| r + n_eq));
        cols.extend(ineq.cols);
        vals.extend(ineq.vals);
        let a = csc_from_triplets(n_eq + n_ineq, n, &rows, &cols, &vals);
        let mut b = eq_rhs;
        b.extend(ineq_rhs);
        let mut groups = eq_groups;
        groups.extend(ineq_groups.into_iter().map(|mut g| {
            g.rows = g.rows.start + n_eq..g.rows.end + n_eq;
            g
        }));
        Ok(TranscribedProblem {
            schedule,
            layout,
            scaling,
            cones,
            a,
            b,
            n_eq,
            n_ineq,
            groups,
        })
    }

    pub fn n_vars(&self) -> usize {
        self.layout.n_vars()
    }

    /// `b - A x`: the right-hand side of the QP posed in the step from `x`.
    pub fn residual_rhs(&self, x: &[f64]) -> Vec<f64> {
        let mut r = self.b.clone();
        let a = &self.a;
        for (col, &xc) in x.iter().enumerate().take(a.n) {
            if xc == 0.0 {
                continue;
            }
            for k in a.colptr[col]..a.colptr[col + 1] {
                r[a.rowval[k]] -= a.nzval[k] * xc;
            }
        }
        r
    }
}
