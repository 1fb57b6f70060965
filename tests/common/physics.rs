//! Physics checks of a planned trajectory written here from first principles, without
//! the planner's formulation: no L2 = L + m r x rdot state, no closed-form cones, no
//! scaling. A test that passes the planner's trajectories through these checks compares
//! the planner against the Newton-Euler equations and the corners' friction pyramids.
//!
//! - Dynamics, `exact` (zero-order hold): with the wrenches held over [t_j, t_j+1],
//!   m a = sum f + m g is constant, r and rdot follow the parabola, and the angular
//!   momentum about the CoM obeys dL/dt = sum (p_i - r(s)) x f_i + tau_i, so
//!   L+ = L + sum (T tau_i + (T p_i - int r) x f_i) with int r = T r + T^2/2 v + T^3/6 a.
//!   (Gravity acts at the CoM and has no moment about it.)
//! - Dynamics, `euler`: the paper's eqs. 20-21 written out: r+ = r + T v,
//!   v+ = v + T a, L2+ = L2 + T (sum tau_i + p_i x f_i + m r x g) with L2 = L + m r x v.
//! - Cones: each active wrench is within a small distance of the cone spanned by the
//!   corners' inner friction pyramids (non-negative least squares, solved by Clarabel),
//!   and its normal force below `max_normal_force`; inactive wrenches are zero.
//! - Boundary: the initial state; at the end rest (rdot = 0, L = 0) and static balance
//!   (sum f = -m g, sum tau_i + (p_i - r_p) x f_i = 0), and the final CoM if FINAL_FIXED.
//! - The CoM box, and the reported cost sum_j<p T_j |L_j|^2.

use centroidal_core::model::{
    CentroidalState, Contact, ContactKind, ContactPlan, FinalCondition, Integrator,
};
use centroidal_core::solve::Trajectory;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};
use nalgebra::Vector3;

/// The largest violations found, each in the unit its doc says.
#[derive(Debug, Clone, Copy, Default)]
pub struct Violations {
    /// Per interval: |r| m, |rdot| m/s, |L| / m m^2/s.
    pub dynamics: f64,
    /// Distance to the generated cone, in body weights (N / (m |g|)).
    pub cone: f64,
    /// Initial state and end conditions (same units as the dynamics, forces in body weights).
    pub boundary: f64,
    pub com_box: f64,
    /// |reported cost - recomputed cost| / (1 + cost).
    pub cost: f64,
}

impl Violations {
    pub fn max(&self) -> f64 {
        self.dynamics
            .max(self.cone)
            .max(self.boundary)
            .max(self.com_box)
            .max(self.cost)
    }
}

/// World-frame wrench generators of a contact about its centre: the 4 edges of the
/// inner friction pyramid (mu / sqrt 2, docs/conventions.md "Friction") at each corner
/// (the centre for a POINT contact), as [f; corner x f] (forces only for a POINT).
pub fn generators(c: &Contact) -> Vec<Vec<f64>> {
    let rot = c.rotation();
    let mu = c.friction_coefficient / std::f64::consts::SQRT_2;
    let corners: Vec<Vector3<f64>> = match c.kind {
        ContactKind::Point => vec![Vector3::zeros()],
        ContactKind::Surface => [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .iter()
            .map(|(sx, sy)| Vector3::new(sx * c.half_length_x, sy * c.half_length_y, 0.0))
            .collect(),
    };
    let mut out = vec![];
    for corner in &corners {
        for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let f_local = Vector3::new(a * mu, b * mu, 1.0);
            let f = rot * f_local;
            let t = rot * corner.cross(&f_local);
            out.push(match c.kind {
                ContactKind::Point => vec![f.x, f.y, f.z],
                ContactKind::Surface => vec![f.x, f.y, f.z, t.x, t.y, t.z],
            });
        }
    }
    out
}

/// min |G lambda - w| over lambda >= 0: the distance from w to the cone spanned by G.
pub fn distance_to_generated_cone(gens: &[Vec<f64>], w: &[f64]) -> f64 {
    let dim = w.len();
    let k = gens.len();
    // Variables [lambda (k); e (dim)]: G lambda - e = w, lambda >= 0, min |e|^2.
    let n = k + dim;
    let (mut rows, mut cols, mut vals) = (vec![], vec![], vec![]);
    for (j, g) in gens.iter().enumerate() {
        for (i, &gi) in g.iter().enumerate() {
            rows.push(i);
            cols.push(j);
            vals.push(gi);
        }
        rows.push(dim + j);
        cols.push(j);
        vals.push(-1.0);
    }
    for i in 0..dim {
        rows.push(i);
        cols.push(k + i);
        vals.push(-1.0);
    }
    let a = CscMatrix::new_from_triplets(dim + k, n, rows, cols, vals);
    let mut b = w.to_vec();
    b.extend(std::iter::repeat_n(0.0, k));
    let p = CscMatrix::new_from_triplets(n, n, (k..n).collect(), (k..n).collect(), vec![2.0; dim]);
    let q = vec![0.0; n];
    let cones = [
        SupportedConeT::ZeroConeT(dim),
        SupportedConeT::NonnegativeConeT(k),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .build()
        .unwrap();
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).unwrap();
    solver.solve();
    let x = &solver.solution.x;
    (k..n).map(|i| x[i] * x[i]).sum::<f64>().sqrt()
}

/// Phase of each knot interval j < p from the plan's durations (the new phase's at a
/// switching knot), and the last phase for the final knot.
fn knot_phases(plan: &ContactPlan, times: &[f64]) -> Vec<usize> {
    let ends: Vec<f64> = plan
        .phases
        .iter()
        .scan(0.0, |t, p| {
            *t += p.duration;
            Some(*t)
        })
        .collect();
    let last = plan.phases.len() - 1;
    times
        .iter()
        .enumerate()
        .map(|(j, &t)| {
            if j + 1 == times.len() {
                last
            } else {
                let scale = 1e-9 * (1.0 + t.abs());
                ends.iter().position(|&e| t < e - scale).unwrap_or(last)
            }
        })
        .collect()
}

/// Every check of the module docs, on one trajectory.
pub fn check(
    plan: &ContactPlan,
    state: &CentroidalState,
    integrator: Integrator,
    t: &Trajectory,
) -> Violations {
    let m = plan.mass;
    let g = plan.gravity;
    let weight = m * if g.norm() > 1e-6 { g.norm() } else { 9.81 };
    let p = t.knots() - 1;
    let phases = knot_phases(plan, &t.times);
    let mut v = Violations::default();
    let resultant = |j: usize, about: Vector3<f64>| {
        let mut f = Vector3::zeros();
        let mut tau = Vector3::zeros();
        for (c, w) in plan.contacts.iter().zip(&t.wrenches[j]) {
            f += w.force;
            tau += w.torque + (c.position - about).cross(&w.force);
        }
        (f, tau)
    };
    for j in 0..p {
        let dt = t.times[j + 1] - t.times[j];
        let (r, rd, l) = (t.com[j], t.com_velocity[j], t.angular_momentum[j]);
        let (f, _) = resultant(j, Vector3::zeros());
        let a = f / m + g;
        let (r1, v1, l1) = match integrator {
            Integrator::Exact => {
                let int_r = r * dt + rd * (dt * dt / 2.0) + a * (dt * dt * dt / 6.0);
                let mut l1 = l;
                for (c, w) in plan.contacts.iter().zip(&t.wrenches[j]) {
                    l1 += w.torque * dt + (c.position * dt - int_r).cross(&w.force);
                }
                (r + rd * dt + a * (dt * dt / 2.0), rd + a * dt, l1)
            }
            Integrator::Euler => {
                let (_, tau_origin) = resultant(j, Vector3::zeros());
                let l2 = l + m * r.cross(&rd);
                let r1 = r + rd * dt;
                let v1 = rd + a * dt;
                let l2_1 = l2 + (tau_origin + m * r.cross(&g)) * dt;
                (r1, v1, l2_1 - m * r1.cross(&v1))
            }
        };
        v.dynamics = v
            .dynamics
            .max((r1 - t.com[j + 1]).norm())
            .max((v1 - t.com_velocity[j + 1]).norm())
            .max((l1 - t.angular_momentum[j + 1]).norm() / m);
    }
    for (j, &phase) in phases.iter().enumerate() {
        let active = &plan.phases[phase].active;
        for (i, (c, w)) in plan.contacts.iter().zip(&t.wrenches[j]).enumerate() {
            if !active.contains(&i) {
                v.cone = v.cone.max((w.force.norm() + w.torque.norm()) / weight);
                continue;
            }
            let mut wv = vec![w.force.x, w.force.y, w.force.z];
            if c.kind == ContactKind::Surface {
                wv.extend([w.torque.x, w.torque.y, w.torque.z]);
            } else {
                v.cone = v.cone.max(w.torque.norm() / weight);
            }
            let unit: Vec<f64> = wv.iter().map(|x| x / weight).collect();
            v.cone = v
                .cone
                .max(distance_to_generated_cone(&generators(c), &unit));
            if let Some(fmax) = c.max_normal_force {
                v.cone = v
                    .cone
                    .max((w.force.dot(&c.normal()) - fmax).max(0.0) / weight);
            }
        }
        if let Some((lo, hi)) = plan.com_box {
            for k in 0..3 {
                v.com_box = v.com_box.max(lo[k] - t.com[j][k]).max(t.com[j][k] - hi[k]);
            }
        }
    }
    // Boundary conditions.
    let (f_p, tau_p) = resultant(p, t.com[p]);
    v.boundary = [
        (t.com[0] - state.com).norm(),
        (t.com_velocity[0] - state.com_velocity).norm(),
        (t.angular_momentum[0] - state.angular_momentum).norm() / m,
        t.com_velocity[p].norm(),
        t.angular_momentum[p].norm() / m,
        (f_p + m * g).norm() / weight,
        tau_p.norm() / weight,
        match plan.final_condition {
            FinalCondition::Fixed { com } => (t.com[p] - com).norm(),
            FinalCondition::AtRest { .. } => 0.0,
        },
    ]
    .into_iter()
    .fold(0.0, f64::max);
    let cost: f64 = (0..p)
        .map(|j| (t.times[j + 1] - t.times[j]) * t.angular_momentum[j].norm_squared())
        .sum();
    v.cost = (cost - t.angular_momentum_cost).abs() / (1.0 + cost);
    v
}
