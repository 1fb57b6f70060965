//! `capture_region.svg`: the capture region over the contacts, as the paper's Fig. 1
//! draws the 0-step capturable CoMs over the feet. The inner polygon (every point
//! capturable) is filled, the outer one (nothing outside it is) dashed, the state's own
//! point marked. In a slice of two CoM coordinates the contacts are drawn in the same
//! projection; in a velocity slice the region stands alone, in m/s.

use super::plot::{
    contact_color, draw_contact_shape, equal_scale, render, text, tick_label, Area, Bounds, Drawn,
    CAPTION_SIZE, LABEL_SIZE, MARGIN, TITLE_SIZE, X_LABEL_AREA, Y_LABEL_AREA,
};
use centroidal_core::model::{CentroidalState, ContactPlan};
use centroidal_core::solve::capture_region::{CaptureRegion, StateCoordinate};
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::io;
use std::path::{Path, PathBuf};

pub const CAPTURE_REGION_FILE: &str = "capture_region.svg";

const INNER_COLOR: RGBColor = RGBColor(40, 150, 70);
const OUTER_COLOR: RGBColor = RGBColor(200, 40, 40);

/// Writes `capture_region.svg` into `dir` (created if needed).
pub fn write_capture_plot(
    dir: &Path,
    plan: &ContactPlan,
    state: &CentroidalState,
    region: &CaptureRegion,
) -> io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let svg = render((1000, 860), &|root| draw_region(root, plan, state, region))
        .map_err(|e| io::Error::other(format!("cannot draw {CAPTURE_REGION_FILE}: {e}")))?;
    let path = dir.join(CAPTURE_REGION_FILE);
    std::fs::write(&path, svg)?;
    Ok(path)
}

/// The world axes of the slice when both are CoM positions: the contacts can be drawn.
fn com_axes(region: &CaptureRegion) -> Option<(usize, usize)> {
    match region.slice.axes() {
        [StateCoordinate::Com(a), StateCoordinate::Com(b)] => Some((a, b)),
        _ => None,
    }
}

fn axis_label(c: StateCoordinate) -> String {
    format!("{} [{}]", c.name(), c.unit())
}

fn closed(poly: &[[f64; 2]]) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = poly.iter().map(|p| (p[0], p[1])).collect();
    v.extend(v.first().copied());
    v
}

fn draw_region(
    root: &Area,
    plan: &ContactPlan,
    state: &CentroidalState,
    region: &CaptureRegion,
) -> Drawn {
    let [a, b] = region.slice.axes();
    let names = region.slice.names();
    let title = format!(
        "Capture region of plan '{}' in ({}, {})",
        plan.plan_id, names[0], names[1]
    );
    let caption = if region.empty {
        format!("empty: {}", region.message)
    } else {
        format!(
            "{} knots; tolerance {:.2e} {}{}; {} LPs, {:.2} s{}",
            region.knots,
            region.tolerance,
            a.unit(),
            if region.converged {
                ""
            } else {
                " (not reached)"
            },
            region.lp_count,
            region.seconds,
            if region.reaches_window {
                "; clipped by the window"
            } else {
                ""
            }
        )
    };
    let body = root.titled(&title, text(TITLE_SIZE))?;
    let area = body.titled(&caption, text(CAPTION_SIZE - 3))?;

    let axes = com_axes(region);
    let (mut xb, mut yb) = (Bounds::empty(), Bounds::empty());
    for p in region.outer.iter().chain(&region.inner) {
        xb.include(p[0]);
        yb.include(p[1]);
    }
    xb.include(region.state_point[0]);
    yb.include(region.state_point[1]);
    if let Some((i, j)) = axes {
        for c in &plan.contacts {
            for p in c.corners() {
                xb.include(p[i]);
                yb.include(p[j]);
            }
        }
    }
    let (w, h) = area.dim_in_pixel();
    let plot_pixels = (
        w.saturating_sub(2 * MARGIN + Y_LABEL_AREA),
        h.saturating_sub(2 * MARGIN + X_LABEL_AREA),
    );
    let (x_range, y_range) = {
        let x = xb.padded(0.08, 0.02, -0.5..0.5);
        let y = yb.padded(0.08, 0.02, -0.5..0.5);
        if a.unit() == b.unit() {
            equal_scale(x, y, plot_pixels)
        } else {
            (x, y)
        }
    };
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x_range.clone(), y_range.clone())?;
    let (x_width, y_width) = (x_range.end - x_range.start, y_range.end - y_range.start);
    chart
        .configure_mesh()
        .x_desc(axis_label(a))
        .y_desc(axis_label(b))
        .x_label_formatter(&|v| tick_label(*v, x_width))
        .y_label_formatter(&|v| tick_label(*v, y_width))
        .axis_desc_style(text(LABEL_SIZE + 1))
        .label_style(text(LABEL_SIZE - 1))
        .light_line_style(BLACK.mix(0.04))
        .bold_line_style(BLACK.mix(0.12))
        .draw()?;

    if let Some((i, j)) = axes {
        for (k, contact) in plan.contacts.iter().enumerate() {
            let color = contact_color(k);
            let corners: Vec<(f64, f64)> = contact.corners().iter().map(|p| (p[i], p[j])).collect();
            let centre = (contact.position[i], contact.position[j]);
            draw_contact_shape(&mut chart, contact.kind, &corners, centre, color, 0.15)?;
            let style = text(LABEL_SIZE)
                .color(&color)
                .pos(Pos::new(HPos::Center, VPos::Top));
            chart.draw_series(std::iter::once(
                EmptyElement::at(centre) + Text::new(contact.name.clone(), (0, 8), style),
            ))?;
        }
    }

    if region.inner.len() >= 3 {
        chart
            .draw_series(std::iter::once(Polygon::new(
                region
                    .inner
                    .iter()
                    .map(|p| (p[0], p[1]))
                    .collect::<Vec<_>>(),
                INNER_COLOR.mix(0.35).filled(),
            )))?
            .label("inner: every point capturable")
            .legend(|(x, y)| {
                Rectangle::new(
                    [(x, y - 6), (x + 24, y + 6)],
                    INNER_COLOR.mix(0.35).filled(),
                )
            });
    }
    if !region.inner.is_empty() {
        chart.draw_series(std::iter::once(PathElement::new(
            closed(&region.inner),
            INNER_COLOR.stroke_width(2),
        )))?;
    }
    if !region.outer.is_empty() {
        chart
            .draw_series(std::iter::once(DashedPathElement::new(
                closed(&region.outer),
                6,
                4,
                OUTER_COLOR.stroke_width(2),
            )))?
            .label("outer: nothing outside capturable")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], OUTER_COLOR.stroke_width(2))
            });
    }
    let p = (region.state_point[0], region.state_point[1]);
    let label = match a {
        StateCoordinate::Com(_) => format!(
            "state (CoM height {:.3} m, velocity [{:.2}, {:.2}, {:.2}] m/s)",
            state.com.z, state.com_velocity.x, state.com_velocity.y, state.com_velocity.z
        ),
        StateCoordinate::ComVelocity(_) => format!(
            "state (CoM [{:.3}, {:.3}, {:.3}] m)",
            state.com.x, state.com.y, state.com.z
        ),
    };
    chart
        .draw_series(std::iter::once(Circle::new(p, 6, BLACK.filled())))?
        .label(label)
        .legend(|(x, y)| Circle::new((x + 12, y), 5, BLACK.filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(text(LABEL_SIZE - 1))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()
}
