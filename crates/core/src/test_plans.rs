//! Plans for the core's unit tests, built in code: the core cannot read scenario files
//! (that is the message layer's job), so these restate two shipped scenarios'
//! geometry (`scenarios/capture_double_support.yaml`, `scenarios/jump.yaml`).

use crate::model::{
    CentroidalState, Contact, ContactKind, ContactPhase, ContactPlan, FinalCondition,
};
use nalgebra::{UnitQuaternion, Vector3};

/// A flat rectangular foot (0.22 x 0.10 m, mu = 0.8) centred at (x, y, 0).
pub fn flat_foot(name: &str, x: f64, y: f64, max_normal_force: Option<f64>) -> Contact {
    Contact {
        name: name.into(),
        kind: ContactKind::Surface,
        position: Vector3::new(x, y, 0.0),
        orientation: UnitQuaternion::identity(),
        half_length_x: 0.11,
        half_length_y: 0.05,
        friction_coefficient: 0.8,
        max_normal_force,
    }
}

/// The 0-step capture in double support: 50 kg, pushed, at rest within 1 s.
pub fn capture_double_support() -> (ContactPlan, CentroidalState) {
    let plan = ContactPlan {
        plan_id: "capture_double_support".into(),
        mass: 50.0,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        contacts: vec![
            flat_foot("left_foot", 0.0, 0.12, None),
            flat_foot("right_foot", 0.0, -0.12, None),
        ],
        phases: vec![ContactPhase {
            duration: 1.0,
            active: vec![0, 1],
        }],
        final_condition: FinalCondition::AtRest { com_hint: None },
        com_box: Some((Vector3::new(-0.5, -0.5, 0.80), Vector3::new(0.5, 0.5, 0.95))),
    };
    let state = CentroidalState {
        com: Vector3::new(0.03, 0.02, 0.9),
        com_velocity: Vector3::new(0.35, 0.15, 0.0),
        angular_momentum: Vector3::zeros(),
    };
    (plan, state)
}

/// The forward jump: push-off, 0.26 s of flight, landing 0.4 m ahead (60 kg).
pub fn jump() -> (ContactPlan, CentroidalState) {
    let limit = Some(1177.0);
    let plan = ContactPlan {
        plan_id: "jump".into(),
        mass: 60.0,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        contacts: vec![
            flat_foot("left_foot_takeoff", 0.0, 0.1, limit),
            flat_foot("right_foot_takeoff", 0.0, -0.1, limit),
            flat_foot("left_foot_landing", 0.4, 0.1, limit),
            flat_foot("right_foot_landing", 0.4, -0.1, limit),
        ],
        phases: vec![
            ContactPhase {
                duration: 0.6,
                active: vec![0, 1],
            },
            ContactPhase {
                duration: 0.26,
                active: vec![],
            },
            ContactPhase {
                duration: 1.0,
                active: vec![2, 3],
            },
        ],
        final_condition: FinalCondition::AtRest { com_hint: None },
        com_box: None,
    };
    let state = CentroidalState {
        com: Vector3::new(0.0, 0.0, 0.85),
        com_velocity: Vector3::zeros(),
        angular_momentum: Vector3::zeros(),
    };
    (plan, state)
}
