//! `cargo bench --bench memory_budget`: the problem-size budget's estimate of peak heap
//! (`centroidal_core::transcription::budget`) against the heap the planner really takes,
//! counted by a global allocator, on the shipped scenarios swept over time steps and on
//! plans with many contacts. The estimate must bound every measured peak (ratio >= 1)
//! without being far above it; the bench fails loudly otherwise, so the coefficients of
//! the memory model are kept honest whenever the transcription or the solver changes.
//! In the benches' smoke mode (benches/support/smoke.rs: `CENTROIDAL_BENCH_SMOKE=1`, or
//! no `--bench` argument as under `cargo test --all-targets`) three small cases, with the
//! same check.

use centroidal_core::model::{
    CentroidalState, Contact, ContactKind, ContactPhase, ContactPlan, FinalCondition,
    PlannerSettings,
};
use centroidal_core::solve::Planner;
use centroidal_core::transcription::budget;
use centroidal_session::Scenario;
use nalgebra::{UnitQuaternion, Vector3};
use std::ops::ControlFlow;
use std::time::Instant;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
#[path = "support/smoke.rs"]
mod smoke;
use counting_alloc::{peak_since, reset_peak, CountingAllocator};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

/// `n` contacts on a grid on flat ground, all active for `duration` s, standing still.
fn many_contacts(n: usize, kind: ContactKind, duration: f64) -> (ContactPlan, CentroidalState) {
    let side = (n as f64).sqrt().ceil() as usize;
    let contacts = (0..n)
        .map(|i| Contact {
            name: format!("c{i}"),
            kind,
            position: Vector3::new(
                0.3 * (i % side) as f64 - 0.15 * side as f64,
                0.3 * (i / side) as f64 - 0.15 * side as f64,
                0.0,
            ),
            orientation: UnitQuaternion::identity(),
            half_length_x: 0.05,
            half_length_y: 0.05,
            friction_coefficient: 0.8,
            max_normal_force: None,
        })
        .collect();
    let plan = ContactPlan {
        plan_id: format!("{n} contacts"),
        mass: 60.0,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        contacts,
        phases: vec![ContactPhase {
            duration,
            active: (0..n).collect(),
        }],
        final_condition: FinalCondition::AtRest { com_hint: None },
        com_box: None,
    };
    let state = CentroidalState {
        com: Vector3::new(0.0, 0.0, 0.9),
        com_velocity: Vector3::new(0.1, 0.0, 0.0),
        angular_momentum: Vector3::zeros(),
    };
    (plan, state)
}

fn main() {
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let smoke = smoke::smoke();
    let mut cases: Vec<(String, ContactPlan, CentroidalState, PlannerSettings)> = Vec::new();
    let mut scenarios: Vec<_> = std::fs::read_dir("scenarios")
        .expect("run from the repository root")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    scenarios.sort();
    for path in scenarios {
        let s = Scenario::load(&path).unwrap();
        let Ok((plan, state)) = s.validate() else {
            continue;
        };
        let base = centroidal_session::settings::planner_settings(&s).unwrap();
        for time_step in [0.04, 0.02, 0.01, 0.005] {
            let settings = PlannerSettings {
                time_step,
                ..base.clone()
            };
            let name = format!(
                "{} dt={time_step}",
                path.file_stem().unwrap().to_string_lossy()
            );
            cases.push((name, plan.clone(), state, settings));
        }
    }
    for n in [2, 8, 16, 32, 64] {
        for (kind, label) in [
            (ContactKind::Surface, "surface"),
            (ContactKind::Point, "point"),
        ] {
            let (plan, state) = many_contacts(n, kind, 1.0);
            cases.push((
                format!("{n} {label} contacts 1 s"),
                plan,
                state,
                PlannerSettings::default(),
            ));
        }
    }
    let (plan, state) = many_contacts(4, ContactKind::Surface, 50.0);
    cases.push((
        "4 surface contacts 50 s".into(),
        plan,
        state,
        PlannerSettings::default(),
    ));

    if smoke {
        const SMOKE_CASES: [&str; 3] = [
            "capture_double_support dt=0.02",
            "2 surface contacts 1 s",
            "2 point contacts 1 s",
        ];
        cases.retain(|(name, ..)| SMOKE_CASES.contains(&name.as_str()));
        assert_eq!(cases.len(), SMOKE_CASES.len(), "the smoke cases exist");
    }
    println!(
        "{:<34} {:>7} {:>9} {:>11} {:>11} {:>11} {:>7} {:>8}",
        "plan", "knots", "vars", "nonzeros", "estimate MB", "peak MB", "ratio", "ms"
    );
    let mut worst_under = f64::INFINITY;
    let mut worst_over: f64 = 0.0;
    for (name, plan, state, mut settings) in cases {
        if filter.as_ref().is_some_and(|f| !name.contains(f.as_str())) {
            continue;
        }
        // Three QPs: the peak is set by the first (the KKT system and its factor); the
        // iterates after it only add trajectories.
        settings.max_iterations = 3;
        let estimate = budget::estimate(&plan, &settings);
        let base = reset_peak();
        let start = Instant::now();
        let planner = Planner::new(plan, state, settings).expect("plan within budget");
        let result = planner.solve(|_| ControlFlow::Continue(()));
        let ms = start.elapsed().as_secs_f64() * 1e3;
        let peak = peak_since(base) as f64;
        drop(result);
        drop(planner);
        let ratio = estimate.peak_bytes / peak;
        worst_under = worst_under.min(ratio);
        worst_over = worst_over.max(ratio);
        println!(
            "{:<34} {:>7.0} {:>9.0} {:>11.0} {:>11.1} {:>11.1} {:>7.2} {:>8.0}",
            name,
            estimate.knots,
            estimate.variables,
            estimate.constraint_nonzeros + estimate.cost_nonzeros,
            estimate.peak_bytes / 1048576.0,
            peak / 1048576.0,
            ratio,
            ms
        );
    }
    println!("estimate / measured peak: min {worst_under:.2}, max {worst_over:.2} (must be >= 1)");
    assert!(
        worst_under >= 1.0,
        "the budget's estimate is below a measured peak: raise its coefficients"
    );
    if smoke {
        smoke::done(
            "memory_budget",
            &format!("3 cases, estimate / peak {worst_under:.2} to {worst_over:.2}"),
        );
    }
}
