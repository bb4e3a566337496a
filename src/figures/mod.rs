//! The paper's figures as PNG and SVG files, drawn with plotters from [`FigureData`]: the same
//! data a live run collects (`quadswarm run --figures DIR`) and an MCAP recording holds
//! (`quadswarm plot RUN.mcap --out DIR`), so both give the same figures.

mod canvas;
pub mod data;
pub mod derive;
#[cfg(feature = "mcap")]
mod from_mcap;
#[cfg(feature = "mcap")]
mod proto;
mod series;
mod solve_time;
mod sweep;
mod trajectories;

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

pub use data::{FigureData, Marker, SolveSample, VehicleSample, VehicleTrack};
#[cfg(feature = "mcap")]
pub use from_mcap::{McapRead, McapReadError, read_mcap};
pub use sweep::{SweepTable, looks_like_sweep, parse_sweep, render_sweep};

/// Smallest and largest accepted figure side \[px\].
pub const SIZE_LIMITS: (u32, u32) = (200, 8000);

/// One figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    /// Fig. 3: trajectories from above with obstacles and their l_M / l_D shells.
    TopView,
    /// Fig. 3: trajectories in 3D with obstacles and danger shells.
    View3d,
    /// Fig. 3: leader x, y, z against its reference.
    LeaderPosition,
    /// Fig. 4: leader roll and pitch against the set-points.
    LeaderAttitude,
    /// Fig. 5: inter-vehicle distances (2 d_M, 2 d_D) and obstacle clearances (l_M, l_D).
    Distances,
    /// Formation error of the followers.
    FormationError,
    /// Planner solve-time histogram.
    SolveTime,
}

impl Figure {
    /// Every figure, in the order they are written.
    pub const ALL: [Figure; 7] = [
        Figure::TopView,
        Figure::View3d,
        Figure::LeaderPosition,
        Figure::LeaderAttitude,
        Figure::Distances,
        Figure::FormationError,
        Figure::SolveTime,
    ];

    /// File name without extension.
    pub fn stem(self) -> &'static str {
        match self {
            Figure::TopView => "fig3_trajectories_top",
            Figure::View3d => "fig3_trajectories_3d",
            Figure::LeaderPosition => "fig3_leader_position",
            Figure::LeaderAttitude => "fig4_leader_attitude",
            Figure::Distances => "fig5_distances",
            Figure::FormationError => "formation_error",
            Figure::SolveTime => "planner_solve_time",
        }
    }

    /// Whether the figure depends on wall-clock time (differs between identical runs).
    pub fn is_timing(self) -> bool {
        self == Figure::SolveTime
    }

    fn draw<DB: DrawingBackend>(
        self,
        area: &DrawingArea<DB, Shift>,
        d: &FigureData,
    ) -> canvas::DrawResult {
        if d.times.is_empty() {
            return canvas::empty_panel(
                area,
                self.stem(),
                "no samples were recorded (the run ended before the first)",
            );
        }
        match self {
            Figure::TopView => trajectories::top_view(area, d),
            Figure::View3d => trajectories::view_3d(area, d),
            Figure::LeaderPosition => series::leader_position(area, d),
            Figure::LeaderAttitude => series::leader_attitude(area, d),
            Figure::Distances => series::distances(area, d),
            Figure::FormationError => series::formation_error(area, d),
            Figure::SolveTime => solve_time::histogram(area, d),
        }
    }
}

/// How figures are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FigureOptions {
    /// Width and height \[px\].
    pub size: (u32, u32),
    /// Also write an SVG next to each PNG.
    pub svg: bool,
}

impl Default for FigureOptions {
    fn default() -> Self {
        Self {
            size: (1280, 800),
            svg: true,
        }
    }
}

/// A figure that could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct FigureError {
    /// The file being written.
    pub file: String,
    /// What failed.
    pub message: String,
}

/// Parses a `WIDTHxHEIGHT` figure size, each side within [`SIZE_LIMITS`].
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || {
        format!(
            "--figure-size must be WIDTHxHEIGHT in pixels, each {}..={}, got {s:?}",
            SIZE_LIMITS.0, SIZE_LIMITS.1
        )
    };
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    let ok = |v: u32| (SIZE_LIMITS.0..=SIZE_LIMITS.1).contains(&v);
    if ok(w) && ok(h) {
        Ok((w, h))
    } else {
        Err(bad())
    }
}

/// Draws every figure into `dir` (created if missing): `STEM.png` and, if asked, `STEM.svg`.
/// Returns the files written, in [`Figure::ALL`] order. The figures are drawn side by side
/// on the machine's cores ([`render_on`]).
pub fn render(
    d: &FigureData,
    dir: &Path,
    opts: &FigureOptions,
) -> Result<Vec<PathBuf>, FigureError> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    render_on(d, dir, opts, cores)
}

/// [`render`] on at most `threads` threads (the calling one included): each takes the next
/// figure not yet taken and draws it whole, so the files are the same for any count.
pub fn render_on(
    d: &FigureData,
    dir: &Path,
    opts: &FigureOptions,
    threads: usize,
) -> Result<Vec<PathBuf>, FigureError> {
    if !d.is_complete() {
        let mut complete = d.clone();
        complete.finish();
        return render_on(&complete, dir, opts, threads);
    }
    canvas::register_fonts();
    std::fs::create_dir_all(dir).map_err(|e| FigureError {
        file: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut drawn: Vec<(usize, Result<Vec<PathBuf>, FigureError>)> = std::thread::scope(|s| {
        let draw_some = || {
            let mut mine = Vec::new();
            loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(fig) = Figure::ALL.get(k) else {
                    return mine;
                };
                mine.push((k, draw_one(*fig, d, dir, opts)));
            }
        };
        let helpers: Vec<_> = (1..threads.min(Figure::ALL.len()))
            .filter_map(|_| std::thread::Builder::new().spawn_scoped(s, draw_some).ok())
            .collect();
        let mut all = draw_some();
        for h in helpers {
            // A thread that panicked leaves its figures out; the count below reports it.
            all.extend(h.join().unwrap_or_default());
        }
        all
    });
    if drawn.len() != Figure::ALL.len() {
        return Err(FigureError {
            file: dir.display().to_string(),
            message: "a figure could not be drawn (its drawing thread panicked)".into(),
        });
    }
    drawn.sort_by_key(|(k, _)| *k);
    let mut written = Vec::new();
    for (_, files) in drawn {
        written.extend(files?);
    }
    Ok(written)
}

/// Draws one figure into `dir`: `STEM.png` and, if asked, `STEM.svg`.
fn draw_one(
    fig: Figure,
    d: &FigureData,
    dir: &Path,
    opts: &FigureOptions,
) -> Result<Vec<PathBuf>, FigureError> {
    let err = |p: &Path, message: String| FigureError {
        file: p.display().to_string(),
        message,
    };
    let png = dir.join(format!("{}.png", fig.stem()));
    canvas::write_png(&png, opts.size, |a| fig.draw(a, d)).map_err(|m| err(&png, m))?;
    let mut written = vec![png];
    if opts.svg {
        let svg = dir.join(format!("{}.svg", fig.stem()));
        canvas::write_svg(&svg, opts.size, |a| fig.draw(a, d)).map_err(|m| err(&svg, m))?;
        written.push(svg);
    }
    Ok(written)
}
