//! Turns a parsed [`Scenario`] into checked, typed run data, or the first error found.

use glam::DVec3;

use super::error::ScenarioError;
use super::schema::{FormationSection, Scenario};
use super::shapes::shape_offsets;
use crate::mpc::axis::{AxisMpc, AxisWeights};
use crate::mpc::lower::LowerLayerModel;
use crate::mpc::path::ReferencePath;
use crate::mpc::planner::{ObstacleParams, PlannerParams, SphereObstacle, VehicleParams};
use crate::mpc::quadrotor::{Airframe, GRAVITY};

/// Most vehicles one scenario may hold.
pub const MAX_VEHICLES: usize = 100_000;
/// Largest magnitude of any coordinate or vector component in a scenario [m, m/s, ...]:
/// a 2000 km box, far beyond any swarm, keeps every derived distance finite.
pub const MAX_COORDINATE: f64 = 1.0e6;
/// Longest simulated time \[s\].
pub const MAX_DURATION_S: f64 = 1.0e6;

/// Integer tick divisors of every layer (each period is `every × dt`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rates {
    /// Attitude MPC.
    pub attitude_every: u64,
    /// Position MPC.
    pub position_every: u64,
    /// Planner.
    pub planner_every: u64,
    /// Ticks in the whole run.
    pub total_ticks: u64,
}

/// One formation, resolved: slot offsets and the leader's reference path.
#[derive(Debug, Clone)]
pub struct ResolvedFormation {
    /// Slot offsets relative to the leader, slot 0 = leader = zero.
    pub offsets: Vec<DVec3>,
    /// Leader reference.
    pub path: ReferencePath,
}

/// A scenario that passed every check, with its derived data: what a simulation is built from.
/// Read the resolved fields; the file as written is [`ValidScenario::source`], to echo it or
/// change and re-validate it.
#[derive(Debug, Clone)]
pub struct ValidScenario {
    /// The scenario as written (defaults filled in).
    source: Scenario,
    /// Scenario name ("unnamed" when the file has none).
    pub name: String,
    /// Base tick \[s\].
    pub dt_s: f64,
    /// Simulated time of a run \[s\].
    pub duration_s: f64,
    /// Seed of every random draw (start jitter, wind, link losses).
    pub seed: u64,
    /// Start position jitter \[m\].
    pub perturbation_m: f64,
    /// Whether the planner flies the vehicles (otherwise they track the path directly).
    pub planner_enabled: bool,
    /// The `[[planner.terms]]` tables, for the term registry to resolve.
    pub planner_terms: Option<Vec<toml::Table>>,
    /// Tick divisors.
    pub rates: Rates,
    /// Airframe.
    pub airframe: Airframe,
    /// Collision radius \[m\].
    pub body_radius_m: f64,
    /// z, xy and attitude loop weights.
    pub lower: [AxisWeights; 3],
    /// The lower layer's gains built from them (checked positive definite here, so that
    /// building a simulation cannot fail on them).
    pub lower_model: LowerLayerModel,
    /// Tilt limit \[rad\].
    pub tilt_max_rad: f64,
    /// Planner parameters.
    pub planner: PlannerParams,
    /// Formations.
    pub formations: Vec<ResolvedFormation>,
    /// Obstacles.
    pub obstacles: Vec<SphereObstacle>,
    /// Faults, sorted by tick.
    pub faults: Vec<crate::faults::Fault>,
}

impl ValidScenario {
    /// The scenario as written, defaults filled in (change a copy and `validate` it again).
    pub fn source(&self) -> &Scenario {
        &self.source
    }

    /// The same scenario run for `duration_s` seconds (validated again: a bad duration is a
    /// [`ScenarioError`] naming `sim.duration_s`, faults after the end are refused as in a file).
    pub fn with_duration_s(&self, duration_s: f64) -> Result<Self, ScenarioError> {
        let mut s = self.source.clone();
        s.sim.duration_s = duration_s;
        s.validate()
    }
}

struct Check {
    key: String,
}

fn at(key: impl Into<String>) -> Check {
    Check { key: key.into() }
}

impl Check {
    fn finite(&self, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(ScenarioError::invalid(
                &self.key,
                format!("must be a finite number, got {v}"),
            ))
        }
    }
    fn positive(&self, v: f64) -> Result<f64, ScenarioError> {
        self.finite(v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(ScenarioError::invalid(
                &self.key,
                format!("must be > 0, got {v}"),
            ))
        }
    }
    fn non_negative(&self, v: f64) -> Result<f64, ScenarioError> {
        self.finite(v)?;
        if v >= 0.0 {
            Ok(v)
        } else {
            Err(ScenarioError::invalid(
                &self.key,
                format!("must be >= 0, got {v}"),
            ))
        }
    }
    fn at_most(&self, v: f64, max: f64) -> Result<f64, ScenarioError> {
        if v <= max {
            Ok(v)
        } else {
            Err(ScenarioError::invalid(
                &self.key,
                format!("must be <= {max}, got {v}"),
            ))
        }
    }
    fn count(&self, v: usize, min: usize, max: usize) -> Result<usize, ScenarioError> {
        if (min..=max).contains(&v) {
            Ok(v)
        } else {
            Err(ScenarioError::invalid(
                &self.key,
                format!("must be between {min} and {max}, got {v}"),
            ))
        }
    }
    /// Three finite coordinates, each within ±[`MAX_COORDINATE`].
    fn vec3(&self, v: [f64; 3]) -> Result<DVec3, ScenarioError> {
        for (i, c) in v.iter().enumerate() {
            let k = at(format!("{}[{i}]", self.key));
            k.finite(*c)?;
            k.at_most(c.abs(), MAX_COORDINATE)?;
        }
        Ok(DVec3::from_array(v))
    }
    fn weights(&self, v: [f64; 3]) -> Result<[f64; 3], ScenarioError> {
        for (i, c) in v.iter().enumerate() {
            at(format!("{}[{i}]", self.key)).non_negative(*c)?;
        }
        Ok(v)
    }
    fn ticks(&self, period: f64, dt: f64) -> Result<u64, ScenarioError> {
        self.positive(period)?;
        let ratio = period / dt;
        let n = ratio.round();
        if n < 1.0 || (ratio - n).abs() > 1e-6 * ratio.max(1.0) {
            return Err(ScenarioError::invalid(
                &self.key,
                format!("must be an integer multiple of sim.dt_s ({dt}), got {period}"),
            ));
        }
        Ok(n as u64)
    }
}

fn heading(start: DVec3, waypoints: &[DVec3]) -> DVec3 {
    let target = waypoints.iter().find(|w| {
        let d = **w - start;
        d.x.hypot(d.y) > 1e-9
    });
    match target {
        Some(w) => {
            let d = *w - start;
            DVec3::new(d.x, d.y, 0.0).normalize()
        }
        None => DVec3::X,
    }
}

fn resolve_formation(i: usize, f: &FormationSection) -> Result<ResolvedFormation, ScenarioError> {
    let key = format!("formations[{i}]");
    let start = at(format!("{key}.start_m")).vec3(f.start_m)?;
    let mut waypoints = Vec::with_capacity(f.waypoints_m.len());
    at(format!("{key}.waypoints_m")).count(f.waypoints_m.len(), 0, 10_000)?;
    for (k, w) in f.waypoints_m.iter().enumerate() {
        waypoints.push(at(format!("{key}.waypoints_m[{k}]")).vec3(*w)?);
    }
    let speed = at(format!("{key}.cruise_speed_mps")).positive(f.cruise_speed_mps)?;
    at(format!("{key}.cruise_speed_mps")).at_most(speed, 100.0)?;
    let ramp = at(format!("{key}.ramp_s")).non_negative(f.ramp_s)?;
    let offsets = match (&f.offsets_m, &f.shape) {
        (Some(_), Some(_)) => {
            return Err(ScenarioError::invalid(
                &key,
                "must have either offsets_m or shape, not both",
            ));
        }
        (None, None) => return Err(ScenarioError::invalid(&key, "must have offsets_m or shape")),
        (Some(list), None) => {
            let k = format!("{key}.offsets_m");
            at(&k).count(list.len(), 1, MAX_VEHICLES)?;
            let mut out = Vec::with_capacity(list.len());
            for (j, o) in list.iter().enumerate() {
                out.push(at(format!("{k}[{j}]")).vec3(*o)?);
            }
            if out[0] != DVec3::ZERO {
                return Err(ScenarioError::invalid(
                    format!("{k}[0]"),
                    format!(
                        "is the leader's slot and must be [0, 0, 0], got {:?}",
                        list[0]
                    ),
                ));
            }
            out
        }
        (None, Some(shape)) => {
            at(format!("{key}.shape.count")).count(shape.count, 1, MAX_VEHICLES)?;
            let spacing = at(format!("{key}.shape.spacing_m")).positive(shape.spacing_m)?;
            shape_offsets(shape.kind, shape.count, spacing, heading(start, &waypoints))
        }
    };
    Ok(ResolvedFormation {
        offsets,
        path: ReferencePath::new(start, &waypoints, speed, ramp),
    })
}

/// Airframe mass range \[kg\]: a micro drone to a heavy lifter.
pub const MASS_RANGE_KG: (f64, f64) = (1e-3, 1e3);
/// Principal inertia range [kg m²].
pub const INERTIA_RANGE_KGM2: (f64, f64) = (1e-9, 1e3);
/// Arm length range \[m\].
pub const ARM_RANGE_M: (f64, f64) = (1e-3, 10.0);
/// Largest drag-to-thrust coefficient ratio d/b \[m\].
pub const DRAG_TO_THRUST_MAX_M: f64 = 1.0;
/// Largest rotor inertia as a share of the smaller roll/pitch inertia.
pub const ROTOR_TO_BODY_INERTIA_MAX: f64 = 0.05;
/// Largest collision radius \[m\].
pub const MAX_BODY_RADIUS_M: f64 = 10.0;
/// Thrust-to-weight ratios the model is checked for (above 1.05 to climb at all).
pub const THRUST_TO_WEIGHT_RANGE: (f64, f64) = (1.05, 50.0);

/// What the model derives from the airframe: physical ranges, thrust-to-weight, and a hover
/// rotor speed inside the rotor limits.
fn check_airframe(a: &Airframe) -> Result<(), ScenarioError> {
    let in_range = |key: &str, v: f64, (lo, hi): (f64, f64)| {
        if (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(ScenarioError::invalid(
                key,
                format!("must be between {lo:e} and {hi:e}, got {v:e}"),
            ))
        }
    };
    in_range("quadrotor.mass_kg", a.mass_kg, MASS_RANGE_KG)?;
    for (i, v) in a.inertia_kgm2.to_array().iter().enumerate() {
        in_range(
            &format!("quadrotor.inertia_kgm2[{i}]"),
            *v,
            INERTIA_RANGE_KGM2,
        )?;
    }
    in_range("quadrotor.arm_m", a.arm_m, ARM_RANGE_M)?;
    // The gyroscopic coupling Jr·Ωr/I must stay a small correction: rotors far lighter than
    // the body.
    let i_min = a.inertia_kgm2.x.min(a.inertia_kgm2.y);
    in_range(
        "quadrotor.rotor_inertia_kgm2",
        a.rotor_inertia_kgm2,
        (0.0, ROTOR_TO_BODY_INERTIA_MAX * i_min),
    )?;
    in_range(
        "quadrotor.rotor_speed_max_radps",
        a.rotor_speed_max_radps,
        (1.0, 1e5),
    )?;
    let weight = a.mass_kg * GRAVITY;
    let ratio = a.max_thrust_n() / weight;
    let (lo, hi) = THRUST_TO_WEIGHT_RANGE;
    if !ratio.is_finite() || ratio <= lo {
        return Err(ScenarioError::invalid(
            "quadrotor.rotor_speed_max_radps",
            format!(
                "gives {:.3} N of thrust, too little to lift {:.3} N (thrust-to-weight must exceed {lo}), got {}",
                a.max_thrust_n(),
                weight,
                a.rotor_speed_max_radps
            ),
        ));
    }
    if ratio > hi {
        return Err(ScenarioError::invalid(
            "quadrotor.thrust_coeff",
            format!(
                "gives a thrust-to-weight ratio of {ratio:.3e} with mass_kg = {} and rotor_speed_max_radps = {} (at most {hi}), got {}",
                a.mass_kg, a.rotor_speed_max_radps, a.thrust_coeff
            ),
        ));
    }
    // Yaw torque per thrust, d/b, is a length of the order of a few centimetres.
    in_range(
        "quadrotor.drag_coeff",
        a.drag_coeff,
        (a.thrust_coeff * 1e-6, a.thrust_coeff * DRAG_TO_THRUST_MAX_M),
    )?;
    let hover = a.hover_rotor_speed_radps();
    if !(hover.is_finite() && hover > a.rotor_speed_min_radps) {
        return Err(ScenarioError::invalid(
            "quadrotor.rotor_speed_min_radps",
            format!(
                "must be below the hover rotor speed ({hover:.3} rad/s), got {}",
                a.rotor_speed_min_radps
            ),
        ));
    }
    Ok(())
}

/// Rules across `[planner]` keys: danger zones outside the minimum distances, and no
/// avoidance-term weight that the chosen formulation would ignore.
fn planner_cross_rules(pl: &super::schema::PlannerSection) -> Result<(), ScenarioError> {
    for (section, danger, margin) in [
        ("obstacle", pl.obstacle.danger_m, pl.obstacle.margin_m),
        ("vehicle", pl.vehicle.danger_m, pl.vehicle.margin_m),
    ] {
        if danger < margin {
            return Err(ScenarioError::invalid(
                format!("planner.{section}.danger_m"),
                format!(
                    "must be >= planner.{section}.margin_m ({margin}): the danger zone cannot lie inside the minimum distance, got {danger}"
                ),
            ));
        }
    }
    // A penalty weight on an avoidance term acts only in the penalty formulation; in the
    // constraint formulation it would be silently ignored.
    if pl.avoidance == crate::mpc::planner::Avoidance::Constraint {
        for (i, t) in pl.terms.iter().flatten().enumerate() {
            let name = t.get("name").and_then(|v| v.as_str()).unwrap_or("");
            if matches!(name, "obstacle_avoidance" | "vehicle_avoidance")
                && t.contains_key("weight")
            {
                return Err(ScenarioError::invalid(
                    format!("planner.terms[{i}].weight"),
                    format!(
                        "is {name}'s penalty weight, which only the penalty formulation uses; with planner.avoidance = \"constraint\" it has no effect (the rows' slack is priced by planner.slack_weight), got {}",
                        t["weight"]
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Builds the lower layer's condensed MPCs, naming the key whose value breaks one (a
/// Hessian that is not finite and positive definite).
fn lower_model(
    frame: Airframe,
    [z, xy, att]: [AxisWeights; 3],
    tilt_max_rad: f64,
) -> Result<LowerLayerModel, ScenarioError> {
    let i = frame.inertia_kgm2;
    let broken = |key: &str, what: &str| {
        ScenarioError::invalid(
            key,
            format!("gives the {what} MPC a Hessian that is not finite and positive definite"),
        )
    };
    if AxisMpc::new(&z, 1.0 / frame.mass_kg).is_none() {
        return Err(broken("position_mpc.z_state_weights", "z"));
    }
    for (k, b) in [frame.arm_m / i.x, frame.arm_m / i.y, 1.0 / i.z]
        .iter()
        .enumerate()
    {
        if AxisMpc::new(&att, *b).is_none() {
            return Err(broken(&format!("quadrotor.inertia_kgm2[{k}]"), "attitude"));
        }
    }
    if AxisMpc::new(&xy, frame.max_thrust_n() / frame.mass_kg).is_none() {
        return Err(broken("position_mpc.xy_state_weights", "xy"));
    }
    LowerLayerModel::new(frame, z, xy, att, tilt_max_rad)
        .ok_or_else(|| broken("position_mpc", "lower-layer"))
}

impl Scenario {
    /// Checks every value and cross-field rule, and derives the run data. Sections are checked
    /// in file order; the first problem is reported.
    pub fn validate(&self) -> Result<ValidScenario, ScenarioError> {
        let (dt, duration) = check_sim(&self.sim)?;
        let (airframe, body_radius_m) = check_quadrotor(&self.quadrotor)?;
        let (position_every, z, xy, tilt) = check_position_mpc(&self.position_mpc, dt)?;
        let (attitude_every, att) = check_attitude_mpc(
            &self.attitude_mpc,
            dt,
            position_every,
            self.position_mpc.period_s,
        )?;
        let (planner_every, planner) = check_planner(&self.planner, dt, self.sim.qp_solver)?;
        let (formations, vehicles) = resolve_formations(&self.formations)?;
        let obstacles = resolve_obstacles(&self.obstacles)?;
        check_starts(&formations, &obstacles, body_radius_m)?;
        let total_ticks = (duration / dt).round() as u64;
        let faults = resolve_faults(&self.faults, dt, duration, vehicles)?;
        let mut lower_model = lower_model(airframe, [z, xy, att], tilt.to_radians())?;
        lower_model.position_limits = self.position_mpc.limits;
        lower_model.attitude_limits = self.attitude_mpc.limits;
        lower_model.qp_solver = self.sim.qp_solver;
        Ok(ValidScenario {
            source: self.clone(),
            name: self.name.clone().unwrap_or_else(|| "unnamed".into()),
            dt_s: dt,
            duration_s: duration,
            seed: self.sim.seed,
            perturbation_m: self.sim.perturbation_m,
            planner_enabled: self.planner.enabled,
            planner_terms: self.planner.terms.clone(),
            rates: Rates {
                attitude_every,
                position_every,
                planner_every,
                total_ticks,
            },
            airframe,
            body_radius_m,
            lower: [z, xy, att],
            lower_model,
            tilt_max_rad: tilt.to_radians(),
            planner,
            formations,
            obstacles,
            faults,
        })
    }
}

/// `[sim]`: the base tick and the run's length \[s\].
fn check_sim(s: &super::schema::SimSection) -> Result<(f64, f64), ScenarioError> {
    let dt = at("sim.dt_s").positive(s.dt_s)?;
    at("sim.dt_s").at_most(dt, 0.1)?;
    let duration = at("sim.duration_s").positive(s.duration_s)?;
    let perturbation = at("sim.perturbation_m").non_negative(s.perturbation_m)?;
    at("sim.perturbation_m").at_most(perturbation, 1.0)?;
    at("sim.duration_s").at_most(duration, MAX_DURATION_S)?;
    Ok((dt, duration))
}

/// `[quadrotor]`: the airframe and the body radius the contact checks use.
fn check_quadrotor(q: &super::schema::QuadrotorSection) -> Result<(Airframe, f64), ScenarioError> {
    let inertia = at("quadrotor.inertia_kgm2").vec3(q.inertia_kgm2)?;
    for (i, v) in q.inertia_kgm2.iter().enumerate() {
        at(format!("quadrotor.inertia_kgm2[{i}]")).positive(*v)?;
    }
    let airframe = Airframe {
        mass_kg: at("quadrotor.mass_kg").positive(q.mass_kg)?,
        arm_m: at("quadrotor.arm_m").positive(q.arm_m)?,
        inertia_kgm2: inertia,
        thrust_coeff: at("quadrotor.thrust_coeff").positive(q.thrust_coeff)?,
        drag_coeff: at("quadrotor.drag_coeff").positive(q.drag_coeff)?,
        rotor_inertia_kgm2: at("quadrotor.rotor_inertia_kgm2")
            .non_negative(q.rotor_inertia_kgm2)?,
        rotor_speed_min_radps: at("quadrotor.rotor_speed_min_radps")
            .non_negative(q.rotor_speed_min_radps)?,
        rotor_speed_max_radps: at("quadrotor.rotor_speed_max_radps")
            .positive(q.rotor_speed_max_radps)?,
    };
    if airframe.rotor_speed_max_radps <= airframe.rotor_speed_min_radps {
        return Err(ScenarioError::invalid(
            "quadrotor.rotor_speed_max_radps",
            format!(
                "must be > rotor_speed_min_radps ({}), got {}",
                q.rotor_speed_min_radps, q.rotor_speed_max_radps
            ),
        ));
    }
    check_airframe(&airframe)?;
    let body_radius_m = at("quadrotor.body_radius_m").positive(q.body_radius_m)?;
    at("quadrotor.body_radius_m").at_most(body_radius_m, MAX_BODY_RADIUS_M)?;
    Ok((airframe, body_radius_m))
}

/// `[position_mpc]`: its tick divisor, the z and xy axis weights and the tilt limit \[deg\].
fn check_position_mpc(
    p: &super::schema::PositionMpcSection,
    dt: f64,
) -> Result<(u64, AxisWeights, AxisWeights, f64), ScenarioError> {
    let position_every = at("position_mpc.period_s").ticks(p.period_s, dt)?;
    let z = AxisWeights {
        dt_s: p.period_s,
        horizon: at("position_mpc.horizon_z").count(p.horizon_z, 1, 50)?,
        input_weight: at("position_mpc.z_input_weight").positive(p.z_input_weight)?,
        tracking_weight: at("position_mpc.z_tracking_weight").non_negative(p.z_tracking_weight)?,
        state_weights: at("position_mpc.z_state_weights").weights(p.z_state_weights)?,
    };
    let xy = AxisWeights {
        dt_s: p.period_s,
        horizon: at("position_mpc.horizon_xy").count(p.horizon_xy, 1, 30)?,
        input_weight: at("position_mpc.xy_input_weight").positive(p.xy_input_weight)?,
        tracking_weight: at("position_mpc.xy_tracking_weight")
            .non_negative(p.xy_tracking_weight)?,
        state_weights: at("position_mpc.xy_state_weights").weights(p.xy_state_weights)?,
    };
    let tilt = at("position_mpc.tilt_max_deg").positive(p.tilt_max_deg)?;
    at("position_mpc.tilt_max_deg").at_most(tilt, 80.0)?;
    Ok((position_every, z, xy, tilt))
}

/// `[attitude_mpc]`: its tick divisor (dividing the position MPC's) and weights.
fn check_attitude_mpc(
    a: &super::schema::AttitudeMpcSection,
    dt: f64,
    position_every: u64,
    position_period_s: f64,
) -> Result<(u64, AxisWeights), ScenarioError> {
    let attitude_every = at("attitude_mpc.period_s").ticks(a.period_s, dt)?;
    let att = AxisWeights {
        dt_s: a.period_s,
        horizon: at("attitude_mpc.horizon").count(a.horizon, 1, 50)?,
        input_weight: at("attitude_mpc.input_weight").positive(a.input_weight)?,
        tracking_weight: at("attitude_mpc.tracking_weight").non_negative(a.tracking_weight)?,
        state_weights: at("attitude_mpc.state_weights").weights(a.state_weights)?,
    };
    if !position_every.is_multiple_of(attitude_every) {
        return Err(ScenarioError::invalid(
            "position_mpc.period_s",
            format!(
                "must be an integer multiple of attitude_mpc.period_s ({}), got {}",
                a.period_s, position_period_s
            ),
        ));
    }
    Ok((attitude_every, att))
}

/// `[planner]`: its tick divisor and parameters.
fn check_planner(
    pl: &super::schema::PlannerSection,
    dt: f64,
    qp_solver: crate::mpc::QpSolver,
) -> Result<(u64, PlannerParams), ScenarioError> {
    let planner_every = at("planner.period_s").ticks(pl.period_s, dt)?;
    let planner = PlannerParams {
        dt_s: pl.period_s,
        horizon: at("planner.horizon").count(pl.horizon, 2, 30)?,
        tracking_weight: at("planner.tracking_weight").non_negative(pl.tracking_weight)?,
        accel_weight: at("planner.accel_weight").positive(pl.accel_weight)?,
        max_accel_mps2: at("planner.max_accel_mps2").positive(pl.max_accel_mps2)?,
        max_speed_mps: at("planner.max_speed_mps").positive(pl.max_speed_mps)?,
        ground_min_m: at("planner.ground_min_m").finite(pl.ground_min_m)?,
        slack_weight: at("planner.slack_weight").positive(pl.slack_weight)?,
        avoidance: pl.avoidance,
        sqp_iterations: at("planner.sqp_iterations").count(pl.sqp_iterations, 1, 10)?,
        qp_solver,
        obstacle: ObstacleParams {
            weight: at("planner.obstacle.weight").non_negative(pl.obstacle.weight)?,
            danger_m: at("planner.obstacle.danger_m").positive(pl.obstacle.danger_m)?,
            margin_m: at("planner.obstacle.margin_m").non_negative(pl.obstacle.margin_m)?,
            buffer_m: at("planner.obstacle.buffer_m").non_negative(pl.obstacle.buffer_m)?,
            tie_break_rad: at("planner.obstacle.tie_break_rad")
                .finite(pl.obstacle.tie_break_rad)?,
        },
        vehicle: VehicleParams {
            weight: at("planner.vehicle.weight").non_negative(pl.vehicle.weight)?,
            danger_m: at("planner.vehicle.danger_m").positive(pl.vehicle.danger_m)?,
            margin_m: at("planner.vehicle.margin_m").non_negative(pl.vehicle.margin_m)?,
            buffer_m: at("planner.vehicle.buffer_m").non_negative(pl.vehicle.buffer_m)?,
            tie_break_rad: at("planner.vehicle.tie_break_rad").finite(pl.vehicle.tie_break_rad)?,
            terminal: pl.vehicle.terminal,
            right_hand_rule: pl.vehicle.right_hand_rule,
            segment_rows: pl.vehicle.segment_rows,
        },
    };
    planner_cross_rules(pl)?;
    at("planner.obstacle.tie_break_rad").at_most(pl.obstacle.tie_break_rad.abs(), 1.0)?;
    at("planner.vehicle.tie_break_rad").at_most(pl.vehicle.tie_break_rad.abs(), 1.0)?;
    Ok((planner_every, planner))
}

/// `[[formations]]`: each resolved, and the vehicle count.
fn resolve_formations(
    list: &[FormationSection],
) -> Result<(Vec<ResolvedFormation>, usize), ScenarioError> {
    if list.is_empty() {
        return Err(ScenarioError::invalid(
            "formations",
            "must hold at least one [[formations]] entry, got none",
        ));
    }
    let mut formations = Vec::with_capacity(list.len());
    let mut vehicles = 0usize;
    for (i, f) in list.iter().enumerate() {
        let r = resolve_formation(i, f)?;
        vehicles += r.offsets.len();
        if vehicles > MAX_VEHICLES {
            return Err(ScenarioError::invalid(
                "formations",
                format!("must hold at most {MAX_VEHICLES} vehicles in all, got {vehicles}"),
            ));
        }
        formations.push(r);
    }
    Ok((formations, vehicles))
}

/// `[[obstacles]]`.
fn resolve_obstacles(
    list: &[super::schema::ObstacleSection],
) -> Result<Vec<SphereObstacle>, ScenarioError> {
    let mut obstacles = Vec::with_capacity(list.len());
    at("obstacles").count(list.len(), 0, MAX_VEHICLES)?;
    for (i, o) in list.iter().enumerate() {
        let center = at(format!("obstacles[{i}].center_m")).vec3(o.center_m)?;
        let radius = at(format!("obstacles[{i}].radius_m")).positive(o.radius_m)?;
        obstacles.push(SphereObstacle { center, radius });
    }
    Ok(obstacles)
}

/// No vehicle starts inside an obstacle or closer than two body radii to another.
fn check_starts(
    formations: &[ResolvedFormation],
    obstacles: &[SphereObstacle],
    body_radius_m: f64,
) -> Result<(), ScenarioError> {
    for (fi, f) in formations.iter().enumerate() {
        let start = f.path.sample(0.0).position;
        for (j, off) in f.offsets.iter().enumerate() {
            let p = start + *off;
            for (oi, o) in obstacles.iter().enumerate() {
                let clearance = (p - o.center).length() - o.radius;
                if clearance < body_radius_m {
                    return Err(ScenarioError::invalid(
                        format!("formations[{fi}] vehicle {j}"),
                        format!(
                            "starts at {:?}, inside obstacles[{oi}] (clearance {clearance:.3} m < body radius {body_radius_m} m)",
                            p.to_array()
                        ),
                    ));
                }
            }
        }
    }

    // Vehicles starting inside each other.
    let starts: Vec<(usize, usize, DVec3)> = formations
        .iter()
        .enumerate()
        .flat_map(|(fi, f)| {
            let s = f.path.sample(0.0).position;
            f.offsets
                .iter()
                .enumerate()
                .map(move |(j, o)| (fi, j, s + *o))
        })
        .collect();
    let points: Vec<DVec3> = starts.iter().map(|s| s.2).collect();
    let mut overlap = None;
    crate::spatial::SweepAndPrune::default().for_each_pair(
        &points,
        2.0 * body_radius_m,
        |i, j, d| {
            if overlap.is_none() {
                overlap = Some((i, j, d));
            }
        },
    );
    if let Some((i, j, d)) = overlap {
        let (a, b) = (starts[i], starts[j]);
        return Err(ScenarioError::invalid(
            format!("formations[{}] vehicle {}", b.0, b.1),
            format!(
                "starts {d:.3} m from formations[{}] vehicle {}, closer than two body radii ({} m)",
                a.0,
                a.1,
                2.0 * body_radius_m
            ),
        ));
    }
    Ok(())
}

fn resolve_faults(
    list: &[super::schema::FaultSection],
    dt: f64,
    duration: f64,
    vehicles: usize,
) -> Result<Vec<crate::faults::Fault>, ScenarioError> {
    at("faults").count(list.len(), 0, 10_000)?;
    let mut out = Vec::with_capacity(list.len());
    for (i, f) in list.iter().enumerate() {
        let key = |k: &str| format!("faults[{i}].{k}");
        let tick = |t: f64| -> Result<u64, ScenarioError> {
            let t = at(key("time_s")).non_negative(t)?;
            at(key("time_s")).at_most(t, duration)?;
            Ok((t / dt).round() as u64)
        };
        let vehicle = |v: u32| -> Result<u32, ScenarioError> {
            if (v as usize) < vehicles {
                Ok(v)
            } else {
                Err(ScenarioError::invalid(
                    key("vehicle"),
                    format!(
                        "must name one of the {vehicles} vehicles (0..{}), got {v}",
                        vehicles.saturating_sub(1)
                    ),
                ))
            }
        };
        out.push(resolve_fault(f, dt, &key, &tick, &vehicle)?);
    }
    out.sort_by_key(|f| f.tick());
    Ok(out)
}

/// One `[[faults]]` entry, checked in field order (`key` names its fields, `tick` turns a time
/// into a tick, `vehicle` checks a vehicle id).
fn resolve_fault(
    f: &super::schema::FaultSection,
    dt: f64,
    key: &dyn Fn(&str) -> String,
    tick: &dyn Fn(f64) -> Result<u64, ScenarioError>,
    vehicle: &dyn Fn(u32) -> Result<u32, ScenarioError>,
) -> Result<crate::faults::Fault, ScenarioError> {
    use super::schema::FaultSection as F;
    use crate::faults::{Fault, LinkModel};
    Ok(match f {
        F::VehicleLoss { time_s, vehicle: v } => Fault::VehicleLoss {
            tick: tick(*time_s)?,
            vehicle: vehicle(*v)?,
        },
        F::MotorFailure {
            time_s,
            vehicle: v,
            rotor,
            fraction,
        } => {
            at(key("rotor")).count(*rotor as usize, 1, 4)?;
            let fr = at(key("fraction")).non_negative(*fraction)?;
            at(key("fraction")).at_most(fr, 1.0)?;
            Fault::MotorFailure {
                tick: tick(*time_s)?,
                vehicle: vehicle(*v)?,
                rotor: *rotor as usize - 1,
                fraction: fr,
            }
        }
        F::Comm {
            time_s,
            delay_ticks,
            drop_probability,
            range_m,
        } => {
            at(key("delay_ticks")).count(*delay_ticks as usize, 0, 20)?;
            let p = at(key("drop_probability")).non_negative(*drop_probability)?;
            at(key("drop_probability")).at_most(p, 1.0)?;
            let range = match range_m {
                Some(r) => at(key("range_m")).positive(*r)?,
                None => f64::INFINITY,
            };
            Fault::Comm {
                tick: tick(*time_s)?,
                link: LinkModel {
                    delay_ticks: *delay_ticks,
                    drop_probability: p,
                    range_m: range,
                },
            }
        }
        F::Wind { .. } => resolve_wind(f, &key, &tick)?,
        F::SolverFailure {
            time_s,
            duration_s,
            vehicle: v,
        } => {
            let d = at(key("duration_s")).positive(*duration_s)?;
            at(key("duration_s")).at_most(d, MAX_DURATION_S)?;
            let start = tick(*time_s)?;
            let vehicle = match v {
                Some(v) => Some(vehicle(*v)?),
                None => None,
            };
            Fault::SolverFailure {
                tick: start,
                until: start.saturating_add((d / dt).round() as u64),
                vehicle,
            }
        }
    })
}

/// One `[[faults]]` wind entry (`key` names its fields, `tick` turns its time into a tick),
/// checked in field order.
fn resolve_wind(
    f: &super::schema::FaultSection,
    key: &dyn Fn(&str) -> String,
    tick: &dyn Fn(f64) -> Result<u64, ScenarioError>,
) -> Result<crate::faults::Fault, ScenarioError> {
    use crate::faults::{Fault, Wind};
    let super::schema::FaultSection::Wind {
        time_s,
        velocity_mps,
        gust_mps,
        gust_period_s,
        turbulence_mps,
        turbulence_time_s,
        region,
    } = f
    else {
        return Err(ScenarioError::invalid(key("kind"), "must be wind here"));
    };
    let v = at(key("velocity_mps")).vec3(*velocity_mps)?;
    at(key("velocity_mps")).at_most(v.length(), 50.0)?;
    let g = at(key("gust_mps")).non_negative(*gust_mps)?;
    at(key("gust_mps")).at_most(g, 50.0)?;
    let tu = at(key("turbulence_mps")).non_negative(*turbulence_mps)?;
    at(key("turbulence_mps")).at_most(tu, 20.0)?;
    let region = match region {
        None => None,
        Some(r) => {
            let lo = at(key("region.min_m")).vec3(r.min_m)?;
            let hi = at(key("region.max_m")).vec3(r.max_m)?;
            if !lo.cmplt(hi).all() {
                return Err(ScenarioError::invalid(
                    key("region"),
                    format!(
                        "min_m must be below max_m on every axis, got {:?} and {:?}",
                        r.min_m, r.max_m
                    ),
                ));
            }
            Some((lo, hi))
        }
    };
    Ok(Fault::Wind {
        tick: tick(*time_s)?,
        wind: Wind {
            velocity_mps: v,
            gust_mps: g,
            gust_period_s: at(key("gust_period_s"))
                .positive(*gust_period_s)
                .and_then(|v| at(key("gust_period_s")).at_most(v, MAX_DURATION_S))?,
            turbulence_mps: tu,
            turbulence_time_s: at(key("turbulence_time_s"))
                .positive(*turbulence_time_s)
                .and_then(|v| at(key("turbulence_time_s")).at_most(v, MAX_DURATION_S))?,
            region,
        },
    })
}
