//! Building and running a simulation headless: each `App::update` is one base tick.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bevy_app::prelude::*;
use bevy_tasks::{ComputeTaskPool, TaskPoolBuilder};

use crate::resources::{
    ExtraPlannerTerms, Parallelism, PlannerTermRegistry, PlannerTerms, SimClock,
};
use crate::scenario::{ScenarioError, ValidScenario};
use crate::summary::Summary;

/// Options of one run that are not part of the scenario.
#[derive(Debug, Clone, Default)]
pub struct SimOptions {
    /// Override of `sim.duration_s`.
    pub duration_s: Option<f64>,
    /// Worker threads for the per-vehicle loops (default: all cores). The pool is
    /// process-wide: the first simulation in a process fixes it.
    pub threads: Option<usize>,
    /// Vehicle counts from which the per-vehicle stages run in parallel (default: measured
    /// thresholds, [`Parallelism::default`]).
    pub parallelism: Option<Parallelism>,
}

/// Creates the process-wide task pool (the planner's) and vehicle pool (the per-tick stages,
/// [`crate::parallel::VehiclePool`]) with `threads` threads, if they do not exist yet.
pub fn init_task_pool(threads: Option<usize>) {
    crate::parallel::VehiclePool::global(threads);
    ComputeTaskPool::get_or_init(|| {
        let mut b = TaskPoolBuilder::new().thread_name("quadswarm".into());
        if let Some(n) = threads {
            b = b.num_threads(n.max(1));
        }
        b.build()
    });
}

/// A simulation: the bevy `App` plus run bookkeeping.
pub struct Simulation {
    app: App,
    scenario: ValidScenario,
    total_ticks: u64,
    wall: Duration,
    live_addr: Option<std::net::SocketAddr>,
    /// The fault systems are out of the schedule until something puts them in play.
    fault_systems_out: bool,
}

impl Simulation {
    /// Builds the app for a validated scenario with the default plugins.
    pub fn new(scenario: &ValidScenario, options: &SimOptions) -> Result<Self, ScenarioError> {
        Self::with_plugins(scenario, options, |_| {})
    }

    /// Builds the app, lets `setup` add plugins of its own (planner terms, sinks, systems),
    /// then resolves the scenario's `[[planner.terms]]` against the registered terms: an
    /// unknown name or a bad parameter is an error.
    pub fn with_plugins(
        scenario: &ValidScenario,
        options: &SimOptions,
        setup: impl FnOnce(&mut App),
    ) -> Result<Self, ScenarioError> {
        let mut sim = Self::build(scenario, options);
        setup(&mut sim.app);
        if scenario.planner_enabled {
            sim.resolve_terms()?;
        }
        Ok(sim)
    }

    fn resolve_terms(&mut self) -> Result<(), ScenarioError> {
        let world = self.app.world_mut();
        let registry = world
            .remove_resource::<PlannerTermRegistry>()
            .unwrap_or_default();
        let built = registry.0.build(self.scenario.planner_terms.as_deref());
        world.insert_resource(registry);
        let mut terms = built.map_err(|(key, message)| {
            if message.starts_with("planner.terms[") {
                ScenarioError::Parse(message)
            } else {
                ScenarioError::invalid(key, message)
            }
        })?;
        if let Some(extra) = world.remove_resource::<ExtraPlannerTerms>() {
            terms.extend(extra.0);
        }
        world.insert_resource(PlannerTerms(terms));
        Ok(())
    }

    fn build(scenario: &ValidScenario, options: &SimOptions) -> Self {
        init_task_pool(options.threads);
        let r = scenario.rates;
        let dt = scenario.dt_s;
        let mut app = App::empty();
        app.insert_resource(options.parallelism.unwrap_or_default());
        app.add_plugins(crate::plugins::SimulationPlugins {
            scenario: scenario.clone(),
        });
        let total_ticks = match options.duration_s {
            Some(d) => (d / dt).round() as u64,
            None => r.total_ticks,
        };
        Self {
            app,
            scenario: scenario.clone(),
            total_ticks,
            wall: Duration::ZERO,
            live_addr: None,
            fault_systems_out: false,
        }
    }

    /// The app, to add plugins or inspect the world.
    pub fn app_mut(&mut self) -> &mut App {
        &mut self.app
    }

    /// The world, read-only.
    pub fn world(&self) -> &bevy_ecs::world::World {
        self.app.world()
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &ValidScenario {
        &self.scenario
    }

    /// Ticks the run will take in all.
    pub fn total_ticks(&self) -> u64 {
        self.total_ticks
    }

    /// Ticks done so far.
    pub fn tick(&self) -> u64 {
        self.app.world().resource::<SimClock>().tick
    }

    /// Finishes plugin setup; called by the first step.
    fn ensure_ready(&mut self) {
        if self.app.plugins_state() == bevy_app::PluginsState::Ready {
            self.app.finish();
            self.app.cleanup();
            self.fault_systems_out = take_out_fault_systems(self.app.world_mut());
        }
    }

    /// Runs one base tick.
    pub fn step(&mut self) {
        self.step_n(1);
    }

    /// Runs `n` ticks.
    pub fn step_n(&mut self, n: u64) {
        self.run_ticks(n, None);
    }

    /// Runs up to `n` ticks of [`SimStep`](crate::plugins::SimStep) with the schedule taken
    /// out of the world once (what `App::update` does per tick: run the schedule, clear change
    /// trackers — the app has no sub-apps), stopping early once `stop` is set (checked every
    /// tick). Returns the ticks run.
    fn run_ticks(&mut self, n: u64, stop: Option<&AtomicBool>) -> u64 {
        self.ensure_ready();
        let started = Instant::now();
        let mut done = 0;
        let mut fault_systems_out = self.fault_systems_out;
        self.app
            .world_mut()
            .schedule_scope(crate::plugins::SimStep, |world, schedule| {
                while done < n && !stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                    if fault_systems_out && faults_in_play(world) {
                        crate::plugins::add_fault_systems(schedule);
                        fault_systems_out = false;
                    }
                    schedule.run(world);
                    world.clear_trackers();
                    done += 1;
                }
            });
        self.fault_systems_out = fault_systems_out;
        self.wall += started.elapsed();
        done
    }

    /// Runs to the end, or until `stop` is set (checked every tick); `progress` is called
    /// with (ticks done, total) every 500 ticks. Returns whether the run was stopped early.
    pub fn run(&mut self, stop: Option<&AtomicBool>, mut progress: impl FnMut(u64, u64)) -> bool {
        while self.tick() < self.total_ticks {
            if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                return true;
            }
            // Up to the next multiple of 500 ticks (the progress callback's period).
            let t = self.tick();
            let chunk = (500 - t % 500).min(self.total_ticks - t);
            self.run_ticks(chunk, stop);
            let t = self.tick();
            if t.is_multiple_of(500) {
                progress(t, self.total_ticks);
            }
        }
        false
    }

    /// Wall time spent stepping.
    pub fn wall_time(&self) -> Duration {
        self.wall
    }

    /// Adds the sinks `opts` asks for (rerun file or viewer, MCAP and the live view, figures;
    /// `recording::open_sinks`) and the real-time pacing. Call before the first step.
    pub fn record(
        &mut self,
        opts: &crate::recording::RecordOptions,
    ) -> Result<(), crate::recording::RecordError> {
        let every = opts.every_ticks(self.scenario.dt_s)?;
        let rate = crate::recording::RecordRate { every };
        for opened in crate::recording::open_sinks(opts, &self.scenario)? {
            self.live_addr = self.live_addr.or(opened.live_addr);
            self.app
                .add_plugins(crate::plugins::SinkPlugin::boxed(opened.sink, rate));
        }
        if opts.realtime {
            self.pace_realtime();
        }
        Ok(())
    }

    /// Adds a recording sink (one of ours or one of one's own), sampled every `rate.every`
    /// ticks (the first sink's rate holds for all). Call before the first step.
    pub fn add_sink(
        &mut self,
        sink: impl crate::recording::Sink,
        rate: crate::recording::RecordRate,
    ) {
        self.app
            .add_plugins(crate::plugins::SinkPlugin::new(sink, rate));
    }

    /// Paces the run to the wall clock from the next tick on (`run --realtime`).
    pub fn pace_realtime(&mut self) {
        use crate::systems::pace::{RealtimePace, pace_realtime};
        use bevy_ecs::schedule::IntoScheduleConfigs;
        if self.app.world().contains_resource::<RealtimePace>() {
            return;
        }
        self.app
            .insert_resource(RealtimePace::default())
            .add_systems(
                crate::plugins::SimStep,
                pace_realtime.in_set(crate::plugins::SimSystems::Record),
            );
    }

    /// The live view's address (the bound port when 0 was asked for), once
    /// [`Simulation::record`] has started it.
    pub fn live_addr(&self) -> Option<std::net::SocketAddr> {
        self.live_addr
    }

    /// Records to an already created rerun stream (a file, a viewer, or `memory()` in tests):
    /// its logger thread logs the static scene and the default blueprint first; samples every
    /// `rate.every` ticks.
    #[cfg(feature = "rerun")]
    pub fn add_rerun(
        &mut self,
        stream: rerun::RecordingStream,
        danger_shells: bool,
        rate: crate::recording::RecordRate,
    ) -> Result<(), crate::recording::RecordError> {
        let sink = crate::recording::rerun_on(stream, &self.scenario, danger_shells)?;
        self.add_sink(sink, rate);
        Ok(())
    }

    /// Ends the run: collects the summary, writes it to the MCAP file and finishes that file
    /// (summary section, indexes), and flushes the rerun stream. Call it on every exit path,
    /// an interrupted run included; errors are returned, never ignored.
    pub fn finish(&mut self) -> (Summary, Vec<crate::recording::RecordError>) {
        let summary = self.summary();
        let mut errors = Vec::new();
        let sinks = self
            .app
            .world_mut()
            .remove_resource::<crate::systems::record::Sinks>()
            .unwrap_or_default();
        let mut sinks = sinks.0;
        for sink in &mut sinks {
            sink.begin_finish(&summary);
        }
        for sink in sinks {
            if let Err(e) = sink.finish(&summary) {
                errors.push(e);
            }
        }
        (summary, errors)
    }

    /// A copy of the figure series collected so far (with `figures` recording on), complete
    /// up to the last sample; call before [`Simulation::finish`].
    #[cfg(feature = "figures")]
    pub fn figure_data(&self) -> Option<crate::figures::FigureData> {
        let sinks = self
            .app
            .world()
            .get_resource::<crate::systems::record::Sinks>()?;
        sinks
            .0
            .iter()
            .find_map(|s| s.as_any().downcast_ref::<crate::recording::FigureSink>())
            .map(|r| {
                let mut d = r.data.clone();
                d.finish();
                d
            })
    }

    /// The run's summary so far.
    pub fn summary(&mut self) -> Summary {
        let wall = self.wall;
        Summary::collect(self.app.world_mut(), &self.scenario, wall)
    }
}

fn faults_in_play(world: &bevy_ecs::world::World) -> bool {
    world
        .get_resource::<crate::resources::FaultsInPlay>()
        .is_some_and(|f| f.0)
}

/// Takes the [`FaultSystems`](crate::plugins::FaultSystems) out of the schedule when nothing
/// puts them in play yet, after the schedule with them is built (so that an ambiguity with
/// them is still found before the first tick); `run_ticks` puts them back before the first
/// tick that finds [`FaultsInPlay`](crate::resources::FaultsInPlay) set. Out of the schedule,
/// their six skipped systems and the sync point after `apply_faults` cost nothing a tick.
/// Returns whether they were taken out.
fn take_out_fault_systems(world: &mut bevy_ecs::world::World) -> bool {
    use bevy_ecs::schedule::ScheduleCleanupPolicy;
    if faults_in_play(world) {
        return false;
    }
    world
        .try_schedule_scope(crate::plugins::SimStep, |world, schedule| {
            schedule.initialize(world).is_ok()
                && schedule
                    .remove_systems_in_set(
                        crate::plugins::FaultSystems,
                        world,
                        ScheduleCleanupPolicy::RemoveSystemsOnly,
                    )
                    .is_ok()
        })
        .unwrap_or(false)
}
