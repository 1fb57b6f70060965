//! The capture region (the paper's Fig. 1): the initial states of a two-dimensional slice
//! of the state space from which P1 (eq. 28) is feasible, i.e. from which the plan can
//! still bring the robot to rest.
//!
//! P1's constraints are linear in the initial state and the trajectory together, so the
//! capturable initial states form a convex polytope, a projection of P1's feasible set,
//! and every 2-D slice of it is a convex polygon. It is computed exactly, without a grid
//! of yes/no answers, by the iterative projection of Bretl & Lall ("Testing static
//! equilibrium for legged robots", IEEE T-RO 2008): the two sliced coordinates `s` become
//! variables of the LP, and maximising `d . s` over P1's constraints gives a support point
//! of the slice in direction `d`. The hull of the support points (`inner`) is inside the
//! region, the intersection of the supporting half-planes (`outer`) contains it, and a
//! new direction is asked where the two are farthest apart until they are within the
//! tolerance of each other.
//!
//! The initial state enters P1 as `x_0 = [L2_0 / m, r_0, rdot_0]` with
//! `L2_0 = L + m r_0 x rdot_0` (eq. 10): bilinear in (r, rdot). With the slice's
//! coordinates split off, `r_0 = rbar + R s` and `rdot_0 = vbar + V s` (rbar, vbar the
//! state with the sliced coordinates zeroed), so
//! ```text
//! L2_0 / m = L / m + rbar x vbar + (R s) x vbar + rbar x (V s) + (R s) x (V s)
//! ```
//! and the last term vanishes when both coordinates are positions (V = 0), both are
//! velocities (R = 0), or they are the position and the velocity along the same axis
//! (`e_i x e_i = 0`): exactly affine in `s` for every slice [`Slice::new`] accepts.
//!
//! How far the answers can be trusted, given solver tolerances:
//! - `inner`: each support point comes with the trajectory the LP found for it, checked
//!   by [`verify`] from the trajectory alone (dynamics, cones, boundary conditions, CoM
//!   box, in physical units) to the planner's 1e-6; a support point that fails the check
//!   is solved again with iterative refinement, and left out of `inner` if it still
//!   fails. The constraints are linear in (state, trajectory), so a convex combination of
//!   verified trajectories is a verified trajectory of the same convex combination of
//!   states: every point of `inner` is capturable to that accuracy.
//! - `outer`: a half-plane `d . s <= h` is placed at the dual bound of its LP, not at the
//!   support point. By weak duality, any dual vector z in the dual cone with
//!   `A' z + q = 0` proves `d . s <= b' z` for every capturable state; Clarabel's z is in
//!   the dual cone (interior point) and meets `A' z + q = 0` to its feasibility tolerance.
//!   The residual `rho = A' z + q` is recomputed here from the unscaled data, and `h` is
//!   `b' z + sum_i |rho_i| |x_i|` with x the support solution: the dual bound plus the
//!   first-order error the residual makes for trajectories of the size of the one found.
//!   The margin (reported as `max_certificate_margin`) is 1e-10 to 1e-7 on the shipped
//!   scenarios, far below any tolerance worth asking for (at least 1e-6 is accepted).
//! - `tolerance` is the Hausdorff distance between `inner` and `outer` (the largest
//!   distance from a point of `outer` to `inner`), computed from the polygons, so it
//!   includes the margins above.
//!
//! The LPs differ only in q, so one Clarabel instance is set up once and reused through
//! its data-update path: the KKT pattern, its ordering and symbolic factorisation and the
//! equilibration are computed once (`benches/capture_region.rs` measures what it saves).
//!
//! Every LP is bounded by a window around the state's point (`window`, default 10 m or
//! m/s each way), part of the problem as posed and reported; where the region reaches it,
//! the same LP without the window says whether the region ends beyond it or is unbounded
//! in that direction.

use super::infeasibility;
use super::qp::{clarabel_settings, QpOptions};
use super::trajectory::Trajectory;
use super::verify::verify;
use crate::model::{CentroidalState, ContactPlan, PlanError, PlannerSettings};
use crate::transcription::layout::{COM, L2, VEL};
use crate::transcription::{GroupKind, TranscribedProblem};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::Vector3;
use std::fmt;
use std::time::Instant;

pub use geometry::Point;

const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// The largest scaled residual a support point's trajectory may have (the planner's).
pub const VERIFICATION_TOLERANCE: f64 = 1e-6;

/// One coordinate of the initial state (the axis index 0, 1, 2 is x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateCoordinate {
    Com(usize),
    ComVelocity(usize),
}

impl StateCoordinate {
    /// The message field name, e.g. `com.x`, `com_velocity.y`.
    pub fn name(&self) -> String {
        match self {
            StateCoordinate::Com(i) => format!("com.{}", AXIS_NAMES[*i]),
            StateCoordinate::ComVelocity(i) => format!("com_velocity.{}", AXIS_NAMES[*i]),
        }
    }

    pub fn parse(text: &str) -> Option<Self> {
        let (field, axis) = text.trim().split_once('.')?;
        let i = AXIS_NAMES.iter().position(|a| *a == axis)?;
        match field {
            "com" => Some(StateCoordinate::Com(i)),
            "com_velocity" => Some(StateCoordinate::ComVelocity(i)),
            _ => None,
        }
    }

    /// Metres or metres per second.
    pub fn unit(&self) -> &'static str {
        match self {
            StateCoordinate::Com(_) => "m",
            StateCoordinate::ComVelocity(_) => "m/s",
        }
    }

    pub fn value(&self, state: &CentroidalState) -> f64 {
        match *self {
            StateCoordinate::Com(i) => state.com[i],
            StateCoordinate::ComVelocity(i) => state.com_velocity[i],
        }
    }

    fn set(&self, state: &mut CentroidalState, value: f64) {
        match *self {
            StateCoordinate::Com(i) => state.com[i] = value,
            StateCoordinate::ComVelocity(i) => state.com_velocity[i] = value,
        }
    }
}

/// The two initial-state coordinates a region is drawn in; the rest of the state is held.
/// With the `serde` feature it is stored as its text, `"com.x,com.y"`, and read back
/// through [`Slice::parse`], so that a stored slice is as checked as a typed one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(into = "String", try_from = "String")
)]
pub struct Slice {
    axes: [StateCoordinate; 2],
}

impl Slice {
    /// The CoM x/y at the state's height and velocity: the paper's Fig. 1.
    pub const COM_XY: Slice = Slice {
        axes: [StateCoordinate::Com(0), StateCoordinate::Com(1)],
    };
    /// The CoM velocity x/y at the state's position: which pushes can be absorbed.
    pub const COM_VELOCITY_XY: Slice = Slice {
        axes: [
            StateCoordinate::ComVelocity(0),
            StateCoordinate::ComVelocity(1),
        ],
    };

    /// Two different coordinates in which the initial L2 is affine (module docs).
    pub fn new(a: StateCoordinate, b: StateCoordinate) -> Result<Self, PlanError> {
        let text = format!("{},{}", a.name(), b.name());
        if a == b {
            return Err(PlanError::new(
                "slice",
                text,
                "the two coordinates must differ",
            ));
        }
        if let (StateCoordinate::Com(i), StateCoordinate::ComVelocity(j))
        | (StateCoordinate::ComVelocity(j), StateCoordinate::Com(i)) = (a, b)
        {
            if i != j {
                return Err(PlanError::new(
                    "slice",
                    text,
                    "L2 = L + m r x rdot is bilinear in a position and a velocity along different \
                     axes, so that slice need not be convex; take two positions, two velocities, \
                     or a position and the velocity along the same axis",
                ));
            }
        }
        Ok(Slice { axes: [a, b] })
    }

    /// `com.x,com.y`, `com_velocity.x,com_velocity.y`, `com.x,com_velocity.x`, ...
    pub fn parse(text: &str) -> Result<Self, PlanError> {
        let coordinate = |t: &str| {
            StateCoordinate::parse(t).ok_or_else(|| {
                PlanError::new(
                    "slice",
                    text,
                    format!(
                        "'{}' is not a state coordinate; expected two of com.x, com.y, com.z, \
                         com_velocity.x, com_velocity.y, com_velocity.z separated by a comma",
                        t.trim()
                    ),
                )
            })
        };
        match text.split(',').collect::<Vec<_>>()[..] {
            [a, b] => Slice::new(coordinate(a)?, coordinate(b)?),
            _ => Err(PlanError::new(
                "slice",
                text,
                "expected two coordinates separated by a comma, e.g. com.x,com.y",
            )),
        }
    }

    pub fn axes(&self) -> [StateCoordinate; 2] {
        self.axes
    }

    pub fn names(&self) -> [String; 2] {
        [self.axes[0].name(), self.axes[1].name()]
    }

    /// The state's own point in the slice.
    pub fn point(&self, state: &CentroidalState) -> Point {
        [self.axes[0].value(state), self.axes[1].value(state)]
    }

    /// The state with the sliced coordinates set to `point`.
    pub fn state_at(&self, state: &CentroidalState, point: Point) -> CentroidalState {
        let mut s = *state;
        self.axes[0].set(&mut s, point[0]);
        self.axes[1].set(&mut s, point[1]);
        s
    }
}

impl fmt::Display for Slice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{},{}", self.axes[0].name(), self.axes[1].name())
    }
}

/// The text of [`Slice`]'s `Display`, `com.x,com.y`.
impl From<Slice> for String {
    fn from(slice: Slice) -> String {
        slice.to_string()
    }
}

/// [`Slice::parse`].
impl TryFrom<String> for Slice {
    type Error = PlanError;

    fn try_from(text: String) -> Result<Self, PlanError> {
        Slice::parse(&text)
    }
}

/// How a region is computed.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct CaptureRegionOptions {
    /// Stop when the Hausdorff distance between inner and outer is at most this (in the
    /// slice's units, m or m/s).
    pub tolerance: f64,
    /// Half-width of the square window around the state's point the LPs are bounded to.
    pub window: f64,
    /// Support LPs at most; the polygons stay valid bounds when it stops early.
    pub max_lps: usize,
    /// One Clarabel instance for every support LP (data-update path); `false` sets up a
    /// fresh one per LP (the benchmark's comparison).
    pub reuse_solver: bool,
}

impl Default for CaptureRegionOptions {
    fn default() -> Self {
        CaptureRegionOptions {
            tolerance: 1e-3,
            window: 10.0,
            max_lps: 400,
            reuse_solver: true,
        }
    }
}

/// Tolerances below this are not resolvable: the support LPs are solved to 1e-9.
pub const MIN_TOLERANCE: f64 = 1e-6;

impl CaptureRegionOptions {
    pub fn validate(&self) -> Result<(), PlanError> {
        if !(self.tolerance.is_finite() && self.tolerance >= MIN_TOLERANCE) {
            return Err(PlanError::new(
                "tolerance",
                self.tolerance,
                format!("must be a finite number >= {MIN_TOLERANCE:e}"),
            ));
        }
        if !(self.window.is_finite() && self.window > 0.0 && self.window <= 1e4) {
            return Err(PlanError::new(
                "window",
                self.window,
                "must be a finite number in (0, 1e4]",
            ));
        }
        if self.max_lps < 3 {
            return Err(PlanError::new(
                "max_lps",
                self.max_lps,
                "must be at least 3",
            ));
        }
        Ok(())
    }
}

/// One support LP's answer.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct SupportPoint {
    /// Unit direction d that was maximised.
    pub direction: Point,
    /// The maximiser s (a point of the region when `verified`).
    pub point: Point,
    /// The outer half-plane `d . s <= offset`: the dual bound plus its margin.
    pub offset: f64,
    /// `offset - d . point`: the duality gap and the certificate margin.
    pub gap: f64,
    /// The largest scaled residual of the support point's trajectory ([`verify`]).
    pub verification: f64,
    pub verified: bool,
    pub ipm_iterations: u32,
}

/// What lies beyond the window in a direction where the region reaches it.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct BeyondWindow {
    pub direction: Point,
    /// The support value `max d . s` without the window; `None`: unbounded.
    pub support: Option<f64>,
    /// The support point without the window, when bounded.
    pub point: Option<Point>,
}

/// The capture region of one slice.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct CaptureRegion {
    pub slice: Slice,
    /// The state's point in the slice (the centre of the window unless it moved).
    pub state_point: Point,
    /// Counter-clockwise; every point is capturable (to the verification tolerance).
    pub inner: Vec<Point>,
    /// Counter-clockwise; no point outside it is capturable.
    pub outer: Vec<Point>,
    /// The Hausdorff distance between `inner` and `outer` reached; infinite while
    /// `inner` is empty (stored as `null` with the `serde` feature).
    #[cfg_attr(
        feature = "serde",
        serde(with = "crate::serde_float::infinity_as_none")
    )]
    pub tolerance: f64,
    pub requested_tolerance: f64,
    /// `tolerance <= requested_tolerance`.
    pub converged: bool,
    /// No initial state of the slice is capturable (both polygons empty).
    pub empty: bool,
    /// Why the region is empty, or why the refinement stopped early; else empty.
    pub message: String,
    /// Lower and upper corners of the window the LPs were bounded to.
    pub window: [Point; 2],
    /// The region reaches the window: it is clipped there.
    pub reaches_window: bool,
    /// Where it reaches the window, what the LP without the window says.
    pub beyond_window: Vec<BeyondWindow>,
    pub supports: Vec<SupportPoint>,
    /// LPs solved, the windowless checks included.
    pub lp_count: usize,
    pub ipm_iterations: u32,
    /// Seconds in the LP solver (setup and solves).
    pub lp_seconds: f64,
    /// Seconds for the whole region (transcription, LPs, geometry).
    pub seconds: f64,
    /// Largest certificate margin added to an outer half-plane (module docs).
    pub max_certificate_margin: f64,
    /// Largest verification residual of a support point used in `inner`.
    pub max_verification_residual: f64,
    pub knots: usize,
    pub variables: usize,
}

impl CaptureRegion {
    pub fn inner_area(&self) -> f64 {
        geometry::area(&self.inner)
    }

    pub fn outer_area(&self) -> f64 {
        geometry::area(&self.outer)
    }

    /// Directions in which the region is unbounded (without the window).
    pub fn unbounded_directions(&self) -> Vec<Point> {
        self.beyond_window
            .iter()
            .filter(|b| b.support.is_none())
            .map(|b| b.direction)
            .collect()
    }

    /// Distance from `p` to the inner polygon (0 inside).
    pub fn distance_to_inner(&self, p: Point) -> f64 {
        geometry::distance_to_convex(p, &self.inner).0
    }

    /// Distance from `p` to the outer polygon (0 inside).
    pub fn distance_to_outer(&self, p: Point) -> f64 {
        geometry::distance_to_convex(p, &self.outer).0
    }
}

/// The region of `slice` with the default [`CaptureRegionOptions`].
pub fn capture_region(
    plan: &ContactPlan,
    state: &CentroidalState,
    settings: &PlannerSettings,
    slice: Slice,
) -> Result<CaptureRegion, PlanError> {
    capture_region_with(
        plan,
        state,
        settings,
        slice,
        &CaptureRegionOptions::default(),
    )
}

/// The Clarabel settings of the support LPs: P1's, a decade tighter, so that the gap
/// and residuals stay below the smallest tolerance accepted. The robust variant adds
/// iterative refinement of the KKT solves (the fallback, as for P6).
fn lp_options(robust: bool) -> QpOptions {
    let base = if robust {
        QpOptions::robust()
    } else {
        QpOptions::default()
    };
    QpOptions {
        tol_gap: 1e-9,
        tol_feas: 1e-9,
        ..base
    }
}

pub fn capture_region_with(
    plan: &ContactPlan,
    state: &CentroidalState,
    settings: &PlannerSettings,
    slice: Slice,
    options: &CaptureRegionOptions,
) -> Result<CaptureRegion, PlanError> {
    capture_region_until(plan, state, settings, slice, options, &|| false)
}

/// As [`capture_region_with`], asking `stop` before every LP: when it says so, the
/// polygons so far are returned (still an inner and an outer bound, `converged` false).
pub fn capture_region_until(
    plan: &ContactPlan,
    state: &CentroidalState,
    settings: &PlannerSettings,
    slice: Slice,
    options: &CaptureRegionOptions,
    stop: &dyn Fn() -> bool,
) -> Result<CaptureRegion, PlanError> {
    let start = Instant::now();
    options.validate()?;
    let problem = TranscribedProblem::new(plan, state, settings)?;
    let state_point = slice.point(state);
    if !(state_point[0].is_finite() && state_point[1].is_finite()) {
        return Err(PlanError::new(
            format!("state.{}", slice.names()[0]),
            format!("{:?}", state_point),
            "the state's point in the slice must be finite",
        ));
    }
    let mut region = CaptureRegion {
        slice,
        state_point,
        inner: Vec::new(),
        outer: Vec::new(),
        tolerance: f64::INFINITY,
        requested_tolerance: options.tolerance,
        converged: false,
        empty: false,
        message: String::new(),
        window: window_around(state_point, options.window),
        reaches_window: false,
        beyond_window: Vec::new(),
        supports: Vec::new(),
        lp_count: 0,
        ipm_iterations: 0,
        lp_seconds: 0.0,
        seconds: 0.0,
        max_certificate_margin: 0.0,
        max_verification_residual: 0.0,
        knots: problem.schedule.knots(),
        variables: problem.n_vars(),
    };
    let checker = Checker {
        plan,
        state,
        settings,
        problem: &problem,
        slice,
    };
    let mut lp = SliceLp::new(
        &problem,
        state,
        slice,
        Some(region.window),
        options.reuse_solver,
    );

    let initial = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]];
    let mut first = true;
    let mut recentred = false;
    let mut pending: Vec<Point> = initial.to_vec();
    pending.reverse();
    loop {
        let direction = match pending.pop() {
            Some(d) => d,
            None => {
                let inner = inner_polygon(&region.supports);
                let outer = outer_polygon(&region.window, &region.supports);
                let (gap, far, near) = geometry::hausdorff(&outer, &inner);
                region.inner = inner;
                region.outer = outer;
                region.tolerance = gap;
                if gap <= options.tolerance {
                    region.converged = true;
                    break;
                }
                if region.inner.is_empty() {
                    region.message =
                        "no support point's trajectory passed verification".to_string();
                    break;
                }
                if region.lp_count >= options.max_lps {
                    region.message = format!(
                        "stopped after max_lps = {} LPs at tolerance {:.3e}",
                        options.max_lps, gap
                    );
                    break;
                }
                let d = geometry::normalized([far[0] - near[0], far[1] - near[1]]);
                if region
                    .supports
                    .iter()
                    .any(|s| geometry::dot(s.direction, d) > 1.0 - 1e-15)
                {
                    region.message = format!(
                        "the solver's accuracy ends the refinement at tolerance {gap:.3e}: \
                         direction [{:.6}, {:.6}] was asked already",
                        d[0], d[1]
                    );
                    break;
                }
                d
            }
        };
        if stop() {
            region.message = "stopped before the tolerance was reached".to_string();
            break;
        }
        let outcome = lp.support(direction, &checker, &mut region)?;
        match outcome {
            Support::Found(s) => {
                region.supports.push(s);
            }
            Support::Infeasible if first && !recentred => {
                // Nothing capturable inside the window: is anything capturable at all?
                let mut free = SliceLp::new(&problem, state, slice, None, true);
                match free.feasible_point(&mut region)? {
                    Feasibility::Point(p) => {
                        region.window = window_around(p, options.window);
                        region.message = format!(
                            "no capturable state within {} of the state's point; the window is \
                             centred on the capturable point [{:.4}, {:.4}]",
                            options.window, p[0], p[1]
                        );
                        lp = SliceLp::new(
                            &problem,
                            state,
                            slice,
                            Some(region.window),
                            options.reuse_solver,
                        );
                        pending = initial.to_vec();
                        pending.reverse();
                        recentred = true;
                        continue;
                    }
                    Feasibility::Infeasible { z: free_z } => {
                        let m = problem.n_eq + problem.n_ineq;
                        let culprits = infeasibility::culprits(&problem, plan, &free_z[..m]);
                        region.empty = true;
                        region.tolerance = 0.0;
                        region.converged = true;
                        region.message = format!(
                            "no initial state of the slice {slice} is capturable: {}",
                            infeasibility::message(&culprits)
                        );
                        break;
                    }
                    Feasibility::Failed(reason) => {
                        region.message = reason;
                        break;
                    }
                }
            }
            Support::Infeasible => {
                // A later LP cannot be infeasible when an earlier one was feasible: the
                // solver is wrong about one of them.
                region.message = format!(
                    "the support LP in direction [{:.4}, {:.4}] was reported infeasible after \
                     feasible ones; the polygons so far are kept",
                    direction[0], direction[1]
                );
                break;
            }
            Support::Failed(reason) => {
                region.message = reason;
                break;
            }
        }
        first = false;
    }
    if !region.empty && region.inner.is_empty() && region.outer.is_empty() {
        region.inner = inner_polygon(&region.supports);
        region.outer = outer_polygon(&region.window, &region.supports);
        region.tolerance = geometry::hausdorff(&region.outer, &region.inner).0;
    }
    if !region.empty && !stop() {
        check_beyond_window(&problem, state, slice, &mut region)?;
    }
    region.max_verification_residual = region
        .supports
        .iter()
        .filter(|s| s.verified)
        .map(|s| s.verification)
        .fold(0.0, f64::max);
    region.seconds = start.elapsed().as_secs_f64();
    Ok(region)
}

fn window_around(centre: Point, half_width: f64) -> [Point; 2] {
    [
        [centre[0] - half_width, centre[1] - half_width],
        [centre[0] + half_width, centre[1] + half_width],
    ]
}

fn inner_polygon(supports: &[SupportPoint]) -> Vec<Point> {
    let points: Vec<Point> = supports
        .iter()
        .filter(|s| s.verified)
        .map(|s| s.point)
        .collect();
    geometry::convex_hull(&points)
}

fn outer_polygon(window: &[Point; 2], supports: &[SupportPoint]) -> Vec<Point> {
    let [lo, hi] = *window;
    let mut poly = vec![lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]];
    for s in supports {
        poly = geometry::clip(&poly, s.direction, s.offset);
    }
    poly
}

/// Where the region touches a side of the window, the LP without the window in that
/// side's normal says how far the region goes on, or that it does not end.
fn check_beyond_window(
    problem: &TranscribedProblem,
    state: &CentroidalState,
    slice: Slice,
    region: &mut CaptureRegion,
) -> Result<(), PlanError> {
    let [lo, hi] = region.window;
    let width = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let near = |a: f64, b: f64| (a - b).abs() <= 1e-6 * width;
    let sides: [(Point, bool); 4] = [
        ([1.0, 0.0], region.inner.iter().any(|p| near(p[0], hi[0]))),
        ([0.0, 1.0], region.inner.iter().any(|p| near(p[1], hi[1]))),
        ([-1.0, 0.0], region.inner.iter().any(|p| near(p[0], lo[0]))),
        ([0.0, -1.0], region.inner.iter().any(|p| near(p[1], lo[1]))),
    ];
    if !sides.iter().any(|s| s.1) {
        return Ok(());
    }
    region.reaches_window = true;
    let mut free = SliceLp::new(problem, state, slice, None, true);
    for (direction, touched) in sides {
        if !touched {
            continue;
        }
        let (support, point) = match free.support_value(direction, region)? {
            Some(Ok(point)) => (Some(geometry::dot(direction, point)), Some(point)),
            Some(Err(())) => (None, None),
            None => continue,
        };
        region.beyond_window.push(BeyondWindow {
            direction,
            support,
            point,
        });
    }
    Ok(())
}

/// What the support and feasibility LPs need to check a support point's trajectory.
struct Checker<'a> {
    plan: &'a ContactPlan,
    state: &'a CentroidalState,
    settings: &'a PlannerSettings,
    problem: &'a TranscribedProblem,
    slice: Slice,
}

impl Checker<'_> {
    /// The largest scaled residual of the trajectory in `x` from the state at `point`.
    fn verification(&self, x: &[f64], point: Point) -> f64 {
        let p = self.problem;
        let trajectory = Trajectory::decode(self.plan, &p.schedule, &p.layout, &p.scaling, x);
        let state = self.slice.state_at(self.state, point);
        let active = |j: usize| self.plan.phases[p.layout.knot_phase(j)].active.clone();
        verify(
            self.plan,
            &state,
            self.settings.integrator,
            &active,
            &trajectory,
        )
        .max()
    }
}

enum Support {
    Found(SupportPoint),
    Infeasible,
    Failed(String),
}

enum Feasibility {
    Point(Point),
    Infeasible { z: Vec<f64> },
    Failed(String),
}

/// P1's constraints with the two sliced coordinates as extra variables (the last two
/// columns), optionally bounded to a window:
/// ```text
/// [ A_eq    C ] [X]   =  b_eq(rbar, vbar)
/// [ A_ineq  0 ] [s]  <=  b_ineq
/// [ 0      +-I]      <=  window
/// ```
/// C is minus the derivative of x_init with respect to s (module docs).
struct SliceLp {
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    /// Columns of the trajectory; s is at columns n and n + 1.
    n: usize,
    solver: Option<DefaultSolver<f64>>,
    reuse: bool,
    robust: bool,
}

struct LpAnswer {
    status: SolverStatus,
    x: Vec<f64>,
    z: Vec<f64>,
    iterations: u32,
}

impl SliceLp {
    fn new(
        problem: &TranscribedProblem,
        state: &CentroidalState,
        slice: Slice,
        window: Option<[Point; 2]>,
        reuse: bool,
    ) -> Self {
        let n = problem.n_vars();
        let m = problem.n_eq + problem.n_ineq;
        let init = problem
            .groups
            .iter()
            .find(|g| g.kind == GroupKind::InitialState)
            .expect("every transcription has the initial state")
            .rows
            .start;
        // The held part of the state: the sliced coordinates zeroed.
        let held = slice.state_at(state, [0.0, 0.0]);
        let (rbar, vbar) = (held.com, held.com_velocity);
        let mass = problem.scaling.mass;
        let mut b = problem.b.clone();
        let l2 = held.angular_momentum / mass + rbar.cross(&vbar);
        for k in 0..3 {
            b[init + L2 + k] = l2[k];
            b[init + COM + k] = rbar[k];
            b[init + VEL + k] = vbar[k];
        }
        let a = &problem.a;
        let mut colptr = a.colptr.clone();
        let mut rowval = a.rowval.clone();
        let mut nzval = a.nzval.clone();
        let extra_rows = if window.is_some() { 4 } else { 0 };
        for (col, coordinate) in slice.axes().iter().enumerate() {
            // x_init = const + (dx_init/ds) s  =>  x_0 - (dx_init/ds) s = const.
            let (dr, dv, dl2) = match *coordinate {
                StateCoordinate::Com(i) => {
                    let e = unit(i);
                    (e, Vector3::zeros(), e.cross(&vbar))
                }
                StateCoordinate::ComVelocity(i) => {
                    let e = unit(i);
                    (Vector3::zeros(), e, rbar.cross(&e))
                }
            };
            let mut entries: Vec<(usize, f64)> = Vec::new();
            for k in 0..3 {
                entries.push((init + L2 + k, -dl2[k]));
                entries.push((init + COM + k, -dr[k]));
                entries.push((init + VEL + k, -dv[k]));
            }
            if window.is_some() {
                // Rows m + 2 col: s_col <= hi; m + 2 col + 1: -s_col <= -lo.
                entries.push((m + 2 * col, 1.0));
                entries.push((m + 2 * col + 1, -1.0));
            }
            entries.retain(|e| e.1 != 0.0);
            entries.sort_by_key(|e| e.0);
            for (row, value) in entries {
                rowval.push(row);
                nzval.push(value);
            }
            colptr.push(rowval.len());
        }
        if let Some([lo, hi]) = window {
            b.extend([hi[0], -lo[0], hi[1], -lo[1]]);
        }
        let a = CscMatrix::new(m + extra_rows, n + 2, colptr, rowval, nzval);
        SliceLp {
            a,
            b,
            cones: vec![
                SupportedConeT::ZeroConeT(problem.n_eq),
                SupportedConeT::NonnegativeConeT(problem.n_ineq + extra_rows),
            ],
            n,
            solver: None,
            reuse,
            robust: false,
        }
    }

    fn solve(&mut self, q: &[f64], region: &mut CaptureRegion) -> Result<LpAnswer, String> {
        let start = Instant::now();
        let fresh = !self.reuse || self.solver.is_none();
        if fresh {
            let p = CscMatrix::zeros((self.n + 2, self.n + 2));
            let solver = DefaultSolver::new(
                &p,
                q,
                &self.a,
                &self.b,
                &self.cones,
                clarabel_settings(&lp_options(self.robust)),
            )
            .map_err(|e| format!("Clarabel setup failed: {e}"))?;
            self.solver = Some(solver);
        } else {
            let solver = self.solver.as_mut().expect("checked above");
            solver
                .update_q(&q.to_vec())
                .map_err(|e| format!("Clarabel data update failed: {e}"))?;
        }
        let solver = self.solver.as_mut().expect("set above");
        solver.solve();
        let sol = &solver.solution;
        region.lp_count += 1;
        region.ipm_iterations += sol.iterations;
        region.lp_seconds += start.elapsed().as_secs_f64();
        Ok(LpAnswer {
            status: sol.status,
            x: sol.x.clone(),
            z: sol.z.clone(),
            iterations: sol.iterations,
        })
    }

    /// From here on with iterative refinement, on a fresh instance.
    fn switch_to_robust(&mut self) -> bool {
        if self.robust {
            return false;
        }
        self.robust = true;
        self.solver = None;
        true
    }

    fn objective(&self, direction: Point) -> Vec<f64> {
        let mut q = vec![0.0; self.n + 2];
        q[self.n] = -direction[0];
        q[self.n + 1] = -direction[1];
        q
    }

    /// The weak-duality bound `b' z` on `d . s` and the first-order margin of its
    /// residual `rho = A' z + q` (module docs).
    fn dual_bound(&self, q: &[f64], answer: &LpAnswer) -> (f64, f64) {
        let a = &self.a;
        let bound: f64 = self.b.iter().zip(&answer.z).map(|(b, z)| b * z).sum();
        let mut margin = 0.0;
        for (col, (&qc, &xc)) in q.iter().zip(&answer.x).enumerate() {
            let mut rho = qc;
            for k in a.colptr[col]..a.colptr[col + 1] {
                rho += a.nzval[k] * answer.z[a.rowval[k]];
            }
            margin += rho.abs() * xc.abs();
        }
        (bound, margin)
    }

    fn support(
        &mut self,
        direction: Point,
        checker: &Checker,
        region: &mut CaptureRegion,
    ) -> Result<Support, PlanError> {
        let q = self.objective(direction);
        loop {
            let answer = match self.solve(&q, region) {
                Ok(a) => a,
                Err(e) => return Ok(Support::Failed(e)),
            };
            if is_infeasible(answer.status) {
                return Ok(Support::Infeasible);
            }
            if !is_solved(answer.status) {
                if self.switch_to_robust() {
                    continue;
                }
                return Ok(Support::Failed(format!(
                    "the support LP in direction [{:.4}, {:.4}] ended with {:?}",
                    direction[0], direction[1], answer.status
                )));
            }
            let point = [answer.x[self.n], answer.x[self.n + 1]];
            let verification = checker.verification(&answer.x[..self.n], point);
            let verified = verification <= VERIFICATION_TOLERANCE;
            if !verified && self.switch_to_robust() {
                continue;
            }
            let (bound, margin) = self.dual_bound(&q, &answer);
            let value = geometry::dot(direction, point);
            let offset = (bound + margin).max(value);
            region.max_certificate_margin = region.max_certificate_margin.max(margin);
            return Ok(Support::Found(SupportPoint {
                direction,
                point,
                offset,
                gap: offset - value,
                verification,
                verified,
                ipm_iterations: answer.iterations,
            }));
        }
    }

    /// P1 with the sliced coordinates free: some capturable point of the slice, or the
    /// certificate that there is none.
    fn feasible_point(&mut self, region: &mut CaptureRegion) -> Result<Feasibility, PlanError> {
        let q = vec![0.0; self.n + 2];
        loop {
            let answer = match self.solve(&q, region) {
                Ok(a) => a,
                Err(e) => return Ok(Feasibility::Failed(e)),
            };
            if is_infeasible(answer.status) {
                return Ok(Feasibility::Infeasible { z: answer.z });
            }
            if is_solved(answer.status) {
                return Ok(Feasibility::Point([answer.x[self.n], answer.x[self.n + 1]]));
            }
            if !self.switch_to_robust() {
                return Ok(Feasibility::Failed(format!(
                    "the feasibility LP of the slice ended with {:?}",
                    answer.status
                )));
            }
        }
    }

    /// The maximiser of `d . s`: `Some(Ok(point))`, `Some(Err(()))` when unbounded,
    /// `None` when the solver gave no answer.
    fn support_value(
        &mut self,
        direction: Point,
        region: &mut CaptureRegion,
    ) -> Result<Option<Result<Point, ()>>, PlanError> {
        let q = self.objective(direction);
        loop {
            let answer = match self.solve(&q, region) {
                Ok(a) => a,
                Err(_) => return Ok(None),
            };
            if matches!(
                answer.status,
                SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible
            ) {
                return Ok(Some(Err(())));
            }
            if is_solved(answer.status) {
                return Ok(Some(Ok([answer.x[self.n], answer.x[self.n + 1]])));
            }
            if !self.switch_to_robust() {
                return Ok(None);
            }
        }
    }
}

fn is_solved(status: SolverStatus) -> bool {
    matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

fn is_infeasible(status: SolverStatus) -> bool {
    matches!(
        status,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
    )
}

fn unit(i: usize) -> Vector3<f64> {
    let mut e = Vector3::zeros();
    e[i] = 1.0;
    e
}

/// Convex polygons of a few hundred vertices: a hull, a half-plane clip, areas and
/// distances. Written here because they are a few lines each; a geometry crate (geo)
/// would bring a dozen dependencies into a core that otherwise needs only nalgebra and
/// Clarabel.
pub mod geometry {
    /// A point of a slice (its two coordinates).
    pub type Point = [f64; 2];

    pub fn dot(a: Point, b: Point) -> f64 {
        a[0] * b[0] + a[1] * b[1]
    }

    pub fn normalized(v: Point) -> Point {
        let n = v[0].hypot(v[1]);
        [v[0] / n, v[1] / n]
    }

    fn sub(a: Point, b: Point) -> Point {
        [a[0] - b[0], a[1] - b[1]]
    }

    /// (a - o) x (b - o): positive when o, a, b turn counter-clockwise.
    pub fn cross(o: Point, a: Point, b: Point) -> f64 {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    }

    /// Andrew's monotone chain: the hull counter-clockwise, collinear points dropped.
    pub fn convex_hull(points: &[Point]) -> Vec<Point> {
        let mut pts: Vec<Point> = points
            .iter()
            .copied()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .collect();
        pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        pts.dedup();
        if pts.len() < 3 {
            return pts;
        }
        let mut hull: Vec<Point> = Vec::with_capacity(2 * pts.len());
        for pass in 0..2 {
            let start = hull.len();
            let iter: Box<dyn Iterator<Item = &Point>> = if pass == 0 {
                Box::new(pts.iter())
            } else {
                Box::new(pts.iter().rev())
            };
            for &p in iter {
                while hull.len() >= start + 2
                    && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
                {
                    hull.pop();
                }
                hull.push(p);
            }
            hull.pop();
        }
        hull
    }

    /// The part of a convex polygon (counter-clockwise) with `d . x <= h`.
    pub fn clip(poly: &[Point], d: Point, h: f64) -> Vec<Point> {
        let mut out = Vec::with_capacity(poly.len() + 1);
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            let (fa, fb) = (dot(d, a) - h, dot(d, b) - h);
            if fa <= 0.0 {
                out.push(a);
            }
            if (fa < 0.0 && fb > 0.0) || (fa > 0.0 && fb < 0.0) {
                let t = fa / (fa - fb);
                out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
        }
        out.dedup_by(|a, b| a == b);
        if out.len() > 1 && out.first() == out.last() {
            out.pop();
        }
        out
    }

    /// Shoelace area (counter-clockwise positive).
    pub fn area(poly: &[Point]) -> f64 {
        let n = poly.len();
        if n < 3 {
            return 0.0;
        }
        (0..n)
            .map(|i| {
                let (a, b) = (poly[i], poly[(i + 1) % n]);
                a[0] * b[1] - a[1] * b[0]
            })
            .sum::<f64>()
            / 2.0
    }

    fn closest_on_segment(p: Point, a: Point, b: Point) -> Point {
        let ab = sub(b, a);
        let len2 = dot(ab, ab);
        if len2 == 0.0 {
            return a;
        }
        let t = (dot(sub(p, a), ab) / len2).clamp(0.0, 1.0);
        [a[0] + t * ab[0], a[1] + t * ab[1]]
    }

    /// Distance from `p` to a convex polygon (counter-clockwise; 0 inside) and the
    /// polygon's nearest point. Infinite for an empty polygon.
    pub fn distance_to_convex(p: Point, poly: &[Point]) -> (f64, Point) {
        match poly.len() {
            0 => return (f64::INFINITY, p),
            1 => {
                let d = sub(p, poly[0]);
                return (d[0].hypot(d[1]), poly[0]);
            }
            _ => {}
        }
        let n = poly.len();
        if n >= 3 && (0..n).all(|i| cross(poly[i], poly[(i + 1) % n], p) >= 0.0) {
            return (0.0, p);
        }
        let mut best = (f64::INFINITY, p);
        for i in 0..n {
            let c = closest_on_segment(p, poly[i], poly[(i + 1) % n]);
            let d = sub(p, c);
            let dist = d[0].hypot(d[1]);
            if dist < best.0 {
                best = (dist, c);
            }
        }
        best
    }

    /// The Hausdorff distance from `outer` to `inner` (max over outer's vertices of
    /// the distance to inner: the distance to a convex set is convex, so a vertex
    /// attains it), that vertex, and its nearest point of `inner`.
    pub fn hausdorff(outer: &[Point], inner: &[Point]) -> (f64, Point, Point) {
        let mut worst = (0.0, [0.0; 2], [0.0; 2]);
        if inner.is_empty() {
            return (
                f64::INFINITY,
                outer.first().copied().unwrap_or_default(),
                [0.0; 2],
            );
        }
        for &v in outer {
            let (d, near) = distance_to_convex(v, inner);
            if d > worst.0 {
                worst = (d, v, near);
            }
        }
        worst
    }
}

#[cfg(test)]
mod tests {
    use super::geometry::*;
    use super::*;
    use crate::solve::capturability;
    use crate::test_plans;

    #[test]
    fn hull_is_counter_clockwise_without_interior_or_collinear_points() {
        let pts = [
            [0.0, 0.0],
            [1.0, 0.0],
            [2.0, 0.0],
            [2.0, 2.0],
            [0.0, 2.0],
            [1.0, 1.0],
            [0.0, 2.0],
        ];
        let hull = convex_hull(&pts);
        assert_eq!(hull, vec![[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]);
        assert!((area(&hull) - 4.0).abs() < 1e-15);
        assert_eq!(convex_hull(&[[1.0, 1.0], [1.0, 1.0]]), vec![[1.0, 1.0]]);
    }

    #[test]
    fn clipping_a_square_by_a_diagonal_half_plane_leaves_a_triangle() {
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let d = normalized([1.0, 1.0]);
        let tri = clip(&square, d, dot(d, [0.5, 0.5]) - 1e-12);
        assert_eq!(tri.len(), 3, "{tri:?}");
        assert!((area(&tri) - 0.5).abs() < 1e-9);
        // Nothing left beyond the plane; everything kept inside it.
        assert!(clip(&square, [1.0, 0.0], -1.0).is_empty());
        assert_eq!(clip(&square, [1.0, 0.0], 5.0).len(), 4);
    }

    #[test]
    fn distances_to_a_polygon_and_the_hausdorff_distance() {
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert_eq!(distance_to_convex([0.5, 0.5], &square).0, 0.0);
        assert!((distance_to_convex([2.0, 0.5], &square).0 - 1.0).abs() < 1e-15);
        assert!((distance_to_convex([2.0, 2.0], &square).0 - 2f64.sqrt()).abs() < 1e-15);
        let bigger = [[-1.0, -1.0], [2.0, -1.0], [2.0, 2.0], [-1.0, 2.0]];
        let (h, far, near) = hausdorff(&bigger, &square);
        assert!((h - 2f64.sqrt()).abs() < 1e-15);
        assert!((distance_to_convex(far, &square).0 - h).abs() < 1e-15);
        assert!(near[0] == 0.0 || near[0] == 1.0);
    }

    #[test]
    fn slices_parse_and_bilinear_ones_are_refused_naming_the_field() {
        assert_eq!(Slice::parse("com.x,com.y").unwrap(), Slice::COM_XY);
        assert_eq!(
            Slice::parse(" com_velocity.x , com_velocity.y").unwrap(),
            Slice::COM_VELOCITY_XY
        );
        assert!(Slice::parse("com.x,com_velocity.x").is_ok());
        let e = Slice::parse("com.x,com_velocity.y").unwrap_err();
        assert_eq!(e.field, "slice");
        assert!(e.reason.contains("bilinear"), "{e}");
        let e = Slice::parse("com.w,com.y").unwrap_err();
        assert!(e.to_string().contains("'com.w'"), "{e}");
        assert!(Slice::parse("com.x").is_err());
        assert!(Slice::parse("com.x,com.x").is_err());
    }

    /// L2_0 from the slice's affine columns against eq. 10 evaluated directly, for every
    /// accepted slice, at points away from the state.
    #[test]
    fn the_initial_state_rows_are_eq_10_exactly_for_every_accepted_slice() {
        let (plan, mut state) = test_plans::capture_double_support();
        state.angular_momentum = Vector3::new(0.3, -0.2, 0.1);
        state.com_velocity.z = -0.05;
        let settings = PlannerSettings::default();
        let problem = TranscribedProblem::new(&plan, &state, &settings).unwrap();
        let coords = [
            StateCoordinate::Com(0),
            StateCoordinate::Com(1),
            StateCoordinate::Com(2),
            StateCoordinate::ComVelocity(0),
            StateCoordinate::ComVelocity(1),
            StateCoordinate::ComVelocity(2),
        ];
        let mut tried = 0;
        for a in coords {
            for b in coords {
                let Ok(slice) = Slice::new(a, b) else {
                    continue;
                };
                tried += 1;
                let lp = SliceLp::new(&problem, &state, slice, None, true);
                let s = [0.37, -1.21];
                let at = slice.state_at(&state, s);
                let l2 = at.angular_momentum / plan.mass + at.com.cross(&at.com_velocity);
                let want = [l2, at.com, at.com_velocity];
                // Row r of the initial group: x_0[r] + C[r] s = b[r], so x_0 = b - C s.
                let n = lp.n;
                for (block, offset) in [L2, COM, VEL].iter().enumerate() {
                    for (k, &want_k) in want[block].iter().enumerate() {
                        let row = offset + k;
                        let mut c = [0.0; 2];
                        for (col, ci) in c.iter_mut().enumerate() {
                            let a = &lp.a;
                            for idx in a.colptr[n + col]..a.colptr[n + col + 1] {
                                if a.rowval[idx] == row {
                                    *ci = a.nzval[idx];
                                }
                            }
                        }
                        let x0 = lp.b[row] - c[0] * s[0] - c[1] * s[1];
                        assert!(
                            (x0 - want_k).abs() < 1e-14,
                            "{slice}: row {row}: {x0} vs {want_k}"
                        );
                    }
                }
            }
        }
        assert_eq!(tried, 6 * 5 - 12, "30 ordered pairs minus 12 bilinear ones");
    }

    /// The region of the double-support capture: the state itself is inside (P1 says
    /// it is capturable), the polygons nest, and P1 agrees on either side.
    #[test]
    fn double_support_region_agrees_with_p1_on_both_sides() {
        let (plan, state) = test_plans::capture_double_support();
        let settings = PlannerSettings {
            time_step: 0.05,
            ..PlannerSettings::default()
        };
        let options = CaptureRegionOptions {
            tolerance: 5e-3,
            ..CaptureRegionOptions::default()
        };
        let region =
            capture_region_with(&plan, &state, &settings, Slice::COM_XY, &options).expect("valid");
        assert!(region.converged, "{}", region.message);
        assert!(!region.empty);
        assert!(region.tolerance <= 5e-3);
        assert!(region.inner.len() >= 3);
        assert!(area(&region.inner) > 0.0 && area(&region.outer) >= area(&region.inner));
        for &v in &region.inner {
            assert!(region.distance_to_outer(v) < 1e-9, "{v:?} outside outer");
        }
        assert!(capturability(&plan, &state, &settings)
            .unwrap()
            .capturable());
        assert!(region.distance_to_inner(region.state_point) == 0.0);
        // Just beyond the outer polygon, along each support direction.
        for s in region.supports.iter().step_by(3) {
            let beyond = [
                s.point[0] + s.direction[0] * (s.gap + 2e-3),
                s.point[1] + s.direction[1] * (s.gap + 2e-3),
            ];
            let at = Slice::COM_XY.state_at(&state, beyond);
            assert_eq!(
                capturability(&plan, &at, &settings).unwrap().answer,
                crate::solve::CaptureAnswer::NotCapturable,
                "{beyond:?} beyond the outer polygon"
            );
        }
    }
}
