//! Faults and disturbances as plain data and pure functions: the resolved fault list, the wind
//! model, and the seeded hashes that make lossy links and turbulence deterministic whatever
//! the thread count (every random draw is a function of seed, tick and ids, not of order).

use glam::DVec3;

/// A fault with its time resolved to a base tick.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// Motors off; the vehicle falls and leaves the swarm.
    VehicleLoss {
        /// Base tick.
        tick: u64,
        /// Vehicle id.
        vehicle: u32,
    },
    /// One rotor's Ω_max scaled by `fraction`.
    MotorFailure {
        /// Base tick.
        tick: u64,
        /// Vehicle id.
        vehicle: u32,
        /// Rotor index 0..3.
        rotor: usize,
        /// Remaining fraction.
        fraction: f64,
    },
    /// Lossy plan exchange from `tick` on.
    Comm {
        /// Base tick.
        tick: u64,
        /// Conditions.
        link: LinkModel,
    },
    /// Wind from `tick` on.
    Wind {
        /// Base tick.
        tick: u64,
        /// The wind.
        wind: Wind,
    },
    /// Planner QPs fail on `[tick, until)`.
    SolverFailure {
        /// First failing tick.
        tick: u64,
        /// First tick that solves again.
        until: u64,
        /// One vehicle, or all.
        vehicle: Option<u32>,
    },
}

impl Fault {
    /// The tick the fault starts on.
    pub fn tick(&self) -> u64 {
        match self {
            Fault::VehicleLoss { tick, .. }
            | Fault::MotorFailure { tick, .. }
            | Fault::Comm { tick, .. }
            | Fault::Wind { tick, .. }
            | Fault::SolverFailure { tick, .. } => *tick,
        }
    }
}

/// Plan-exchange conditions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkModel {
    /// Planner ticks of delay.
    pub delay_ticks: u32,
    /// Drop probability per link and planner tick.
    pub drop_probability: f64,
    /// Range limit \[m\].
    pub range_m: f64,
}

impl Default for LinkModel {
    fn default() -> Self {
        Self {
            delay_ticks: 0,
            drop_probability: 0.0,
            range_m: f64::INFINITY,
        }
    }
}

/// Drag coefficient turning relative air velocity into acceleration [1/s].
pub const WIND_DRAG_PER_S: f64 = 0.3;

/// One wind field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wind {
    /// Mean wind [m/s].
    pub velocity_mps: DVec3,
    /// Gust amplitude along the mean wind [m/s].
    pub gust_mps: f64,
    /// Gust period \[s\].
    pub gust_period_s: f64,
    /// Turbulence σ per axis [m/s].
    pub turbulence_mps: f64,
    /// Turbulence correlation time \[s\].
    pub turbulence_time_s: f64,
    /// Active region (min, max), or everywhere.
    pub region: Option<(DVec3, DVec3)>,
}

impl Wind {
    /// Whether `p` is inside the wind's region.
    pub fn covers(&self, p: DVec3) -> bool {
        self.region
            .is_none_or(|(lo, hi)| p.cmpge(lo).all() && p.cmple(hi).all())
    }

    /// Mean plus gust at time `t` since the wind began \[s\]: a "1 − cos" gust every period.
    pub fn mean_and_gust(&self, t: f64) -> DVec3 {
        let dir = self.velocity_mps.normalize_or(DVec3::X);
        let phase = std::f64::consts::TAU * t / self.gust_period_s.max(1e-6);
        self.velocity_mps + dir * (0.5 * self.gust_mps * (1.0 - phase.cos()))
    }

    /// Advances a vehicle's turbulence state one step `dt` (first-order Gauss-Markov, the
    /// Dryden-like low-pass of white noise) with the standard normals `n`.
    pub fn turbulence_step(&self, state: DVec3, n: DVec3, dt: f64) -> DVec3 {
        let tau = self.turbulence_time_s.max(1e-6);
        let a = (-dt / tau).exp();
        state * a + n * (self.turbulence_mps * (1.0 - a * a).sqrt())
    }
}

/// Acceleration the air applies to a vehicle moving at `v` in wind `w`.
pub fn wind_acceleration(w: DVec3, v: DVec3) -> DVec3 {
    (w - v) * WIND_DRAG_PER_S
}

/// A 64-bit mix of the inputs (SplitMix64 finaliser).
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform draw in [0, 1) that depends only on its arguments.
pub fn uniform(seed: u64, a: u64, b: u64, c: u64) -> f64 {
    let h = mix(mix(mix(seed ^ 0xA5A5_5A5A) ^ a) ^ b.rotate_left(21) ^ c.rotate_left(42));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Three standard normal draws that depend only on their arguments (Box-Muller).
pub fn normals(seed: u64, vehicle: u64, tick: u64) -> DVec3 {
    let g = |k: u64| {
        let u1 = uniform(seed, vehicle, tick, 2 * k).max(1e-300);
        let u2 = uniform(seed, vehicle, tick, 2 * k + 1);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    DVec3::new(g(0), g(1), g(2))
}

/// Whether the plan `sender` published on planner tick `k` is lost on its way to `receiver`.
pub fn dropped(seed: u64, k: u64, sender: u32, receiver: u32, p: f64) -> bool {
    p > 0.0 && uniform(seed, k, sender as u64, receiver as u64 | (1 << 40)) < p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_reproducible_and_have_the_right_moments() {
        assert_eq!(uniform(1, 2, 3, 4), uniform(1, 2, 3, 4));
        assert_ne!(uniform(1, 2, 3, 4), uniform(1, 2, 3, 5));
        let n = 20_000;
        let (mut m, mut v) = (0.0, 0.0);
        for t in 0..n {
            let x = normals(7, 3, t).x;
            m += x;
            v += x * x;
        }
        let (m, v) = (m / n as f64, v / n as f64);
        assert!(
            m.abs() < 0.03 && (v - 1.0).abs() < 0.05,
            "mean {m}, var {v}"
        );
        let drops = (0..n).filter(|k| dropped(9, *k, 1, 2, 0.2)).count() as f64 / n as f64;
        assert!((drops - 0.2).abs() < 0.01, "{drops}");
    }

    #[test]
    fn turbulence_keeps_its_variance() {
        let w = Wind {
            velocity_mps: DVec3::X * 5.0,
            gust_mps: 2.0,
            gust_period_s: 8.0,
            turbulence_mps: 1.5,
            turbulence_time_s: 2.0,
            region: None,
        };
        let mut s = DVec3::ZERO;
        let mut var = 0.0;
        let n = 50_000;
        for t in 0..n {
            s = w.turbulence_step(s, normals(3, 0, t), 0.01);
            if t > 1000 {
                var += s.y * s.y;
            }
        }
        let sd = (var / (n - 1001) as f64).sqrt();
        assert!((sd - 1.5).abs() < 0.25, "σ {sd}");
        assert!((w.mean_and_gust(4.0) - DVec3::X * 7.0).length() < 1e-9);
        assert!((w.mean_and_gust(0.0) - DVec3::X * 5.0).length() < 1e-9);
    }
}
