//! SVG plots of a plan for a person to look at (`centroidal plan SCENARIO --plot DIR`),
//! after the paper's figures: the CoM path among the contacts (Figs. 2, 4a, 5a), the
//! angular momentum about the CoM per iteration (Figs. 2-3), the normal forces of the
//! final iterate (Fig. 4b).
//!
//! Text needs no font: plotters is built without a font feature (neither `ttf` nor
//! `ab_glyph`), so its font layer only estimates text extents for the layout, and the
//! SVG backend writes every caption and label as an SVG `<text>` element that the
//! viewer renders. Nothing is read from the system (no fontconfig, no font file), so
//! this works on a bare, offline CI machine.
//!
//! Every picture is first rendered into a string and then written, so a failure is an
//! `io::Error` from here, never a half-written file from a backend's `Drop`.

use centroidal_core::model::{ContactKind, ContactPlan};
use centroidal_core::solve::{Iterate, PlanResult};
use nalgebra::Vector3;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::io;
use std::ops::Range;
use std::path::{Path, PathBuf};

pub const COM_PATH_FILE: &str = "com_path.svg";
pub const ANGULAR_MOMENTUM_FILE: &str = "angular_momentum.svg";
pub const NORMAL_FORCES_FILE: &str = "normal_forces.svg";

/// Result of drawing onto the SVG backend, whose error type is `io::Error`.
pub(super) type Drawn = Result<(), DrawingAreaErrorKind<io::Error>>;
pub(super) type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
/// Draws one picture onto its canvas.
pub(super) type Painter<'f> = &'f dyn Fn(&Area) -> Drawn;
/// The plotted quantity of an angular momentum sample: |L| or a component.
type Quantity<'f> = &'f dyn Fn(&Vector3<f64>) -> f64;

const FONT: &str = "sans-serif";
pub(super) const TITLE_SIZE: u32 = 24;
pub(super) const CAPTION_SIZE: u32 = 19;
pub(super) const LABEL_SIZE: u32 = 15;
pub(super) const MARGIN: u32 = 12;
pub(super) const X_LABEL_AREA: u32 = 48;
pub(super) const Y_LABEL_AREA: u32 = 72;
/// Most iterations named in a legend; the others are still drawn.
const MAX_LEGEND_ITERATIONS: usize = 8;

/// Writes `com_path.svg`, `angular_momentum.svg` and `normal_forces.svg` into `dir`
/// (created if needed) and returns their paths. With no feasible iterate the pictures
/// still show the contacts and empty axes, saying so in their titles.
pub fn write_plots(
    dir: &Path,
    plan: &ContactPlan,
    result: &PlanResult,
) -> io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let pictures: [(&str, (u32, u32), Painter); 3] = [
        (COM_PATH_FILE, (1300, 680), &|root| {
            draw_com_path(root, plan, result)
        }),
        (ANGULAR_MOMENTUM_FILE, (1300, 860), &|root| {
            draw_angular_momentum(root, plan, result)
        }),
        (NORMAL_FORCES_FILE, (1200, 600), &|root| {
            draw_normal_forces(root, plan, result)
        }),
    ];
    let mut written = Vec::with_capacity(pictures.len());
    for (name, size, draw) in pictures {
        let svg =
            render(size, draw).map_err(|e| io::Error::other(format!("cannot draw {name}: {e}")))?;
        let path = dir.join(name);
        std::fs::write(&path, svg)?;
        written.push(path);
    }
    Ok(written)
}

/// Draws onto a white canvas of `size` pixels and returns the SVG text.
pub(super) fn render(size: (u32, u32), draw: Painter) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        draw(&root).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

pub(super) fn text(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// Running min/max of finite values, widened to a usable axis range.
#[derive(Debug, Clone, Copy)]
pub(super) struct Bounds {
    min: f64,
    max: f64,
}

impl Bounds {
    pub(super) fn empty() -> Self {
        Bounds {
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }

    pub(super) fn include(&mut self, v: f64) {
        if v.is_finite() {
            self.min = self.min.min(v);
            self.max = self.max.max(v);
        }
    }

    /// `fallback` when nothing finite was seen; then `frac` of the width (at least
    /// `min_pad`) added on each side, so a constant signal still gets a non-empty axis.
    pub(super) fn padded(self, frac: f64, min_pad: f64, fallback: Range<f64>) -> Range<f64> {
        let (lo, hi) = if self.min <= self.max {
            (self.min, self.max)
        } else {
            (fallback.start, fallback.end)
        };
        let pad = ((hi - lo) * frac).max(min_pad);
        if (hi - lo + 2.0 * pad).is_finite() {
            lo - pad..hi + pad
        } else {
            // Values near f64::MAX: an axis wider than f64 cannot be drawn.
            fallback
        }
    }
}

/// Widens the ranges so one metre takes as many pixels on both axes of a plotting area
/// of `pixels` (width, height): the geometry is not distorted.
pub(super) fn equal_scale(
    x: Range<f64>,
    y: Range<f64>,
    pixels: (u32, u32),
) -> (Range<f64>, Range<f64>) {
    let (pw, ph) = (f64::from(pixels.0.max(1)), f64::from(pixels.1.max(1)));
    let metres_per_pixel = ((x.end - x.start) / pw).max((y.end - y.start) / ph);
    let centred = |r: Range<f64>, px: f64| {
        let (mid, half) = ((r.start + r.end) / 2.0, metres_per_pixel * px / 2.0);
        mid - half..mid + half
    };
    (centred(x, pw), centred(y, ph))
}

/// Ordered colours for iterations: the hue runs from orange (first) to dark blue
/// (last), so the eye reads the order without the legend.
fn iteration_color(index: usize, count: usize) -> HSLColor {
    let s = if count > 1 {
        index as f64 / (count - 1) as f64
    } else {
        1.0
    };
    HSLColor((30.0 + 200.0 * s) / 360.0, 0.85, 0.55 - 0.25 * s)
}

/// Distinct, dark enough colours for contacts (the "tab10" palette), repeating.
/// A contact in a 2-D view: a rectangle as a closed outline over a faint fill of opacity
/// `fill`, a point as a triangle.
pub(super) fn draw_contact_shape(
    chart: &mut ChartContext<
        '_,
        SVGBackend<'_>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    kind: ContactKind,
    corners: &[(f64, f64)],
    centre: (f64, f64),
    color: RGBColor,
    fill: f64,
) -> Drawn {
    match kind {
        ContactKind::Surface => {
            chart.draw_series(std::iter::once(Polygon::new(
                corners.to_vec(),
                color.mix(fill).filled(),
            )))?;
            let mut outline = corners.to_vec();
            outline.extend(corners.first().copied());
            chart.draw_series(std::iter::once(PathElement::new(
                outline,
                color.stroke_width(2),
            )))?;
        }
        ContactKind::Point => {
            chart.draw_series(std::iter::once(TriangleMarker::new(
                centre,
                7,
                color.filled(),
            )))?;
        }
    }
    Ok(())
}

pub(super) fn contact_color(index: usize) -> RGBColor {
    const COLORS: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (214, 39, 40),
        (44, 160, 44),
        (148, 103, 189),
        (255, 127, 14),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    let (r, g, b) = COLORS[index % COLORS.len()];
    RGBColor(r, g, b)
}

/// Which iterations the legend names: all when few, else the first, the last and evenly
/// spaced ones between.
fn legend_iterations(count: usize) -> Vec<bool> {
    if count <= MAX_LEGEND_ITERATIONS {
        return vec![true; count];
    }
    let mut named = vec![false; count];
    for k in 0..MAX_LEGEND_ITERATIONS {
        named[k * (count - 1) / (MAX_LEGEND_ITERATIONS - 1)] = true;
    }
    named
}

/// Times (s from the plan's start) where the active contact set changes.
fn phase_switch_times(plan: &ContactPlan) -> Vec<f64> {
    let mut t = 0.0;
    let mut switches = Vec::new();
    for phase in plan.phases.iter().take(plan.phases.len().saturating_sub(1)) {
        t += phase.duration;
        switches.push(t);
    }
    switches
}

fn no_iterate_note(result: &PlanResult) -> String {
    format!(" — no feasible iterate ({})", result.status.name())
}

// ---------------------------------------------------------------------------------------
// com_path.svg

/// A projection of the world onto a drawing plane: which coordinates are the axes.
struct View {
    caption: &'static str,
    axes: (usize, usize),
    labels: (&'static str, &'static str),
}

const TOP_VIEW: View = View {
    caption: "top view (x-y)",
    axes: (0, 1),
    labels: ("x [m]", "y [m]"),
};
const SIDE_VIEW: View = View {
    caption: "side view (x-z)",
    axes: (0, 2),
    labels: ("x [m]", "z [m]"),
};

fn draw_com_path(root: &Area, plan: &ContactPlan, result: &PlanResult) -> Drawn {
    let title = match result.best() {
        Some(best) => format!(
            "CoM path of iteration {} (final) among the contacts — plan '{}'",
            best.iteration, plan.plan_id
        ),
        None => format!(
            "CoM path — plan '{}'{}",
            plan.plan_id,
            no_iterate_note(result)
        ),
    };
    let body = root.titled(&title, text(TITLE_SIZE))?;
    let panels = body.split_evenly((1, 2));
    draw_com_view(&panels[0], &TOP_VIEW, plan, &result.iterates)?;
    draw_com_view(&panels[1], &SIDE_VIEW, plan, &result.iterates)
}

fn draw_com_view(panel: &Area, view: &View, plan: &ContactPlan, iterates: &[Iterate]) -> Drawn {
    let (a, b) = view.axes;
    let project = |p: &Vector3<f64>| (p[a], p[b]);

    let (mut xb, mut yb) = (Bounds::empty(), Bounds::empty());
    let points = plan.contacts.iter().flat_map(|c| c.corners()).chain(
        iterates
            .iter()
            .flat_map(|it| it.trajectory.com.iter().copied()),
    );
    for p in points {
        let (x, y) = project(&p);
        xb.include(x);
        yb.include(y);
    }
    // What the legend should not hide: the CoM paths and the contacts' areas.
    let occupied: Vec<(f64, f64)> = plan
        .contacts
        .iter()
        .flat_map(|c| surface_samples(&c.corners()))
        .chain(
            iterates
                .iter()
                .flat_map(|it| it.trajectory.com.iter().copied()),
        )
        .map(|p| project(&p))
        .collect();

    let area = panel.titled(view.caption, text(CAPTION_SIZE))?;
    let (w, h) = area.dim_in_pixel();
    let plot_pixels = (
        w.saturating_sub(2 * MARGIN + Y_LABEL_AREA),
        h.saturating_sub(2 * MARGIN + X_LABEL_AREA),
    );
    let (mut x_range, mut y_range) = equal_scale(
        xb.padded(0.08, 0.05, -0.5..0.5),
        yb.padded(0.08, 0.05, -0.5..0.5),
        plot_pixels,
    );
    // Legend: the final iteration, the earlier ones, start and end.
    let final_label = iterates
        .last()
        .map(|it| format!("iteration {} (final)", it.iteration))
        .unwrap_or_default();
    let entries = if iterates.len() > 1 { 4 } else { 3 };
    let footprint = legend_footprint(entries, final_label.len(), plot_pixels);
    let (mut legend_corner, covered) = emptiest_corner(&occupied, &x_range, &y_range, footprint);
    if covered > 0 && !iterates.is_empty() {
        // No free corner: make room for the legend above the drawing.
        y_range.end += (footprint.1 + 0.03) / (1.0 - footprint.1) * (y_range.end - y_range.start);
        (x_range, y_range) = equal_scale(x_range, y_range, plot_pixels);
        legend_corner = emptiest_corner(&occupied, &x_range, &y_range, footprint).0;
    }
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x_range.clone(), y_range.clone())?;
    let (x_width, y_width) = (x_range.end - x_range.start, y_range.end - y_range.start);
    chart
        .configure_mesh()
        .x_desc(view.labels.0)
        .y_desc(view.labels.1)
        .x_label_formatter(&|v| tick_label(*v, x_width))
        .y_label_formatter(&|v| tick_label(*v, y_width))
        .axis_desc_style(text(LABEL_SIZE + 1))
        .label_style(text(LABEL_SIZE - 1))
        .light_line_style(BLACK.mix(0.04))
        .bold_line_style(BLACK.mix(0.12))
        .draw()?;

    // Contacts: rectangles as closed outlines over a faint fill, points as triangles.
    let mut label_pixels: Vec<(i32, i32)> = Vec::new();
    for (i, contact) in plan.contacts.iter().enumerate() {
        let color = contact_color(i);
        let corners: Vec<(f64, f64)> = contact.corners().iter().map(project).collect();
        let centre = project(&contact.position);
        draw_contact_shape(&mut chart, contact.kind, &corners, centre, color, 0.18)?;
        // Contacts seen edge-on or from above can coincide in a view (both feet in the
        // side view): stack such labels instead of printing them over each other.
        let anchor = chart.backend_coord(&centre);
        let stacked = label_pixels
            .iter()
            .filter(|p| (p.0 - anchor.0).abs() < 80 && (p.1 - anchor.1).abs() < 60)
            .count() as i32;
        label_pixels.push(anchor);
        let style = text(LABEL_SIZE)
            .color(&color)
            .pos(Pos::new(HPos::Center, VPos::Top));
        chart.draw_series(std::iter::once(
            EmptyElement::at(centre)
                + Text::new(contact.name.clone(), (0, 8 + 17 * stacked), style),
        ))?;
    }

    // Earlier iterates faintly, the final one bold, as in the paper's Fig. 2.
    let Some((last, earlier)) = iterates.split_last() else {
        return Ok(());
    };
    let path = |it: &Iterate| -> Vec<(f64, f64)> {
        it.trajectory
            .com
            .iter()
            .map(project)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect()
    };
    for (k, it) in earlier.iter().enumerate() {
        let series = chart.draw_series(LineSeries::new(path(it), BLACK.mix(0.4)))?;
        if k == 0 {
            let label = if earlier.len() == 1 {
                format!("iteration {}", it.iteration)
            } else {
                format!(
                    "iterations {}-{}",
                    it.iteration,
                    earlier[earlier.len() - 1].iteration
                )
            };
            series
                .label(label)
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], BLACK.mix(0.4)));
        }
    }
    let final_color = RGBColor(20, 60, 170);
    let final_path = path(last);
    chart
        .draw_series(LineSeries::new(
            final_path.clone(),
            final_color.stroke_width(3),
        ))?
        .label(final_label)
        .legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 24, y)], final_color.stroke_width(3))
        });
    if let (Some(&start), Some(&end)) = (final_path.first(), final_path.last()) {
        chart
            .draw_series(std::iter::once(Circle::new(start, 6, GREEN.filled())))?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 12, y), 5, GREEN.filled()));
        chart
            .draw_series(std::iter::once(Cross::new(end, 7, RED.stroke_width(3))))?
            .label("end")
            .legend(|(x, y)| Cross::new((x + 12, y), 5, RED.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .position(legend_corner)
        .label_font(text(LABEL_SIZE - 1))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()
}

/// Points spread over a contact's rectangle (bilinear in its corners); the point itself
/// for a point contact.
fn surface_samples(corners: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    let [c0, c1, c2, c3] = corners else {
        return corners.to_vec();
    };
    let steps = 6;
    let mut samples = Vec::with_capacity((steps + 1) * (steps + 1));
    for i in 0..=steps {
        for j in 0..=steps {
            let (u, v) = (i as f64 / steps as f64, j as f64 / steps as f64);
            let near = c0 + (c1 - c0) * u;
            let far = c3 + (c2 - c3) * u;
            samples.push(near + (far - near) * v);
        }
    }
    samples
}

/// The fraction of a plotting area of `plot_pixels` that a legend of `entries` lines,
/// the longest `longest` characters, covers (plotters' legend layout at LABEL_SIZE - 1,
/// with a margin).
fn legend_footprint(entries: usize, longest: usize, plot_pixels: (u32, u32)) -> (f64, f64) {
    let width = 55.0 + 6.5 * longest as f64;
    let height = 20.0 + 18.0 * entries as f64;
    (
        (width / f64::from(plot_pixels.0.max(1))).min(1.0),
        (height / f64::from(plot_pixels.1.max(1))).min(1.0),
    )
}

/// The corner of the plot, of the `footprint` (fractions of width and height) a legend
/// covers, that holds the fewest of `occupied`, ties going to the upper left; and how
/// many it holds.
fn emptiest_corner(
    occupied: &[(f64, f64)],
    x: &Range<f64>,
    y: &Range<f64>,
    footprint: (f64, f64),
) -> (SeriesLabelPosition, usize) {
    let (w, h) = (
        (x.end - x.start) * footprint.0,
        (y.end - y.start) * footprint.1,
    );
    let corners = [
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::LowerLeft, false, false),
        (SeriesLabelPosition::LowerRight, true, false),
    ];
    let count = |right: bool, upper: bool| {
        occupied
            .iter()
            .filter(|(px, py)| {
                let in_x = if right {
                    *px > x.end - w
                } else {
                    *px < x.start + w
                };
                let in_y = if upper {
                    *py > y.end - h
                } else {
                    *py < y.start + h
                };
                in_x && in_y
            })
            .count()
    };
    corners
        .into_iter()
        .map(|(position, right, upper)| (position, count(right, upper)))
        .min_by_key(|(_, covered)| *covered)
        .unwrap_or((SeriesLabelPosition::UpperLeft, 0))
}

// ---------------------------------------------------------------------------------------
// angular_momentum.svg

/// One panel: a signal of every iterate over time.
struct TimePanel<'p> {
    caption: &'p str,
    y_label: &'p str,
    value: Quantity<'p>,
    legend: bool,
    /// Logarithmic value axis: after the first QP |L| drops by orders of magnitude,
    /// invisible on a linear axis.
    log: bool,
    /// The value is a magnitude (|L|): the linear axis starts at zero.
    non_negative: bool,
}

fn draw_angular_momentum(root: &Area, plan: &ContactPlan, result: &PlanResult) -> Drawn {
    let title = if result.iterates.is_empty() {
        format!(
            "Angular momentum about the CoM — plan '{}'{}",
            plan.plan_id,
            no_iterate_note(result)
        )
    } else {
        format!(
            "Angular momentum about the CoM per iteration — plan '{}'",
            plan.plan_id
        )
    };
    let body = root.titled(&title, text(TITLE_SIZE))?;
    let (top, bottom) = body.split_vertically(body.dim_in_pixel().1 / 2 + 40);
    let norm = |l: &Vector3<f64>| l.norm();
    let magnitude = top.split_evenly((1, 2));
    draw_time_panel(
        &magnitude[0],
        &TimePanel {
            caption: "|L|",
            y_label: "|L| [kg m²/s]",
            value: &norm,
            legend: false,
            log: false,
            non_negative: true,
        },
        plan,
        &result.iterates,
    )?;
    draw_time_panel(
        &magnitude[1],
        &TimePanel {
            caption: "|L|, logarithmic",
            y_label: "|L| [kg m²/s]",
            value: &norm,
            legend: true,
            log: true,
            non_negative: true,
        },
        plan,
        &result.iterates,
    )?;
    let components = bottom.split_evenly((1, 3));
    let lx = |l: &Vector3<f64>| l.x;
    let ly = |l: &Vector3<f64>| l.y;
    let lz = |l: &Vector3<f64>| l.z;
    let parts: [(&str, &str, Quantity); 3] = [
        ("L_x", "L_x [kg m²/s]", &lx),
        ("L_y", "L_y [kg m²/s]", &ly),
        ("L_z", "L_z [kg m²/s]", &lz),
    ];
    for (area, (caption, y_label, value)) in components.iter().zip(parts) {
        draw_time_panel(
            area,
            &TimePanel {
                caption,
                y_label,
                value,
                legend: false,
                log: false,
                non_negative: false,
            },
            plan,
            &result.iterates,
        )?;
    }
    Ok(())
}

fn draw_time_panel(
    panel: &Area,
    spec: &TimePanel,
    plan: &ContactPlan,
    iterates: &[Iterate],
) -> Drawn {
    let mut tb = Bounds::empty();
    tb.include(0.0);
    tb.include(plan.duration());
    let mut series: Vec<Vec<(f64, f64)>> = iterates
        .iter()
        .map(|it| {
            it.trajectory
                .times
                .iter()
                .zip(&it.trajectory.angular_momentum)
                .map(|(t, l)| (*t, (spec.value)(l)))
                .filter(|(t, v)| t.is_finite() && v.is_finite())
                .inspect(|(t, _)| tb.include(*t))
                .collect()
        })
        .collect();
    let t_range = tb.padded(0.0, 1e-3, 0.0..1.0);

    let mut chart = ChartBuilder::on(panel);
    chart
        .caption(spec.caption, text(CAPTION_SIZE))
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA);
    if spec.log {
        // Zeros (|L| = 0 at the boundary knots) have no logarithm: they are drawn at
        // the axis floor, a third of the smallest value that is not rounding noise.
        let largest = series.iter().flatten().map(|p| p.1).fold(0.0, f64::max);
        let smallest = series
            .iter()
            .flatten()
            .map(|p| p.1)
            // Below 1e-10 of the largest is rounding noise about zero.
            .filter(|v| *v > largest * 1e-10)
            .fold(f64::INFINITY, f64::min);
        let (floor, top) = if largest > 0.0 && smallest.is_finite() {
            (smallest / 3.0, largest * 3.0)
        } else {
            (1e-6, 1.0)
        };
        for p in series.iter_mut().flatten() {
            p.1 = p.1.max(floor);
        }
        let mut chart = chart.build_cartesian_2d(t_range.clone(), (floor..top).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(spec.y_label)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .axis_desc_style(text(LABEL_SIZE + 1))
            .label_style(text(LABEL_SIZE - 1))
            .light_line_style(BLACK.mix(0.04))
            .bold_line_style(BLACK.mix(0.12))
            .draw()?;
        draw_phase_switches(&mut chart, plan, floor, top)?;
        let occupied: Vec<(f64, f64)> = series
            .iter()
            .flatten()
            .map(|(t, v)| (*t, v.log10()))
            .collect();
        let footprint = iteration_legend_footprint(iterates, chart.plotting_area().dim_in_pixel());
        let corner = emptiest_corner(
            &occupied,
            &t_range,
            &(floor.log10()..top.log10()),
            footprint,
        )
        .0;
        draw_iteration_lines(&mut chart, spec.legend, corner, iterates, series)
    } else {
        let mut vb = Bounds::empty();
        vb.include(0.0);
        series.iter().flatten().for_each(|p| vb.include(p.1));
        // At least ±1e-3 kg m²/s: a flat zero gets readable ticks; detail below that is
        // what the logarithmic panel is for.
        let v_range = if spec.non_negative {
            // A magnitude: from zero, with a sliver below so a zero line stays visible.
            let hi = (vb.max * 1.06).max(1e-3);
            -0.03 * hi..hi
        } else {
            vb.padded(0.06, 1e-3, 0.0..1.0)
        };
        let (lo, hi) = (v_range.start, v_range.end);
        let mut chart = chart.build_cartesian_2d(t_range.clone(), v_range)?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(spec.y_label)
            .y_label_formatter(&|v| tick_label(*v, hi - lo))
            .axis_desc_style(text(LABEL_SIZE + 1))
            .label_style(text(LABEL_SIZE - 1))
            .light_line_style(BLACK.mix(0.04))
            .bold_line_style(BLACK.mix(0.12))
            .draw()?;
        draw_phase_switches(&mut chart, plan, lo, hi)?;
        let occupied: Vec<(f64, f64)> = series.iter().flatten().copied().collect();
        let footprint = iteration_legend_footprint(iterates, chart.plotting_area().dim_in_pixel());
        let corner = emptiest_corner(&occupied, &t_range, &(lo..hi), footprint).0;
        draw_iteration_lines(&mut chart, spec.legend, corner, iterates, series)
    }
}

fn iteration_label(it: &Iterate) -> String {
    format!(
        "iteration {}: Σ|L|²Δt = {:.2e}",
        it.iteration, it.trajectory.angular_momentum_cost
    )
}

fn iteration_legend_footprint(iterates: &[Iterate], plot_pixels: (u32, u32)) -> (f64, f64) {
    let named = legend_iterations(iterates.len());
    let labels: Vec<usize> = iterates
        .iter()
        .zip(&named)
        .filter(|(_, named)| **named)
        .map(|(it, _)| iteration_label(it).chars().count())
        .collect();
    legend_footprint(
        labels.len(),
        labels.iter().copied().max().unwrap_or(0),
        plot_pixels,
    )
}

/// One line per iteration in the ordered colours, the final one thicker.
fn draw_iteration_lines<'a, X, Y>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<X, Y>>,
    legend: bool,
    legend_corner: SeriesLabelPosition,
    iterates: &[Iterate],
    series: Vec<Vec<(f64, f64)>>,
) -> Drawn
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let named = legend_iterations(iterates.len());
    for (k, (it, points)) in iterates.iter().zip(series).enumerate() {
        let color = iteration_color(k, iterates.len());
        let width = if k + 1 == iterates.len() { 3 } else { 2 };
        let drawn = chart.draw_series(LineSeries::new(points, color.stroke_width(width)))?;
        if legend && named[k] {
            drawn.label(iteration_label(it)).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(width))
            });
        }
    }
    if legend && !iterates.is_empty() {
        chart
            .configure_series_labels()
            .position(legend_corner)
            .label_font(text(LABEL_SIZE - 1))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()?;
    }
    Ok(())
}

/// Thin dashed verticals where the active contacts change.
fn draw_phase_switches<'a, X, Y>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<X, Y>>,
    plan: &ContactPlan,
    lo: f64,
    hi: f64,
) -> Drawn
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    for t in phase_switch_times(plan) {
        chart.draw_series(DashedLineSeries::new(
            vec![(t, lo), (t, hi)],
            4,
            4,
            BLACK.mix(0.35).stroke_width(1),
        ))?;
    }
    Ok(())
}

/// A tick value with as many decimals as an axis `width` wide needs, without "-0".
pub(super) fn tick_label(value: f64, width: f64) -> String {
    let mut decimals = if width > 0.0 && width.is_finite() {
        (1.0 - width.log10()).ceil().clamp(0.0, 8.0) as usize
    } else {
        2
    };
    // Ticks fall on 1, 2 or 5 times a power of ten: add decimals until exact.
    let mut label = format!("{value:.decimals$}");
    while decimals < 10 && (label.parse::<f64>().unwrap_or(value) - value).abs() > 1e-9 * width {
        decimals += 1;
        label = format!("{value:.decimals$}");
    }
    if label.parse::<f64>() == Ok(0.0) {
        label = format!("{:.decimals$}", 0.0);
    }
    label
}

// ---------------------------------------------------------------------------------------
// normal_forces.svg

fn draw_normal_forces(root: &Area, plan: &ContactPlan, result: &PlanResult) -> Drawn {
    let best = result.best();
    let caption = match best {
        Some(best) => format!(
            "Normal forces of iteration {} (final) — plan '{}' (dot: resting wrench at the end)",
            best.iteration, plan.plan_id
        ),
        None => format!(
            "Normal forces — plan '{}'{}",
            plan.plan_id,
            no_iterate_note(result)
        ),
    };

    // Per contact, the normal force f · n as a zero-order hold: the wrench of knot
    // j < p acts over [t_j, t_j+1]; the last knot holds the static resting wrench.
    let normals: Vec<Vector3<f64>> = plan.contacts.iter().map(|c| c.normal()).collect();
    let mut steps: Vec<Vec<(f64, f64)>> = vec![Vec::new(); plan.contacts.len()];
    let mut resting: Vec<Option<(f64, f64)>> = vec![None; plan.contacts.len()];
    let (mut tb, mut fb) = (Bounds::empty(), Bounds::empty());
    tb.include(0.0);
    tb.include(plan.duration());
    fb.include(0.0);
    if let Some(best) = best {
        let tr = &best.trajectory;
        let knots = tr.times.len().min(tr.wrenches.len());
        for j in 0..knots {
            for (c, normal) in normals.iter().enumerate() {
                let Some(w) = tr.wrenches[j].get(c) else {
                    continue;
                };
                let f = w.force.dot(normal);
                let t = tr.times[j];
                tb.include(t);
                fb.include(f);
                if j + 1 < knots {
                    steps[c].push((t, f));
                    steps[c].push((tr.times[j + 1], f));
                } else {
                    resting[c] = Some((t, f));
                }
            }
        }
    }
    for contact in &plan.contacts {
        if let Some(max) = contact.max_normal_force {
            fb.include(max);
        }
    }
    fb.include(plan.mass * plan.gravity.norm());
    let t_range = tb.padded(0.02, 1e-3, 0.0..1.0);
    let (t_lo, t_hi) = (t_range.start, t_range.end);
    let f_range = fb.padded(0.06, 1.0, 0.0..1.0);
    let (f_lo, f_hi) = (f_range.start, f_range.end);
    // What the legend should not hide: the forces and the horizontal reference lines.
    let levels: Vec<f64> = plan
        .contacts
        .iter()
        .filter_map(|c| c.max_normal_force)
        .chain(std::iter::once(plan.mass * plan.gravity.norm()))
        .collect();
    let occupied: Vec<(f64, f64)> = steps
        .iter()
        .flatten()
        .copied()
        .chain(levels.iter().flat_map(|level| {
            (0..=20).map(move |k| (t_lo + (t_hi - t_lo) * f64::from(k) / 20.0, *level))
        }))
        .collect();
    let weight = plan.mass * plan.gravity.norm();
    let weight_label = format!("weight m|g| ({weight:.0} N)");
    let max_label = |name: &str, max: f64| format!("{name} max normal force ({max:.0} N)");
    let labels: Vec<String> = plan
        .contacts
        .iter()
        .flat_map(|c| {
            std::iter::once(c.name.clone()).chain(c.max_normal_force.map(|m| max_label(&c.name, m)))
        })
        .chain(std::iter::once(weight_label.clone()))
        .collect();

    let mut chart = ChartBuilder::on(root)
        .caption(caption, text(TITLE_SIZE))
        .margin(MARGIN + 4)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA + 8)
        .build_cartesian_2d(t_range.clone(), f_range.clone())?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc("normal force f·n [N]")
        .y_label_formatter(&|v| tick_label(*v, f_hi - f_lo))
        .axis_desc_style(text(LABEL_SIZE + 1))
        .label_style(text(LABEL_SIZE - 1))
        .light_line_style(BLACK.mix(0.04))
        .bold_line_style(BLACK.mix(0.12))
        .draw()?;
    draw_phase_switches(&mut chart, plan, f_lo, f_hi)?;
    let footprint = legend_footprint(
        labels.len(),
        labels.iter().map(|l| l.chars().count()).max().unwrap_or(0),
        chart.plotting_area().dim_in_pixel(),
    );
    let legend_corner = emptiest_corner(&occupied, &t_range, &f_range, footprint).0;
    // The weight, to read the forces against: standing still they sum to it.
    if weight.is_finite() && weight > 0.0 {
        let grey = BLACK.mix(0.45);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(t_lo, weight), (t_hi, weight)],
                3,
                4,
                grey.stroke_width(1),
            ))?
            .label(weight_label)
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (4, 0)], grey.stroke_width(1))
                    + PathElement::new(vec![(10, 0), (14, 0)], grey.stroke_width(1))
                    + PathElement::new(vec![(20, 0), (24, 0)], grey.stroke_width(1))
            });
    }

    for (c, contact) in plan.contacts.iter().enumerate() {
        let color = contact_color(c);
        let points: Vec<(f64, f64)> = steps[c]
            .iter()
            .copied()
            .filter(|(t, f)| t.is_finite() && f.is_finite())
            .collect();
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(2)))?
            .label(contact.name.clone())
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (24, 0)], color.stroke_width(2))
                    + Circle::new((24, 0), 4, color.filled())
            });
        if let Some(rest) = resting[c].filter(|(t, f)| t.is_finite() && f.is_finite()) {
            chart.draw_series(std::iter::once(Circle::new(rest, 4, color.filled())))?;
        }
        if let Some(max) = contact.max_normal_force {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(t_lo, max), (t_hi, max)],
                    8,
                    5,
                    color.stroke_width(2),
                ))?
                .label(max_label(&contact.name, max))
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (9, 0)], color.stroke_width(2))
                        + PathElement::new(vec![(15, 0), (24, 0)], color.stroke_width(2))
                });
        }
    }
    if !plan.contacts.is_empty() {
        chart
            .configure_series_labels()
            .position(legend_corner)
            .label_font(text(LABEL_SIZE - 1))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use centroidal_core::model::{
        CentroidalState, Contact, ContactPhase, FinalCondition, PlannerSettings,
    };
    use centroidal_core::solve::{PlanStatus, Planner, ProblemSize};
    use nalgebra::UnitQuaternion;
    use std::ops::ControlFlow;

    fn foot(name: &str, y: f64, max_normal_force: Option<f64>) -> Contact {
        Contact {
            name: name.into(),
            kind: ContactKind::Surface,
            position: Vector3::new(0.0, y, 0.0),
            orientation: UnitQuaternion::identity(),
            half_length_x: 0.11,
            half_length_y: 0.05,
            friction_coefficient: 0.8,
            max_normal_force,
        }
    }

    /// Two feet and a hand on a wall facing -x, the right foot lifted in the middle
    /// phase: surfaces, a point, a force bound and phase switches in one small plan.
    fn hand_on_wall_plan() -> ContactPlan {
        let hand = Contact {
            name: "hand".into(),
            kind: ContactKind::Point,
            position: Vector3::new(0.45, -0.3, 1.1),
            orientation: UnitQuaternion::from_axis_angle(
                &Vector3::y_axis(),
                -std::f64::consts::FRAC_PI_2,
            ),
            half_length_x: 0.0,
            half_length_y: 0.0,
            friction_coefficient: 0.8,
            max_normal_force: Some(200.0),
        };
        ContactPlan {
            plan_id: "plot_test".into(),
            mass: 50.0,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            contacts: vec![
                foot("left_foot", 0.12, Some(900.0)),
                foot("right_foot", -0.12, None),
                hand,
            ],
            phases: vec![
                ContactPhase {
                    duration: 0.3,
                    active: vec![0, 1, 2],
                },
                ContactPhase {
                    duration: 0.5,
                    active: vec![0, 2],
                },
                ContactPhase {
                    duration: 0.4,
                    active: vec![0, 1],
                },
            ],
            final_condition: FinalCondition::AtRest { com_hint: None },
            com_box: None,
        }
    }

    fn solved(plan: ContactPlan) -> (ContactPlan, PlanResult) {
        let state = CentroidalState {
            com: Vector3::new(0.03, 0.02, 0.9),
            com_velocity: Vector3::new(0.35, -0.15, 0.0),
            angular_momentum: Vector3::zeros(),
        };
        let settings = PlannerSettings {
            time_step: 0.05,
            max_iterations: 3,
            ..PlannerSettings::default()
        };
        let mut planner = Planner::new(plan, state, settings).expect("valid plan");
        planner.keep = centroidal_core::solve::KeepIterates::All;
        let result = planner.solve(|_| ControlFlow::Continue(()));
        assert!(!result.iterates.is_empty(), "{}", result.message);
        (planner.plan, result)
    }

    fn scratch_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("centroidal-plot-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn read(dir: &Path, name: &str) -> String {
        std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
    }

    /// Well-formed enough for a viewer: one svg root, closed, every text element closed,
    /// no NaN coordinates.
    fn assert_svg(svg: &str, name: &str) {
        assert!(svg.trim_start().starts_with("<svg"), "{name}: no <svg root");
        assert!(svg.trim_end().ends_with("</svg>"), "{name}: not closed");
        assert_eq!(svg.matches("<svg").count(), 1, "{name}");
        let texts = svg.matches("<text").count();
        assert!(texts > 10, "{name}: only {texts} text elements");
        assert_eq!(texts, svg.matches("</text>").count(), "{name}");
        assert!(!svg.contains("NaN"), "{name}: NaN in the drawing");
    }

    fn assert_contains(svg: &str, name: &str, needles: &[&str]) {
        for needle in needles {
            assert!(svg.contains(needle), "{name} lacks {needle:?}");
        }
    }

    #[test]
    fn writes_the_three_plots_of_a_solved_plan() {
        let (plan, result) = solved(hand_on_wall_plan());
        let dir = scratch_dir("solved").join("nested");
        let written = write_plots(&dir, &plan, &result).expect("plots written");
        let names = [COM_PATH_FILE, ANGULAR_MOMENTUM_FILE, NORMAL_FORCES_FILE];
        assert_eq!(written, names.map(|n| dir.join(n)).to_vec());
        for name in names {
            let svg = read(&dir, name);
            assert_svg(&svg, name);
            assert_contains(&svg, name, &["plot_test"]);
        }
        let last = result.iterates.last().unwrap().iteration;

        let com = read(&dir, COM_PATH_FILE);
        assert_contains(
            &com,
            COM_PATH_FILE,
            &[
                "left_foot",
                "right_foot",
                "hand",
                "x [m]",
                "y [m]",
                "z [m]",
                "top view (x-y)",
                "side view (x-z)",
                &format!("iteration {last} (final)"),
            ],
        );
        // Both feet are filled rectangles, in the top view at least.
        assert!(com.matches("<polygon").count() >= 2, "feet not filled");

        let momentum = read(&dir, ANGULAR_MOMENTUM_FILE);
        let mut needles = vec![
            "time [s]".to_string(),
            "|L| [kg m²/s]".into(),
            "L_x [kg m²/s]".into(),
            "L_y [kg m²/s]".into(),
            "L_z [kg m²/s]".into(),
        ];
        needles.extend(
            result
                .iterates
                .iter()
                .map(|it| format!("iteration {}:", it.iteration)),
        );
        let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
        assert_contains(&momentum, ANGULAR_MOMENTUM_FILE, &needles);

        let forces = read(&dir, NORMAL_FORCES_FILE);
        assert_contains(
            &forces,
            NORMAL_FORCES_FILE,
            &[
                "left_foot",
                "right_foot",
                "hand",
                "time [s]",
                "normal force f·n [N]",
                "left_foot max normal force (900 N)",
                "hand max normal force (200 N)",
                "weight m|g| (",
            ],
        );
        // Unbounded contacts get no bound line.
        assert!(!forces.contains("right_foot max normal force"));
        let _ = std::fs::remove_dir_all(dir.parent().unwrap());
    }

    #[test]
    fn without_an_iterate_still_draws_the_contacts_and_says_why() {
        let mut plan = hand_on_wall_plan();
        // Names are text in the SVG: markup characters must come out escaped.
        plan.contacts[1].name = "right<&>foot".into();
        let result = PlanResult {
            status: PlanStatus::Infeasible,
            message: "not capturable".into(),
            best: None,
            iterates: vec![],
            history: vec![],
            size: ProblemSize::default(),
            transcription_time: 0.0,
            solve_time: 0.0,
            method: centroidal_core::model::Method::Sequence,
            newton_steps: 0,
            qp_count: 0,
            multipliers: None,
        };
        let dir = scratch_dir("empty");
        let written = write_plots(&dir, &plan, &result).expect("plots written");
        assert_eq!(written.len(), 3);
        for name in [COM_PATH_FILE, ANGULAR_MOMENTUM_FILE, NORMAL_FORCES_FILE] {
            let svg = read(&dir, name);
            assert_svg(&svg, name);
            assert_contains(&svg, name, &["no feasible iterate (INFEASIBLE)"]);
        }
        let com = read(&dir, COM_PATH_FILE);
        assert_contains(
            &com,
            COM_PATH_FILE,
            &["left_foot", "right&lt;&amp;&gt;foot", "hand"],
        );
        assert!(!com.contains("right<&>foot"));
        let forces = read(&dir, NORMAL_FORCES_FILE);
        assert_contains(
            &forces,
            NORMAL_FORCES_FILE,
            &["left_foot", "hand", "time [s]"],
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn non_finite_samples_are_left_out_not_fatal() {
        let (plan, mut result) = solved(hand_on_wall_plan());
        let trajectory = &mut result.iterates.last_mut().unwrap().trajectory;
        trajectory.com[3] = Vector3::new(f64::NAN, 0.0, f64::INFINITY);
        trajectory.angular_momentum[2].x = f64::NAN;
        trajectory.wrenches[1][0].force.z = f64::NAN;
        let dir = scratch_dir("nan");
        write_plots(&dir, &plan, &result).expect("plots written");
        for name in [COM_PATH_FILE, ANGULAR_MOMENTUM_FILE, NORMAL_FORCES_FILE] {
            assert_svg(&read(&dir, name), name);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_unwritable_directory_is_an_io_error() {
        let (plan, result) = solved(hand_on_wall_plan());
        let dir = scratch_dir("blocked");
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("a_file");
        std::fs::write(&file, "not a directory").unwrap();
        assert!(write_plots(&file.join("plots"), &plan, &result).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn equal_scale_gives_both_axes_the_same_metres_per_pixel() {
        let (x, y) = equal_scale(-1.0..1.0, 0.0..0.5, (400, 100));
        assert!(((x.end - x.start) / 400.0 - (y.end - y.start) / 100.0).abs() < 1e-12);
        // The range that needed more room is kept, the other widened about its middle.
        assert_eq!(x, -1.0..1.0);
        assert!((y.start + y.end - 0.5).abs() < 1e-12);
        let (x, y) = equal_scale(0.0..1.0, 0.0..4.0, (100, 100));
        assert_eq!(y, 0.0..4.0);
        assert_eq!(x, -1.5..2.5);
    }

    #[test]
    fn tick_labels_are_exact_and_short() {
        assert_eq!(tick_label(4500.0, 5000.0), "4500");
        assert_eq!(tick_label(0.25, 1.0), "0.25");
        assert_eq!(tick_label(0.2, 1.0), "0.2");
        assert_eq!(tick_label(-0.005, 0.03), "-0.005");
        assert_eq!(tick_label(-1e-17, 0.4), "0.00");
    }

    #[test]
    fn the_legend_avoids_the_drawing() {
        let occupied = [(0.1, 0.9), (0.9, 0.9), (0.1, 0.1)];
        let (corner, covered) = emptiest_corner(&occupied, &(0.0..1.0), &(0.0..1.0), (0.3, 0.2));
        assert_eq!(covered, 0);
        assert!(matches!(corner, SeriesLabelPosition::LowerRight));
        assert!(legend_iterations(5).iter().all(|named| *named));
        let named = legend_iterations(30);
        assert_eq!(named.iter().filter(|n| **n).count(), MAX_LEGEND_ITERATIONS);
        assert!(named[0] && named[29]);
    }
}
