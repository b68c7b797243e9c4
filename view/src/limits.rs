//! What the view accepts from the network ([`ViewLimits`]) and the tally of what it refused
//! ([`Refusals`]): every message that breaks a limit or does not parse is counted by reason
//! and logged, and the last good state stays.
use serde::Serialize;
use std::collections::BTreeMap;

/// Limits on what the view keeps. The defaults suit a browser: a map of 4 million cells is
/// 4 MB to send once, and the page draws a few hundred robots and obstacles at 10+ Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ViewLimits {
    /// Largest payload read on any key, bytes.
    pub max_payload_bytes: usize,
    /// Largest map kept, cells (`width * height`).
    pub max_map_cells: u64,
    /// Most maps kept.
    pub max_maps: usize,
    /// Most robots kept.
    pub max_robots: usize,
    /// Most obstacles kept, all maps together.
    pub max_obstacles: usize,
    /// Most planner instances kept.
    pub max_planners: usize,
    /// Most points kept of one robot's plan; a longer plan is thinned to this many.
    pub max_path_points: usize,
}

impl Default for ViewLimits {
    fn default() -> Self {
        ViewLimits {
            max_payload_bytes: 32 * 1024 * 1024,
            max_map_cells: 4_000_000,
            max_maps: 16,
            max_robots: 256,
            max_obstacles: 1024,
            max_planners: 32,
            max_path_points: 2000,
        }
    }
}

/// Why an update was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Reason {
    /// The payload is over [`ViewLimits::max_payload_bytes`].
    PayloadTooLarge,
    /// Not the message its key calls for (bad JSON, missing field, non-finite number...).
    Malformed,
    /// An id in the key is not a valid key chunk.
    BadKey,
    /// A map over [`ViewLimits::max_map_cells`].
    MapTooLarge,
    /// A new map beyond [`ViewLimits::max_maps`].
    TooManyMaps,
    /// A new robot beyond [`ViewLimits::max_robots`].
    TooManyRobots,
    /// A new obstacle beyond [`ViewLimits::max_obstacles`].
    TooManyObstacles,
    /// A new planner beyond [`ViewLimits::max_planners`].
    TooManyPlanners,
    /// A map arrived while the map decoder was still busy with earlier ones.
    DecoderBusy,
}

impl Reason {
    /// Every reason, in the order they are listed.
    pub const ALL: [Reason; 9] = [
        Reason::PayloadTooLarge,
        Reason::Malformed,
        Reason::BadKey,
        Reason::MapTooLarge,
        Reason::TooManyMaps,
        Reason::TooManyRobots,
        Reason::TooManyObstacles,
        Reason::TooManyPlanners,
        Reason::DecoderBusy,
    ];

    /// The name used in logs and in `/api/state`.
    pub fn as_str(self) -> &'static str {
        match self {
            Reason::PayloadTooLarge => "payload_too_large",
            Reason::Malformed => "malformed",
            Reason::BadKey => "bad_key",
            Reason::MapTooLarge => "map_too_large",
            Reason::TooManyMaps => "too_many_maps",
            Reason::TooManyRobots => "too_many_robots",
            Reason::TooManyObstacles => "too_many_obstacles",
            Reason::TooManyPlanners => "too_many_planners",
            Reason::DecoderBusy => "decoder_busy",
        }
    }
}

/// Refusals counted by reason.
#[derive(Debug, Clone, Default)]
pub struct Refusals {
    counts: BTreeMap<Reason, u64>,
}

impl Refusals {
    /// Counts one refusal of an update on `key` and logs it: at `warn` for the 1st, 2nd,
    /// 4th, 8th... of each reason (a flood stays readable), at `debug` otherwise.
    pub fn count(&mut self, reason: Reason, key: &str, detail: &str) {
        let n = self.counts.entry(reason).or_insert(0);
        *n += 1;
        if n.is_power_of_two() {
            tracing::warn!(reason = reason.as_str(), key, detail, refused = *n, "view refused an update");
        } else {
            tracing::debug!(reason = reason.as_str(), key, detail, refused = *n, "view refused an update");
        }
    }

    /// How many were refused for `reason`.
    pub fn get(&self, reason: Reason) -> u64 {
        self.counts.get(&reason).copied().unwrap_or(0)
    }

    /// Every reason with its count, zeros included.
    pub fn by_name(&self) -> BTreeMap<&'static str, u64> {
        Reason::ALL.iter().map(|r| (r.as_str(), self.get(*r))).collect()
    }

    /// All refusals.
    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_reason_is_listed_with_zeros() {
        let mut r = Refusals::default();
        r.count(Reason::Malformed, "k", "x");
        r.count(Reason::Malformed, "k", "x");
        let names = r.by_name();
        assert_eq!(names.len(), Reason::ALL.len());
        assert_eq!(names["malformed"], 2);
        assert_eq!(names["too_many_robots"], 0);
        assert_eq!(r.total(), 2);
    }
}
