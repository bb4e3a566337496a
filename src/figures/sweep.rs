//! The sweep figure: a `quadswarm sweep` CSV as six panels of run metrics against the first
//! swept value (or the seed), one point per run, coloured by the second swept value, with
//! each group's median joined up.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::canvas::{DrawResult, FONT, color, empty_panel, fail, range};
use super::{FigureError, FigureOptions};

/// The panels: CSV column (or sum of columns), y-axis text.
const PANELS: [(&[&str], &str); 6] = [
    (
        &["min_vehicle_distance_m"],
        "min inter-vehicle distance [m]",
    ),
    (&["min_obstacle_clearance_m"], "min obstacle clearance [m]"),
    (&["formation_error_max_m"], "max formation error [m]"),
    (&["formation_error_rms_m"], "RMS formation error [m]"),
    (&["time_to_goal_s"], "time to goal [s]"),
    (
        &["collisions_vehicle_vehicle", "collisions_vehicle_obstacle"],
        "contacts (vehicle + obstacle)",
    ),
];

/// A parsed sweep table.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepTable {
    /// Column names.
    pub header: Vec<String>,
    /// Rows of fields.
    pub rows: Vec<Vec<String>>,
    /// The swept keys (the columns between `seed` and `status`).
    pub swept: Vec<String>,
    /// Set when the last line was cut short (a sweep still running or killed) and left out.
    pub cut_last_row: bool,
}

/// Splits one CSV line, honouring double quotes.
fn fields(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// Whether `text` starts like a sweep CSV.
pub fn looks_like_sweep(text: &[u8]) -> bool {
    text.starts_with(b"index,seed,")
}

/// Parses a sweep CSV (several shards' files concatenated with their headers are fine).
pub fn parse_sweep(text: &str) -> Result<SweepTable, String> {
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = fields(lines.next().ok_or("the file is empty")?);
    if header.first().map(String::as_str) != Some("index")
        || header.get(1).map(String::as_str) != Some("seed")
    {
        return Err("not a quadswarm sweep CSV (the header must start with index,seed)".into());
    }
    let status = header
        .iter()
        .position(|h| h == "status")
        .ok_or("not a quadswarm sweep CSV (no status column)")?;
    let swept = header[2..status].to_vec();
    let mut rows = Vec::new();
    let lines: Vec<&str> = lines.collect();
    let mut cut_last_row = false;
    for (k, line) in lines.iter().enumerate() {
        let f = fields(line);
        if f == header {
            continue;
        }
        if f.len() < header.len() && k + 1 == lines.len() {
            cut_last_row = true;
            continue;
        }
        if f.len() != header.len() {
            return Err(format!(
                "row {}: {} fields, the header has {}",
                k + 2,
                f.len(),
                header.len()
            ));
        }
        rows.push(f);
    }
    Ok(SweepTable {
        header,
        rows,
        swept,
        cut_last_row,
    })
}

impl SweepTable {
    fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    fn ok_rows(&self) -> impl Iterator<Item = &Vec<String>> {
        let s = self.col("status");
        self.rows
            .iter()
            .filter(move |r| s.is_some_and(|s| r[s] == "ok"))
    }
}

/// The x axis: numeric values, or categories in first-seen order.
struct Axis {
    name: String,
    labels: Option<Vec<String>>,
}

impl Axis {
    fn new(t: &SweepTable, col: usize) -> Self {
        let values: Vec<&str> = t.ok_rows().map(|r| r[col].as_str()).collect();
        let numeric = values.iter().all(|v| v.parse::<f64>().is_ok());
        let labels = (!numeric).then(|| {
            let mut seen: Vec<String> = Vec::new();
            for v in values {
                if !seen.iter().any(|s| s == v) {
                    seen.push(v.to_string());
                }
            }
            seen
        });
        Self {
            name: t.header[col].clone(),
            labels,
        }
    }

    fn value(&self, s: &str) -> f64 {
        match &self.labels {
            Some(l) => l.iter().position(|x| x == s).map_or(f64::NAN, |k| k as f64),
            None => s.parse().unwrap_or(f64::NAN),
        }
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Draws the six panels.
fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    t: &SweepTable,
    name: &str,
) -> DrawResult {
    let ok = t.ok_rows().count();
    let failed = t.rows.len() - ok;
    let title = format!(
        "sweep {name}: {} runs ({failed} failed){}",
        t.rows.len(),
        if t.swept.is_empty() {
            String::new()
        } else {
            format!(", swept {}", t.swept.join(", "))
        }
    );
    if ok == 0 {
        return empty_panel(area, &title, "no run finished: nothing to plot");
    }
    let (head, body) = area.split_vertically(60);
    head.draw(&Text::new(title, (16, 8), (FONT, 20)))
        .map_err(fail)?;
    let key_y = 40;
    let x_col = t.col(t.swept.first().map_or("seed", String::as_str));
    let x_col = x_col.ok_or("no x column")?;
    let axis = Axis::new(t, x_col);
    let group_col = t.swept.get(1).and_then(|g| t.col(g));
    let mut groups: Vec<String> = Vec::new();
    for r in t.ok_rows() {
        let g = group_col.map_or(String::new(), |c| r[c].clone());
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    draw_key(&head, t, group_col, &groups, key_y)?;
    for ((cols, y_desc), panel) in PANELS.iter().zip(body.split_evenly((2, 3)).iter()) {
        let g = Grouping {
            x_col,
            axis: &axis,
            group_col,
            groups: &groups,
        };
        draw_panel(panel, t, cols, y_desc, &g)?;
    }
    Ok(())
}

/// How the runs are placed: the x column and its axis, and the colour groups.
struct Grouping<'a> {
    x_col: usize,
    axis: &'a Axis,
    group_col: Option<usize>,
    groups: &'a [String],
}

/// The key under the title: what points and lines are, and the colour groups.
fn draw_key<DB: DrawingBackend>(
    head: &DrawingArea<DB, Shift>,
    t: &SweepTable,
    group_col: Option<usize>,
    groups: &[String],
    key_y: i32,
) -> DrawResult {
    let (w, _) = head.dim_in_pixel();
    head.draw(&Text::new(
        "points: runs; lines: median per value",
        (w as i32 - 320, key_y - 8),
        (FONT, 15),
    ))
    .map_err(fail)?;
    // One colour key for all panels, under the title: the second swept value's groups.
    if let Some(gc) = group_col.filter(|_| groups.len() > 1) {
        let mut x = 16;
        head.draw(&Text::new(
            format!("{}:", t.header[gc]),
            (x, key_y - 8),
            (FONT, 15),
        ))
        .map_err(fail)?;
        x += 10 + 8 * t.header[gc].len() as i32;
        for (gi, g) in groups.iter().enumerate() {
            head.draw(&Circle::new((x, key_y), 5, color(gi).filled()))
                .map_err(fail)?;
            head.draw(&Text::new(g.clone(), (x + 10, key_y - 8), (FONT, 15)))
                .map_err(fail)?;
            x += 30 + 9 * g.len() as i32;
        }
    }
    Ok(())
}

/// Each good run's (x, sum of the columns `idx`, group index), finite ones only.
fn panel_points(t: &SweepTable, idx: &[usize], g: &Grouping<'_>) -> Vec<(f64, f64, usize)> {
    t.ok_rows()
        .map(|r| {
            let y: f64 = idx
                .iter()
                .map(|&c| r[c].parse::<f64>().unwrap_or(f64::NAN))
                .sum();
            let group = g.group_col.map_or(String::new(), |c| r[c].clone());
            let gi = g.groups.iter().position(|x| *x == group).unwrap_or(0);
            (g.axis.value(&r[g.x_col]), y, gi)
        })
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect()
}

/// The x tick labels: a category's name at whole values (when the axis has names), the value
/// without trailing zeros otherwise.
fn tick_label(labels: Option<Vec<String>>) -> impl Fn(&f64) -> String {
    move |v: &f64| match &labels {
        Some(l) => {
            let k = v.round();
            if (v - k).abs() < 1e-6 && k >= 0.0 {
                l.get(k as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        }
        None => {
            let s = format!("{v:.4}");
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        }
    }
}

/// One panel: the columns `cols` summed per run against the x column, a median line per group.
fn draw_panel<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    t: &SweepTable,
    cols: &[&str],
    y_desc: &str,
    g: &Grouping<'_>,
) -> DrawResult {
    let idx: Vec<usize> = cols.iter().filter_map(|c| t.col(c)).collect();
    if idx.len() != cols.len() {
        empty_panel(panel, y_desc, "column missing from the CSV")?;
        return Ok(());
    }
    let points = panel_points(t, &idx, g);
    if points.is_empty() {
        empty_panel(panel, y_desc, "no finite values")?;
        return Ok(());
    }
    let (x0, x1) = range(points.iter().map(|p| p.0), 0.08);
    let (y0, y1) = range(points.iter().map(|p| p.1), 0.1);
    let mut chart = ChartBuilder::on(panel)
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(fail)?;
    let fmt = tick_label(g.axis.labels.clone());
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(g.axis.name.as_str())
        .y_desc(y_desc)
        .label_style((FONT, 12))
        .axis_desc_style((FONT, 14))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(210, 210, 210))
        .x_label_formatter(&fmt);
    if let Some(l) = &g.axis.labels {
        mesh.x_labels(l.len() * 4 + 1);
    }
    mesh.draw().map_err(fail)?;
    for gi in 0..g.groups.len() {
        let c = color(gi);
        let mine: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.2 == gi)
            .map(|p| (p.0, p.1))
            .collect();
        chart
            .draw_series(mine.iter().map(|p| Circle::new(*p, 3, c.mix(0.6).filled())))
            .map_err(fail)?;
        let mut xs: Vec<f64> = mine.iter().map(|p| p.0).collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        let med: Vec<(f64, f64)> = xs
            .iter()
            .map(|x| {
                let mut ys: Vec<f64> = mine.iter().filter(|p| p.0 == *x).map(|p| p.1).collect();
                (*x, median(&mut ys))
            })
            .collect();
        chart
            .draw_series(LineSeries::new(med, c.stroke_width(2)))
            .map_err(fail)?;
    }
    Ok(())
}

/// Draws `sweep_summary.png` (and `.svg`) from a sweep CSV into `dir`.
pub fn render_sweep(
    t: &SweepTable,
    name: &str,
    dir: &Path,
    opts: &FigureOptions,
) -> Result<Vec<std::path::PathBuf>, FigureError> {
    super::canvas::register_fonts();
    let err = |p: &Path, message: String| FigureError {
        file: p.display().to_string(),
        message,
    };
    std::fs::create_dir_all(dir).map_err(|e| err(dir, e.to_string()))?;
    let png = dir.join("sweep_summary.png");
    super::canvas::write_png(&png, opts.size, |a| draw(a, t, name)).map_err(|m| err(&png, m))?;
    let mut out = vec![png];
    if opts.svg {
        let svg = dir.join("sweep_summary.svg");
        super::canvas::write_svg(&svg, opts.size, |a| draw(a, t, name))
            .map_err(|m| err(&svg, m))?;
        out.push(svg);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoted_fields_and_concatenated_shards() {
        let csv = "index,seed,planner.avoidance,status,error,min_vehicle_distance_m\n\
                   0,1,penalty,ok,,2.5\n\
                   1,1,x,error,\"planner.avoidance: bad \"\"x\"\", use a, b\",\n\
                   index,seed,planner.avoidance,status,error,min_vehicle_distance_m\n\
                   2,2,constraint,ok,,2.6\n";
        let t = parse_sweep(csv).unwrap();
        assert_eq!(t.swept, vec!["planner.avoidance"]);
        assert_eq!(t.rows.len(), 3);
        assert_eq!(t.rows[1][4], "planner.avoidance: bad \"x\", use a, b");
        assert_eq!(t.ok_rows().count(), 2);
        let axis = Axis::new(&t, 2);
        assert_eq!(axis.value("constraint"), 1.0);
        assert!(parse_sweep("a,b\n1,2\n").is_err());
        assert!(parse_sweep("index,seed,status\n1\n2,3,ok\n").is_err());
        let cut = parse_sweep("index,seed,status\n1,2,ok\n2,3").unwrap();
        assert!(cut.cut_last_row && cut.rows.len() == 1);
    }
}
