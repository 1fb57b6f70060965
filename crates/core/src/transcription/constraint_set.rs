//! What every constraint group of the transcription writes into, and how its rows are
//! labelled: a leaf module, so that the constraint files (dynamics, cones, boundary,
//! com_box) and the assembler that calls them (`problem.rs`) do not import each other.

use super::sparse::Triplets;
use crate::model::ContactPlan;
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
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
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
    /// The rows collected so far: (equalities, their right-hand side, inequalities,
    /// theirs, equality groups, inequality groups), each numbered from 0.
    #[allow(clippy::type_complexity)]
    pub fn into_parts(
        self,
    ) -> (
        Triplets,
        Vec<f64>,
        Triplets,
        Vec<f64>,
        Vec<ConstraintGroup>,
        Vec<ConstraintGroup>,
    ) {
        (
            self.eq,
            self.eq_rhs,
            self.ineq,
            self.ineq_rhs,
            self.eq_groups,
            self.ineq_groups,
        )
    }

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
