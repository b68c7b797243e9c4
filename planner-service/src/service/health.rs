//! `planner-service health`: a one-shot probe for container healthchecks and scripts.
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
//!   plan queryable (see [`crate::service`]), and it disappears when the planner's session
//!   dies or is cut off (after the zenoh lease).
use clap::Args;
use nomopp_proto::cli::CommonArgs;
use nomopp_proto::keys;
use serde::Serialize;
use std::time::Duration;

/// Flags of `planner-service health`.
#[derive(Debug, Clone, Args)]
pub struct HealthArgs {
    /// zenoh flags (mode defaults to `client`).
    #[command(flatten)]
    pub zenoh: CommonArgs,
    /// Key prefix of every key.
    #[arg(long, env = "NOMOPP_PREFIX", default_value = keys::DEFAULT_PREFIX)]
    pub prefix: String,
    /// The planner instance whose token must be alive (default: any planner).
    #[arg(long, env = "NOMOPP_INSTANCE")]
    pub instance: Option<String>,
    /// Only check that a session can be opened (a router's healthcheck).
    #[arg(long)]
    pub session_only: bool,
    /// Time limit of the whole check, seconds.
    #[arg(long, default_value_t = 3.0)]
    pub timeout_s: f64,
}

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

impl HealthArgs {
    /// Checks the flags and builds the probe.
    ///
    /// # Errors
    /// A message naming the flag or config value that cannot be used.
    pub fn probe(&self) -> Result<Probe, String> {
        let timeout = Duration::try_from_secs_f64(self.timeout_s)
            .ok()
            .filter(|d| !d.is_zero())
            .ok_or_else(|| format!("--timeout-s must be a positive number of seconds, got {}", self.timeout_s))?;
        let mut args = self.zenoh.clone();
        if args.mode.is_none() {
            args.mode = Some("client".to_string());
        }
        let config = args.to_config().map_err(|e| e.to_string())?;
        let token_key = if self.session_only {
            None
        } else {
            let instance = self.instance.as_deref().unwrap_or("*");
            if instance != "*" && !keys::valid_id(instance) {
                return Err(format!("--instance {instance:?} is not a valid key chunk"));
            }
            Some(keys::alive_planner(&self.prefix, instance))
        };
        Ok(Probe { config, token_key, timeout })
    }
}

impl Probe {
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
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        health: HealthArgs,
    }

    fn parse(args: &[&str]) -> HealthArgs {
        let mut v = vec!["x"];
        v.extend_from_slice(args);
        Cli::try_parse_from(v).unwrap().health
    }

    #[test]
    fn bad_flags_are_messages() {
        assert!(parse(&["--timeout-s", "0"]).probe().unwrap_err().contains("--timeout-s"));
        assert!(parse(&["--timeout-s", "NaN"]).probe().is_err());
        assert!(parse(&["--instance", "a/b"]).probe().unwrap_err().contains("--instance"));
        let p = parse(&["--instance", "p1"]).probe().unwrap();
        assert_eq!(p.token_key.as_deref(), Some("nomopp/alive/planner/p1"));
        assert_eq!(p.config.get_json("mode").unwrap(), r#""client""#);
        assert!(parse(&["--session-only"]).probe().unwrap().token_key.is_none());
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn nothing_listening_is_unhealthy_not_a_panic() {
        let port = std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).unwrap().port();
        let ep = format!("tcp/127.0.0.1:{port}");
        let r = parse(&["-e", &ep, "--no-multicast-scouting", "--session-only", "--timeout-s", "2"]).probe().unwrap().run().await;
        assert!(!r.ok);
        assert!(r.problem.unwrap().contains("zenoh open"));
    }
}
