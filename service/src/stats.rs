//! Figures the service keeps about itself, for its status ([`crate::status`]), its logs and
//! the benches: what it refused and why ([`Refusals`]), how its plan queries ended
//! ([`PlanCounters`]), and the tracker's latencies and robots ([`TrackerStats`]).
//!
//! Nothing is refused in silence: every dropped update is counted by [`Refusal`] and logged
//! as a WARN naming the key and the reason, at most once per second per reason (with the
//! number suppressed since), so a flood cannot flood the log.
use nomopp_planning::supervise::RobotSummary;
use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Why an update that arrived was not applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Refusal {
    /// An older stamp than the one held, within the same session.
    Stale,
    /// A payload that does not decode or breaks a rule of the contract.
    Invalid,
    /// A payload over `--max-payload-bytes`.
    Oversized,
    /// A key whose ids are not valid key chunks.
    BadKey,
    /// A new map, obstacle or robot beyond its limit.
    OverLimit,
    /// A robot state on a map this shard does not serve.
    NotServed,
    /// An older map version finished building after a newer one was installed.
    Superseded,
    /// A world change the tracker's queue had no room for.
    TrackerQueueFull,
}

impl Refusal {
    /// Every reason, in the order the status lists them.
    pub const ALL: [Refusal; 8] = [
        Refusal::Stale,
        Refusal::Invalid,
        Refusal::Oversized,
        Refusal::BadKey,
        Refusal::OverLimit,
        Refusal::NotServed,
        Refusal::Superseded,
        Refusal::TrackerQueueFull,
    ];

    /// The name used in the status and the logs.
    pub fn as_str(self) -> &'static str {
        match self {
            Refusal::Stale => "stale",
            Refusal::Invalid => "invalid",
            Refusal::Oversized => "oversized",
            Refusal::BadKey => "bad_key",
            Refusal::OverLimit => "over_limit",
            Refusal::NotServed => "not_served",
            Refusal::Superseded => "superseded",
            Refusal::TrackerQueueFull => "tracker_queue_full",
        }
    }
}

/// Shortest interval between two WARN lines of the same reason.
const LOG_EVERY: Duration = Duration::from_secs(1);

#[derive(Debug, Default)]
struct Throttle {
    last: Option<Instant>,
    suppressed: u64,
}

/// Refused updates, counted by reason and logged with a rate limit.
#[derive(Debug, Default)]
pub struct Refusals {
    counts: [AtomicU64; 8],
    throttle: Mutex<BTreeMap<Refusal, Throttle>>,
}

impl Refusals {
    /// Counts one refusal of the update on `key` and logs it (rate-limited per reason).
    pub fn refuse(&self, reason: Refusal, key: &str, detail: &str) {
        self.counts[reason as usize].fetch_add(1, Ordering::Relaxed);
        let now = Instant::now();
        let mut t = self.throttle.lock().unwrap_or_else(|p| p.into_inner());
        let th = t.entry(reason).or_default();
        if th.last.is_some_and(|l| now.duration_since(l) < LOG_EVERY) {
            th.suppressed += 1;
            return;
        }
        let suppressed = std::mem::take(&mut th.suppressed);
        th.last = Some(now);
        drop(t);
        tracing::warn!(key, reason = reason.as_str(), detail, suppressed_since_last = suppressed, "update refused");
    }

    /// How many updates were refused for `reason`.
    pub fn count(&self, reason: Refusal) -> u64 {
        self.counts[reason as usize].load(Ordering::Relaxed)
    }

    /// Every reason with its count (zeros included).
    pub fn all(&self) -> BTreeMap<String, u64> {
        Refusal::ALL.iter().map(|r| (r.as_str().to_string(), self.count(*r))).collect()
    }
}

/// How the plan queries ended: answered with a path, or failed with an error code.
#[derive(Debug, Default)]
pub struct PlanCounters {
    answered: AtomicU64,
    failed: Mutex<BTreeMap<String, u64>>,
}

impl PlanCounters {
    /// One query answered with a path.
    pub fn answered(&self) {
        self.answered.fetch_add(1, Ordering::Relaxed);
    }

    /// One query answered with the error `code`.
    pub fn failed(&self, code: &str) {
        *self.failed.lock().unwrap_or_else(|p| p.into_inner()).entry(code.to_string()).or_default() += 1;
    }

    /// `(answered, failed by code)`.
    pub fn snapshot(&self) -> (u64, BTreeMap<String, u64>) {
        (self.answered.load(Ordering::Relaxed), self.failed.lock().unwrap_or_else(|p| p.into_inner()).clone())
    }
}

/// Latency figures of a tracker: from an update's arrival in the world to the end of its
/// examination, and, for updates that produced a Replan, to the Replan's publication; the
/// triggers it did not examine; and what it last reported of each watched robot.
#[derive(Debug, Default)]
pub struct TrackerStats {
    inner: Mutex<StatsInner>,
}

#[derive(Debug, Default)]
struct StatsInner {
    examined_s: Vec<f32>,
    replanned_s: Vec<f32>,
    /// The latest Replan latencies, for the status's percentiles.
    recent_replans_s: VecDeque<f32>,
    replans: u64,
    /// Triggers handled together with an identical one queued beside them.
    coalesced: u64,
    /// Triggers dropped on a full queue.
    dropped: u64,
    robots: Vec<RobotSummary>,
}

/// Most samples kept of each kind for [`TrackerStats::take`] (the oldest are dropped beyond it).
const MAX_SAMPLES: usize = 1 << 20;

/// Replan latencies the status's percentiles are taken over (the latest ones).
const RECENT_SAMPLES: usize = 4096;

/// Percentiles of a set of latencies, milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Percentiles {
    /// Samples.
    pub samples: u64,
    /// Median.
    pub p50_ms: f64,
    /// 90th percentile.
    pub p90_ms: f64,
    /// 99th percentile.
    pub p99_ms: f64,
    /// Largest.
    pub max_ms: f64,
}

impl Percentiles {
    /// The percentiles of `seconds` (nearest rank).
    pub fn of(seconds: &[f32]) -> Self {
        if seconds.is_empty() {
            return Percentiles::default();
        }
        let mut v: Vec<f32> = seconds.to_vec();
        v.sort_by(f32::total_cmp);
        let at = |q: f64| f64::from(v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]) * 1e3;
        Percentiles { samples: v.len() as u64, p50_ms: at(0.5), p90_ms: at(0.9), p99_ms: at(0.99), max_ms: at(1.0) }
    }
}

impl TrackerStats {
    fn lock(&self) -> std::sync::MutexGuard<'_, StatsInner> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub(crate) fn record(&self, seconds: f64, replanned: bool) {
        let mut s = self.lock();
        if replanned {
            s.replans += 1;
            if s.recent_replans_s.len() >= RECENT_SAMPLES {
                s.recent_replans_s.pop_front();
            }
            s.recent_replans_s.push_back(seconds as f32);
        }
        let v = if replanned { &mut s.replanned_s } else { &mut s.examined_s };
        if v.len() >= MAX_SAMPLES {
            v.clear();
        }
        v.push(seconds as f32);
    }

    pub(crate) fn count_coalesced(&self) {
        self.lock().coalesced += 1;
    }

    pub(crate) fn count_dropped(&self) -> u64 {
        let mut s = self.lock();
        s.dropped += 1;
        s.dropped
    }

    pub(crate) fn set_robots(&self, robots: Vec<RobotSummary>) {
        self.lock().robots = robots;
    }

    /// `(examined, replanned)` latencies in seconds recorded so far, and clears them.
    pub fn take(&self) -> (Vec<f32>, Vec<f32>) {
        let mut s = self.lock();
        (std::mem::take(&mut s.examined_s), std::mem::take(&mut s.replanned_s))
    }

    /// Percentiles of the latest Replan latencies (up to 4096).
    pub fn recent_replan_latency(&self) -> Percentiles {
        let s = self.lock();
        let v: Vec<f32> = s.recent_replans_s.iter().copied().collect();
        drop(s);
        Percentiles::of(&v)
    }

    /// Replans published so far.
    pub fn replans(&self) -> u64 {
        self.lock().replans
    }

    /// Triggers coalesced with an identical one already queued.
    pub fn coalesced(&self) -> u64 {
        self.lock().coalesced
    }

    /// Triggers dropped because the tracker's queue was full.
    pub fn dropped(&self) -> u64 {
        self.lock().dropped
    }

    /// What the tracker last reported of each watched robot, sorted by id.
    pub fn robots(&self) -> Vec<RobotSummary> {
        self.lock().robots.clone()
    }
}

/// Everything the service counts about itself, shared by its tasks.
#[derive(Debug)]
pub struct ServiceStats {
    /// When the service started.
    pub started: Instant,
    /// Refused updates.
    pub refusals: Refusals,
    /// Plan queries.
    pub plans: PlanCounters,
    /// The tracker.
    pub tracker: TrackerStats,
    /// Robots forgotten after `--robot-timeout-s` of silence.
    pub robots_expired: AtomicU64,
    /// Obstacles expired after `--obstacle-ttl-s` without an update.
    pub obstacles_expired: AtomicU64,
    /// Obstacles removed by a delete on their key.
    pub obstacles_deleted: AtomicU64,
}

impl Default for ServiceStats {
    fn default() -> Self {
        ServiceStats {
            started: Instant::now(),
            refusals: Refusals::default(),
            plans: PlanCounters::default(),
            tracker: TrackerStats::default(),
            robots_expired: AtomicU64::new(0),
            obstacles_expired: AtomicU64::new(0),
            obstacles_deleted: AtomicU64::new(0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusals_are_counted_by_reason() {
        let r = Refusals::default();
        for _ in 0..1000 {
            r.refuse(Refusal::Stale, "p/robots/r1/state", "stamp 1 is older than 2");
        }
        r.refuse(Refusal::Invalid, "p/obstacles/m/o", "bad json");
        assert_eq!(r.count(Refusal::Stale), 1000);
        assert_eq!(r.count(Refusal::Invalid), 1);
        assert_eq!(r.all()["over_limit"], 0);
        assert_eq!(r.all().len(), Refusal::ALL.len());
    }

    #[test]
    fn percentiles_take_the_nearest_rank() {
        let v: Vec<f32> = (1..=100).map(|i| i as f32 / 1000.0).collect();
        let p = Percentiles::of(&v);
        assert_eq!(p.samples, 100);
        assert!((p.p50_ms - 50.0).abs() < 1e-3 && (p.p99_ms - 99.0).abs() < 1e-3 && (p.max_ms - 100.0).abs() < 1e-3);
        assert_eq!(Percentiles::of(&[]), Percentiles::default());
    }
}
