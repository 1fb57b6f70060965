//! The assembler: which constraint groups make P1 and P6, stacked as
//! `A X (=, <=) b` with the equalities (eq. 24) first and the inequalities (eq. 27) after.

use super::layout::VariableLayout;
use super::schedule::Schedule;
use super::sparse::Triplets;
use super::{boundary, com_box, cones, dynamics};
use crate::model::{
    contact_wrench_cone, CentroidalState, ContactPlan, LinearCone, PlanError, PlannerSettings,
};
use clarabel::algebra::CscMatrix;
use std::ops::Range;

/// Physical units of the QP variables (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaling {
    pub mass: f64,
    /// Acceleration unit: |g|, or 9.81 m/s^2 without gravity.
    pub accel: f64,
}

impl Scaling {
    pub fn new(plan: &ContactPlan) -> Self {
        let g = plan.gravity.norm();
        Scaling {
            mass: plan.mass,
            accel: if g > 1e-6 { g } else { 9.81 },
        }
    }
    /// Newtons per QP wrench unit.
    pub fn wrench(&self) -> f64 {
        self.mass * self.accel
    }
}

/// What a block of constraint rows stands for, to explain an infeasible plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum GroupKind {
    InitialState,
    Dynamics,
    /// Eq. 25 for one contact.
    ContactWrenchCone(usize),
    /// Eq. 29 and L2 = 0: the final knot at rest, held by the static wrench.
    FinalRest,
    /// Eq. 23's CoM position.
    FinalCom,
    /// The static wrench of the final knot inside the cone of one contact.
    StaticWrenchCone(usize),
    /// Eq. 26.
    ComBox,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ConstraintGroup {
    pub kind: GroupKind,
    /// Phase the rows belong to, where they belong to one.
    pub phase: Option<usize>,
    /// Rows in the stacked matrix.
    pub rows: Range<usize>,
}

/// Rows collected group by group, then stacked.
#[derive(Debug, Default)]
pub struct ConstraintSet {
    pub eq: Triplets,
    pub eq_rhs: Vec<f64>,
    pub ineq: Triplets,
    pub ineq_rhs: Vec<f64>,
    eq_groups: Vec<ConstraintGroup>,
    ineq_groups: Vec<ConstraintGroup>,
}

impl ConstraintSet {
    /// Reserves `n` equality rows and returns the first.
    pub fn equalities(&mut self, n: usize, kind: GroupKind, phase: Option<usize>) -> usize {
        let start = self.eq_rhs.len();
        self.eq_rhs.resize(start + n, 0.0);
        push_group(&mut self.eq_groups, kind, phase, start..start + n);
        start
    }

    /// Reserves `n` inequality rows (`a x <= b`) and returns the first.
    pub fn inequalities(&mut self, n: usize, kind: GroupKind, phase: Option<usize>) -> usize {
        let start = self.ineq_rhs.len();
        self.ineq_rhs.resize(start + n, 0.0);
        push_group(&mut self.ineq_groups, kind, phase, start..start + n);
        start
    }
}

/// Consecutive rows of the same kind and phase share one group entry.
fn push_group(
    groups: &mut Vec<ConstraintGroup>,
    kind: GroupKind,
    phase: Option<usize>,
    rows: Range<usize>,
) {
    if let Some(last) = groups.last_mut() {
        if last.kind == kind && last.phase == phase && last.rows.end == rows.start {
            last.rows.end = rows.end;
            return;
        }
    }
    groups.push(ConstraintGroup { kind, phase, rows });
}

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
        let ConstraintSet {
            eq,
            eq_rhs,
            ineq,
            ineq_rhs,
            eq_groups,
            ineq_groups,
        } = set;
        let mut rows = eq.rows;
        let mut cols = eq.cols;
        let mut vals = eq.vals;
        rows.extend(ineq.rows.iter().map(|r| r + n_eq));
        cols.extend(ineq.cols);
        vals.extend(ineq.vals);
        let a = CscMatrix::new_from_triplets(n_eq + n_ineq, n, rows, cols, vals);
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
