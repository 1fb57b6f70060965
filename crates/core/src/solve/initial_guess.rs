//! The initial iterate X_0 (eq. 31): the cubic Hermite R_0(t) from the measured
//! (r_0, rdot_0) to (r_f, 0) at the final time, L = 0 along it (so L2 = m R_0 x Rdot_0)
//! and zero wrenches. It need not be feasible; the first QP's step makes it so.

use crate::model::{CentroidalState, ContactPlan, FinalCondition};
use crate::solve::Trajectory;
use crate::transcription::layout::{COM, L2, VEL};
use crate::transcription::{Scaling, Schedule, VariableLayout};
use nalgebra::Vector3;

/// r_f: `final_com` when given; else the mean of the last phase's contact centres,
/// raised along -g by the initial CoM's height above the mean of the first phase with
/// contacts.
pub fn final_com_guess(plan: &ContactPlan, state: &CentroidalState) -> Vector3<f64> {
    match plan.final_condition {
        FinalCondition::Fixed { com } => return com,
        FinalCondition::AtRest { com_hint: Some(c) } => return c,
        FinalCondition::AtRest { com_hint: None } => {}
    }
    let mean = |active: &[usize]| {
        active
            .iter()
            .map(|&c| plan.contacts[c].position)
            .sum::<Vector3<f64>>()
            / active.len() as f64
    };
    let first = plan.phases.iter().find(|p| !p.active.is_empty());
    let last = plan.phases.last().filter(|p| !p.active.is_empty());
    let (Some(first), Some(last)) = (first, last) else {
        return state.com;
    };
    let up = if plan.gravity.norm() > 1e-9 {
        -plan.gravity.normalize()
    } else {
        Vector3::z()
    };
    let height = (state.com - mean(&first.active)).dot(&up);
    mean(&last.active) + up * height
}

/// The cubic Hermite position and velocity at time t of [0, tf].
pub fn cubic(
    r0: Vector3<f64>,
    v0: Vector3<f64>,
    rf: Vector3<f64>,
    vf: Vector3<f64>,
    tf: f64,
    t: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let s = (t / tf).clamp(0.0, 1.0);
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    let d00 = (6.0 * s2 - 6.0 * s) / tf;
    let d10 = 3.0 * s2 - 4.0 * s + 1.0;
    let d01 = (-6.0 * s2 + 6.0 * s) / tf;
    let d11 = 3.0 * s2 - 2.0 * s;
    (
        r0 * h00 + v0 * (h10 * tf) + rf * h01 + vf * (h11 * tf),
        r0 * d00 + v0 * d10 + rf * d01 + vf * d11,
    )
}

/// X_0 in the QP's scaled units.
pub fn initial_iterate(
    plan: &ContactPlan,
    state: &CentroidalState,
    schedule: &Schedule,
    layout: &VariableLayout,
) -> Vec<f64> {
    let mut x = vec![0.0; layout.n_vars()];
    let tf = *schedule.times.last().expect("at least two knots");
    let rf = final_com_guess(plan, state);
    for (j, &t) in schedule.times.iter().enumerate() {
        let (r, v) = cubic(state.com, state.com_velocity, rf, Vector3::zeros(), tf, t);
        let l2 = r.cross(&v);
        let s = layout.state(j);
        for k in 0..3 {
            x[s + L2 + k] = l2[k];
            x[s + COM + k] = r[k];
            x[s + VEL + k] = v[k];
        }
    }
    x
}

/// A warm start for replanning: the previous plan's trajectory, read `time_offset`
/// seconds later (the receding horizon), on the new knots. States between knots follow
/// the held wrench exactly; wrenches are those of the interval containing the time, for
/// the contacts the new knot's mode has (by index: the plan's contacts must be the same);
/// past the previous end, its final rest. Like the cubic, it need not be feasible.
pub fn iterate_from_trajectory(
    plan: &ContactPlan,
    previous: &Trajectory,
    time_offset: f64,
    schedule: &Schedule,
    layout: &VariableLayout,
    scaling: &Scaling,
) -> Vec<f64> {
    let mut x = vec![0.0; layout.n_vars()];
    let m = plan.mass;
    let last = previous.knots() - 1;
    for (j, &t) in schedule.times.iter().enumerate() {
        let tau = t + time_offset;
        // Interval of the previous trajectory holding tau (the last knot past its end).
        let i = previous
            .times
            .partition_point(|&ti| ti <= tau)
            .saturating_sub(1)
            .min(last);
        let (r, v, l) = if i == last {
            (
                previous.com[last],
                previous.com_velocity[last],
                previous.angular_momentum[last],
            )
        } else {
            let s = tau - previous.times[i];
            let f: Vector3<f64> = previous.wrenches[i].iter().map(|w| w.force).sum();
            let a = f / m + plan.gravity;
            let frac = s / (previous.times[i + 1] - previous.times[i]);
            let l = previous.angular_momentum[i] * (1.0 - frac)
                + previous.angular_momentum[i + 1] * frac;
            (
                previous.com[i] + previous.com_velocity[i] * s + a * (s * s / 2.0),
                previous.com_velocity[i] + a * s,
                l,
            )
        };
        let l2 = l / m + r.cross(&v);
        let st = layout.state(j);
        for k in 0..3 {
            x[st + L2 + k] = l2[k];
            x[st + COM + k] = r[k];
            x[st + VEL + k] = v[k];
        }
        for (c, col, dim) in layout.wrenches(j) {
            let Some(w) = previous.wrenches[i].get(c) else {
                continue;
            };
            let w = [w.force, w.torque];
            for k in 0..dim {
                x[col + k] = w[k / 3][k % 3] / scaling.wrench();
            }
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubic_meets_its_boundary_conditions() {
        let r0 = Vector3::new(0.1, 0.2, 0.9);
        let v0 = Vector3::new(0.5, -0.2, 0.1);
        let rf = Vector3::new(1.0, 0.0, 1.0);
        let (a, va) = cubic(r0, v0, rf, Vector3::zeros(), 2.0, 0.0);
        let (b, vb) = cubic(r0, v0, rf, Vector3::zeros(), 2.0, 2.0);
        assert!((a - r0).norm() < 1e-12 && (va - v0).norm() < 1e-12);
        assert!((b - rf).norm() < 1e-12 && vb.norm() < 1e-12);
        // velocity is the derivative of position
        let h = 1e-6;
        let (p1, v1) = cubic(r0, v0, rf, Vector3::zeros(), 2.0, 0.7);
        let (p2, _) = cubic(r0, v0, rf, Vector3::zeros(), 2.0, 0.7 + h);
        assert!(((p2 - p1) / h - v1).norm() < 1e-5);
    }
}
