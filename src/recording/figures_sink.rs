//! The figures sink: collects the series the figures are drawn from, and draws them when the
//! run ends.

use std::any::Any;
use std::path::PathBuf;
use std::sync::Arc;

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
}

impl FigureSink {
    /// An empty recorder writing into `dir`.
    pub fn new(data: FigureData, dir: PathBuf, options: FigureOptions) -> Self {
        Self { data, dir, options }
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

    /// Draws the figures (with every event of the run, those after the last sample too).
    fn finish(mut self: Box<Self>, summary: &Summary) -> Result<(), RecordError> {
        self.data.events = summary.events.iter().map(marker).collect();
        self.data.finish();
        crate::figures::render(&self.data, &self.dir, &self.options)
            .map(|_| ())
            .map_err(|e| RecordError::Figures {
                dir: self.dir.display().to_string(),
                message: e.to_string(),
            })
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}
