//! Time series for rerun, buffered per entity and sent as columns (`send_columns`): one chunk
//! per entity every [`FLUSH_SAMPLES`] samples, [`FLUSH_ROWS`] vehicle rows or [`FLUSH_WALL_S`]
//! of wall time, whichever comes first, instead of one `log` call per entity per sample, which
//! was most of the rerun sink's cost (several µs a call, ~20 calls a sample, a wake-up of
//! rerun's batcher thread each, and a chunk each for the file writer to encode). The rows, their `sim_time` stamps and their values are the same as one `log` per
//! sample would give; a live viewer sees them at most [`FLUSH_WALL_S`] late.

use std::collections::HashMap;

use rerun::{RecordingStream, TimeColumn};

/// Most samples buffered before the series are sent (20 s of simulated time at 50 Hz). Each
/// chunk costs rerun's file writer about a million instructions besides its rows (schema,
/// checks, the footer's manifest), so fewer, longer chunks are cheaper; the writer still
/// encodes them while the run goes on.
pub const FLUSH_SAMPLES: u64 = 1000;
/// Most vehicle rows buffered before the series are sent (500 samples of 50 vehicles, 25 of
/// a thousand): a swarm's rows outweigh the per-chunk cost, and a large final flush would
/// only lengthen the wait at the end of the run.
pub const FLUSH_ROWS: usize = 25_000;
/// Longest wall time the series are buffered \[s\] (what a paced live view lags at most).
pub const FLUSH_WALL_S: f64 = 0.25;

/// One entity's rows of `width` scalars.
struct ScalarSeries {
    path: String,
    width: usize,
    times: Vec<f64>,
    values: Vec<f64>,
}

/// One entity's poses.
struct PoseSeries {
    path: String,
    times: Vec<f64>,
    translations: Vec<[f32; 3]>,
    rotations: Vec<rerun::Quaternion>,
}

/// One entity's rows of line strips (of one color, or the viewer's default).
struct StripSeries {
    path: String,
    color: Option<rerun::Color>,
    times: Vec<f64>,
    lengths: Vec<usize>,
    strips: Vec<Vec<[f32; 3]>>,
}

/// One entity's rows of one point (of one radius).
struct PointSeries {
    path: String,
    radius: f32,
    times: Vec<f64>,
    points: Vec<[f32; 3]>,
}

/// The swarm's bodies (rotated boxes of one size) and up axes (arrows), one row a sample.
#[derive(Default)]
struct SwarmSeries {
    times: Vec<f64>,
    lengths: Vec<usize>,
    centers: Vec<[f32; 3]>,
    rotations: Vec<rerun::Quaternion>,
    colors: Vec<rerun::Color>,
    ups: Vec<[f32; 3]>,
}

/// Buffered series, by entity path.
#[derive(Default)]
pub struct Columns {
    scalars: Vec<ScalarSeries>,
    poses: Vec<PoseSeries>,
    strips: Vec<StripSeries>,
    points: Vec<PointSeries>,
    swarm: SwarmSeries,
    /// Per kind of series, path -> index into that kind's series (looked up by `&str`, so a
    /// row costs no allocation).
    index: [HashMap<String, usize>; 4],
    /// Per kind, the series after the one used last: the logger adds its rows in the same
    /// order every sample, so this is nearly always the one asked for next, and comparing
    /// its path is cheaper than hashing the asked one.
    next: [usize; 4],
}

/// A series with an entity path.
trait Named {
    fn path(&self) -> &str;
}

macro_rules! named {
    ($($t:ty),*) => {
        $(impl Named for $t {
            fn path(&self) -> &str {
                &self.path
            }
        })*
    };
}
named!(ScalarSeries, PoseSeries, StripSeries, PointSeries);

/// Finds or adds `path`'s series in `series` (one kind's, indexed by `index`), trying the
/// series `next` points at first, and moves `next` past it.
fn slot<T: Named>(
    (index, next): (&mut HashMap<String, usize>, &mut usize),
    series: &mut Vec<T>,
    path: &str,
    new: impl FnOnce() -> T,
) -> usize {
    let k = match series.get(*next) {
        Some(s) if s.path() == path => *next,
        _ => match index.get(path) {
            Some(&k) => k,
            None => {
                series.push(new());
                index.insert(path.to_string(), series.len() - 1);
                series.len() - 1
            }
        },
    };
    *next = k + 1;
    k
}

impl Columns {
    /// Adds a row of scalars (always the same count per entity) at `t_s`.
    pub fn scalars(&mut self, path: &str, t_s: f64, values: &[f64]) {
        let at = (&mut self.index[0], &mut self.next[0]);
        let k = slot(at, &mut self.scalars, path, || ScalarSeries {
            path: path.to_string(),
            width: values.len(),
            times: Vec::new(),
            values: Vec::new(),
        });
        let s = &mut self.scalars[k];
        debug_assert_eq!(s.width, values.len(), "{path}: rows of one width");
        s.times.push(t_s);
        s.values.extend_from_slice(values);
    }

    /// Adds a pose (translation and rotation) at `t_s`.
    pub fn pose(&mut self, path: &str, t_s: f64, translation: [f32; 3], rotation: glam::Quat) {
        let at = (&mut self.index[1], &mut self.next[1]);
        let k = slot(at, &mut self.poses, path, || PoseSeries {
            path: path.to_string(),
            times: Vec::new(),
            translations: Vec::new(),
            rotations: Vec::new(),
        });
        let p = &mut self.poses[k];
        p.times.push(t_s);
        p.translations.push(translation);
        p.rotations.push(rotation.into());
    }

    /// Adds a row of line strips drawn in `color` (none: the viewer's default) at `t_s`.
    pub fn strips(
        &mut self,
        path: &str,
        t_s: f64,
        strips: Vec<Vec<[f32; 3]>>,
        color: Option<rerun::Color>,
    ) {
        let at = (&mut self.index[2], &mut self.next[2]);
        let k = slot(at, &mut self.strips, path, || StripSeries {
            path: path.to_string(),
            color,
            times: Vec::new(),
            lengths: Vec::new(),
            strips: Vec::new(),
        });
        let l = &mut self.strips[k];
        l.times.push(t_s);
        l.lengths.push(strips.len());
        l.strips.extend(strips);
    }

    /// Adds a row of one point of `radius` at `t_s`.
    pub fn point(&mut self, path: &str, t_s: f64, point: [f32; 3], radius: f32) {
        let at = (&mut self.index[3], &mut self.next[3]);
        let k = slot(at, &mut self.points, path, || PointSeries {
            path: path.to_string(),
            radius,
            times: Vec::new(),
            points: Vec::new(),
        });
        let p = &mut self.points[k];
        p.times.push(t_s);
        p.points.push(point);
    }

    /// Adds a row of the swarm's bodies (`centers`, `rotations`, `colors`) and up axes (`ups`,
    /// from the centers) at `t_s`, for `world/swarm/bodies` and `world/swarm/up`.
    pub fn swarm(
        &mut self,
        t_s: f64,
        centers: &[[f32; 3]],
        rotations: impl IntoIterator<Item = rerun::Quaternion>,
        colors: impl IntoIterator<Item = rerun::Color>,
        ups: impl IntoIterator<Item = [f32; 3]>,
    ) {
        let w = &mut self.swarm;
        w.times.push(t_s);
        w.lengths.push(centers.len());
        w.centers.extend_from_slice(centers);
        w.rotations.extend(rotations);
        w.colors.extend(colors);
        w.ups.extend(ups);
    }

    fn flush_swarm(&mut self, rec: &RecordingStream) {
        let w = &mut self.swarm;
        if w.times.is_empty() {
            return;
        }
        let n = w.centers.len();
        let lengths: Vec<usize> = w.lengths.drain(..).collect();
        let times: Vec<f64> = w.times.drain(..).collect();
        let bodies = rerun::Boxes3D::update_fields()
            .with_centers(w.centers.clone())
            .with_half_sizes(std::iter::repeat_n([0.21, 0.21, 0.03], n))
            .with_quaternions(w.rotations.drain(..))
            .with_colors(w.colors.drain(..))
            .columns(lengths.clone());
        if let Ok(cols) = bodies {
            let t = TimeColumn::new_duration_secs("sim_time", times.iter().copied());
            let _ = rec.send_columns("world/swarm/bodies", [t], cols);
        }
        let ups = rerun::Arrows3D::update_fields()
            .with_vectors(w.ups.drain(..))
            .with_origins(w.centers.drain(..))
            .columns(lengths);
        if let Ok(cols) = ups {
            let t = TimeColumn::new_duration_secs("sim_time", times);
            let _ = rec.send_columns("world/swarm/up", [t], cols);
        }
    }

    /// Sends every buffered row, one chunk per entity, and empties the buffers.
    pub fn flush(&mut self, rec: &RecordingStream) {
        self.flush_swarm(rec);
        for s in &mut self.scalars {
            if s.times.is_empty() {
                continue;
            }
            let times = TimeColumn::new_duration_secs("sim_time", s.times.drain(..));
            let lengths = std::iter::repeat_n(s.width, s.values.len() / s.width.max(1));
            if let Ok(cols) = rerun::Scalars::new(s.values.drain(..)).columns(lengths) {
                let _ = rec.send_columns(s.path.as_str(), [times], cols);
            }
        }
        for p in &mut self.poses {
            if p.times.is_empty() {
                continue;
            }
            let times = TimeColumn::new_duration_secs("sim_time", p.times.drain(..));
            let cols = rerun::Transform3D::update_fields()
                .with_many_translation(p.translations.drain(..))
                .with_many_quaternion(p.rotations.drain(..))
                .columns_of_unit_batches();
            if let Ok(cols) = cols {
                let _ = rec.send_columns(p.path.as_str(), [times], cols);
            }
        }
        for l in &mut self.strips {
            if l.times.is_empty() {
                continue;
            }
            let times = TimeColumn::new_duration_secs("sim_time", l.times.drain(..));
            let n = l.strips.len();
            let mut fields = rerun::LineStrips3D::update_fields().with_strips(l.strips.drain(..));
            if let Some(color) = l.color {
                fields = fields.with_colors(std::iter::repeat_n(color, n));
            }
            let cols = fields.columns(l.lengths.drain(..).collect::<Vec<_>>());
            if let Ok(cols) = cols {
                let _ = rec.send_columns(l.path.as_str(), [times], cols);
            }
        }
        for p in &mut self.points {
            if p.times.is_empty() {
                continue;
            }
            let times = TimeColumn::new_duration_secs("sim_time", p.times.drain(..));
            let n = p.points.len();
            let cols = rerun::Points3D::update_fields()
                .with_positions(p.points.drain(..))
                .with_radii(std::iter::repeat_n(p.radius, n))
                .columns_of_unit_batches();
            if let Ok(cols) = cols {
                let _ = rec.send_columns(p.path.as_str(), [times], cols);
            }
        }
    }
}
