//! Message types of the wire contract, named and shaped exactly as on the wire.
//!
//! Decoding raw bytes goes through [`crate::validate`], which adds size limits and refuses
//! NaN or infinite numbers; these types alone only describe the shape. Unknown fields are
//! ignored (serde's default), so clients may send more than we read.
use serde::{Deserialize, Serialize};

/// A robot pose in the map frame: metres and radians, `theta` in (-pi, pi].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// x in metres.
    pub x: f64,
    /// y in metres.
    pub y: f64,
    /// Heading in radians, (-pi, pi].
    pub theta: f64,
}

impl Pose {
    /// A pose from its three coordinates.
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose { x, y, theta }
    }
}

/// A point in the map frame, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x in metres.
    pub x: f64,
    /// y in metres.
    pub y: f64,
}

/// An occupancy grid in the ROS `nav_msgs/OccupancyGrid` layout: `data[cy*width + cx]`,
/// 0..49 free, 50..100 occupied, -1 unknown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Map {
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// Cell edge in metres.
    pub resolution: f64,
    /// World position of the corner of cell (0, 0).
    pub origin: Point,
    /// Row-major cell values, `width * height` of them.
    pub data: Vec<i8>,
}

/// A disc obstacle moving linearly: position at time t is `(x + vx*(t-stamp), y + vy*(t-stamp))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    /// x at `stamp`, metres.
    pub x: f64,
    /// y at `stamp`, metres.
    pub y: f64,
    /// Disc radius, metres.
    pub radius: f64,
    /// Velocity along x, m/s.
    pub vx: f64,
    /// Velocity along y, m/s.
    pub vy: f64,
    /// Time of the observation, seconds on the world clock.
    pub stamp: f64,
}

/// What a robot reports of itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    /// The map the robot drives on.
    pub map_id: String,
    /// Where it is.
    pub pose: Pose,
    /// Its speed along the path, m/s.
    pub speed: f64,
    /// Time of the observation, seconds on the world clock.
    pub stamp: f64,
    /// The plan it is following, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan_id: Option<String>,
    /// nomopp extension: the robot's session, any token the robot keeps for as long as its
    /// clock runs on (a simulator run, a boot). A state with another session than the one
    /// held starts the robot afresh (docs/protocol.md, "Robot sessions").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub session: Option<String>,
}

/// Robot parameters of a [`PlanRequest`]; each is optional on the wire and defaults to the
/// value documented on [`RobotParams`] (nomopp extension: `allow_unknown` lives on the request).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotParams {
    /// Disc radius, metres. Default [`RobotParams::DEFAULT_RADIUS_M`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Minimum turning radius, metres. Default [`RobotParams::DEFAULT_MIN_TURNING_RADIUS_M`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_turning_radius: Option<f64>,
    /// Cruise speed, m/s. Default [`RobotParams::DEFAULT_SPEED_MPS`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// Sensor range, metres. Default [`RobotParams::DEFAULT_SENSOR_RANGE_M`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_range: Option<f64>,
    /// Sensor field of view, degrees (total, centred on the heading). Default 360.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov_deg: Option<f64>,
}

impl RobotParams {
    /// Default disc radius: 0.3 m, the paper's case-study robot.
    pub const DEFAULT_RADIUS_M: f64 = 0.3;
    /// Default minimum turning radius: 1 m.
    pub const DEFAULT_MIN_TURNING_RADIUS_M: f64 = 1.0;
    /// Default speed: 1 m/s.
    pub const DEFAULT_SPEED_MPS: f64 = 1.0;
    /// Default sensor range: 10 m.
    pub const DEFAULT_SENSOR_RANGE_M: f64 = 10.0;
    /// Default field of view: all around.
    pub const DEFAULT_FOV_DEG: f64 = 360.0;

    /// Radius with its default applied.
    pub fn radius_m(&self) -> f64 {
        self.radius.unwrap_or(Self::DEFAULT_RADIUS_M)
    }
    /// Minimum turning radius with its default applied.
    pub fn min_turning_radius_m(&self) -> f64 {
        self.min_turning_radius.unwrap_or(Self::DEFAULT_MIN_TURNING_RADIUS_M)
    }
    /// Speed with its default applied.
    pub fn speed_mps(&self) -> f64 {
        self.speed.unwrap_or(Self::DEFAULT_SPEED_MPS)
    }
    /// Sensor range with its default applied.
    pub fn sensor_range_m(&self) -> f64 {
        self.sensor_range.unwrap_or(Self::DEFAULT_SENSOR_RANGE_M)
    }
    /// Field of view with its default applied.
    pub fn fov_deg(&self) -> f64 {
        self.fov_deg.unwrap_or(Self::DEFAULT_FOV_DEG)
    }
}

/// Planner names, as on the wire.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlannerKind {
    /// The paper's global planner (default).
    #[default]
    HybridAstar,
    /// 8-connected grid A*.
    Astar,
    /// RRT with Dubins steering.
    Rrt,
    /// RRT* with Dubins steering.
    RrtStar,
}

impl PlannerKind {
    /// The wire spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            PlannerKind::HybridAstar => "hybrid_astar",
            PlannerKind::Astar => "astar",
            PlannerKind::Rrt => "rrt",
            PlannerKind::RrtStar => "rrt_star",
        }
    }
}

impl std::str::FromStr for PlannerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "hybrid_astar" => Ok(PlannerKind::HybridAstar),
            "astar" => Ok(PlannerKind::Astar),
            "rrt" => Ok(PlannerKind::Rrt),
            "rrt_star" => Ok(PlannerKind::RrtStar),
            other => Err(format!(
                "unknown planner {other:?} (expected hybrid_astar, astar, rrt or rrt_star)"
            )),
        }
    }
}

impl std::fmt::Display for PlannerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

fn default_true() -> bool {
    true
}

/// A plan query: the payload of a get on `{p}/plan/{robot_id}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRequest {
    /// Which map to plan on.
    pub map_id: String,
    /// Start pose.
    pub start: Pose,
    /// Goal pose.
    pub goal: Pose,
    /// Which planner; default `hybrid_astar`.
    #[serde(default)]
    pub planner: PlannerKind,
    /// Robot parameters; each defaults as documented on [`RobotParams`].
    #[serde(default)]
    pub robot: RobotParams,
    /// Time limit in seconds; the service clamps it to its ceiling.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_limit_s: Option<f64>,
    /// Whether the service watches this plan and pushes Replans. Default true.
    #[serde(default = "default_true")]
    pub track: bool,
    /// nomopp extension: treat unknown cells (-1) as free. Default false.
    #[serde(default)]
    pub allow_unknown: bool,
    /// nomopp extension: seed for the sampling planners (`rrt`, `rrt_star`). Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

/// The answer to a successful plan query.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanResponse {
    /// Identifier of this plan (unique per service instance).
    pub plan_id: String,
    /// The robot the plan is for (the last chunk of the query key).
    pub robot_id: String,
    /// The map it was planned on.
    pub map_id: String,
    /// The planner that produced it.
    pub planner: String,
    /// Poses from start to goal, at most `2*resolution` apart.
    pub path: Vec<Pose>,
    /// Path length in metres (in cells for `plan --scen`).
    pub length: f64,
    /// Wall time spent planning, seconds.
    pub planning_time_s: f64,
    /// Search expansions (nodes popped, or samples drawn for RRT).
    pub expansions: u64,
}

/// nomopp extension: the driving direction on a path, per pose (see
/// [`PlanResponseExt::directions`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Driving forward: the heading points along the travel.
    #[default]
    Forward,
    /// Driving backward: the heading points against the travel.
    Reverse,
}

/// nomopp extension of [`PlanRequest`]: reverse driving for `hybrid_astar`. Off unless
/// `enabled`; each number defaults as documented here.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ReverseMotion {
    /// Whether the robot may drive backward. Default false.
    #[serde(default)]
    pub enabled: bool,
    /// Cost multiplier of a metre driven backward, at least 1. Default
    /// [`ReverseMotion::DEFAULT_PENALTY`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub penalty: Option<f64>,
    /// Extra cost of each change between forward and backward, metres, at least 0.
    /// Default [`ReverseMotion::DEFAULT_SWITCH_PENALTY_M`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switch_penalty_m: Option<f64>,
}

impl ReverseMotion {
    /// Default reverse multiplier: 2, Nav2 Smac's `reverse_penalty`.
    pub const DEFAULT_PENALTY: f64 = 2.0;
    /// Default cost of a direction switch: 1 m.
    pub const DEFAULT_SWITCH_PENALTY_M: f64 = 1.0;

    /// The multiplier with its default applied.
    pub fn penalty(&self) -> f64 {
        self.penalty.unwrap_or(Self::DEFAULT_PENALTY)
    }
    /// The switch penalty with its default applied.
    pub fn switch_penalty_m(&self) -> f64 {
        self.switch_penalty_m.unwrap_or(Self::DEFAULT_SWITCH_PENALTY_M)
    }
}

/// nomopp extension of [`PlanRequest`]: how close to the goal pose a path may end. Each
/// field defaults to 0 (the exact goal).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalTolerance {
    /// Largest distance of the path's end from the goal position, metres (>= 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub xy_m: Option<f64>,
    /// Largest heading error at the path's end, radians (0 to pi), judged against the
    /// headings that [`GoalHeading`] accepts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_rad: Option<f64>,
}

impl GoalTolerance {
    /// Largest allowed xy tolerance, metres.
    pub const MAX_XY_M: f64 = 100.0;
    /// The xy tolerance with its default applied.
    pub fn xy_m(&self) -> f64 {
        self.xy_m.unwrap_or(0.0)
    }
    /// The yaw tolerance with its default applied.
    pub fn yaw_rad(&self) -> f64 {
        self.yaw_rad.unwrap_or(0.0)
    }
}

/// nomopp extension of [`PlanRequest`]: which headings count as arriving at the goal.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalHeading {
    /// The goal's own heading (default).
    #[default]
    Exact,
    /// The goal's heading or its opposite (Nav2 Smac's `BIDIRECTIONAL`).
    Either,
    /// Any heading (Nav2 Smac's `ALL_DIRECTION`, with the heading free).
    Any,
}

/// nomopp extension of [`PlanRequest`]: prefer paths that keep away from obstacles
/// (`hybrid_astar`). A metre driven with the disc's edge `d` metres from the nearest blocked
/// cell costs `weight * ((band_m - d) / band_m)^2` extra while `d < band_m`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ClearancePreference {
    /// Extra cost per metre at the robot's radius, metres per metre (0 to 100). Default
    /// [`ClearancePreference::DEFAULT_WEIGHT`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weight: Option<f64>,
    /// Band beyond the robot's radius, metres (above 0, at most 10). Default
    /// [`ClearancePreference::DEFAULT_BAND_M`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub band_m: Option<f64>,
}

impl ClearancePreference {
    /// Default weight: 1.
    pub const DEFAULT_WEIGHT: f64 = 1.0;
    /// Default band: 0.5 m.
    pub const DEFAULT_BAND_M: f64 = 0.5;
    /// Largest weight accepted.
    pub const MAX_WEIGHT: f64 = 100.0;
    /// Largest band accepted, metres.
    pub const MAX_BAND_M: f64 = 10.0;
    /// The weight with its default applied.
    pub fn weight(&self) -> f64 {
        self.weight.unwrap_or(Self::DEFAULT_WEIGHT)
    }
    /// The band with its default applied.
    pub fn band_m(&self) -> f64 {
        self.band_m.unwrap_or(Self::DEFAULT_BAND_M)
    }
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn is_true(b: &bool) -> bool {
    *b
}

/// A [`PlanRequest`] with the nomopp extensions that its v1 shape has no room for. On the
/// wire it is the same JSON object with more optional fields, so a v1 client's request
/// decodes as this with every extension absent (today's behaviour), and a v1 service
/// reading this ignores them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRequestExt {
    /// The v1 request.
    #[serde(flatten)]
    pub base: PlanRequest,
    /// Reverse driving (absent: forward only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reverse: Option<ReverseMotion>,
    /// Smooth the `hybrid_astar` path after the search. Default true.
    #[serde(default = "default_true", skip_serializing_if = "is_true")]
    pub smooth: bool,
    /// How close to the goal the path may end (absent: exactly at the goal pose).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_tolerance: Option<GoalTolerance>,
    /// Which goal headings count (absent: `exact`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_heading: Option<GoalHeading>,
    /// When the time limit runs out, answer with the best path found so far (flagged
    /// `partial` in the response) instead of a `timeout` error. Default false.
    #[serde(default, skip_serializing_if = "is_false")]
    pub best_effort: bool,
    /// Clearance preference for `hybrid_astar` (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clearance: Option<ClearancePreference>,
    /// Plan around the robots and obstacles of the map that stand still now, as blocked
    /// discs (docs/protocol.md, "Planning around what stands"). Default false.
    #[serde(default, skip_serializing_if = "is_false")]
    pub avoid_standing: bool,
}

impl PlanRequestExt {
    /// A request with every extension absent.
    pub fn v1(base: PlanRequest) -> Self {
        PlanRequestExt {
            base,
            reverse: None,
            smooth: true,
            goal_tolerance: None,
            goal_heading: None,
            best_effort: false,
            clearance: None,
            avoid_standing: false,
        }
    }
}

/// A [`PlanResponse`] with the nomopp extensions. On the wire it is the same JSON object
/// with one more optional field: a v1 client ignores it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanResponseExt {
    /// The v1 response.
    #[serde(flatten)]
    pub base: PlanResponse,
    /// One per pose of `path`: the direction driven from that pose to the next (the last
    /// pose repeats the last segment's). Absent: every segment is driven forward, as in
    /// v1. Present only when some segment is driven backward.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub directions: Option<Vec<Direction>>,
    /// True when the time limit ran out and the request asked for `best_effort`: the path
    /// is the best found so far and ends short of the goal. Absent (false) otherwise.
    #[serde(default, skip_serializing_if = "is_false")]
    pub partial: bool,
}

/// Action of a [`Replan`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReplanAction {
    /// Follow the new path.
    Follow,
    /// Hold position for `wait_s`, then go on.
    Wait,
    /// Stop until told otherwise.
    Stop,
}

/// Why a [`Replan`] was sent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplanReason {
    /// `predicted_collision`, `map_changed`, `blocked`, `resume`, ...
    pub kind: String,
    /// The obstacle (or robot) predicted to collide.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacle_id: Option<String>,
    /// Predicted point of contact.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at: Option<Point>,
    /// Seconds from the triggering update to the predicted contact.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_to_collision_s: Option<f64>,
}

/// A pushed change to a tracked plan, on `{p}/robots/{robot_id}/replan`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Replan {
    /// The robot.
    pub robot_id: String,
    /// The plan being revised.
    pub plan_id: String,
    /// Revision number, 1 for the first replan of a plan.
    pub revision: u32,
    /// What to do.
    pub action: ReplanAction,
    /// Why.
    pub reason: ReplanReason,
    /// First replaced index of the previous revision's path.
    pub from_index: u32,
    /// Last replaced index of the previous revision's path.
    pub rejoin_index: u32,
    /// Replaces `path[from_index..=rejoin_index]`.
    pub subpath: Vec<Pose>,
    /// The whole path to follow from now on.
    pub path: Vec<Pose>,
    /// Seconds to wait, with `wait`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wait_s: Option<f64>,
    /// nomopp extension: wall time the service spent deciding this Replan, seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planning_time_s: Option<f64>,
    /// nomopp extension: one per pose of `path`, the direction driven from that pose to the
    /// next, as in [`PlanResponseExt::directions`]. Absent: every segment forward.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub directions: Option<Vec<Direction>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_request_defaults_apply() {
        let r: PlanRequest = serde_json::from_str(
            r#"{"map_id":"m","start":{"x":1,"y":2,"theta":0},"goal":{"x":3,"y":4,"theta":1},"extra":7}"#,
        )
        .unwrap();
        assert_eq!(r.planner, PlannerKind::HybridAstar);
        assert!(r.track);
        assert_eq!(r.robot.radius_m(), RobotParams::DEFAULT_RADIUS_M);
        assert_eq!(r.time_limit_s, None);
    }

    #[test]
    fn the_extensions_are_v1_compatible() {
        let v1 = r#"{"map_id":"m","start":{"x":1,"y":2,"theta":0},"goal":{"x":3,"y":4,"theta":1}}"#;
        let ext: PlanRequestExt = serde_json::from_str(v1).unwrap();
        assert_eq!(ext.reverse, None);
        assert_eq!(ext.base, serde_json::from_str::<PlanRequest>(v1).unwrap());
        let with = r#"{"map_id":"m","start":{"x":1,"y":2,"theta":0},"goal":{"x":3,"y":4,"theta":1},"reverse":{"enabled":true}}"#;
        let ext: PlanRequestExt = serde_json::from_str(with).unwrap();
        let rev = ext.reverse.unwrap();
        assert!(rev.enabled);
        assert_eq!(rev.penalty(), ReverseMotion::DEFAULT_PENALTY);
        // A v1 reader ignores the extension.
        assert_eq!(serde_json::from_str::<PlanRequest>(with).unwrap(), ext.base);
        let resp = PlanResponseExt {
            base: PlanResponse {
                plan_id: "p".into(),
                robot_id: "r".into(),
                map_id: "m".into(),
                planner: "hybrid_astar".into(),
                path: vec![Pose::new(0.0, 0.0, 0.0), Pose::new(-0.1, 0.0, 0.0)],
                length: 0.1,
                planning_time_s: 0.0,
                expansions: 1,
            },
            directions: Some(vec![Direction::Reverse, Direction::Reverse]),
            partial: false,
        };
        let text = serde_json::to_string(&resp).unwrap();
        assert!(text.contains(r#""directions":["reverse","reverse"]"#), "{text}");
        assert_eq!(serde_json::from_str::<PlanResponse>(&text).unwrap(), resp.base);
        assert_eq!(serde_json::from_str::<PlanResponseExt>(&text).unwrap(), resp);
        let forward = PlanResponseExt { directions: None, ..resp };
        assert!(!serde_json::to_string(&forward).unwrap().contains("directions"));
        assert!(!serde_json::to_string(&forward).unwrap().contains("partial"));
        let partial = PlanResponseExt { partial: true, ..forward };
        assert!(serde_json::to_string(&partial).unwrap().contains(r#""partial":true"#));
    }

    #[test]
    fn quality_and_goal_options_default_to_todays_behaviour() {
        let v1 = r#"{"map_id":"m","start":{"x":1,"y":2,"theta":0},"goal":{"x":3,"y":4,"theta":1}}"#;
        let ext: PlanRequestExt = serde_json::from_str(v1).unwrap();
        assert_eq!(ext, PlanRequestExt::v1(ext.base.clone()));
        assert!(ext.smooth && !ext.best_effort);
        assert_eq!(serde_json::to_string(&ext).unwrap(), serde_json::to_string(&ext.base).unwrap());
        let with = r#"{"map_id":"m","start":{"x":1,"y":2,"theta":0},"goal":{"x":3,"y":4,"theta":1},
            "smooth":false,"goal_tolerance":{"xy_m":0.5},"goal_heading":"either","best_effort":true,
            "clearance":{"weight":2}}"#;
        let ext: PlanRequestExt = serde_json::from_str(with).unwrap();
        assert!(!ext.smooth && ext.best_effort);
        let tol = ext.goal_tolerance.unwrap();
        assert_eq!((tol.xy_m(), tol.yaw_rad()), (0.5, 0.0));
        assert_eq!(ext.goal_heading, Some(GoalHeading::Either));
        let c = ext.clearance.unwrap();
        assert_eq!((c.weight(), c.band_m()), (2.0, ClearancePreference::DEFAULT_BAND_M));
        let back: PlanRequestExt = serde_json::from_str(&serde_json::to_string(&ext).unwrap()).unwrap();
        assert_eq!(back, ext);
        assert!(serde_json::from_str::<PlanRequestExt>(&with.replace("either", "sideways")).is_err());
    }

    #[test]
    fn planner_names_match_the_wire() {
        for k in [PlannerKind::HybridAstar, PlannerKind::Astar, PlannerKind::Rrt, PlannerKind::RrtStar] {
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{}\"", k.as_str()));
            assert_eq!(k.as_str().parse::<PlannerKind>().unwrap(), k);
        }
        assert!("dijkstra".parse::<PlannerKind>().is_err());
    }
}
