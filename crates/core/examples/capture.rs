//! The planning core as a library, in the README's example: a pushed biped standing on
//! both feet must come to rest within 1 s. Builds against `centroidal-core` alone.
//! `cargo run --release -p centroidal-core --example capture`

use centroidal_core::model::{
    CentroidalState, Contact, ContactKind, ContactPhase, ContactPlan, FinalCondition,
    PlannerSettings,
};
use centroidal_core::solve::{PlanStatus, Planner};
use nalgebra::{UnitQuaternion, Vector3};
use std::ops::ControlFlow;

fn foot(name: &str, y: f64) -> Contact {
    Contact {
        name: name.into(),
        kind: ContactKind::Surface,
        position: Vector3::new(0.0, y, 0.0),
        orientation: UnitQuaternion::identity(), // z axis = the ground's normal
        half_length_x: 0.11,
        half_length_y: 0.05,
        friction_coefficient: 0.8,
        max_normal_force: None,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let plan = ContactPlan {
        plan_id: "capture".into(),
        mass: 50.0,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        contacts: vec![foot("left_foot", 0.12), foot("right_foot", -0.12)],
        phases: vec![ContactPhase {
            duration: 1.0,
            active: vec![0, 1],
        }],
        final_condition: FinalCondition::AtRest { com_hint: None },
        com_box: Some((Vector3::new(-0.5, -0.5, 0.8), Vector3::new(0.5, 0.5, 0.95))),
    };
    let state = CentroidalState {
        com: Vector3::new(0.03, 0.02, 0.9),
        com_velocity: Vector3::new(0.35, 0.15, 0.0),
        angular_momentum: Vector3::zeros(),
    };
    let planner = Planner::new(plan, state, PlannerSettings::default())?;
    let result = planner.solve(|iterate| {
        // Every iterate is dynamically feasible and verified; Break stops the sequence.
        println!(
            "iteration {}: cost {:.3e}",
            iterate.iteration, iterate.trajectory.angular_momentum_cost
        );
        ControlFlow::Continue(())
    });
    println!("{}: {}", result.status.name(), result.message);
    assert_eq!(result.status, PlanStatus::Converged);
    Ok(())
}
