//! Lists with a skin (Verlet lists): candidates within `range + skin` are found on a grid
//! once, then reused until some point has moved half the skin or more from where the lists
//! were built; filtered by the exact range they give what a fresh grid search gives on every
//! call, for a fraction of the searches. [`ObstacleSkin`]: each point's obstacles (the same
//! lists in the same order; obstacles do not move). [`PairSkin`]: the pairs of points (the
//! same pairs with the same distances, in the order of the last build).

use glam::DVec3;

use crate::mpc::planner::SphereObstacle;
use crate::spatial::SpatialGrid;

/// Extra reach of the cached lists \[m\]: they stay valid while every point is within half of
/// it from where they were built.
pub const SKIN_M: f64 = 2.0;

/// Cached per-point obstacle candidates (CSR) and what they were built for.
#[derive(Debug, Clone, Default)]
pub struct ObstacleSkin {
    grid: Option<SpatialGrid>,
    /// Ids of the points the lists belong to (any change rebuilds them).
    ids: Vec<u32>,
    /// Each point's position when its list was built.
    built_at: Vec<DVec3>,
    offsets: Vec<u32>,
    candidates: Vec<u32>,
    /// Times the lists were rebuilt (for tests and profiles).
    pub rebuilds: u64,
}

fn clearance(p: DVec3, o: &SphereObstacle) -> f64 {
    (p - o.center).length() - o.radius
}

/// Whether some point is `limit` or more from where it was (or is not finite).
fn moved(built_at: &[DVec3], points: &[DVec3], limit: f64) -> bool {
    built_at
        .iter()
        .zip(points)
        .any(|(a, p)| !((*p - *a).length() < limit))
}

impl ObstacleSkin {
    /// Writes into `offsets` / `out` (CSR, one list per point, ascending obstacle index) the
    /// obstacles whose surface is closer than `range` to each point: exactly
    /// `clearance < range`, as a search of every obstacle would give.
    pub fn near(
        &mut self,
        obstacles: &[SphereObstacle],
        ids: &[u32],
        points: &[DVec3],
        range: f64,
        (offsets, out): (&mut Vec<u32>, &mut Vec<u32>),
    ) {
        if self.stale(ids, points) {
            self.rebuild(obstacles, ids, points, range);
        }
        out.clear();
        offsets.clear();
        offsets.push(0);
        for (k, p) in points.iter().enumerate() {
            let list = &self.candidates[self.offsets[k] as usize..self.offsets[k + 1] as usize];
            out.extend(
                list.iter()
                    .copied()
                    .filter(|&o| clearance(*p, &obstacles[o as usize]) < range),
            );
            offsets.push(out.len() as u32);
        }
    }

    /// Whether the lists are for other points, or a point moved half the skin or more (or is
    /// not finite) since they were built.
    fn stale(&self, ids: &[u32], points: &[DVec3]) -> bool {
        self.ids != ids || moved(&self.built_at, points, 0.5 * SKIN_M)
    }

    fn rebuild(&mut self, obstacles: &[SphereObstacle], ids: &[u32], points: &[DVec3], range: f64) {
        let max_r = obstacles.iter().map(|o| o.radius).fold(0.0, f64::max);
        let reach = max_r + range + SKIN_M;
        let grid = self.grid.get_or_insert_with(|| {
            let mut g = SpatialGrid::default();
            g.rebuild(obstacles.iter().map(|o| o.center), reach);
            g
        });
        self.ids.clear();
        self.ids.extend_from_slice(ids);
        self.built_at.clear();
        self.built_at.extend_from_slice(points);
        self.candidates.clear();
        self.offsets.clear();
        self.offsets.push(0);
        let mut near = Vec::new();
        for p in points {
            grid.query(*p, reach, &mut near);
            self.candidates.extend(
                near.iter()
                    .filter(|&&o| clearance(*p, &obstacles[o]) < range + SKIN_M)
                    .map(|&o| o as u32),
            );
            self.offsets.push(self.candidates.len() as u32);
        }
        self.rebuilds += 1;
    }
}

/// Extra reach of the cached pair lists \[m\]. Pairs are many more than obstacles near a
/// vehicle, so the skin is thinner: the lists hold the pairs within range + 1 m and are
/// rebuilt once some point has moved 0.5 m.
pub const PAIR_SKIN_M: f64 = 1.0;

/// Cached pairs of points within `range + PAIR_SKIN_M` and what they were built for.
#[derive(Debug, Clone, Default)]
pub struct PairSkin {
    grid: SpatialGrid,
    /// Ids of the points the pairs belong to (any change rebuilds them), and the range.
    ids: Vec<u32>,
    range: f64,
    /// Each point's position when the pairs were built.
    built_at: Vec<DVec3>,
    pairs: Vec<(u32, u32)>,
    /// Times the pairs were rebuilt (for tests and profiles).
    pub rebuilds: u64,
}

impl PairSkin {
    /// Calls `f(i, j, d)` (i < j, indices into `points`) for every pair with d ≤ `range`:
    /// exactly the pairs and distances `SpatialGrid::for_each_pair(range)` gives over
    /// `points` (d from the same difference of the two points), in the order of the last
    /// build. A pair now within range was within range + skin at the build, as neither point
    /// has moved half the skin since.
    pub fn for_each_pair(
        &mut self,
        ids: &[u32],
        points: &[DVec3],
        range: f64,
        mut f: impl FnMut(usize, usize, f64),
    ) {
        if self.stale(ids, points, range) {
            self.rebuild(ids, points, range);
        }
        let r2 = range * range;
        for &(a, b) in &self.pairs {
            let (a, b) = (a as usize, b as usize);
            let d2 = (points[a] - points[b]).length_squared();
            if d2 <= r2 {
                f(a, b, d2.sqrt());
            }
        }
    }

    /// Whether the pairs are for other points or another range, or a point moved half the
    /// skin or more (or is not finite) since they were built.
    fn stale(&self, ids: &[u32], points: &[DVec3], range: f64) -> bool {
        self.range != range || self.ids != ids || moved(&self.built_at, points, 0.5 * PAIR_SKIN_M)
    }

    fn rebuild(&mut self, ids: &[u32], points: &[DVec3], range: f64) {
        let reach = range + PAIR_SKIN_M;
        self.grid.rebuild(points.iter().copied(), reach);
        self.pairs.clear();
        let pairs = &mut self.pairs;
        self.grid
            .for_each_pair(reach, |a, b, _| pairs.push((a as u32, b as u32)));
        self.ids.clear();
        self.ids.extend_from_slice(ids);
        self.range = range;
        self.built_at.clear();
        self.built_at.extend_from_slice(points);
        self.rebuilds += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(obstacles: &[SphereObstacle], p: DVec3, range: f64) -> Vec<u32> {
        (0..obstacles.len() as u32)
            .filter(|&o| clearance(p, &obstacles[o as usize]) < range)
            .collect()
    }

    #[test]
    fn lists_equal_a_full_search_while_points_move() {
        let obstacles: Vec<SphereObstacle> = (0..40)
            .map(|i| SphereObstacle {
                center: DVec3::new((i % 8) as f64 * 7.0, (i / 8) as f64 * 6.0, 3.0),
                radius: 0.5 + (i % 3) as f64,
            })
            .collect();
        let ids: Vec<u32> = (0..30).collect();
        let mut points: Vec<DVec3> = ids
            .iter()
            .map(|&i| DVec3::new(i as f64 * 1.7, (i % 5) as f64 * 4.0, 2.0 + (i % 3) as f64))
            .collect();
        let mut skin = ObstacleSkin::default();
        let (mut offsets, mut out) = (Vec::new(), Vec::new());
        for step in 0..400 {
            for (k, p) in points.iter_mut().enumerate() {
                let w = 0.01 * (k as f64 + 1.0);
                *p += DVec3::new(0.11, 0.05 * (step as f64 * w).sin(), 0.0);
            }
            skin.near(&obstacles, &ids, &points, 6.0, (&mut offsets, &mut out));
            for (k, p) in points.iter().enumerate() {
                let got = &out[offsets[k] as usize..offsets[k + 1] as usize];
                assert_eq!(
                    got,
                    brute(&obstacles, *p, 6.0).as_slice(),
                    "step {step} point {k}"
                );
            }
        }
        assert!(
            skin.rebuilds > 1 && skin.rebuilds < 100,
            "{} rebuilds",
            skin.rebuilds
        );
    }

    #[test]
    fn a_changed_swarm_or_a_non_finite_point_rebuilds() {
        let obstacles = vec![SphereObstacle {
            center: DVec3::ZERO,
            radius: 1.0,
        }];
        let mut skin = ObstacleSkin::default();
        let (mut offsets, mut out) = (Vec::new(), Vec::new());
        let pts = [DVec3::X * 3.0, DVec3::Y * 30.0];
        skin.near(&obstacles, &[0, 1], &pts, 6.0, (&mut offsets, &mut out));
        assert_eq!((offsets.clone(), out.clone()), (vec![0, 1, 1], vec![0]));
        skin.near(&obstacles, &[1], &pts[1..], 6.0, (&mut offsets, &mut out));
        assert_eq!((offsets.clone(), out.clone()), (vec![0, 0], vec![]));
        let nan = [DVec3::NAN];
        skin.near(&obstacles, &[1], &nan, 6.0, (&mut offsets, &mut out));
        assert_eq!((offsets, out), (vec![0, 0], vec![]));
        assert_eq!(skin.rebuilds, 3);
    }

    #[test]
    fn pairs_equal_a_fresh_grid_while_points_move() {
        // The same pairs with the same distances (as sets: the order is the last build's).
        let ids: Vec<u32> = (0..120).collect();
        let mut points: Vec<DVec3> = ids
            .iter()
            .map(|&i| DVec3::new((i % 10) as f64 * 2.5, (i / 10) as f64 * 2.0, (i % 3) as f64))
            .collect();
        let mut skin = PairSkin::default();
        for step in 0..300 {
            for (k, p) in points.iter_mut().enumerate() {
                let w = 0.02 * (k as f64 + 1.0);
                *p += DVec3::new(0.03 * (step as f64 * w).cos(), 0.02, 0.01 * (k % 2) as f64);
            }
            let mut got = Vec::new();
            skin.for_each_pair(&ids, &points, 6.0, |i, j, d| got.push((i, j, d.to_bits())));
            let mut grid = SpatialGrid::default();
            grid.rebuild(points.iter().copied(), 6.0);
            let mut want = Vec::new();
            grid.for_each_pair(6.0, |i, j, d| want.push((i, j, d.to_bits())));
            got.sort_unstable();
            want.sort_unstable();
            assert_eq!(got, want, "step {step}");
        }
        assert!(
            skin.rebuilds > 1 && skin.rebuilds < 100,
            "{} rebuilds",
            skin.rebuilds
        );
        // Another swarm, another range, a non-finite point: rebuilt.
        let before = skin.rebuilds;
        skin.for_each_pair(&ids[1..], &points[1..], 6.0, |_, _, _| {});
        skin.for_each_pair(&ids[1..], &points[1..], 5.0, |_, _, _| {});
        points[7] = DVec3::NAN;
        let mut got = Vec::new();
        skin.for_each_pair(&ids, &points, 5.0, |i, j, _| got.push((i, j)));
        assert!(got.iter().all(|&(i, j)| i != 7 && j != 7));
        assert_eq!(skin.rebuilds, before + 3);
    }
}
