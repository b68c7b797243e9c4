//! nomopp-view: a live browser view of a nomopp fleet on zenoh. It subscribes to the whole
//! key space of a prefix (maps, obstacles, robot states, Replans, schedules, planner
//! liveliness, planner status) and serves one page that draws it, updated over server-sent
//! events (docs/view.md).
//!
//! # Layout
//! - [`limits`]: what the view accepts ([`ViewLimits`]) and the refusals by reason.
//! - [`fleet`]: what it knows (maps, robots, plans, Replans, obstacles, planners) and its
//!   JSON snapshot and live frames.
//! - [`ingest`]: the zenoh subscribers, gets and liveliness that feed the fleet.
//! - [`web`]: the HTTP routes (page, `/events`, `/api/state`, map cells).
//! - [`cli`]: the `view` flags ([`ViewArgs`]) shared by `planner-service view` and
//!   `sim-client run --view`.
//!
//! ```no_run
//! # async fn demo(session: zenoh::Session) -> Result<(), nomopp_view::ViewError> {
//! let settings = nomopp_view::ViewSettings { http: "127.0.0.1:8090".parse().unwrap(), ..Default::default() };
//! let view = nomopp_view::View::start(&session, settings).await?;
//! println!("open {}", view.url());
//! // ... later
//! view.stop().await;
//! # Ok(()) }
//! ```
#![deny(missing_docs)]

pub mod cli;
pub mod fleet;
pub mod ingest;
pub mod limits;
pub mod web;

pub use cli::ViewArgs;
pub use fleet::{Fleet, Lifetimes};
pub use ingest::{IngestSettings, SharedFleet};
pub use limits::ViewLimits;

use std::future::Future;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::watch;
use tokio::task::JoinHandle;

/// Why the view could not run.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// A zenoh call failed.
    #[error("zenoh: {what}: {message}")]
    Zenoh {
        /// What was being done.
        what: &'static str,
        /// zenoh's message.
        message: String,
    },
    /// The HTTP address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Bad settings.
    #[error("{0}")]
    Settings(String),
}

/// Everything the view needs.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewSettings {
    /// Key prefix.
    pub prefix: String,
    /// HTTP address (port 0: any free port, see [`View::addr`]).
    pub http: SocketAddr,
    /// Limits on what is kept.
    pub limits: ViewLimits,
    /// How long silent robots, obstacles and planners are kept.
    pub lifetimes: Lifetimes,
    /// Late-joiner and status gets.
    pub ingest: IngestSettings,
    /// Period of the live stream's frames.
    pub update_every: Duration,
}

impl Default for ViewSettings {
    fn default() -> Self {
        ViewSettings {
            prefix: nomopp_proto::keys::DEFAULT_PREFIX.to_string(),
            http: SocketAddr::from(([127, 0, 0, 1], 8090)),
            limits: ViewLimits::default(),
            lifetimes: Lifetimes::default(),
            ingest: IngestSettings::default(),
            update_every: Duration::from_millis(66),
        }
    }
}

/// A running view: its subscribers on a session and its HTTP server.
pub struct View {
    addr: SocketAddr,
    fleet: SharedFleet,
    ingest: Option<ingest::Ingest>,
    closing: watch::Sender<bool>,
    clients: Arc<watch::Sender<usize>>,
    server: Option<JoinHandle<std::io::Result<()>>>,
}

impl View {
    /// Subscribes on `session` and starts serving on `settings.http`.
    ///
    /// # Errors
    /// [`ViewError`] when a declaration fails or the address cannot be bound.
    pub async fn start(session: &zenoh::Session, settings: ViewSettings) -> Result<View, ViewError> {
        if !settings.update_every.as_secs_f64().is_normal() {
            return Err(ViewError::Settings("the update period must be positive".into()));
        }
        let listener = tokio::net::TcpListener::bind(settings.http).await.map_err(|source| ViewError::Bind { addr: settings.http, source })?;
        let addr = listener.local_addr().map_err(|source| ViewError::Bind { addr: settings.http, source })?;
        let fleet: SharedFleet = Arc::new(Mutex::new(Fleet::new(&settings.prefix, settings.limits, settings.lifetimes)));
        let ingest = ingest::Ingest::start(session, fleet.clone(), settings.ingest).await?;
        let (closing, closed) = watch::channel(false);
        let clients = Arc::new(watch::Sender::new(0));
        let app = web::router(fleet.clone(), settings.update_every, closed.clone(), clients.clone());
        let mut until = closed;
        let server = tokio::spawn(async move {
            axum::serve(listener, app)
                .with_graceful_shutdown(async move {
                    let _ = until.wait_for(|c| *c).await;
                })
                .await
        });
        tracing::info!(url = %format!("http://{addr}/"), prefix = %settings.prefix, "view ready");
        Ok(View { addr, fleet, ingest: Some(ingest), closing, clients, server: Some(server) })
    }

    /// The address the server listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// `http://{addr}/`.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// The number of open live streams (pages), as it changes.
    pub fn clients(&self) -> watch::Receiver<usize> {
        self.clients.subscribe()
    }

    /// The fleet the view draws.
    pub fn fleet(&self) -> &SharedFleet {
        &self.fleet
    }

    /// Stops serving (open pages see their stream end) and undeclares the subscribers.
    pub async fn stop(mut self) {
        let _ = self.closing.send(true);
        self.ingest.take();
        if let Some(server) = self.server.take() {
            match tokio::time::timeout(Duration::from_secs(5), server).await {
                Ok(Ok(Ok(()))) => {}
                Ok(Ok(Err(e))) => tracing::warn!(error = %e, "view server stopped with an error"),
                Ok(Err(e)) => tracing::warn!(error = %e, "view server task failed"),
                Err(_) => tracing::warn!("view server did not stop within 5 s"),
            }
        }
    }
}

impl Drop for View {
    fn drop(&mut self) {
        let _ = self.closing.send(true);
    }
}

/// Opens a session with `config`, runs a view until `shutdown` resolves, then stops it and
/// closes the session.
///
/// # Errors
/// [`ViewError`] when the session does not open or the view does not start.
pub async fn run(config: zenoh::Config, settings: ViewSettings, shutdown: impl Future<Output = ()>) -> Result<(), ViewError> {
    let session = zenoh::open(config).await.map_err(|e| ViewError::Zenoh { what: "open session", message: e.to_string() })?;
    let view = View::start(&session, settings).await?;
    shutdown.await;
    view.stop().await;
    let _ = session.close().await;
    Ok(())
}
