//! `method: gauss_newton` (one interior-point run on the true problem) against the
//! paper's QP sequence and against Ipopt's recorded optima; every iterate it hands out
//! physics-checked by the test's own formulas (tests/common/physics.rs).

mod common;
use centroidal_core::model::{Method, PlannerSettings};
use centroidal_core::solve::{PlanStatus, Planner, StopSignal};
use common::*;
use std::ops::ControlFlow;

fn with(method: Method, mut settings: PlannerSettings) -> PlannerSettings {
    settings.method = method;
    settings
}

/// The floor of the stopping rules, T (m tolerance x 1 m/s)^2: momentum below it is noise.
fn floor(plan: &centroidal_core::model::ContactPlan, settings: &PlannerSettings) -> f64 {
    plan.duration() * (plan.mass * settings.tolerance).powi(2)
}

/// Every shipped scenario by both methods: both converge, every iterate passes the
/// independent physics check, and where the optimum keeps L != 0 (cost far above the
/// floor) the costs agree within 0.1 %. Where it does not (the L = 0 plans, whose
/// objective is the alpha_5 smoothing term), both end near zero momentum and the
/// interior point's objective is within a factor 3 of the sequence's: both stop on the
/// same noise floor of the momentum and the objective (measured 0.008x to 2.7x).
#[test]
fn every_shipped_scenario_by_both_methods() {
    for path in shipped_scenarios() {
        let (plan, state, settings) = load(&path);
        let name = plan.plan_id.clone();
        let (_, seq, seq_worst, _) = solve_checked(
            plan.clone(),
            state,
            with(Method::Sequence, settings.clone()),
        );
        let (_, gn, gn_worst, checked) = solve_checked(
            plan.clone(),
            state,
            with(Method::GaussNewton, settings.clone()),
        );
        assert_eq!(seq.status, PlanStatus::Converged, "{name}: {}", seq.message);
        assert_eq!(gn.status, PlanStatus::Converged, "{name}: {}", gn.message);
        assert!(checked > 0 && seq_worst <= 1e-6 && gn_worst <= 1e-6);
        assert_eq!(gn.qp_count, 0);
        assert!(gn.newton_steps as usize >= gn.history.len());
        assert!(seq.qp_count as usize >= seq.history.len());
        let (c_seq, c_gn) = (
            seq.best().unwrap().trajectory.angular_momentum_cost,
            gn.best().unwrap().trajectory.angular_momentum_cost,
        );
        let floor = floor(&plan, &settings);
        if c_seq > 100.0 * floor {
            let relative = (c_gn - c_seq) / c_seq;
            assert!(
                relative.abs() < 1e-3,
                "{name}: gauss_newton cost {c_gn} against the sequence's {c_seq} ({:+.4} %)",
                relative * 100.0
            );
        } else {
            // RMS angular momentum below 1 % of m x 1 m^2/s over the plan.
            let near_zero = plan.duration() * (0.01 * plan.mass).powi(2);
            assert!(
                c_gn < near_zero && c_seq < near_zero,
                "{name}: {c_gn}, {c_seq}"
            );
            let (o_seq, o_gn) = (
                seq.history.last().unwrap().objective,
                gn.history.last().unwrap().objective,
            );
            assert!(
                o_gn <= 3.0 * o_seq + floor,
                "{name}: gauss_newton objective {o_gn} against the sequence's {o_seq}"
            );
        }
        println!(
            "{name}: sequence {} QPs, {} factorisations, cost {c_seq:.6e}; gauss_newton {} factorisations, cost {c_gn:.6e}",
            seq.qp_count, seq.newton_steps, gn.newton_steps
        );
    }
}

/// The anytime property: once the primal iterate meets the linear equalities (a full
/// step from the infeasible cubic scales their residual to zero), every later step keeps
/// them, and the cone rows' slacks stay strictly positive. Measured: dynamics and
/// boundary residuals below 4e-10 (scaled) on every iterate, the cones met exactly;
/// asserted at 1e-9, three orders of magnitude inside the verification's 1e-6.
#[test]
fn every_handed_out_iterate_keeps_the_dynamics_and_the_cones() {
    for scenario in [
        "wall_run_vertical.yaml",
        "capture_double_support.yaml",
        "jump.yaml",
    ] {
        let (plan, state, settings) = load(&repo().join("scenarios").join(scenario));
        let (_, result, _, checked) =
            solve_checked(plan.clone(), state, with(Method::GaussNewton, settings));
        // The jump's first feasible Newton step is its fifth of seven (equality
        // residual below 1e-10 before an iterate is handed out).
        assert!(checked >= 2, "{scenario}: {checked} iterates");
        for it in &result.iterates {
            let v = &it.verification;
            assert!(
                v.dynamics_residual < 1e-9 && v.boundary_error < 1e-9,
                "{scenario} Newton step {}: {v:?}",
                it.iteration
            );
            assert_eq!(v.cone_violation, 0.0, "{scenario} step {}", it.iteration);
        }
    }
}

/// Ipopt's optima of the scenarios whose optimum keeps L != 0 (tests/independent.rs
/// recorded them with ipopt_check.py, cold start, tol 1e-10): the interior point reaches
/// them within 0.5 %.
#[test]
fn the_l_nonzero_scenarios_reach_ipopts_recorded_optima() {
    for (scenario, recorded) in [
        ("scenarios/capture_double_support.yaml", 6.68466228),
        ("scenarios/push_recovery.yaml", 50.9234165),
        ("scenarios/wall_run_vertical.yaml", 13.7720804),
    ] {
        let (plan, state, settings) = load(&repo().join(scenario));
        let (_, result) = solve(plan, state, with(Method::GaussNewton, settings));
        assert_eq!(result.status, PlanStatus::Converged, "{}", result.message);
        let cost = result.best().unwrap().trajectory.angular_momentum_cost;
        let relative = (cost - recorded) / recorded;
        assert!(
            relative.abs() < 5e-3,
            "{scenario}: {cost} against Ipopt's {recorded} ({:+.3} %)",
            relative * 100.0
        );
    }
}

/// Replanning (issue 15, item 4): the robot followed the plan for 0.3 s, a little off it,
/// and the remaining plan is solved again. Warm-started from the last answer's trajectory
/// and the interior point's multipliers, it takes fewer Newton steps than from the
/// trajectory alone and than cold, reaches the cold replan's optimum (within 0.1 %), and
/// every iterate it hands out passes the independent physics check. Measured with
/// `examples/gn_trace.rs` (`WARM=0.3`): 25 -> 15, 23 -> 5 and 11 -> 7 Newton steps on
/// these three plans from the trajectory alone -> with the multipliers.
#[test]
fn replans_start_from_the_multipliers_and_save_newton_steps() {
    for (scenario, off) in [
        ("wall_run_vertical.yaml", 1e-3),
        ("push_recovery.yaml", 0.0),
        ("capture_double_support.yaml", 0.0),
    ] {
        let (plan, state, settings) = load(&repo().join("scenarios").join(scenario));
        let settings = with(Method::GaussNewton, settings);
        let (_, first) = solve(plan.clone(), state, settings.clone());
        assert_eq!(first.status, PlanStatus::Converged, "{}", first.message);
        let multipliers = first.multipliers.as_ref().expect("gauss_newton keeps them");
        assert!(!multipliers.is_empty());
        let previous = &first.best().unwrap().trajectory;
        let t = previous.times[15];
        let measured = centroidal_core::model::CentroidalState {
            com: previous.com[15] + nalgebra::Vector3::new(off, -0.5 * off, 0.0),
            com_velocity: previous.com_velocity[15] + nalgebra::Vector3::new(2.0 * off, 0.0, 0.0),
            angular_momentum: previous.angular_momentum[15],
        };
        let remaining = plan.remaining_after(t).unwrap();
        let replan = |trajectory: bool, with_multipliers: bool| {
            let mut planner = Planner::new(remaining.clone(), measured, settings.clone()).unwrap();
            if trajectory {
                planner.warm_start(previous, t);
            }
            if with_multipliers {
                planner.warm_start_multipliers(multipliers);
            }
            let mut checked = 0;
            let result = planner.solve(|it| {
                let v = physics::check(&remaining, &measured, settings.integrator, &it.trajectory);
                assert!(
                    v.max() <= 1e-6,
                    "{scenario} replan step {}: {v:?}",
                    it.iteration
                );
                checked += 1;
                ControlFlow::Continue(())
            });
            assert_eq!(
                result.status,
                PlanStatus::Converged,
                "{scenario}: {}",
                result.message
            );
            assert!(checked > 0);
            result
        };
        let cold = replan(false, false);
        let primal = replan(true, false);
        let warm = replan(true, true);
        let cost = |r: &centroidal_core::solve::PlanResult| {
            r.best().unwrap().trajectory.angular_momentum_cost
        };
        let relative = (cost(&warm) - cost(&cold)) / cost(&cold);
        assert!(
            relative.abs() < 1e-3,
            "{scenario}: warm cost {} against cold {} ({:+.4} %)",
            cost(&warm),
            cost(&cold),
            relative * 100.0
        );
        assert!(
            warm.newton_steps < primal.newton_steps && warm.newton_steps < cold.newton_steps,
            "{scenario}: Newton steps warm {} against the trajectory alone {} and cold {}",
            warm.newton_steps,
            primal.newton_steps,
            cold.newton_steps
        );
    }
}

/// A stop raised by the caller (a superseded plan) or the deadline ends the run with the
/// last feasible iterate as the answer; an infeasible plan is still diagnosed as such.
#[test]
fn stops_deadlines_and_infeasible_plans() {
    let (plan, state, settings) = load(&repo().join("scenarios/wall_run_vertical.yaml"));
    let planner = Planner::new(
        plan.clone(),
        state,
        with(Method::GaussNewton, settings.clone()),
    )
    .unwrap();
    let mut seen = 0;
    let stopped = planner.solve(|_| {
        seen += 1;
        if seen == 3 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    assert_eq!(
        stopped.status,
        PlanStatus::IterationLimit,
        "{}",
        stopped.message
    );
    assert!(
        stopped.message.contains("stopped by the caller"),
        "{}",
        stopped.message
    );
    let best = stopped.best().unwrap();
    assert!(best.verification.passes(1e-6));

    let signal = StopSignal::new();
    signal.stop();
    let none = planner.solve_with(&signal, |_| ControlFlow::Continue(()));
    assert_eq!(none.status, PlanStatus::SolverError, "{}", none.message);
    assert!(none.best().is_none());

    let (plan, state, settings) = load(&repo().join("scenarios/infeasible_slope.yaml"));
    let (_, result) = solve(plan, state, with(Method::GaussNewton, settings));
    assert_eq!(result.status, PlanStatus::Infeasible, "{}", result.message);
    assert!(result.message.contains("wrench cone"), "{}", result.message);
}

/// The command line's JSON carries the solve's statistics (README, "Command line").
#[test]
fn the_trajectory_json_counts_the_work() {
    let dir = std::env::temp_dir().join(format!("centroidal-gn-json-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = repo().join("scenarios/push_recovery.yaml");
    for (method, qps) in [("sequence", true), ("gauss_newton", false)] {
        let out = dir.join(format!("{method}.json"));
        let (code, stdout, stderr) = run_cli(&[
            "plan",
            scenario.to_str().unwrap(),
            "--set",
            &format!("method={method}"),
            "--output",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{stdout}\n{stderr}");
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(json["method"], method);
        let steps = json["newton_steps"].as_u64().unwrap();
        let qp_count = json["qp_count"].as_u64().unwrap();
        assert!(steps >= 5, "{method}: {steps} factorisations");
        if qps {
            // Every QP takes several interior-point iterations.
            assert!(qp_count >= 1 && steps > 3 * qp_count, "{steps} {qp_count}");
        } else {
            assert_eq!(qp_count, 0);
        }
    }
    let (code, _, stderr) =
        run_cli(&["plan", scenario.to_str().unwrap(), "--set", "method=newton"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("method"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
