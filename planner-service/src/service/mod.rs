//! `planner-service serve`: the async zenoh shell around the planning library.
//!
//! The shape is mini-redis's: [`run`] takes a zenoh config, plain [`Settings`] and a stop
//! signal (any future), and returns once the service has stopped cleanly. Each subscription
//! and the plan queryable has its own loop over `select!` on "next message" and "stop";
//! planning runs on a bounded pool of blocking threads ([`workers`]), never on the executor.
//!
//! # Layout
//! - [`settings`]: [`Settings`] and their defaults (flags and `NOMOPP_*` variables: [`ServeArgs`]).
//! - [`world`]: the [`World`]: maps (versioned `Arc`s with their distance fields), obstacles,
//!   robot states and the registry of tracked plans.
//! - `ingest`: the three subscriptions and the late-joiner fetch of maps.
//! - `plan`: the `{p}/plan/*` queryable's handler.
//! - [`workers`]: admission (`overloaded`), the running-plan cap, panics as `internal`, drain.
//! - [`map_publisher`]: [`MapPublisher`], the put-plus-queryable helper every map publisher uses.
//! - [`tracker`]: local replanning (NO-MOPP's second level): world changes in, Replans out.
//! - [`shutdown`]: Ctrl-C / SIGTERM for the binary.
//! - [`router`]: `planner-service router`, a plain zenoh router for deployments.
//! - [`health`]: `planner-service health`, the probe behind container healthchecks.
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
//!    a client that sees the token can plan at once.
//! 4. On the stop signal: stop taking queries (queries already received are still served),
//!    wait for every plan in flight to be answered (after [`Settings::shutdown_grace`] their
//!    budgets are cancelled and they are answered `timeout`), stop the subscriptions,
//!    undeclare the token and close the session.
pub mod health;
pub mod map_publisher;
pub mod router;
pub mod settings;
pub mod shutdown;
pub mod tracker;
pub mod workers;
pub mod world;

mod ingest;
mod plan;

pub use map_publisher::MapPublisher;
pub use settings::Settings;
pub use world::World;

use clap::Args;
use nomopp_proto::keys;
use nomopp_proto::validate::Limits;
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use zenoh::Wait;

/// Flags of `planner-service serve`. Every service setting can also come from its
/// `NOMOPP_*` environment variable; a flag wins over the variable.
#[derive(Debug, Clone, Args)]
pub struct ServeArgs {
    /// zenoh flags.
    #[command(flatten)]
    pub zenoh: nomopp_proto::cli::CommonArgs,
    /// Key prefix of every key.
    #[arg(long, env = "NOMOPP_PREFIX", default_value = keys::DEFAULT_PREFIX)]
    pub prefix: String,
    /// Instance name, the last chunk of the liveliness token {prefix}/alive/planner/{instance}
    /// [default: HOSTNAME-PID].
    #[arg(long, env = "NOMOPP_INSTANCE")]
    pub instance: Option<String>,
    /// Plans that run at once (the default is this machine's number of cores).
    #[arg(long, env = "NOMOPP_WORKERS", default_value_t = settings::default_workers())]
    pub workers: usize,
    /// Plans that may wait for a worker; beyond workers + queue depth a query is answered `overloaded`.
    #[arg(long, env = "NOMOPP_QUEUE_DEPTH", default_value_t = Settings::default().queue_depth)]
    pub queue_depth: usize,
    /// Time limit of a request that sets none, seconds.
    #[arg(long, env = "NOMOPP_DEFAULT_TIME_LIMIT_S", default_value_t = Settings::default().default_time_limit_s)]
    pub default_time_limit_s: f64,
    /// Ceiling on a request's time_limit_s, seconds.
    #[arg(long, env = "NOMOPP_MAX_TIME_LIMIT_S", default_value_t = Settings::default().max_time_limit_s)]
    pub max_time_limit_s: f64,
    /// Largest payload accepted on any key, bytes.
    #[arg(long, env = "NOMOPP_MAX_PAYLOAD_BYTES", default_value_t = Limits::default().max_payload_bytes)]
    pub max_payload_bytes: usize,
    /// Largest map accepted, cells (width * height).
    #[arg(long, env = "NOMOPP_MAX_MAP_CELLS", default_value_t = Limits::default().max_map_cells)]
    pub max_map_cells: u64,
    /// Most maps held.
    #[arg(long, env = "NOMOPP_MAX_MAPS", default_value_t = Limits::default().max_maps)]
    pub max_maps: usize,
    /// Most obstacles held per map.
    #[arg(long, env = "NOMOPP_MAX_OBSTACLES_PER_MAP", default_value_t = Limits::default().max_obstacles_per_map)]
    pub max_obstacles_per_map: usize,
    /// Most robots (states, and tracked plans) held.
    #[arg(long, env = "NOMOPP_MAX_ROBOTS", default_value_t = Limits::default().max_robots)]
    pub max_robots: usize,
    /// Longest path answered, poses (a longer one is answered `no_path`).
    #[arg(long, env = "NOMOPP_MAX_PATH_POSES", default_value_t = Limits::default().max_path_poses)]
    pub max_path_poses: usize,
    /// How long a late-joiner get for maps waits for replies, seconds.
    #[arg(long, env = "NOMOPP_MAP_FETCH_TIMEOUT_S", default_value_t = Settings::default().map_fetch_timeout.as_secs_f64())]
    pub map_fetch_timeout_s: f64,
    /// Map payloads decoded (and their distance fields built) at once.
    #[arg(long, env = "NOMOPP_MAP_BUILDERS", default_value_t = Settings::default().map_builders)]
    pub map_builders: usize,
    /// On shutdown, seconds plans in flight may run on before they are cancelled.
    #[arg(long, env = "NOMOPP_SHUTDOWN_GRACE_S", default_value_t = Settings::default().shutdown_grace.as_secs_f64())]
    pub shutdown_grace_s: f64,
    /// Local replanning: how far ahead contacts are predicted, seconds.
    #[arg(long, env = "NOMOPP_HORIZON_S", default_value_t = crate::replan::ReplanParams::default().horizon_s)]
    pub horizon_s: f64,
    /// Local replanning: closer than this (surface to surface, metres) a robot waits instead of swerving.
    #[arg(long, env = "NOMOPP_SAFETY_DISTANCE_M", default_value_t = crate::replan::ReplanParams::default().safety_distance_m)]
    pub safety_distance_m: f64,
    /// Local replanning: predict every obstacle on its straight line (the contract's formula)
    /// instead of recognising ones that patrol back and forth.
    #[arg(long, env = "NOMOPP_LINEAR_PREDICTION")]
    pub linear_prediction: bool,
    /// Serve only these map ids (comma-separated; sharding, see the module docs) [default: every map].
    #[arg(long, env = "NOMOPP_MAPS", value_delimiter = ',')]
    pub maps: Vec<String>,
}

fn positive(name: &str, v: f64) -> Result<f64, String> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{name} must be a positive number, got {v}"))
    }
}

fn non_negative(name: &str, v: f64) -> Result<f64, String> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("{name} must be a non-negative number, got {v}"))
    }
}

fn secs(name: &str, v: f64) -> Result<Duration, String> {
    Duration::try_from_secs_f64(v).map_err(|_| format!("{name} must be a non-negative number of seconds, got {v}"))
}

impl ServeArgs {
    /// The settings these flags describe.
    ///
    /// # Errors
    /// A message naming a flag whose value cannot be used.
    pub fn settings(&self) -> Result<Settings, String> {
        let s = Settings {
            prefix: self.prefix.clone(),
            instance: self.instance.clone().unwrap_or_else(settings::default_instance),
            workers: self.workers,
            queue_depth: self.queue_depth,
            limits: Limits {
                max_payload_bytes: self.max_payload_bytes,
                max_map_cells: self.max_map_cells,
                max_obstacles_per_map: self.max_obstacles_per_map,
                max_path_poses: self.max_path_poses,
                max_maps: self.max_maps,
                max_robots: self.max_robots,
            },
            default_time_limit_s: self.default_time_limit_s,
            max_time_limit_s: self.max_time_limit_s,
            map_fetch_timeout: secs("--map-fetch-timeout-s", self.map_fetch_timeout_s)?,
            map_builders: self.map_builders,
            shutdown_grace: secs("--shutdown-grace-s", self.shutdown_grace_s)?,
            replan: crate::replan::ReplanParams {
                horizon_s: positive("--horizon-s", self.horizon_s)?,
                safety_distance_m: non_negative("--safety-distance-m", self.safety_distance_m)?,
                predict_patrols: !self.linear_prediction,
                ..crate::replan::ReplanParams::default()
            },
            tracker_queue: Settings::default().tracker_queue,
            maps: settings::map_set(&self.maps)?,
        };
        s.check()?;
        Ok(s)
    }
}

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

fn zerr(what: &'static str) -> impl FnOnce(zenoh::Error) -> ServiceError {
    move |e| ServiceError::Zenoh { what, message: e.to_string() }
}

/// Runs the service until `shutdown` resolves, then stops cleanly (see the module docs).
///
/// # Errors
/// [`ServiceError`] when the settings are unusable or zenoh refuses to open the session or
/// declare an entity. Once running, nothing that arrives makes it fail.
pub async fn run(config: zenoh::Config, settings: Settings, shutdown: impl Future<Output = ()>) -> Result<(), ServiceError> {
    let world = Arc::new(World::new(settings.limits));
    run_with_world(config, settings, world, shutdown).await
}

/// [`run`] on a [`World`] the caller keeps a handle to (to watch maps, robots and tracked
/// plans from the same process: the replanner, tests). `world`'s limits are used.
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
    tasks.push(("robots", tokio::spawn(ingest::robots_task(robots, world.clone(), settings.clone(), stop_rx))));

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
    let replan_session = session.clone();
    let replan_prefix = p.clone();
    let (tracker_handle, tracker_thread) = tracker::spawn(world.clone(), settings.replan, settings.tracker_queue, world.tracker_stats(), move |r| {
        let key = keys::replan(&replan_prefix, &r.robot_id);
        match serde_json::to_vec(&r) {
            Ok(bytes) => {
                if let Err(e) = replan_session.put(&key, bytes).encoding(zenoh::bytes::Encoding::APPLICATION_JSON).wait() {
                    tracing::warn!(key, error = %e, "publishing a replan failed");
                }
            }
            Err(e) => tracing::error!(error = %e, "encoding a replan failed"),
        }
    })
    .map_err(|e| ServiceError::Settings(format!("cannot start the tracker thread: {e}")))?;
    world.attach_tracker(tracker_handle);

    let pool = workers::Pool::new(settings.workers, settings.queue_depth);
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
        tracing::error!("plans still running after cancellation: leaving them");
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        serve: ServeArgs,
    }

    #[test]
    fn flag_defaults_are_the_settings_defaults() {
        let cli = Cli::try_parse_from(["x", "--instance", "i1"]).unwrap();
        let s = cli.serve.settings().unwrap();
        let d = Settings { instance: "i1".into(), ..Settings::default() };
        assert_eq!(s, d);
        let cli = Cli::try_parse_from(["x", "--instance", "a/b"]).unwrap();
        assert!(cli.serve.settings().is_err());
        let cli = Cli::try_parse_from(["x", "--workers", "3", "--queue-depth", "0", "--prefix", "t/1", "--instance", "i"]).unwrap();
        let s = cli.serve.settings().unwrap();
        assert_eq!((s.workers, s.queue_depth, s.prefix.as_str()), (3, 0, "t/1"));
    }
}
