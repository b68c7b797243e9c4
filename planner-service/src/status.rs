//! `planner-service status`: asks every planner service under a prefix (or one instance) for
//! its status (`{p}/status/{instance}`) and prints it for a person, or as JSON lines for a
//! script (`--json`). Exit code 0 when at least one planner answered, 1 when none did, 2 on
//! bad flags.
use clap::Args;
use nomopp_net::CommonArgs;
use nomopp_proto::keys;
use nomopp_proto::status::Status;
use std::fmt::Write as _;
use std::time::Duration;

/// Flags of `planner-service status`.
#[derive(Debug, Clone, Args)]
pub struct StatusArgs {
    /// zenoh flags (mode defaults to `client`).
    #[command(flatten)]
    pub zenoh: CommonArgs,
    /// Key prefix of every key.
    #[arg(long, env = "NOMOPP_PREFIX", default_value = keys::DEFAULT_PREFIX)]
    pub prefix: String,
    /// Only this planner instance (default: every planner that answers).
    #[arg(long)]
    pub instance: Option<String>,
    /// Print each status as one JSON line (the contract's Status) instead of a table.
    #[arg(long)]
    pub json: bool,
    /// How long to wait for answers, seconds.
    #[arg(long, default_value_t = 3.0)]
    pub timeout_s: f64,
}

impl StatusArgs {
    /// The zenoh config, the key expression to ask and the time limit.
    ///
    /// # Errors
    /// A message naming the flag that cannot be used.
    pub fn query(&self) -> Result<(zenoh::Config, String, Duration), String> {
        let timeout = Duration::try_from_secs_f64(self.timeout_s)
            .ok()
            .filter(|d| !d.is_zero())
            .ok_or_else(|| format!("--timeout-s must be a positive number of seconds, got {}", self.timeout_s))?;
        let key = match self.instance.as_deref() {
            Some(i) if keys::valid_id(i) => keys::status(&self.prefix, i),
            Some(i) => return Err(format!("--instance {i:?} is not a valid key chunk")),
            None => keys::status_all(&self.prefix),
        };
        let mut args = self.zenoh.clone();
        if args.mode.is_none() {
            args.mode = Some("client".to_string());
        }
        Ok((args.to_config().map_err(|e| e.to_string())?, key, timeout))
    }
}

/// Asks `key` for statuses; returns the ones that came back (sorted by instance) and the
/// replies that could not be read.
pub async fn fetch(config: zenoh::Config, key: &str, timeout: Duration) -> Result<(Vec<Status>, Vec<String>), String> {
    let session = tokio::time::timeout(timeout, zenoh::open(config))
        .await
        .map_err(|_| format!("no zenoh session within {timeout:?}"))?
        .map_err(|e| format!("zenoh open: {e}"))?;
    let mut out = Vec::new();
    let mut bad = Vec::new();
    // A router may need a moment to learn the planners' queryables: ask again until one answers.
    let deadline = tokio::time::Instant::now() + timeout;
    while out.is_empty() && tokio::time::Instant::now() < deadline {
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        let replies = session.get(key).timeout(left).await.map_err(|e| format!("get {key}: {e}"))?;
        while let Ok(Ok(reply)) = tokio::time::timeout_at(deadline, replies.recv_async()).await {
            match reply.result() {
                Ok(sample) => match serde_json::from_slice::<Status>(&sample.payload().to_bytes()) {
                    Ok(s) => out.push(s),
                    Err(e) => bad.push(format!("{}: {e}", sample.key_expr())),
                },
                Err(e) => bad.push(String::from_utf8_lossy(&e.payload().to_bytes()).into_owned()),
            }
        }
        if out.is_empty() {
            tokio::time::sleep(Duration::from_millis(100).min(deadline.saturating_duration_since(tokio::time::Instant::now()))).await;
        }
    }
    let _ = tokio::time::timeout(Duration::from_secs(1), session.close()).await;
    out.sort_by(|a, b| a.instance.cmp(&b.instance));
    Ok((out, bad))
}

fn duration(s: f64) -> String {
    let t = s.max(0.0) as u64;
    match (t / 3600, t / 60 % 60, t % 60) {
        (0, 0, s) => format!("{s} s"),
        (0, m, s) => format!("{m} min {s:02} s"),
        (h, m, s) => format!("{h} h {m:02} min {s:02} s"),
    }
}

/// A status for a person: a few lines of totals and one row per robot.
pub fn render(s: &Status) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "planner {}  version {}  up {}", s.instance, s.version, duration(s.uptime_s));
    if s.maps.is_empty() {
        let _ = writeln!(o, "  maps: none");
    }
    for m in &s.maps {
        let _ = writeln!(
            o,
            "  map {}  version {}  {} x {} cells of {} m  origin ({}, {})  {} obstacles",
            m.map_id, m.version, m.width, m.height, m.resolution, m.origin.x, m.origin.y, m.obstacles
        );
    }
    let count = |st: &str| s.robots.iter().filter(|r| r.state == st).count();
    let _ = writeln!(
        o,
        "  robots: {} ({} driving, {} waiting, {} stopped, {} idle); {} forgotten after the robot timeout",
        s.robots.len(),
        count("driving"),
        count("waiting"),
        count("stopped"),
        count("idle"),
        s.robots_expired
    );
    if !s.robots.is_empty() {
        let _ = writeln!(o, "    {:<16} {:>7} {:<22} {:>4} {:<8} {:>10} {:>8} {:>7} {:>7} {:>5}", "robot", "session", "plan", "rev", "state", "last stamp", "silent s", "left m", "replans", "waits");
        for r in &s.robots {
            let _ = writeln!(
                o,
                "    {:<16} {:>7} {:<22} {:>4} {:<8} {:>10.2} {:>8.1} {:>7} {:>7} {:>5}",
                r.robot_id,
                r.session,
                r.plan_id.as_deref().unwrap_or("-"),
                r.revision,
                r.state,
                r.last_stamp,
                r.silent_s,
                r.remaining_m.map_or("-".to_string(), |m| format!("{m:.1}")),
                r.replans,
                r.waits
            );
        }
    }
    let _ = writeln!(o, "  obstacles: {} held, {} expired, {} deleted", s.obstacles.held, s.obstacles.expired, s.obstacles.deleted);
    let refused: Vec<String> = s.refused.iter().filter(|(_, n)| **n > 0).map(|(k, n)| format!("{k} {n}")).collect();
    let _ = writeln!(o, "  refused: {}", if refused.is_empty() { "nothing".to_string() } else { refused.join(", ") });
    let failed: Vec<String> = s.plans.failed.iter().map(|(k, n)| format!("{k} {n}")).collect();
    let _ = writeln!(
        o,
        "  plans: {} queued, {} running, {} answered, failed: {}",
        s.plans.queued,
        s.plans.running,
        s.plans.answered,
        if failed.is_empty() { "none".to_string() } else { failed.join(", ") }
    );
    let l = &s.replan_latency_ms;
    let _ = writeln!(
        o,
        "  replans: {}; update to Replan over the latest {}: p50 {:.2} ms, p90 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        s.replans, l.samples, l.p50, l.p90, l.p99, l.max
    );
    if let Some(m) = &s.memory {
        let mb = |b: u64| b as f64 / (1u64 << 20) as f64;
        let _ = writeln!(
            o,
            "  memory: {:.1} MB resident; heap {:.1} MB in use, {:.1} MB free, {:.1} MB mapped; {} trims",
            mb(m.resident_bytes),
            mb(m.heap_in_use_bytes),
            mb(m.heap_free_bytes),
            mb(m.mmapped_bytes),
            m.trims
        );
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use nomopp_proto::status::{LatencyMs, MemoryStatus, ObstacleCounts, PlanCounts, RobotStatus};

    #[test]
    fn a_status_reads_for_a_person() {
        let s = Status {
            instance: "p1".into(),
            version: "0.1.0".into(),
            uptime_s: 3723.0,
            maps: vec![],
            robots: vec![RobotStatus {
                robot_id: "r1".into(),
                map_id: "m".into(),
                session: 2,
                plan_id: Some("p1-4".into()),
                revision: 3,
                last_stamp: 12.5,
                silent_s: 0.1,
                state: "waiting".into(),
                remaining_m: Some(7.25),
                speed: 0.0,
                replans: 4,
                waits: 1,
                examined_stamp: Some(12.5),
            }],
            obstacles: ObstacleCounts { held: 2, expired: 1, deleted: 0 },
            robots_expired: 0,
            refused: [("stale".to_string(), 3), ("invalid".to_string(), 0)].into_iter().collect(),
            plans: PlanCounts { queued: 0, running: 1, answered: 9, failed: [("no_path".to_string(), 2)].into_iter().collect() },
            replans: 4,
            replan_latency_ms: LatencyMs { samples: 4, p50: 1.0, p90: 2.0, p99: 3.0, max: 3.0 },
            memory: Some(MemoryStatus { resident_bytes: 31 << 20, heap_in_use_bytes: 12 << 20, heap_free_bytes: 3 << 20, mmapped_bytes: 4 << 20, trims: 7 }),
        };
        let text = render(&s);
        assert!(text.contains("up 1 h 02 min 03 s"), "{text}");
        assert!(text.contains("1 waiting"), "{text}");
        assert!(text.contains("p1-4") && text.contains("7.2"), "{text}");
        assert!(text.contains("refused: stale 3\n"), "{text}");
        assert!(text.contains("failed: no_path 2"), "{text}");
        assert!(text.contains("memory: 31.0 MB resident; heap 12.0 MB in use, 3.0 MB free"), "{text}");
    }

    #[test]
    fn bad_flags_are_messages() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            status: StatusArgs,
        }
        let parse = |a: &[&str]| Cli::try_parse_from(std::iter::once("x").chain(a.iter().copied())).unwrap().status;
        assert!(parse(&["--instance", "a/b"]).query().unwrap_err().contains("--instance"));
        assert!(parse(&["--timeout-s", "0"]).query().unwrap_err().contains("--timeout-s"));
        assert_eq!(parse(&["--prefix", "s3/n"]).query().unwrap().1, "s3/n/status/*");
        assert_eq!(parse(&["--instance", "p1"]).query().unwrap().1, "nomopp/status/p1");
    }
}
