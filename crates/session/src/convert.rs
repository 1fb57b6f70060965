//! Messages -> validated model (every refusal names the message field and its value),
//! and the planner's results -> messages: the one place where `centroidal_msgs`, which
//! knows nothing of the planner, meets `centroidal_core`.

use centroidal_core::model::{self, ContactKind, FinalCondition, PlanError};
use centroidal_msgs::messages as msg;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::collections::HashMap;

/// Quaternions further than this from unit norm are refused rather than normalised.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;
/// Most phases and contacts a plan may have, so that a hostile plan is refused before
/// anything proportional to it is built.
pub const MAX_PHASES: usize = 100_000;
pub const MAX_CONTACTS: usize = 1_000;
/// Contacts active at once in one phase: a humanoid with hands, knees and elbows on the
/// environment, a hexapod, a robot leaning on several surfaces stay far below it; a plan
/// with hundreds active at once is a mistake, and its QP grows with the count at every knot.
pub const MAX_ACTIVE_CONTACTS: usize = 64;

pub const STANDARD_GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// Physical ranges beyond which a number is a mistake rather than a robot (and would
/// only give the solver numerical trouble): positions within 10 km of the origin,
/// speeds below 1 km/s, masses from 1 g to 1000 t, phases from 0.1 ms.
pub const MAX_POSITION: f64 = 1e4;
pub const MAX_SPEED: f64 = 1e3;
pub const MAX_ANGULAR_MOMENTUM: f64 = 1e6;
pub const MASS_RANGE: (f64, f64) = (1e-3, 1e6);
pub const MAX_CONTACT_SIZE: f64 = 100.0;
pub const MAX_FRICTION: f64 = 100.0;
pub const MAX_NORMAL_FORCE: f64 = 1e9;
pub use centroidal_core::model::plan::MIN_PHASE_DURATION;

fn finite(field: &str, v: f64) -> Result<f64, PlanError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(PlanError::new(field, v, "must be a finite number"))
    }
}

fn positive(field: &str, v: f64) -> Result<f64, PlanError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(PlanError::new(field, v, "must be a finite number > 0"))
    }
}

fn at_most(field: &str, v: f64, max: f64, unit: &str) -> Result<f64, PlanError> {
    let v = finite(field, v)?;
    if v.abs() > max {
        return Err(PlanError::new(
            field,
            v,
            format!("must be within +-{max:e} {unit}"),
        ));
    }
    Ok(v)
}

fn vector(
    field: &str,
    x: f64,
    y: f64,
    z: f64,
    max: f64,
    unit: &str,
) -> Result<Vector3<f64>, PlanError> {
    Ok(Vector3::new(
        at_most(&format!("{field}.x"), x, max, unit)?,
        at_most(&format!("{field}.y"), y, max, unit)?,
        at_most(&format!("{field}.z"), z, max, unit)?,
    ))
}

/// A point message as a vector, unchecked (for messages the node built itself).
pub fn point_of(p: &msg::Point) -> Vector3<f64> {
    Vector3::new(p.x, p.y, p.z)
}

/// A vector message as a vector, unchecked.
pub fn vector_of(v: &msg::Vector3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A vector as a point message.
pub fn point_message(v: Vector3<f64>) -> msg::Point {
    msg::Point {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// A vector as a vector message.
pub fn vector_message(v: Vector3<f64>) -> msg::Vector3 {
    msg::Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// A position in the world (m).
pub fn point(field: &str, p: &msg::Point) -> Result<Vector3<f64>, PlanError> {
    vector(field, p.x, p.y, p.z, MAX_POSITION, "m")
}

/// A vector with its own bound and unit.
pub fn vector3(
    field: &str,
    v: &msg::Vector3,
    max: f64,
    unit: &str,
) -> Result<Vector3<f64>, PlanError> {
    vector(field, v.x, v.y, v.z, max, unit)
}

fn orientation(field: &str, q: &msg::Quaternion) -> Result<UnitQuaternion<f64>, PlanError> {
    for (axis, v) in [("x", q.x), ("y", q.y), ("z", q.z), ("w", q.w)] {
        finite(&format!("{field}.{axis}"), v)?;
    }
    let raw = Quaternion::new(q.w, q.x, q.y, q.z);
    let norm = raw.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(PlanError::new(
            field,
            format!(
                "[x={}, y={}, z={}, w={}] (norm {norm:.6})",
                q.x, q.y, q.z, q.w
            ),
            format!("must be a unit quaternion (within {QUATERNION_NORM_TOLERANCE})"),
        ));
    }
    Ok(UnitQuaternion::from_quaternion(raw))
}

fn contact(i: usize, c: &msg::Contact) -> Result<model::Contact, PlanError> {
    let f = format!("plan.contacts[{i}]");
    if c.name.is_empty() {
        return Err(PlanError::new(
            format!("{f}.name"),
            "\"\"",
            "must not be empty",
        ));
    }
    let kind = match c.contact_type {
        msg::Contact::POINT => ContactKind::Point,
        msg::Contact::SURFACE => ContactKind::Surface,
        other => {
            return Err(PlanError::new(
                format!("{f}.type"),
                other,
                "must be POINT (0) or SURFACE (1)",
            ))
        }
    };
    let position = point(&format!("{f}.pose.position"), &c.pose.position)?;
    let orientation = orientation(&format!("{f}.pose.orientation"), &c.pose.orientation)?;
    let (hx, hy) = match kind {
        ContactKind::Surface => (
            positive(&format!("{f}.half_length_x"), c.half_length_x)
                .and_then(|v| at_most(&format!("{f}.half_length_x"), v, MAX_CONTACT_SIZE, "m"))
                .map_err(|e| degenerate(e, &c.name))?,
            positive(&format!("{f}.half_length_y"), c.half_length_y)
                .and_then(|v| at_most(&format!("{f}.half_length_y"), v, MAX_CONTACT_SIZE, "m"))
                .map_err(|e| degenerate(e, &c.name))?,
        ),
        ContactKind::Point => (0.0, 0.0),
    };
    let mu = positive(&format!("{f}.friction_coefficient"), c.friction_coefficient)
        .and_then(|v| at_most(&format!("{f}.friction_coefficient"), v, MAX_FRICTION, ""))?;
    let fmax = at_most(
        &format!("{f}.max_normal_force"),
        c.max_normal_force,
        MAX_NORMAL_FORCE,
        "N",
    )?;
    if fmax < 0.0 {
        return Err(PlanError::new(
            format!("{f}.max_normal_force"),
            fmax,
            "must be >= 0 (0 means no bound)",
        ));
    }
    Ok(model::Contact {
        name: c.name.clone(),
        kind,
        position,
        orientation,
        half_length_x: hx,
        half_length_y: hy,
        friction_coefficient: mu,
        max_normal_force: (fmax > 0.0).then_some(fmax),
    })
}

fn degenerate(mut e: PlanError, name: &str) -> PlanError {
    e.reason = format!(
        "degenerate rectangle for SURFACE contact '{name}': {}",
        e.reason
    );
    e
}

/// Validates a ContactPlan message into the model, with standard gravity.
pub fn contact_plan(plan: &msg::ContactPlan) -> Result<model::ContactPlan, PlanError> {
    contact_plan_with_gravity(plan, STANDARD_GRAVITY)
}

pub fn contact_plan_with_gravity(
    plan: &msg::ContactPlan,
    gravity: Vector3<f64>,
) -> Result<model::ContactPlan, PlanError> {
    let mass = positive("plan.mass", plan.mass)?;
    if !(MASS_RANGE.0..=MASS_RANGE.1).contains(&mass) {
        return Err(PlanError::new(
            "plan.mass",
            mass,
            format!("must be in [{:e}, {:e}] kg", MASS_RANGE.0, MASS_RANGE.1),
        ));
    }
    if plan.contacts.len() > MAX_CONTACTS {
        return Err(PlanError::new(
            "plan.contacts",
            format!("{} contacts", plan.contacts.len()),
            format!("at most {MAX_CONTACTS} contacts"),
        ));
    }
    if plan.phases.is_empty() {
        return Err(PlanError::new(
            "plan.phases",
            "[]",
            "needs at least one phase",
        ));
    }
    if plan.phases.len() > MAX_PHASES {
        return Err(PlanError::new(
            "plan.phases",
            format!("{} phases", plan.phases.len()),
            format!("at most {MAX_PHASES} phases"),
        ));
    }
    let mut contacts = Vec::with_capacity(plan.contacts.len());
    let mut by_name = HashMap::new();
    for (i, c) in plan.contacts.iter().enumerate() {
        let parsed = contact(i, c)?;
        if by_name.insert(c.name.clone(), i).is_some() {
            return Err(PlanError::new(
                format!("plan.contacts[{i}].name"),
                format!("{:?}", c.name),
                "contact names must be unique",
            ));
        }
        contacts.push(parsed);
    }
    let mut phases = Vec::with_capacity(plan.phases.len());
    for (i, ph) in plan.phases.iter().enumerate() {
        let field = format!("plan.phases[{i}].duration");
        let duration = positive(&field, ph.duration)?;
        if duration < MIN_PHASE_DURATION {
            return Err(PlanError::new(
                field,
                duration,
                format!("must be at least {MIN_PHASE_DURATION} s"),
            ));
        }
        if ph.active_contacts.len() > MAX_ACTIVE_CONTACTS {
            return Err(PlanError::new(
                format!("plan.phases[{i}].active_contacts"),
                format!("{} contacts", ph.active_contacts.len()),
                format!("at most {MAX_ACTIVE_CONTACTS} contacts may be active in one phase"),
            ));
        }
        let mut active = Vec::with_capacity(ph.active_contacts.len());
        for (k, name) in ph.active_contacts.iter().enumerate() {
            let field = format!("plan.phases[{i}].active_contacts[{k}]");
            let Some(&idx) = by_name.get(name) else {
                return Err(PlanError::new(
                    field,
                    format!("{name:?}"),
                    "no contact of that name in plan.contacts",
                ));
            };
            if active.contains(&idx) {
                return Err(PlanError::new(
                    field,
                    format!("{name:?}"),
                    "listed twice in the phase",
                ));
            }
            active.push(idx);
        }
        phases.push(model::ContactPhase { duration, active });
    }
    let final_com = point("plan.final_com", &plan.final_com)?;
    let final_condition = match plan.final_condition {
        msg::ContactPlan::FINAL_AT_REST => FinalCondition::AtRest {
            com_hint: (final_com != Vector3::zeros()).then_some(final_com),
        },
        msg::ContactPlan::FINAL_FIXED => FinalCondition::Fixed { com: final_com },
        other => {
            return Err(PlanError::new(
                "plan.final_condition",
                other,
                "must be FINAL_AT_REST (0) or FINAL_FIXED (1)",
            ))
        }
    };
    let lower = point("plan.com_lower_bound", &plan.com_lower_bound)?;
    let upper = point("plan.com_upper_bound", &plan.com_upper_bound)?;
    let com_box = if lower == Vector3::zeros() && upper == Vector3::zeros() {
        None
    } else {
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            if lower[k] > upper[k] {
                return Err(PlanError::new(
                    format!("plan.com_lower_bound.{axis}"),
                    lower[k],
                    format!("is above plan.com_upper_bound.{axis} = {}", upper[k]),
                ));
            }
        }
        Some((lower, upper))
    };
    Ok(model::ContactPlan {
        plan_id: plan.plan_id.clone(),
        mass,
        gravity,
        contacts,
        phases,
        final_condition,
        com_box,
    })
}

/// Validates a CentroidalState message.
pub fn centroidal_state(state: &msg::CentroidalState) -> Result<model::CentroidalState, PlanError> {
    Ok(model::CentroidalState {
        com: point("state.com", &state.com)?,
        com_velocity: vector3("state.com_velocity", &state.com_velocity, MAX_SPEED, "m/s")?,
        angular_momentum: vector3(
            "state.angular_momentum",
            &state.angular_momentum,
            MAX_ANGULAR_MOMENTUM,
            "kg m^2/s",
        )?,
    })
}

/// A planner iterate as the CentroidalTrajectory message (and the JSON output).
pub fn trajectory_message(
    trajectory: &centroidal_core::solve::Trajectory,
    header: msg::Header,
    plan_id: &str,
    iteration: u32,
    status: centroidal_core::solve::PlanStatus,
    message: &str,
    solve_time: f64,
) -> msg::CentroidalTrajectory {
    msg::CentroidalTrajectory {
        header,
        plan_id: plan_id.to_string(),
        iteration,
        status: status.code(),
        message: message.to_string(),
        angular_momentum_cost: trajectory.angular_momentum_cost,
        solve_time,
        contact_names: trajectory.contact_names.clone(),
        knots: (0..trajectory.knots())
            .map(|j| msg::CentroidalKnot {
                time_from_start: msg::Duration::from_seconds(trajectory.times[j]),
                com: point_message(trajectory.com[j]),
                com_velocity: vector_message(trajectory.com_velocity[j]),
                angular_momentum: vector_message(trajectory.angular_momentum[j]),
                wrenches: trajectory.wrenches[j]
                    .iter()
                    .map(|w| msg::Wrench {
                        force: vector_message(w.force),
                        torque: vector_message(w.torque),
                    })
                    .collect(),
            })
            .collect(),
    }
}

/// A trajectory message with no knots: for INVALID_PLAN, INFEASIBLE and SOLVER_ERROR.
pub fn empty_trajectory_message(
    header: msg::Header,
    plan_id: &str,
    status: centroidal_core::solve::PlanStatus,
    message: &str,
    solve_time: f64,
) -> msg::CentroidalTrajectory {
    msg::CentroidalTrajectory {
        header,
        plan_id: plan_id.to_string(),
        status: status.code(),
        message: message.to_string(),
        solve_time,
        ..Default::default()
    }
}
