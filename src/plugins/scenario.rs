//! Inserts a validated scenario's resources and spawns its entities.

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

use crate::components::{
    Formation, MemberOf, Obstacle, Plan, PlannerState, PlannerStats, QuadParams, Quadrotor,
    RigidBody, Slot, VehicleId,
};
use crate::mpc::planner::PlannerSolver;
use crate::mpc::quadrotor::{Actuation, QuadState};
use crate::resources::{CollisionConfig, LowerLayer, ObstacleList, PlannerConfig};
use crate::scenario::ValidScenario;

/// Spawns the vehicles, formations and obstacles of a scenario and inserts its configuration.
/// Takes an already validated scenario: a plugin cannot report errors.
pub struct ScenarioPlugin(pub ValidScenario);

impl Plugin for ScenarioPlugin {
    fn build(&self, app: &mut App) {
        let v = &self.0;
        let model = v.lower_model.clone();
        let world = app.world_mut();
        world.insert_resource(LowerLayer(model));
        world.insert_resource(PlannerConfig(v.planner));
        world.insert_resource(CollisionConfig {
            body_radius_m: v.body_radius_m,
            obstacle_danger_m: v.planner.obstacle.danger_m,
            vehicle_danger_m: 2.0 * v.planner.vehicle.danger_m,
            exhaustive_contacts: false,
        });
        world.insert_resource(ObstacleList(v.obstacles.clone()));
        world.insert_resource(crate::resources::FaultsInPlay(!v.faults.is_empty()));
        world.insert_resource(crate::resources::FaultSchedule {
            faults: v.faults.clone(),
            next: 0,
        });
        world.insert_resource(crate::resources::ActiveFaults {
            seed: v.seed,
            ..Default::default()
        });
        world.init_resource::<crate::resources::EventLog>();
        for o in &v.obstacles {
            world.spawn(Obstacle(*o));
        }
        let mut next_id = 0u32;
        for (index, f) in v.formations.iter().enumerate() {
            let formation = world.spawn_empty().id();
            let start = f.path.sample(0.0).position;
            let leader_id = next_id;
            let mut leader = formation;
            for (slot, offset) in f.offsets.iter().enumerate() {
                let e = spawn_vehicle(world, v, formation, slot, start + *offset, next_id);
                if slot == 0 {
                    leader = e;
                }
                next_id += 1;
            }
            world.entity_mut(formation).insert(Formation {
                offsets: f.offsets.clone(),
                path: f.path.clone(),
                leader,
                leader_id,
                index,
                reforming_since: None,
            });
        }
    }
}

/// Spawns vehicle `id` in `slot` of `formation`, at rest near `at` (the scenario's start
/// jitter), hovering, with the planner's state when the planner flies.
fn spawn_vehicle(
    world: &mut World,
    v: &ValidScenario,
    formation: Entity,
    slot: usize,
    at: glam::DVec3,
    id: u32,
) -> Entity {
    let hover = Actuation::hover(&v.airframe);
    let jitter = glam::DVec3::new(
        crate::faults::uniform(v.seed, id as u64, 0, 0xF00D),
        crate::faults::uniform(v.seed, id as u64, 1, 0xF00D),
        crate::faults::uniform(v.seed, id as u64, 2, 0xF00D),
    ) * 2.0
        - glam::DVec3::ONE;
    let state = QuadState::at_rest(at + jitter * v.perturbation_m);
    let mut e = world.spawn((
        Quadrotor,
        VehicleId(id),
        QuadParams(v.airframe),
        RigidBody(state),
        MemberOf { formation },
        Slot(slot),
        Plan::default(),
        PlannerStats::default(),
        crate::components::PlanLinkStats::default(),
        crate::components::PlannerSlack::default(),
    ));
    e.insert(crate::components::RotorCommand {
        u1_n: hover.u1_n,
        u2_n: 0.0,
        u3_n: 0.0,
        u4_nm: 0.0,
    });
    e.insert(crate::components::AttitudeSetpoint(
        crate::mpc::lower::AttitudeTarget {
            thrust_n: hover.u1_n,
            ..Default::default()
        },
    ));
    e.insert(crate::components::TrackingReference(
        crate::mpc::lower::TranslationalReference {
            position: state.position,
            ..Default::default()
        },
    ));
    if v.planner_enabled {
        e.insert((
            PlannerState(PlannerSolver::new(&v.planner)),
            crate::components::PlannerTermCosts::default(),
        ));
    }
    e.id()
}
