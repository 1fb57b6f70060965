//! `cargo bench --bench newton_system [-- FILTER]`: the Newton system of the Gauss-Newton
//! interior point, one factorisation and one solve, side by side on the same matrices:
//!
//! - `riccati`: the stage-wise recursion the planner uses (`solve/riccati.rs`);
//! - `qdldl condensed`: Clarabel's QDLDL (AMD, dynamic regularisation) on the same
//!   condensed KKT matrix (`solve/kkt.rs`);
//! - `qdldl clarabel`: QDLDL on the KKT matrix Clarabel factorises for the same QP
//!   (`[P + d I, A'; A, -(diag(d) for the equalities, W^-1 for the cones)]`), i.e. what
//!   each interior-point iteration of the sequence costs.
//!
//! Then `method: gauss_newton` on the wall run swept over time steps (63 to 2001 knots):
//! Newton steps, time, heap peak, and the log-log slope of time and memory in the knots.
//! Medians of repeated runs of the thread CPU time. In the benches' smoke mode
//! (benches/support/smoke.rs) one scenario, once.

use centroidal_core::model::{Method, PlannerSettings};
use centroidal_core::solve::kkt::CondensedKkt;
use centroidal_core::solve::riccati::RiccatiKkt;
use centroidal_core::solve::{initial_guess, Planner};
use centroidal_core::transcription::{AngularMomentumLinearization, TranscribedProblem};
use clarabel::algebra::CscMatrix;
use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};
use std::ops::ControlFlow;
use std::path::PathBuf;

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

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time(repeats: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..repeats)
            .map(|_| {
                let t = thread_cpu_seconds();
                f();
                thread_cpu_seconds() - t
            })
            .collect(),
    )
}

/// Barrier weights spread over ten orders of magnitude, as late in an interior point.
fn weights(m: usize) -> Vec<f64> {
    (0..m)
        .map(|i| 10f64.powf(5.0 * ((i as f64) * 1.3).sin()))
        .collect()
}

/// Clarabel's KKT matrix (upper triangle) for P, A and the barrier weights.
fn clarabel_kkt(p: &CscMatrix<f64>, a: &CscMatrix<f64>, n_eq: usize, w: &[f64]) -> CscMatrix<f64> {
    let (n, m) = (a.n, a.m);
    let dim = n + m;
    let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); dim];
    for (col, entries) in cols.iter_mut().enumerate().take(n) {
        let mut has_diag = false;
        for k in p.colptr[col]..p.colptr[col + 1] {
            let v = if p.rowval[k] == col {
                has_diag = true;
                p.nzval[k] + 1e-8
            } else {
                p.nzval[k]
            };
            entries.push((p.rowval[k], v));
        }
        if !has_diag {
            entries.push((col, 1e-8));
        }
    }
    for col in 0..n {
        for k in a.colptr[col]..a.colptr[col + 1] {
            cols[n + a.rowval[k]].push((col, a.nzval[k]));
        }
    }
    for i in 0..m {
        let d = if i < n_eq { 1e-8 } else { 1.0 / w[i - n_eq] };
        cols[n + i].push((n + i, -d));
    }
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for c in cols.iter_mut() {
        c.sort_by_key(|e| e.0);
        for &(r, v) in c.iter() {
            rowval.push(r);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(dim, dim, colptr, rowval, nzval)
}

struct Row {
    name: String,
    knots: usize,
    riccati_factor: f64,
    riccati_solve: f64,
    condensed_factor: f64,
    condensed_nnz_l: usize,
    clarabel_factor: f64,
    clarabel_solve: f64,
    clarabel_nnz_l: usize,
}

fn compare(path: &std::path::Path, repeats: usize) -> Row {
    let (plan, state, settings) = load(path);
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
    let w = weights(problem.n_ineq);
    let dim = problem.n_vars() + problem.n_eq;
    let rhs: Vec<f64> = (0..dim).map(|i| ((i as f64) * 0.91).cos()).collect();

    let mut riccati = RiccatiKkt::new(&problem, &plan, cost.p()).unwrap();
    let riccati_factor = time(repeats, || {
        riccati.factor(&cost.p().nzval, 1.0, &w).unwrap()
    });
    let riccati_solve = time(repeats, || {
        let mut b = rhs.clone();
        riccati.solve_refined(&mut b, 0);
    });

    let mut condensed = CondensedKkt::new(cost.p(), &problem.a, problem.n_eq).unwrap();
    let condensed_factor = time(repeats, || {
        // It may fail numerically (that is why the planner does not use it); the time
        // of the attempt is what is measured.
        let _ = condensed.factor(&cost.p().nzval, 1.0, &w);
    });

    let kkt = clarabel_kkt(cost.p(), &problem.a, problem.n_eq, &w);
    let mut signs = vec![1i8; kkt.n];
    signs[problem.n_vars()..].iter_mut().for_each(|s| *s = -1);
    let options = QDLDLSettingsBuilder::default()
        .Dsigns(signs)
        .build()
        .unwrap();
    let mut clarabel = QDLDLFactorisation::new(&kkt, Some(options)).unwrap();
    let all: Vec<usize> = (0..kkt.nzval.len()).collect();
    let clarabel_factor = time(repeats, || {
        clarabel.update_values(&all, &kkt.nzval);
        clarabel.refactor().unwrap();
    });
    let krhs: Vec<f64> = (0..kkt.n).map(|i| ((i as f64) * 0.91).cos()).collect();
    let clarabel_solve = time(repeats, || {
        let mut b = krhs.clone();
        clarabel.solve(&mut b);
    });
    Row {
        name: plan.plan_id.clone(),
        knots: problem.schedule.knots(),
        riccati_factor,
        riccati_solve,
        condensed_factor,
        condensed_nnz_l: condensed.stats.nnz_factor,
        clarabel_factor,
        clarabel_solve,
        clarabel_nnz_l: clarabel.nnzL(),
    }
}

fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x.ln(), b + y.ln()));
    let (mx, my) = (sx / n, sy / n);
    let (num, den) = points.iter().fold((0.0, 0.0), |(a, b), &(x, y)| {
        (a + (x.ln() - mx) * (y.ln() - my), b + (x.ln() - mx).powi(2))
    });
    num / den
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    if smoke::smoke() {
        let row = compare(&root.join("scenarios/jump.yaml"), 1);
        smoke::done(
            "newton_system",
            &format!(
                "{} knots, riccati {:.2} ms, qdldl {:.2} ms",
                row.knots,
                row.riccati_factor * 1e3,
                row.clarabel_factor * 1e3
            ),
        );
        return;
    }
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let want = |name: &str| filter.as_deref().is_none_or(|f| name.contains(f));
    let mut paths: Vec<PathBuf> = std::fs::read_dir(root.join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .filter(|p| !p.to_string_lossy().contains("infeasible"))
        .collect();
    paths.sort();
    if want("factor") {
        println!("one factorisation and one solve (no refinement), thread CPU, median of 21:");
        println!(
            "{:<24} {:>5} | {:>9} {:>8} | {:>9} {:>7} | {:>9} {:>8} {:>7} | {:>8} {:>8}",
            "scenario",
            "knots",
            "riccati",
            "solve",
            "condensed",
            "nnz(L)",
            "clarabel",
            "solve",
            "nnz(L)",
            "factor x",
            "solve x"
        );
        for path in &paths {
            let r = compare(path, 21);
            println!(
                "{:<24} {:>5} | {:>7.3}ms {:>6.3}ms | {:>7.3}ms {:>7} | {:>7.3}ms {:>6.3}ms {:>7} | {:>7.2}x {:>7.2}x",
                r.name,
                r.knots,
                r.riccati_factor * 1e3,
                r.riccati_solve * 1e3,
                r.condensed_factor * 1e3,
                r.condensed_nnz_l,
                r.clarabel_factor * 1e3,
                r.clarabel_solve * 1e3,
                r.clarabel_nnz_l,
                r.clarabel_factor / r.riccati_factor,
                r.clarabel_solve / r.riccati_solve,
            );
        }
        println!("factor x, solve x: qdldl on Clarabel's KKT / the Riccati recursion");
    }
    if want("sweep") {
        println!("\nmethod: gauss_newton on the wall run over time steps (median of 3):");
        println!(
            "{:>6} {:>6} {:>8} {:>10} {:>10} {:>10}",
            "dt", "knots", "newton", "cpu ms", "ms/step", "heap MB"
        );
        let (plan, state, settings) = load(&root.join("scenarios/wall_run.yaml"));
        let mut time_points = Vec::new();
        let mut memory_points = Vec::new();
        for dt in [0.04, 0.02, 0.01, 0.005, 0.0025, 0.00125] {
            let settings = PlannerSettings {
                time_step: dt,
                method: Method::GaussNewton,
                ..settings.clone()
            };
            let mut runs = Vec::new();
            let mut steps = 0;
            let mut knots = 0;
            let mut peak = 0;
            for _ in 0..3 {
                let base = reset_peak();
                let t = thread_cpu_seconds();
                let planner = Planner::new(plan.clone(), state, settings.clone()).unwrap();
                let result = planner.solve(|_| ControlFlow::Continue(()));
                runs.push(thread_cpu_seconds() - t);
                peak = peak_since(base);
                steps = result.newton_steps;
                knots = result.size.knots;
                drop(planner);
            }
            let cpu = median(runs);
            time_points.push((knots as f64, cpu));
            memory_points.push((knots as f64, peak as f64));
            println!(
                "{dt:>6} {knots:>6} {steps:>8} {:>10.1} {:>10.3} {:>10.1}",
                cpu * 1e3,
                cpu * 1e3 / steps as f64,
                peak as f64 / 1e6
            );
        }
        println!(
            "log-log slope in the knots: time {:.2}, heap {:.2} (1 = linear)",
            slope(&time_points),
            slope(&memory_points)
        );
    }
}
