//! The figures sink: collects the series the figures are drawn from, and draws them when the
//! run ends, on a thread of its own while the other sinks finish.

use std::any::Any;
use std::path::PathBuf;
use std::sync::Arc;
use std::thread::JoinHandle;

use super::sample::Sample;
use super::{RecordError, Sink};
use crate::figures::{FigureData, FigureOptions, Marker, SolveSample, VehicleSample};
use crate::mpc::planner::PlanOutcome;
use crate::summary::Summary;

/// The series collected so far and where the figures go when the run ends.
pub struct FigureSink {
    /// The series.
    pub data: FigureData,
    /// Output folder.
    pub dir: PathBuf,
    /// Size and formats.
    pub options: FigureOptions,
    /// The drawing, once the run is over ([`Sink::begin_finish`]).
    drawing: Option<Drawing>,
}

/// Figures being drawn on their thread, or drawn already.
enum Drawing {
    Thread(JoinHandle<Result<(), String>>),
    Done(Result<(), String>),
}

impl FigureSink {
    /// An empty recorder writing into `dir`.
    pub fn new(data: FigureData, dir: PathBuf, options: FigureOptions) -> Self {
        Self {
            data,
            dir,
            options,
            drawing: None,
        }
    }

    /// Completes the series with every event of the run (those after the last sample too)
    /// and starts drawing them on a thread of its own.
    fn start_drawing(&mut self, summary: &Summary) {
        let empty = FigureData::new(self.data.context.clone());
        let mut data = std::mem::replace(&mut self.data, empty);
        data.events = summary.events.iter().map(marker).collect();
        data.finish();
        let job = Arc::new((data, self.dir.clone(), self.options));
        let draw = |job: &(FigureData, PathBuf, FigureOptions)| {
            crate::figures::render(&job.0, &job.1, &job.2)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        let theirs = Arc::clone(&job);
        let spawned = std::thread::Builder::new()
            .name("quadswarm-figures".into())
            .spawn(move || draw(&theirs));
        self.drawing = Some(match spawned {
            Ok(handle) => Drawing::Thread(handle),
            // No thread to be had: draw here.
            Err(_) => Drawing::Done(draw(&job)),
        });
    }
}

fn marker(e: &crate::resources::Event) -> Marker {
    Marker {
        t_s: e.time_s,
        label: e.what.clone(),
    }
}

impl Sink for FigureSink {
    /// Appends one sample of every vehicle, and the solve of every plan made since the last.
    fn write(&mut self, sample: &Arc<Sample>) {
        let d = &mut self.data;
        d.events.extend(sample.new_events.iter().map(marker));
        d.begin_sample(sample.t_s);
        for v in &sample.vehicles {
            let s = &v.state;
            d.push_vehicle(VehicleSample {
                id: v.id,
                formation: u32::try_from(v.formation).unwrap_or(u32::MAX),
                slot: v.slot as u32,
                slot_offset: v.slot_offset,
                position: s.position,
                attitude: s.attitude,
            });
            d.set_setpoint(v.id, v.attitude_setpoint, v.reference.position);
            if let Some(plan) = v.plan.as_ref().filter(|p| p.new)
                && plan.solve_time_us.is_finite()
            {
                d.push_solve(SolveSample {
                    t_s: plan.made_s,
                    vehicle: v.id,
                    time_us: plan.solve_time_us,
                    outcome: plan.outcome.unwrap_or(PlanOutcome::ClosedForm),
                });
            }
        }
    }

    /// Starts drawing the figures (with every event of the run, those after the last sample
    /// too) on a thread of its own.
    fn begin_finish(&mut self, summary: &Summary) {
        self.start_drawing(summary);
    }

    /// Waits for the figures (drawn from here if [`Sink::begin_finish`] was not called).
    fn finish(mut self: Box<Self>, summary: &Summary) -> Result<(), RecordError> {
        if self.drawing.is_none() {
            self.start_drawing(summary);
        }
        let drawn = match self.drawing.take() {
            Some(Drawing::Thread(handle)) => handle
                .join()
                .unwrap_or_else(|_| Err("the figures thread panicked".into())),
            Some(Drawing::Done(drawn)) => drawn,
            None => Err("the figures were not drawn".into()),
        };
        drawn.map_err(|message| RecordError::Figures {
            dir: self.dir.display().to_string(),
            message,
        })
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}
