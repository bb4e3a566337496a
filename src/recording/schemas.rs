//! JSON schemas of the MCAP channels (`jsonschema` encoding): ours, and the Foxglove
//! `FrameTransform` and `SceneUpdate` schemas with Foxglove's published field names, so the
//! Foxglove 3D panel works without configuration.

/// `quadswarm.VehicleState`.
pub const VEHICLE_STATE: &str = r#"{
  "title": "quadswarm.VehicleState",
  "type": "object",
  "properties": {
    "t_s": {"type": "number"},
    "vehicle": {"type": "integer"},
    "position_m": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
    "velocity_mps": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
    "attitude_rad": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3, "description": "roll, pitch, yaw (ZYX)"},
    "rates_radps": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
    "rotor_speeds_radps": {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4},
    "formation": {"type": "integer", "description": "index into /scenario formations"},
    "slot": {"type": "integer", "description": "slot in the formation, 0 = leader"},
    "slot_offset_m": {"type": "array", "items": {"type": ["number", "null"]}, "minItems": 3, "maxItems": 3, "description": "the slot's current offset from the leader"}
  },
  "required": ["t_s", "vehicle", "position_m", "velocity_mps", "attitude_rad", "rates_radps", "rotor_speeds_radps", "formation", "slot"]
}"#;

/// `quadswarm.Setpoint`.
pub const SETPOINT: &str = r#"{
  "title": "quadswarm.Setpoint",
  "type": "object",
  "properties": {
    "t_s": {"type": "number"},
    "vehicle": {"type": "integer"},
    "reference_position_m": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
    "reference_velocity_mps": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
    "reference_acceleration_mps2": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
    "thrust_n": {"type": "number"},
    "attitude_setpoint_rad": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
    "torques": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3, "description": "U2 [N], U3 [N], U4 [N m] commanded"}
  },
  "required": ["t_s", "vehicle", "reference_position_m", "thrust_n", "attitude_setpoint_rad", "torques"]
}"#;

/// `quadswarm.Plan`.
pub const PLAN: &str = r#"{
  "title": "quadswarm.Plan",
  "type": "object",
  "properties": {
    "t_s": {"type": "number"},
    "vehicle": {"type": "integer"},
    "outcome": {"type": "string", "enum": ["closed_form", "solved", "shifted_previous", "brake"]},
    "start_position_m": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
    "positions_m": {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}},
    "accelerations_mps2": {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}},
    "term_costs": {"type": "object", "description": "each planner term's cost at this plan, by name"},
    "slack_m": {"type": "object", "description": "largest violation of this plan's soft rows by kind of row [m]: 0 where every row held", "properties": {"vehicle": {"type": "number"}, "obstacle": {"type": "number"}, "ground": {"type": "number"}, "other": {"type": "number"}}},
    "solve_time_us": {"type": ["number", "null"], "description": "wall time of the solve that made this plan [µs]"}
  },
  "required": ["t_s", "vehicle", "outcome", "start_position_m", "positions_m", "accelerations_mps2"]
}"#;

/// `quadswarm.Scenario`: what the samples need to be read on their own (written once, t = 0).
pub const SCENARIO: &str = r#"{
  "title": "quadswarm.Scenario",
  "type": "object",
  "properties": {
    "name": {"type": "string"},
    "obstacles": {"type": "array", "items": {"type": "object", "properties": {
      "center_m": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
      "radius_m": {"type": "number"}}, "required": ["center_m", "radius_m"]}},
    "obstacle_min_m": {"type": "number", "description": "l_M"},
    "obstacle_danger_m": {"type": "number", "description": "l_D"},
    "vehicle_min_m": {"type": "number", "description": "d_M (pairs keep 2 d_M)"},
    "vehicle_danger_m": {"type": "number", "description": "d_D (pair penalty below 2 d_D)"},
    "formations": {"type": "array", "items": {"type": "object", "properties": {
      "offsets_m": {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}},
      "path_m": {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}}},
      "required": ["offsets_m", "path_m"]}}
  },
  "required": ["name", "obstacles", "obstacle_min_m", "obstacle_danger_m", "vehicle_min_m", "vehicle_danger_m", "formations"]
}"#;

/// `quadswarm.Summary`: the run summary (see docs/scenario.md).
pub const SUMMARY: &str = r#"{
  "title": "quadswarm.Summary",
  "type": "object",
  "properties": {
    "scenario": {"type": "string"},
    "vehicles": {"type": "integer"},
    "sim_time_s": {"type": "number"},
    "collisions": {"type": "object"}
  },
  "required": ["scenario", "vehicles", "sim_time_s", "collisions"]
}"#;

const TIME: &str = r#"{"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}, "required": ["sec", "nsec"]}"#;
const VECTOR3: &str = r#"{"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}, "required": ["x", "y", "z"]}"#;
const QUATERNION: &str = r#"{"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}, "required": ["x", "y", "z", "w"]}"#;
const COLOR: &str = r#"{"type": "object", "properties": {"r": {"type": "number", "minimum": 0, "maximum": 1}, "g": {"type": "number", "minimum": 0, "maximum": 1}, "b": {"type": "number", "minimum": 0, "maximum": 1}, "a": {"type": "number", "minimum": 0, "maximum": 1}}, "required": ["r", "g", "b", "a"]}"#;

fn pose() -> String {
    format!(
        r#"{{"type": "object", "properties": {{"position": {VECTOR3}, "orientation": {QUATERNION}}}, "required": ["position", "orientation"]}}"#
    )
}

/// `foxglove.FrameTransform`.
pub fn frame_transform() -> String {
    format!(
        r#"{{
  "title": "foxglove.FrameTransform",
  "description": "A transform between two reference frames in 3D space",
  "type": "object",
  "properties": {{
    "timestamp": {TIME},
    "parent_frame_id": {{"type": "string"}},
    "child_frame_id": {{"type": "string"}},
    "translation": {VECTOR3},
    "rotation": {QUATERNION}
  }},
  "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"]
}}"#
    )
}

/// `foxglove.SceneUpdate` (spheres, cubes, arrows and line strips are what we emit; the other
/// primitive arrays are declared so Foxglove's readers find the fields they expect).
pub fn scene_update() -> String {
    let pose = pose();
    let sphere = format!(
        r#"{{"type": "object", "properties": {{"pose": {pose}, "size": {VECTOR3}, "color": {COLOR}}}, "required": ["pose", "size", "color"]}}"#
    );
    let cube = sphere.clone();
    let arrow = format!(
        r#"{{"type": "object", "properties": {{"pose": {pose}, "shaft_length": {{"type": "number"}}, "shaft_diameter": {{"type": "number"}}, "head_length": {{"type": "number"}}, "head_diameter": {{"type": "number"}}, "color": {COLOR}}}, "required": ["pose", "shaft_length", "shaft_diameter", "head_length", "head_diameter", "color"]}}"#
    );
    let line = format!(
        r#"{{"type": "object", "properties": {{"type": {{"type": "integer", "enum": [0, 1, 2], "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"}}, "pose": {pose}, "thickness": {{"type": "number"}}, "scale_invariant": {{"type": "boolean"}}, "points": {{"type": "array", "items": {VECTOR3}}}, "color": {COLOR}, "colors": {{"type": "array", "items": {COLOR}}}, "indices": {{"type": "array", "items": {{"type": "integer", "minimum": 0}}}}}}, "required": ["type", "pose", "thickness", "scale_invariant", "points", "color", "colors", "indices"]}}"#
    );
    let any_array = r#"{"type": "array", "items": {"type": "object"}}"#;
    let entity = format!(
        r#"{{"type": "object", "properties": {{
      "timestamp": {TIME}, "frame_id": {{"type": "string"}}, "id": {{"type": "string"}}, "lifetime": {TIME},
      "frame_locked": {{"type": "boolean"}}, "metadata": {{"type": "array", "items": {{"type": "object", "properties": {{"key": {{"type": "string"}}, "value": {{"type": "string"}}}}, "required": ["key", "value"]}}}},
      "arrows": {{"type": "array", "items": {arrow}}}, "cubes": {{"type": "array", "items": {cube}}}, "spheres": {{"type": "array", "items": {sphere}}},
      "cylinders": {any_array}, "lines": {{"type": "array", "items": {line}}}, "triangles": {any_array}, "texts": {any_array}, "models": {any_array}
    }}, "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"]}}"#
    );
    let deletion = format!(
        r#"{{"type": "object", "properties": {{"timestamp": {TIME}, "type": {{"type": "integer", "enum": [0, 1]}}, "id": {{"type": "string"}}}}, "required": ["timestamp", "type", "id"]}}"#
    );
    format!(
        r#"{{
  "title": "foxglove.SceneUpdate",
  "description": "An update to the entities displayed in a 3D scene",
  "type": "object",
  "properties": {{
    "deletions": {{"type": "array", "items": {deletion}}},
    "entities": {{"type": "array", "items": {entity}}}
  }},
  "required": ["deletions", "entities"]
}}"#
    )
}
