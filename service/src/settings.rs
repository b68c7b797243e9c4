//! Service settings: what `planner-service serve` reads from its flags and `NOMOPP_*`
//! environment variables, as one plain value handed to [`crate::run`].
use nomopp_proto::validate::Limits;
use std::time::Duration;

/// Everything the service needs besides the zenoh config. Build it with
/// [`Settings::default`] and change fields, or from the command line through
/// [`crate::ServeArgs::settings`].
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Key prefix `{p}` (default `nomopp`).
    pub prefix: String,
    /// Instance name: the last chunk of the liveliness token `{p}/alive/planner/{instance}`
    /// and the prefix of every plan id. Must be a valid key chunk.
    pub instance: String,
    /// Plans that run at once, each on its own blocking thread. Default: the number of cores.
    pub workers: usize,
    /// Plans admitted beyond `workers` that wait for a free worker. A query that finds
    /// `workers + queue_depth` plans admitted is answered `overloaded` at once.
    pub queue_depth: usize,
    /// Size limits on everything that arrives.
    pub limits: Limits,
    /// Time limit of a request that sets none, seconds.
    pub default_time_limit_s: f64,
    /// Ceiling on any request's time limit, seconds. Keep it under the clients' query
    /// timeout (zenoh's default is 10 s).
    pub max_time_limit_s: f64,
    /// How long the start-up late-joiner `get` on `{p}/maps/*` (and the one made when a
    /// request names a map the service lacks) waits for replies.
    pub map_fetch_timeout: Duration,
    /// Map payloads decoded and turned into distance fields at once (each on a blocking
    /// thread). More arrivals wait, and zenoh's bounded channel pushes back on senders.
    pub map_builders: usize,
    /// On shutdown, how long plans in flight may run before their budgets are cancelled
    /// (they are then answered `timeout`). Every query in flight is answered either way.
    pub shutdown_grace: Duration,
    /// Local replanning: prediction horizon, safety distance and the rest
    /// ([`nomopp_planning::replan::ReplanParams`], documented defaults).
    pub replan: nomopp_planning::replan::ReplanParams,
    /// World changes waiting for the tracker, one per robot, obstacle and map (a repeat
    /// coalesces with the one waiting); beyond it they are refused with a warning.
    pub tracker_queue: usize,
    /// Sharding: the map ids this instance serves (sorted, no duplicates); `None`, every map.
    /// See the "Sharding" section of [`crate`].
    pub maps: Option<Vec<String>>,
    /// Robot sessions, the robot timeout and the obstacle time to live
    /// ([`crate::world::Lifetimes`], documented defaults).
    pub lifetimes: crate::world::Lifetimes,
    /// How often the heap's free pages are given back to the system
    /// ([`crate::memory::trim_task`]); `None`, never.
    pub malloc_trim_period: Option<Duration>,
}

/// The served-map set from `--maps` values: `None` when there is no id (every map; empty
/// items, as from `NOMOPP_MAPS=`, are skipped), else sorted and without duplicates.
///
/// # Errors
/// A message naming an id that is not a valid key chunk.
pub fn map_set(ids: &[String]) -> Result<Option<Vec<String>>, String> {
    let mut v: Vec<String> = ids.iter().map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect();
    if v.is_empty() {
        return Ok(None);
    }
    if let Some(bad) = v.iter().find(|id| !nomopp_proto::keys::valid_id(id)) {
        return Err(format!("--maps: {bad:?} is not a valid map id (one key chunk)"));
    }
    v.sort();
    v.dedup();
    Ok(Some(v))
}

/// The number of cores, at least 1.
pub fn default_workers() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

/// A default instance name: `{hostname}-{pid}`, with characters that are not allowed in a
/// key chunk replaced by `_`.
pub fn default_instance() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "planner".to_string());
    let raw = format!("{host}-{}", std::process::id());
    raw.chars()
        .map(|c| if matches!(c, '/' | '*' | '$' | '?' | '#' | '@') || c.is_whitespace() { '_' } else { c })
        .take(nomopp_proto::keys::MAX_ID_LEN)
        .collect()
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            prefix: nomopp_proto::keys::DEFAULT_PREFIX.to_string(),
            instance: default_instance(),
            workers: default_workers(),
            queue_depth: 64,
            limits: Limits::default(),
            default_time_limit_s: 1.0,
            max_time_limit_s: 5.0,
            map_fetch_timeout: Duration::from_secs(2),
            map_builders: 2,
            shutdown_grace: Duration::from_secs(5),
            replan: nomopp_planning::replan::ReplanParams::default(),
            tracker_queue: 4096,
            maps: None,
            lifetimes: crate::world::Lifetimes::default(),
            malloc_trim_period: Some(crate::memory::DEFAULT_TRIM_PERIOD),
        }
    }
}

impl Settings {
    /// How often silent robots and stale obstacles are looked for: a tenth of the shorter of
    /// the two lifetimes, between 50 ms and 1 s.
    pub fn sweep_period(&self) -> Duration {
        (self.lifetimes.robot_timeout.min(self.lifetimes.obstacle_ttl) / 10).clamp(Duration::from_millis(50), Duration::from_secs(1))
    }

    /// The time limit a request gets: its own, clamped to the ceiling, else the default.
    pub fn time_limit_for(&self, requested_s: Option<f64>) -> f64 {
        requested_s.unwrap_or(self.default_time_limit_s).min(self.max_time_limit_s)
    }

    /// Whether this instance serves `map_id` (always, unless sharded).
    pub fn serves(&self, map_id: &str) -> bool {
        self.maps.as_ref().is_none_or(|m| m.binary_search_by(|id| id.as_str().cmp(map_id)).is_ok())
    }

    /// The map keys to subscribe to and fetch: `{p}/maps/*`, or one key per served map.
    pub fn map_keys(&self) -> Vec<String> {
        match &self.maps {
            None => vec![nomopp_proto::keys::maps_all(&self.prefix)],
            Some(ids) => ids.iter().map(|id| nomopp_proto::keys::map(&self.prefix, id)).collect(),
        }
    }

    /// The obstacle keys to subscribe to: `{p}/obstacles/*/*`, or `{p}/obstacles/{id}/*` per served map.
    pub fn obstacle_keys(&self) -> Vec<String> {
        match &self.maps {
            None => vec![nomopp_proto::keys::obstacles_all(&self.prefix)],
            Some(ids) => ids.iter().map(|id| format!("{}/obstacles/{id}/*", self.prefix)).collect(),
        }
    }

    /// Checks that the settings can run: a valid instance chunk, a usable prefix, at least
    /// one worker and map builder, positive finite time limits.
    ///
    /// # Errors
    /// A message naming the bad setting.
    pub fn check(&self) -> Result<(), String> {
        if !nomopp_proto::keys::valid_id(&self.instance) {
            return Err(format!("instance {:?} is not a valid key chunk", self.instance));
        }
        if self.prefix.is_empty()
            || self.prefix.starts_with('/')
            || self.prefix.ends_with('/')
            || self.prefix.split('/').any(|c| !nomopp_proto::keys::valid_id(c))
        {
            return Err(format!("prefix {:?} must be one or more valid key chunks", self.prefix));
        }
        if self.workers == 0 {
            return Err("workers must be at least 1".into());
        }
        if let Some(ids) = &self.maps {
            if ids.is_empty() || ids.iter().any(|id| !nomopp_proto::keys::valid_id(id)) || ids.windows(2).any(|w| w[0] >= w[1]) {
                return Err(format!("served maps must be a non-empty, sorted set of valid ids, got {ids:?}"));
            }
        }
        if self.map_builders == 0 {
            return Err("map builders must be at least 1".into());
        }
        for (name, v) in [("default time limit", self.default_time_limit_s), ("time limit ceiling", self.max_time_limit_s)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be positive and finite, got {v}"));
            }
        }
        let l = &self.lifetimes;
        if !(l.session_rewind_s.is_finite() && l.session_rewind_s >= 0.0) {
            return Err(format!("the session rewind must be a non-negative number of seconds, got {}", l.session_rewind_s));
        }
        if l.robot_timeout.is_zero() || l.obstacle_ttl.is_zero() {
            return Err("the robot timeout and the obstacle time to live must be positive".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_limits_clamp_to_the_ceiling() {
        let s = Settings { default_time_limit_s: 1.0, max_time_limit_s: 3.0, ..Settings::default() };
        assert_eq!(s.time_limit_for(None), 1.0);
        assert_eq!(s.time_limit_for(Some(0.2)), 0.2);
        assert_eq!(s.time_limit_for(Some(30.0)), 3.0);
    }

    #[test]
    fn a_shard_serves_and_subscribes_to_its_maps_only() {
        let all = Settings { prefix: "p".into(), ..Settings::default() };
        assert!(all.serves("anything"));
        assert_eq!(all.map_keys(), vec!["p/maps/*"]);
        assert_eq!(all.obstacle_keys(), vec!["p/obstacles/*/*"]);
        let ids = map_set(&["b".into(), " a".into(), "b".into()]).unwrap();
        assert_eq!(ids.as_deref(), Some(&["a".to_string(), "b".to_string()][..]));
        let shard = Settings { maps: ids, ..all };
        shard.check().unwrap();
        assert!(shard.serves("a") && shard.serves("b") && !shard.serves("c"));
        assert_eq!(shard.map_keys(), vec!["p/maps/a", "p/maps/b"]);
        assert_eq!(shard.obstacle_keys(), vec!["p/obstacles/a/*", "p/obstacles/b/*"]);
        assert_eq!(map_set(&[]).unwrap(), None);
        assert_eq!(map_set(&["".into()]).unwrap(), None);
        assert!(map_set(&["a/b".into()]).unwrap_err().contains("a/b"));
        assert!(map_set(&["*".into()]).is_err());
        assert!(Settings { maps: Some(vec![]), ..Settings::default() }.check().is_err());
        assert!(Settings { maps: Some(vec!["b".into(), "a".into()]), ..Settings::default() }.check().is_err());
    }

    #[test]
    fn defaults_are_valid() {
        let s = Settings::default();
        s.check().unwrap();
        assert!(nomopp_proto::keys::valid_id(&s.instance));
        assert!(Settings { prefix: "a/*".into(), ..s.clone() }.check().is_err());
        assert!(Settings { workers: 0, ..s }.check().is_err());
    }
}
