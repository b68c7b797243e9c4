//! Service settings: what `planner-service serve` reads from its flags and `NOMOPP_*`
//! environment variables, as one plain value handed to [`crate::service::run`].
use nomopp_proto::validate::Limits;
use std::time::Duration;

/// Everything the service needs besides the zenoh config. Build it with
/// [`Settings::default`] and change fields, or from the command line through
/// [`crate::service::ServeArgs::settings`].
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
    /// ([`crate::replan::ReplanParams`], documented defaults).
    pub replan: crate::replan::ReplanParams,
    /// World changes queued for the tracker; beyond it they are dropped with a warning.
    pub tracker_queue: usize,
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
            replan: crate::replan::ReplanParams::default(),
            tracker_queue: 4096,
        }
    }
}

impl Settings {
    /// The time limit a request gets: its own, clamped to the ceiling, else the default.
    pub fn time_limit_for(&self, requested_s: Option<f64>) -> f64 {
        requested_s.unwrap_or(self.default_time_limit_s).min(self.max_time_limit_s)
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
        if self.map_builders == 0 {
            return Err("map builders must be at least 1".into());
        }
        for (name, v) in [("default time limit", self.default_time_limit_s), ("time limit ceiling", self.max_time_limit_s)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be positive and finite, got {v}"));
            }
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
    fn defaults_are_valid() {
        let s = Settings::default();
        s.check().unwrap();
        assert!(nomopp_proto::keys::valid_id(&s.instance));
        assert!(Settings { prefix: "a/*".into(), ..s.clone() }.check().is_err());
        assert!(Settings { workers: 0, ..s }.check().is_err());
    }
}
