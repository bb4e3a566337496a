//! Planner solve-time histogram on log-spaced bins, stacked by how each plan was obtained,
//! with the median and the 99th percentile marked.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::FigureData;
use super::canvas::{DrawResult, FONT, color, draw_legend, empty_panel, fail};
use crate::mpc::planner::PlanOutcome;

const BINS: usize = 40;

fn group(o: PlanOutcome) -> usize {
    match o {
        PlanOutcome::ClosedForm => 0,
        PlanOutcome::Solved => 1,
        PlanOutcome::ShiftedPrevious | PlanOutcome::Brake => 2,
    }
}

/// Quantile `q` of sorted `v` (nearest rank).
fn quantile(v: &[f64], q: f64) -> f64 {
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    v[k]
}

/// The histogram figure.
pub fn histogram<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, d: &FigureData) -> DrawResult {
    let title = format!("planner solve time per plan ({})", d.context.name);
    let mut times: Vec<f64> = d
        .solves
        .iter()
        .map(|s| s.time_us)
        .filter(|t| t.is_finite() && *t > 0.0)
        .collect();
    if times.is_empty() {
        return empty_panel(area, &title, "no planner solves were recorded");
    }
    times.sort_by(f64::total_cmp);
    let (lo, hi) = (times[0] * 0.9, times[times.len() - 1] * 1.1);
    let (llo, lhi) = (lo.ln(), hi.ln().max(lo.ln() + 1e-6));
    let edge = |k: usize| (llo + (lhi - llo) * k as f64 / BINS as f64).exp();
    let bin = |t: f64| (((t.ln() - llo) / (lhi - llo) * BINS as f64) as usize).min(BINS - 1);
    let mut counts = [[0u32; BINS]; 3];
    for s in d
        .solves
        .iter()
        .filter(|s| s.time_us.is_finite() && s.time_us > 0.0)
    {
        counts[group(s.outcome)][bin(s.time_us)] += 1;
    }
    let top = (0..BINS)
        .map(|b| counts.iter().map(|c| c[b]).sum::<u32>())
        .max()
        .unwrap_or(1)
        .max(1);
    let (median, p99) = (quantile(&times, 0.5), quantile(&times, 0.99));
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "{title}: {} solves (wall time; varies run to run)",
                times.len()
            ),
            (FONT, 20),
        )
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d((lo..hi).log_scale(), 0.0..(top as f64 * 1.12))
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc("solve time [µs] (log scale)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_desc("plans")
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()
        .map_err(fail)?;
    draw_bars(&mut chart, &counts, &edge)?;
    for (v, name, c) in [
        (median, "median", RGBColor(30, 30, 30)),
        (p99, "p99", RGBColor(200, 30, 30)),
    ] {
        let style = c.stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new(
                [(v, 0.0), (v, top as f64 * 1.12)],
                8,
                5,
                style,
            ))
            .map_err(fail)?
            .label(format!("{name} {v:.1} µs"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
}

type HistChart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<
        plotters::coord::combinators::LogCoord<f64>,
        plotters::coord::types::RangedCoordf64,
    >,
>;

/// The stacked bars, one colour per outcome group, each with its count in the legend.
fn draw_bars<'a, DB: DrawingBackend + 'a>(
    chart: &mut HistChart<'a, DB>,
    counts: &[[u32; BINS]; 3],
    edge: &dyn Fn(usize) -> f64,
) -> DrawResult {
    let names = [
        "closed form (no bound active)",
        "QP solved (active set or clarabel)",
        "fallback (§3.11)",
    ];
    let colors = [color(0), color(1), color(3)];
    let mut base = [0u32; BINS];
    for g in 0..3 {
        let total: u32 = counts[g].iter().sum();
        if total == 0 {
            continue;
        }
        let c = colors[g];
        let bars: Vec<Rectangle<(f64, f64)>> = (0..BINS)
            .filter(|&b| counts[g][b] > 0)
            .map(|b| {
                Rectangle::new(
                    [
                        (edge(b), base[b] as f64),
                        (edge(b + 1), (base[b] + counts[g][b]) as f64),
                    ],
                    c.mix(0.85).filled(),
                )
            })
            .collect();
        for b in 0..BINS {
            base[b] += counts[g][b];
        }
        chart
            .draw_series(bars)
            .map_err(fail)?
            .label(format!("{} ({total})", names[g]))
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], c.filled()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::quantile;

    #[test]
    fn nearest_rank_quantiles() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.5), 50.0);
        assert_eq!(quantile(&v, 0.99), 99.0);
        assert_eq!(quantile(&[7.0], 0.99), 7.0);
    }
}
