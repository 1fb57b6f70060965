//! No input panics the planner: random extreme values in every numeric field of a plan,
//! a state and the settings go through validation and, when accepted, through P6.

use centroidal_core::model::PlannerSettings;
use centroidal_core::solve::{PlanStatus, Planner};
use centroidal_msgs::messages as msg;
use centroidal_session::convert;
use std::ops::ControlFlow;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    fn pick<T: Copy>(&mut self, v: &[T]) -> T {
        v[(self.next() % v.len() as u64) as usize]
    }
}

const EXTREMES: [f64; 14] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    0.0,
    -0.0,
    -1.0,
    1e-300,
    -1e-300,
    1e300,
    -1e300,
    5e-324,
    1e6,
    1e-9,
    0.5,
];

fn base() -> (msg::ContactPlan, msg::CentroidalState) {
    let foot = |name: &str, y: f64| msg::Contact {
        name: name.into(),
        contact_type: msg::Contact::SURFACE,
        pose: msg::Pose {
            position: msg::Point { x: 0.0, y, z: 0.0 },
            ..Default::default()
        },
        half_length_x: 0.1,
        half_length_y: 0.05,
        friction_coefficient: 0.8,
        max_normal_force: 0.0,
    };
    let plan = msg::ContactPlan {
        plan_id: "fuzz".into(),
        mass: 40.0,
        contacts: vec![foot("l", 0.1), foot("r", -0.1)],
        phases: vec![
            msg::ContactPhase {
                duration: 0.3,
                active_contacts: vec!["l".into(), "r".into()],
            },
            msg::ContactPhase {
                duration: 0.1,
                active_contacts: vec![],
            },
            msg::ContactPhase {
                duration: 0.3,
                active_contacts: vec!["l".into()],
            },
        ],
        ..Default::default()
    };
    let state = msg::CentroidalState {
        com: msg::Point {
            x: 0.0,
            y: 0.0,
            z: 0.8,
        },
        ..Default::default()
    };
    (plan, state)
}

/// Every numeric field a peer controls, as a mutable reference.
fn fields<'a>(
    plan: &'a mut msg::ContactPlan,
    state: &'a mut msg::CentroidalState,
) -> Vec<&'a mut f64> {
    let mut v: Vec<&mut f64> = vec![&mut plan.mass];
    for c in plan.contacts.iter_mut() {
        let p = &mut c.pose;
        v.extend([&mut p.position.x, &mut p.position.y, &mut p.position.z]);
        v.extend([
            &mut p.orientation.x,
            &mut p.orientation.y,
            &mut p.orientation.z,
            &mut p.orientation.w,
        ]);
        v.extend([
            &mut c.half_length_x,
            &mut c.half_length_y,
            &mut c.friction_coefficient,
            &mut c.max_normal_force,
        ]);
    }
    for ph in plan.phases.iter_mut() {
        v.push(&mut ph.duration);
    }
    v.extend([
        &mut plan.final_com.x,
        &mut plan.final_com.y,
        &mut plan.final_com.z,
    ]);
    v.extend([
        &mut plan.com_lower_bound.x,
        &mut plan.com_lower_bound.z,
        &mut plan.com_upper_bound.x,
        &mut plan.com_upper_bound.z,
    ]);
    v.extend([
        &mut state.com.x,
        &mut state.com.z,
        &mut state.com_velocity.y,
        &mut state.angular_momentum.x,
    ]);
    v
}

#[test]
fn extreme_values_never_panic() {
    let mut rng = Rng(7);
    let mut statuses = std::collections::BTreeMap::new();
    for case in 0..300 {
        let (mut plan, mut state) = base();
        let n_mut = 1 + (rng.next() % 3) as usize;
        for _ in 0..n_mut {
            let mut f = fields(&mut plan, &mut state);
            let i = (rng.next() % f.len() as u64) as usize;
            *f[i] = rng.pick(&EXTREMES);
        }
        if rng.next().is_multiple_of(4) {
            plan.final_condition = rng.pick(&[0u8, 1, 2, 255]);
        }
        let mut settings = PlannerSettings {
            time_step: 0.05,
            max_iterations: 3,
            max_knots: 2000,
            ..Default::default()
        };
        settings.weight_wrench = rng.pick(&[0.0, 1e-3, 1e6]);
        let outcome = std::panic::catch_unwind(|| {
            let plan = match convert::contact_plan(&plan) {
                Ok(p) => p,
                Err(e) => return format!("INVALID_PLAN ({})", e.field),
            };
            let state = match convert::centroidal_state(&state) {
                Ok(s) => s,
                Err(e) => return format!("INVALID_PLAN ({})", e.field),
            };
            match Planner::new(plan, state, settings) {
                Err(e) => format!("INVALID_PLAN ({})", e.field),
                Ok(p) => {
                    let r = p.solve(|_| ControlFlow::Continue(()));
                    if matches!(r.status, PlanStatus::Converged | PlanStatus::IterationLimit) {
                        // Whatever is returned as a trajectory must be verified.
                        assert!(p.verify(&r.best().unwrap().trajectory).passes(1e-6));
                    }
                    // Inputs inside the validated ranges are for the solver to handle.
                    assert_ne!(r.status, PlanStatus::SolverError, "{}", r.message);
                    r.status.name().to_string()
                }
            }
        });
        match outcome {
            Ok(s) => *statuses.entry(s).or_insert(0) += 1,
            Err(_) => panic!("case {case} panicked: plan {plan:?} state {state:?}"),
        }
    }
    println!("{statuses:#?}");
    // The sweep reaches validation failures and solved plans alike.
    assert!(statuses.keys().any(|k| k.starts_with("INVALID_PLAN")));
    assert!(statuses
        .keys()
        .any(|k| k == "CONVERGED" || k == "ITERATION_LIMIT"));
}
