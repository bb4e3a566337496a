//! The 3D scene in Foxglove's own schemas: frame transforms of the bodies, scene entities for
//! the bodies, obstacles and danger shells, plans and formation links.

use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, Duration, FrameTransform, FrameTransforms, LinePrimitive,
    Point3, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, line_primitive,
};
use glam::{DQuat, DVec3};

use super::messages::v3;
use crate::recording::RunContext;
use crate::recording::sample::Sample;

/// The world frame every other frame hangs from.
pub const WORLD: &str = "world";

/// A vehicle's body frame.
pub fn vehicle_frame(id: u32) -> String {
    format!("vehicle/{id}")
}

/// A sample time \[ns\] as a Foxglove timestamp.
pub fn stamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn quat(q: DQuat) -> Quaternion {
    Quaternion {
        x: q.x,
        y: q.y,
        z: q.z,
        w: q.w,
    }
}

fn pose(at: DVec3, q: DQuat) -> Option<Pose> {
    Some(Pose {
        position: Some(v3(at)),
        orientation: Some(quat(q)),
    })
}

fn point(p: DVec3) -> Point3 {
    Point3 {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

/// An entity that lives until it is replaced (lifetime zero).
fn entity(ns: u64, id: String, frame: String) -> SceneEntity {
    SceneEntity {
        timestamp: Some(stamp(ns)),
        frame_id: frame,
        id,
        lifetime: Some(Duration::new(0, 0)),
        ..Default::default()
    }
}

fn sphere(center: DVec3, diameter: f64, color: Option<Color>) -> SpherePrimitive {
    SpherePrimitive {
        pose: pose(center, DQuat::IDENTITY),
        size: Some(v3(DVec3::splat(diameter))),
        color,
    }
}

/// `/scene/obstacles`: each obstacle, with its danger shell (`danger_m` beyond its surface)
/// when `danger_m` is positive.
pub fn obstacles(context: &RunContext, danger_m: f64) -> SceneUpdate {
    let entities = context
        .obstacles
        .iter()
        .enumerate()
        .map(|(k, o)| {
            let mut e = entity(0, format!("obstacle/{k}"), WORLD.into());
            e.spheres.push(sphere(
                o.center_m,
                2.0 * o.radius_m,
                color(0.8, 0.3, 0.2, 0.9),
            ));
            if danger_m > 0.0 {
                let d = 2.0 * (o.radius_m + danger_m);
                e.spheres
                    .push(sphere(o.center_m, d, color(1.0, 0.6, 0.1, 0.12)));
            }
            e
        })
        .collect();
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// A vehicle's body (a flat box and an arrow along its thrust axis), locked to its frame so it
/// follows `/tf` without being sent again.
pub fn body(ns: u64, id: u32) -> SceneEntity {
    let frame = vehicle_frame(id);
    let mut e = entity(ns, frame.clone(), frame);
    e.frame_locked = true;
    e.cubes.push(CubePrimitive {
        pose: pose(DVec3::ZERO, DQuat::IDENTITY),
        size: Some(v3(DVec3::new(0.42, 0.42, 0.06))),
        color: color(0.2, 0.5, 0.9, 1.0),
    });
    e.arrows.push(ArrowPrimitive {
        pose: pose(DVec3::ZERO, DQuat::from_rotation_arc(DVec3::X, DVec3::Z)),
        shaft_length: 0.3,
        shaft_diameter: 0.02,
        head_length: 0.08,
        head_diameter: 0.05,
        color: color(0.1, 0.9, 0.3, 1.0),
    });
    e
}

/// `/tf`: every vehicle's body frame in the world frame, in one message, written over `out`
/// (the writer keeps one: its frame names are copied only when the vehicles change);
/// `frames[k]` is [`vehicle_frame`] of id k.
pub fn fill_transforms(out: &mut FrameTransforms, sample: &Sample, frames: &[String]) {
    let timestamp = Some(stamp(sample.ns));
    out.transforms.truncate(sample.vehicles.len());
    for (k, v) in sample.vehicles.iter().enumerate() {
        if k == out.transforms.len() {
            out.transforms.push(FrameTransform {
                parent_frame_id: WORLD.into(),
                ..Default::default()
            });
        }
        let t = &mut out.transforms[k];
        let frame = &frames[v.id as usize];
        if t.child_frame_id != *frame {
            t.child_frame_id.clone_from(frame);
        }
        t.timestamp = timestamp;
        t.translation = Some(v3(v.state.position));
        t.rotation = Some(quat(v.state.orientation()));
    }
}

fn line(kind: line_primitive::Type, points: Vec<Point3>, c: Option<Color>) -> LinePrimitive {
    LinePrimitive {
        r#type: kind as i32,
        pose: pose(DVec3::ZERO, DQuat::IDENTITY),
        thickness: 0.03,
        scale_invariant: false,
        points,
        color: c,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// The plans made since the last sample, as line strips from each start position (entity
/// `plan/N` replaces the vehicle's previous plan); none when no plan is new.
pub fn plans(sample: &Sample) -> Option<SceneUpdate> {
    let entities: Vec<SceneEntity> = sample
        .vehicles
        .iter()
        .filter_map(|v| {
            let p = v.plan.as_ref().filter(|p| p.new)?;
            let points = std::iter::once(p.start_position)
                .chain(p.positions.iter().copied())
                .map(point)
                .collect();
            let mut e = entity(sample.ns, format!("plan/{}", v.id), WORLD.into());
            let kind = line_primitive::Type::LineStrip;
            e.lines.push(line(kind, points, color(1.0, 0.8, 0.1, 1.0)));
            Some(e)
        })
        .collect();
    (!entities.is_empty()).then_some(SceneUpdate {
        deletions: Vec::new(),
        entities,
    })
}

/// `/scene/links`: one entity per formation (`formation/F`) with a segment from its leader
/// (slot 0) to each follower; none when no formation has a leader and a follower.
pub fn links(sample: &Sample) -> Option<SceneUpdate> {
    let mut leaders: Vec<Option<DVec3>> = Vec::new();
    for v in sample.vehicles.iter().filter(|v| v.slot == 0) {
        if leaders.len() <= v.formation && v.formation < sample.vehicles.len() {
            leaders.resize(v.formation + 1, None);
        }
        if let Some(l) = leaders.get_mut(v.formation) {
            *l = Some(v.state.position);
        }
    }
    let mut segments: Vec<Vec<Point3>> = vec![Vec::new(); leaders.len()];
    for v in sample.vehicles.iter().filter(|v| v.slot != 0) {
        if let Some(&Some(leader)) = leaders.get(v.formation) {
            segments[v.formation].extend([point(leader), point(v.state.position)]);
        }
    }
    let entities: Vec<SceneEntity> = segments
        .into_iter()
        .enumerate()
        .filter(|(_, s)| !s.is_empty())
        .map(|(f, points)| {
            let mut e = entity(sample.ns, format!("formation/{f}"), WORLD.into());
            let kind = line_primitive::Type::LineList;
            let mut l = line(kind, points, color(0.6, 0.6, 0.7, 0.6));
            l.thickness = 0.01;
            e.lines.push(l);
            e
        })
        .collect();
    (!entities.is_empty()).then_some(SceneUpdate {
        deletions: Vec::new(),
        entities,
    })
}
