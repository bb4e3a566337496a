//! Series computed from the samples: leaders, formation errors, distances and clearances.
//! The same functions serve a live run and an MCAP file, so both draw the same figures.

use super::data::{FigureData, NO_SLOT};

/// Track index of each formation's leader (slot 0) per sample; `u32::MAX` where none.
pub fn leaders(d: &FigureData) -> Vec<Vec<u32>> {
    let n = d.times.len();
    let mut out = vec![vec![u32::MAX; n]; d.formation_count()];
    for (ti, v) in d.vehicles.iter().enumerate() {
        for k in 0..n {
            if let Some(row) = out
                .get_mut(v.formation[k] as usize)
                .filter(|_| v.slot[k] == 0)
            {
                row[k] = ti as u32;
            }
        }
    }
    out
}

/// ‖p − (p_leader + slot offset)‖ per follower and sample (NaN while leading or unseen), for
/// every vehicle that was a follower at some sample.
pub fn formation_errors(d: &FigureData, leaders: &[Vec<u32>]) -> Vec<(u32, Vec<f64>)> {
    let mut out = Vec::new();
    for v in &d.vehicles {
        let mut any = false;
        let e: Vec<f64> = (0..d.times.len())
            .map(|k| {
                let (f, s) = (v.formation[k], v.slot[k]);
                if s == 0 || s == NO_SLOT {
                    return f64::NAN;
                }
                let Some(&l) = leaders.get(f as usize).map(|l| &l[k]) else {
                    return f64::NAN;
                };
                if l == u32::MAX || !v.slot_offset[k].is_finite() {
                    return f64::NAN;
                }
                any = true;
                (v.position[k] - (d.vehicles[l as usize].position[k] + v.slot_offset[k])).length()
            })
            .collect();
        if any {
            out.push((v.id, e));
        }
    }
    out
}

/// Distance of every pair per sample, labelled "i–j" (use for a few vehicles only).
pub fn pair_distances(d: &FigureData) -> Vec<(String, Vec<f64>)> {
    let mut out = Vec::new();
    for (a, va) in d.vehicles.iter().enumerate() {
        for vb in &d.vehicles[a + 1..] {
            let series = va
                .position
                .iter()
                .zip(&vb.position)
                .map(|(p, q)| (*p - *q).length())
                .collect();
            out.push((format!("{}–{}", va.id, vb.id), series));
        }
    }
    out
}

/// Each vehicle's distance to its nearest neighbour per sample (a sweep along x, so it
/// stays cheap for large swarms).
pub fn nearest_distances(d: &FigureData) -> Vec<Vec<f64>> {
    let n = d.times.len();
    let mut out = vec![vec![f64::NAN; n]; d.vehicles.len()];
    let mut order: Vec<(f64, usize)> = Vec::with_capacity(d.vehicles.len());
    for k in 0..n {
        order.clear();
        order.extend(
            d.vehicles
                .iter()
                .enumerate()
                .filter(|(_, v)| v.position[k].is_finite())
                .map(|(i, v)| (v.position[k].x, i)),
        );
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (r, &(x, i)) in order.iter().enumerate() {
            let p = d.vehicles[i].position[k];
            let mut best = f64::INFINITY;
            for &(xj, j) in order[r + 1..].iter() {
                if xj - x >= best {
                    break;
                }
                best = best.min((d.vehicles[j].position[k] - p).length());
            }
            for &(xj, j) in order[..r].iter().rev() {
                if x - xj >= best {
                    break;
                }
                best = best.min((d.vehicles[j].position[k] - p).length());
            }
            if best.is_finite() {
                out[i][k] = best;
            }
        }
    }
    out
}

/// Each vehicle's distance to the nearest obstacle surface per sample.
pub fn clearances(d: &FigureData) -> Vec<Vec<f64>> {
    d.vehicles
        .iter()
        .map(|v| {
            v.position
                .iter()
                .map(|p| {
                    d.context
                        .obstacles
                        .iter()
                        .map(|o| (*p - o.center_m).length() - o.radius_m)
                        .fold(f64::NAN, f64::min)
                })
                .collect()
        })
        .collect()
}

/// The minimum over several series per sample, ignoring NaN.
pub fn pointwise_min(series: &[Vec<f64>], n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| series.iter().map(|s| s[k]).fold(f64::NAN, f64::min))
        .collect()
}

/// The maximum over several series per sample, ignoring NaN.
pub fn pointwise_max(series: &[&[f64]], n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| series.iter().map(|s| s[k]).fold(f64::NAN, f64::max))
        .collect()
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;
    use crate::figures::data::VehicleSample;
    use crate::recording::{FormationInfo, RunContext};

    fn data(points: &[[DVec3; 3]]) -> FigureData {
        let ctx = RunContext {
            name: "t".into(),
            obstacles: vec![],
            obstacle_min_m: 2.0,
            obstacle_danger_m: 4.0,
            vehicle_min_m: 0.5,
            vehicle_danger_m: 1.25,
            formations: vec![FormationInfo {
                offsets_m: vec![DVec3::ZERO, DVec3::new(-1.0, 0.0, 0.0), DVec3::Y],
                path_m: vec![DVec3::ZERO],
            }],
        };
        let mut d = FigureData::new(ctx);
        for (k, ps) in points.iter().enumerate() {
            d.begin_sample(k as f64);
            for (i, p) in ps.iter().enumerate() {
                d.push_vehicle(VehicleSample {
                    id: i as u32,
                    formation: 0,
                    slot: i as u32,
                    slot_offset: [DVec3::ZERO, DVec3::new(-1.0, 0.0, 0.0), DVec3::Y][i],
                    position: *p,
                    attitude: DVec3::ZERO,
                });
            }
        }
        d.finish();
        d
    }

    #[test]
    fn nearest_matches_brute_force() {
        let mut pts = Vec::new();
        for k in 0..20 {
            let f = k as f64;
            pts.push([
                DVec3::new(f.sin() * 3.0, 0.0, 1.0),
                DVec3::new(0.5, f.cos(), 1.0),
                DVec3::new(-0.2 * f, 1.0, 2.0),
            ]);
        }
        let d = data(&pts);
        let near = nearest_distances(&d);
        for (k, ps) in pts.iter().enumerate() {
            for i in 0..3 {
                let brute = (0..3)
                    .filter(|&j| j != i)
                    .map(|j| (ps[i] - ps[j]).length())
                    .fold(f64::INFINITY, f64::min);
                assert!((near[i][k] - brute).abs() < 1e-12, "sample {k} vehicle {i}");
            }
        }
    }

    #[test]
    fn formation_error_is_offset_from_leader() {
        let d = data(&[[
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(0.0, 1.0, 1.0),
            DVec3::new(1.0, 2.0, 4.0),
        ]]);
        let l = leaders(&d);
        assert_eq!(l[0][0], 0);
        let e = formation_errors(&d, &l);
        assert_eq!(e.len(), 2);
        assert_eq!(e[0].1[0], 0.0);
        assert_eq!(e[1].1[0], 3.0);
        let pairs = pair_distances(&d);
        assert_eq!(pairs.len(), 3);
        assert_eq!(pairs[0].0, "0–1");
        assert_eq!(pairs[0].1[0], 1.0);
    }
}
