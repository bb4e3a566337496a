//! Near-obstacle lists with a skin (a Verlet list): each point's obstacles within
//! `range + skin` are found on a grid once, then reused until some point has moved more than
//! half the skin from where the lists were built. Filtering them by the exact range gives the
//! same lists, in the same order, as a fresh grid search on every call, for a fraction of the
//! searches (obstacles do not move).

use glam::DVec3;

use crate::mpc::planner::SphereObstacle;
use crate::spatial::SpatialGrid;

/// Extra reach of the cached lists [m]: they stay valid while every point is within half of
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
        self.ids != ids
            || self
                .built_at
                .iter()
                .zip(points)
                .any(|(a, p)| !((*p - *a).length() < 0.5 * SKIN_M))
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
}
