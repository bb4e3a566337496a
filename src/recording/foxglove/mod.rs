//! The Foxglove sink, through the Foxglove SDK: one writer thread logs every sample on the
//! run's own Foxglove context, whose sinks are an MCAP file (protobuf, zstd chunks) and a
//! WebSocket server for the Foxglove app's live view. The 3D scene uses Foxglove's schemas;
//! our per-vehicle channels, the scenario and the summary use schemas derived from our types.
//!
//! Channels: `/tf` (`foxglove.FrameTransforms`), `/scene` (bodies and plans),
//! `/scene/obstacles`, `/scene/links` (`foxglove.SceneUpdate`), `/scenario`,
//! `/vehicles/N/state`, `/vehicles/N/setpoint`, `/vehicles/N/plan`, `/summary`.

pub mod live;
pub mod messages;
pub mod scene;
mod sink;
mod typed;
mod writer;

pub use sink::FoxgloveSink;
pub use writer::{Targets, WriterThread};
