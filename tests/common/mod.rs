//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod physics;

use centroidal_core::model::{CentroidalState, ContactPlan, PlannerSettings};
use centroidal_core::solve::{PlanResult, Planner};
use centroidal_session::Scenario;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The section `## {heading}` of the Markdown file `file` of the repository, up to the
/// next `## ` heading, for the tests that hold a documented table to the code.
pub fn doc_section(file: &str, heading: &str) -> String {
    let text = std::fs::read_to_string(repo().join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
    text.split("\n## ")
        .find(|s| s.starts_with(&format!("{heading}\n")))
        .unwrap_or_else(|| panic!("{file} has no section {heading:?}"))
        .to_string()
}

pub fn scenario_from_yaml(text: &str) -> (ContactPlan, CentroidalState, PlannerSettings) {
    let s = Scenario::parse(text).expect("scenario parses");
    let settings = centroidal_session::settings::planner_settings(&s).expect("settings valid");
    let (plan, state) = s.validate().expect("scenario valid");
    (plan, state, settings)
}

pub fn load(path: &Path) -> (ContactPlan, CentroidalState, PlannerSettings) {
    scenario_from_yaml(&std::fs::read_to_string(path).unwrap())
}

/// Solves, checking every iterate as it comes with the independent physics of
/// [`physics::check`]; returns the largest violation seen over all iterates.
pub fn solve_checked(
    plan: ContactPlan,
    state: CentroidalState,
    settings: PlannerSettings,
) -> (Planner, PlanResult, f64, usize) {
    let integrator = settings.integrator;
    let mut planner = Planner::new(plan.clone(), state, settings).expect("plan valid");
    // Kept too, for the checks that compare consecutive iterates (the stopping rule).
    planner.keep = centroidal_core::solve::KeepIterates::All;
    let mut worst = 0.0f64;
    let mut checked = 0;
    let result = planner.solve(|it| {
        let v = physics::check(&plan, &state, integrator, &it.trajectory);
        assert!(
            v.max() <= 1e-6,
            "{} iteration {}: {v:?}",
            plan.plan_id,
            it.iteration
        );
        worst = worst.max(v.max());
        checked += 1;
        ControlFlow::Continue(())
    });
    (planner, result, worst, checked)
}

pub fn solve(
    plan: ContactPlan,
    state: CentroidalState,
    settings: PlannerSettings,
) -> (Planner, PlanResult) {
    let mut planner = Planner::new(plan, state, settings).expect("plan valid");
    // The tests check the physics of every iterate, not only the answer.
    planner.keep = centroidal_core::solve::KeepIterates::All;
    let result = planner.solve(|_| ControlFlow::Continue(()));
    (planner, result)
}

/// Every shipped scenario that is meant to be solvable.
pub fn shipped_scenarios() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(repo().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .filter(|p| {
            !p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("infeasible")
        })
        .collect();
    v.sort();
    v
}

pub fn run_cli(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_centroidal"))
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// $CENTROIDAL_PYTHON (set by scripts/test.sh), else the venv of scripts/python-env.sh.
pub fn python() -> PathBuf {
    if let Some(python) = std::env::var_os("CENTROIDAL_PYTHON") {
        return PathBuf::from(python);
    }
    let output = std::process::Command::new(repo().join("scripts/python-env.sh"))
        .output()
        .expect("cannot run scripts/python-env.sh");
    assert!(
        output.status.success(),
        "scripts/python-env.sh failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8(output.stdout).unwrap();
    PathBuf::from(stdout.lines().last().expect("no interpreter path").trim())
}
