//! Trajectories of a chosen size, as the delivery tests and benches send them, shared
//! like [`super::peers`]: the tests reach it as `node_support::trajectories`, the
//! benches with `#[path = "../tests/node_support/trajectories.rs"] mod trajectories;`.
//! It uses nothing else of node_support.
#![allow(dead_code)] // each test crate and bench uses its own subset

use centroidal_msgs::{cdr, messages as msg};

/// A trajectory of `knots` knots with `contacts` contacts, its values all distinct, so
/// that a fragment misplaced or lost shows in the comparison.
pub fn trajectory(plan_id: &str, knots: usize, contacts: usize) -> msg::CentroidalTrajectory {
    let v = |a: f64| msg::Vector3 {
        x: a.sin(),
        y: a.cos(),
        z: a,
    };
    let knot = |k: usize| {
        let t = k as f64 * 0.005;
        msg::CentroidalKnot {
            time_from_start: msg::Duration::from_seconds(t),
            com: msg::Point {
                x: t,
                y: -t,
                z: 0.9,
            },
            com_velocity: v(t),
            angular_momentum: v(2.0 * t),
            wrenches: (0..contacts)
                .map(|c| msg::Wrench {
                    force: v(t + c as f64),
                    torque: v(t - c as f64),
                })
                .collect(),
        }
    };
    msg::CentroidalTrajectory {
        plan_id: plan_id.into(),
        contact_names: (0..contacts).map(|c| format!("contact_{c}")).collect(),
        knots: (0..knots).map(knot).collect(),
        ..Default::default()
    }
}

/// How many knots of [`trajectory`] make about `bytes` serialized bytes (one at least).
pub fn knots_for(bytes: usize, contacts: usize) -> usize {
    let size = |knots| cdr::to_cdr(&trajectory("x", knots, contacts)).len();
    let per_knot = size(2) - size(1);
    (bytes.saturating_sub(size(0)) / per_knot).max(1)
}

/// A [`trajectory`] of about `bytes` serialized bytes.
pub fn big_trajectory(plan_id: &str, bytes: usize, contacts: usize) -> msg::CentroidalTrajectory {
    trajectory(plan_id, knots_for(bytes, contacts), contacts)
}
