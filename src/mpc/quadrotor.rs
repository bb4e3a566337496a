//! The nonlinear 12-state quadrotor of Bouabdallah & Siegwart (spec §1), in ENU with z up.
//!
//! Pure functions on plain data: the plant derivative, the rotor-speed map and its clamped
//! inverse, and one RK4 step with the inputs held (zero-order hold).

use std::f64::consts::FRAC_PI_2;

use glam::DVec3;

/// Standard gravity [m/s²].
pub const GRAVITY: f64 = 9.81;

/// Physical parameters of one airframe (spec §1.3). Defaults are the OS4 set of the spec.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Airframe {
    /// Mass m \[kg\]. Default 0.74.
    pub mass_kg: f64,
    /// Arm length l \[m\]. Default 0.21.
    pub arm_m: f64,
    /// Principal inertias (Ixx, Iyy, Izz) [kg·m²]. Default (0.004, 0.004, 0.0084).
    pub inertia_kgm2: DVec3,
    /// Thrust factor b [N·s²]. Default 3.13e-5.
    pub thrust_coeff: f64,
    /// Drag factor d [N·m·s²]. Default 7.5e-7.
    pub drag_coeff: f64,
    /// Rotor inertia Jr [kg·m²]. Default 6e-5.
    pub rotor_inertia_kgm2: f64,
    /// Lowest rotor speed [rad/s]. Default 0.
    pub rotor_speed_min_radps: f64,
    /// Highest rotor speed [rad/s]. Default 340.
    pub rotor_speed_max_radps: f64,
}

impl Default for Airframe {
    fn default() -> Self {
        Self {
            mass_kg: 0.74,
            arm_m: 0.21,
            inertia_kgm2: DVec3::new(0.004, 0.004, 0.0084),
            thrust_coeff: 3.13e-5,
            drag_coeff: 7.5e-7,
            rotor_inertia_kgm2: 6e-5,
            rotor_speed_min_radps: 0.0,
            rotor_speed_max_radps: 340.0,
        }
    }
}

impl Airframe {
    /// Largest total thrust 4 b Ω_max² \[N\].
    pub fn max_thrust_n(&self) -> f64 {
        4.0 * self.thrust_coeff * self.rotor_speed_max_radps.powi(2)
    }

    /// Rotor speed at hover, sqrt(m g / 4b) [rad/s].
    pub fn hover_rotor_speed_radps(&self) -> f64 {
        (self.mass_kg * GRAVITY / (4.0 * self.thrust_coeff)).sqrt()
    }
}

/// The plant state. The spec orders it `[φ, φ̇, θ, θ̇, ψ, ψ̇, z, ż, x, ẋ, y, ẏ]`; here it is
/// grouped by meaning. Euler-angle rates double as body rates (the model's simplification).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QuadState {
    /// Position (x, y, z) \[m\], ENU.
    pub position: DVec3,
    /// Velocity [m/s].
    pub velocity: DVec3,
    /// Euler angles (φ roll, θ pitch, ψ yaw) \[rad\], ZYX.
    pub attitude: DVec3,
    /// Euler-angle rates (φ̇, θ̇, ψ̇) [rad/s].
    pub rates: DVec3,
}

impl QuadState {
    /// A vehicle at rest at `position`.
    pub fn at_rest(position: DVec3) -> Self {
        Self {
            position,
            ..Self::default()
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position.is_finite()
            && self.velocity.is_finite()
            && self.attitude.is_finite()
            && self.rates.is_finite()
    }

    /// Orientation quaternion of the ZYX Euler angles.
    pub fn orientation(&self) -> glam::DQuat {
        glam::DQuat::from_euler(
            glam::EulerRot::ZYX,
            self.attitude.z,
            self.attitude.y,
            self.attitude.x,
        )
    }

    /// Tilt angle of the thrust axis from vertical \[rad\].
    pub fn tilt_rad(&self) -> f64 {
        let c = self.attitude.x.cos() * self.attitude.y.cos();
        c.clamp(-1.0, 1.0).acos()
    }

    /// A bound that [`QuadState::tilt_rad`] never exceeds, without trigonometry: |φ| + |θ|
    /// (cos φ cos θ ≥ cos(|φ| + |θ|) for |φ|, |θ| ≤ π/2) plus [`TILT_ROUNDING_RAD`] for the
    /// rounding of the computed value; `None` beyond ±π/2 or for a non-finite angle.
    pub fn tilt_bound_rad(&self) -> Option<f64> {
        let (p, t) = (self.attitude.x.abs(), self.attitude.y.abs());
        (p <= FRAC_PI_2 && t <= FRAC_PI_2).then_some(p + t + TILT_ROUNDING_RAD)
    }
}

/// How far the computed tilt may exceed the exact one. acos is ill-conditioned near 1: the
/// few ulps (≤ 4e-16) by which `cos φ · cos θ` is rounded move it by up to
/// ~1.4·√(2 · 4e-16) ≈ 4e-8 rad near zero tilt (and by less elsewhere), acos itself by an ulp.
pub const TILT_ROUNDING_RAD: f64 = 1e-6;

/// The actuator vector that reaches the plant (spec §1.2): forces, torque and residual speed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Actuation {
    /// Total thrust U1 \[N\].
    pub u1_n: f64,
    /// Roll force difference U2 \[N\] (torque l·U2).
    pub u2_n: f64,
    /// Pitch force difference U3 \[N\] (torque l·U3).
    pub u3_n: f64,
    /// Yaw torque U4 [N·m].
    pub u4_nm: f64,
    /// Residual rotor speed Ωr = −Ω1 + Ω2 − Ω3 + Ω4 [rad/s].
    pub omega_r_radps: f64,
}

impl Actuation {
    /// Hover thrust with no torque.
    pub fn hover(frame: &Airframe) -> Self {
        Self {
            u1_n: frame.mass_kg * GRAVITY,
            ..Self::default()
        }
    }
}

/// Forward rotor map, eq. 2: rotor speeds [rad/s] to the actuator vector.
pub fn actuation_from_rotor_speeds(frame: &Airframe, omega: [f64; 4]) -> Actuation {
    let b = frame.thrust_coeff;
    let d = frame.drag_coeff;
    let w2 = omega.map(|w| w * w);
    Actuation {
        u1_n: b * (w2[0] + w2[1] + w2[2] + w2[3]),
        u2_n: b * (w2[3] - w2[1]),
        u3_n: b * (w2[0] - w2[2]),
        u4_nm: d * (-w2[0] + w2[1] - w2[2] + w2[3]),
        omega_r_radps: -omega[0] + omega[1] - omega[2] + omega[3],
    }
}

/// Inverse rotor map with clamping (spec §1.2): commanded U1..U4 to rotor speeds within
/// `[Ω_min, Ω_max]`. Non-finite commands give the lowest speeds, never NaN.
pub fn rotor_speeds_from_commands(
    frame: &Airframe,
    u1: f64,
    u2: f64,
    u3: f64,
    u4: f64,
) -> [f64; 4] {
    let b = frame.thrust_coeff;
    let d = frame.drag_coeff;
    let base = u1 / (4.0 * b);
    let yaw = u4 / (4.0 * d);
    let sq = [
        base + u3 / (2.0 * b) - yaw,
        base - u2 / (2.0 * b) + yaw,
        base - u3 / (2.0 * b) - yaw,
        base + u2 / (2.0 * b) + yaw,
    ];
    let (lo, hi) = (frame.rotor_speed_min_radps, frame.rotor_speed_max_radps);
    sq.map(|s| {
        if s.is_finite() {
            s.max(0.0).sqrt().clamp(lo, hi)
        } else {
            lo
        }
    })
}

/// The step's input for [`super::plant_batch`] (the one implementation of the dynamics).
fn plant_input(
    frame: &Airframe,
    s: &QuadState,
    u: &Actuation,
    dist_lin: DVec3,
    dist_ang: DVec3,
) -> super::plant_batch::PlantInput {
    let coeffs = super::plant_batch::PlantCoeffs::of(frame);
    super::plant_batch::PlantInput::new(s, u, dist_lin, dist_ang, &coeffs)
}

/// Time derivative of the state under the held actuation and an additive acceleration
/// disturbance on the translational rows (`dist_lin`) and the rotational rows (`dist_ang`).
pub fn derivative(
    frame: &Airframe,
    s: &QuadState,
    u: &Actuation,
    dist_lin: DVec3,
    dist_ang: DVec3,
) -> QuadState {
    super::plant_batch::derivative_one(&plant_input(frame, s, u, dist_lin, dist_ang))
}

/// One classic RK4 step of length `h` with the actuation and disturbances held constant.
/// The same bits as a step of a batch (`plant_batch::rk4_step_batch`).
pub fn rk4_step(
    frame: &Airframe,
    s: &QuadState,
    u: &Actuation,
    dist_lin: DVec3,
    dist_ang: DVec3,
    h: f64,
) -> QuadState {
    super::plant_batch::rk4_one(&plant_input(frame, s, u, dist_lin, dist_ang), h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tilt_never_exceeds_its_bound() {
        // Uniform in [0, 1).
        let mut r = crate::mpc::test_numbers::Lcg(11);
        let mut next = move || (r.next() + 1.0) / 2.0;
        let mut angles: Vec<f64> = (0..4000)
            .map(|_| (next() * 2.0 - 1.0) * FRAC_PI_2)
            .collect();
        // Near zero, where acos rounds worst, and at the edges.
        for k in 0..60 {
            let a = 10f64.powi(-k / 4);
            angles.extend([a, -a, a.next_up(), FRAC_PI_2 - a * 1e-3]);
        }
        angles.extend([0.0, -0.0, FRAC_PI_2, -FRAC_PI_2, f64::MIN_POSITIVE]);
        for (i, &p) in angles.iter().enumerate() {
            for &t in angles.iter().skip(i % 97).step_by(97) {
                let mut s = QuadState::at_rest(DVec3::ZERO);
                s.attitude = DVec3::new(p, t, next() * 6.0 - 3.0);
                let b = s.tilt_bound_rad().unwrap();
                assert!(s.tilt_rad() <= b, "φ {p}, θ {t}: {} > {b}", s.tilt_rad());
            }
        }
        let mut s = QuadState::at_rest(DVec3::ZERO);
        s.attitude.y = 2.0;
        assert_eq!(s.tilt_bound_rad(), None);
        s.attitude.y = f64::NAN;
        assert_eq!(s.tilt_bound_rad(), None);
    }

    #[test]
    fn hover_is_an_equilibrium() {
        let frame = Airframe::default();
        let w = frame.hover_rotor_speed_radps();
        assert!((w - 240.8).abs() < 0.05, "hover speed {w}");
        let u = actuation_from_rotor_speeds(&frame, [w; 4]);
        assert!((u.u1_n - 7.2594).abs() < 1e-3);
        let mut s = QuadState::at_rest(DVec3::new(1.0, 2.0, 3.0));
        for _ in 0..5000 {
            s = rk4_step(&frame, &s, &u, DVec3::ZERO, DVec3::ZERO, 0.002);
        }
        assert!(
            (s.position - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-9,
            "{s:?}"
        );
        assert!(s.attitude.length() < 1e-12);
    }

    #[test]
    fn rotor_map_round_trips() {
        let frame = Airframe::default();
        let omega = [230.0, 250.0, 241.0, 236.0];
        let u = actuation_from_rotor_speeds(&frame, omega);
        let back = rotor_speeds_from_commands(&frame, u.u1_n, u.u2_n, u.u3_n, u.u4_nm);
        for k in 0..4 {
            assert!((back[k] - omega[k]).abs() < 1e-9, "{back:?}");
        }
        assert!((u.omega_r_radps - (-230.0 + 250.0 - 241.0 + 236.0)).abs() < 1e-12);
    }

    #[test]
    fn rotor_map_clamps_and_never_gives_nan() {
        let frame = Airframe::default();
        let b = frame.thrust_coeff;
        // Inside the limits the map is the exact inverse of the forward map: no clamp acts.
        let hover = frame.mass_kg * GRAVITY;
        let w = rotor_speeds_from_commands(&frame, hover, 0.3, -0.2, 0.01);
        let u = actuation_from_rotor_speeds(&frame, w);
        assert!((u.u1_n - hover).abs() < 1e-9 && (u.u2_n - 0.3).abs() < 1e-9);
        assert!(
            (u.u3_n + 0.2).abs() < 1e-9 && (u.u4_nm - 0.01).abs() < 1e-9,
            "{u:?}"
        );
        // A command whose unclamped squares leave the range on both sides: rotor 4
        // (base + U2/2b) above Ω_max², rotor 2 (base − U2/2b) below zero; rotors 1 and 3 are
        // untouched. Each comes out at exactly its bound.
        let (u1, u2) = (4.0 * b * 300.0f64.powi(2), 2.0 * b * 2.0 * 300.0f64.powi(2));
        let base = u1 / (4.0 * b);
        assert!(base + u2 / (2.0 * b) > 340.0f64.powi(2) && base - u2 / (2.0 * b) < 0.0);
        let w = rotor_speeds_from_commands(&frame, u1, u2, 0.0, 0.0);
        assert_eq!(w[3], frame.rotor_speed_max_radps, "clamped high");
        assert_eq!(w[1], frame.rotor_speed_min_radps, "clamped low");
        assert!(
            (w[0] - 300.0).abs() < 1e-9 && (w[2] - 300.0).abs() < 1e-9,
            "{w:?}"
        );
        let w = rotor_speeds_from_commands(&frame, f64::NAN, 0.0, 0.0, 0.0);
        assert_eq!(w, [frame.rotor_speed_min_radps; 4]);
        assert!((frame.max_thrust_n() - 14.473).abs() < 1e-2);
    }

    #[test]
    fn free_fall_without_thrust() {
        let frame = Airframe::default();
        let mut s = QuadState::at_rest(DVec3::new(0.0, 0.0, 10.0));
        for _ in 0..500 {
            s = rk4_step(
                &frame,
                &s,
                &Actuation::default(),
                DVec3::ZERO,
                DVec3::ZERO,
                0.002,
            );
        }
        assert!((s.position.z - (10.0 - 0.5 * GRAVITY)).abs() < 1e-9);
    }

    #[test]
    fn pitch_tilts_thrust_towards_plus_x() {
        let frame = Airframe::default();
        let mut s = QuadState::at_rest(DVec3::ZERO);
        s.attitude.y = 0.1;
        let d = derivative(
            &frame,
            &s,
            &Actuation::hover(&frame),
            DVec3::ZERO,
            DVec3::ZERO,
        );
        assert!(d.velocity.x > 0.0 && d.velocity.y.abs() < 1e-12);
        s.attitude = DVec3::new(0.1, 0.0, 0.0);
        let d = derivative(
            &frame,
            &s,
            &Actuation::hover(&frame),
            DVec3::ZERO,
            DVec3::ZERO,
        );
        assert!(d.velocity.y < 0.0, "positive roll tilts thrust towards -y");
    }
}
