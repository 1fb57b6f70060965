//! `cargo bench --bench planner [-- FILTER]`: planner speed on every shipped scenario,
//! the wall run swept over time steps (time and memory against knots), the share of
//! time in matrix building vs Clarabel, and what the solver options and reuse change.
//! Figures are medians of repeated runs, printed as tables and as ratios against the
//! default configuration measured in the same run. In the benches' smoke mode
//! (benches/support/smoke.rs) one solve of capture_double_support.

use centroidal_core::model::{CentroidalState, ContactPlan, PlannerSettings};
use centroidal_core::solve::qp::QpOptions;
use centroidal_core::solve::{PlanResult, Planner};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
#[path = "support/smoke.rs"]
mod smoke;
use counting_alloc::{peak_since, reset_peak, CountingAllocator};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

#[path = "support/scenario.rs"]
mod scenario;
use scenario::{load, thread_cpu_seconds};

struct Run {
    result: PlanResult,
    total: f64,
    cpu: f64,
    peak_bytes: usize,
}

fn run(
    plan: &ContactPlan,
    state: &CentroidalState,
    settings: &PlannerSettings,
    options: &QpOptions,
) -> Run {
    let base = reset_peak();
    let start = Instant::now();
    let cpu = thread_cpu_seconds();
    let mut planner = Planner::new(plan.clone(), *state, settings.clone()).unwrap();
    planner.qp_options = options.clone();
    let result = planner.solve(|_| ControlFlow::Continue(()));
    let total = start.elapsed().as_secs_f64();
    let cpu = thread_cpu_seconds() - cpu;
    let peak_bytes = peak_since(base);
    drop(planner);
    Run {
        result,
        total,
        cpu,
        peak_bytes,
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

struct Summary {
    knots: usize,
    vars: usize,
    eq: usize,
    ineq: usize,
    iterations: usize,
    qp_ms: f64,
    ipm_iters: f64,
    total_ms: f64,
    cpu_ms: f64,
    build_share: f64,
    peak_mb: f64,
    status: &'static str,
    cost: f64,
}

fn measure(
    plan: &ContactPlan,
    state: &CentroidalState,
    settings: &PlannerSettings,
    options: &QpOptions,
    repeats: usize,
) -> Summary {
    let runs: Vec<Run> = (0..repeats)
        .map(|_| run(plan, state, settings, options))
        .collect();
    let r = &runs[0].result;
    let its = &r.history;
    let qp = median(
        runs.iter()
            .map(|x| {
                x.result.history.iter().map(|i| i.qp_time).sum::<f64>()
                    / x.result.history.len().max(1) as f64
            })
            .collect(),
    );
    let total = median(runs.iter().map(|x| x.total).collect());
    let build = median(
        runs.iter()
            .map(|x| {
                x.result.transcription_time
                    + x.result.history.iter().map(|i| i.build_time).sum::<f64>()
            })
            .collect(),
    );
    Summary {
        knots: r.size.knots,
        vars: r.size.variables,
        eq: r.size.equalities,
        ineq: r.size.inequalities,
        iterations: its.len(),
        qp_ms: qp * 1e3,
        ipm_iters: its.iter().map(|i| i.qp_iterations as f64).sum::<f64>()
            / its.len().max(1) as f64,
        total_ms: total * 1e3,
        cpu_ms: median(runs.iter().map(|x| x.cpu).collect()) * 1e3,
        build_share: build / total,
        peak_mb: runs.iter().map(|x| x.peak_bytes).max().unwrap() as f64 / 1048576.0,
        status: r.status.name(),
        cost: r
            .best()
            .map(|b| b.trajectory.angular_momentum_cost)
            .unwrap_or(f64::NAN),
    }
}

fn header() {
    println!(
        "{:<28} {:>6} {:>6} {:>6} {:>6} {:>5} {:>8} {:>6} {:>9} {:>8} {:>7} {:>8} {:>11} status",
        "case",
        "knots",
        "vars",
        "eq",
        "ineq",
        "iters",
        "QP ms",
        "IPM",
        "total ms",
        "CPU ms",
        "build%",
        "peak MB",
        "cost"
    );
}

fn row(name: &str, s: &Summary) {
    println!(
        "{:<28} {:>6} {:>6} {:>6} {:>6} {:>5} {:>8.2} {:>6.1} {:>9.1} {:>8.1} {:>6.1}% {:>8.2} {:>11.4e} {}",
        name, s.knots, s.vars, s.eq, s.ineq, s.iterations, s.qp_ms, s.ipm_iters, s.total_ms, s.cpu_ms, 100.0 * s.build_share, s.peak_mb, s.cost, s.status
    );
}

fn main() {
    if smoke::smoke() {
        let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let (plan, state, settings) = load(&repo.join("scenarios/capture_double_support.yaml"));
        let s = measure(&plan, &state, &settings, &QpOptions::default(), 1);
        assert_eq!(s.status, "CONVERGED");
        smoke::done(
            "planner",
            &format!("{} knots, {} iterations", s.knots, s.iterations),
        );
        return;
    }
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut scenarios: Vec<PathBuf> = std::fs::read_dir(repo.join("scenarios"))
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
    scenarios.sort();
    let defaults = QpOptions::default();
    let want = |name: &str| filter.as_deref().is_none_or(|f| name.contains(f));

    if want("scenarios") {
        println!("\n## Shipped scenarios (default settings, median of 5)");
        header();
        for path in &scenarios {
            let (plan, state, settings) = load(path);
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            row(&name, &measure(&plan, &state, &settings, &defaults, 5));
        }
    }

    // CENTROIDAL_BENCH_SCENARIO picks the scenario of the sweep and the options table.
    let wall = std::env::var("CENTROIDAL_BENCH_SCENARIO")
        .map(|n| repo.join("scenarios").join(format!("{n}.yaml")))
        .unwrap_or_else(|_| repo.join("scenarios/wall_run.yaml"));
    let wall = if wall.exists() {
        wall
    } else {
        scenarios[0].clone()
    };
    let (plan, state, settings) = load(&wall);
    let wall_name = wall.file_stem().unwrap().to_string_lossy().into_owned();

    if want("sweep") {
        println!("\n## {wall_name} over time steps (growth with knots; median of 3)");
        header();
        let mut base: Option<Summary> = None;
        for dt in [0.04, 0.02, 0.01, 0.005, 0.0025] {
            let mut s = settings.clone();
            s.time_step = dt;
            let m = measure(&plan, &state, &s, &defaults, 3);
            row(&format!("time_step {dt}"), &m);
            if let Some(b) = &base {
                println!(
                    "{:<28} knots x{:.2}: time/QP x{:.2}, CPU x{:.2}, peak memory x{:.2}",
                    "",
                    m.knots as f64 / b.knots as f64,
                    m.qp_ms / b.qp_ms,
                    m.cpu_ms / b.cpu_ms,
                    m.peak_mb / b.peak_mb
                );
            } else {
                base = Some(m);
            }
        }
    }

    // alpha_5's default is chosen here: the converged cost against alpha_5 = 0 in the
    // same run (relative where the optimum keeps L != 0; absolute below 1e-3, where the
    // relative change of a near-zero cost means nothing).
    if want("wrench_rate") {
        println!("\n## weight_wrench_rate (alpha_5) against 0, every shipped scenario");
        println!(
            "{:<28} {:>10} {:>6} {:>13} {:>13} {:>11}",
            "scenario", "alpha_5", "iters", "cost", "cost at 0", "change"
        );
        for path in &scenarios {
            let (plan, state, settings) = load(path);
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            let at = |a5: f64| {
                let mut s = settings.clone();
                s.weight_wrench_rate = a5;
                measure(&plan, &state, &s, &defaults, 1)
            };
            let zero = at(0.0);
            for a5 in [1e-8, 1e-7, 1e-6] {
                let m = at(a5);
                let change = if zero.cost.abs() < 1e-3 {
                    format!("{:+.1e} abs", m.cost - zero.cost)
                } else {
                    format!("{:+.4}%", 100.0 * (m.cost - zero.cost) / zero.cost)
                };
                println!(
                    "{:<28} {:>10.0e} {:>6} {:>13.6e} {:>13.6e} {:>11} {}",
                    name, a5, m.iterations, m.cost, zero.cost, change, m.status
                );
            }
        }
    }

    if want("options") {
        println!(
            "\n## {wall_name}: Clarabel options and reuse (ratios against the default, same run)"
        );
        header();
        let reference = measure(&plan, &state, &settings, &defaults, 5);
        row("default", &reference);
        let variants: Vec<(&str, QpOptions)> = vec![
            (
                "no solver reuse",
                QpOptions {
                    reuse: false,
                    ..defaults.clone()
                },
            ),
            (
                "tol 1e-6",
                QpOptions {
                    tol_gap: 1e-6,
                    tol_feas: 1e-6,
                    ..defaults.clone()
                },
            ),
            (
                "tol 1e-8",
                QpOptions {
                    tol_gap: 1e-8,
                    tol_feas: 1e-8,
                    ..defaults.clone()
                },
            ),
            (
                "early QPs loose (1e-4 x0.01)",
                QpOptions {
                    early_gap_tolerance: Some(1e-4),
                    ..defaults.clone()
                },
            ),
            (
                "no equilibration",
                QpOptions {
                    equilibrate: false,
                    ..defaults.clone()
                },
            ),
            (
                "refinement <= 3 steps",
                QpOptions {
                    refinement_max_iter: 3,
                    ..defaults.clone()
                },
            ),
            (
                "refinement tol 1e-10",
                QpOptions {
                    refinement_reltol: 1e-10,
                    refinement_abstol: 1e-10,
                    ..defaults.clone()
                },
            ),
            (
                "refinement off",
                QpOptions {
                    refinement_max_iter: 0,
                    ..defaults.clone()
                },
            ),
            (
                "no equil., refinement <= 3",
                QpOptions {
                    equilibrate: false,
                    refinement_max_iter: 3,
                    ..defaults.clone()
                },
            ),
            (
                "no equil., refinement off",
                QpOptions {
                    equilibrate: false,
                    refinement_max_iter: 0,
                    ..defaults.clone()
                },
            ),
        ];
        let mut variants = variants;
        // Needs a build with `--features clarabel/faer-sparse`.
        if std::env::var_os("CENTROIDAL_BENCH_FAER").is_some() {
            for threads in [1u32, 2] {
                let name = if threads == 1 {
                    "faer (1 thread)"
                } else {
                    "faer (2 threads)"
                };
                variants.push((
                    name,
                    QpOptions {
                        linear_solver: "faer".into(),
                        faer_threads: threads,
                        ..defaults.clone()
                    },
                ));
            }
        }
        for (name, o) in variants {
            let m = measure(&plan, &state, &settings, &o, 5);
            row(name, &m);
            println!(
                "{:<28} CPU x{:.2}, time/QP x{:.2} of default",
                "",
                m.cpu_ms / reference.cpu_ms,
                m.qp_ms / reference.qp_ms
            );
        }
    }
}
