//! Checks a trajectory against the physics directly, in physical units and without the
//! QP's matrices: the discrete dynamics of the chosen integrator, every wrench in its
//! cone (zero where inactive), the initial state, the final rest condition, the CoM box.
//!
//! Figures are scaled so that one tolerance fits every robot: states per unit mass
//! (L / m in m^2/s, r in m, rdot in m/s), wrenches in body weights (N / (m g)).

use super::trajectory::{Trajectory, Wrench};
use crate::model::{contact_wrench_cone, CentroidalState, ContactPlan, FinalCondition, Integrator};
use crate::transcription::Scaling;
use nalgebra::Vector3;

#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct VerificationReport {
    /// Largest mismatch between a knot and the integration of the previous knot with
    /// the interval's wrenches.
    pub dynamics_residual: f64,
    /// Largest cone violation, and the largest wrench on an inactive contact.
    pub cone_violation: f64,
    /// Initial state and final condition (rest, static balance, final CoM).
    pub boundary_error: f64,
    pub com_box_violation: f64,
}

impl VerificationReport {
    pub fn max(&self) -> f64 {
        self.dynamics_residual
            .max(self.cone_violation)
            .max(self.boundary_error)
            .max(self.com_box_violation)
    }

    pub fn passes(&self, tolerance: f64) -> bool {
        self.max() <= tolerance
    }
}

/// Integrates one interval of length `t` with constant (physical) wrenches from
/// (L2 / m, r, rdot); returns (L2 / m, r, rdot) at its end.
pub fn integrate_interval(
    plan: &ContactPlan,
    integrator: Integrator,
    t: f64,
    l2: Vector3<f64>,
    r: Vector3<f64>,
    v: Vector3<f64>,
    wrenches: &[Wrench],
) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let m = plan.mass;
    let g = plan.gravity;
    let (force, torque_origin) = resultant(plan, wrenches);
    let a = force / m + g;
    let tau = torque_origin / m;
    match integrator {
        Integrator::Exact => (
            l2 + tau * t + (r * t + v * (t * t / 2.0) + a * (t * t * t / 6.0)).cross(&g),
            r + v * t + a * (t * t / 2.0),
            v + a * t,
        ),
        Integrator::Euler => (l2 + (tau + r.cross(&g)) * t, r + v * t, v + a * t),
    }
}

/// Sum of forces and sum of moments about the world origin.
pub fn resultant(plan: &ContactPlan, wrenches: &[Wrench]) -> (Vector3<f64>, Vector3<f64>) {
    let mut f = Vector3::zeros();
    let mut tau = Vector3::zeros();
    for (c, w) in plan.contacts.iter().zip(wrenches) {
        f += w.force;
        tau += w.torque + c.position.cross(&w.force);
    }
    (f, tau)
}

pub fn verify(
    plan: &ContactPlan,
    state: &CentroidalState,
    integrator: Integrator,
    active_at: &dyn Fn(usize) -> Vec<usize>,
    traj: &Trajectory,
) -> VerificationReport {
    let m = plan.mass;
    let unit = Scaling::new(plan).wrench();
    let mut report = VerificationReport::default();
    let knots = traj.knots();
    let l2n = |j: usize| traj.angular_momentum_origin[j] / m;

    // The returned L must be L2 - m r x rdot; check it as part of the dynamics.
    for j in 0..knots {
        let l = traj.angular_momentum_origin[j] - m * traj.com[j].cross(&traj.com_velocity[j]);
        report.dynamics_residual = report
            .dynamics_residual
            .max((l - traj.angular_momentum[j]).norm() / m);
    }
    for j in 0..knots.saturating_sub(1) {
        let t = traj.times[j + 1] - traj.times[j];
        let (l2, r, v) = integrate_interval(
            plan,
            integrator,
            t,
            l2n(j),
            traj.com[j],
            traj.com_velocity[j],
            &traj.wrenches[j],
        );
        let err = (l2 - l2n(j + 1))
            .amax()
            .max((r - traj.com[j + 1]).amax())
            .max((v - traj.com_velocity[j + 1]).amax());
        report.dynamics_residual = report.dynamics_residual.max(err);
    }

    let cones: Vec<_> = plan.contacts.iter().map(contact_wrench_cone).collect();
    for j in 0..knots {
        let active = active_at(j);
        for (c, w) in traj.wrenches[j].iter().enumerate() {
            let v = if active.contains(&c) {
                let dim = plan.contacts[c].wrench_dim();
                let full = [
                    w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z,
                ];
                let mut viol = cones[c].violation(&full[..dim]).max(0.0);
                if dim == 3 {
                    viol = viol.max(w.torque.amax());
                }
                viol
            } else {
                w.force.amax().max(w.torque.amax())
            };
            report.cone_violation = report.cone_violation.max(v / unit);
        }
    }

    let x0 = [
        (traj.angular_momentum[0] - state.angular_momentum) / m,
        traj.com[0] - state.com,
        traj.com_velocity[0] - state.com_velocity,
    ];
    let mut boundary = x0.iter().map(|e| e.amax()).fold(0.0, f64::max);
    let p = knots - 1;
    let (f, tau) = resultant(plan, &traj.wrenches[p]);
    boundary = boundary
        .max(traj.com_velocity[p].amax())
        .max((traj.angular_momentum_origin[p] / m).amax())
        .max((f + m * plan.gravity).amax() / unit)
        .max((tau + m * traj.com[p].cross(&plan.gravity)).amax() / unit);
    if let FinalCondition::Fixed { com } = plan.final_condition {
        boundary = boundary.max((traj.com[p] - com).amax());
    }
    report.boundary_error = boundary;

    if let Some((lo, hi)) = plan.com_box {
        for r in &traj.com {
            for k in 0..3 {
                report.com_box_violation =
                    report.com_box_violation.max(lo[k] - r[k]).max(r[k] - hi[k]);
            }
        }
    }
    report
}
