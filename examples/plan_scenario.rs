//! The library in a few lines (the README's example, compiled by `cargo test --all-targets`):
//! `cargo run --release --example plan_scenario -- scenarios/wall_run.yaml`

use centroidal::interface::{convert, Scenario};
use centroidal::solve::Planner;
use std::ops::ControlFlow;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "scenarios/wall_run.yaml".into());
    let scenario = Scenario::load(path.as_ref())?;
    let plan = convert::contact_plan(&scenario.plan)?; // INVALID_PLAN errors name the field
    let state = convert::centroidal_state(&scenario.state)?;
    let planner = Planner::new(plan, state, scenario.settings()?)?;
    let result = planner.solve(|iterate| {
        // Every iterate is dynamically feasible and verified; Break stops the sequence.
        println!(
            "iteration {}: cost {:.3e}",
            iterate.iteration, iterate.trajectory.angular_momentum_cost
        );
        ControlFlow::Continue(())
    });
    println!("{}: {}", result.status.name(), result.message);
    Ok(())
}
