//! The layer ticks: a user system put in a [`LayerTicks`] set runs exactly on that layer's
//! ticks, in the same tick as the built-in stages of that rate, and the stages still run in
//! their chained order.

mod common;

use bevy_ecs::prelude::*;
use quadswarm::prelude::*;

/// Ticks at which each probe ran, in run order: (probe, tick).
#[derive(Resource, Default)]
struct Ran(Vec<(&'static str, u64)>);

fn probe(name: &'static str) -> impl FnMut(Res<SimClock>, ResMut<Ran>) {
    move |clock: Res<SimClock>, mut ran: ResMut<Ran>| ran.0.push((name, clock.tick))
}

fn ticks(ran: &Ran, name: &str) -> Vec<u64> {
    ran.0
        .iter()
        .filter(|(n, _)| *n == name)
        .map(|&(_, t)| t)
        .collect()
}

#[test]
fn systems_in_layer_ticks_run_on_their_layers_ticks_only() {
    let v = common::scenario(
        r#"
        [sim]
        duration_s = 1.0
        [[formations]]
        offsets_m = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
        start_m = [0.0, 0.0, 2.0]
        waypoints_m = [[4.0, 0.0, 2.0]]
        "#,
    );
    let mut sim = Simulation::with_plugins(&v, &SimOptions::default(), |app| {
        app.init_resource::<Ran>().add_systems(
            SimStep,
            (
                (
                    probe("every"),
                    probe("attitude").in_set(LayerTicks::Attitude),
                )
                    .chain()
                    .in_set(SimSystems::Events),
                probe("plan_stage").in_set(SimSystems::Plan),
                probe("attitude_stage").in_set(SimSystems::AttitudeControl),
                (
                    probe("position").in_set(LayerTicks::Position),
                    probe("planner").in_set(LayerTicks::Planner),
                )
                    .chain()
                    .in_set(SimSystems::Monitor),
            ),
        );
    })
    .unwrap();
    let rates = *sim.world().resource::<SimRates>();
    let total = sim.total_ticks();
    sim.run(None, |_, _| {});
    let ran = sim.world().resource::<Ran>();
    let want = |every: u64| {
        (0..total)
            .filter(|t| t % every.max(1) == 0)
            .collect::<Vec<_>>()
    };
    assert_eq!(ticks(ran, "every"), (0..total).collect::<Vec<_>>());
    assert_eq!(ticks(ran, "planner"), want(rates.planner_every));
    assert_eq!(ticks(ran, "plan_stage"), want(rates.planner_every));
    assert_eq!(ticks(ran, "position"), want(rates.position_every));
    assert_eq!(ticks(ran, "attitude"), want(rates.attitude_every));
    assert_eq!(ticks(ran, "attitude_stage"), want(rates.attitude_every));
    assert!(rates.attitude_every > 1 && rates.planner_every > rates.attitude_every);
    // Within a tick the stages keep their order: Events, Plan, AttitudeControl, Monitor.
    let order: Vec<&str> = ran
        .0
        .iter()
        .filter(|&&(_, t)| t == 0)
        .map(|&(n, _)| n)
        .collect();
    let at = |n: &str| order.iter().position(|&m| m == n).unwrap();
    assert!(at("attitude") < at("plan_stage"), "{order:?}");
    assert!(at("plan_stage") < at("attitude_stage"), "{order:?}");
    assert!(at("attitude_stage") < at("position"), "{order:?}");
    assert!(at("position") < at("planner"), "{order:?}");
}
