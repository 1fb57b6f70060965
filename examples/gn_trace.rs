//! Both P6 methods side by side per scenario: status, Newton steps (KKT factorisations),
//! QPs, cost, solve time, and the cost difference:
//! `cargo run --release --example gn_trace -- scenarios/*.yaml [name=value ...]`;
//! `TRACE=1` prints the interior point's line per Newton step; `WARM=0.3` also replans
//! 0.3 s into each answer from a slightly perturbed state (`PERTURB` scales the
//! perturbation), cold, warm-started from the trajectory, and from the trajectory and
//! the multipliers (`WMARGIN` sets `GaussNewtonOptions::warm_margin`, `SMARGIN`
//! `warm_slack_margin`);
//! `COUPLING=0` refines with the full product (`RiccatiKkt::coupling_residual`);
//! `OMEGA` sets the refinement's relaxation, `REFINE` its steps per solve.
use centroidal_core::model::Method;
use centroidal_core::solve::Planner;
use centroidal_session::Scenario;
use std::ops::ControlFlow;
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let trace = std::env::var("TRACE").is_ok();
    for path in args.iter().filter(|a| !a.contains('=')) {
        let s = Scenario::load(std::path::Path::new(path)).unwrap();
        let sets: Vec<centroidal_session::SettingOverride> = args
            .iter()
            .filter(|a| a.contains('='))
            .map(|a| a.parse().unwrap())
            .collect();
        let settings = centroidal_session::NodeSettings::from_scenario(&s, &sets)
            .unwrap()
            .planner;
        let (plan, state) = s.validate().unwrap();
        let mut costs = Vec::new();
        let only = std::env::var("ONLY").ok();
        for method in [Method::Sequence, Method::GaussNewton] {
            if only.as_deref().is_some_and(|o| o != method.name()) {
                costs.push(f64::NAN);
                continue;
            }
            let mut settings = settings.clone();
            settings.method = method;
            let mut planner = Planner::new(plan.clone(), state, settings.clone()).unwrap();
            planner.gauss_newton.trace = trace;
            if let Ok(v) = std::env::var("OMEGA") {
                planner.gauss_newton.relaxation = v.parse().unwrap();
            }
            if let Ok(v) = std::env::var("REFINE") {
                planner.gauss_newton.refinement_steps = v.parse().unwrap();
            }
            if let Ok(v) = std::env::var("TAU") {
                planner.gauss_newton.step_to_boundary = v.parse().unwrap();
            }
            if let Ok(v) = std::env::var("S0") {
                planner.gauss_newton.initial_slack = v.parse().unwrap();
            }
            if let Ok(v) = std::env::var("Z0") {
                planner.gauss_newton.initial_multiplier = v.parse().unwrap();
            }
            if let Ok(v) = std::env::var("DAMP") {
                planner.gauss_newton.damping = v.parse().unwrap();
            }
            if let Ok(v) = std::env::var("COUPLING") {
                planner.gauss_newton.coupling_residual = v != "0";
            }
            if let Ok(v) = std::env::var("CG") {
                planner.gauss_newton.conjugate_gradient = v != "0";
            }
            let cpu = thread_cpu_seconds();
            let r = planner.solve(|_| ControlFlow::Continue(()));
            let cpu = thread_cpu_seconds() - cpu;
            let cost = r
                .best()
                .map_or(f64::NAN, |b| b.trajectory.angular_momentum_cost);
            costs.push(cost);
            if let (Ok(at), Some(best)) = (std::env::var("WARM"), r.best()) {
                let t: f64 = at.parse().unwrap();
                let dp: f64 = std::env::var("PERTURB").map_or(1.0, |v| v.parse().unwrap());
                let prev = &best.trajectory;
                let j = prev.times.iter().position(|&x| x >= t - 1e-9).unwrap();
                let t = prev.times[j];
                let measured = centroidal_core::model::CentroidalState {
                    com: prev.com[j] + dp * nalgebra::Vector3::new(0.005, -0.003, 0.002),
                    com_velocity: prev.com_velocity[j]
                        + dp * nalgebra::Vector3::new(0.02, 0.01, 0.0),
                    angular_momentum: prev.angular_momentum[j],
                };
                let remaining = plan.remaining_after(t).unwrap();
                let mut s2 = settings.clone();
                s2.method = method;
                let cold = Planner::new(remaining.clone(), measured, s2.clone())
                    .unwrap()
                    .solve(|_| ControlFlow::Continue(()));
                let mut warm = Planner::new(remaining.clone(), measured, s2.clone()).unwrap();
                warm.warm_start(prev, t);
                let warm = warm.solve(|_| ControlFlow::Continue(()));
                // ... and from the multipliers too (`gauss_newton`).
                let mut dual = Planner::new(remaining, measured, s2).unwrap();
                dual.warm_start(prev, t);
                if let Some(z) = &r.multipliers {
                    dual.warm_start_multipliers(z);
                }
                if let Ok(v) = std::env::var("WMARGIN") {
                    dual.gauss_newton.warm_margin = v.parse().unwrap();
                }
                if let Ok(v) = std::env::var("SMARGIN") {
                    dual.gauss_newton.warm_slack_margin = v.parse().unwrap();
                }
                let dual = dual.solve(|_| ControlFlow::Continue(()));
                let cost = |r: &centroidal_core::solve::PlanResult| {
                    r.best()
                        .map_or(f64::NAN, |b| b.trajectory.angular_momentum_cost)
                };
                println!(
                    "{:<30} {:<12} replan at {t:.2} s: cold {} {} KKT {:.1} ms, warm {} {} KKT {:.1} ms, warm with multipliers {} {} KKT {:.1} ms; costs {:.6e} {:.6e} {:.6e}",
                    "",
                    method.name(),
                    cold.status.name(),
                    cold.newton_steps,
                    cold.solve_time * 1e3,
                    warm.status.name(),
                    warm.newton_steps,
                    warm.solve_time * 1e3,
                    dual.status.name(),
                    dual.newton_steps,
                    dual.solve_time * 1e3,
                    cost(&cold),
                    cost(&warm),
                    cost(&dual),
                );
            }
            let objective = r.history.last().map_or(f64::NAN, |h| h.objective);
            let first = r.history.first().map_or(0, |h| h.iteration);
            println!(
                "{:<30} {:<12} {:<16} newton {:>4} qps {:>3} cost {:.7e} obj {objective:.4e} first feasible {first} time {:>7.1} ms cpu {:>7.1} ms | {}",
                path.rsplit('/').next().unwrap(),
                method.name(),
                r.status.name(),
                r.newton_steps,
                r.qp_count,
                cost,
                r.solve_time * 1e3,
                cpu * 1e3,
                r.message
            );
        }
        println!(
            "{:<30} cost difference {:+.3e} ({:+.4}%)",
            "",
            costs[1] - costs[0],
            (costs[1] - costs[0]) / costs[0].abs().max(1e-300) * 100.0
        );
    }
}

/// This thread's CPU time (s): the solve's work, whatever else the machine runs.
fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}
