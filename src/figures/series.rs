//! The time-series figures: leader position against its reference (Fig. 3, lower part),
//! leader roll and pitch against their set-points (Fig. 4), inter-vehicle distances and
//! obstacle clearances (Fig. 5), and the formation error.

use glam::DVec3;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::FigureData;
use super::canvas::{
    DANGER_LINE, DrawResult, Level, Line, MIN_LINE, color, empty_panel, lighten, time_panel,
};
use super::data::VehicleTrack;
use super::derive;
use super::trajectories::NAMED_UP_TO;

/// Set-point and reference lines of the first formation.
const SETPOINT: RGBColor = RGBColor(255, 127, 14);

/// Formations whose leaders get their own lines in Figs. 3 and 4.
const LEADERS_SHOWN: usize = 4;

fn leader_values(
    d: &FigureData,
    leaders: &[u32],
    pick: &dyn Fn(&VehicleTrack, usize) -> f64,
) -> Vec<f64> {
    leaders
        .iter()
        .enumerate()
        .map(|(k, &l)| {
            if l == u32::MAX {
                f64::NAN
            } else {
                pick(&d.vehicles[l as usize], k)
            }
        })
        .collect()
}

fn formation_label(d: &FigureData, f: usize) -> String {
    if d.formation_count() > 1 {
        format!("formation {f} ")
    } else {
        String::new()
    }
}

fn axis(v: DVec3, a: usize) -> f64 {
    [v.x, v.y, v.z][a]
}

/// What one stacked leader panel draws: its axis name and unit, and the measured and target
/// values of a track at a sample.
struct LeaderPanel<'a> {
    name: &'a str,
    unit: &'a str,
    target: &'a str,
    measured: &'a dyn Fn(&VehicleTrack, usize) -> f64,
    wanted: &'a dyn Fn(&VehicleTrack, usize) -> f64,
}

/// Stacked panels, one per [`LeaderPanel`]: each shown formation's leader, solid, against
/// its target, dashed.
fn leader_panels<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    d: &FigureData,
    title: String,
    panels: &[LeaderPanel],
) -> DrawResult {
    let leaders = derive::leaders(d);
    let areas = area.split_evenly((panels.len(), 1));
    for (p, (panel, area)) in panels.iter().zip(&areas).enumerate() {
        let mut lines = Vec::new();
        for (f, l) in leaders.iter().enumerate().take(LEADERS_SHOWN) {
            let fl = formation_label(d, f);
            lines.push(Line::solid(
                format!("{fl}leader {}", panel.name),
                leader_values(d, l, panel.measured),
                color(f),
            ));
            lines.push(Line::dashed(
                format!("{fl}{} {}", panel.target, panel.name),
                leader_values(d, l, panel.wanted),
                if f == 0 { SETPOINT } else { lighten(color(f)) },
            ));
        }
        let title = if p == 0 { title.as_str() } else { "" };
        let y = format!("{} [{}]", panel.name, panel.unit);
        time_panel(area, title, &y, d, &lines, &[], None)?;
    }
    Ok(())
}

/// Leader x, y, z and the reference it tracks.
pub fn leader_position<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    d: &FigureData,
) -> DrawResult {
    let m = |a: usize| move |v: &VehicleTrack, k: usize| axis(v.position[k], a);
    let r = |a: usize| move |v: &VehicleTrack, k: usize| axis(v.reference[k], a);
    let (m0, m1, m2, r0, r1, r2) = (m(0), m(1), m(2), r(0), r(1), r(2));
    let panel = |name, measured, wanted| LeaderPanel {
        name,
        unit: "m",
        target: "reference",
        measured,
        wanted,
    };
    leader_panels(
        area,
        d,
        format!(
            "Fig. 3 — leader position and its reference ({})",
            d.context.name
        ),
        &[
            panel("x", &m0, &r0),
            panel("y", &m1, &r1),
            panel("z", &m2, &r2),
        ],
    )
}

/// Leader roll and pitch against their set-points \[deg\].
pub fn leader_attitude<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    d: &FigureData,
) -> DrawResult {
    let m = |a: usize| move |v: &VehicleTrack, k: usize| axis(v.attitude[k], a).to_degrees();
    let s =
        |a: usize| move |v: &VehicleTrack, k: usize| axis(v.attitude_setpoint[k], a).to_degrees();
    let (m0, m1, s0, s1) = (m(0), m(1), s(0), s(1));
    let panel = |name, measured, wanted| LeaderPanel {
        name,
        unit: "deg",
        target: "set-point",
        measured,
        wanted,
    };
    leader_panels(
        area,
        d,
        format!(
            "Fig. 4 — leader roll and pitch against the set-points ({})",
            d.context.name
        ),
        &[panel("roll φ", &m0, &s0), panel("pitch θ", &m1, &s1)],
    )
}

/// Inter-vehicle distances with 2 d_M and 2 d_D (top) and obstacle clearances with l_M and
/// l_D (bottom). Up to [`NAMED_UP_TO`] vehicles every pair and vehicle is drawn; beyond that
/// each vehicle's nearest neighbour (faint) and the swarm minimum.
pub fn distances<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, d: &FigureData) -> DrawResult {
    let panels = area.split_evenly((2, 1));
    pair_distances(&panels[0], d)?;
    obstacle_clearances(&panels[1], d)
}

/// The top panel of [`distances`].
fn pair_distances<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    d: &FigureData,
) -> DrawResult {
    let ctx = &d.context;
    let n = d.times.len();
    let many = d.vehicles.len() > NAMED_UP_TO;
    let mut lines = Vec::new();
    if many {
        let near = derive::nearest_distances(d);
        let min = derive::pointwise_min(&near, n);
        lines.extend(near.into_iter().map(|s| Line::faint(s, color(0))));
        lines.push(Line::solid("swarm minimum", min, RGBColor(20, 20, 20)));
    } else {
        lines.extend(
            derive::pair_distances(d)
                .into_iter()
                .enumerate()
                .map(|(k, (label, s))| Line::solid(format!("vehicles {label}"), s, color(k))),
        );
    }
    let levels = [
        Level {
            value: 2.0 * ctx.vehicle_min_m,
            label: format!("2 d_M = {} m (minimum)", 2.0 * ctx.vehicle_min_m),
            color: MIN_LINE,
        },
        Level {
            value: 2.0 * ctx.vehicle_danger_m,
            label: format!("2 d_D = {} m (danger)", 2.0 * ctx.vehicle_danger_m),
            color: DANGER_LINE,
        },
    ];
    let title = format!("Fig. 5 — distances between vehicles ({})", ctx.name);
    if d.vehicles.len() < 2 {
        empty_panel(panel, &title, "one vehicle: no pairs")?;
    } else {
        let y = if many {
            "nearest neighbour [m]"
        } else {
            "distance [m]"
        };
        time_panel(panel, &title, y, d, &lines, &levels, Some(0.0))?;
    }
    Ok(())
}

/// The bottom panel of [`distances`].
fn obstacle_clearances<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    d: &FigureData,
) -> DrawResult {
    let ctx = &d.context;
    let n = d.times.len();
    let many = d.vehicles.len() > NAMED_UP_TO;
    let title = "obstacle clearance (distance from the nearest surface)";
    if ctx.obstacles.is_empty() {
        return empty_panel(panel, title, "no obstacles in this scenario");
    }
    let clear = derive::clearances(d);
    let mut lines = Vec::new();
    if many {
        let min = derive::pointwise_min(&clear, n);
        lines.extend(clear.into_iter().map(|s| Line::faint(s, color(0))));
        lines.push(Line::solid("swarm minimum", min, RGBColor(20, 20, 20)));
    } else {
        lines.extend(
            clear
                .into_iter()
                .zip(&d.vehicles)
                .enumerate()
                .map(|(k, (s, v))| Line::solid(format!("vehicle {}", v.id), s, color(k))),
        );
    }
    let levels = [
        Level {
            value: ctx.obstacle_min_m,
            label: format!("l_M = {} m (minimum)", ctx.obstacle_min_m),
            color: MIN_LINE,
        },
        Level {
            value: ctx.obstacle_danger_m,
            label: format!("l_D = {} m (danger)", ctx.obstacle_danger_m),
            color: DANGER_LINE,
        },
    ];
    time_panel(panel, title, "clearance [m]", d, &lines, &levels, Some(0.0))
}

/// Formation error ‖p − (p_leader + offset)‖ per follower, or its maximum and RMS over the
/// swarm for many vehicles.
pub fn formation_error<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    d: &FigureData,
) -> DrawResult {
    let leaders = derive::leaders(d);
    let errors = derive::formation_errors(d, &leaders);
    let title = format!("formation error of the followers ({})", d.context.name);
    if errors.is_empty() {
        return empty_panel(area, &title, "no followers in this scenario");
    }
    let n = d.times.len();
    let lines = if d.vehicles.len() > NAMED_UP_TO {
        let refs: Vec<&[f64]> = errors.iter().map(|e| e.1.as_slice()).collect();
        let max = derive::pointwise_max(&refs, n);
        let rms = (0..n)
            .map(|k| {
                let (s, c) = refs
                    .iter()
                    .map(|e| e[k])
                    .filter(|v| v.is_finite())
                    .fold((0.0, 0usize), |(s, c), v| (s + v * v, c + 1));
                if c == 0 {
                    f64::NAN
                } else {
                    (s / c as f64).sqrt()
                }
            })
            .collect();
        vec![
            Line::solid("maximum over followers", max, color(3)),
            Line::solid("RMS over followers", rms, color(0)),
        ]
    } else {
        errors
            .into_iter()
            .enumerate()
            .map(|(k, (id, e))| Line::solid(format!("vehicle {id}"), e, color(k + 1)))
            .collect()
    };
    time_panel(
        area,
        &title,
        "formation error [m]",
        d,
        &lines,
        &[],
        Some(0.0),
    )
}
