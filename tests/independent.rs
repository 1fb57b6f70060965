//! Independent checks of the planner's output by Python implementations that share no
//! code with it (tests/python/):
//! - `rk4_check.py`: the continuous centroidal dynamics (eq. 3) integrated with RK4 under
//!   the returned wrenches reproduce every knot; every wrench lies in the cone spanned by
//!   the corner friction pyramids (non-negative least squares, not the closed form); the
//!   initial state and the final rest hold.
//! - `ipopt_check.py`: the true non-convex problem (30) solved by Ipopt (CasADi) from the
//!   cubic guess of eq. 31 reaches the planner's angular_momentum_cost within 0.5 %, on
//!   every scenario whose optimum keeps L != 0 in multi-contact.
//!
//! Each test plans a scenario with the release binary into a temporary folder, then runs
//! the checks; a failing check fails the test with its output. The interpreter is
//! $CENTROIDAL_PYTHON (set by scripts/test.sh), else the one scripts/python-env.sh
//! prepares; there is no skipping when Python or a package is missing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The Python interpreter with the packages of tests/python/requirements.txt, resolved
/// once per test process so that parallel tests do not race on creating the venv.
fn python() -> &'static Path {
    static PYTHON: OnceLock<PathBuf> = OnceLock::new();
    PYTHON.get_or_init(|| {
        if let Some(p) = std::env::var_os("CENTROIDAL_PYTHON").filter(|p| !p.is_empty()) {
            return PathBuf::from(p);
        }
        let out = Command::new("bash")
            .arg(root().join("scripts/python-env.sh"))
            .output()
            .expect("cannot run scripts/python-env.sh");
        assert!(
            out.status.success(),
            "scripts/python-env.sh failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8_lossy(&out.stdout);
        let path = stdout
            .lines()
            .last()
            .expect("scripts/python-env.sh printed no interpreter path");
        PathBuf::from(path.trim())
    })
}

fn describe(what: &str, out: &Output) -> String {
    format!(
        "{what}: {}\n--- stdout\n{}--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// A fresh folder for one test's outputs.
fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "centroidal-independent-{}-{test}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("cannot create a temporary folder");
    dir
}

/// Plans `scenario` (relative to the repository root) and returns the trajectory JSON.
fn plan(scenario: &str, dir: &Path) -> PathBuf {
    plan_with(scenario, dir, &[])
}

fn plan_with(scenario: &str, dir: &Path, extra: &[&str]) -> PathBuf {
    let output = dir.join("trajectory.json");
    let out = Command::new(env!("CARGO_BIN_EXE_centroidal"))
        .arg("plan")
        .arg(root().join(scenario))
        .arg("--output")
        .arg(&output)
        .args(extra)
        .output()
        .expect("cannot run the centroidal binary");
    assert!(
        out.status.success(),
        "{}",
        describe(&format!("centroidal plan {scenario}"), &out)
    );
    assert!(output.exists(), "centroidal plan wrote no {output:?}");
    output
}

/// Runs one check script on a scenario and its trajectory; panics with its output unless
/// it exits 0. Returns its stdout.
fn check(script: &str, scenario: &str, trajectory: &Path, extra: &[&str]) -> String {
    let out = Command::new(python())
        .arg(root().join("tests/python").join(script))
        .arg(root().join(scenario))
        .arg(trajectory)
        .args(extra)
        // Keep the source tree free of __pycache__ folders.
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .unwrap_or_else(|e| panic!("cannot run {:?}: {e}", python()));
    let text = describe(&format!("{script} {scenario}"), &out);
    // Shown with --nocapture, and in the failure message otherwise.
    println!("{text}");
    assert!(out.status.success(), "{text}");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn rk4(test: &str, scenario: &str) {
    let dir = temp_dir(test);
    let trajectory = plan(scenario, &dir);
    let stdout = check("rk4_check.py", scenario, &trajectory, &[]);
    assert!(stdout.contains("rk4_check: OK"), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Ipopt on a scenario whose optimum has L != 0, so that agreeing costs mean something:
/// the script refuses a planner cost below 1e-3 (kg m^2/s)^2 s. `recorded` is Ipopt's
/// optimum as measured when the scenario was added (ipopt_check.py, cold start, tol 1e-10):
/// the planner must also agree with it within 0.5 %, so that a change of the Python model
/// that moved both optima together would not go unnoticed.
fn ipopt(test: &str, scenario: &str, recorded: f64) {
    ipopt_with(test, scenario, recorded, &[])
}

fn ipopt_with(test: &str, scenario: &str, recorded: f64, extra: &[&str]) {
    let dir = temp_dir(test);
    let trajectory = plan_with(scenario, &dir, extra);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&trajectory).unwrap()).unwrap();
    let cost = json["angular_momentum_cost"]
        .as_f64()
        .expect("angular_momentum_cost");
    let relative = (cost - recorded) / recorded;
    assert!(
        relative.abs() < 0.005,
        "{scenario}: planner cost {cost} vs Ipopt's recorded optimum {recorded} ({:+.3} %)",
        relative * 100.0
    );
    let stdout = check(
        "ipopt_check.py",
        scenario,
        &trajectory,
        &["--min-cost", "1e-3", "--rel-tol", "0.005"],
    );
    assert!(stdout.contains("ipopt_check: OK"), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rk4_reproduces_capture_in_double_support() {
    rk4("rk4_capture", "scenarios/capture_double_support.yaml");
}

#[test]
fn rk4_reproduces_a_jump_with_a_flight_phase() {
    rk4("rk4_jump", "tests/scenarios/small_jump.yaml");
}

#[test]
fn rk4_reproduces_a_lateral_push_on_a_narrow_foot() {
    rk4("rk4_lateral", "tests/scenarios/lateral_push_narrow.yaml");
}

#[test]
fn rk4_reproduces_a_hand_on_a_wall() {
    rk4("rk4_wall", "tests/scenarios/hand_on_wall.yaml");
}

#[test]
fn ipopt_finds_the_planner_cost_for_a_lateral_push_on_a_narrow_foot() {
    ipopt(
        "ipopt_lateral",
        "tests/scenarios/lateral_push_narrow.yaml",
        25.6396697,
    );
}

#[test]
fn ipopt_finds_the_planner_cost_for_a_hand_on_a_wall() {
    ipopt(
        "ipopt_wall",
        "tests/scenarios/hand_on_wall.yaml",
        26.8964786,
    );
}

#[test]
fn rk4_reproduces_every_shipped_scenario() {
    let mut scenarios: Vec<String> = std::fs::read_dir(root().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".yaml") && !n.starts_with("infeasible"))
        .collect();
    scenarios.sort();
    assert!(scenarios.len() >= 6, "{scenarios:?}");
    for name in scenarios {
        rk4(&format!("rk4_shipped_{name}"), &format!("scenarios/{name}"));
    }
}

#[test]
fn ipopt_finds_the_planner_cost_for_the_shipped_capture() {
    ipopt(
        "ipopt_capture",
        "scenarios/capture_double_support.yaml",
        6.68466228,
    );
}

#[test]
fn ipopt_finds_the_planner_cost_for_the_push_recovery_with_a_tight_com_box() {
    ipopt("ipopt_push", "scenarios/push_recovery.yaml", 50.9234165);
}

#[test]
fn ipopt_finds_the_planner_cost_for_the_vertical_wall_run() {
    ipopt(
        "ipopt_vertical_wall",
        "scenarios/wall_run_vertical.yaml",
        13.7720804,
    );
}

/// The Gauss-Newton interior point (`method: gauss_newton`) on the plan Ipopt needs the
/// most iterations for: its trajectory is a local optimum of Ipopt's model too.
#[test]
fn ipopt_finds_the_gauss_newton_cost_for_the_vertical_wall_run() {
    ipopt_with(
        "ipopt_vertical_wall_gn",
        "scenarios/wall_run_vertical.yaml",
        13.7720804,
        &["--set", "method=gauss_newton"],
    );
}
