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

fn cell_of(p: DVec3, cell: f64) -> [i64; 3] {
    let c = p / cell;
    [c.x.floor() as i64, c.y.floor() as i64, c.z.floor() as i64]
}

fn key(c: [i64; 3]) -> u64 {
    // 21 bits per axis, wrapping: collisions only cost extra distance checks.
    let m = (1u64 << 21) - 1;
    ((c[0] as u64 & m) << 42) | ((c[1] as u64 & m) << 21) | (c[2] as u64 & m)
}

impl SpatialGrid {
    /// Rebuilds the grid over `points` with cells of `cell_m` (reusing its buffers).
    pub fn rebuild(&mut self, points: impl Iterator<Item = DVec3>, cell_m: f64) {
        self.cell_m = cell_m.max(1e-6);
        self.points.clear();
        self.points.extend(points);
        self.keyed.clear();
        let cell = self.cell_m;
        self.keyed.extend(self.points.iter().enumerate().map(|(i, p)| (key(cell_of(*p, cell)), i as u32)));
        self.keyed.sort_unstable();
    }

    /// The indexed points.
    pub fn points(&self) -> &[DVec3] {
        &self.points
    }

    /// Indices of the points within `radius` of `at` (radius ≤ cell size), ascending, into `out`.
    pub fn query(&self, at: DVec3, radius: f64, out: &mut Vec<usize>) {
        out.clear();
        if !at.is_finite() {
            return;
        }
        let c = cell_of(at, self.cell_m);
        let r2 = radius * radius;
        let mut seen_keys = [u64::MAX; 27];
        let mut n_keys = 0;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let k = key([c[0] + dx, c[1] + dy, c[2] + dz]);
                    if seen_keys[..n_keys].contains(&k) {
                        continue;
                    }
                    seen_keys[n_keys] = k;
                    n_keys += 1;
                    let start = self.keyed.partition_point(|e| e.0 < k);
                    for e in self.keyed[start..].iter().take_while(|e| e.0 == k) {
                        let i = e.1 as usize;
                        if (self.points[i] - at).length_squared() <= r2 {
                            out.push(i);
                        }
                    }
                }
            }
        }
        out.sort_unstable();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_matches_brute_force() {
        let pts: Vec<DVec3> = (0..300)
            .map(|i| {
                let f = i as f64;
                DVec3::new((f * 1.37).sin() * 30.0, (f * 0.71).cos() * 30.0, (f * 0.13).sin() * 5.0)
            })
            .collect();
        let mut g = SpatialGrid::default();
        g.rebuild(pts.iter().copied(), 4.0);
        let mut out = Vec::new();
        for p in &pts {
            g.query(*p, 3.5, &mut out);
            let want: Vec<usize> = (0..pts.len()).filter(|j| (pts[*j] - *p).length() <= 3.5).collect();
            assert_eq!(out, want);
        }
    }
}
