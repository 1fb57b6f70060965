//! Prints P6's history per scenario (cost, objective, step, proximal factor, QP time):
//! `cargo run --release --example p6_trace -- scenarios/wall_run.yaml [name=value ...]`;
//! `Q=1` prints one summary line per scenario.
use centroidal_core::solve::Planner;
use centroidal_session::Scenario;
use std::ops::ControlFlow;
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quiet = std::env::var("Q").is_ok();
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
        let planner = Planner::new(plan, state, settings).unwrap();
        let r = planner.solve(|_| ControlFlow::Continue(()));
        if !quiet {
            println!("{path}");
            for h in &r.history {
                println!(
                    "{:>3} cost {:.7e} obj {:.7e} pred {:.7e} step {:.2e} dL {:.2e} f {:.1e} tol {:.0e} ipm {:>2} {:.1}ms",
                    h.iteration, h.cost, h.objective, h.predicted_objective, h.step, h.momentum_step, h.proximal_factor, h.qp_tolerance, h.qp_iterations, h.qp_time * 1e3
                );
            }
        }
        let ipm: u32 = r.history.iter().map(|h| h.qp_iterations).sum();
        println!(
            "{:<40} {:<16} its {:>3} ipm {:>4} cost {:.7e} time {:.0} ms | {}",
            path.rsplit('/').next().unwrap(),
            r.status.name(),
            r.history.len(),
            ipm,
            r.best()
                .map_or(f64::NAN, |b| b.trajectory.angular_momentum_cost),
            r.solve_time * 1e3,
            r.message
        );
    }
}
