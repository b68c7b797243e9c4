//! What the tracker reads of the world, and what wakes it: the [`WorldView`] trait the
//! service's world implements, the [`TrackedPlan`]s it holds, the [`MapVersion`]s it keeps,
//! and the [`Trigger`] naming what changed.
use crate::collision::Env;
use crate::grid::OccupancyGrid;
use nomopp_proto::msg::{Direction, Obstacle, PlannerKind, Pose, RobotParams, RobotState};
use std::sync::{Arc, OnceLock};

/// One version of one map: the grid and its distance field, built once on arrival.
#[derive(Debug)]
pub struct MapVersion {
    /// The map id (`{p}/maps/{map_id}`).
    pub map_id: String,
    /// Version number, unique and increasing across all maps of a world.
    pub version: u64,
    /// The grid.
    pub grid: Arc<OccupancyGrid>,
    /// The environment with unknown cells blocked (the default).
    pub env: Env,
    /// The environment with unknown cells free, built on first use (the same as `env` when
    /// the map has no unknown cell).
    env_unknown_free: OnceLock<Env>,
    has_unknown: bool,
}

impl MapVersion {
    /// Builds the version: the distance field with unknown cells blocked (O(cells); call it
    /// off an async executor).
    pub fn build(map_id: String, version: u64, grid: OccupancyGrid) -> Self {
        let has_unknown = grid.data().iter().any(|v| *v < 0);
        let grid = Arc::new(grid);
        let env = Env::new(grid.clone(), false);
        MapVersion { map_id, version, grid, env, env_unknown_free: OnceLock::new(), has_unknown }
    }

    /// The environment for a request: unknown cells blocked, or free with `allow_unknown`.
    /// The first `allow_unknown` request on a map with unknown cells builds its field (O(cells),
    /// on the thread that asks), once per version.
    pub fn env_for(&self, allow_unknown: bool) -> &Env {
        if allow_unknown && self.has_unknown {
            self.env_unknown_free.get_or_init(|| Env::new(self.grid.clone(), true))
        } else {
            &self.env
        }
    }
}

/// A plan the service watches (a request with `track: true`).
#[derive(Debug, Clone)]
pub struct TrackedPlan {
    /// The plan id sent in the PlanResponse.
    pub plan_id: String,
    /// The robot (last chunk of the query key).
    pub robot_id: String,
    /// The map planned on.
    pub map_id: String,
    /// The map version planned on ([`MapVersion::version`]).
    pub map_version: u64,
    /// The planner used.
    pub planner: PlannerKind,
    /// The path sent.
    pub path: Arc<Vec<Pose>>,
    /// The robot parameters of the request (defaults not applied).
    pub robot: RobotParams,
    /// Whether unknown cells counted as free.
    pub allow_unknown: bool,
    /// Stamp (world clock) of the robot's latest state when the plan was made, if any.
    pub stamp: Option<f64>,
    /// The driving direction from each pose (the reverse extension), when some segment is
    /// driven backward.
    pub directions: Option<Arc<Vec<Direction>>>,
    /// The robots this plan backs away from: robots the planning robot yields to, which
    /// stood touching its start when it was planned around them (`avoid_standing`). They
    /// predict it along this plan while it is near ([`super::movers::BACK_OFF_RANGE_M`]),
    /// where they would ignore a yielding robot that drives: it is not out of their way yet.
    pub backs_off_from: Vec<String>,
}

/// What woke the tracker.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Trigger {
    /// A robot's state was stored.
    RobotState(String),
    /// An obstacle on a map was put or deleted: `(map_id, obstacle_id)`.
    Obstacle(String, String),
    /// A new version of a map was installed (or it was deleted).
    Map(String),
    /// A plan was tracked for this robot (or its tracking ended).
    Plan(String),
}

/// What the tracker reads of the world. The service's world implements it over its maps,
/// obstacles, robot states and tracked plans; a test can implement it over plain maps.
pub trait WorldView {
    /// The latest state of a robot.
    fn robot_state(&self, robot_id: &str) -> Option<RobotState>;
    /// The tracked plan of a robot.
    fn tracked_plan(&self, robot_id: &str) -> Option<Arc<TrackedPlan>>;
    /// Every tracked plan, sorted by robot id.
    fn tracked_plans(&self) -> Vec<Arc<TrackedPlan>>;
    /// Ids of the robots with a tracked plan on `map_id`, sorted.
    fn tracked_robots_on(&self, map_id: &str) -> Vec<String>;
    /// The latest states of the robots on `map_id` without a tracked plan,
    /// `(robot_id, state)`, sorted by id.
    fn untracked_robots_on(&self, map_id: &str) -> Vec<(String, RobotState)>;
    /// One obstacle of a map.
    fn obstacle(&self, map_id: &str, obstacle_id: &str) -> Option<Obstacle>;
    /// The obstacles on a map, `(obstacle_id, obstacle)`, sorted by id.
    fn obstacles(&self, map_id: &str) -> Vec<(String, Obstacle)>;
    /// The current version of a map.
    fn map(&self, map_id: &str) -> Option<Arc<MapVersion>>;
}
