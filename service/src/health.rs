//! The probe behind `planner-service health`: a one-shot check for container healthchecks and scripts.
//!
//! It opens a zenoh session (client mode unless `-m` says otherwise, so it goes through the
//! router it is pointed at) and, unless `--session-only`, asks for the planner liveliness
//! token `{p}/alive/planner/{instance}` (any instance without `--instance`). It prints one
//! JSON line and exits 0 when healthy, 1 when not (no session within the time limit, or no
//! token), 2 when the flags or the config are unusable.
//!
//! - `--session-only` answers "does the router accept a session from me?": a listener is up,
//!   and TLS and user/password authentication (when configured) let this client in.
//! - Otherwise it answers "is this planner serving?": the token is declared only after the
//!   plan queryable (see [`crate`]), and it disappears when the planner's session
//!   dies or is cut off (after the zenoh lease).
use nomopp_proto::keys;
use serde::Serialize;
use std::time::Duration;

/// What the probe found, printed as one JSON line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HealthReport {
    /// Healthy.
    pub ok: bool,
    /// The liveliness tokens seen (empty with `--session-only`).
    pub planners: Vec<String>,
    /// Why it is not healthy.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub problem: Option<String>,
}

impl HealthReport {
    fn bad(problem: String) -> Self {
        HealthReport { ok: false, planners: Vec::new(), problem: Some(problem) }
    }
}

/// A checked probe: its zenoh config, the key to look for (none: session only) and the time limit.
#[derive(Debug)]
pub struct Probe {
    config: zenoh::Config,
    token_key: Option<String>,
    timeout: Duration,
}

impl Probe {
    /// A probe that opens a session with `config` and, with `token_key`, looks for that
    /// liveliness token (a key expression: `{p}/alive/planner/*` for any planner), all within
    /// `timeout`.
    pub fn new(config: zenoh::Config, token_key: Option<String>, timeout: Duration) -> Self {
        Probe { config, token_key, timeout }
    }

    /// A probe for a planner's token (any planner with `instance` `None`) under `prefix`.
    ///
    /// # Errors
    /// A message when `instance` is not a valid key chunk or `timeout` is zero.
    pub fn planner(config: zenoh::Config, prefix: &str, instance: Option<&str>, timeout: Duration) -> Result<Self, String> {
        if timeout.is_zero() {
            return Err("the probe's time limit must be positive".into());
        }
        let instance = instance.unwrap_or("*");
        if instance != "*" && !keys::valid_id(instance) {
            return Err(format!("instance {instance:?} is not a valid key chunk"));
        }
        Ok(Probe::new(config, Some(keys::alive_planner(prefix, instance)), timeout))
    }

    /// The liveliness key expression looked for (none: the session only).
    pub fn token_key(&self) -> Option<&str> {
        self.token_key.as_deref()
    }

    /// Runs the probe. Never fails: every problem is a [`HealthReport`] with `ok: false`.
    pub async fn run(self) -> HealthReport {
        let deadline = tokio::time::Instant::now() + self.timeout;
        let session = match tokio::time::timeout_at(deadline, zenoh::open(self.config)).await {
            Ok(Ok(s)) => s,
            Ok(Err(e)) => return HealthReport::bad(format!("zenoh open: {e}")),
            Err(_) => return HealthReport::bad(format!("zenoh open: no session within {:?}", self.timeout)),
        };
        let report = match &self.token_key {
            None => HealthReport { ok: true, planners: Vec::new(), problem: None },
            Some(key) => tokens(&session, key, deadline).await,
        };
        let _ = tokio::time::timeout(Duration::from_secs(1), session.close()).await;
        report
    }
}

async fn tokens(session: &zenoh::Session, key: &str, deadline: tokio::time::Instant) -> HealthReport {
    let left = deadline.saturating_duration_since(tokio::time::Instant::now()).max(Duration::from_millis(100));
    let replies = match session.liveliness().get(key).timeout(left).await {
        Ok(r) => r,
        Err(e) => return HealthReport::bad(format!("liveliness get {key}: {e}")),
    };
    let mut planners = Vec::new();
    while let Ok(Ok(reply)) = tokio::time::timeout_at(deadline, replies.recv_async()).await {
        if let Ok(sample) = reply.result() {
            planners.push(sample.key_expr().as_str().to_string());
        }
    }
    planners.sort();
    planners.dedup();
    if planners.is_empty() {
        HealthReport { ok: false, planners, problem: Some(format!("no liveliness token on {key}")) }
    } else {
        HealthReport { ok: true, planners, problem: None }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_planner_probe_checks_its_instance() {
        let c = zenoh::Config::default();
        let p = Probe::planner(c.clone(), "nomopp", Some("p1"), Duration::from_secs(1)).unwrap();
        assert_eq!(p.token_key(), Some("nomopp/alive/planner/p1"));
        assert_eq!(Probe::planner(c.clone(), "nomopp", None, Duration::from_secs(1)).unwrap().token_key(), Some("nomopp/alive/planner/*"));
        assert!(Probe::planner(c.clone(), "nomopp", Some("a/b"), Duration::from_secs(1)).is_err());
        assert!(Probe::planner(c, "nomopp", None, Duration::ZERO).is_err());
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn nothing_listening_is_unhealthy_not_a_panic() {
        let port = std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).unwrap().port();
        let mut c = zenoh::Config::default();
        c.insert_json5("mode", r#""client""#).unwrap();
        c.insert_json5("connect/endpoints", &format!(r#"["tcp/127.0.0.1:{port}"]"#)).unwrap();
        c.insert_json5("scouting/multicast/enabled", "false").unwrap();
        let r = Probe::new(c, None, Duration::from_secs(2)).run().await;
        assert!(!r.ok);
        assert!(r.problem.unwrap().contains("zenoh open"));
    }
}
