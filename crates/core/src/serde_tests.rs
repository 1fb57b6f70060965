//! The `serde` feature: the settings, plans, states and results through serde_json and
//! back, and the names a user reads in the JSON (the settings' own names, nalgebra's
//! vectors as arrays). Strict: unknown and missing keys are refused.
//!
//! serde_json's default number parser (without its `float_roundtrip` feature) may read
//! a 17-digit float back one unit in the last place off, so the solver's outputs are
//! compared as JSON trees with every number equal or one ULP apart; the plans and
//! settings, whose numbers are short decimals, are compared with `==`.

use crate::model::{
    CentroidalState, Contact, ContactKind, ContactPhase, ContactPlan, CostQuadrature,
    FinalCondition, Integrator, Method, PlannerSettings, SettingValue,
};
use crate::solve::{
    capturability, capture_region_until, capture_region_with, plan, CaptureRegion,
    CaptureRegionOptions, PlanResult, PlanStatus, Slice, Trajectory,
};
use crate::test_plans;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::{json, Value};
use std::fmt::Debug;
use std::ops::ControlFlow;

/// `value` to JSON text and back, asserting equality; the JSON tree is returned.
fn round_trip_eq<T: Serialize + DeserializeOwned + PartialEq + Debug>(value: &T) -> Value {
    let text = serde_json::to_string(value).unwrap();
    let back: T = serde_json::from_str(&text).unwrap();
    assert_eq!(&back, value, "{text}");
    serde_json::from_str(&text).unwrap()
}

/// `value` to JSON text and back; the tree of what came back must be that of `value`
/// with every float equal or one ULP apart. Returns the tree of `value` (exact: no text
/// in between) and what came back.
fn round_trip_close<T: Serialize + DeserializeOwned>(value: &T) -> (Value, T) {
    let text = serde_json::to_string(value).unwrap();
    let back: T = serde_json::from_str(&text).unwrap_or_else(|e| {
        let at = text.len().min(e.column().saturating_sub(1));
        let from = text[..at]
            .char_indices()
            .rev()
            .nth(200)
            .map_or(0, |(i, _)| i);
        panic!("{e}, after ...{}", &text[from..at])
    });
    let (original, read) = (
        serde_json::to_value(value).unwrap(),
        serde_json::to_value(&back).unwrap(),
    );
    assert_close(&original, &read, "$");
    (original, back)
}

fn assert_close(a: &Value, b: &Value, path: &str) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) if x.is_f64() || y.is_f64() => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            let ulps = (x.to_bits() as i64)
                .wrapping_sub(y.to_bits() as i64)
                .unsigned_abs();
            assert!(x == y || ulps <= 1, "{path}: {x:e} came back as {y:e}");
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}: length");
            for (i, (x, y)) in x.iter().zip(y).enumerate() {
                assert_close(x, y, &format!("{path}[{i}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(
                x.keys().collect::<Vec<_>>(),
                y.keys().collect::<Vec<_>>(),
                "{path}: keys"
            );
            for (k, x) in x {
                assert_close(x, &y[k], &format!("{path}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

/// The settings keep the names of docs/settings.md: the keys are the setting names,
/// the numbers numbers, the choices the texts the settings table reads and writes.
#[test]
fn serde_settings_round_trip_under_their_setting_names() {
    let defaults = PlannerSettings::default();
    let other = PlannerSettings {
        time_step: 0.01,
        integrator: Integrator::Euler,
        cost_quadrature: CostQuadrature::Simpson,
        method: Method::Sequence,
        max_solve_time: 2.5,
        ..PlannerSettings::default()
    };
    for settings in [defaults, other] {
        let json = round_trip_eq(&settings);
        let mut keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        keys.sort_unstable();
        let mut names: Vec<&str> = PlannerSettings::names().collect();
        names.sort_unstable();
        assert_eq!(keys, names, "the JSON keys are the setting names");
        for name in PlannerSettings::names() {
            let expected = match settings.get(name).unwrap() {
                SettingValue::Float(v) => json!(v),
                SettingValue::Int(v) => json!(v),
                SettingValue::Bool(v) => json!(v),
                SettingValue::Text(v) => json!(v),
            };
            assert_eq!(json[name], expected, "{name}");
        }
    }
    let json = serde_json::to_value(PlannerSettings::default()).unwrap();
    assert!(json["time_step"].is_f64());
    assert_eq!(json["time_step"].as_f64(), Some(0.02));
    assert_eq!(json["max_iterations"].as_u64(), Some(30));
    assert_eq!(json["method"], "gauss_newton");
    assert_eq!(json["integrator"], "exact");
}

/// Strict: a misspelt key, a missing key or an unknown choice is an error, not a
/// default.
#[test]
fn serde_settings_refuse_unknown_missing_and_misspelt() {
    let good = serde_json::to_value(PlannerSettings::default()).unwrap();
    let read = |v: &Value| serde_json::from_value::<PlannerSettings>(v.clone());
    assert!(read(&good).is_ok());
    let mut extra = good.clone();
    extra["time_stpe"] = json!(0.01);
    let e = read(&extra).unwrap_err().to_string();
    assert!(e.contains("time_stpe"), "{e}");
    let mut missing = good.clone();
    missing.as_object_mut().unwrap().remove("tolerance");
    let e = read(&missing).unwrap_err().to_string();
    assert!(e.contains("tolerance"), "{e}");
    let mut choice = good.clone();
    choice["method"] = json!("GaussNewton");
    assert!(read(&choice).is_err());
    let mut text = good;
    text["time_step"] = json!("0.02");
    assert!(read(&text).is_err());
}

/// A point contact on a tilted surface, a fixed final CoM: the variants the shipped
/// test plans do not have.
fn tilted_point_plan() -> (ContactPlan, CentroidalState) {
    let (mut plan, mut state) = test_plans::capture_double_support();
    plan.plan_id = "tilted_point".into();
    plan.contacts.push(Contact {
        name: "hand".into(),
        kind: ContactKind::Point,
        position: Vector3::new(0.5, 0.0, 1.25),
        // Exactly unit: 120 degrees about (1, 1, 1).
        orientation: UnitQuaternion::from_quaternion(Quaternion::new(0.5, 0.5, 0.5, 0.5)),
        half_length_x: 0.0,
        half_length_y: 0.0,
        friction_coefficient: 0.5,
        max_normal_force: Some(200.0),
    });
    plan.phases.push(ContactPhase {
        duration: 0.25,
        active: vec![0, 2],
    });
    plan.final_condition = FinalCondition::Fixed {
        com: Vector3::new(0.0, 0.05, 0.875),
    };
    state.angular_momentum = Vector3::new(0.5, -0.25, 0.125);
    (plan, state)
}

/// The shipped-like plans and their states come back equal, in the layout a user
/// reads: field names as in the structs, vectors as [x, y, z], quaternions as
/// nalgebra's [x, y, z, w], enums by snake_case name.
#[test]
fn serde_plans_and_states_round_trip() {
    let mut plan_with_hint = test_plans::jump();
    plan_with_hint.0.final_condition = FinalCondition::AtRest {
        com_hint: Some(Vector3::new(0.4, 0.0, 0.85)),
    };
    for (plan, state) in [
        test_plans::capture_double_support(),
        test_plans::jump(),
        plan_with_hint,
        tilted_point_plan(),
    ] {
        let json = round_trip_eq(&plan);
        assert_eq!(json["plan_id"], plan.plan_id.as_str());
        assert_eq!(
            json["contacts"].as_array().unwrap().len(),
            plan.contacts.len()
        );
        round_trip_eq(&state);
    }
    let (plan, state) = test_plans::capture_double_support();
    let json = serde_json::to_value(&plan).unwrap();
    let foot = &json["contacts"][0];
    assert_eq!(foot["name"], "left_foot");
    assert_eq!(foot["kind"], "surface");
    assert_eq!(foot["position"], json!([0.0, 0.12, 0.0]));
    assert_eq!(foot["orientation"], json!([0.0, 0.0, 0.0, 1.0]));
    assert_eq!(foot["max_normal_force"], Value::Null);
    assert_eq!(json["phases"], json!([{"duration": 1.0, "active": [0, 1]}]));
    assert_eq!(
        json["final_condition"],
        json!({"at_rest": {"com_hint": null}})
    );
    assert_eq!(
        json["com_box"],
        json!([[-0.5, -0.5, 0.8], [0.5, 0.5, 0.95]])
    );
    assert_eq!(json["gravity"], json!([0.0, 0.0, -9.81]));
    assert_eq!(
        serde_json::to_value(state).unwrap(),
        json!({"com": [0.03, 0.02, 0.9], "com_velocity": [0.35, 0.15, 0.0],
               "angular_momentum": [0.0, 0.0, 0.0]})
    );
    let (tilted, _) = tilted_point_plan();
    let json = serde_json::to_value(&tilted).unwrap();
    assert_eq!(json["contacts"][2]["kind"], "point");
    assert_eq!(
        json["contacts"][2]["orientation"],
        json!([0.5, 0.5, 0.5, 0.5])
    );
    assert_eq!(
        json["final_condition"],
        json!({"fixed": {"com": [0.0, 0.05, 0.875]}})
    );
    // Strict here too.
    let mut typo = serde_json::to_value(&plan).unwrap();
    typo["contacts"][0]["frictoin_coefficient"] = json!(0.8);
    assert!(serde_json::from_value::<ContactPlan>(typo).is_err());
}

/// A solved trajectory, the whole result (history, verification, the multipliers a
/// replan starts from) and P1's answer come back, number for number.
#[test]
fn serde_solved_trajectory_and_result_round_trip() {
    let (p, state) = test_plans::capture_double_support();
    let settings = PlannerSettings {
        time_step: 0.05,
        ..PlannerSettings::default()
    };
    let result = plan(p.clone(), state, settings.clone(), |_| {
        ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(result.status, PlanStatus::Converged, "{}", result.message);
    let best = result.best().expect("converged");
    let trajectory = &best.trajectory;
    assert_eq!(trajectory.knots(), 21);
    let (json, back) = round_trip_close(trajectory);
    // Knot for knot, as the struct has it.
    let Trajectory {
        times,
        com,
        com_velocity,
        angular_momentum_origin,
        angular_momentum,
        contact_names,
        wrenches,
        angular_momentum_cost,
    } = &back;
    assert_eq!(times.len(), trajectory.times.len());
    assert_eq!(com.len(), trajectory.com.len());
    assert_eq!(com_velocity.len(), trajectory.com_velocity.len());
    assert_eq!(angular_momentum_origin.len(), trajectory.knots());
    assert_eq!(angular_momentum.len(), trajectory.knots());
    assert_eq!(contact_names, &trajectory.contact_names);
    assert_eq!(wrenches.len(), trajectory.knots());
    assert!(back.max_com_difference(trajectory) < 1e-15);
    assert!((angular_momentum_cost - trajectory.angular_momentum_cost).abs() <= 1e-15);
    assert_eq!(json["times"][0], json!(0.0));
    assert_eq!(json["times"][20].as_f64(), Some(trajectory.times[20]));
    assert_eq!(json["contact_names"], json!(["left_foot", "right_foot"]));
    let w = &json["wrenches"][0][0];
    assert_eq!(w["force"].as_array().unwrap().len(), 3);
    assert_eq!(w["torque"].as_array().unwrap().len(), 3);

    let (json, back): (Value, PlanResult) = round_trip_close(&result);
    assert_eq!(json["status"], "CONVERGED");
    assert_eq!(json["method"], "gauss_newton");
    assert_eq!(back.status, result.status);
    assert_eq!(back.message, result.message);
    assert_eq!(back.history.len(), result.history.len());
    assert_eq!(back.size, result.size);
    assert_eq!(back.best().unwrap().iteration, best.iteration);
    // Method gauss_newton keeps the multipliers; they come back as read by a replan.
    let multipliers = result
        .multipliers
        .as_ref()
        .expect("gauss_newton keeps them");
    let read = back.multipliers.as_ref().unwrap();
    assert_eq!(read.len(), multipliers.len());
    assert!(!multipliers.is_empty());
    let groups = json["multipliers"]["groups"].as_array().unwrap();
    // Inequality rows only, in GroupKind's order: the cones first.
    assert_eq!(groups[0][0], json!({"contact_wrench_cone": 0}));
    assert!(groups.iter().any(|g| g[0] == "com_box"));
    assert!(groups
        .iter()
        .any(|g| g[0] == json!({"contact_wrench_cone": 1})));
    // Out of time order, or a group twice: refused.
    let mut unordered = json["multipliers"].clone();
    let knots = unordered["groups"][0][1].as_array_mut().unwrap();
    if knots.len() < 2 {
        knots.push(knots[0].clone());
        knots[0][0] = json!(1.0);
    } else {
        knots.swap(0, 1);
    }
    assert!(serde_json::from_value::<crate::solve::ConeMultipliers>(unordered).is_err());
    let mut twice = json["multipliers"].clone();
    let first = twice["groups"][0].clone();
    twice["groups"].as_array_mut().unwrap().push(first);
    assert!(serde_json::from_value::<crate::solve::ConeMultipliers>(twice).is_err());

    // NaN where there is no QP (gauss_newton): stored as null, read back as NaN.
    assert!(result
        .history
        .iter()
        .all(|r| r.predicted_objective.is_nan()));
    assert_eq!(json["history"][0]["predicted_objective"], Value::Null);
    assert!(back.history[0].predicted_objective.is_nan());
    assert_eq!(back.history[0].objective, result.history[0].objective);
    // Infinite where there is no previous iterate: null, read back as infinity.
    assert_eq!(result.history[0].step, f64::INFINITY);
    assert_eq!(json["history"][0]["step"], Value::Null);
    assert_eq!(json["history"][0]["momentum_step"], Value::Null);
    assert_eq!(back.history[0].step, f64::INFINITY);
    assert_eq!(back.history[0].momentum_step, f64::INFINITY);

    // The paper's sequence: a prediction per QP, no multipliers.
    let sequence = PlannerSettings {
        method: Method::Sequence,
        ..settings.clone()
    };
    let result = plan(p.clone(), state, sequence, |_| ControlFlow::Continue(())).unwrap();
    assert_eq!(result.status, PlanStatus::Converged, "{}", result.message);
    let (json, back) = round_trip_close(&result);
    assert_eq!(json["method"], "sequence");
    assert!(json["history"][0]["predicted_objective"].is_f64());
    assert_eq!(back.history, result.history);
    assert_eq!(back.multipliers, None);

    let p1 = capturability(&p, &state, &settings).unwrap();
    assert!(p1.capturable());
    let (json, back) = round_trip_close(&p1);
    assert_eq!(json["answer"], "capturable");
    assert_eq!(back.answer, p1.answer);
    assert_eq!(back.trajectory.unwrap().knots(), 21);
}

/// A capture region comes back equal, its slice stored as its text and read back
/// through `Slice::parse` (an invalid slice is refused).
#[test]
fn serde_capture_region_round_trips_with_its_slice_as_text() {
    let (plan, state) = test_plans::capture_double_support();
    let settings = PlannerSettings {
        time_step: 0.05,
        ..PlannerSettings::default()
    };
    let options = CaptureRegionOptions {
        tolerance: 2e-2,
        max_lps: 40,
        ..CaptureRegionOptions::default()
    };
    round_trip_eq(&options);
    let region =
        capture_region_with(&plan, &state, &settings, Slice::COM_XY, &options).expect("valid");
    assert!(!region.inner.is_empty(), "{}", region.message);
    let (json, back): (Value, CaptureRegion) = round_trip_close(&region);
    assert_eq!(json["slice"], "com.x,com.y");
    assert_eq!(back.slice, region.slice);
    assert_eq!(back.inner.len(), region.inner.len());
    assert_eq!(back.supports.len(), region.supports.len());
    assert_eq!(json["inner"][0].as_array().unwrap().len(), 2);
    assert!(json["tolerance"].is_f64());
    // Stopped before any LP: no inner polygon, an infinite tolerance, stored as null.
    let stopped = capture_region_until(&plan, &state, &settings, Slice::COM_XY, &options, &|| true)
        .expect("valid");
    assert_eq!(stopped.tolerance, f64::INFINITY);
    let json = round_trip_eq(&stopped);
    assert_eq!(json["tolerance"], Value::Null);

    assert_eq!(
        serde_json::to_value(Slice::COM_VELOCITY_XY).unwrap(),
        "com_velocity.x,com_velocity.y"
    );
    assert_eq!(
        serde_json::from_value::<Slice>(json!("com.x,com_velocity.x")).unwrap(),
        Slice::parse("com.x,com_velocity.x").unwrap()
    );
    for bad in [
        "com.x,com.x",
        "com.x,com_velocity.y",
        "com.w,com.y",
        "com.x",
    ] {
        let e = serde_json::from_value::<Slice>(json!(bad)).unwrap_err();
        assert!(e.to_string().contains("slice"), "{bad}: {e}");
    }
}
