//! What the front counts ([`FrontStats`]): maps installed, goals and their ends, and every
//! refusal by kind, each logged at `warn` (the first ten of each kind, then every hundredth).
use std::sync::atomic::{AtomicU64, Ordering};

/// Counters of what the front did and refused.
#[derive(Debug, Default)]
pub struct FrontStats {
    /// Maps installed.
    pub maps_installed: AtomicU64,
    /// Goals accepted.
    pub goals_accepted: AtomicU64,
    /// Goals that ended with a path.
    pub goals_succeeded: AtomicU64,
    /// Goals that ended without one.
    pub goals_aborted: AtomicU64,
    /// Payloads over their limit.
    pub refused_oversized: AtomicU64,
    /// Payloads that are not the expected CDR message, or maps that do not convert.
    pub refused_malformed: AtomicU64,
    /// Queries without a readable rmw_zenoh attachment.
    pub refused_attachment: AtomicU64,
    /// Goals not accepted: too many in flight, or the id is in use.
    pub refused_busy: AtomicU64,
    /// Bridged requests whose first 16 bytes zenoh-bridge-ros2dds had cut (a DDS client
    /// without rmw_cyclonedds's request header) and the front put back.
    pub bridge_requests_restored: AtomicU64,
}

impl FrontStats {
    /// Total refusals of every kind.
    pub fn refusals(&self) -> u64 {
        [&self.refused_oversized, &self.refused_malformed, &self.refused_attachment, &self.refused_busy]
            .iter()
            .map(|c| c.load(Ordering::Relaxed))
            .sum()
    }
}

pub(super) fn refuse(counter: &AtomicU64, kind: &'static str, detail: &dyn std::fmt::Display) {
    let n = counter.fetch_add(1, Ordering::Relaxed) + 1;
    // `is_multiple_of` is newer than the workspace's rust-version (1.85).
    #[allow(clippy::manual_is_multiple_of)]
    if n <= 10 || n % 100 == 0 {
        tracing::warn!(kind, count = n, "ROS 2 front refused: {detail}");
    }
}
