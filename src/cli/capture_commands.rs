//! `centroidal capture-region`: the capturable initial states of a 2-D slice of the state
//! space (the paper's Fig. 1), exact to a tolerance, as numbers, JSON and a plot.

use super::commands::load_valid;
use super::{EXIT_BAD_INPUT, EXIT_NO_PLAN, EXIT_OK};
use centroidal_core::solve::capture_region::geometry::Point;
use centroidal_core::solve::capture_region::{CaptureRegion, CaptureRegionOptions, Slice};
use centroidal_core::solve::capture_region_with;
use serde::Serialize;
use std::path::Path;

/// What the command line passes on.
pub struct CaptureRegionArgs<'a> {
    pub scenario: &'a Path,
    pub slice: &'a str,
    pub tolerance: f64,
    pub window: f64,
    pub max_lps: usize,
    pub output: Option<&'a Path>,
    pub plot: Option<&'a Path>,
    pub overrides: &'a [centroidal_session::SettingOverride],
}

/// Exit codes: 0 the region to the tolerance (or empty), 1 the tolerance was not reached
/// (the polygons written are still an inner and an outer bound), 2 bad input.
pub fn capture_region(args: &CaptureRegionArgs) -> i32 {
    let (settings, plan, state) = match load_valid(args.scenario, args.overrides) {
        Ok(m) => m,
        Err(code) => return code,
    };
    let slice = match Slice::parse(args.slice) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: --{e}");
            return EXIT_BAD_INPUT;
        }
    };
    let options = CaptureRegionOptions {
        tolerance: args.tolerance,
        window: args.window,
        max_lps: args.max_lps,
        ..CaptureRegionOptions::default()
    };
    let region = match capture_region_with(&plan, &state, &settings, slice, &options) {
        Ok(r) => r,
        Err(e) => {
            let what = if ["tolerance", "window", "max_lps"].contains(&e.field.as_str()) {
                "error: --"
            } else {
                "error: INVALID_PLAN: "
            };
            eprintln!("{what}{e}");
            return EXIT_BAD_INPUT;
        }
    };
    print_summary(&plan.plan_id, &region);
    if let Some(out) = args.output {
        let text = serde_json::to_string_pretty(&RegionFile::new(&plan.plan_id, &region))
            .expect("JSON values serialize");
        if let Err(e) = std::fs::write(out, text) {
            eprintln!("error: cannot write {}: {e}", out.display());
            return EXIT_BAD_INPUT;
        }
        println!("wrote {}", out.display());
    }
    if let Some(dir) = args.plot {
        match super::capture_plot::write_capture_plot(dir, &plan, &state, &region) {
            Ok(file) => println!("wrote {}", file.display()),
            Err(e) => {
                eprintln!("error: cannot write the plot to {}: {e}", dir.display());
                return EXIT_BAD_INPUT;
            }
        }
    }
    if region.converged {
        EXIT_OK
    } else {
        EXIT_NO_PLAN
    }
}

fn print_summary(plan_id: &str, region: &CaptureRegion) {
    let [a, b] = region.slice.axes();
    let unit = a.unit();
    let area_unit = if a.unit() == b.unit() {
        format!("{unit}^2")
    } else {
        format!("{} {}", a.unit(), b.unit())
    };
    println!(
        "capture region of plan '{plan_id}' in ({}, {}): {} knots, {} variables + 2",
        a.name(),
        b.name(),
        region.knots,
        region.variables
    );
    if region.empty {
        println!("empty: {}", region.message);
    } else {
        println!(
            "inner: {} vertices, area {:.6} {area_unit}",
            region.inner.len(),
            region.inner_area()
        );
        println!(
            "outer: {} vertices, area {:.6} {area_unit}",
            region.outer.len(),
            region.outer_area()
        );
        let p = region.state_point;
        let verdict = if region.distance_to_inner(p) == 0.0 {
            "inside inner: capturable"
        } else if region.distance_to_outer(p) > 0.0 {
            "outside outer: not capturable"
        } else {
            "between inner and outer (within the tolerance)"
        };
        println!("state point: [{:.4}, {:.4}], {verdict}", p[0], p[1]);
    }
    println!(
        "tolerance: {:.3e} (requested {:.3e}){}",
        region.tolerance,
        region.requested_tolerance,
        if region.converged {
            ""
        } else {
            ": NOT reached"
        }
    );
    if !region.message.is_empty() && !region.empty {
        println!("note: {}", region.message);
    }
    if region.reaches_window {
        let [lo, hi] = region.window;
        println!(
            "the region reaches the window [{:.3}, {:.3}] x [{:.3}, {:.3}] (--window):",
            lo[0], hi[0], lo[1], hi[1]
        );
        for beyond in &region.beyond_window {
            match beyond.support {
                Some(v) => println!(
                    "  towards [{}, {}] it ends at {v:.4}",
                    beyond.direction[0], beyond.direction[1]
                ),
                None => println!(
                    "  towards [{}, {}] it is unbounded",
                    beyond.direction[0], beyond.direction[1]
                ),
            }
        }
    }
    let per_lp = if region.lp_count > 0 {
        1e3 * region.lp_seconds / region.lp_count as f64
    } else {
        0.0
    };
    println!(
        "LPs: {} ({per_lp:.2} ms each, {} interior-point iterations); time {:.3} s",
        region.lp_count, region.ipm_iterations, region.seconds
    );
}

/// The JSON of `--output` (docs/cli.md, "capture-region": every key is listed there,
/// and tests/docs.rs checks the list against what is written), field by field.
#[derive(Serialize)]
pub struct RegionFile<'a> {
    slice: [String; 2],
    inner: &'a [Point],
    outer: &'a [Point],
    /// `null` where no distance was reached (an empty region).
    tolerance: Option<f64>,
    empty: bool,
    plan_id: &'a str,
    requested_tolerance: f64,
    converged: bool,
    message: &'a str,
    state_point: Point,
    inner_area: f64,
    outer_area: f64,
    window: Window,
    reaches_window: bool,
    unbounded_directions: Vec<Point>,
    beyond_window: Vec<Beyond>,
    supports: Vec<Support>,
    lp_count: usize,
    ipm_iterations: u32,
    lp_seconds: f64,
    seconds: f64,
    max_certificate_margin: f64,
    max_verification_residual: f64,
    knots: usize,
}

#[derive(Serialize)]
struct Window {
    lower: Point,
    upper: Point,
}

#[derive(Serialize)]
struct Beyond {
    direction: Point,
    /// `null`: unbounded in this direction.
    support: Option<f64>,
    point: Option<Point>,
}

#[derive(Serialize)]
struct Support {
    direction: Point,
    point: Point,
    offset: f64,
    verified: bool,
}

impl<'a> RegionFile<'a> {
    pub fn new(plan_id: &'a str, region: &'a CaptureRegion) -> Self {
        let [lower, upper] = region.window;
        RegionFile {
            slice: region.slice.names(),
            inner: &region.inner,
            outer: &region.outer,
            tolerance: Some(region.tolerance).filter(|t| t.is_finite()),
            empty: region.empty,
            plan_id,
            requested_tolerance: region.requested_tolerance,
            converged: region.converged,
            message: &region.message,
            state_point: region.state_point,
            inner_area: region.inner_area(),
            outer_area: region.outer_area(),
            window: Window { lower, upper },
            reaches_window: region.reaches_window,
            unbounded_directions: region.unbounded_directions(),
            beyond_window: region
                .beyond_window
                .iter()
                .map(|b| Beyond {
                    direction: b.direction,
                    support: b.support,
                    point: b.point,
                })
                .collect(),
            supports: region
                .supports
                .iter()
                .map(|s| Support {
                    direction: s.direction,
                    point: s.point,
                    offset: s.offset,
                    verified: s.verified,
                })
                .collect(),
            lp_count: region.lp_count,
            ipm_iterations: region.ipm_iterations,
            lp_seconds: region.lp_seconds,
            seconds: region.seconds,
            max_certificate_margin: region.max_certificate_margin,
            max_verification_residual: region.max_verification_residual,
            knots: region.knots,
        }
    }
}
