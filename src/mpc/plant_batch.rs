//! The plant's RK4 step written once over [`Lane`]: one vehicle at a time on `f64` (what
//! [`super::quadrotor::rk4_step`] runs), or four at a time on [`super::lanes::F64x4`] on
//! x86-64 CPUs with AVX2, structure of arrays. The operations are the same in the same order
//! and there is no fused multiply-add, so a vehicle's next state is bit for bit the same
//! either way (tested): batching never changes a run, whatever the number of vehicles or
//! threads.

use glam::DVec3;

use super::lanes::Lane;
use super::quadrotor::{Actuation, Airframe, GRAVITY, QuadState};
use super::sincos::sin_cos;

/// Vehicles per batch.
pub const LANES: usize = 4;

/// The airframe's constants of the dynamics (spec §1.1), computed once: (Iyy−Izz)/Ixx,
/// Jr/Ixx, (Izz−Ixx)/Iyy, Jr/Iyy, (Ixx−Iyy)/Izz, l/Ixx, l/Iyy, 1/Izz, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantCoeffs([f64; 9]);

impl PlantCoeffs {
    /// The constants of `frame`.
    pub fn of(frame: &Airframe) -> Self {
        let i = frame.inertia_kgm2;
        let jr = frame.rotor_inertia_kgm2;
        Self([
            (i.y - i.z) / i.x,
            jr / i.x,
            (i.z - i.x) / i.y,
            jr / i.y,
            (i.x - i.y) / i.z,
            frame.arm_m / i.x,
            frame.arm_m / i.y,
            1.0 / i.z,
            frame.mass_kg,
        ])
    }
}

/// One vehicle's step: its state, and the actuation, disturbances and constants held over
/// the step, flat (what a batch loads into its lanes).
#[derive(Debug, Clone, Copy)]
pub struct PlantInput {
    state: State<f64>,
    held: Held<f64>,
}

impl PlantInput {
    /// An input of zeros (a slot to [`PlantInput::set`]).
    pub const ZERO: Self = Self {
        state: [0.0; 12],
        held: Held {
            u: [0.0; 5],
            dist: [0.0; 6],
            c: [0.0; 9],
        },
    };

    /// [`PlantInput::new`] written in place (a batch's slot), without building the 256-byte
    /// value elsewhere first and copying it.
    pub fn set(
        &mut self,
        state: &QuadState,
        actuation: &Actuation,
        dist_lin: DVec3,
        dist_ang: DVec3,
        coeffs: &PlantCoeffs,
    ) {
        let s = state;
        for (j, v) in [s.position, s.velocity, s.attitude, s.rates]
            .iter()
            .enumerate()
        {
            self.state[3 * j..3 * j + 3].copy_from_slice(&v.to_array());
        }
        let u = actuation;
        let (l, a) = (dist_lin, dist_ang);
        self.held.u = [u.u1_n, u.u2_n, u.u3_n, u.u4_nm, u.omega_r_radps];
        self.held.dist = [l.x, l.y, l.z, a.x, a.y, a.z];
        self.held.c = coeffs.0;
    }

    /// The step of a vehicle in `state` under `actuation`, with translational and rotational
    /// disturbances [m/s², rad/s²], for an airframe with constants `coeffs`.
    pub fn new(
        state: &QuadState,
        actuation: &Actuation,
        dist_lin: DVec3,
        dist_ang: DVec3,
        coeffs: &PlantCoeffs,
    ) -> Self {
        let mut v = Self::ZERO;
        v.set(state, actuation, dist_lin, dist_ang, coeffs);
        v
    }
}

/// What is held over a step: U1..U4, Ωr; the six disturbance components; the constants.
#[derive(Debug, Clone, Copy)]
struct Held<V> {
    u: [V; 5],
    dist: [V; 6],
    c: [V; 9],
}

/// Position, velocity, attitude, rates (x, y, z each).
type State<V> = [V; 12];

/// The state from its array.
fn to_state(x: &State<f64>) -> QuadState {
    let v = |c: usize| DVec3::new(x[c], x[c + 1], x[c + 2]);
    QuadState {
        position: v(0),
        velocity: v(3),
        attitude: v(6),
        rates: v(9),
    }
}

/// The state derivative (spec §1.1): rigid body with gyroscopic rotor term, thrust along
/// the body z axis, additive disturbances.
#[inline(always)]
fn derivative<V: Lane>(h: &Held<V>, s: &State<V>) -> State<V> {
    let (u, c, d) = (&h.u, &h.c, &h.dist);
    let (dphi, dtheta, dpsi) = (s[9], s[10], s[11]);
    let wr = u[4];
    let ax = dtheta * dpsi * c[0] + dtheta * c[1] * wr + c[5] * u[1];
    let ay = dphi * dpsi * c[2] - dphi * c[3] * wr + c[6] * u[2];
    let az = dtheta * dphi * c[4] + c[7] * u[3];
    let (sphi, cphi) = sin_cos(s[6]);
    let (sth, cth) = sin_cos(s[7]);
    let (spsi, cpsi) = sin_cos(s[8]);
    let tx = cphi * sth * cpsi + sphi * spsi;
    let ty = cphi * sth * spsi - sphi * cpsi;
    let tz = cphi * cth;
    let k = u[0] / c[8];
    [
        s[3],
        s[4],
        s[5],
        tx * k + d[0],
        ty * k + d[1],
        (tz * k - V::splat(GRAVITY)) + d[2],
        s[9],
        s[10],
        s[11],
        ax + d[3],
        ay + d[4],
        az + d[5],
    ]
}

#[inline(always)]
fn axpy<V: Lane>(s: &State<V>, k: &State<V>, h: f64) -> State<V> {
    let mut o = *s;
    for i in 0..12 {
        o[i] = s[i] + k[i] * V::splat(h);
    }
    o
}

/// One classic RK4 step of length `h` with what `held` holds constant.
#[inline(always)]
fn rk4<V: Lane>(held: &Held<V>, s: &State<V>, h: f64) -> State<V> {
    let k1 = derivative(held, s);
    let k2 = derivative(held, &axpy(s, &k1, 0.5 * h));
    let k3 = derivative(held, &axpy(s, &k2, 0.5 * h));
    let k4 = derivative(held, &axpy(s, &k3, h));
    let mut sum = axpy(&k1, &k2, 2.0);
    sum = axpy(&sum, &k3, 2.0);
    sum = axpy(&sum, &k4, 1.0);
    axpy(s, &sum, h / 6.0)
}

/// One vehicle's state derivative.
pub fn derivative_one(v: &PlantInput) -> QuadState {
    to_state(&derivative(&v.held, &v.state))
}

/// One vehicle's step (the `f64` path).
pub fn rk4_one(v: &PlantInput, h: f64) -> QuadState {
    to_state(&rk4(&v.held, &v.state, h))
}

#[cfg(target_arch = "x86_64")]
mod batched {
    use super::super::lanes::F64x4;
    use super::*;

    // `four` names the four lanes one by one.
    const _: () = assert!(LANES == 4);

    /// Component c of four rows as one vector, read where the rows are (plain loops: generic
    /// helpers such as `array::map` would not inline into the AVX2 function, and nor would
    /// the intrinsics).
    #[inline(always)]
    fn gather<const N: usize>(rows: [&[f64; N]; LANES], out: &mut [F64x4; N]) {
        for (c, o) in out.iter_mut().enumerate() {
            let mut lane = [0.0; LANES];
            for k in 0..LANES {
                lane[k] = rows[k][c];
            }
            *o = F64x4::load(&lane);
        }
    }

    /// Four vehicles into `out` (a short batch repeats its last vehicle in the spare lanes;
    /// those results are not written).
    #[inline(always)]
    fn four(chunk: &[PlantInput], h: f64, out: &mut [QuadState]) {
        let zero = F64x4::splat(0.0);
        let last = chunk.len() - 1;
        let v = [
            &chunk[0],
            &chunk[1.min(last)],
            &chunk[2.min(last)],
            &chunk[3.min(last)],
        ];
        let mut held = Held {
            u: [zero; 5],
            dist: [zero; 6],
            c: [zero; 9],
        };
        gather(
            [&v[0].held.u, &v[1].held.u, &v[2].held.u, &v[3].held.u],
            &mut held.u,
        );
        let dist = [
            &v[0].held.dist,
            &v[1].held.dist,
            &v[2].held.dist,
            &v[3].held.dist,
        ];
        gather(dist, &mut held.dist);
        gather(
            [&v[0].held.c, &v[1].held.c, &v[2].held.c, &v[3].held.c],
            &mut held.c,
        );
        let mut s = [zero; 12];
        gather([&v[0].state, &v[1].state, &v[2].state, &v[3].state], &mut s);
        let next = rk4(&held, &s, h);
        let mut rows = [[0.0; 12]; LANES];
        for (c, v) in next.iter().enumerate() {
            let lane = v.store();
            for k in 0..LANES {
                rows[k][c] = lane[k];
            }
        }
        for (o, row) in out.iter_mut().zip(&rows[..chunk.len()]) {
            *o = to_state(row);
        }
    }

    /// One batch of at most four.
    #[target_feature(enable = "avx2")]
    pub fn step_four(chunk: &[PlantInput], h: f64, out: &mut [QuadState; LANES]) {
        four(chunk, h, out);
    }
}

/// One RK4 step of length `h` for the (one to [`LANES`]) vehicles of `chunk`, into the first
/// `chunk.len()` entries of `out`: as one batch on CPUs with AVX2, else one at a time. Bit
/// for bit [`rk4_one`] for each.
#[expect(unsafe_code, reason = "enters the AVX2 batch once the CPU is checked")]
pub fn rk4_step_four(chunk: &[PlantInput], h: f64, out: &mut [QuadState; LANES]) {
    debug_assert!((1..=LANES).contains(&chunk.len()));
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { batched::step_four(chunk, h, out) };
    }
    for (o, v) in out.iter_mut().zip(chunk) {
        *o = rk4_one(v, h);
    }
}

/// One RK4 step of length `h` for every vehicle of `inputs`, into `out` (same order), in
/// batches of [`LANES`] ([`rk4_step_four`]). Bit for bit [`rk4_one`] for each.
pub fn rk4_step_batch(inputs: &[PlantInput], h: f64, out: &mut Vec<QuadState>) {
    out.clear();
    let mut next = [QuadState::default(); LANES];
    for chunk in inputs.chunks(LANES) {
        rk4_step_four(chunk, h, &mut next);
        out.extend_from_slice(&next[..chunk.len()]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::quadrotor::{actuation_from_rotor_speeds, rk4_step};

    fn frames() -> (Airframe, Airframe) {
        let frame = Airframe::default();
        let mut light = frame;
        light.mass_kg = 0.5;
        light.inertia_kgm2 *= 0.7;
        (frame, light)
    }

    /// (state, actuation, linear and angular disturbance, frame index: 0 default, 1 light).
    type Raw = (QuadState, Actuation, DVec3, DVec3, usize);

    fn raw(n: usize) -> Vec<Raw> {
        let (frame, light) = frames();
        (0..n)
            .map(|k| {
                let x = k as f64;
                let f = if k % 3 == 0 { &light } else { &frame };
                let w = 240.0 + (x * 1.7).sin() * 30.0;
                let omega = [
                    w,
                    w + (x * 0.3).cos() * 9.0,
                    w - 4.0,
                    w + 2.0 * (x * 0.9).sin(),
                ];
                let state = QuadState {
                    position: DVec3::new(x, -2.0 * x, 3.0 + x.sin()),
                    velocity: DVec3::new((x * 0.7).cos(), 0.3 * x.sin(), -0.2),
                    attitude: DVec3::new(0.3 * x.sin(), -0.2 * (x * 1.3).cos(), 0.05 * x),
                    rates: DVec3::new(0.5 * (x * 2.1).sin(), -0.4, 0.1 * x.cos()),
                };
                let dl = DVec3::new(0.1 * x.sin(), -0.05, 0.02 * x);
                let da = DVec3::new(0.0, 0.01 * x.cos(), -0.003);
                (
                    state,
                    actuation_from_rotor_speeds(f, omega),
                    dl,
                    da,
                    (k % 3 == 0) as usize,
                )
            })
            .collect()
    }

    fn inputs(raw: &[Raw]) -> Vec<PlantInput> {
        let (frame, light) = frames();
        let coeffs = [PlantCoeffs::of(&frame), PlantCoeffs::of(&light)];
        raw.iter()
            .map(|(s, u, dl, da, f)| PlantInput::new(s, u, *dl, *da, &coeffs[*f]))
            .collect()
    }

    fn bits(s: &QuadState) -> [[u64; 3]; 4] {
        [s.position, s.velocity, s.attitude, s.rates].map(|v| v.to_array().map(f64::to_bits))
    }

    #[test]
    fn batched_steps_equal_single_steps_bit_for_bit() {
        let (frame, light) = frames();
        for n in [1, 3, 4, 5, 8, 13, 64] {
            let r = raw(n);
            let v = inputs(&r);
            let mut out = Vec::new();
            rk4_step_batch(&v, 0.002, &mut out);
            assert_eq!(out.len(), n);
            for (k, ((s, u, dl, da, f), got)) in r.iter().zip(&out).enumerate() {
                let f = [&frame, &light][*f];
                let want = rk4_step(f, s, u, *dl, *da, 0.002);
                assert_eq!(bits(got), bits(&want), "n {n}, vehicle {k}");
                assert_eq!(bits(&rk4_one(&v[k], 0.002)), bits(&want));
            }
        }
    }

    #[test]
    fn batches_of_one_to_four_equal_single_steps_bit_for_bit() {
        let r = raw(7);
        let v = inputs(&r);
        for len in 1..=LANES {
            for first in [0, 3] {
                let chunk = &v[first..first + len];
                // Stale entries beyond `len` must stay untouched.
                let mut out = [QuadState::default(); LANES];
                rk4_step_four(chunk, 0.002, &mut out);
                for k in 0..LANES {
                    let want = match k < len {
                        true => rk4_one(&chunk[k], 0.002),
                        false => QuadState::default(),
                    };
                    assert_eq!(
                        bits(&out[k]),
                        bits(&want),
                        "len {len}, first {first}, lane {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn non_finite_lanes_stay_in_their_lane() {
        let mut r = raw(8);
        r[1].0.attitude.x = f64::NAN;
        r[6].0.rates.y = f64::INFINITY;
        let mut out = Vec::new();
        rk4_step_batch(&inputs(&r), 0.002, &mut out);
        let clean = inputs(&raw(8));
        for k in [0, 2, 3, 4, 5, 7] {
            assert_eq!(bits(&out[k]), bits(&rk4_one(&clean[k], 0.002)), "{k}");
        }
        assert!(!out[1].is_finite() && !out[6].is_finite());
    }
}
