//! Formation shapes generated from `shape = { kind, count, spacing_m }`: slot offsets relative
//! to the leader (slot 0 at the origin), laid out in the frame of the travel direction.

use glam::DVec3;

use super::schema::ShapeKind;

/// Slot offsets for `count` vehicles, `spacing` apart, with `heading` the horizontal travel
/// direction (unit) and the lateral axis ẑ × heading.
pub fn shape_offsets(kind: ShapeKind, count: usize, spacing: f64, heading: DVec3) -> Vec<DVec3> {
    let h = heading;
    let s = DVec3::Z.cross(h);
    let (c30, s30) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let side = |k: usize| if k % 2 == 1 { 1.0 } else { -1.0 };
    let mut out: Vec<DVec3> = match kind {
        ShapeKind::Line => (0..count)
            .map(|i| s * (spacing * i.div_ceil(2) as f64 * side(i)))
            .collect(),
        ShapeKind::V => (0..count)
            .map(|i| {
                let k = i.div_ceil(2) as f64;
                -h * (spacing * k * c30) + s * (spacing * k * s30 * side(i))
            })
            .collect(),
        ShapeKind::Triangle => {
            let mut v = Vec::with_capacity(count);
            let mut row = 0usize;
            while v.len() < count {
                for j in 0..=row {
                    if v.len() == count {
                        break;
                    }
                    let lateral = (j as f64 - row as f64 / 2.0) * spacing;
                    v.push(-h * (row as f64 * spacing * c30) + s * lateral);
                }
                row += 1;
            }
            v
        }
        ShapeKind::Grid => {
            let cols = (count as f64).sqrt().ceil().max(1.0) as usize;
            (0..count)
                .map(|i| {
                    let (r, c) = (i / cols, i % cols);
                    -h * (r as f64 * spacing)
                        + s * ((c as f64 - (cols as f64 - 1.0) / 2.0) * spacing)
                })
                .collect()
        }
        ShapeKind::Ring => {
            if count == 1 {
                vec![DVec3::ZERO]
            } else {
                let radius = spacing / (2.0 * (std::f64::consts::PI / count as f64).sin());
                (0..count)
                    .map(|i| {
                        let a = std::f64::consts::TAU * i as f64 / count as f64;
                        (h * a.cos() + s * a.sin()) * radius
                    })
                    .collect()
            }
        }
    };
    let leader = out.first().copied().unwrap_or(DVec3::ZERO);
    for o in &mut out {
        *o -= leader;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_of_three_is_the_papers() {
        let h = DVec3::new(1.0, 1.0, 0.0).normalize();
        let o = shape_offsets(ShapeKind::Triangle, 3, 3.0, h);
        // Follower slots are leader − D_j with D_1 = (0.7765, 2.8978, 0), D_2 = (2.8978, 0.7765, 0).
        let d: Vec<DVec3> = o.iter().map(|x| -*x).collect();
        assert!(d[0].length() < 1e-12);
        let want = [
            DVec3::new(0.7765, 2.8978, 0.0),
            DVec3::new(2.8978, 0.7765, 0.0),
        ];
        for w in want {
            assert!(d.iter().any(|x| (*x - w).length() < 1e-3), "{d:?}");
        }
    }

    #[test]
    fn shapes_have_count_slots_spaced_apart() {
        for kind in [
            ShapeKind::Triangle,
            ShapeKind::Line,
            ShapeKind::V,
            ShapeKind::Grid,
            ShapeKind::Ring,
        ] {
            let o = shape_offsets(kind, 12, 2.5, DVec3::X);
            assert_eq!(o.len(), 12);
            assert_eq!(o[0], DVec3::ZERO);
            for i in 0..12 {
                for j in i + 1..12 {
                    assert!((o[i] - o[j]).length() > 2.5 - 1e-9, "{kind:?} {i} {j}");
                }
            }
        }
    }
}
