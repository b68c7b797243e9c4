//! `planner-service serve`: its flags ([`ServeArgs`], each also read from a `NOMOPP_*`
//! environment variable) and their translation into the service's [`Settings`], and the
//! watchdog that bounds how long a shutdown may take ([`exit_watchdog`]), and the optional
//! ROS 2 front beside the service ([`run_with_ros2`], `--ros2 rmw-zenoh` or `--ros2 bridge`, docs/ros2.md).
use clap::{Args, ValueEnum};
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
    #[arg(long, env = "NOMOPP_MALLOC_ARENAS", default_value_t = nomopp_service::memory::DEFAULT_ARENAS)]
    pub malloc_arenas: u32,
    /// Seconds between heap trims, which give the allocator's free pages back to the system
    /// after a burst (0: never).
    #[arg(long, env = "NOMOPP_MALLOC_TRIM_S", default_value_t = nomopp_service::memory::DEFAULT_TRIM_PERIOD.as_secs_f64())]
    pub malloc_trim_s: f64,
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
    /// Also serve ROS 2 (docs/ros2.md): `rmw-zenoh` speaks rmw_zenoh's conventions on this
    /// zenoh network (/map in, the compute_path_to_pose action, /plan out); `bridge` uses
    /// zenoh-bridge-ros2dds's plain keys instead, for a DDS graph behind that bridge. Off by
    /// default.
    #[arg(long, env = "NOMOPP_ROS2", value_enum)]
    pub ros2: Option<Ros2Mode>,
    /// ROS domain id of the ROS 2 front (rmw-zenoh only: with a bridge the DDS domain is
    /// the bridge's).
    #[arg(long, env = "ROS_DOMAIN_ID", default_value_t = 0)]
    pub ros_domain_id: u32,
    /// ROS namespace of the ROS 2 front's node and names (empty: none).
    #[arg(long, env = "NOMOPP_ROS_NAMESPACE", default_value = "")]
    pub ros_namespace: String,
    /// The map id under which the ROS 2 front installs /map.
    #[arg(long, env = "NOMOPP_ROS_MAP_ID", default_value = "ros")]
    pub ros_map_id: String,
}

/// How `serve` reaches ROS 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Ros2Mode {
    /// rmw_zenoh's key expressions, attachments and liveliness tokens on this zenoh network.
    RmwZenoh,
    /// zenoh-bridge-ros2dds's plain keys, for a DDS ROS 2 graph behind that bridge.
    Bridge,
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
            malloc_trim_period: match non_negative("--malloc-trim-s", self.malloc_trim_s)? {
                t if t > 0.0 => Some(secs("--malloc-trim-s", t)?),
                _ => None,
            },
        };
        s.check()?;
        Ok(s)
    }
}

impl ServeArgs {
    /// The ROS 2 front's settings, when `--ros2` asks for one.
    ///
    /// # Errors
    /// A message for unusable `--ros-*` values.
    pub fn ros2_front(&self, settings: &Settings) -> Result<Option<nomopp_ros2::FrontSettings>, String> {
        let naming = match self.ros2 {
            None => return Ok(None),
            Some(Ros2Mode::RmwZenoh) => nomopp_ros2::Naming::RmwZenoh,
            Some(Ros2Mode::Bridge) => nomopp_ros2::Naming::Bridge,
        };
        let front = nomopp_ros2::FrontSettings {
            naming,
            prefix: settings.prefix.clone(),
            domain_id: self.ros_domain_id,
            namespace: self.ros_namespace.clone(),
            map_id: self.ros_map_id.clone(),
            max_map_bytes: settings.limits.max_payload_bytes,
            ..nomopp_ros2::FrontSettings::default()
        };
        front.check()?;
        Ok(Some(front))
    }

    /// The zenoh config of the ROS 2 front's own session: the same flags, but a client that
    /// connects to the service's own listen endpoints (on loopback) and to its `-e`
    /// endpoints, listening nowhere (the service holds the listen ports). A client is
    /// routed by the peer or router it connects to, so ROS nodes that reach the service
    /// reach the front.
    ///
    /// # Errors
    /// A message when there is nothing to connect to (every listen port 0, no `-e`, and
    /// multicast scouting off) or zenoh refuses a value.
    pub fn ros2_zenoh_config(&self) -> Result<zenoh::Config, String> {
        let mut config = self.zenoh.to_config().map_err(|e| e.to_string())?;
        let mut targets = self.zenoh.connect.clone();
        targets.extend(self.zenoh.listen.iter().filter_map(|l| loopback_endpoint(l)));
        if targets.is_empty() {
            if self.zenoh.no_multicast_scouting {
                return Err("--ros2 needs a listen endpoint with a fixed port (-l tcp/127.0.0.1:7447) or a connect endpoint (-e) \
                     so that the ROS 2 front can reach the service"
                    .to_string());
            }
            // Multicast scouting finds the service, as it finds everyone else.
            return Ok(config);
        }
        let list = format!("[{}]", targets.iter().map(|t| serde_json::Value::String(t.clone()).to_string()).collect::<Vec<_>>().join(","));
        for (key, value) in [
            ("mode", r#""client""#.to_string()),
            ("listen/endpoints", "[]".to_string()),
            ("connect/endpoints", list),
            // Retry until the service listens (they start together).
            ("connect/timeout_ms", "-1".to_string()),
            ("scouting/multicast/enabled", "false".to_string()),
        ] {
            config.insert_json5(key, &value).map_err(|e| format!("ROS 2 front zenoh config {key}: {e}"))?;
        }
        Ok(config)
    }
}

/// `tcp/HOST:PORT` of a listen endpoint with a fixed port, as a loopback connect endpoint
/// (`0.0.0.0` becomes `127.0.0.1`, `[::]` becomes `[::1]`); `None` for port 0 or another
/// protocol.
fn loopback_endpoint(listen: &str) -> Option<String> {
    let rest = listen.strip_prefix("tcp/")?;
    let addr = rest.split('#').next().unwrap_or(rest);
    let (host, port) = addr.rsplit_once(':')?;
    if port.parse::<u16>().ok()? == 0 {
        return None;
    }
    let host = match host {
        "0.0.0.0" => "127.0.0.1",
        "[::]" => "[::1]",
        h => h,
    };
    Some(format!("tcp/{host}:{port}"))
}

/// Runs the service and the ROS 2 front beside it until `shutdown` completes; when either
/// stops, the other is stopped too.
///
/// # Errors
/// The service's error, else the front's, as a message.
pub async fn run_with_ros2(
    config: zenoh::Config,
    settings: Settings,
    front_config: zenoh::Config,
    front: nomopp_ros2::FrontSettings,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<(), String> {
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let stopped = |mut rx: tokio::sync::watch::Receiver<bool>| async move {
        let _ = rx.wait_for(|s| *s).await;
    };
    let service = async {
        let r = nomopp_service::run(config, settings, stopped(stop_rx.clone())).await.map_err(|e| e.to_string());
        let _ = stop_tx.send(true);
        r
    };
    let ros = async {
        let r = match zenoh::open(front_config).await {
            Ok(session) => {
                let r = nomopp_ros2::run(session.clone(), front, stopped(stop_rx.clone())).await.map_err(|e| e.to_string());
                if let Err(e) = session.close().await {
                    tracing::warn!(error = %e, "closing the ROS 2 front's session failed");
                }
                r
            }
            Err(e) => Err(format!("ROS 2 front: zenoh open: {e}")),
        };
        let _ = stop_tx.send(true);
        r
    };
    let signal = async {
        tokio::select! {
            () = shutdown => { let _ = stop_tx.send(true); }
            () = stopped(stop_rx.clone()) => {}
        }
    };
    let (service, ros, ()) = tokio::join!(service, ros, signal);
    service.and(ros)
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

    #[test]
    fn ros2_flags() {
        let cli = Cli::try_parse_from(["x", "--instance", "i"]).unwrap();
        assert_eq!(cli.serve.ros2_front(&cli.serve.settings().unwrap()).unwrap(), None);
        let cli = Cli::try_parse_from(["x", "--instance", "i", "--ros2", "bridge", "--ros-namespace", "r1", "-l", "tcp/127.0.0.1:7447"]).unwrap();
        let front = cli.serve.ros2_front(&cli.serve.settings().unwrap()).unwrap().unwrap();
        assert_eq!((front.naming, front.namespace.as_str()), (nomopp_ros2::Naming::Bridge, "r1"));
        assert_eq!(nomopp_ros2::front::ros_keys(&front).send_goal, "r1/compute_path_to_pose/_action/send_goal");
        assert!(cli.serve.ros2_zenoh_config().is_ok());
        let cli = Cli::try_parse_from(["x", "--instance", "i", "--ros2", "bridge", "--ros-namespace", "a b"]).unwrap();
        assert!(cli.serve.ros2_front(&cli.serve.settings().unwrap()).is_err());
        let cli = Cli::try_parse_from(["x", "--instance", "i", "--ros2", "rmw-zenoh", "--ros-domain-id", "7", "--ros-namespace", "r1",
            "--ros-map-id", "floor2", "-l", "tcp/0.0.0.0:7447", "--no-multicast-scouting"]).unwrap();
        let front = cli.serve.ros2_front(&cli.serve.settings().unwrap()).unwrap().unwrap();
        assert_eq!((front.domain_id, front.namespace.as_str(), front.map_id.as_str()), (7, "r1", "floor2"));
        assert_eq!(front.naming, nomopp_ros2::Naming::RmwZenoh);
        assert!(cli.serve.ros2_zenoh_config().is_ok());
        let cli = Cli::try_parse_from(["x", "--instance", "i", "--ros2", "rmw-zenoh", "--ros-map-id", "a/b"]).unwrap();
        assert!(cli.serve.ros2_front(&cli.serve.settings().unwrap()).is_err());
        let cli = Cli::try_parse_from(["x", "--ros2", "rmw-zenoh", "-l", "tcp/127.0.0.1:0", "--no-multicast-scouting"]).unwrap();
        assert!(cli.serve.ros2_zenoh_config().is_err());
        assert_eq!(loopback_endpoint("tcp/0.0.0.0:7447"), Some("tcp/127.0.0.1:7447".into()));
        assert_eq!(loopback_endpoint("tcp/[::]:7447"), Some("tcp/[::1]:7447".into()));
        assert_eq!(loopback_endpoint("tcp/127.0.0.1:0"), None);
    }
}
