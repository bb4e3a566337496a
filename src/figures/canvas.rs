//! Drawing plumbing shared by the figures: the embedded font, colours, PNG and SVG output,
//! and a time-series panel with legend and reference lines.

use std::path::Path;
use std::sync::Once;

use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;

use super::FigureData;

/// Font family every figure uses; DejaVu Sans, embedded, so a figure looks the same on every
/// machine and needs no system fonts.
pub const FONT: &str = "sans-serif";

/// Up to this many events are named on the time plots; more are drawn as lines only.
const MAX_NAMED_EVENTS: usize = 12;

/// Result of drawing a figure; the error is a message.
pub type DrawResult = Result<(), String>;

/// Any plotters error as a message.
pub fn fail<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Registers the embedded fonts once per process.
pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // DejaVu is a valid font; registration cannot fail for it.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// A colour-blind-friendly categorical palette (Tableau 10, reordered).
/// Orange and red come last: they are the danger and minimum-distance lines' colours.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(255, 127, 14),
    RGBColor(214, 39, 40),
];

/// The `i`-th categorical colour.
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// `c` halfway to white.
pub fn lighten(c: RGBColor) -> RGBColor {
    let h = |v: u8| ((v as u16 + 255) / 2) as u8;
    RGBColor(h(c.0), h(c.1), h(c.2))
}

/// Reference-line colours: the minimum distance and the danger distance.
pub const MIN_LINE: RGBColor = RGBColor(200, 30, 30);
/// See [`MIN_LINE`].
pub const DANGER_LINE: RGBColor = RGBColor(240, 150, 20);

/// Splits a polyline at non-finite points, so gaps stay gaps.
pub fn segments(points: impl Iterator<Item = (f64, f64)>) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for p in points {
        if p.0.is_finite() && p.1.is_finite() {
            out.last_mut().expect("non-empty").push(p);
        } else if !out.last().expect("non-empty").is_empty() {
            out.push(Vec::new());
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// Finite minimum and maximum of `values`, widened by `pad` of the span (at least ±0.5 when
/// the span is zero); (0, 1) when nothing is finite.
pub fn range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span < 1e-9 {
        return (lo - 0.5, hi + 0.5);
    }
    (lo - pad * span, hi + pad * span)
}

/// Writes a PNG (RGB, 8 bit) drawn by `draw`.
pub fn write_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> DrawResult,
) -> DrawResult {
    let mut buf = vec![255u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(fail)?;
        draw(&root)?;
        root.present().map_err(fail)?;
    }
    let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), size.0, size.1);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc
        .write_header()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    w.write_image_data(&buf)
        .and_then(|()| w.finish())
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// Writes an SVG drawn by `draw`.
pub fn write_svg(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend, Shift>) -> DrawResult,
) -> DrawResult {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE).map_err(fail)?;
        draw(&root)?;
        root.present().map_err(fail)?;
    }
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

/// One line of a time-series panel.
pub struct Line {
    /// Legend text (none: not in the legend).
    pub label: Option<String>,
    /// One value per sample time (NaN: gap).
    pub values: Vec<f64>,
    /// Colour.
    pub color: RGBColor,
    /// Stroke width \[px\].
    pub width: u32,
    /// Dashed (set-points, references).
    pub dashed: bool,
    /// Opacity.
    pub alpha: f64,
}

impl Line {
    /// A solid 2 px line.
    pub fn solid(label: impl Into<String>, values: Vec<f64>, color: RGBColor) -> Self {
        Self {
            label: Some(label.into()),
            values,
            color,
            width: 2,
            dashed: false,
            alpha: 1.0,
        }
    }

    /// A dashed 2 px line.
    pub fn dashed(label: impl Into<String>, values: Vec<f64>, color: RGBColor) -> Self {
        Self {
            dashed: true,
            ..Self::solid(label, values, color)
        }
    }

    /// A thin translucent line without a legend entry (one of many).
    pub fn faint(values: Vec<f64>, color: RGBColor) -> Self {
        Self {
            label: None,
            values,
            color,
            width: 1,
            dashed: false,
            alpha: 0.35,
        }
    }
}

/// A horizontal reference line with its legend text.
pub struct Level {
    /// Value on the y axis.
    pub value: f64,
    /// Legend text.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
}

/// A time-series panel: `lines` against the sample times of `d`, `levels` as dashed
/// horizontal lines, the y range covering both (starting at `y_floor` when given and no value
/// is below it), and the run's events as vertical lines.
pub fn time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    d: &FigureData,
    lines: &[Line],
    levels: &[Level],
    y_floor: Option<f64>,
) -> DrawResult {
    let times = d.times.as_slice();
    let (t0, t1) = range(times.iter().copied(), 0.0);
    let (mut lo, hi) = range(
        lines
            .iter()
            .flat_map(|l| l.values.iter().copied())
            .chain(levels.iter().map(|l| l.value)),
        0.06,
    );
    // From the floor (0 for distances) unless some value lies below it, which must show.
    let data_min = lines
        .iter()
        .flat_map(|l| l.values.iter().copied())
        .filter(|v| v.is_finite())
        .fold(f64::INFINITY, f64::min);
    if let Some(f) = y_floor.filter(|f| data_min >= *f) {
        lo = f;
    }
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 20))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(t0..t1, lo..hi)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc(y_desc)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()
        .map_err(fail)?;
    let mut labelled = draw_lines(&mut chart, times, lines)?;
    for lv in levels {
        let style = lv.color.stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new(
                [(t0, lv.value), (t1, lv.value)],
                10,
                6,
                style,
            ))
            .map_err(fail)?
            .label(lv.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        labelled = true;
    }
    draw_events(&mut chart, d, !title.is_empty(), (t0, t1), (lo, hi))?;
    if labelled {
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

type TimeChart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The panel's series over `times`, broken at gaps; whether any has a legend entry.
fn draw_lines<'a, DB: DrawingBackend + 'a>(
    chart: &mut TimeChart<'a, DB>,
    times: &[f64],
    lines: &[Line],
) -> Result<bool, String> {
    let mut labelled = false;
    for l in lines {
        let style = l.color.mix(l.alpha).stroke_width(l.width);
        let mut first = true;
        for seg in segments(times.iter().copied().zip(l.values.iter().copied())) {
            let anno = if l.dashed {
                chart
                    .draw_series(DashedLineSeries::new(seg, 8, 5, style))
                    .map_err(fail)?
            } else {
                chart
                    .draw_series(LineSeries::new(seg, style))
                    .map_err(fail)?
            };
            if let Some(label) = l.label.as_ref().filter(|_| first) {
                let c = l.color;
                let dashed = l.dashed;
                anno.label(label.as_str()).legend(move |(x, y)| {
                    let s = c.stroke_width(3);
                    if dashed {
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, 0), (7, 0)], s)
                            + PathElement::new(vec![(12, 0), (20, 0)], s)
                    } else {
                        // Same element type as the dashed key: a solid stroke in two parts.
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, 0), (10, 0)], s)
                            + PathElement::new(vec![(10, 0), (20, 0)], s)
                    }
                });
                labelled = true;
            }
            first = false;
        }
    }
    Ok(labelled)
}

/// The run's events as grey vertical lines over `t` and `y`, named on `titled` panels.
fn draw_events<'a, DB: DrawingBackend + 'a>(
    chart: &mut TimeChart<'a, DB>,
    d: &FigureData,
    titled: bool,
    (t0, t1): (f64, f64),
    (lo, hi): (f64, f64),
) -> DrawResult {
    // The run's events as grey vertical lines, named on titled panels while few: events at
    // the same time share a label, labels of close events step down so they do not overlap.
    let grey = RGBColor(120, 120, 120);
    let named = titled && d.events.len() <= MAX_NAMED_EVENTS;
    let mut groups: Vec<(f64, String)> = Vec::new();
    for e in d.events.iter().filter(|e| e.t_s >= t0 && e.t_s <= t1) {
        match groups.last_mut() {
            Some((t, label)) if *t == e.t_s => {
                label.push_str(", ");
                label.push_str(&e.label);
            }
            _ => groups.push((e.t_s, e.label.clone())),
        }
    }
    let (mut row, mut last_t) = (0u32, f64::NEG_INFINITY);
    for (t, label) in &groups {
        chart
            .draw_series(DashedLineSeries::new(
                [(*t, lo), (*t, hi)],
                4,
                4,
                grey.stroke_width(1),
            ))
            .map_err(fail)?;
        if named {
            row = if *t - last_t < 0.15 * (t1 - t0) {
                row + 1
            } else {
                0
            };
            last_t = *t;
            let y = hi - (hi - lo) * 0.07 * row as f64;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!(" {label}"),
                    (*t, y),
                    (FONT, 12).into_font().color(&grey),
                )))
                .map_err(fail)?;
        }
    }
    Ok(())
}

/// A panel that only says why it is empty.
pub fn empty_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    why: &str,
) -> DrawResult {
    let (w, h) = area.dim_in_pixel();
    area.draw(&Text::new(
        title.to_string(),
        (w as i32 / 2 - 8 * title.len() as i32 / 2, 16),
        (FONT, 20),
    ))
    .map_err(fail)?;
    area.draw(&Text::new(
        why.to_string(),
        (w as i32 / 2 - 4 * why.len() as i32, h as i32 / 2),
        (FONT, 16).into_font().color(&RGBColor(110, 110, 110)),
    ))
    .map_err(fail)
}

/// Draws the series legend at `pos` in the figures' style.
pub fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    pos: SeriesLabelPosition,
) -> DrawResult {
    chart
        .configure_series_labels()
        .position(pos)
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .draw()
        .map_err(fail)
}
