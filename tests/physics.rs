//! Physics of planned trajectories: standing still, ballistic flight, and the
//! verification report on every iterate of every shipped scenario.

mod common;
use centroidal_core::solve::PlanStatus;
use common::*;
use nalgebra::Vector3;

const STANDING: &str = r#"
plan:
  plan_id: standing
  mass: 42.0
  contacts:
    - {name: left_foot, type: 1, pose: {position: {x: 0.0, y: 0.1, z: 0.0}}, half_length_x: 0.1, half_length_y: 0.05, friction_coefficient: 0.7}
    - {name: right_foot, type: 1, pose: {position: {x: 0.0, y: -0.1, z: 0.0}}, half_length_x: 0.1, half_length_y: 0.05, friction_coefficient: 0.7}
  phases:
    - {duration: 1.0, active_contacts: [left_foot, right_foot]}
state:
  com: {x: 0.0, y: 0.0, z: 0.85}
"#;

#[test]
fn static_standing_keeps_l_zero_and_forces_equal_weight() {
    let (plan, state, settings) = scenario_from_yaml(STANDING);
    let m = plan.mass;
    let (_, result) = solve(plan.clone(), state, settings);
    assert_eq!(result.status, PlanStatus::Converged, "{}", result.message);
    let t = &result.best().unwrap().trajectory;
    for j in 0..t.knots() {
        assert!(
            t.angular_momentum[j].norm() < 1e-6,
            "L at knot {j}: {}",
            t.angular_momentum[j]
        );
        assert!(t.com_velocity[j].norm() < 1e-6);
        assert!(
            (t.com[j] - state.com).norm() < 1e-6,
            "CoM moved at knot {j}"
        );
        let f: Vector3<f64> = t.wrenches[j].iter().map(|w| w.force).sum();
        let weight = -m * plan.gravity;
        assert!(
            (f - weight).norm() < 1e-6 * m * 9.81,
            "knot {j}: sum f = {f}, m g = {weight}"
        );
    }
    assert!(t.angular_momentum_cost < 1e-10);
}

const JUMP: &str = r#"
plan:
  plan_id: hop
  mass: 30.0
  contacts:
    - {name: left_foot, type: 1, pose: {position: {x: 0.0, y: 0.1, z: 0.0}}, half_length_x: 0.1, half_length_y: 0.05, friction_coefficient: 0.8}
    - {name: right_foot, type: 1, pose: {position: {x: 0.0, y: -0.1, z: 0.0}}, half_length_x: 0.1, half_length_y: 0.05, friction_coefficient: 0.8}
    - {name: left_landing, type: 1, pose: {position: {x: 0.3, y: 0.1, z: 0.0}}, half_length_x: 0.1, half_length_y: 0.05, friction_coefficient: 0.8}
    - {name: right_landing, type: 1, pose: {position: {x: 0.3, y: -0.1, z: 0.0}}, half_length_x: 0.1, half_length_y: 0.05, friction_coefficient: 0.8}
  phases:
    - {duration: 0.5, active_contacts: [left_foot, right_foot]}
    - {duration: 0.25, active_contacts: []}
    - {duration: 0.8, active_contacts: [left_landing, right_landing]}
state:
  com: {x: 0.0, y: 0.0, z: 0.8}
  angular_momentum: {x: 0.3, y: -0.2, z: 0.1}
"#;

#[test]
fn flight_is_ballistic_and_keeps_l_constant_with_the_exact_integrator() {
    let (plan, state, settings) = scenario_from_yaml(JUMP);
    let g = plan.gravity;
    let (planner, result) = solve(plan, state, settings);
    assert_eq!(result.status, PlanStatus::Converged, "{}", result.message);
    let schedule = &planner.problem.schedule;
    // Knots of the flight phase: intervals of phase 1.
    let flight: Vec<usize> = (0..schedule.last())
        .filter(|&j| schedule.interval_phase[j] == 1)
        .collect();
    assert!(flight.len() >= 10);
    for it in &result.iterates {
        let t = &it.trajectory;
        let j0 = flight[0];
        let (t0, r0, v0, l0) = (
            t.times[j0],
            t.com[j0],
            t.com_velocity[j0],
            t.angular_momentum[j0],
        );
        for &j in flight
            .iter()
            .chain(std::iter::once(&(flight.last().unwrap() + 1)))
        {
            let dt = t.times[j] - t0;
            let ballistic = r0 + v0 * dt + g * (dt * dt / 2.0);
            assert!(
                (t.com[j] - ballistic).norm() < 1e-9,
                "iteration {}: knot {j} off the parabola by {:e}",
                it.iteration,
                (t.com[j] - ballistic).norm()
            );
            let dv = (t.com_velocity[j] - (v0 + g * dt)).norm();
            assert!(
                dv < 1e-9,
                "iteration {}: knot {j} velocity off by {dv:e}",
                it.iteration
            );
            assert!(
                (t.angular_momentum[j] - l0).norm() < 1e-9 * (1.0 + l0.norm()),
                "iteration {}: L changed in flight at knot {j}",
                it.iteration
            );
            if j < schedule.last() && schedule.interval_phase[j] == 1 {
                assert!(t.wrenches[j]
                    .iter()
                    .all(|w| w.force.norm() == 0.0 && w.torque.norm() == 0.0));
            }
        }
    }
}

#[test]
fn every_iterate_of_every_shipped_scenario_obeys_newton_euler_and_the_sequence_converges() {
    let scenarios = shipped_scenarios();
    assert!(!scenarios.is_empty());
    for path in scenarios {
        let (plan, state, settings) = load(&path);
        let tolerance = settings.tolerance;
        let mass = plan.mass;
        // Every iterate is checked as it comes, against physics written in the test
        // (tests/common/physics.rs), not against the planner's own verification.
        let (_, result, worst, checked) = solve_checked(plan, state, settings);
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        assert_eq!(
            result.status,
            PlanStatus::Converged,
            "{name}: {}",
            result.message
        );
        assert!(checked >= 1, "{name}: no iterate");
        eprintln!("{name}: {checked} iterates, largest violation {worst:.1e}");
        // The stopping rule (docs/settings.md, "Stopping rule"), recomputed from the last two
        // trajectories: the CoM step below the tolerance, or every knot's angular
        // momentum changed by less than m tolerance x 1 m/s.
        let last = result.best().unwrap();
        assert!(last.converged);
        assert_eq!(last.iteration, result.iterates.last().unwrap().iteration);
        if let [.., before, last] = result.iterates.as_slice() {
            let max_change = |a: &[nalgebra::Vector3<f64>], b: &[nalgebra::Vector3<f64>]| {
                a.iter()
                    .zip(b)
                    .map(|(x, y)| (x - y).norm())
                    .fold(0.0, f64::max)
            };
            let step = max_change(&last.trajectory.com, &before.trajectory.com);
            let momentum = max_change(
                &last.trajectory.angular_momentum,
                &before.trajectory.angular_momentum,
            );
            assert!(
                step < tolerance || momentum < mass * tolerance,
                "{name}: step {step:.2e} m, momentum change {momentum:.2e} kg m^2/s"
            );
        }
    }
}

#[test]
fn the_independent_check_catches_what_it_must() {
    // A trajectory that is off in any one way must fail the test's own physics: proof
    // that the checks used above can fail.
    let (plan, state, settings) = scenario_from_yaml(JUMP);
    let integrator = settings.integrator;
    let (_, result) = solve(plan.clone(), state, settings);
    let good = result.best().unwrap().trajectory.clone();
    assert!(common::physics::check(&plan, &state, integrator, &good).max() < 1e-6);
    let mid = good.knots() / 2;
    let mut pushed = good.clone();
    pushed.com[mid].x += 1e-4;
    assert!(common::physics::check(&plan, &state, integrator, &pushed).dynamics > 1e-5);
    let mut spun = good.clone();
    spun.angular_momentum[mid].z += 1e-3 * plan.mass;
    assert!(common::physics::check(&plan, &state, integrator, &spun).dynamics > 1e-4);
    let mut slipping = good.clone();
    let w = &mut slipping.wrenches[1][0];
    w.force.x += w.force.z; // far outside mu / sqrt(2) = 0.57
    assert!(common::physics::check(&plan, &state, integrator, &slipping).cone > 1e-2);
    let mut moving = good.clone();
    let p = moving.knots() - 1;
    moving.com_velocity[p].y = 1e-3;
    assert!(common::physics::check(&plan, &state, integrator, &moving).boundary >= 1e-3);
    let mut cheap = good;
    cheap.angular_momentum_cost *= 0.5;
    cheap.angular_momentum_cost -= 1e-3;
    assert!(common::physics::check(&plan, &state, integrator, &cheap).cost > 1e-4);
}

#[test]
fn euler_integrator_obeys_the_papers_discretisation() {
    let (plan, state, mut settings) = scenario_from_yaml(JUMP);
    settings.integrator = centroidal_core::model::Integrator::Euler;
    let (_, result, worst, _) = solve_checked(plan, state, settings);
    assert!(
        matches!(
            result.status,
            PlanStatus::Converged | PlanStatus::IterationLimit
        ),
        "{}",
        result.message
    );
    assert!(worst <= 1e-6);
}

/// The continuous-time integral of |L|^2 under the held wrenches, by fine sampling of
/// the exact zero-order-hold motion (independent of the planner's quadrature).
fn integral_of_l_squared(
    plan: &centroidal_core::model::ContactPlan,
    t: &centroidal_core::solve::Trajectory,
) -> f64 {
    let m = plan.mass;
    let g = plan.gravity;
    let mut total = 0.0;
    for j in 0..t.knots() - 1 {
        let dt = t.times[j + 1] - t.times[j];
        let (r, v, l2) = (t.com[j], t.com_velocity[j], t.angular_momentum_origin[j]);
        let mut f = Vector3::zeros();
        let mut tau = Vector3::zeros();
        for (c, w) in plan.contacts.iter().zip(&t.wrenches[j]) {
            f += w.force;
            tau += w.torque + c.position.cross(&w.force);
        }
        let a = f / m + g;
        let n = 64;
        for i in 0..n {
            let s = dt * (i as f64 + 0.5) / n as f64;
            let rs = r + v * s + a * (s * s / 2.0);
            let vs = v + a * s;
            let l2s =
                l2 + tau * s + m * (r * s + v * (s * s / 2.0) + a * (s * s * s / 6.0)).cross(&g);
            total += (l2s - m * rs.cross(&vs)).norm_squared() * dt / n as f64;
        }
    }
    total
}

#[test]
fn simpson_quadrature_lowers_the_continuous_time_cost() {
    let path = repo().join("scenarios/capture_double_support.yaml");
    let (plan, state, settings) = load(&path);
    let mut simpson = settings.clone();
    simpson
        .set(
            "cost_quadrature",
            &centroidal_core::model::settings::SettingValue::Text("simpson".into()),
        )
        .unwrap();
    let (_, knots) = solve(plan.clone(), state, settings);
    let (_, with_simpson, _, _) = solve_checked(plan.clone(), state, simpson);
    assert_eq!(
        with_simpson.status,
        PlanStatus::Converged,
        "{}",
        with_simpson.message
    );
    let a = knots.best().unwrap();
    let b = with_simpson.best().unwrap();
    let (ia, ib) = (
        integral_of_l_squared(&plan, &a.trajectory),
        integral_of_l_squared(&plan, &b.trajectory),
    );
    // The knot sum is what `knots` minimises, the integral what `simpson` approximates.
    assert!(ib < ia, "integral of |L|^2: simpson {ib} >= knots {ia}");
    assert!(
        b.trajectory.angular_momentum_cost >= a.trajectory.angular_momentum_cost * (1.0 - 1e-6)
    );
}

/// A replan 0.3 s into the plan from a slightly perturbed state, warm-started as the
/// node does it (`centroidal_session::job`): from the previous trajectory and, for the
/// default `gauss_newton`, its multipliers. From the trajectory alone the interior point
/// saves nothing on average (`examples/gn_trace.rs`, `WARM=0.3`, the shipped scenarios
/// at three time steps: 350 cold, 352 from the trajectory, 239 with the multipliers),
/// and the L = 0 wall run's count moves by chance (16 to 39 steps either way).
#[test]
fn warm_started_replanning_converges_in_fewer_iterations() {
    let mut cold_total = 0;
    let mut warm_total = 0;
    for name in ["wall_run", "biped_walking", "jump", "quadruped_slope"] {
        let (plan, state, settings) = load(&repo().join(format!("scenarios/{name}.yaml")));
        let (_, first) = solve(plan.clone(), state, settings.clone());
        let previous = &first.best().unwrap().trajectory;
        // The robot is 0.3 s into the plan, a little off the planned state.
        let j = previous
            .times
            .iter()
            .position(|&t| t >= 0.3 - 1e-9)
            .unwrap();
        let t = previous.times[j];
        let measured = centroidal_core::model::CentroidalState {
            com: previous.com[j] + Vector3::new(0.005, -0.003, 0.002),
            com_velocity: previous.com_velocity[j] + Vector3::new(0.02, 0.01, 0.0),
            angular_momentum: previous.angular_momentum[j],
        };
        let remaining = plan.remaining_after(t).unwrap();
        let remaining_plan = remaining.clone();
        let settings_integrator = settings.integrator;
        let (_, cold) = solve(remaining.clone(), measured, settings.clone());
        let mut planner =
            centroidal_core::solve::Planner::new(remaining, measured, settings).unwrap();
        planner.warm_start(previous, t);
        if let Some(z) = first.multipliers.as_ref() {
            planner.warm_start_multipliers(z);
        }
        planner.keep = centroidal_core::solve::KeepIterates::All;
        let integrator = settings_integrator;
        let warm = planner.solve(|it| {
            let v = common::physics::check(&remaining_plan, &measured, integrator, &it.trajectory);
            assert!(
                v.max() <= 1e-6,
                "{name} warm iteration {}: {v:?}",
                it.iteration
            );
            std::ops::ControlFlow::Continue(())
        });
        assert!(
            matches!(warm.status, PlanStatus::Converged),
            "{name}: {}",
            warm.message
        );
        let (c, w) = (cold.best().unwrap(), warm.best().unwrap());
        println!(
            "{name}: cold {} iterations cost {:.3e}, warm {} iterations cost {:.3e}",
            cold.iterates.len(),
            c.trajectory.angular_momentum_cost,
            warm.iterates.len(),
            w.trajectory.angular_momentum_cost
        );
        cold_total += cold.iterates.len();
        warm_total += warm.iterates.len();
    }
    assert!(
        warm_total < cold_total,
        "warm {warm_total} vs cold {cold_total} iterations"
    );
}
