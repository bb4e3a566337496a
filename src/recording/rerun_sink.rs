//! The rerun sink: hands each sample to the logger thread (`recording::rerun_logger`), which
//! first logs the static scene and the default blueprint.

use std::any::Any;
use std::sync::Arc;

use glam::DVec3;
use rerun::RecordingStream;

use super::rerun_logger::RerunThread;
use super::sample::Sample;
use super::{RecordError, Sink};
use crate::resources::ObstacleList;
use crate::summary::Summary;

/// The open rerun stream and its logger thread.
pub struct RerunSink {
    thread: RerunThread,
    error: Option<String>,
}

/// What the rerun sink logs once, before the first sample.
#[derive(Debug, Clone, Default)]
pub struct StaticScene {
    /// The obstacles (also what the clearances are measured to).
    pub obstacles: ObstacleList,
    /// Their danger shells' distance l_D beyond the surface \[m\], if drawn.
    pub danger_m: Option<f64>,
    /// Each formation's leader reference path, as points.
    pub paths: Vec<Vec<DVec3>>,
}

impl RerunSink {
    /// A sink over `stream` (file, viewer, or memory). The logger thread sends the default
    /// blueprint and `scene` before the first sample, so the simulation does not wait for
    /// them (about 2 ms, mostly the blueprint's views).
    pub fn new(stream: RecordingStream, scene: StaticScene) -> Result<Self, RecordError> {
        let thread = RerunThread::start(stream, scene)
            .map_err(|e| RecordError::Rerun(format!("cannot start the logger thread: {e}")))?;
        Ok(Self {
            thread,
            error: None,
        })
    }
}

impl Sink for RerunSink {
    fn write(&mut self, sample: &Arc<Sample>) {
        if !self.thread.send(sample.clone()) {
            self.error
                .get_or_insert_with(|| "the rerun logger stopped early".into());
        }
    }

    /// Hands the last samples to the logger thread, which logs them and flushes the stream.
    fn begin_finish(&mut self, _: &Summary) {
        self.thread.close();
    }

    /// Waits for the logger thread: everything is flushed when this returns.
    fn finish(mut self: Box<Self>, _: &Summary) -> Result<(), RecordError> {
        let result = self.thread.finish();
        match (result, self.error.take()) {
            (Err(e), _) | (Ok(()), Some(e)) => Err(RecordError::Rerun(e)),
            (Ok(()), None) => Ok(()),
        }
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

fn f3(v: DVec3) -> [f32; 3] {
    v.as_vec3().to_array()
}

/// Logs the static scene: obstacles (and their danger shells), reference paths.
pub fn log_static_scene(
    rec: &RecordingStream,
    obstacles: &ObstacleList,
    danger_m: Option<f64>,
    paths: &[Vec<DVec3>],
) {
    let centers: Vec<[f32; 3]> = obstacles.0.iter().map(|o| f3(o.center)).collect();
    let radii: Vec<f32> = obstacles.0.iter().map(|o| o.radius as f32).collect();
    if !centers.is_empty() {
        let _ = rec.log_static(
            "world/obstacles",
            &rerun::Ellipsoids3D::from_centers_and_radii(centers.clone(), radii.clone())
                .with_colors([rerun::Color::from_rgb(200, 80, 50)])
                .with_fill_mode(rerun::FillMode::Solid),
        );
        if let Some(d) = danger_m {
            let shell: Vec<f32> = radii.iter().map(|r| r + d as f32).collect();
            let _ = rec.log_static(
                "world/obstacles/danger",
                &rerun::Ellipsoids3D::from_centers_and_radii(centers, shell)
                    .with_colors([rerun::Color::from_unmultiplied_rgba(255, 160, 30, 60)]),
            );
        }
    }
    for (k, p) in paths.iter().enumerate() {
        let pts: Vec<[f32; 3]> = p.iter().map(|v| f3(*v)).collect();
        let _ = rec.log_static(
            format!("world/reference/{k}/path"),
            &rerun::LineStrips3D::new([pts]).with_colors([rerun::Color::from_rgb(120, 120, 120)]),
        );
    }
}

/// Sends the default layout: the 3D view beside the paper's plots.
pub fn send_blueprint(rec: &RecordingStream) {
    use rerun::blueprint::components::{PanelState, PlayState};
    use rerun::blueprint::{
        Blueprint, BlueprintActivation, BlueprintOpts, BlueprintPanel, Horizontal, SelectionPanel,
        Spatial3DView, TimePanel, TimeSeriesView, Vertical,
    };
    let plots = Vertical::new([
        TimeSeriesView::new("roll / pitch and set-points [deg]")
            .with_origin("plots/attitude")
            .into(),
        TimeSeriesView::new("inter-vehicle distance [m]")
            .with_contents(["plots/pair_distance_m/**", "plots/nearest_vehicle_m/**"])
            .into(),
        TimeSeriesView::new("obstacle clearance [m]")
            .with_origin("plots/obstacle_clearance_m")
            .into(),
        TimeSeriesView::new("formation error [m]")
            .with_origin("plots/formation_error_m")
            .into(),
        TimeSeriesView::new("planner")
            .with_origin("plots/planner")
            .into(),
    ]);
    let root = Horizontal::new([
        Spatial3DView::new("swarm").with_origin("world").into(),
        plots.into(),
    ])
    .with_column_shares([0.6, 0.4]);
    // The views get the room (the side panels start collapsed, one click away); the time
    // panel shows `sim_time` and follows the newest data, so an opened file shows the whole
    // run and a live stream its present.
    let blueprint = Blueprint::new(root)
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_timeline("sim_time")
                .with_play_state(PlayState::Following),
        );
    let opts = BlueprintOpts {
        blueprint,
        activation: BlueprintActivation {
            make_active: true,
            make_default: true,
        },
    };
    let _ = rec.send_blueprint_opts(&opts);
}
