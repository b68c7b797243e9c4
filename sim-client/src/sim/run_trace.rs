//! What a run leaves behind for pictures: each robot's paths, track and events, and each
//! obstacle's track ([`RunTrace`]).
use nomopp_proto::msg::Pose;

/// A point where something happened to a robot (for pictures).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Event {
    /// Where.
    pub x: f64,
    /// Where.
    pub y: f64,
    /// Simulated time.
    pub t: f64,
    /// `replan`, `wait`, `stop`, `refused` (a Replan the robot could not join), `collision`,
    /// `planner_lost`, `halted` (standstill after a planner loss), `planner_back`.
    pub kind: &'static str,
    /// Wall clock, seconds since the Unix epoch (deploy/fault-test.sh times faults with it).
    pub wall_s: f64,
}

/// What a robot did in a run (for pictures).
#[derive(Debug, Clone, Default)]
pub struct RobotTrace {
    /// Id.
    pub id: String,
    /// Radius.
    pub radius: f64,
    /// Start and goal.
    pub start: Option<Pose>,
    /// ...
    pub goal: Option<Pose>,
    /// The first plan.
    pub global_path: Vec<Pose>,
    /// Paths adopted later (replans).
    pub later_paths: Vec<Vec<Pose>>,
    /// Driven positions at 10 Hz.
    pub travelled: Vec<(f64, f64)>,
    /// Events.
    pub events: Vec<Event>,
}

/// An obstacle's track in a run (for pictures).
#[derive(Debug, Clone, Default)]
pub struct ObstacleTrace {
    /// Id.
    pub id: String,
    /// Radius.
    pub radius: f64,
    /// Whether it moves.
    pub moving: bool,
    /// Positions while visible, 10 Hz.
    pub track: Vec<(f64, f64)>,
}

/// Everything a picture needs about one run.
#[derive(Debug, Clone, Default)]
pub struct RunTrace {
    /// Robots.
    pub robots: Vec<RobotTrace>,
    /// Obstacles.
    pub obstacles: Vec<ObstacleTrace>,
}
