//! nomopp-service: the planner service, the async zenoh shell around `nomopp-planning`
//! (what `planner-service serve` runs).
//!
//! The shape is mini-redis's: [`run`] takes a zenoh config, plain [`Settings`] and a stop
//! signal (any future), and returns once the service has stopped cleanly. Each subscription
//! and the plan queryable has its own loop over `select!` on "next message" and "stop";
//! planning runs on a bounded pool of blocking threads ([`workers`]), never on the executor.
//!
//! # Layout
//! - [`settings`]: [`Settings`] and their defaults.
//! - [`world`]: the [`World`]: maps (versioned `Arc`s with their distance fields), obstacles,
//!   robot states and the registry of tracked plans.
//! - `ingest`: the three subscriptions and the late-joiner fetch of maps.
//! - `plan`: the `{p}/plan/*` queryable's handler.
//! - [`workers`]: admission (`overloaded`), the running-plan cap, panics as `internal`, drain.
//! - [`tracker`]: the thread of local replanning (the decisions are
//!   `nomopp_planning::supervise`'s): world changes in, Replans out.
//! - [`stats`]: refusals by reason, plan outcomes, the tracker's latencies and robots.
//! - [`status`]: the status queryable and the sweeper of silent robots and stale obstacles.
//! - [`shutdown`]: Ctrl-C / SIGTERM, the binary's stop signal.
//! - [`router`]: a plain zenoh router for deployments (`planner-service router`).
//! - [`health`]: the probe behind container healthchecks (`planner-service health`).
//! - [`memory`]: the allocator: the arena limit, heap trims and the memory in the status.
//!
//! # Sharding
//! With [`Settings::maps`] set (`--maps ID,...`), an instance subscribes only to those maps'
//! keys (`{p}/maps/{id}`, `{p}/obstacles/{id}/*`), keeps only robot states on them, fetches
//! only them at start-up, and answers only plan queries that name one of them. Its plan
//! queryable is then declared not `complete`, so a client's get (default target
//! `BestMatching`) reaches every planner, and the instances that do not serve the map let
//! the query end without a reply. A request for a map no instance serves therefore gets no
//! reply at all (clients already treat "no reply" as "no planner yet").
//!
//! # Start-up and shutdown
//! 1. Open the session; declare the three subscribers.
//! 2. Late joiners: `get` on `{p}/maps/*` (publishers answer from their queryable) and load
//!    every map that comes back, so maps put before the service started are held.
//! 3. Declare the plan queryable, then the liveliness token `{p}/alive/planner/{instance}`:
//!    a client that sees the token can plan at once. Then the tracker's thread, the status
//!    queryable `{p}/status/{instance}` ([`status`]) and the sweeper that forgets silent
//!    robots and stale obstacles.
//! 4. On the stop signal: stop taking queries (queries already received are still served),
//!    wait for every plan in flight to be answered (after [`Settings::shutdown_grace`] their
//!    budgets are cancelled and they are answered `timeout`; a plan still running a second
//!    later is abandoned, answered `timeout`, and its thread left to the process's exit),
//!    stop the subscriptions, undeclare the token and close the session.
#![deny(missing_docs)]

pub mod health;
pub mod inbox;
pub mod memory;
pub mod router;
pub mod settings;
pub mod shutdown;
pub mod stats;
pub mod status;
pub mod tracker;
pub mod workers;
pub mod world;

mod ingest;
mod plan;

pub use settings::Settings;
pub use world::World;

use nomopp_proto::keys;
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use zenoh::Wait;

/// Why the service could not start or stop cleanly.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The settings are unusable.
    #[error("settings: {0}")]
    Settings(String),
    /// A zenoh operation failed.
    #[error("zenoh: {what}: {message}")]
    Zenoh {
        /// What the service was doing.
        what: &'static str,
        /// zenoh's error.
        message: String,
    },
}

/// Puts `value` as JSON on `key` from a blocking thread (the tracker's), logging failures.
fn put_json(session: &zenoh::Session, key: &str, value: &impl serde::Serialize, what: &str) {
    match serde_json::to_vec(value) {
        Ok(bytes) => {
            if let Err(e) = session.put(key, bytes).encoding(zenoh::bytes::Encoding::APPLICATION_JSON).wait() {
                tracing::warn!(key, error = %e, "publishing a {what} failed");
            }
        }
        Err(e) => tracing::error!(error = %e, "encoding a {what} failed"),
    }
}

fn zerr(what: &'static str) -> impl FnOnce(zenoh::Error) -> ServiceError {
    move |e| ServiceError::Zenoh { what, message: e.to_string() }
}

/// Runs the service until `shutdown` resolves, then stops cleanly (see the module docs).
///
/// # Errors
/// [`ServiceError`] when the settings are unusable or zenoh refuses to open the session or
/// declare an entity. Once running, nothing that arrives makes it fail.
pub async fn run(config: zenoh::Config, settings: Settings, shutdown: impl Future<Output = ()>) -> Result<(), ServiceError> {
    let world = Arc::new(World::with_lifetimes(settings.limits, settings.lifetimes));
    run_with_world(config, settings, world, shutdown).await
}

/// [`run`] on a [`World`] the caller keeps a handle to (to watch maps, robots and tracked
/// plans from the same process: the replanner, tests). `world`'s limits and lifetimes are
/// used.
///
/// # Errors
/// As [`run`].
pub async fn run_with_world(
    config: zenoh::Config,
    settings: Settings,
    world: Arc<World>,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServiceError> {
    settings.check().map_err(ServiceError::Settings)?;
    let session = zenoh::open(config).await.map_err(zerr("open"))?;
    let result = serve(&session, Arc::new(settings), world, shutdown).await;
    if let Err(e) = session.close().await {
        tracing::warn!(error = %e, "closing the session failed");
    }
    tracing::info!("planner service stopped");
    result
}

async fn serve(
    session: &zenoh::Session,
    settings: Arc<Settings>,
    world: Arc<World>,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServiceError> {
    let p = settings.prefix.clone();
    // 1. Subscriptions first, so nothing put during the fetch below is missed. One map and
    //    one obstacle subscription per served map when sharded, else one of each for all.
    let loader = ingest::MapLoader::new(world.clone(), settings.clone());
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut tasks = Vec::new();
    for key in settings.map_keys() {
        let maps = session.declare_subscriber(&key).await.map_err(zerr("declare maps subscriber"))?;
        tasks.push(("maps", tokio::spawn(ingest::maps_task(maps, loader.clone(), stop_rx.clone()))));
    }
    for key in settings.obstacle_keys() {
        let obstacles = session.declare_subscriber(&key).await.map_err(zerr("declare obstacles subscriber"))?;
        tasks.push(("obstacles", tokio::spawn(ingest::obstacles_task(obstacles, world.clone(), p.clone(), stop_rx.clone()))));
    }
    let robots =
        session.declare_subscriber(keys::robot_states_all(&p)).await.map_err(zerr("declare robots subscriber"))?;
    tasks.push(("robots", tokio::spawn(ingest::robots_task(robots, world.clone(), settings.clone(), stop_rx.clone()))));

    // 2. Late joiners: maps put before we came.
    let mut fetched = 0;
    for key in settings.map_keys() {
        fetched += loader.fetch(session, &key).await;
    }
    tracing::info!(maps = fetched, serving = ?settings.maps, "maps fetched from their publishers");

    // 3. Queryable, then the token. A shard's queryable is not complete (module docs).
    let queryable = session
        .declare_queryable(keys::plan_all(&p))
        .complete(settings.maps.is_none())
        .await
        .map_err(zerr("declare plan queryable"))?;
    let token_key = keys::alive_planner(&p, &settings.instance);
    let token = session.liveliness().declare_token(&token_key).await.map_err(zerr("declare liveliness token"))?;
    tracing::info!(token = token_key, workers = settings.workers, queue_depth = settings.queue_depth, "planner service ready");

    // Local replanning: every world change reaches the tracker; its Replans go out here.
    let (replan_session, schedule_session) = (session.clone(), session.clone());
    let (replan_prefix, schedule_prefix) = (p.clone(), p.clone());
    let (tracker_handle, tracker_thread) = tracker::spawn(
        world.clone(),
        settings.replan,
        settings.tracker_queue,
        settings.instance.clone(),
        move |r| put_json(&replan_session, &keys::replan(&replan_prefix, &r.robot_id), &r, "replan"),
        move |s| put_json(&schedule_session, &keys::schedule(&schedule_prefix, &s.map_id), &s, "schedule"),
    )
    .map_err(|e| ServiceError::Settings(format!("cannot start the tracker thread: {e}")))?;
    world.attach_tracker(Arc::new(move |t| tracker_handle.notify(t)));

    let pool = workers::Pool::new(settings.workers, settings.queue_depth);
    // The status of this instance, and the sweeper that forgets what stopped arriving.
    let status_q = session
        .declare_queryable(keys::status(&p, &settings.instance))
        .complete(true)
        .await
        .map_err(zerr("declare status queryable"))?;
    tasks.push(("status", tokio::spawn(status::status_task(status_q, world.clone(), settings.clone(), pool.gauge(), stop_rx.clone()))));
    tasks.push(("sweeper", tokio::spawn(status::sweep_task(world.clone(), settings.sweep_period(), stop_rx.clone()))));
    tasks.push(("heap trimmer", tokio::spawn(memory::trim_task(settings.malloc_trim_period, stop_rx))));
    let ctx = Arc::new(plan::PlanContext::new(world.clone(), settings.clone(), session.clone(), loader));
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            biased;
            _ = &mut shutdown => break,
            q = queryable.recv_async() => match q {
                Ok(query) => plan::on_query(&ctx, &pool, query),
                Err(_) => break,
            },
        }
    }

    // 4. Stop taking queries; serve what was received already.
    while let Ok(Some(query)) = queryable.try_recv() {
        plan::on_query(&ctx, &pool, query);
    }
    if let Err(e) = queryable.undeclare().await {
        tracing::warn!(error = %e, "undeclaring the plan queryable failed");
    }
    if !pool.drain(settings.shutdown_grace).await {
        tracing::error!("plans abandoned at shutdown (answered timeout); their threads end with the process");
    }
    let _ = stop_tx.send(true);
    for (name, task) in tasks {
        match tokio::time::timeout(Duration::from_secs(5), task).await {
            Ok(Ok(Ok(()))) => {}
            Ok(Ok(Err(e))) => tracing::warn!(subscription = name, error = %e, "undeclare failed"),
            Ok(Err(e)) => tracing::error!(subscription = name, error = %e, "subscription task failed"),
            Err(_) => tracing::error!(subscription = name, "subscription task did not stop"),
        }
    }
    world.detach_tracker();
    if tokio::task::spawn_blocking(move || tracker_thread.join()).await.is_err() {
        tracing::error!("the tracker thread did not stop cleanly");
    }
    if let Err(e) = token.undeclare().await {
        tracing::warn!(error = %e, "undeclaring the liveliness token failed");
    }
    Ok(())
}

