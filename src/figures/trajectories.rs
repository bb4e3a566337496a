//! Fig. 3: the flown trajectories with the obstacles and their l_M / l_D shells, from above
//! (equal scale on both axes) and in 3D.

use glam::DVec3;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::FigureData;
use super::canvas::{
    DANGER_LINE, DrawResult, FONT, MIN_LINE, color, draw_legend, fail, range, segments,
};

/// Up to this many vehicles each gets its own colour and legend entry.
pub const NAMED_UP_TO: usize = 8;

const OBSTACLE_FILL: RGBColor = RGBColor(170, 60, 50);
const PATH_GREY: RGBColor = RGBColor(90, 90, 90);

fn circle(c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
    (0..=96)
        .map(|k| {
            let a = k as f64 / 96.0 * std::f64::consts::TAU;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect()
}

/// Whether track `i` led its formation at its first sample.
fn starts_as_leader(d: &FigureData, i: usize) -> bool {
    d.vehicles[i].slot.iter().find(|s| **s != u32::MAX) == Some(&0)
}

fn vehicle_style(d: &FigureData, i: usize) -> (RGBColor, String) {
    let v = &d.vehicles[i];
    let leader = starts_as_leader(d, i);
    if d.vehicles.len() <= NAMED_UP_TO {
        let role = if leader { " (leader)" } else { "" };
        (color(i), format!("vehicle {}{role}", v.id))
    } else if leader {
        (RGBColor(214, 39, 40), "leaders".into())
    } else {
        (RGBColor(31, 119, 180), "followers".into())
    }
}

/// Top view (x–y), equal scale.
pub fn top_view<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, d: &FigureData) -> DrawResult {
    let ctx = &d.context;
    let (w, h) = area.dim_in_pixel();
    let (x0, x1, y0, y1) = top_view_ranges(d, (w, h));
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("Fig. 3 — trajectories, top view ({})", ctx.name),
            (FONT, 22),
        )
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc("x (east) [m]")
        .y_desc("y (north) [m]")
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()
        .map_err(fail)?;
    top_obstacles(&mut chart, &d.context)?;
    top_paths(&mut chart, &d.context)?;
    top_tracks(&mut chart, d)?;
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    // Marker key, below the legend's reach.
    area.draw(&Text::new(
        "○ start   ● end",
        (w as i32 - 150, h as i32 - 20),
        (FONT, 14),
    ))
    .map_err(fail)?;
    Ok(())
}

/// The top view's x and y ranges: everything drawn, with equal metres per pixel on both axes
/// (the tighter range widened) for a `(w, h)` pixel area.
fn top_view_ranges(d: &FigureData, (w, h): (u32, u32)) -> (f64, f64, f64, f64) {
    let ctx = &d.context;
    let shell = ctx.obstacle_danger_m.max(ctx.obstacle_min_m);
    // Everything drawn, along one horizontal axis (0 = x, 1 = y).
    let extent = |a: usize| {
        let c = move |p: DVec3| [p.x, p.y][a];
        d.vehicles
            .iter()
            .flat_map(move |v| v.position.iter().map(move |p| c(*p)))
            .chain(ctx.obstacles.iter().flat_map(move |o| {
                let r = o.radius_m + shell;
                [c(o.center_m) - r, c(o.center_m) + r]
            }))
            .chain(
                ctx.formations
                    .iter()
                    .flat_map(move |f| f.path_m.iter().map(move |p| c(*p))),
            )
    };
    let (xs, ys) = (extent(0), extent(1));
    let (mut x0, mut x1) = range(xs, 0.04);
    let (mut y0, mut y1) = range(ys, 0.04);
    // Equal metres per pixel on both axes: widen the tighter range.
    let (pw, ph) = (
        (w as f64 - 24.0 - 64.0).max(1.0),
        (h as f64 - 24.0 - 48.0 - 36.0).max(1.0),
    );
    let scale = ((x1 - x0) / pw).max((y1 - y0) / ph);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    (x0, x1) = (cx - 0.5 * scale * pw, cx + 0.5 * scale * pw);
    (y0, y1) = (cy - 0.5 * scale * ph, cy + 0.5 * scale * ph);
    (x0, x1, y0, y1)
}

type TopChart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The obstacles from above, with their l_M and l_D circles.
fn top_obstacles<DB: DrawingBackend>(
    chart: &mut TopChart<'_, DB>,
    ctx: &crate::recording::RunContext,
) -> DrawResult {
    for (k, o) in ctx.obstacles.iter().enumerate() {
        let c = (o.center_m.x, o.center_m.y);
        let body = chart
            .draw_series(std::iter::once(Polygon::new(
                circle(c, o.radius_m),
                OBSTACLE_FILL.mix(0.55).filled(),
            )))
            .map_err(fail)?;
        if k == 0 {
            body.label("obstacle").legend(|(x, y)| {
                Rectangle::new(
                    [(x, y - 6), (x + 20, y + 6)],
                    OBSTACLE_FILL.mix(0.55).filled(),
                )
            });
        }
        let min = chart
            .draw_series(LineSeries::new(
                circle(c, o.radius_m + ctx.obstacle_min_m),
                MIN_LINE.stroke_width(1),
            ))
            .map_err(fail)?;
        if k == 0 {
            min.label(format!("l_M = {} m from the surface", ctx.obstacle_min_m))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], MIN_LINE));
        }
        let danger = chart
            .draw_series(DashedLineSeries::new(
                circle(c, o.radius_m + ctx.obstacle_danger_m),
                8,
                5,
                DANGER_LINE.stroke_width(2),
            ))
            .map_err(fail)?;
        if k == 0 {
            danger
                .label(format!("l_D = {} m (danger)", ctx.obstacle_danger_m))
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], DANGER_LINE.stroke_width(2))
                });
        }
    }
    Ok(())
}

/// Each formation's leader reference path and its goal.
fn top_paths<DB: DrawingBackend>(
    chart: &mut TopChart<'_, DB>,
    ctx: &crate::recording::RunContext,
) -> DrawResult {
    for (k, f) in ctx.formations.iter().enumerate() {
        let a = chart
            .draw_series(DashedLineSeries::new(
                f.path_m.iter().map(|p| (p.x, p.y)),
                6,
                6,
                PATH_GREY.stroke_width(1),
            ))
            .map_err(fail)?;
        if k == 0 {
            a.label("leader reference path, goal ×").legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], PATH_GREY.stroke_width(1))
            });
        }
        if let Some(g) = f.path_m.last() {
            chart
                .draw_series(std::iter::once(Cross::new(
                    (g.x, g.y),
                    7,
                    PATH_GREY.stroke_width(2),
                )))
                .map_err(fail)?;
        }
    }
    Ok(())
}

/// Every vehicle's track, its start (open) and end (filled).
fn top_tracks<DB: DrawingBackend>(chart: &mut TopChart<'_, DB>, d: &FigureData) -> DrawResult {
    let mut seen_labels: Vec<String> = Vec::new();
    let many = d.vehicles.len() > NAMED_UP_TO;
    for (i, v) in d.vehicles.iter().enumerate() {
        let (c, label) = vehicle_style(d, i);
        let width = if starts_as_leader(d, i) || !many {
            2
        } else {
            1
        };
        let style = c.mix(if many { 0.7 } else { 1.0 }).stroke_width(width);
        let mut first = true;
        for seg in segments(v.position.iter().map(|p| (p.x, p.y))) {
            let a = chart
                .draw_series(LineSeries::new(seg, style))
                .map_err(fail)?;
            if first && !seen_labels.contains(&label) {
                a.label(label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
                });
                seen_labels.push(label.clone());
            }
            first = false;
        }
        let finite: Vec<&DVec3> = v.position.iter().filter(|p| p.is_finite()).collect();
        if let (Some(s), Some(e)) = (finite.first(), finite.last()) {
            chart
                .draw_series([
                    Circle::new((s.x, s.y), 4, c.stroke_width(2)),
                    Circle::new((e.x, e.y), 4, c.filled()),
                ])
                .map_err(fail)?;
        }
    }
    Ok(())
}

/// 3D view: trajectories, obstacles and danger shells as wire spheres. Plotters' 3D y axis is
/// vertical, so (x, y, z) is drawn as (x, z, −y), which keeps the view right-handed.
pub fn view_3d<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, d: &FigureData) -> DrawResult {
    let ctx = &d.context;
    let (x0, x1, y0, y1, z0, z1) = view_3d_ranges(d);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "Fig. 3 — trajectories in 3D ({}): x east, y north, z up [m]",
                ctx.name
            ),
            (FONT, 22),
        )
        .margin(16)
        .build_cartesian_3d(x0..x1, z0..z1, -y1..-y0)
        .map_err(fail)?;
    // True scale on x and y; z keeps its true scale unless it would be under 15 % of the
    // widest axis, then it is stretched (and a note says by how much).
    let (w, h) = area.dim_in_pixel();
    let base = (w.min(h) as f64 * 0.75).max(10.0);
    let span = (x1 - x0).max(y1 - y0);
    let px = |s: f64| (base * s / span).round().max(1.0) as i32;
    let z_true = px(z1 - z0);
    let z_px = z_true.max((base * 0.15) as i32);
    chart.set_3d_pixel_range((px(x1 - x0), z_px, px(y1 - y0)));
    // Turned (half as much) with the first formation's heading (start → goal), so its flight
    // runs across the picture rather than towards the viewer; 0.8 suits a heading of 45°.
    let heading = ctx
        .formations
        .first()
        .and_then(|f| Some(*f.path_m.last()? - *f.path_m.first()?))
        .filter(|v| v.x.hypot(v.y) > 1e-6)
        .map_or(std::f64::consts::FRAC_PI_4, |v| v.y.atan2(v.x));
    let yaw = 0.8 + 0.5 * (heading - std::f64::consts::FRAC_PI_4);
    chart.with_projection(|mut p| {
        // x runs to the front-left edge, y to the front-right: a diagonal flight crosses the
        // picture from left to right.
        p.yaw = yaw;
        p.pitch = 0.45;
        p.scale = 1.0;
        p.into_matrix()
    });
    let north = |v: &f64| format!("{:.0}", if v.abs() < 0.5 { 0.0 } else { -v });
    let plain = |v: &f64| format!("{v:.0}");
    chart
        .configure_axes()
        .x_formatter(&plain)
        .y_formatter(&plain)
        .z_formatter(&north)
        .label_style((FONT, 13))
        .light_grid_style(RGBColor(235, 235, 235))
        .bold_grid_style(RGBColor(200, 200, 200))
        .max_light_lines(2)
        .draw()
        .map_err(fail)?;
    let note = if z_px > z_true + 1 {
        format!(
            "z stretched ×{:.1} for readability",
            z_px as f64 / z_true as f64
        )
    } else {
        String::new()
    };
    for (label, at) in [
        ("x [m]", (0.5 * (x0 + x1), z0, -y0 + 0.14 * span)),
        ("y [m]", (x1 + 0.14 * span, z0, -0.5 * (y0 + y1))),
        ("z [m]", (x0, z1, -y0)),
    ] {
        chart
            .draw_series(std::iter::once(Text::new(label, at, (FONT, 15))))
            .map_err(fail)?;
    }
    shells_3d(&mut chart, ctx, z0)?;
    tracks_3d(&mut chart, d)?;
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    if !note.is_empty() {
        area.draw(&Text::new(note, (16, h as i32 - 24), (FONT, 14)))
            .map_err(fail)?;
    }
    Ok(())
}

/// The 3D view's ranges: x and y over everything drawn, z from the ground to the highest
/// vehicle or obstacle top (at least 1 m).
fn view_3d_ranges(d: &FigureData) -> (f64, f64, f64, f64, f64, f64) {
    let ctx = &d.context;
    let shell = ctx.obstacle_danger_m.max(ctx.obstacle_min_m);
    let pts = || d.vehicles.iter().flat_map(|v| v.position.iter().copied());
    let ob_lo = ctx
        .obstacles
        .iter()
        .map(|o| o.center_m - DVec3::splat(o.radius_m + shell));
    let ob_hi = ctx
        .obstacles
        .iter()
        .map(|o| o.center_m + DVec3::splat(o.radius_m + shell));
    let all: Vec<DVec3> = pts().chain(ob_lo).chain(ob_hi).collect();
    let (x0, x1) = range(all.iter().map(|p| p.x), 0.02);
    let (y0, y1) = range(all.iter().map(|p| p.y), 0.02);
    let (_, z1) = range(pts().map(|p| p.z), 0.1);
    let z_top = ctx
        .obstacles
        .iter()
        .map(|o| o.center_m.z + o.radius_m)
        .fold(z1, f64::max);
    let (z0, z1) = (0.0, z_top.max(1.0));
    (x0, x1, y0, y1, z0, z1)
}

type Chart3d<'a, DB> = ChartContext<
    'a,
    DB,
    plotters::coord::ranged3d::Cartesian3d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
>;

/// Each obstacle and its l_D shell as wire spheres (cut at the ground, `z0`).
fn shells_3d<DB: DrawingBackend>(
    chart: &mut Chart3d<'_, DB>,
    ctx: &crate::recording::RunContext,
    z0: f64,
) -> DrawResult {
    for (k, o) in ctx.obstacles.iter().enumerate() {
        for (r, c, alpha, name) in [
            (o.radius_m, OBSTACLE_FILL, 0.8, "obstacle"),
            (
                o.radius_m + ctx.obstacle_danger_m,
                DANGER_LINE,
                0.45,
                "l_D danger shell",
            ),
        ] {
            let mut first = true;
            for ring in wire_sphere(o.center_m, r) {
                let a = chart
                    .draw_series(LineSeries::new(
                        ring.into_iter().map(|p| (p.x, p.z.max(z0), -p.y)),
                        c.mix(alpha).stroke_width(1),
                    ))
                    .map_err(fail)?;
                if first && k == 0 {
                    a.label(name).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
                }
                first = false;
            }
        }
    }
    Ok(())
}

/// Every vehicle's track in 3D.
fn tracks_3d<DB: DrawingBackend>(chart: &mut Chart3d<'_, DB>, d: &FigureData) -> DrawResult {
    let mut seen_labels: Vec<String> = Vec::new();
    for (i, v) in d.vehicles.iter().enumerate() {
        let (c, label) = vehicle_style(d, i);
        let finite: Vec<(f64, f64, f64)> = v
            .position
            .iter()
            .filter(|p| p.is_finite())
            .map(|p| (p.x, p.z, -p.y))
            .collect();
        let a = chart
            .draw_series(LineSeries::new(finite, c.stroke_width(2)))
            .map_err(fail)?;
        if !seen_labels.contains(&label) {
            a.label(label.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
            });
            seen_labels.push(label);
        }
    }
    Ok(())
}

/// Five latitude rings and six meridians of a sphere.
fn wire_sphere(c: DVec3, r: f64) -> Vec<Vec<DVec3>> {
    let n = 48;
    let mut rings = Vec::new();
    for lat in [-60.0f64, -30.0, 0.0, 30.0, 60.0] {
        let (s, cl) = lat.to_radians().sin_cos();
        rings.push(
            (0..=n)
                .map(|k| {
                    let a = k as f64 / n as f64 * std::f64::consts::TAU;
                    c + r * DVec3::new(cl * a.cos(), cl * a.sin(), s)
                })
                .collect(),
        );
    }
    for m in 0..6 {
        let a = m as f64 / 6.0 * std::f64::consts::PI;
        rings.push(
            (0..=n)
                .map(|k| {
                    let t = k as f64 / n as f64 * std::f64::consts::TAU;
                    c + r * DVec3::new(t.cos() * a.cos(), t.cos() * a.sin(), t.sin())
                })
                .collect(),
        );
    }
    rings
}
