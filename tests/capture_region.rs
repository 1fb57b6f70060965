//! The capture region (`centroidal capture-region`, `solve::capture_region`) checked
//! against P1 answered one state at a time, against HiGHS on an independent
//! transcription (tests/python/capture_region_check.py), for monotonicity in the plan's
//! length and the friction, and through the command line as a user runs it.
//!
//! Every P1 trajectory a test gets back is checked with `verify` (dynamics, cones,
//! boundary conditions) from the state it was asked for.

mod common;
use centroidal_core::model::{CentroidalState, ContactPlan, PlannerSettings};
use centroidal_core::solve::capture_region::{CaptureRegion, Point};
use centroidal_core::solve::{
    capturability, capture_region_with, verify, CaptureAnswer, CaptureRegionOptions, Slice,
};
use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A standing double support without a binding CoM box in x/y: the region is set by the
/// physics (friction, time), not by the kinematic limits.
fn stance(duration: f64, mu: f64) -> String {
    format!(
        r#"
plan:
  plan_id: double_support_stance
  mass: 60.0
  contacts:
    - name: left_foot
      type: 1
      pose: {{position: {{x: 0.0, y: 0.1, z: 0.0}}}}
      half_length_x: 0.1
      half_length_y: 0.05
      friction_coefficient: {mu}
    - name: right_foot
      type: 1
      pose: {{position: {{x: 0.0, y: -0.1, z: 0.0}}}}
      half_length_x: 0.1
      half_length_y: 0.05
      friction_coefficient: {mu}
  phases:
    - {{duration: {duration}, active_contacts: [left_foot, right_foot]}}
  final_condition: 0
  com_lower_bound: {{x: -2.0, y: -2.0, z: 0.85}}
  com_upper_bound: {{x: 2.0, y: 2.0, z: 0.95}}
state:
  com: {{x: 0.0, y: 0.0, z: 0.9}}
  com_velocity: {{x: 0.1, y: 0.0, z: 0.0}}
solver:
  time_step: 0.04
"#
    )
}

/// Reproducible uniform numbers in [0, 1) (xorshift64*): a few hundred samples, where a
/// random-number crate would be a dependency for nothing else.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// How far `p` is inside the counter-clockwise convex polygon (negative outside), by
/// its edges' outward normals: written here, not taken from the library.
fn inside_by(poly: &[Point], p: Point) -> f64 {
    let mut best = f64::INFINITY;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let len = ex.hypot(ey);
        let outward = [ey / len, -ex / len];
        best = best.min(-((p[0] - a[0]) * outward[0] + (p[1] - a[1]) * outward[1]));
    }
    best
}

fn signed_area(poly: &[Point]) -> f64 {
    (0..poly.len())
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum::<f64>()
        / 2.0
}

/// P1 at the slice point `p`; a capturable answer's trajectory is checked physically.
fn p1(
    plan: &ContactPlan,
    state: &CentroidalState,
    settings: &PlannerSettings,
    slice: Slice,
    p: Point,
) -> bool {
    let at = slice.state_at(state, p);
    let answer = capturability(plan, &at, settings).expect("valid plan");
    // "Unknown" is neither side of the region: the comparison needs P1's answer.
    assert_ne!(
        answer.answer,
        CaptureAnswer::Unknown,
        "P1 has no answer at {p:?}: {}",
        answer.message
    );
    if answer.capturable() {
        let trajectory = answer
            .trajectory
            .as_ref()
            .expect("a trajectory when capturable");
        let schedule = centroidal_core::transcription::Schedule::new(
            plan,
            settings.time_step,
            settings.max_knots,
        )
        .unwrap();
        let active = |j: usize| plan.phases[schedule.knot_phase(j)].active.clone();
        let report = verify(plan, &at, settings.integrator, &active, trajectory);
        assert!(
            report.passes(1e-6),
            "P1's trajectory from {p:?} fails verification: {report:?}"
        );
    }
    answer.capturable()
}

/// The shape of a region that every region must have, then P1 on random points: inside
/// the inner polygon by a quarter of the tolerance capturable, beyond the outer one by 1 to
/// 3 tolerances (inside the window, where the region is not clipped) not.
fn check_against_p1(
    name: &str,
    plan: &ContactPlan,
    state: &CentroidalState,
    settings: &PlannerSettings,
    region: &CaptureRegion,
    points: usize,
) {
    let tol = region.tolerance;
    assert!(region.converged, "{name}: {}", region.message);
    assert!(
        tol <= region.requested_tolerance,
        "{name}: {tol} > {}",
        region.requested_tolerance
    );
    if region.empty {
        assert!(region.inner.is_empty() && region.outer.is_empty(), "{name}");
        return;
    }
    let (inner, outer) = (&region.inner, &region.outer);
    assert!(inner.len() >= 3 && outer.len() >= 3, "{name}: degenerate");
    assert!(
        signed_area(inner) > 0.0,
        "{name}: inner not counter-clockwise"
    );
    assert!(
        signed_area(outer) > 0.0,
        "{name}: outer not counter-clockwise"
    );
    for &v in inner {
        assert!(
            inside_by(outer, v) > -1e-7,
            "{name}: inner vertex {v:?} outside outer"
        );
    }
    // The largest distance from an outer vertex to the inner polygon is the tolerance
    // (the Hausdorff distance between nested convex polygons).
    let farthest = outer
        .iter()
        .map(|&v| region.distance_to_inner(v))
        .fold(0.0, f64::max);
    assert!((farthest - tol).abs() <= 1e-12 + 1e-9 * tol, "{name}");

    // Distances to either side are taken at the requested tolerance, at least the reached
    // one: a polytope with few vertices is exact to 1e-9, finer than P1 decides.
    let tol = region.requested_tolerance;
    let slice = region.slice;
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ name.len() as u64);
    let (lo, hi) = inner.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    );
    let mut inside = 0;
    for _ in 0..100_000 {
        if inside == points {
            break;
        }
        let p = [
            lo[0] + rng.next() * (hi[0] - lo[0]),
            lo[1] + rng.next() * (hi[1] - lo[1]),
        ];
        if inside_by(inner, p) >= 0.25 * tol {
            inside += 1;
            assert!(
                p1(plan, state, settings, slice, p),
                "{name}: {p:?}, inside the inner polygon by {:.3e}, is not capturable",
                inside_by(inner, p)
            );
        }
    }
    assert_eq!(inside, points, "{name}: could not sample inside");

    let [wlo, whi] = region.window;
    let perimeter: f64 = (0..outer.len())
        .map(|i| {
            let (a, b) = (outer[i], outer[(i + 1) % outer.len()]);
            (b[0] - a[0]).hypot(b[1] - a[1])
        })
        .sum();
    let mut outside = 0;
    for _ in 0..10_000 {
        if outside == points {
            break;
        }
        // A boundary point (uniform in arc length) pushed out along its edge's normal:
        // its distance to the convex polygon is the push.
        let mut at = rng.next() * perimeter;
        let mut i = 0;
        loop {
            let (a, b) = (outer[i], outer[(i + 1) % outer.len()]);
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            if at <= len || i + 1 == outer.len() {
                break;
            }
            at -= len;
            i += 1;
        }
        let (a, b) = (outer[i], outer[(i + 1) % outer.len()]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let t = (at / len).clamp(0.0, 1.0);
        let push = tol * (1.0 + 2.0 * rng.next()) + 1e-6;
        let outward = [(b[1] - a[1]) / len, -(b[0] - a[0]) / len];
        let p = [
            a[0] + t * (b[0] - a[0]) + push * outward[0],
            a[1] + t * (b[1] - a[1]) + push * outward[1],
        ];
        let in_window = (0..2).all(|k| p[k] >= wlo[k] && p[k] <= whi[k]);
        if !in_window || region.distance_to_outer(p) <= tol {
            continue;
        }
        outside += 1;
        assert!(
            !p1(plan, state, settings, slice, p),
            "{name}: {p:?}, {:.3e} beyond the outer polygon, is capturable",
            region.distance_to_outer(p)
        );
    }
    // A region filling the whole window has no outside to test (checked beyond it).
    if !region.reaches_window {
        assert_eq!(outside, points, "{name}: could not sample outside");
    }
    // Where the window clips it, the windowless support point is capturable (a step
    // towards the state's point, off the boundary P1 decides only to its tolerance) and
    // a step beyond it along the direction is not.
    for beyond in &region.beyond_window {
        if let Some(p) = beyond.point {
            let c = region.state_point;
            let back = 2.0 * tol / (c[0] - p[0]).hypot(c[1] - p[1]);
            let inside = [p[0] + back * (c[0] - p[0]), p[1] + back * (c[1] - p[1])];
            assert!(
                p1(plan, state, settings, slice, inside),
                "{name}: {inside:?} near {beyond:?}"
            );
            let d = beyond.direction;
            let q = [p[0] + 2.0 * tol * d[0], p[1] + 2.0 * tol * d[1]];
            assert!(!p1(plan, state, settings, slice, q), "{name}: {q:?}");
        }
    }
}

fn options(tolerance: f64) -> CaptureRegionOptions {
    CaptureRegionOptions {
        tolerance,
        ..CaptureRegionOptions::default()
    }
}

#[test]
fn every_shipped_scenario_agrees_with_p1_inside_and_beyond() {
    let mut scenarios = shipped_scenarios();
    scenarios.push(repo().join("scenarios/infeasible_slope.yaml"));
    for path in scenarios {
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let (plan, state, settings) = load(&path);
        let region =
            capture_region_with(&plan, &state, &settings, Slice::COM_XY, &options(1e-2)).unwrap();
        println!(
            "{name}: {} + {} vertices, tolerance {:.2e}, {} LPs, {:.2} s, reaches window {}",
            region.inner.len(),
            region.outer.len(),
            region.tolerance,
            region.lp_count,
            region.seconds,
            region.reaches_window
        );
        // P1 at the state itself agrees with where the state lies.
        let at_state = capturability(&plan, &state, &settings)
            .unwrap()
            .capturable();
        if region.distance_to_inner(region.state_point) == 0.0 {
            assert!(at_state, "{name}: state inside inner but not capturable");
        }
        if region.empty || region.distance_to_outer(region.state_point) > 0.0 {
            assert!(!at_state, "{name}: state outside outer but capturable");
        }
        assert_eq!(region.empty, name.starts_with("infeasible"), "{name}");
        check_against_p1(&name, &plan, &state, &settings, &region, 5);
    }
}

#[test]
fn a_double_support_stance_in_position_and_velocity() {
    let (plan, state, settings) = scenario_from_yaml(&stance(0.8, 0.7));
    for slice in [Slice::COM_XY, Slice::COM_VELOCITY_XY] {
        let region = capture_region_with(&plan, &state, &settings, slice, &options(5e-3)).unwrap();
        assert!(!region.reaches_window, "{slice}: set by the physics");
        check_against_p1(
            &format!("stance {slice}"),
            &plan,
            &state,
            &settings,
            &region,
            8,
        );
    }
    // A sagittal phase-plane slice: position and velocity along the same axis.
    let slice = Slice::parse("com.x,com_velocity.x").unwrap();
    let region = capture_region_with(&plan, &state, &settings, slice, &options(5e-3)).unwrap();
    check_against_p1(
        "stance com.x,com_velocity.x",
        &plan,
        &state,
        &settings,
        &region,
        6,
    );
}

/// A hard multi-contact case: the optimum has L != 0 (tests/independent.rs), one narrow
/// foot, pushed sideways: which pushes can it still absorb?
#[test]
fn a_narrow_foot_absorbs_pushes_inside_its_velocity_region() {
    let (plan, state, settings) = load(&repo().join("tests/scenarios/lateral_push_narrow.yaml"));
    let region = capture_region_with(
        &plan,
        &state,
        &settings,
        Slice::COM_VELOCITY_XY,
        &options(5e-3),
    )
    .unwrap();
    check_against_p1("lateral_push_narrow", &plan, &state, &settings, &region, 6);
    // The narrow foot absorbs less sideways than forwards.
    let width = |d: Point| {
        region
            .supports
            .iter()
            .map(|s| s.point[0] * d[0] + s.point[1] * d[1])
            .fold(f64::NEG_INFINITY, f64::max)
    };
    assert!(width([0.0, 1.0]) < width([1.0, 0.0]));
}

/// Every vertex of `small`'s inner polygon lies in `large`'s outer polygon, and `large`
/// is larger by more than the tolerance band: the region grows.
fn assert_grows(what: &str, small: &CaptureRegion, large: &CaptureRegion) {
    for &v in &small.inner {
        assert!(
            large.distance_to_outer(v) < 1e-7,
            "{what}: {v:?} of the smaller region is outside the larger"
        );
    }
    assert!(
        large.inner_area() > small.outer_area(),
        "{what}: area {} does not exceed {}",
        large.inner_area(),
        small.outer_area()
    );
}

#[test]
fn the_region_grows_with_the_plan_length_and_the_friction() {
    for slice in [Slice::COM_XY, Slice::COM_VELOCITY_XY] {
        let region = |duration: f64, mu: f64| {
            let (plan, state, settings) = scenario_from_yaml(&stance(duration, mu));
            capture_region_with(&plan, &state, &settings, slice, &options(5e-3)).unwrap()
        };
        let base = region(0.4, 0.3);
        assert_grows(
            &format!("{slice}: 0.4 s -> 0.8 s"),
            &base,
            &region(0.8, 0.3),
        );
        assert_grows(&format!("{slice}: mu 0.3 -> 0.7"), &base, &region(0.4, 0.7));
    }
}

fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "centroidal-capture-region-{test}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_command_line_prints_writes_the_json_and_plots() {
    let dir = temp_dir("cli");
    let scenario = repo().join("scenarios/capture_double_support.yaml");
    let out = dir.join("region.json");
    let plots = dir.join("plots");
    let (code, stdout, stderr) = run_cli(&[
        "capture-region",
        scenario.to_str().unwrap(),
        "--tolerance",
        "0.01",
        "--set",
        "time_step=0.05",
        "--output",
        out.to_str().unwrap(),
        "--plot",
        plots.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    for needle in ["inner:", "vertices, area", "tolerance:", "LPs:", "time"] {
        assert!(stdout.contains(needle), "{needle} missing:\n{stdout}");
    }
    let v = json(&out);
    assert_eq!(v["slice"], serde_json::json!(["com.x", "com.y"]));
    assert_eq!(v["empty"], false);
    let poly = |key: &str| -> Vec<Point> {
        v[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
            .collect()
    };
    let (inner, outer) = (poly("inner"), poly("outer"));
    assert!(signed_area(&inner) > 0.0 && signed_area(&outer) >= signed_area(&inner));
    assert!(v["tolerance"].as_f64().unwrap() <= 0.01);
    assert!(v["lp_count"].as_u64().unwrap() >= 4);
    // The JSON is the region the library computes from the same input.
    let (plan, state, mut settings) = load(&scenario);
    settings.time_step = 0.05;
    let region =
        capture_region_with(&plan, &state, &settings, Slice::COM_XY, &options(0.01)).unwrap();
    assert_eq!(inner.len(), region.inner.len());
    let svg = std::fs::read_to_string(plots.join("capture_region.svg")).unwrap();
    assert!(svg.starts_with("<svg") || svg.contains("<svg"));
    for needle in [
        "Capture region",
        "left_foot",
        "right_foot",
        "inner: every point capturable",
    ] {
        assert!(svg.contains(needle), "{needle} missing from the plot");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_command_line_reports_an_empty_region_and_refuses_bad_input_naming_it() {
    let dir = temp_dir("cli-bad");
    let out = dir.join("region.json");
    let slope = repo().join("scenarios/infeasible_slope.yaml");
    let (code, stdout, stderr) = run_cli(&[
        "capture-region",
        slope.to_str().unwrap(),
        "--output",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(stdout.contains("empty:"), "{stdout}");
    let v = json(&out);
    assert_eq!(v["empty"], true);
    assert_eq!(v["inner"], serde_json::json!([]));
    assert_eq!(v["outer"], serde_json::json!([]));

    let scenario = repo().join("scenarios/capture_double_support.yaml");
    let s = scenario.to_str().unwrap();
    for (args, needle) in [
        (
            vec!["--slice", "com.x,com_velocity.y"],
            "slice = com.x,com_velocity.y",
        ),
        (vec!["--slice", "com.q,com.y"], "'com.q'"),
        (vec!["--tolerance", "0"], "tolerance = 0"),
        (vec!["--tolerance", "NaN"], "tolerance = NaN"),
        (vec!["--window=-1"], "window = -1"),
        (vec!["--set", "time_step=-1"], "time_step"),
    ] {
        let mut all = vec!["capture-region", s];
        all.extend(args.iter());
        let (code, stdout, stderr) = run_cli(&all);
        assert_eq!(code, 2, "{args:?}: {stdout}\n{stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// HiGHS on the transcription of tests/python (written from the paper, not from the
/// planner): support function between the polygons, points on either side.
#[test]
fn highs_on_an_independent_transcription_agrees() {
    let dir = temp_dir("highs");
    for (scenario, slice, tolerance) in [
        (
            "scenarios/capture_double_support.yaml",
            "com.x,com.y",
            "0.005",
        ),
        (
            "tests/scenarios/lateral_push_narrow.yaml",
            "com_velocity.x,com_velocity.y",
            "0.005",
        ),
        ("tests/scenarios/hand_on_wall.yaml", "com.x,com.y", "0.005"),
        ("scenarios/infeasible_slope.yaml", "com.x,com.y", "0.01"),
    ] {
        let path = repo().join(scenario);
        let out = dir.join("region.json");
        let (code, stdout, stderr) = run_cli(&[
            "capture-region",
            path.to_str().unwrap(),
            "--slice",
            slice,
            "--tolerance",
            tolerance,
            "--output",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{scenario}: {stdout}\n{stderr}");
        let check = Command::new(python())
            .arg(repo().join("tests/python/capture_region_check.py"))
            .arg(&path)
            .arg(&out)
            .args(["--points", "8", "--directions", "12"])
            .env("PYTHONDONTWRITEBYTECODE", "1")
            .output()
            .expect("python runs");
        let text = format!(
            "{scenario}:\n{}{}",
            String::from_utf8_lossy(&check.stdout),
            String::from_utf8_lossy(&check.stderr)
        );
        println!("{text}");
        assert!(check.status.success(), "{text}");
        assert!(text.contains("capture_region_check: OK"), "{text}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
