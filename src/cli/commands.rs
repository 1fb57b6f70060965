use super::{EXIT_BAD_INPUT, EXIT_NO_PLAN, EXIT_OK};
use centroidal_core::model::{CentroidalState, ContactPlan, PlanError, PlannerSettings};
use centroidal_core::solve::{self, CaptureAnswer, PlanStatus};
use centroidal_msgs::messages as msg;
use centroidal_session::{convert, Scenario};
use centroidal_session::{NodeSettings, SettingOverride};
use std::ops::ControlFlow;
use std::path::Path;

/// A scenario read, validated and with its settings overridden by `--set`.
pub struct LoadedScenario {
    pub scenario: Scenario,
    pub settings: PlannerSettings,
    pub model: Result<(ContactPlan, CentroidalState), PlanError>,
}

pub fn load(path: &Path, overrides: &[SettingOverride]) -> Result<LoadedScenario, String> {
    let scenario = Scenario::load(path).map_err(|e| e.to_string())?;
    let settings = NodeSettings::from_scenario(&scenario, overrides)?.planner;
    for (name, _) in scenario.solver_values() {
        if NodeSettings::is_node_only(&name) {
            eprintln!(
                "note: solver.{name} is a parameter of the node; it does not change the plan"
            );
        }
    }
    let model = scenario.validate();
    Ok(LoadedScenario {
        scenario,
        settings,
        model,
    })
}

pub fn plan(
    path: &Path,
    output: Option<&Path>,
    plot: Option<&Path>,
    overrides: &[SettingOverride],
    all_iterates: bool,
) -> i32 {
    let loaded = match load(path, overrides) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_INPUT;
        }
    };
    let header = msg::Header {
        stamp: loaded.scenario.state.header.stamp,
        frame_id: if loaded.scenario.plan.header.frame_id.is_empty() {
            "world".into()
        } else {
            loaded.scenario.plan.header.frame_id.clone()
        },
    };
    let plan_id = loaded.scenario.plan.plan_id.clone();
    let settings = loaded.settings.clone();
    let mut planner = match loaded
        .model
        .and_then(|(plan, state)| solve::Planner::new(plan, state, settings))
    {
        Ok(p) => p,
        Err(e) => {
            println!("status: INVALID_PLAN");
            eprintln!("error: INVALID_PLAN: {e}");
            if let Some(out) = output {
                let m = convert::empty_trajectory_message(
                    header,
                    &plan_id,
                    PlanStatus::InvalidPlan,
                    &e.to_string(),
                    0.0,
                );
                write_json(out, &m);
            }
            return EXIT_BAD_INPUT;
        }
    };
    // The plots draw every iterate; otherwise only the answer is kept.
    if all_iterates || plot.is_some() {
        planner.keep = solve::KeepIterates::All;
    }
    let size = planner.size();
    println!(
        "plan '{}': {} phases, {} knots, {} variables, {} equalities, {} inequalities (integrator {}, time_step {} s)",
        plan_id,
        planner.plan.phases.len(),
        size.knots,
        size.variables,
        size.equalities,
        size.inequalities,
        loaded.settings.integrator.name(),
        loaded.settings.time_step
    );
    // One row per verified iterate: a QP of the sequence (its time and interior-point
    // iterations), or a Newton step of gauss_newton (its time and KKT factorisations).
    let (number, time, work) = match planner.settings.method {
        centroidal_core::model::Method::Sequence => ("iter", "QP [ms]", "IPM it"),
        centroidal_core::model::Method::GaussNewton => ("step", "ms", "KKT"),
    };
    println!(
        "{:>4}  {:>14}  {:>10}  {:>8}  {:>7}  {:>10}",
        number, "cost [sum|L|^2 dt]", "step [m]", time, work, "residual"
    );
    let result = planner.solve(|it| {
        println!(
            "{:>4}  {:>18.6e}  {:>10.3e}  {:>8.2}  {:>7}  {:>10.1e}",
            it.iteration,
            it.trajectory.angular_momentum_cost,
            it.step,
            it.qp_time * 1e3,
            it.qp_iterations,
            it.verification.max()
        );
        ControlFlow::Continue(())
    });
    println!("status: {}", result.status.name());
    println!("message: {}", result.message);
    println!(
        "method: {}, {} KKT factorisations ({} QPs)",
        result.method.name(),
        result.newton_steps,
        result.qp_count
    );
    println!(
        "solve time: {:.1} ms (transcription {:.1} ms)",
        result.solve_time * 1e3,
        result.transcription_time * 1e3
    );
    if let Some(best) = result.best() {
        let v = &best.verification;
        println!(
            "verification: dynamics {:.1e}, cones {:.1e}, boundary {:.1e}, CoM box {:.1e} (scaled)",
            v.dynamics_residual, v.cone_violation, v.boundary_error, v.com_box_violation
        );
    }
    if let Some(out) = output {
        let message = match result.best() {
            Some(best) => convert::trajectory_message(
                &best.trajectory,
                header.clone(),
                &plan_id,
                best.iteration,
                result.status,
                &result.message,
                result.solve_time,
            ),
            None => convert::empty_trajectory_message(
                header.clone(),
                &plan_id,
                result.status,
                &result.message,
                result.solve_time,
            ),
        };
        let iterates = all_iterates.then(|| {
            result
                .iterates
                .iter()
                .map(|it| {
                    let status = if it.converged {
                        PlanStatus::Converged
                    } else {
                        PlanStatus::IterationLimit
                    };
                    convert::trajectory_message(
                        &it.trajectory,
                        header.clone(),
                        &plan_id,
                        it.iteration,
                        status,
                        "",
                        0.0,
                    )
                })
                .collect()
        });
        write_json(
            out,
            &PlanOutput {
                trajectory: &message,
                method: result.method.name(),
                newton_steps: result.newton_steps,
                qp_count: result.qp_count,
                iterates,
            },
        );
        println!("wrote {}", out.display());
    }
    if let Some(dir) = plot {
        match crate::cli::plot::write_plots(dir, &planner.plan, &result) {
            Ok(files) => {
                for f in files {
                    println!("wrote {}", f.display());
                }
            }
            Err(e) => {
                eprintln!("error: cannot write plots to {}: {e}", dir.display());
                return EXIT_BAD_INPUT;
            }
        }
    }
    match result.status {
        PlanStatus::Converged | PlanStatus::IterationLimit => EXIT_OK,
        PlanStatus::InvalidPlan => EXIT_BAD_INPUT,
        PlanStatus::Infeasible | PlanStatus::SolverError => EXIT_NO_PLAN,
    }
}

/// The trajectory message of `plan --output` with the solve's statistics (README,
/// "Command line") beside its fields.
#[derive(serde::Serialize)]
struct PlanOutput<'a> {
    #[serde(flatten)]
    trajectory: &'a msg::CentroidalTrajectory,
    method: &'a str,
    newton_steps: u32,
    qp_count: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    iterates: Option<Vec<msg::CentroidalTrajectory>>,
}

/// Serialises straight to the file (no `serde_json::Value` of the whole trajectory
/// in between: on a 261-knot plan that tree took longer to build than to print).
fn write_json(path: &Path, value: &impl serde::Serialize) {
    let written = std::fs::File::create(path).and_then(|file| {
        let mut out = std::io::BufWriter::with_capacity(1 << 16, file);
        serde_json::to_writer_pretty(&mut out, value).map_err(std::io::Error::other)?;
        std::io::Write::flush(&mut out)
    });
    if let Err(e) = written {
        eprintln!("error: cannot write {}: {e}", path.display());
    }
}

/// A scenario's settings, plan and state for the commands that need a valid plan, or
/// the exit code after saying why not (an unreadable file, a bad `--set`, INVALID_PLAN).
pub fn load_valid(
    path: &Path,
    overrides: &[SettingOverride],
) -> Result<(PlannerSettings, ContactPlan, CentroidalState), i32> {
    let loaded = load(path, overrides).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_BAD_INPUT
    })?;
    let (plan, state) = loaded.model.map_err(|e| {
        eprintln!("error: INVALID_PLAN: {e}");
        EXIT_BAD_INPUT
    })?;
    Ok((loaded.settings, plan, state))
}

pub fn capturable(path: &Path, overrides: &[SettingOverride]) -> i32 {
    let (settings, plan, state) = match load_valid(path, overrides) {
        Ok(m) => m,
        Err(code) => return code,
    };
    match solve::capturability(&plan, &state, &settings) {
        Ok(c) => {
            // "unknown" is not "no": a robot stack must not read a solver failure as
            // "cannot be brought to rest", so it has its own answer and exit code.
            println!("{}", c.answer.name());
            match c.answer {
                CaptureAnswer::Capturable => EXIT_OK,
                CaptureAnswer::NotCapturable => {
                    eprintln!("{}", c.message);
                    EXIT_OK
                }
                CaptureAnswer::Unknown => {
                    eprintln!("error: {}", c.message);
                    EXIT_NO_PLAN
                }
            }
        }
        Err(e) => {
            eprintln!("error: INVALID_PLAN: {e}");
            EXIT_BAD_INPUT
        }
    }
}
