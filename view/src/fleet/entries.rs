//! What the fleet keeps of each map, robot, obstacle and planner, and how long it keeps the
//! silent ones ([`Lifetimes`]).
#[cfg(doc)]
use super::map::cell;
use super::plan::Plan;
use nomopp_proto::msg::{Obstacle, Point, Replan, RobotState};
use nomopp_proto::status::Status;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// One map: its geometry and its cells, one class byte each (`cells[cy*width + cx]`).
#[derive(Debug, Clone)]
pub struct MapEntry {
    /// Increases with every map the view accepts (any id).
    pub version: u64,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// Cell edge, metres.
    pub resolution: f64,
    /// World position of cell (0, 0)'s corner.
    pub origin: Point,
    /// One [`cell`] class per cell, row-major from the origin's row.
    pub cells: Arc<Vec<u8>>,
}

/// One robot.
#[derive(Debug, Clone)]
pub struct RobotEntry {
    /// Its colour on the page, `#rrggbb`, fixed when the robot is first seen.
    pub color: String,
    /// Its latest state (none yet when a Replan or a schedule named it first).
    pub state: Option<RobotState>,
    /// When that state arrived.
    pub received: Instant,
    /// Footprint radius, metres (from the schedule; 0.3 m, the protocol's default, until then).
    pub radius: f64,
    /// Replans seen.
    pub replans: u32,
    /// `wait` Replans seen.
    pub waits: u32,
    /// The latest Replan, its `path` moved into [`RobotEntry::plan`].
    pub last_replan: Option<Replan>,
    /// Its plan, if the view has seen one.
    pub plan: Option<Plan>,
    /// `driving` / `waiting` / `stopped` / `idle`, from the schedule or a planner's status.
    pub state_name: Option<String>,
    /// Path length left, metres, as a planner's status reports it.
    pub status_remaining_m: Option<f64>,
    /// Bumped whenever the plan or the last Replan changes (the live stream resends them).
    pub rev: u64,
}

/// One obstacle.
#[derive(Debug, Clone, Copy)]
pub struct ObstacleEntry {
    /// As last received.
    pub obstacle: Obstacle,
    /// When.
    pub received: Instant,
}

/// One planner instance.
#[derive(Debug, Clone)]
pub struct PlannerEntry {
    /// Whether its liveliness token is up.
    pub alive: bool,
    /// Its latest status, if it answered.
    pub status: Option<Status>,
    /// When that status arrived.
    pub status_at: Option<Instant>,
    /// When the view last heard of it at all.
    pub seen: Instant,
}

/// How long silent things are kept.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lifetimes {
    /// A robot without a state for this long is dropped.
    pub robot_timeout: Duration,
    /// An obstacle without an update for this long is dropped.
    pub obstacle_ttl: Duration,
    /// A planner without a token and without a status for this long is dropped.
    pub planner_timeout: Duration,
}

impl Default for Lifetimes {
    fn default() -> Self {
        Lifetimes { robot_timeout: Duration::from_secs(30), obstacle_ttl: Duration::from_secs(10), planner_timeout: Duration::from_secs(30) }
    }
}
