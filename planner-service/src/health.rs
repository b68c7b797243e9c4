//! `planner-service health`: its flags, turned into a `nomopp_service::health::Probe`.
use clap::Args;
use nomopp_net::CommonArgs;
use nomopp_proto::keys;
use nomopp_service::health::Probe;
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
        if self.session_only {
            Ok(Probe::new(config, None, timeout))
        } else {
            Probe::planner(config, &self.prefix, self.instance.as_deref(), timeout).map_err(|e| format!("--instance: {e}"))
        }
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
        assert_eq!(p.token_key(), Some("nomopp/alive/planner/p1"));
        assert!(parse(&["--session-only"]).probe().unwrap().token_key().is_none());
    }
}
