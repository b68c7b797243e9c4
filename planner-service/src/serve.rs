//! `planner-service serve`: its flags ([`ServeArgs`], each also read from a `NOMOPP_*`
//! environment variable) and their translation into the service's [`Settings`], and the
//! watchdog that bounds how long a shutdown may take ([`exit_watchdog`]).
use clap::Args;
use nomopp_net::CommonArgs;
use nomopp_proto::keys;
use nomopp_proto::validate::Limits;
use nomopp_service::settings::{self, Settings};
use nomopp_service::world::Lifetimes;
use std::time::Duration;

/// Flags of `planner-service serve`. Every service setting can also come from its
/// `NOMOPP_*` environment variable; a flag wins over the variable.
#[derive(Debug, Clone, Args)]
pub struct ServeArgs {
    /// zenoh flags.
    #[command(flatten)]
    pub zenoh: CommonArgs,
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
    /// glibc malloc arenas the process may use (0: glibc's default of 8 per core). Few
    /// arenas keep resident memory from growing as planning threads come and go; an
    /// explicit MALLOC_ARENA_MAX in the environment wins.
    #[arg(long, env = "NOMOPP_MALLOC_ARENAS", default_value_t = crate::memory::DEFAULT_ARENAS)]
    pub malloc_arenas: u32,
    /// On shutdown, seconds plans in flight may run on before they are cancelled.
    #[arg(long, env = "NOMOPP_SHUTDOWN_GRACE_S", default_value_t = Settings::default().shutdown_grace.as_secs_f64())]
    pub shutdown_grace_s: f64,
    /// Local replanning: how far ahead contacts are predicted, seconds.
    #[arg(long, env = "NOMOPP_HORIZON_S", default_value_t = nomopp_planning::replan::ReplanParams::default().horizon_s)]
    pub horizon_s: f64,
    /// Local replanning: closer than this (surface to surface, metres) a robot waits instead of swerving.
    #[arg(long, env = "NOMOPP_SAFETY_DISTANCE_M", default_value_t = nomopp_planning::replan::ReplanParams::default().safety_distance_m)]
    pub safety_distance_m: f64,
    /// How robots of a fleet are kept apart: `reactive` (each robot reacts to the others
    /// within the horizon; the greater id yields) or `schedule` (every plan timed against the
    /// robots it gives way to, first come first served: waits at safe points, side steps;
    /// measured worse in the simulator, see docs/algorithms.md).
    #[arg(long, env = "NOMOPP_COORDINATION", default_value = "reactive")]
    pub coordination: nomopp_planning::replan::Coordination,
    /// Local replanning: predict every obstacle on its straight line (the contract's formula)
    /// instead of recognising ones that patrol back and forth.
    #[arg(long, env = "NOMOPP_LINEAR_PREDICTION")]
    pub linear_prediction: bool,
    /// A robot that sent no state for this long (seconds of the service's clock) is forgotten:
    /// its state and its tracked plan. Meanwhile others see it standing where it last was.
    #[arg(long, env = "NOMOPP_ROBOT_TIMEOUT_S", default_value_t = Lifetimes::default().robot_timeout.as_secs_f64())]
    pub robot_timeout_s: f64,
    /// An obstacle not updated for this long (seconds of the service's clock) expires.
    #[arg(long, env = "NOMOPP_OBSTACLE_TTL_S", default_value_t = Lifetimes::default().obstacle_ttl.as_secs_f64())]
    pub obstacle_ttl_s: f64,
    /// A robot state or obstacle update whose stamp is more than this many seconds behind the
    /// one held starts a new session (a restarted clock) instead of being refused as stale.
    #[arg(long, env = "NOMOPP_SESSION_REWIND_S", default_value_t = Lifetimes::default().session_rewind_s)]
    pub session_rewind_s: f64,
    /// Serve only these map ids (comma-separated; sharding, see the module docs) [default: every map].
    #[arg(long, env = "NOMOPP_MAPS", value_delimiter = ',')]
    pub maps: Vec<String>,
}

/// How long `serve` may take to stop after Ctrl-C / SIGTERM before [`exit_watchdog`] ends
/// the process: the grace period, the pool's cancel and abandon waits
/// (`nomopp_service::workers::CANCEL_WAIT` each), and 10 s for the subscriptions, the
/// tracker and the session to close.
pub fn exit_deadline(grace: Duration) -> Duration {
    grace + 2 * nomopp_service::workers::CANCEL_WAIT + Duration::from_secs(10)
}

/// Starts a thread that ends the process with exit code 1 (and an `error` log line) if it
/// is still running `after` from now: the last resort that keeps a stuck shutdown from
/// holding the process for ever.
pub fn exit_watchdog(after: Duration) {
    let spawned = std::thread::Builder::new().name("exit-watchdog".into()).spawn(move || {
        std::thread::sleep(after);
        tracing::error!(after_s = after.as_secs_f64(), "shutdown did not finish in time: exiting now");
        eprintln!("planner-service serve: shutdown did not finish within {after:?}: exiting");
        std::process::exit(1);
    });
    if let Err(e) = spawned {
        tracing::warn!(error = %e, "cannot start the exit watchdog");
    }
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
            replan: nomopp_planning::replan::ReplanParams {
                horizon_s: positive("--horizon-s", self.horizon_s)?,
                safety_distance_m: non_negative("--safety-distance-m", self.safety_distance_m)?,
                predict_patrols: !self.linear_prediction,
                coordination: self.coordination,
                ..nomopp_planning::replan::ReplanParams::default()
            },
            tracker_queue: Settings::default().tracker_queue,
            maps: settings::map_set(&self.maps)?,
            lifetimes: Lifetimes {
                session_rewind_s: non_negative("--session-rewind-s", self.session_rewind_s)?,
                robot_timeout: secs("--robot-timeout-s", positive("--robot-timeout-s", self.robot_timeout_s)?)?,
                obstacle_ttl: secs("--obstacle-ttl-s", positive("--obstacle-ttl-s", self.obstacle_ttl_s)?)?,
            },
        };
        s.check()?;
        Ok(s)
    }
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
