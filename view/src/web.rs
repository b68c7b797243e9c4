//! The HTTP side of the view (axum, HTTP/1): the page and its script and style (embedded
//! with `include_str!`), the `/api/state` snapshot, map cells, and the live stream of
//! frames over server-sent events on `/events`.
//!
//! | route | answer |
//! | --- | --- |
//! | `GET /` | the page |
//! | `GET /view.js`, `GET /view.css` | its script and style |
//! | `GET /events` | `text/event-stream`, one `data:` frame every update period |
//! | `GET /api/state` | the snapshot (docs/view.md) |
//! | `GET /api/maps/{id}/cells` | one byte per cell (0 free, 1 occupied, 2 unknown), row-major from the origin's row; headers `x-map-version`, `x-map-width`, `x-map-height` |
//! | `GET /api/hold?ms=N[&token=T]` | answers after N ms (at most 60 s), or as soon as `GET /api/release?token=T` is asked: the page holds its load event back with it (`?hold=N`, `?ready=...`, see view.js), so a headless browser's `--dump-dom` or `--screenshot` sees live updates |
use crate::ingest::{lock, SharedFleet};
use axum::extract::{Path, RawQuery, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use futures_util::stream::Stream;
use std::collections::HashMap;
use std::convert::Infallible;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::{oneshot, watch};

const PAGE: &str = include_str!("../page/index.html");
const SCRIPT: &str = include_str!("../page/view.js");
const STYLE: &str = include_str!("../page/view.css");

/// Most holds open at once.
const MAX_HOLDS: usize = 64;

#[derive(Clone)]
struct App {
    fleet: SharedFleet,
    update_every: Duration,
    closing: watch::Receiver<bool>,
    clients: Arc<watch::Sender<usize>>,
    holds: Arc<Mutex<HashMap<String, oneshot::Sender<()>>>>,
}

/// Counts an open live stream for as long as it lives.
struct ClientGuard(Arc<watch::Sender<usize>>);

impl ClientGuard {
    fn new(clients: Arc<watch::Sender<usize>>) -> Self {
        clients.send_modify(|n| *n += 1);
        ClientGuard(clients)
    }
}

impl Drop for ClientGuard {
    fn drop(&mut self) {
        self.0.send_modify(|n| *n = n.saturating_sub(1));
    }
}

/// The router of every route above. `closing` turning `true` ends every live stream (so a
/// graceful shutdown does not wait on open pages); `clients` counts the open streams.
pub fn router(fleet: SharedFleet, update_every: Duration, closing: watch::Receiver<bool>, clients: Arc<watch::Sender<usize>>) -> Router {
    Router::new()
        .route("/", get(|| async { Html(PAGE) }))
        .route("/view.js", get(|| async { ([(header::CONTENT_TYPE, "text/javascript; charset=utf-8")], SCRIPT) }))
        .route("/view.css", get(|| async { ([(header::CONTENT_TYPE, "text/css; charset=utf-8")], STYLE) }))
        .route("/events", get(events))
        .route("/api/state", get(state))
        .route("/api/maps/{id}/cells", get(cells))
        .route("/api/hold", get(hold))
        .route("/api/release", get(release))
        .with_state(App { fleet, update_every, closing, clients, holds: Arc::default() })
}

async fn state(State(app): State<App>) -> Response {
    let body = lock(&app.fleet).snapshot_json();
    ([(header::CONTENT_TYPE, "application/json"), (header::CACHE_CONTROL, "no-store")], body).into_response()
}

async fn cells(State(app): State<App>, Path(id): Path<String>) -> Response {
    let found = lock(&app.fleet).maps().get(&id).map(|m| (m.version, m.width, m.height, m.cells.clone()));
    let Some((version, width, height, cells)) = found else {
        return (StatusCode::NOT_FOUND, format!("no map {id:?}")).into_response();
    };
    let mut r = Response::new(axum::body::Body::from(cells.as_ref().clone()));
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static("application/octet-stream"));
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    for (name, v) in [("x-map-version", version), ("x-map-width", width as u64), ("x-map-height", height as u64)] {
        h.insert(name, HeaderValue::from(v));
    }
    r
}

fn query_value<'q>(q: &'q Option<String>, name: &str) -> Option<&'q str> {
    q.as_deref()?.split('&').find_map(|kv| kv.strip_prefix(name)?.strip_prefix('='))
}

async fn hold(State(app): State<App>, RawQuery(q): RawQuery) -> StatusCode {
    let ms = query_value(&q, "ms").and_then(|v| v.parse::<u64>().ok()).unwrap_or(0).min(60_000);
    let sleep = tokio::time::sleep(Duration::from_millis(ms));
    let Some(token) = query_value(&q, "token").filter(|t| !t.is_empty() && t.len() <= 64) else {
        sleep.await;
        return StatusCode::NO_CONTENT;
    };
    let (tx, rx) = oneshot::channel();
    {
        let mut holds = app.holds.lock().unwrap_or_else(|p| p.into_inner());
        if holds.len() >= MAX_HOLDS {
            return StatusCode::TOO_MANY_REQUESTS;
        }
        holds.insert(token.to_string(), tx);
    }
    tokio::select! {
        _ = sleep => {}
        _ = rx => {}
    }
    app.holds.lock().unwrap_or_else(|p| p.into_inner()).remove(token);
    StatusCode::NO_CONTENT
}

async fn release(State(app): State<App>, RawQuery(q): RawQuery) -> StatusCode {
    let tx = query_value(&q, "token").and_then(|t| app.holds.lock().unwrap_or_else(|p| p.into_inner()).remove(t));
    match tx {
        Some(tx) => {
            let _ = tx.send(());
            StatusCode::NO_CONTENT
        }
        None => StatusCode::NOT_FOUND,
    }
}

async fn events(State(app): State<App>) -> Sse<impl Stream<Item = Result<Event, Infallible>>> {
    let mut tick = tokio::time::interval(app.update_every);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let guard = ClientGuard::new(app.clients.clone());
    let start = (tick, crate::fleet::Cursor::default(), app.fleet, app.closing, guard);
    let stream = futures_util::stream::unfold(start, |(mut tick, mut cursor, fleet, mut closing, guard)| async move {
        if *closing.borrow() {
            return None;
        }
        tokio::select! {
            _ = tick.tick() => {}
            _ = closing.changed() => return None,
        }
        let json = lock(&fleet).frame_json(&mut cursor);
        Some((Ok(Event::default().data(json)), (tick, cursor, fleet, closing, guard)))
    });
    Sse::new(stream).keep_alive(KeepAlive::default())
}
