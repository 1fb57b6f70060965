//! `cargo bench --bench capture_region [-- FILTER]`: the capture region's speed, against
//! a grid of P1 answers of the same resolution measured in the same run.
//!
//! For each case (scenario, slice, tolerance): the LP count, thread-CPU ms per LP and for
//! the whole region (median of 3), with one Clarabel instance reused across the support
//! LPs (the default) and with a fresh one per LP; then the baseline: P1
//! (`solve::capturability`, one state at a time) on a grid whose spacing is the tolerance,
//! over the outer polygon's bounding box (so the grid is told where to look, and a grid
//! point classifies a cell only to within its size: the comparison favours the grid).
//! Grids of more than GRID_FULL points are timed on GRID_SAMPLE random points and
//! extrapolated; the table says which. Every grid answer is compared with the region:
//! a point inside the inner polygon that P1 refuses, or outside the outer one that P1
//! accepts, by more than 1e-6, is counted as a disagreement (expected 0).
//!
//! In the benches' smoke mode (benches/support/smoke.rs: `CENTROIDAL_BENCH_SMOKE=1`, or
//! no `--bench` argument as under `cargo test --all-targets`) the first case only, each
//! region once and the grid on at most SMOKE_GRID_SAMPLE points, and a disagreement
//! fails it.
//!
//! The cases keep multi-contact plans whose optimum has L != 0 (capture_double_support,
//! lateral_push_narrow, hand_on_wall; tests/independent.rs) next to the wall run.

use centroidal_core::model::{CentroidalState, ContactPlan, PlannerSettings};
use centroidal_core::solve::capture_region::CaptureRegion;
use centroidal_core::solve::{capturability, capture_region_with, CaptureRegionOptions, Slice};
use std::path::Path;

const GRID_FULL: usize = 1500;
const GRID_SAMPLE: usize = 150;
/// Grid points P1 is asked about at most in the smoke mode.
const SMOKE_GRID_SAMPLE: usize = 20;

#[path = "support/smoke.rs"]
mod smoke;

#[path = "support/scenario.rs"]
mod scenario;
use scenario::{load, thread_cpu_seconds};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

struct Measured {
    region: CaptureRegion,
    cpu: f64,
}

fn region(
    plan: &ContactPlan,
    state: &CentroidalState,
    settings: &PlannerSettings,
    slice: Slice,
    options: &CaptureRegionOptions,
    repeats: usize,
) -> Measured {
    let mut cpus = Vec::new();
    let mut last = None;
    for _ in 0..repeats {
        let start = thread_cpu_seconds();
        let r = capture_region_with(plan, state, settings, slice, options).unwrap();
        cpus.push(thread_cpu_seconds() - start);
        last = Some(r);
    }
    Measured {
        region: last.unwrap(),
        cpu: median(cpus),
    }
}

/// xorshift64*: reproducible samples of the grid without a dependency.
struct Rng(u64);

impl Rng {
    fn below(&mut self, n: usize) -> usize {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) % n as u64) as usize
    }
}

/// Below this distance from a polygon's edge a point is on the boundary (m or m/s).
const RESOLUTION: f64 = 1e-6;

/// How far `p` lies inside a counter-clockwise convex polygon (negative outside).
fn depth(poly: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let mut best = f64::INFINITY;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let len = ex.hypot(ey);
        best = best.min(-((p[0] - a[0]) * ey - (p[1] - a[1]) * ex) / len);
    }
    if poly.len() < 3 {
        f64::NEG_INFINITY
    } else {
        best
    }
}

struct Grid {
    points: usize,
    timed: usize,
    cpu: f64,
    disagreements: usize,
}

fn grid(
    plan: &ContactPlan,
    state: &CentroidalState,
    settings: &PlannerSettings,
    region: &CaptureRegion,
    spacing: f64,
    at_most: usize,
) -> Grid {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &region.outer {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let nx = ((hi[0] - lo[0]) / spacing).ceil() as usize + 1;
    let ny = ((hi[1] - lo[1]) / spacing).ceil() as usize + 1;
    let points = nx * ny;
    let chosen: Vec<usize> = if points <= GRID_FULL.min(at_most) {
        (0..points).collect()
    } else {
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        (0..GRID_SAMPLE.min(at_most))
            .map(|_| rng.below(points))
            .collect()
    };
    let mut disagreements = 0;
    let start = thread_cpu_seconds();
    for &index in &chosen {
        let p = [
            lo[0] + (index % nx) as f64 * spacing,
            lo[1] + (index / nx) as f64 * spacing,
        ];
        let at = region.slice.state_at(state, p);
        let capturable = capturability(plan, &at, settings).unwrap().capturable();
        // Points within the solvers' resolution of a boundary (grid points on a CoM box
        // edge) are decided by tolerances, not by the region; they are not counted.
        let inside = depth(&region.inner, p) > RESOLUTION;
        let outside = region.distance_to_outer(p) > RESOLUTION;
        if (inside && !capturable) || (outside && capturable) {
            disagreements += 1;
            if std::env::var_os("CAPTURE_REGION_BENCH_DEBUG").is_some() {
                eprintln!(
                    "disagreement at {p:?}: P1 {capturable}, inside by {}, outside by {}",
                    region.distance_to_inner(p),
                    region.distance_to_outer(p)
                );
            }
        }
    }
    let cpu = thread_cpu_seconds() - start;
    Grid {
        points,
        timed: chosen.len(),
        cpu: cpu * points as f64 / chosen.len() as f64,
        disagreements,
    }
}

fn main() {
    let filter: Option<String> = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .filter(|a| !a.is_empty());
    let smoke = smoke::smoke();
    let (repeats, grid_at_most, case_count) = if smoke {
        (1, SMOKE_GRID_SAMPLE, 1)
    } else {
        (3, usize::MAX, usize::MAX)
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cases: [(&str, &str, f64); 7] = [
        (
            "scenarios/capture_double_support.yaml",
            "com_velocity.x,com_velocity.y",
            1e-2,
        ),
        (
            "scenarios/capture_double_support.yaml",
            "com_velocity.x,com_velocity.y",
            1e-3,
        ),
        (
            "tests/scenarios/lateral_push_narrow.yaml",
            "com_velocity.x,com_velocity.y",
            1e-2,
        ),
        (
            "tests/scenarios/lateral_push_narrow.yaml",
            "com_velocity.x,com_velocity.y",
            1e-3,
        ),
        ("tests/scenarios/hand_on_wall.yaml", "com.x,com.y", 1e-2),
        ("tests/scenarios/hand_on_wall.yaml", "com.x,com.y", 1e-3),
        ("scenarios/wall_run.yaml", "com.x,com.y", 1e-2),
    ];
    println!(
        "{:<24} {:<30} {:>7} {:>5} {:>9} {:>5} {:>8} {:>10} {:>10} {:>7} {:>8} {:>11} {:>8} {:>6}",
        "case",
        "slice",
        "tol",
        "LPs",
        "reached",
        "verts",
        "ms/LP",
        "region ms",
        "fresh ms",
        "fresh/",
        "grid pts",
        "grid ms",
        "grid/",
        "disagr"
    );
    let mut disagreements = 0;
    for (file, slice_text, tolerance) in cases.into_iter().take(case_count) {
        let name = Path::new(file).file_stem().unwrap().to_string_lossy();
        if let Some(f) = &filter {
            if !name.contains(f.as_str()) {
                continue;
            }
        }
        let (plan, state, settings) = load(&root.join(file));
        let slice = Slice::parse(slice_text).unwrap();
        let options = CaptureRegionOptions {
            tolerance,
            ..CaptureRegionOptions::default()
        };
        let reused = region(&plan, &state, &settings, slice, &options, repeats);
        let fresh = region(
            &plan,
            &state,
            &settings,
            slice,
            &CaptureRegionOptions {
                reuse_solver: false,
                ..options.clone()
            },
            repeats,
        );
        let r = &reused.region;
        let g = grid(&plan, &state, &settings, r, tolerance, grid_at_most);
        disagreements += g.disagreements;
        let grid_label = if g.timed == g.points {
            format!("{}", g.points)
        } else {
            format!("{}*", g.points)
        };
        println!(
            "{:<24} {:<30} {:>7.0e} {:>5} {:>9.2e} {:>5} {:>8.2} {:>10.1} {:>10.1} {:>7.2} {:>8} {:>11.0} {:>8.1} {:>6}",
            name,
            slice_text,
            tolerance,
            r.lp_count,
            r.tolerance,
            r.inner.len(),
            1e3 * reused.cpu / r.lp_count as f64,
            1e3 * reused.cpu,
            1e3 * fresh.cpu,
            fresh.cpu / reused.cpu,
            grid_label,
            1e3 * g.cpu,
            g.cpu / reused.cpu,
            g.disagreements
        );
    }
    println!(
        "ms: thread CPU. fresh/: a fresh Clarabel per LP over the reused one. grid: P1 at every \
         point of a grid of spacing tol over the outer polygon's bounding box; * = timed on {GRID_SAMPLE} \
         random grid points and extrapolated. grid/: grid over region. disagr: grid points where P1 \
         contradicts the polygons."
    );
    if smoke {
        assert_eq!(disagreements, 0, "P1 contradicts the region's polygons");
        smoke::done("capture_region", "1 case, no disagreement with P1");
    }
}
