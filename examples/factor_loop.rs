//! One KKT factorisation of the Gauss-Newton interior point, repeated: for profilers
//! and instruction counts, which a loaded machine does not disturb.
//! `cargo run --release --example factor_loop -- scenarios/wall_run.yaml 1000`; the
//! figures in the README are instructions per factorisation under callgrind, the
//! difference of a 60- and a 10-factorisation run over 50:
//! `valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/factor_loop SCENARIO N`.
//! The matrix is the Hessian at the cubic start with barrier weights spread over ten
//! orders of magnitude (as late in an interior point), as in `benches/newton_system.rs`.
use centroidal_core::solve::initial_guess;
use centroidal_core::solve::riccati::RiccatiKkt;
use centroidal_core::transcription::{AngularMomentumLinearization, TranscribedProblem};

fn main() {
    let path = std::env::args().nth(1).expect("a scenario file");
    let n: usize = std::env::args().nth(2).map_or(1000, |v| v.parse().unwrap());
    let s = centroidal_session::Scenario::load(std::path::Path::new(&path)).unwrap();
    let settings = centroidal_session::NodeSettings::from_scenario(&s, &[])
        .unwrap()
        .planner;
    let (plan, state) = s.validate().unwrap();
    let problem = TranscribedProblem::new(&plan, &state, &settings).unwrap();
    let mut cost = AngularMomentumLinearization::new(
        &plan,
        &problem.schedule,
        &problem.layout,
        &problem.scaling,
        &settings,
    );
    let x = initial_guess::initial_iterate(&plan, &state, &problem.schedule, &problem.layout);
    cost.update(&x);
    let w: Vec<f64> = (0..problem.n_ineq)
        .map(|i| 10f64.powf(5.0 * ((i as f64) * 1.3).sin()))
        .collect();
    let mut kkt = RiccatiKkt::new(&problem, &plan, cost.p()).unwrap();
    let start = std::time::Instant::now();
    for _ in 0..n {
        kkt.factor(&cost.p().nzval, 1.0, &w).unwrap();
    }
    eprintln!(
        "{} knots: {:.3} ms per factorisation (wall clock)",
        problem.schedule.knots(),
        start.elapsed().as_secs_f64() * 1e3 / n.max(1) as f64
    );
}
