//! The command line as a user sees it: exit codes, messages naming fields, JSON output.

mod common;
use common::*;

const BASE: &str = r#"
plan:
  plan_id: cli_test
  mass: 50.0
  contacts:
    - name: left_foot
      type: 1
      pose: {position: {x: 0.0, y: 0.12, z: 0.0}, orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
    - name: right_foot
      type: 1
      pose: {position: {x: 0.0, y: -0.12, z: 0.0}}
      half_length_x: 0.11
      half_length_y: 0.05
      friction_coefficient: 0.8
  phases:
    - {duration: 0.6, active_contacts: [left_foot, right_foot]}
state:
  com: {x: 0.02, y: 0.0, z: 0.9}
  com_velocity: {x: 0.2, y: 0.1, z: 0.0}
"#;

fn write(dir: &std::path::Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("centroidal-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn plan_writes_the_trajectory_with_the_message_field_names() {
    let dir = tmp("plan");
    let s = write(&dir, "s.yaml", BASE);
    let out = dir.join("t.json");
    let (code, stdout, stderr) = run_cli(&[
        "plan",
        &s,
        "--output",
        out.to_str().unwrap(),
        "--set",
        "time_step=0.05",
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(stdout.contains("status: CONVERGED"), "{stdout}");
    // One row per verified iterate, numbered by the Newton step (or QP) that made it.
    let rows: Vec<u32> = stdout
        .lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.split_whitespace().collect();
            (cells.len() == 6).then(|| cells[0].parse().ok()).flatten()
        })
        .collect();
    assert!(!rows.is_empty(), "{stdout}");
    assert!(rows.windows(2).all(|w| w[0] < w[1]), "{stdout}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    for key in [
        "header",
        "plan_id",
        "iteration",
        "status",
        "message",
        "angular_momentum_cost",
        "solve_time",
        "contact_names",
        "knots",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["status"], 0);
    assert_eq!(v["plan_id"], "cli_test");
    assert_eq!(
        v["contact_names"],
        serde_json::json!(["left_foot", "right_foot"])
    );
    let knots = v["knots"].as_array().unwrap();
    assert_eq!(knots.len(), 13, "0.6 s at time_step 0.05");
    assert_eq!(
        knots[1]["time_from_start"],
        serde_json::json!({"sec": 0, "nanosec": 50_000_000})
    );
    for key in ["com", "com_velocity", "angular_momentum", "wrenches"] {
        assert!(knots[0].get(key).is_some(), "knot misses {key}");
    }
    assert_eq!(knots[0]["wrenches"].as_array().unwrap().len(), 2);
    assert!(knots[0]["wrenches"][0]["force"]["z"].as_f64().unwrap() > 0.0);
    assert!((knots[0]["com_velocity"]["x"].as_f64().unwrap() - 0.2).abs() < 1e-9);
}

/// (what to replace in BASE, with what, the field the error must name)
const INVALID: &[(&str, &str, &str)] = &[
    (
        "active_contacts: [left_foot, right_foot]",
        "active_contacts: [left_foot, right_hand]",
        "plan.phases[0].active_contacts[1]",
    ),
    ("duration: 0.6", "duration: 0.0", "plan.phases[0].duration"),
    ("duration: 0.6", "duration: -1.0", "plan.phases[0].duration"),
    ("mass: 50.0", "mass: 0.0", "plan.mass"),
    ("mass: 50.0", "mass: .nan", "plan.mass"),
    (
        "friction_coefficient: 0.8\n    - name: right_foot",
        "friction_coefficient: 0.0\n    - name: right_foot",
        "plan.contacts[0].friction_coefficient",
    ),
    ("com: {x: 0.02,", "com: {x: .nan,", "state.com.x"),
    (
        "com_velocity: {x: 0.2,",
        "com_velocity: {x: .inf,",
        "state.com_velocity.x",
    ),
    (
        "{x: 0.0, y: 0.12, z: 0.0}",
        "{x: 0.0, y: -.inf, z: 0.0}",
        "plan.contacts[0].pose.position.y",
    ),
    ("w: 1.0}", "w: 1.3}", "plan.contacts[0].pose.orientation"),
    (
        "half_length_x: 0.11\n      half_length_y: 0.05\n      friction_coefficient: 0.8\n  phases",
        "half_length_x: 0.0\n      half_length_y: 0.05\n      friction_coefficient: 0.8\n  phases",
        "plan.contacts[1].half_length_x",
    ),
    (
        "type: 1\n      pose: {position: {x: 0.0, y: -0.12",
        "type: 7\n      pose: {position: {x: 0.0, y: -0.12",
        "plan.contacts[1].type",
    ),
    (
        "- name: right_foot",
        "- name: left_foot",
        "plan.contacts[1].name",
    ),
    ("duration: 0.6", "duration: 1.0e6", "plan.phases"),
    (
        "mass: 50.0",
        "mass: 50.0\n  final_condition: 5",
        "plan.final_condition",
    ),
];

#[test]
fn each_invalid_input_is_invalid_plan_naming_the_field() {
    let dir = tmp("invalid");
    for (i, (from, to, field)) in INVALID.iter().enumerate() {
        assert!(BASE.contains(from), "case {i}: pattern not in BASE");
        let s = write(&dir, &format!("bad{i}.yaml"), &BASE.replacen(from, to, 1));
        let out = dir.join(format!("bad{i}.json"));
        let (code, stdout, stderr) = run_cli(&["plan", &s, "--output", out.to_str().unwrap()]);
        assert_eq!(
            code, 2,
            "case {i} ({field}): exit {code}\n{stdout}\n{stderr}"
        );
        assert!(
            stderr.contains("INVALID_PLAN") && stderr.contains(field),
            "case {i}: stderr must name {field}: {stderr}"
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(v["status"], 3, "case {i}");
        assert!(v["message"].as_str().unwrap().contains(field));
        assert!(v["knots"].as_array().unwrap().is_empty());
        // P1 refuses the same input the same way.
        let (code, _, stderr) = run_cli(&["capturable", &s]);
        assert_eq!(code, 2, "capturable case {i}: {stderr}");
        assert!(stderr.contains(field));
    }
}

#[test]
fn too_many_knots_for_max_knots_is_refused() {
    let dir = tmp("knots");
    let s = write(&dir, "s.yaml", BASE);
    let (code, _, stderr) = run_cli(&["plan", &s, "--set", "max_knots=10"]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("max_knots") && stderr.contains("plan.phases"),
        "{stderr}"
    );
}

#[test]
fn bad_settings_and_unknown_fields_name_what_is_wrong() {
    let dir = tmp("settings");
    let s = write(&dir, "s.yaml", BASE);
    let (code, _, stderr) = run_cli(&["plan", &s, "--set", "time_step=-0.1"]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("time_step") && stderr.contains("-0.1"),
        "{stderr}"
    );
    let (code, _, stderr) = run_cli(&["plan", &s, "--set", "no_such_setting=1"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("no_such_setting"), "{stderr}");
    let typo = write(&dir, "typo.yaml", &BASE.replace("mass: 50.0", "mas: 50.0"));
    let (code, _, stderr) = run_cli(&["plan", &typo]);
    assert_eq!(code, 2);
    assert!(stderr.contains("mas"), "{stderr}");
    let solver = write(
        &dir,
        "solver.yaml",
        &format!("{BASE}solver:\n  integrator: rk4\n"),
    );
    let (code, _, stderr) = run_cli(&["plan", &solver]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("integrator") && stderr.contains("rk4"),
        "{stderr}"
    );
    let (code, _, stderr) = run_cli(&["plan", "/nonexistent/scenario.yaml"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("/nonexistent/scenario.yaml"));
}

const SLOPE: &str = r#"
plan:
  plan_id: slippery_slope
  mass: 40.0
  contacts:
    # 30 degree slope about the y axis: normal (sin 30, 0, cos 30)... rotated about y by -30 deg
    - {name: left_foot, type: 1, pose: {position: {x: 0.0, y: 0.1, z: 0.0}, orientation: {x: 0.0, y: -0.258819, z: 0.0, w: 0.965926}}, half_length_x: 0.1, half_length_y: 0.05, friction_coefficient: 0.05}
    - {name: right_foot, type: 1, pose: {position: {x: 0.0, y: -0.1, z: 0.0}, orientation: {x: 0.0, y: -0.258819, z: 0.0, w: 0.965926}}, half_length_x: 0.1, half_length_y: 0.05, friction_coefficient: 0.05}
  phases:
    - {duration: 1.0, active_contacts: [left_foot, right_foot]}
state:
  com: {x: 0.0, y: 0.0, z: 0.85}
"#;

#[test]
fn low_friction_on_a_slope_is_infeasible_and_not_capturable() {
    let dir = tmp("slope");
    let s = write(&dir, "s.yaml", SLOPE);
    let out = dir.join("t.json");
    let (code, stdout, stderr) = run_cli(&["plan", &s, "--output", out.to_str().unwrap()]);
    assert_eq!(code, 1, "{stdout}\n{stderr}");
    assert!(stdout.contains("status: INFEASIBLE"), "{stdout}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(v["status"], 2);
    let msg = v["message"].as_str().unwrap();
    assert!(
        msg.contains("cone") || msg.contains("rest"),
        "the message should point at the cones or the rest condition: {msg}"
    );
    let (code, stdout, _) = run_cli(&["capturable", &s]);
    assert_eq!(code, 0);
    assert_eq!(stdout.trim(), "not capturable");
    // The same slope with good friction holds.
    let grippy = write(
        &dir,
        "g.yaml",
        &SLOPE.replace("friction_coefficient: 0.05", "friction_coefficient: 1.0"),
    );
    let (code, stdout, _) = run_cli(&["capturable", &grippy]);
    assert_eq!(code, 0);
    assert_eq!(stdout.trim(), "capturable");
}

#[test]
fn capturability_depends_on_the_push() {
    let dir = tmp("capture");
    let gentle = write(&dir, "gentle.yaml", BASE);
    let (code, stdout, _) = run_cli(&["capturable", &gentle]);
    assert_eq!((code, stdout.trim()), (0, "capturable"));
    let hard = write(
        &dir,
        "hard.yaml",
        &BASE.replace(
            "com_velocity: {x: 0.2, y: 0.1",
            "com_velocity: {x: 0.2, y: 3.0",
        ),
    );
    let (code, stdout, _) = run_cli(&["capturable", &hard]);
    assert_eq!((code, stdout.trim()), (0, "not capturable"));
    let (code, _, _) = run_cli(&["plan", &hard]);
    assert_eq!(code, 1);
}
