//! The planner service's status, the answer to a get on `{p}/status/{instance}`: what it
//! holds (maps, robots, obstacles), what it refused and why, how its plan queries and
//! Replans went, and how long it has run. A nomopp extension of the contract.
use crate::msg::Point;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One map held.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapStatus {
    /// The map id.
    pub map_id: String,
    /// Its version (unique and increasing within the service).
    pub version: u64,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// Cell edge, metres.
    pub resolution: f64,
    /// World position of cell (0, 0)'s corner.
    pub origin: Point,
    /// Obstacles held on it.
    pub obstacles: u32,
}

/// One robot held.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotStatus {
    /// The robot id.
    pub robot_id: String,
    /// The map of its latest state.
    pub map_id: String,
    /// Its session number: 1 for the first seen, one more for each restart of its stream.
    pub session: u64,
    /// The plan it is tracked on, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan_id: Option<String>,
    /// The revision of that plan's path (0: as planned).
    #[serde(default)]
    pub revision: u32,
    /// The stamp of its latest state (world time).
    pub last_stamp: f64,
    /// Seconds of the service's clock since its latest state arrived.
    pub silent_s: f64,
    /// `driving`, `waiting` or `stopped` while tracked; `idle` without a tracked plan.
    pub state: String,
    /// Path length left to its goal, metres (tracked robots).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub remaining_m: Option<f64>,
    /// Its latest speed, m/s.
    #[serde(default)]
    pub speed: f64,
    /// Replans sent for its current plan: follows, waits and stops.
    #[serde(default)]
    pub replans: u32,
    /// `wait` Replans among them.
    #[serde(default)]
    pub waits: u32,
    /// The stamp of the latest state of the robot the tracker has examined: its decision on
    /// that state, and any Replan it brought, are out (tracked robots).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub examined_stamp: Option<f64>,
}

/// What happened to obstacles.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ObstacleCounts {
    /// Held now, on all maps.
    pub held: u64,
    /// Expired after `--obstacle-ttl-s` without an update.
    pub expired: u64,
    /// Removed by a delete on their key.
    pub deleted: u64,
}

/// How plan queries went.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanCounts {
    /// Admitted and waiting for a worker.
    pub queued: u32,
    /// Running.
    pub running: u32,
    /// Answered with a path.
    pub answered: u64,
    /// Answered with an error, by code.
    pub failed: BTreeMap<String, u64>,
}

/// Latency percentiles, milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencyMs {
    /// Samples they are taken over.
    pub samples: u64,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

/// The reply to a get on `{p}/status/{instance}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// The instance (the last chunk of its liveliness token).
    pub instance: String,
    /// The service's version.
    pub version: String,
    /// Seconds since it started.
    pub uptime_s: f64,
    /// The maps held, sorted by id.
    pub maps: Vec<MapStatus>,
    /// The robots held, sorted by id.
    pub robots: Vec<RobotStatus>,
    /// Obstacles.
    pub obstacles: ObstacleCounts,
    /// Robots forgotten after `--robot-timeout-s` of silence.
    #[serde(default)]
    pub robots_expired: u64,
    /// Updates refused, by reason (every reason listed, zeros included).
    pub refused: BTreeMap<String, u64>,
    /// Plan queries.
    pub plans: PlanCounts,
    /// Replans published.
    pub replans: u64,
    /// Update-to-Replan latency over the latest Replans (up to 4096).
    pub replan_latency_ms: LatencyMs,
    /// The process's memory (absent where the allocator cannot be asked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub memory: Option<MemoryStatus>,
}

/// The process's memory as the system and the allocator count it: a heap in use that grows
/// is a leak; a free heap that grows is memory kept from a burst (trims give it back).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct MemoryStatus {
    /// Resident set size.
    pub resident_bytes: u64,
    /// Bytes handed out by malloc and not yet freed, every arena.
    pub heap_in_use_bytes: u64,
    /// Free bytes the allocator holds, every arena.
    pub heap_free_bytes: u64,
    /// Bytes in chunks malloc mapped on their own (large blocks).
    pub mmapped_bytes: u64,
    /// Heap trims since the process started.
    pub trims: u64,
}
