//! The planned trajectory in physical units, decoded from the QP's scaled vector.

use crate::model::ContactPlan;
use crate::transcription::layout::{COM, FORCE, L2, SURFACE_WRENCH_DIM, TORQUE, VEL};
use crate::transcription::{Scaling, Schedule, VariableLayout};
use nalgebra::Vector3;

/// A wrench in the world frame, torque about its contact's centre.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Wrench {
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
}

#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Trajectory {
    /// Knot times from the plan's start, t_0 = 0.
    pub times: Vec<f64>,
    pub com: Vec<Vector3<f64>>,
    pub com_velocity: Vec<Vector3<f64>>,
    /// About the world origin (L2 of eq. 10).
    pub angular_momentum_origin: Vec<Vector3<f64>>,
    /// About the CoM, exactly L2 - m r x rdot.
    pub angular_momentum: Vec<Vector3<f64>>,
    /// Contact names, the order of `wrenches[j]`.
    pub contact_names: Vec<String>,
    /// Per knot, per contact: zero where inactive. Knot j < p holds the wrench applied
    /// over [t_j, t_j+1]; knot p the static resting wrench.
    pub wrenches: Vec<Vec<Wrench>>,
    /// sum over j < p of dt_j |L_j|^2 (exact L).
    pub angular_momentum_cost: f64,
}

impl Trajectory {
    pub fn decode(
        plan: &ContactPlan,
        schedule: &Schedule,
        layout: &VariableLayout,
        scaling: &Scaling,
        x: &[f64],
    ) -> Self {
        let knots = schedule.knots();
        let m = plan.mass;
        let unit = scaling.wrench();
        let v3 = |i: usize| Vector3::new(x[i], x[i + 1], x[i + 2]);
        let mut t = Trajectory {
            times: schedule.times.clone(),
            com: Vec::with_capacity(knots),
            com_velocity: Vec::with_capacity(knots),
            angular_momentum_origin: Vec::with_capacity(knots),
            angular_momentum: Vec::with_capacity(knots),
            contact_names: plan.contacts.iter().map(|c| c.name.clone()).collect(),
            wrenches: Vec::with_capacity(knots),
            angular_momentum_cost: 0.0,
        };
        for j in 0..knots {
            let s = layout.state(j);
            let (l2, r, v) = (v3(s + L2) * m, v3(s + COM), v3(s + VEL));
            t.com.push(r);
            t.com_velocity.push(v);
            t.angular_momentum_origin.push(l2);
            t.angular_momentum.push(l2 - m * r.cross(&v));
            let mut w = vec![Wrench::default(); plan.contacts.len()];
            for (c, col, dim) in layout.wrenches(j) {
                w[c].force = v3(col + FORCE) * unit;
                if dim == SURFACE_WRENCH_DIM {
                    w[c].torque = v3(col + TORQUE) * unit;
                }
            }
            t.wrenches.push(w);
        }
        t.angular_momentum_cost = t.cost();
        t
    }

    /// sum over j < p of (t_j+1 - t_j) |L_j|^2.
    pub fn cost(&self) -> f64 {
        (0..self.times.len().saturating_sub(1))
            .map(|j| (self.times[j + 1] - self.times[j]) * self.angular_momentum[j].norm_squared())
            .sum()
    }

    pub fn knots(&self) -> usize {
        self.times.len()
    }

    /// max over knots of |com_j - other.com_j|.
    pub fn max_com_difference(&self, other: &Trajectory) -> f64 {
        self.com
            .iter()
            .zip(&other.com)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max)
    }
}
