//! The live view: a Foxglove WebSocket server on the run's context. A client that connects
//! late still gets the scene's static parts: on each subscription to a static channel the
//! writer thread logs them again, to that client only.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelId, Context, SinkId, WebSocketServerHandle};

use crate::recording::RecordError;

/// What the server tells the run: the subscriptions made since the writer last looked
/// (the client's sink, the channel), and how many clients are connected.
#[derive(Default)]
pub struct Subscriptions {
    queued: Mutex<Vec<(SinkId, ChannelId)>>,
    clients: AtomicUsize,
}

impl Subscriptions {
    /// Takes the subscriptions queued so far.
    pub fn take(&self) -> Vec<(SinkId, ChannelId)> {
        std::mem::take(&mut *self.queued.lock().unwrap_or_else(|p| p.into_inner()))
    }

    /// Clients connected now (what the writer's owner reads, from its own thread).
    pub fn clients(&self) -> usize {
        self.clients.load(Ordering::Relaxed)
    }
}

impl ServerListener for Subscriptions {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if let Some(sink) = client.sink_id() {
            let mut q = self.queued.lock().unwrap_or_else(|p| p.into_inner());
            q.push((sink, channel.id()));
        }
    }

    fn on_client_connect(&self) {
        self.clients.fetch_add(1, Ordering::Relaxed);
    }

    fn on_client_disconnect(&self) {
        let _ = self
            .clients
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |n| n.checked_sub(1));
    }
}

/// A running server.
pub struct LiveServer {
    handle: Option<WebSocketServerHandle>,
    /// Where it listens (the port is the bound one when 0 was asked for).
    pub addr: SocketAddr,
    /// New subscriptions.
    pub subscriptions: Arc<Subscriptions>,
}

impl LiveServer {
    /// Starts a server on `addr` for the channels of `ctx`.
    pub fn start(ctx: &Arc<Context>, addr: SocketAddr, name: &str) -> Result<Self, RecordError> {
        let subscriptions = Arc::new(Subscriptions::default());
        let handle = ctx
            .websocket_server()
            .name(format!("quadswarm: {name}"))
            .bind(addr.ip().to_string(), addr.port())
            .listener(subscriptions.clone())
            .start_blocking()
            .map_err(|e| RecordError::Live {
                addr: addr.to_string(),
                message: e.to_string(),
            })?;
        let addr = SocketAddr::new(addr.ip(), handle.port());
        Ok(Self {
            handle: Some(handle),
            addr,
            subscriptions,
        })
    }

    /// Stops the server, waiting for its clients to be sent what was logged.
    pub fn stop(&mut self) {
        if let Some(h) = self.handle.take() {
            h.stop().wait_blocking();
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.stop();
    }
}
