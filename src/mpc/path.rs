//! The leader's reference path (spec §4.2): a polyline through the waypoints, flown with a
//! quadratic speed ramp up to the cruise speed, then at cruise speed to the end.

use glam::DVec3;

/// A reference trajectory along a polyline.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferencePath {
    points: Vec<DVec3>,
    /// Arc length at each point \[m\].
    cumulative: Vec<f64>,
    /// Cruise speed V [m/s].
    pub cruise_speed_mps: f64,
    /// Ramp time T_r \[s\].
    pub ramp_s: f64,
}

/// One sample of the reference: position, velocity, acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PathSample {
    /// Position \[m\].
    pub position: DVec3,
    /// Velocity [m/s].
    pub velocity: DVec3,
    /// Acceleration [m/s²].
    pub acceleration: DVec3,
}

impl ReferencePath {
    /// A path from `start` through `waypoints`.
    pub fn new(start: DVec3, waypoints: &[DVec3], cruise_speed_mps: f64, ramp_s: f64) -> Self {
        let mut points = vec![start];
        points.extend_from_slice(waypoints);
        let mut cumulative = vec![0.0];
        for w in points.windows(2) {
            let last = *cumulative.last().expect("non-empty");
            cumulative.push(last + (w[1] - w[0]).length());
        }
        Self {
            points,
            cumulative,
            cruise_speed_mps,
            ramp_s,
        }
    }

    /// The same path moved by `delta` (every point).
    pub fn shifted(&self, delta: DVec3) -> Self {
        let mut p = self.clone();
        for q in &mut p.points {
            *q += delta;
        }
        p
    }

    /// Total length \[m\].
    pub fn length_m(&self) -> f64 {
        *self.cumulative.last().expect("non-empty")
    }

    /// The start and the waypoints, in order \[m\].
    pub fn points(&self) -> &[DVec3] {
        &self.points
    }

    /// Final point.
    pub fn goal(&self) -> DVec3 {
        *self.points.last().expect("non-empty")
    }

    /// Time at which the reference reaches the goal \[s\].
    pub fn arrival_time_s(&self) -> f64 {
        let (v, tr) = (self.cruise_speed_mps, self.ramp_s);
        let ramp_len = 0.5 * v * tr;
        if self.length_m() <= ramp_len {
            (2.0 * self.length_m() * tr / v).sqrt()
        } else {
            self.length_m() / v + 0.5 * tr
        }
    }

    /// Arc length, speed and tangential acceleration at time t.
    fn progress(&self, t: f64) -> (f64, f64, f64) {
        let (v, tr) = (self.cruise_speed_mps, self.ramp_s);
        let t = t.max(0.0);
        let (s, ds, dds) = if t < tr {
            (v * t * t / (2.0 * tr), v * t / tr, v / tr)
        } else {
            (v * (t - 0.5 * tr), v, 0.0)
        };
        if s >= self.length_m() {
            (self.length_m(), 0.0, 0.0)
        } else {
            (s, ds, dds)
        }
    }

    /// The reference at time t \[s\].
    pub fn sample(&self, t: f64) -> PathSample {
        let (s, ds, dds) = self.progress(t);
        let seg = self
            .cumulative
            .partition_point(|c| *c <= s)
            .clamp(1, self.points.len().max(2) - 1);
        if self.points.len() < 2 {
            return PathSample {
                position: self.points[0],
                ..Default::default()
            };
        }
        let (a, b) = (self.points[seg - 1], self.points[seg]);
        let len = self.cumulative[seg] - self.cumulative[seg - 1];
        let dir = if len > 0.0 {
            (b - a) / len
        } else {
            DVec3::ZERO
        };
        PathSample {
            position: a + dir * (s - self.cumulative[seg - 1]).min(len),
            velocity: dir * ds,
            acceleration: dir * dds,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_reference_arrives_at_58_1_s() {
        let p = ReferencePath::new(
            DVec3::new(0.0, 0.0, 1.5),
            &[DVec3::new(40.0, 40.0, 3.5)],
            1.0,
            3.0,
        );
        assert!((p.length_m() - 56.604).abs() < 1e-3);
        assert!((p.arrival_time_s() - 58.104).abs() < 1e-3);
        let end = p.sample(80.0);
        assert!((end.position - DVec3::new(40.0, 40.0, 3.5)).length() < 1e-9);
        assert_eq!(end.velocity, DVec3::ZERO);
        let mid = p.sample(1.5);
        assert!((mid.velocity.length() - 0.5).abs() < 1e-12);
        assert!(((mid.position - DVec3::new(0.0, 0.0, 1.5)).length() - 0.375).abs() < 1e-12);
    }

    #[test]
    fn polyline_turns_at_waypoints() {
        let p = ReferencePath::new(
            DVec3::ZERO,
            &[DVec3::X * 10.0, DVec3::new(10.0, 10.0, 0.0)],
            1.0,
            0.0,
        );
        let s = p.sample(15.0);
        assert!((s.position - DVec3::new(10.0, 5.0, 0.0)).length() < 1e-9);
        assert!((s.velocity - DVec3::Y).length() < 1e-9);
    }
}
