//! The fleet's schedule as the planner service publishes it on `{p}/schedule/{map_id}`:
//! every tracked robot's itinerary (where it will be when, in world time) and its planned
//! waits. A nomopp extension of the contract, for other systems and the live view.
use serde::{Deserialize, Serialize};

/// One knot of an itinerary: the robot's centre at world time `t`; between knots it moves
/// on a straight line at constant speed, and after the last one it stands there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Knot {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// World time, seconds.
    pub t: f64,
}

/// A planned wait.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedWait {
    /// Where, metres.
    pub x: f64,
    /// Where, metres.
    pub y: f64,
    /// From (world time).
    pub from_t: f64,
    /// Until (world time).
    pub to_t: f64,
    /// The robot it waits for, when known.
    #[serde(default, skip_serializing_if = "Option::is_none", rename = "for")]
    pub for_robot: Option<String>,
}

/// One robot of the schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScheduledRobot {
    /// The robot.
    pub robot_id: String,
    /// The plan it follows.
    pub plan_id: String,
    /// The revision of that plan's path.
    pub revision: u32,
    /// Its disc radius, metres.
    pub radius: f64,
    /// `driving`, `waiting` or `stopped`.
    pub state: String,
    /// Whether the itinerary is timed against the robots it gives way to (`false`: it is
    /// its path driven at its speed, the reactive coordination or a robot off the schedule).
    #[serde(default)]
    pub scheduled: bool,
    /// Its place in the priority order: 1 has the right of way over everyone.
    #[serde(default)]
    pub priority: u32,
    /// The knots of its itinerary, from its latest state on.
    pub itinerary: Vec<Knot>,
    /// Its planned waits.
    pub waits: Vec<PlannedWait>,
}

/// The payload of `{p}/schedule/{map_id}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// The map.
    pub map_id: String,
    /// The planner instance that publishes it.
    pub instance: String,
    /// World time of the newest robot state it was made from.
    pub stamp: f64,
    /// How robots are kept apart: `schedule` or `reactive`.
    pub coordination: String,
    /// The robots, by id.
    pub robots: Vec<ScheduledRobot>,
}
