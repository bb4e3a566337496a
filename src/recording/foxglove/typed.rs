//! A typed channel that encodes into the writer's own buffer.
//!
//! The SDK's `Channel<T>::log` encodes every message into a fresh 256 KiB stack buffer, one
//! capacity check per field written; at ~400 000 small messages a run that was a fifth of the
//! writer thread's instructions (callgrind, BENCHMARKS.md). Here each message is encoded into
//! one `Vec` the writer keeps, and the bytes go to the channel's sinks as they are: same
//! schema, same encoding, same sinks.

use std::marker::PhantomData;
use std::sync::Arc;

use foxglove::{ChannelId, Context, Encode, PartialMetadata, RawChannel, SinkId};

/// A channel of `T` (schema and encoding from `T`) on a context.
pub struct Typed<T> {
    raw: Arc<RawChannel>,
    _message: PhantomData<fn(&T)>,
}

impl<T: Encode> Typed<T> {
    /// Opens `topic` on `ctx` with `T`'s schema and message encoding.
    pub fn new(ctx: &Arc<Context>, topic: impl Into<String>) -> Self {
        Self {
            raw: ctx.channel_builder(topic).build::<T>().into_inner(),
            _message: PhantomData,
        }
    }

    /// The channel's id.
    pub fn id(&self) -> ChannelId {
        self.raw.id()
    }

    /// Whether any sink (the file, a subscribed client) takes this channel's messages.
    pub fn has_sinks(&self) -> bool {
        self.raw.has_sinks()
    }

    /// Logs `msg` with log time `ns` to every sink (or only `sink`), encoded in `buf`.
    pub fn log(&self, msg: &T, ns: u64, buf: &mut Vec<u8>, sink: Option<SinkId>) {
        buf.clear();
        // No `reserve(msg.encoded_len())` first: the encoders (the derive's and prost's)
        // compute the length themselves to check the room left, a `Vec` has all the room
        // there is, and `buf` keeps its capacity from message to message, so asking would
        // only walk every message twice. An encoder error is a message that cannot be
        // written, and is skipped like a full disk's write.
        if msg.encode(buf).is_ok() {
            let meta = PartialMetadata::with_log_time(ns);
            self.raw.log_with_meta_to_sink(buf, meta, sink);
        }
    }
}
