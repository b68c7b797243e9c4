//! What the view knows of the fleet: maps (with their cells reduced to free / occupied /
//! unknown), robots (latest state, colour, plan, last Replan, counts), obstacles, planners
//! (liveliness and latest status) and refusals. Pure state, no zenoh: [`crate::ingest`]
//! feeds it raw payloads, [`crate::web`] reads it as the `/api/state` snapshot and as the
//! frames of the live stream.
use crate::limits::{Reason, Refusals, ViewLimits};
use nomopp_proto::keys;
use nomopp_proto::msg::{Map, Obstacle, Point, Replan, ReplanAction, RobotState};
use nomopp_proto::schedule::Schedule;
use nomopp_proto::status::Status;
use nomopp_proto::validate::{self, Limits};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Cell classes of [`MapEntry::cells`].
pub mod cell {
    /// 0..49.
    pub const FREE: u8 = 0;
    /// 50..100.
    pub const OCCUPIED: u8 = 1;
    /// -1.
    pub const UNKNOWN: u8 = 2;
}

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

/// A decoded map, ready to be stored by [`Fleet::put_map`] (decoding is done outside the
/// fleet's lock, see [`decode_map`]).
#[derive(Debug)]
pub struct DecodedMap {
    width: u32,
    height: u32,
    resolution: f64,
    origin: Point,
    cells: Vec<u8>,
}

/// Decodes and checks a Map payload under `limits`.
///
/// # Errors
/// The refusal reason and a message.
pub fn decode_map(bytes: &[u8], limits: &ViewLimits) -> Result<DecodedMap, (Reason, String)> {
    if bytes.len() > limits.max_payload_bytes {
        return Err((Reason::PayloadTooLarge, format!("{} bytes", bytes.len())));
    }
    let map: Map = serde_json::from_slice(bytes).map_err(|e| (Reason::Malformed, e.to_string()))?;
    let cells = map.width as u64 * map.height as u64;
    if cells > limits.max_map_cells {
        return Err((Reason::MapTooLarge, format!("{cells} cells, over {}", limits.max_map_cells)));
    }
    let proto_limits = Limits { max_map_cells: limits.max_map_cells, max_payload_bytes: limits.max_payload_bytes, ..Limits::default() };
    validate::check_map(&map, &proto_limits).map_err(|e| (Reason::Malformed, e.message))?;
    let classes = map
        .data
        .iter()
        .map(|&v| match v {
            -1 => cell::UNKNOWN,
            v if v >= 50 => cell::OCCUPIED,
            _ => cell::FREE,
        })
        .collect();
    Ok(DecodedMap { width: map.width, height: map.height, resolution: map.resolution, origin: map.origin, cells: classes })
}

/// Where a robot's plan comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanSource {
    /// The `path` of its latest Replan.
    Replan,
    /// Its itinerary in the latest schedule of its map.
    Schedule,
}

/// A robot's plan as the view keeps it: points (x, y) in metres, at most
/// [`ViewLimits::max_path_points`] of them.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// Where it came from.
    pub source: PlanSource,
    /// The plan id.
    pub plan_id: String,
    /// The revision of its path.
    pub revision: u32,
    /// The points.
    pub points: Vec<[f64; 2]>,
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

/// Colours of the first robots, then golden-angle hues.
const PALETTE: [&str; 12] =
    ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#e377c2", "#8c564b", "#bcbd22", "#3949ab", "#00897b", "#c2185b"];

/// The colour of the `n`-th robot seen (0-based).
pub fn robot_color(n: usize) -> String {
    if let Some(c) = PALETTE.get(n) {
        return (*c).to_string();
    }
    let hue = (n as f64 * 137.508) % 360.0;
    let (r, g, b) = hsl_to_rgb(hue, 0.65, 0.42);
    format!("#{r:02x}{g:02x}{b:02x}")
}

fn hsl_to_rgb(h: f64, s: f64, l: f64) -> (u8, u8, u8) {
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let x = c * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs());
    let m = l - c / 2.0;
    let (r, g, b) = match (h / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let to = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    (to(r), to(g), to(b))
}

/// Thins `points` to at most `max` (keeping the first and the last).
fn thin(points: impl ExactSizeIterator<Item = [f64; 2]>, max: usize) -> Vec<[f64; 2]> {
    let n = points.len();
    if n <= max || max < 2 {
        return points.collect();
    }
    let all: Vec<[f64; 2]> = points.collect();
    (0..max).map(|i| all[i * (n - 1) / (max - 1)]).collect()
}

/// Path length from the point of `points` nearest to `(x, y)` to the end, metres.
pub fn length_left(points: &[[f64; 2]], x: f64, y: f64) -> Option<f64> {
    let nearest = points
        .iter()
        .enumerate()
        .min_by(|a, b| {
            let da = (a.1[0] - x).powi(2) + (a.1[1] - y).powi(2);
            let db = (b.1[0] - x).powi(2) + (b.1[1] - y).powi(2);
            da.total_cmp(&db)
        })?
        .0;
    let tail: f64 = points[nearest..].windows(2).map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt()).sum();
    let head = ((points[nearest][0] - x).powi(2) + (points[nearest][1] - y).powi(2)).sqrt();
    Some(tail + head)
}

/// The whole state. Callers keep it behind a mutex and hold the lock only to apply one
/// decoded update or to serialise one snapshot.
#[derive(Debug)]
pub struct Fleet {
    prefix: String,
    limits: ViewLimits,
    lifetimes: Lifetimes,
    started: Instant,
    maps: BTreeMap<String, MapEntry>,
    robots: BTreeMap<String, RobotEntry>,
    obstacles: BTreeMap<(String, String), ObstacleEntry>,
    planners: BTreeMap<String, PlannerEntry>,
    refusals: Refusals,
    map_versions: u64,
    robots_seen: usize,
    revs: u64,
    updates: u64,
    changes: tokio::sync::watch::Sender<u64>,
    /// Maps named by a robot state or an obstacle but not held, with when they were last asked for.
    wanted: BTreeMap<String, Option<Instant>>,
}

impl Fleet {
    /// An empty fleet under `prefix`.
    pub fn new(prefix: &str, limits: ViewLimits, lifetimes: Lifetimes) -> Fleet {
        Fleet {
            prefix: prefix.to_string(),
            limits,
            lifetimes,
            started: Instant::now(),
            maps: BTreeMap::new(),
            robots: BTreeMap::new(),
            obstacles: BTreeMap::new(),
            planners: BTreeMap::new(),
            refusals: Refusals::default(),
            map_versions: 0,
            robots_seen: 0,
            revs: 0,
            updates: 0,
            changes: tokio::sync::watch::Sender::new(0),
            wanted: BTreeMap::new(),
        }
    }

    /// The key prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The limits.
    pub fn limits(&self) -> &ViewLimits {
        &self.limits
    }

    /// Refusals so far.
    pub fn refusals(&self) -> &Refusals {
        &self.refusals
    }

    /// Counts a refusal made outside the fleet (a busy decoder, an unreadable key).
    pub fn refuse(&mut self, reason: Reason, key: &str, detail: &str) {
        self.refusals.count(reason, key, detail);
    }

    /// Updates accepted so far (of any kind).
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// A receiver that sees [`Fleet::updates`] each time an update is accepted.
    pub fn subscribe(&self) -> tokio::sync::watch::Receiver<u64> {
        self.changes.subscribe()
    }

    fn want_map(&mut self, map_id: &str) {
        if !self.maps.contains_key(map_id) && !self.wanted.contains_key(map_id) && self.wanted.len() < self.limits.max_maps {
            self.wanted.insert(map_id.to_string(), None);
        }
    }

    /// Maps named by robot states or obstacles that the view does not hold and has not asked
    /// for within `every`: the caller gets them from their publishers (late joiners).
    pub fn maps_to_fetch(&mut self, every: Duration) -> Vec<String> {
        let now = Instant::now();
        let maps = &self.maps;
        self.wanted.retain(|id, _| !maps.contains_key(id));
        let mut out = Vec::new();
        for (id, asked) in self.wanted.iter_mut() {
            if asked.is_none_or(|t| now.duration_since(t) >= every) {
                *asked = Some(now);
                out.push(id.clone());
            }
        }
        out
    }

    fn accepted(&mut self) {
        self.updates += 1;
        self.changes.send_replace(self.updates);
    }

    /// The maps, by id.
    pub fn maps(&self) -> &BTreeMap<String, MapEntry> {
        &self.maps
    }

    /// The robots, by id.
    pub fn robots(&self) -> &BTreeMap<String, RobotEntry> {
        &self.robots
    }

    /// The obstacles, by (map id, obstacle id).
    pub fn obstacles(&self) -> &BTreeMap<(String, String), ObstacleEntry> {
        &self.obstacles
    }

    /// The planners, by instance.
    pub fn planners(&self) -> &BTreeMap<String, PlannerEntry> {
        &self.planners
    }

    /// Seconds since the fleet was made.
    pub fn uptime_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    fn id_ok(&mut self, id: &str, key: &str) -> bool {
        if keys::valid_id(id) {
            true
        } else {
            self.refusals.count(Reason::BadKey, key, "not a valid id");
            false
        }
    }

    fn small(&mut self, bytes: &[u8], key: &str) -> bool {
        if bytes.len() > self.limits.max_payload_bytes {
            self.refusals.count(Reason::PayloadTooLarge, key, &format!("{} bytes", bytes.len()));
            false
        } else {
            true
        }
    }

    /// Stores a map decoded by [`decode_map`] as `map_id` (counted as a refusal when it would
    /// be one map too many).
    pub fn put_map(&mut self, map_id: &str, key: &str, map: DecodedMap) {
        if !self.id_ok(map_id, key) {
            return;
        }
        if !self.maps.contains_key(map_id) && self.maps.len() >= self.limits.max_maps {
            self.refusals.count(Reason::TooManyMaps, key, &format!("{} maps held", self.maps.len()));
            return;
        }
        self.map_versions += 1;
        self.accepted();
        let entry = MapEntry {
            version: self.map_versions,
            width: map.width,
            height: map.height,
            resolution: map.resolution,
            origin: map.origin,
            cells: Arc::new(map.cells),
        };
        self.maps.insert(map_id.to_string(), entry);
    }

    /// A delete on a map's key: the map and its obstacles go.
    pub fn delete_map(&mut self, map_id: &str) {
        self.maps.remove(map_id);
        self.obstacles.retain(|(m, _), _| m != map_id);
        self.accepted();
    }

    /// An obstacle payload on `{p}/obstacles/{map_id}/{obstacle_id}`.
    pub fn put_obstacle(&mut self, map_id: &str, obstacle_id: &str, key: &str, bytes: &[u8]) {
        if !self.id_ok(map_id, key) || !self.id_ok(obstacle_id, key) || !self.small(bytes, key) {
            return;
        }
        let o = match serde_json::from_slice::<Obstacle>(bytes).map_err(|e| e.to_string()).and_then(|o| {
            validate::check_obstacle(&o).map_err(|e| e.message)?;
            Ok(o)
        }) {
            Ok(o) => o,
            Err(e) => return self.refusals.count(Reason::Malformed, key, &e),
        };
        let k = (map_id.to_string(), obstacle_id.to_string());
        if !self.obstacles.contains_key(&k) && self.obstacles.len() >= self.limits.max_obstacles {
            return self.refusals.count(Reason::TooManyObstacles, key, &format!("{} obstacles held", self.obstacles.len()));
        }
        self.accepted();
        self.obstacles.insert(k, ObstacleEntry { obstacle: o, received: Instant::now() });
        self.want_map(map_id);
    }

    /// A delete on an obstacle's key.
    pub fn delete_obstacle(&mut self, map_id: &str, obstacle_id: &str) {
        self.obstacles.remove(&(map_id.to_string(), obstacle_id.to_string()));
        self.accepted();
    }

    fn robot_entry(&mut self, robot_id: &str, key: &str) -> Option<&mut RobotEntry> {
        if !self.robots.contains_key(robot_id) {
            if self.robots.len() >= self.limits.max_robots {
                self.refusals.count(Reason::TooManyRobots, key, &format!("{} robots held", self.robots.len()));
                return None;
            }
            let color = robot_color(self.robots_seen);
            self.robots_seen += 1;
            self.robots.insert(
                robot_id.to_string(),
                RobotEntry {
                    color,
                    state: None,
                    received: Instant::now(),
                    radius: nomopp_proto::msg::RobotParams::DEFAULT_RADIUS_M,
                    replans: 0,
                    waits: 0,
                    last_replan: None,
                    plan: None,
                    state_name: None,
                    status_remaining_m: None,
                    rev: 0,
                },
            );
        }
        self.robots.get_mut(robot_id)
    }

    fn next_rev(&mut self) -> u64 {
        self.revs += 1;
        self.revs
    }

    /// A RobotState payload on `{p}/robots/{robot_id}/state`.
    pub fn put_robot_state(&mut self, robot_id: &str, key: &str, bytes: &[u8]) {
        if !self.id_ok(robot_id, key) || !self.small(bytes, key) {
            return;
        }
        let proto_limits = Limits { max_payload_bytes: self.limits.max_payload_bytes, ..Limits::default() };
        let state = match validate::decode_robot_state(bytes, &proto_limits) {
            Ok(s) => s,
            Err(e) => return self.refusals.count(Reason::Malformed, key, &e.message),
        };
        let map_id = state.map_id.clone();
        if let Some(r) = self.robot_entry(robot_id, key) {
            r.state = Some(state);
            r.received = Instant::now();
            self.accepted();
            self.want_map(&map_id);
        }
    }

    /// A Replan payload on `{p}/robots/{robot_id}/replan`.
    pub fn put_replan(&mut self, robot_id: &str, key: &str, bytes: &[u8]) {
        if !self.id_ok(robot_id, key) || !self.small(bytes, key) {
            return;
        }
        let mut replan: Replan = match serde_json::from_slice(bytes) {
            Ok(r) => r,
            Err(e) => return self.refusals.count(Reason::Malformed, key, &e.to_string()),
        };
        let finite = |p: &nomopp_proto::msg::Pose| p.x.is_finite() && p.y.is_finite() && p.theta.is_finite();
        if !replan.path.iter().all(finite) || !replan.subpath.iter().all(finite) {
            return self.refusals.count(Reason::Malformed, key, "a non-finite pose");
        }
        let max = self.limits.max_path_points;
        let points = thin(replan.path.iter().map(|p| [p.x, p.y]), max);
        if replan.subpath.len() > max {
            let sub = thin(replan.subpath.iter().map(|p| [p.x, p.y]), max);
            replan.subpath = sub.into_iter().map(|[x, y]| nomopp_proto::msg::Pose::new(x, y, 0.0)).collect();
        }
        replan.path = Vec::new();
        replan.directions = None;
        let rev = self.next_rev();
        if let Some(r) = self.robot_entry(robot_id, key) {
            r.replans += 1;
            if replan.action == ReplanAction::Wait {
                r.waits += 1;
            }
            r.state_name = Some(
                match replan.action {
                    ReplanAction::Follow => "driving",
                    ReplanAction::Wait => "waiting",
                    ReplanAction::Stop => "stopped",
                }
                .to_string(),
            );
            if !points.is_empty() {
                r.plan = Some(Plan { source: PlanSource::Replan, plan_id: replan.plan_id.clone(), revision: replan.revision, points });
            }
            r.last_replan = Some(replan);
            r.rev = rev;
            self.accepted();
        }
    }

    /// A Schedule payload on `{p}/schedule/{map_id}`: radii, states, and the itinerary as the
    /// plan of every robot whose plan (id, revision) the view has not seen yet.
    pub fn put_schedule(&mut self, map_id: &str, key: &str, bytes: &[u8]) {
        if !self.id_ok(map_id, key) || !self.small(bytes, key) {
            return;
        }
        let schedule: Schedule = match serde_json::from_slice(bytes) {
            Ok(s) => s,
            Err(e) => return self.refusals.count(Reason::Malformed, key, &e.to_string()),
        };
        self.accepted();
        let max = self.limits.max_path_points;
        for s in schedule.robots {
            if !keys::valid_id(&s.robot_id) {
                self.refusals.count(Reason::BadKey, key, "robot id in a schedule");
                continue;
            }
            let fresh = self.robots.get(&s.robot_id).is_none_or(|r| {
                r.plan.as_ref().is_none_or(|p| p.plan_id != s.plan_id || p.revision != s.revision)
            });
            let rev = if fresh && !s.itinerary.is_empty() { Some(self.next_rev()) } else { None };
            let Some(r) = self.robot_entry(&s.robot_id, key) else { continue };
            if s.radius.is_finite() && s.radius > 0.0 {
                r.radius = s.radius;
            }
            r.state_name = Some(s.state.clone());
            if let Some(rev) = rev {
                let points = thin(s.itinerary.iter().filter(|k| k.x.is_finite() && k.y.is_finite()).map(|k| [k.x, k.y]).collect::<Vec<_>>().into_iter(), max);
                r.plan = Some(Plan { source: PlanSource::Schedule, plan_id: s.plan_id, revision: s.revision, points });
                r.rev = rev;
            }
        }
    }

    /// A planner's liveliness token appeared (`true`) or went (`false`).
    pub fn planner_alive(&mut self, instance: &str, key: &str, alive: bool) {
        if !self.id_ok(instance, key) {
            return;
        }
        if !self.planners.contains_key(instance) {
            if !alive {
                return;
            }
            if self.planners.len() >= self.limits.max_planners {
                return self.refusals.count(Reason::TooManyPlanners, key, "");
            }
            self.planners.insert(instance.to_string(), PlannerEntry { alive, status: None, status_at: None, seen: Instant::now() });
        }
        if let Some(p) = self.planners.get_mut(instance) {
            p.alive = alive;
            p.seen = Instant::now();
        }
        self.accepted();
    }

    /// A Status reply from `{p}/status/{instance}`.
    pub fn put_status(&mut self, key: &str, bytes: &[u8]) {
        if !self.small(bytes, key) {
            return;
        }
        let status: Status = match serde_json::from_slice(bytes) {
            Ok(s) => s,
            Err(e) => return self.refusals.count(Reason::Malformed, key, &e.to_string()),
        };
        if !self.id_ok(&status.instance, key) {
            return;
        }
        for rs in &status.robots {
            if let Some(r) = self.robots.get_mut(&rs.robot_id) {
                r.status_remaining_m = rs.remaining_m;
                r.state_name = Some(rs.state.clone());
            }
        }
        let instance = status.instance.clone();
        if !self.planners.contains_key(&instance) {
            if self.planners.len() >= self.limits.max_planners {
                return self.refusals.count(Reason::TooManyPlanners, key, "");
            }
            self.planners.insert(instance.clone(), PlannerEntry { alive: false, status: None, status_at: None, seen: Instant::now() });
        }
        if let Some(p) = self.planners.get_mut(&instance) {
            p.status = Some(status);
            p.status_at = Some(Instant::now());
            p.seen = Instant::now();
        }
        self.accepted();
    }

    /// Drops robots, obstacles and planners silent beyond their [`Lifetimes`].
    pub fn prune(&mut self) {
        let now = Instant::now();
        let l = self.lifetimes;
        self.robots.retain(|_, r| now.duration_since(r.received) < l.robot_timeout);
        self.obstacles.retain(|_, o| now.duration_since(o.received) < l.obstacle_ttl);
        self.planners.retain(|_, p| p.alive || now.duration_since(p.seen) < l.planner_timeout);
    }
}

/// What one live-stream client has been sent already: the rev of each robot's details.
#[derive(Debug, Default)]
pub struct Cursor {
    sent: HashMap<String, u64>,
    seq: u64,
}

#[derive(Serialize)]
struct MapMeta<'a> {
    id: &'a str,
    version: u64,
    width: u32,
    height: u32,
    resolution: f64,
    origin: Point,
}

#[derive(Serialize)]
struct RobotOut<'a> {
    id: &'a str,
    color: &'a str,
    map_id: Option<&'a str>,
    x: Option<f64>,
    y: Option<f64>,
    theta: Option<f64>,
    speed: Option<f64>,
    stamp: Option<f64>,
    plan_id: Option<&'a str>,
    radius: f64,
    state: Option<&'a str>,
    left_m: Option<f64>,
    replans: u32,
    waits: u32,
    action: Option<ReplanAction>,
    silent_s: f64,
    rev: u64,
}

#[derive(Serialize)]
struct Details<'a> {
    plan: Option<&'a Plan>,
    replan: Option<&'a Replan>,
}

#[derive(Serialize)]
struct ObstacleOut<'a> {
    map_id: &'a str,
    id: &'a str,
    #[serde(flatten)]
    obstacle: &'a Obstacle,
    /// Seconds since it arrived.
    age_s: f64,
}

#[derive(Serialize)]
struct PlannerOut<'a> {
    instance: &'a str,
    alive: bool,
    status_age_s: Option<f64>,
    version: Option<&'a str>,
    uptime_s: Option<f64>,
    maps: Option<usize>,
    robots: Option<usize>,
    obstacles: Option<u64>,
    refused: Option<u64>,
    plans_answered: Option<u64>,
    plans_failed: Option<u64>,
    replans: Option<u64>,
    replan_p50_ms: Option<f64>,
    replan_p99_ms: Option<f64>,
}

#[derive(Serialize)]
struct FrameOut<'a> {
    seq: u64,
    uptime_s: f64,
    prefix: &'a str,
    maps: Vec<MapMeta<'a>>,
    robots: Vec<RobotOut<'a>>,
    details: BTreeMap<&'a str, Details<'a>>,
    obstacles: Vec<ObstacleOut<'a>>,
    planners: Vec<PlannerOut<'a>>,
    refused: BTreeMap<&'static str, u64>,
}

fn robot_out<'a>(id: &'a str, r: &'a RobotEntry, now: Instant) -> RobotOut<'a> {
    let s = r.state.as_ref();
    let left_m = match (s, &r.plan) {
        (Some(s), Some(p)) => length_left(&p.points, s.pose.x, s.pose.y),
        _ => None,
    }
    .or(r.status_remaining_m);
    RobotOut {
        id,
        color: &r.color,
        map_id: s.map(|s| s.map_id.as_str()),
        x: s.map(|s| s.pose.x),
        y: s.map(|s| s.pose.y),
        theta: s.map(|s| s.pose.theta),
        speed: s.map(|s| s.speed),
        stamp: s.map(|s| s.stamp),
        plan_id: s.and_then(|s| s.plan_id.as_deref()),
        radius: r.radius,
        state: r.state_name.as_deref(),
        left_m,
        replans: r.replans,
        waits: r.waits,
        action: r.last_replan.as_ref().map(|p| p.action),
        silent_s: now.duration_since(r.received).as_secs_f64(),
        rev: r.rev,
    }
}

fn planner_out<'a>(instance: &'a str, p: &'a PlannerEntry, now: Instant) -> PlannerOut<'a> {
    let s = p.status.as_ref();
    PlannerOut {
        instance,
        alive: p.alive,
        status_age_s: p.status_at.map(|t| now.duration_since(t).as_secs_f64()),
        version: s.map(|s| s.version.as_str()),
        uptime_s: s.map(|s| s.uptime_s),
        maps: s.map(|s| s.maps.len()),
        robots: s.map(|s| s.robots.len()),
        obstacles: s.map(|s| s.obstacles.held),
        refused: s.map(|s| s.refused.values().sum()),
        plans_answered: s.map(|s| s.plans.answered),
        plans_failed: s.map(|s| s.plans.failed.values().sum()),
        replans: s.map(|s| s.replans),
        replan_p50_ms: s.map(|s| s.replan_latency_ms.p50),
        replan_p99_ms: s.map(|s| s.replan_latency_ms.p99),
    }
}

impl Fleet {
    /// One frame of the live stream for the client behind `cursor`, as JSON: every map's
    /// geometry, every robot, obstacle and planner, and the plan and last Replan of each
    /// robot whose details changed since this client's previous frame.
    pub fn frame_json(&self, cursor: &mut Cursor) -> String {
        let now = Instant::now();
        cursor.seq += 1;
        cursor.sent.retain(|id, _| self.robots.contains_key(id));
        let mut details = BTreeMap::new();
        for (id, r) in &self.robots {
            if cursor.sent.get(id) != Some(&r.rev) {
                details.insert(id.as_str(), Details { plan: r.plan.as_ref(), replan: r.last_replan.as_ref() });
                cursor.sent.insert(id.clone(), r.rev);
            }
        }
        let frame = FrameOut {
            seq: cursor.seq,
            uptime_s: self.uptime_s(),
            prefix: &self.prefix,
            maps: self
                .maps
                .iter()
                .map(|(id, m)| MapMeta { id, version: m.version, width: m.width, height: m.height, resolution: m.resolution, origin: m.origin })
                .collect(),
            robots: self.robots.iter().map(|(id, r)| robot_out(id, r, now)).collect(),
            details,
            obstacles: self
                .obstacles
                .iter()
                .map(|((m, id), o)| ObstacleOut { map_id: m, id, obstacle: &o.obstacle, age_s: now.duration_since(o.received).as_secs_f64() })
                .collect(),
            planners: self.planners.iter().map(|(i, p)| planner_out(i, p, now)).collect(),
            refused: self.refusals.by_name(),
        };
        serde_json::to_string(&frame).unwrap_or_else(|e| format!(r#"{{"error":{:?}}}"#, e.to_string()))
    }

    /// The `/api/state` snapshot as JSON (docs/view.md has its shape).
    pub fn snapshot_json(&self) -> String {
        let now = Instant::now();
        #[derive(Serialize)]
        struct MapOut {
            version: u64,
            width: u32,
            height: u32,
            resolution: f64,
            origin: Point,
            cells_url: String,
        }
        #[derive(Serialize)]
        struct PlannerSnap<'a> {
            alive: bool,
            status: Option<&'a Status>,
        }
        #[derive(Serialize)]
        struct RobotSnap<'a> {
            color: &'a str,
            state: Option<&'a RobotState>,
            radius: f64,
            state_name: Option<&'a str>,
            left_m: Option<f64>,
            replans: u32,
            waits: u32,
            silent_s: f64,
        }
        #[derive(Serialize)]
        struct Snapshot<'a> {
            prefix: &'a str,
            uptime_s: f64,
            maps: BTreeMap<&'a str, MapOut>,
            robots: BTreeMap<&'a str, RobotSnap<'a>>,
            obstacles: BTreeMap<&'a str, BTreeMap<&'a str, &'a Obstacle>>,
            plans: BTreeMap<&'a str, &'a Plan>,
            replans: BTreeMap<&'a str, &'a Replan>,
            planners: BTreeMap<&'a str, PlannerSnap<'a>>,
            refused: BTreeMap<&'static str, u64>,
            limits: &'a ViewLimits,
        }
        let mut obstacles: BTreeMap<&str, BTreeMap<&str, &Obstacle>> = BTreeMap::new();
        for ((m, id), o) in &self.obstacles {
            obstacles.entry(m.as_str()).or_default().insert(id.as_str(), &o.obstacle);
        }
        let snap = Snapshot {
            prefix: &self.prefix,
            uptime_s: self.uptime_s(),
            maps: self
                .maps
                .iter()
                .map(|(id, m)| {
                    (
                        id.as_str(),
                        MapOut {
                            version: m.version,
                            width: m.width,
                            height: m.height,
                            resolution: m.resolution,
                            origin: m.origin,
                            cells_url: format!("/api/maps/{id}/cells"),
                        },
                    )
                })
                .collect(),
            robots: self
                .robots
                .iter()
                .map(|(id, r)| {
                    let o = robot_out(id, r, now);
                    (
                        id.as_str(),
                        RobotSnap {
                            color: &r.color,
                            state: r.state.as_ref(),
                            radius: r.radius,
                            state_name: r.state_name.as_deref(),
                            left_m: o.left_m,
                            replans: r.replans,
                            waits: r.waits,
                            silent_s: o.silent_s,
                        },
                    )
                })
                .collect(),
            obstacles,
            plans: self.robots.iter().filter_map(|(id, r)| r.plan.as_ref().map(|p| (id.as_str(), p))).collect(),
            replans: self.robots.iter().filter_map(|(id, r)| r.last_replan.as_ref().map(|p| (id.as_str(), p))).collect(),
            planners: self.planners.iter().map(|(i, p)| (i.as_str(), PlannerSnap { alive: p.alive, status: p.status.as_ref() })).collect(),
            refused: self.refusals.by_name(),
            limits: &self.limits,
        };
        serde_json::to_string(&snap).unwrap_or_else(|e| format!(r#"{{"error":{:?}}}"#, e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fleet() -> Fleet {
        Fleet::new("p", ViewLimits { max_robots: 2, max_obstacles: 1, max_maps: 1, max_map_cells: 100, ..ViewLimits::default() }, Lifetimes::default())
    }

    fn state(x: f64) -> String {
        format!(r#"{{"map_id":"m","pose":{{"x":{x},"y":2,"theta":0}},"speed":1,"stamp":1,"extra":true}}"#)
    }

    #[test]
    fn states_replans_and_limits() {
        let mut f = fleet();
        f.put_robot_state("r1", "k", state(1.0).as_bytes());
        f.put_robot_state("r2", "k", state(2.0).as_bytes());
        f.put_robot_state("r3", "k", state(3.0).as_bytes());
        f.put_robot_state("r1", "k", b"{\"map_id\":\"m\"}");
        f.put_robot_state("a*b", "k", state(3.0).as_bytes());
        assert_eq!(f.robots().len(), 2);
        assert_eq!(f.refusals().get(Reason::TooManyRobots), 1);
        assert_eq!(f.refusals().get(Reason::Malformed), 1);
        assert_eq!(f.refusals().get(Reason::BadKey), 1);
        assert_ne!(f.robots()["r1"].color, f.robots()["r2"].color);
        let replan = r#"{"robot_id":"r1","plan_id":"p-1","revision":1,"action":"wait","reason":{"kind":"predicted_collision","at":{"x":3,"y":2}},
            "from_index":0,"rejoin_index":0,"subpath":[],"path":[{"x":1,"y":2,"theta":0},{"x":4,"y":2,"theta":0},{"x":4,"y":6,"theta":0}],"wait_s":1.5}"#;
        f.put_replan("r1", "k", replan.as_bytes());
        let r = &f.robots()["r1"];
        assert_eq!((r.replans, r.waits), (1, 1));
        assert_eq!(r.plan.as_ref().map(|p| p.points.len()), Some(3));
        let left = length_left(&r.plan.as_ref().unwrap().points, 1.0, 2.0).unwrap();
        assert!((left - 7.0).abs() < 1e-9, "{left}");
        assert_eq!(f.maps_to_fetch(Duration::from_secs(2)), vec!["m".to_string()]);
        assert!(f.maps_to_fetch(Duration::from_secs(2)).is_empty(), "asked once per period");
        let mut c = Cursor::default();
        let first: serde_json::Value = serde_json::from_str(&f.frame_json(&mut c)).unwrap();
        assert_eq!(first["details"]["r1"]["replan"]["action"], "wait");
        assert_eq!(first["robots"][0]["left_m"], 7.0);
        let second: serde_json::Value = serde_json::from_str(&f.frame_json(&mut c)).unwrap();
        assert!(second["details"].as_object().unwrap().is_empty(), "{second}");
        let snap: serde_json::Value = serde_json::from_str(&f.snapshot_json()).unwrap();
        assert_eq!(snap["replans"]["r1"]["reason"]["at"]["x"], 3.0);
        assert_eq!(snap["plans"]["r1"]["source"], "replan");
    }

    #[test]
    fn maps_are_classified_and_bounded() {
        let limits = ViewLimits { max_map_cells: 100, ..ViewLimits::default() };
        let m = decode_map(br#"{"width":3,"height":1,"resolution":0.5,"origin":{"x":0,"y":0},"data":[0,100,-1]}"#, &limits).unwrap();
        assert_eq!(m.cells, vec![cell::FREE, cell::OCCUPIED, cell::UNKNOWN]);
        let big = format!(r#"{{"width":11,"height":10,"resolution":0.5,"origin":{{"x":0,"y":0}},"data":[{}]}}"#, vec!["0"; 110].join(","));
        assert_eq!(decode_map(big.as_bytes(), &limits).unwrap_err().0, Reason::MapTooLarge);
        assert_eq!(decode_map(b"{}", &limits).unwrap_err().0, Reason::Malformed);
        let mut f = fleet();
        f.put_map("a", "k", m);
        let m2 = decode_map(br#"{"width":1,"height":1,"resolution":0.5,"origin":{"x":0,"y":0},"data":[0]}"#, &limits).unwrap();
        f.put_map("b", "k", m2);
        assert_eq!(f.maps().len(), 1);
        assert_eq!(f.refusals().get(Reason::TooManyMaps), 1);
    }

    #[test]
    fn schedules_give_plans_without_overriding_replans() {
        let mut f = fleet();
        f.put_robot_state("r1", "k", state(0.0).as_bytes());
        let sched = r#"{"map_id":"m","instance":"i","stamp":1,"coordination":"schedule","robots":[
            {"robot_id":"r1","plan_id":"p-1","revision":0,"radius":0.4,"state":"driving","itinerary":[{"x":0,"y":2,"t":1},{"x":5,"y":2,"t":6}],"waits":[]}]}"#;
        f.put_schedule("m", "k", sched.as_bytes());
        let r = &f.robots()["r1"];
        assert_eq!(r.radius, 0.4);
        assert_eq!(r.plan.as_ref().map(|p| p.source), Some(PlanSource::Schedule));
        let rev = r.rev;
        f.put_schedule("m", "k", sched.as_bytes());
        assert_eq!(f.robots()["r1"].rev, rev, "the same plan revision is not resent");
    }

    #[test]
    fn thinning_keeps_the_ends() {
        let pts: Vec<[f64; 2]> = (0..1000).map(|i| [i as f64, 0.0]).collect();
        let t = thin(pts.into_iter(), 10);
        assert_eq!(t.len(), 10);
        assert_eq!(t[0], [0.0, 0.0]);
        assert_eq!(t[9], [999.0, 0.0]);
        assert_eq!(robot_color(0), "#1f77b4");
        assert_eq!(robot_color(40).len(), 7);
    }
}
