//! The simulation schedule: one run of [`SimStep`] is one base tick.

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{LogLevel, ScheduleBuildSettings, ScheduleLabel, SingleThreadedExecutor};

use crate::resources::{SimClock, SimRates, every_n};
use crate::systems::clock::advance_clock;
use crate::systems::events::rotate_run_messages;

/// The schedule every simulation system runs in.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct SimStep;

/// The stages of one tick, chained in this order.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SimSystems {
    /// Message buffers' rotation (what bevy's `First` schedule does): a message written on a
    /// tick is readable until the end of the next.
    First,
    /// Scheduled faults, leader failover, wind (every tick).
    Events,
    /// Plan exchange: the board of last tick's plans and the neighbour grid (planner ticks).
    Prepare,
    /// Top-layer planner (every `planner_every` ticks).
    Plan,
    /// Translational MPC (every `position_every` ticks).
    PositionControl,
    /// Rotational MPC (every `attitude_every` ticks).
    AttitudeControl,
    /// Rotor map and rigid-body integration (every tick).
    Integrate,
    /// Collision monitor and metrics (read-only on the state).
    Monitor,
    /// Recording sinks.
    Record,
    /// Clock advance; hook for user systems.
    Last,
}

/// The ticks of each layer. A system or set in one of these runs only on that layer's ticks:
/// one condition per layer, evaluated once per tick however many stages its systems sit in
/// (bevy evaluates a set's conditions once per schedule run). The conditions hold the
/// plugin's divisors (`SimRates`, also a resource for systems to read) and read only the
/// clock: each resource a condition reads is a lookup bevy makes every tick. The
/// rate-gated stages are in them ([`SimSystems::Prepare`] and [`SimSystems::Plan`] in
/// `Planner`, and so on), and so are the monitor's attitude-rate systems.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LayerTicks {
    /// Every `planner_every` ticks.
    Planner,
    /// Every `position_every` ticks.
    Position,
    /// Every `attitude_every` ticks.
    Attitude,
}

/// Steps inside [`SimSystems::PositionControl`].
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PositionControlSystems {
    /// Writes `TrackingReference` (from the plan, or the path without a planner).
    Reference,
    /// Solves the MPC.
    Solve,
}

/// Builds [`SimStep`] with ambiguity detection as an error and chains its sets.
pub struct SimSchedulePlugin {
    /// Base tick \[s\].
    pub dt_s: f64,
    /// Layer divisors.
    pub rates: SimRates,
}

impl Plugin for SimSchedulePlugin {
    fn build(&self, app: &mut App) {
        let mut schedule = Schedule::new(SimStep);
        schedule.set_build_settings(ScheduleBuildSettings {
            ambiguity_detection: LogLevel::Error,
            ..Default::default()
        });
        // Systems are chained stage by stage; the parallelism is inside them (par_iter_mut).
        schedule.set_executor(SingleThreadedExecutor::new());
        app.add_schedule(schedule)
            .insert_resource(SimClock {
                tick: 0,
                dt_s: self.dt_s,
            })
            .insert_resource(self.rates)
            .configure_sets(
                SimStep,
                (
                    SimSystems::First,
                    SimSystems::Events,
                    SimSystems::Prepare,
                    SimSystems::Plan,
                    SimSystems::PositionControl,
                    SimSystems::AttitudeControl,
                    SimSystems::Integrate,
                    SimSystems::Monitor,
                    SimSystems::Record,
                    SimSystems::Last,
                )
                    .chain(),
            )
            .configure_sets(
                SimStep,
                (
                    LayerTicks::Planner.run_if(every_n(self.rates.planner_every)),
                    LayerTicks::Position.run_if(every_n(self.rates.position_every)),
                    LayerTicks::Attitude.run_if(every_n(self.rates.attitude_every)),
                ),
            )
            .configure_sets(
                SimStep,
                (
                    SimSystems::Prepare.in_set(LayerTicks::Planner),
                    SimSystems::Plan.in_set(LayerTicks::Planner),
                    SimSystems::PositionControl.in_set(LayerTicks::Position),
                    SimSystems::AttitudeControl.in_set(LayerTicks::Attitude),
                ),
            )
            .configure_sets(
                SimStep,
                (
                    PositionControlSystems::Reference,
                    PositionControlSystems::Solve,
                )
                    .chain()
                    .in_set(SimSystems::PositionControl),
            )
            .add_systems(SimStep, advance_clock.in_set(SimSystems::Last))
            .add_systems(SimStep, rotate_run_messages.in_set(SimSystems::First));
        app.main_mut().update_schedule = Some(SimStep.intern());
    }
}
