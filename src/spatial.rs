//! A uniform spatial hash grid over points, rebuilt when positions change: neighbour queries
//! cost ~O(1) per point at fixed density, so the whole swarm costs ~O(N) instead of O(N²).
//! Results come in ascending index order, whatever the build order, so sums over neighbours
//! are deterministic.

use glam::DVec3;

/// Points bucketed by cell; `query` finds every point within a radius ≤ the cell size.
#[derive(Debug, Clone, Default)]
pub struct SpatialGrid {
    cell_m: f64,
    /// (cell key, point index), sorted.
    keyed: Vec<(u64, u32)>,
    points: Vec<DVec3>,
}

/// Cell coordinates are clamped to ±2⁴⁰ so that a neighbour offset (±1) never overflows,
/// even for a diverged or non-finite position (NaN lands in cell 0); keys wrap at 21 bits
/// anyway, so clamping only costs extra distance checks for such points.
const CELL_LIMIT: f64 = (1u64 << 40) as f64;

fn cell_of(p: DVec3, cell: f64) -> [i64; 3] {
    let c = p / cell;
    let clamp = |v: f64| v.floor().clamp(-CELL_LIMIT, CELL_LIMIT) as i64;
    [clamp(c.x), clamp(c.y), clamp(c.z)]
}

/// Half of the 26 neighbour cells (each unordered pair of adjacent cells appears once), as 5
/// runs along z: (dx, dy, first dz, last dz). z is the key's lowest field, so each run is one
/// contiguous key range: one binary search instead of three.
const FORWARD_RUNS: [(i64, i64, i64, i64); 5] = [
    (1, -1, -1, 1),
    (1, 0, -1, 1),
    (1, 1, -1, 1),
    (0, 1, -1, 1),
    (0, 0, 1, 1),
];

fn key(c: [i64; 3]) -> u64 {
    // 21 bits per axis, wrapping: collisions only cost extra distance checks.
    let m = (1u64 << 21) - 1;
    ((c[0] as u64 & m) << 42) | ((c[1] as u64 & m) << 21) | (c[2] as u64 & m)
}

impl SpatialGrid {
    /// Rebuilds the grid over `points` with cells of `cell_m` (reusing its buffers).
    pub fn rebuild(&mut self, points: impl Iterator<Item = DVec3>, cell_m: f64) {
        let cell = cell_m.max(1e-6);
        self.points.clear();
        self.points.extend(points);
        let points = &self.points;
        if self.keyed.len() == points.len() && self.cell_m == cell {
            // As many points as last time (the same swarm, moved): re-key them in the last
            // build's order, which is still sorted but for the few that changed cell, and let
            // the run-merging sort finish it. The entries are distinct, so the order is the
            // one a fresh build gives.
            for e in &mut self.keyed {
                e.0 = key(cell_of(points[e.1 as usize], cell));
            }
            self.keyed.sort();
        } else {
            self.keyed.clear();
            self.keyed.extend(
                points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (key(cell_of(*p, cell)), i as u32)),
            );
            self.keyed.sort_unstable();
        }
        self.cell_m = cell;
    }

    /// The indexed points.
    pub fn points(&self) -> &[DVec3] {
        &self.points
    }

    /// Calls `f(i, j, distance)` once for every pair i < j closer than `radius` (≤ the cell
    /// size), visiting each occupied cell with its 13 forward neighbours (5 key ranges): no
    /// per-point search.
    /// The visiting order depends only on the points, so accumulations are deterministic.
    pub fn for_each_pair(&self, radius: f64, mut f: impl FnMut(usize, usize, f64)) {
        let r2 = radius * radius;
        let keyed = &self.keyed;
        let mut start = 0;
        while start < keyed.len() {
            let k = keyed[start].0;
            let end = start + keyed[start..].iter().take_while(|e| e.0 == k).count();
            let here = &keyed[start..end];
            // Pairs inside the cell.
            for (a, ea) in here.iter().enumerate() {
                for eb in &here[a + 1..] {
                    self.check(ea.1, eb.1, r2, &mut f);
                }
            }
            // Pairs with the 13 neighbour cells that come "after" this one.
            let c = cell_of(self.points[here[0].1 as usize], self.cell_m);
            for (dx, dy, z0, z1) in FORWARD_RUNS {
                let lo = key([c[0] + dx, c[1] + dy, c[2] + z0]);
                let hi = key([c[0] + dx, c[1] + dy, c[2] + z1]);
                if lo <= hi {
                    let from = keyed.partition_point(|e| e.0 < lo);
                    for eb in keyed[from..].iter().take_while(|e| e.0 <= hi) {
                        for ea in here {
                            self.check(ea.1, eb.1, r2, &mut f);
                        }
                    }
                } else {
                    // The run wraps the 21-bit z field: look its cells up one by one.
                    for dz in z0..=z1 {
                        let nk = key([c[0] + dx, c[1] + dy, c[2] + dz]);
                        let from = keyed.partition_point(|e| e.0 < nk);
                        for eb in keyed[from..].iter().take_while(|e| e.0 == nk) {
                            for ea in here {
                                self.check(ea.1, eb.1, r2, &mut f);
                            }
                        }
                    }
                }
            }
            start = end;
        }
    }

    fn check(&self, a: u32, b: u32, r2: f64, f: &mut impl FnMut(usize, usize, f64)) {
        let (a, b) = (a.min(b) as usize, a.max(b) as usize);
        let d2 = (self.points[a] - self.points[b]).length_squared();
        if d2 <= r2 {
            f(a, b, d2.sqrt());
        }
    }

    /// Indices of the points within `radius` of `at` (radius ≤ cell size), ascending, into `out`.
    pub fn query(&self, at: DVec3, radius: f64, out: &mut Vec<usize>) {
        out.clear();
        if !at.is_finite() {
            return;
        }
        let c = cell_of(at, self.cell_m);
        let r2 = radius * radius;
        // The 27 neighbour keys are distinct: ±1 never wraps a 21-bit axis onto itself. z is
        // the key's lowest field, so the three cells along z are one key range (one binary
        // search instead of three) unless the z field wraps there.
        let mut near = |lo: u64, hi: u64| {
            let start = self.keyed.partition_point(|e| e.0 < lo);
            for e in self.keyed[start..].iter().take_while(|e| e.0 <= hi) {
                let i = e.1 as usize;
                if (self.points[i] - at).length_squared() <= r2 {
                    out.push(i);
                }
            }
        };
        for dx in -1..=1 {
            for dy in -1..=1 {
                let cell = |dz| key([c[0] + dx, c[1] + dy, c[2] + dz]);
                let (lo, hi) = (cell(-1), cell(1));
                if lo <= hi {
                    near(lo, hi);
                } else {
                    for dz in -1..=1 {
                        near(cell(dz), cell(dz));
                    }
                }
            }
        }
        out.sort_unstable();
    }
}

/// Sweep and prune along x for short-range pairs: the points stay sorted by x across calls
/// (insertion sort, nearly linear when they move a little per call), and each point is
/// compared only with the points that follow it within `radius` in x.
#[derive(Debug, Clone, Default)]
pub struct SweepAndPrune {
    order: Vec<u32>,
}

impl SweepAndPrune {
    /// Calls `f(i, j, distance)` (i < j, indices into `points`) for every pair closer than
    /// `radius`. `points` must keep its order from call to call for the sort to stay cheap.
    pub fn for_each_pair(
        &mut self,
        points: &[DVec3],
        radius: f64,
        mut f: impl FnMut(usize, usize, f64),
    ) {
        if self.order.len() != points.len() {
            self.order = (0..points.len() as u32).collect();
        }
        let x = |k: u32| {
            let v = points[k as usize].x;
            if v.is_nan() { f64::INFINITY } else { v }
        };
        // Insertion sort by x (stable, so ties keep their previous order).
        for i in 1..self.order.len() {
            let cur = self.order[i];
            let xc = x(cur);
            let mut j = i;
            while j > 0 && x(self.order[j - 1]) > xc {
                self.order[j] = self.order[j - 1];
                j -= 1;
            }
            self.order[j] = cur;
        }
        let r2 = radius * radius;
        for a in 0..self.order.len() {
            let ia = self.order[a];
            let xa = x(ia);
            for &ib in &self.order[a + 1..] {
                if x(ib) - xa > radius {
                    break;
                }
                let d2 = (points[ia as usize] - points[ib as usize]).length_squared();
                if d2 < r2 {
                    let (i, j) = (ia.min(ib) as usize, ia.max(ib) as usize);
                    f(i, j, d2.sqrt());
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    /// A diverged or non-finite position lands in a clamped cell, so that the neighbour
    /// offsets cannot overflow (before: `floor() as i64` saturated to i64::MAX and the +1 of
    /// a neighbour run overflowed).
    #[test]
    fn diverged_points_have_cells_whose_neighbours_do_not_overflow() {
        use glam::DVec3;
        for p in [
            DVec3::splat(1e300),
            DVec3::splat(-1e300),
            DVec3::new(f64::NAN, f64::INFINITY, f64::NEG_INFINITY),
            DVec3::new(1e18, -1e18, 3.0),
        ] {
            let c = super::cell_of(p, 0.5);
            for (dx, dy, z0, z1) in super::FORWARD_RUNS {
                assert!(c[0].checked_add(dx).is_some() && c[1].checked_add(dy).is_some());
                assert!(c[2].checked_add(z0).is_some() && c[2].checked_add(z1).is_some());
            }
        }
        let mut grid = super::SpatialGrid::default();
        let pts = [
            DVec3::splat(1e300),
            DVec3::ZERO,
            DVec3::new(0.1, 0.0, 0.0),
            DVec3::splat(f64::NAN),
        ];
        grid.rebuild(pts.iter().copied(), 1.0);
        let mut pairs = Vec::new();
        grid.for_each_pair(1.0, |i, j, d| pairs.push((i, j, d)));
        assert_eq!(pairs.len(), 1, "{pairs:?}");
        assert_eq!(
            (pairs[0].0.min(pairs[0].1), pairs[0].0.max(pairs[0].1)),
            (1, 2)
        );
    }

    #[test]
    fn sweep_and_prune_matches_brute_force_as_points_move() {
        let mut sap = super::SweepAndPrune::default();
        for step in 0..5 {
            let pts: Vec<glam::DVec3> = (0..300)
                .map(|i| {
                    let f = i as f64 + 0.1 * step as f64;
                    glam::DVec3::new(
                        (f * 1.37).sin() * 10.0,
                        (f * 0.71).cos() * 10.0,
                        (f * 0.13).sin() * 2.0,
                    )
                })
                .collect();
            let mut got = Vec::new();
            sap.for_each_pair(&pts, 1.5, |i, j, _| got.push((i, j)));
            got.sort_unstable();
            let mut want = Vec::new();
            for i in 0..pts.len() {
                for j in i + 1..pts.len() {
                    if (pts[i] - pts[j]).length() < 1.5 {
                        want.push((i, j));
                    }
                }
            }
            assert_eq!(got, want);
        }
    }

    use super::*;

    #[test]
    fn a_grid_rebuilt_on_moving_points_equals_a_fresh_one() {
        // The re-keying path (same count, same cell size) against a fresh build, over steps
        // that move many points across cells; then a different count and a different cell.
        let mut pts: Vec<DVec3> = (0..300)
            .map(|i| {
                let f = i as f64;
                DVec3::new(
                    (f * 1.7).sin() * 20.0,
                    (f * 0.3).cos() * 20.0,
                    (f * 0.7).sin() * 5.0,
                )
            })
            .collect();
        let mut g = SpatialGrid::default();
        for step in 0..60 {
            for (i, p) in pts.iter_mut().enumerate() {
                let f = (i * 7 + step) as f64;
                *p += DVec3::new(f.sin(), (1.3 * f).cos(), 0.5 * (0.7 * f).sin()) * 0.8;
            }
            if step == 40 {
                pts.truncate(250);
            }
            let cell = if step < 50 { 3.0 } else { 2.0 };
            g.rebuild(pts.iter().copied(), cell);
            let mut fresh = SpatialGrid::default();
            fresh.rebuild(pts.iter().copied(), cell);
            assert_eq!(g.keyed, fresh.keyed, "step {step}");
            assert_eq!(g.points, fresh.points);
        }
    }

    #[test]
    fn pairs_match_brute_force() {
        let pts: Vec<DVec3> = (0..400)
            .map(|i| {
                let f = i as f64;
                DVec3::new(
                    (f * 2.13).sin() * 25.0,
                    (f * 0.37).cos() * 25.0,
                    (f * 0.91).sin() * 8.0,
                )
            })
            .collect();
        let mut g = SpatialGrid::default();
        g.rebuild(pts.iter().copied(), 5.0);
        let mut got = Vec::new();
        g.for_each_pair(5.0, |i, j, d| got.push((i, j, d)));
        got.sort_by_key(|a| (a.0, a.1));
        let mut want = Vec::new();
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                let d = (pts[i] - pts[j]).length();
                if d <= 5.0 {
                    want.push((i, j, d));
                }
            }
        }
        assert_eq!(got.len(), want.len());
        for (a, b) in got.iter().zip(&want) {
            assert_eq!((a.0, a.1), (b.0, b.1));
            assert!((a.2 - b.2).abs() < 1e-12);
        }
    }

    #[test]
    fn pairs_match_brute_force_across_the_key_wrap() {
        // The z-cell runs wrap where the 21-bit field does: around z cell 0 (z ≈ 0, common)
        // and far away; both take the cell-by-cell path.
        let mut pts = Vec::new();
        for base in [0.0, 524_287.5 * 0.5, -524_288.0 * 0.5] {
            for i in 0..60 {
                let f = i as f64;
                pts.push(DVec3::new(
                    (f * 1.1).sin(),
                    (f * 0.7).cos(),
                    base + (f * 0.3).sin(),
                ));
            }
        }
        let mut g = SpatialGrid::default();
        g.rebuild(pts.iter().copied(), 0.5);
        let mut got = Vec::new();
        g.for_each_pair(0.5, |i, j, _| got.push((i, j)));
        got.sort_unstable();
        let mut want = Vec::new();
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                if (pts[i] - pts[j]).length() <= 0.5 {
                    want.push((i, j));
                }
            }
        }
        assert_eq!(got, want);
    }

    #[test]
    fn grid_matches_brute_force() {
        let pts: Vec<DVec3> = (0..300)
            .map(|i| {
                let f = i as f64;
                DVec3::new(
                    (f * 1.37).sin() * 30.0,
                    (f * 0.71).cos() * 30.0,
                    (f * 0.13).sin() * 5.0,
                )
            })
            .collect();
        let mut g = SpatialGrid::default();
        g.rebuild(pts.iter().copied(), 4.0);
        let mut out = Vec::new();
        for p in &pts {
            g.query(*p, 3.5, &mut out);
            let want: Vec<usize> = (0..pts.len())
                .filter(|j| (pts[*j] - *p).length() <= 3.5)
                .collect();
            assert_eq!(out, want);
        }
    }
}
