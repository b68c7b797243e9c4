//! What the service knows of the world, built from its subscriptions: maps (each version an
//! `Arc` with its distance field), obstacles per map, the latest state of each robot, and the
//! registry of tracked plans that local replanning watches.
//!
//! Everything sits behind one `std::sync::Mutex`. No lock is ever held across an `.await`
//! and nothing slow happens under it: maps are decoded and their distance fields built
//! before the lock is taken, and the swap itself is a pointer move. Readers clone the
//! `Arc<MapVersion>` they need and let go, so a plan in flight keeps the version it started
//! with however often the map is replaced.
//!
//! Every change bumps a counter published on a `tokio::sync::watch` channel
//! ([`World::changes`]): a watcher wakes once per burst of changes and reads the latest state.
//! Every change is also handed, as a [`Trigger`] naming what changed, to the tracker of
//! local replanning once one is attached ([`World::attach_tracker`]).
//!
//! **Sessions and forgetting** ([`Lifetimes`]). A robot's stream of states can restart (its
//! clock reset, the simulator run again): a state with another `session` than the one held,
//! or following another plan than the held state with an older stamp, or with a stamp more
//! than `session_rewind_s` behind the held one, starts a new session of that robot instead
//! of being refused as stale; an obstacle whose stamp jumps back that far starts afresh
//! too. A robot silent for `robot_timeout` is forgotten (its state and its tracked plan), an
//! obstacle not updated for `obstacle_ttl` expires ([`World::expire`]), and deletes on a
//! robot's state key or an obstacle's key remove them at once: the world of a service that
//! ran a hundred simulations is the world of the last one.
use crate::stats::ServiceStats;
pub use nomopp_planning::supervise::{MapVersion, TrackedPlan};
use nomopp_planning::supervise::{Trigger, WorldView};
use nomopp_proto::msg::{Obstacle, RobotState};
use nomopp_proto::validate::Limits;
use std::collections::HashMap;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// How long the world keeps what stops arriving, and when a stream starts afresh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lifetimes {
    /// A robot state or obstacle update whose stamp is more than this many world seconds
    /// behind the one held starts a new session instead of being refused as stale.
    /// Default 1 s.
    pub session_rewind_s: f64,
    /// A robot that sent no state for this long (service time) is forgotten. Default 10 s.
    pub robot_timeout: Duration,
    /// An obstacle not updated for this long (service time) expires. Default 10 s.
    pub obstacle_ttl: Duration,
}

impl Default for Lifetimes {
    fn default() -> Self {
        Lifetimes { session_rewind_s: 1.0, robot_timeout: Duration::from_secs(10), obstacle_ttl: Duration::from_secs(10) }
    }
}

/// How an accepted robot state relates to what was held.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// The first state of a robot not held.
    NewRobot,
    /// The next state of the session held.
    Update,
    /// A new session of a robot held: what was held of it is replaced.
    NewSession,
}

/// Where the world hands each change: the tracker's queue, once the service has started it.
pub type ChangeSink = Arc<dyn Fn(Trigger) + Send + Sync>;

/// Why an update was not applied. Each is logged and dropped by the subscriber; the state
/// from before stays.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refused {
    /// An older stamp than the one held.
    #[error("stamp {got} is older than the {held} held")]
    Stale {
        /// Stamp of the update.
        got: f64,
        /// Stamp held.
        held: f64,
    },
    /// A limit on how many things are held.
    #[error("limit reached: {0}")]
    Full(String),
    /// An older map version finished building after a newer one was installed.
    #[error("superseded by a newer version")]
    Superseded,
}

impl Refused {
    /// The reason it is counted under.
    pub fn reason(&self) -> crate::stats::Refusal {
        use crate::stats::Refusal;
        match self {
            Refused::Stale { .. } => Refusal::Stale,
            Refused::Full(_) => Refusal::OverLimit,
            Refused::Superseded => Refusal::Superseded,
        }
    }
}

/// A robot held: its latest state and its session.
#[derive(Debug, Clone)]
struct RobotEntry {
    state: RobotState,
    /// Sessions seen of this robot id, 1 for the first.
    session: u64,
    /// When its latest state arrived (service clock).
    seen: Instant,
}

/// An obstacle held.
#[derive(Debug, Clone, Copy)]
struct ObstacleEntry {
    obstacle: Obstacle,
    seen: Instant,
}

/// What [`World::expire`] removed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Expired {
    /// Robots forgotten.
    pub robots: Vec<String>,
    /// Obstacles expired, `(map_id, obstacle_id)`.
    pub obstacles: Vec<(String, String)>,
}

/// A robot as the status reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotRecord {
    /// Its id.
    pub robot_id: String,
    /// Its latest state.
    pub state: RobotState,
    /// Its session number (1 for the first seen).
    pub session: u64,
    /// Service seconds since its latest state arrived.
    pub silent_s: f64,
}

#[derive(Debug, Default)]
struct MapSlot {
    /// The newest arrival sequence installed (0: none).
    installed_seq: u64,
    /// Builds in flight for this id.
    pending: usize,
    current: Option<Arc<MapVersion>>,
}

#[derive(Debug, Default)]
struct State {
    maps: HashMap<String, MapSlot>,
    obstacles: HashMap<String, HashMap<String, ObstacleEntry>>,
    robots: HashMap<String, RobotEntry>,
    /// Tracked plans by robot id: a robot follows one plan, a new one replaces it.
    tracked: HashMap<String, TrackedPlan>,
    next_seq: u64,
}

/// The shared world model. Cheap to share: `Arc<World>`.
pub struct World {
    limits: Limits,
    lifetimes: Lifetimes,
    state: Mutex<State>,
    changes: tokio::sync::watch::Sender<u64>,
    /// Where changes go for local replanning, once the service has started its tracker.
    tracker: Mutex<Option<ChangeSink>>,
    /// What the service counts about itself.
    stats: Arc<ServiceStats>,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World").field("limits", &self.limits).field("state", &self.state).finish_non_exhaustive()
    }
}

/// A ticket for a map payload that arrived: taken in arrival order (before the slow decode),
/// presented again with the built version.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapTicket {
    /// The map id.
    pub map_id: String,
    /// Arrival sequence (also the version number when installed).
    pub seq: u64,
}

impl World {
    /// An empty world under these limits, with the default [`Lifetimes`].
    pub fn new(limits: Limits) -> Self {
        World::with_lifetimes(limits, Lifetimes::default())
    }

    /// An empty world under these limits and lifetimes.
    pub fn with_lifetimes(limits: Limits, lifetimes: Lifetimes) -> Self {
        World {
            limits,
            lifetimes,
            state: Mutex::new(State::default()),
            changes: tokio::sync::watch::channel(0).0,
            tracker: Mutex::new(None),
            stats: Arc::new(ServiceStats::default()),
        }
    }

    /// The limits.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The lifetimes.
    pub fn lifetimes(&self) -> &Lifetimes {
        &self.lifetimes
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic under the lock cannot leave the maps half-written (every write is a
        // single insert or remove), so a poisoned lock is still consistent.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn changed(&self, what: Trigger) {
        self.changes.send_modify(|n| *n += 1);
        let sink = self.tracker.lock().unwrap_or_else(|p| p.into_inner()).clone();
        if let Some(sink) = sink {
            sink(what);
        }
    }

    /// Hands every later change to `sink` (the running tracker's queue).
    pub fn attach_tracker(&self, sink: ChangeSink) {
        *self.tracker.lock().unwrap_or_else(|p| p.into_inner()) = Some(sink);
    }

    /// What the service counts about itself: refusals, plan queries, the tracker's
    /// latencies (update arrival to Replan published).
    pub fn stats(&self) -> &Arc<ServiceStats> {
        &self.stats
    }

    /// Lets go of the tracker (its thread ends once nothing else holds its handle).
    pub fn detach_tracker(&self) {
        self.tracker.lock().unwrap_or_else(|p| p.into_inner()).take();
    }

    /// A receiver that sees a new value after every change of the world.
    pub fn changes(&self) -> tokio::sync::watch::Receiver<u64> {
        self.changes.subscribe()
    }

    // ----- maps -----

    /// Registers the arrival of a map payload, before decoding it.
    ///
    /// # Errors
    /// [`Refused::Full`] when the id is new and [`Limits::max_maps`] ids are held.
    pub fn map_arriving(&self, map_id: &str) -> Result<MapTicket, Refused> {
        let mut s = self.lock();
        if !s.maps.contains_key(map_id) && s.maps.len() >= self.limits.max_maps {
            return Err(Refused::Full(format!("{} maps held", self.limits.max_maps)));
        }
        s.next_seq += 1;
        let seq = s.next_seq;
        s.maps.entry(map_id.to_string()).or_default().pending += 1;
        Ok(MapTicket { map_id: map_id.to_string(), seq })
    }

    /// Installs a built version (or, with `None`, records that the payload was refused).
    /// A version older than the one installed is dropped; so is any build for an id deleted
    /// since its arrival.
    ///
    /// # Errors
    /// [`Refused::Superseded`] when a newer version is installed already or the map was
    /// deleted meanwhile (the build is dropped).
    pub fn map_built(&self, ticket: &MapTicket, built: Option<MapVersion>) -> Result<(), Refused> {
        let mut s = self.lock();
        let Some(slot) = s.maps.get_mut(&ticket.map_id) else { return Err(Refused::Superseded) };
        slot.pending = slot.pending.saturating_sub(1);
        let result = match built {
            Some(v) if ticket.seq > slot.installed_seq => {
                slot.installed_seq = ticket.seq;
                slot.current = Some(Arc::new(v));
                Ok(())
            }
            Some(_) => Err(Refused::Superseded),
            None => Ok(()),
        };
        if slot.current.is_none() && slot.pending == 0 {
            s.maps.remove(&ticket.map_id);
        }
        drop(s);
        if result.is_ok() {
            self.changed(Trigger::Map(ticket.map_id.clone()));
        }
        result
    }

    /// Removes a map (a delete on `{p}/maps/{id}`). Builds in flight for it are dropped when
    /// they finish. Obstacles on it are kept: they are keyed by map and may outlive it.
    pub fn remove_map(&self, map_id: &str) -> bool {
        let removed = self.lock().maps.remove(map_id).is_some_and(|s| s.current.is_some());
        if removed {
            self.changed(Trigger::Map(map_id.to_string()));
        }
        removed
    }

    /// The current version of a map.
    pub fn map(&self, map_id: &str) -> Option<Arc<MapVersion>> {
        self.lock().maps.get(map_id).and_then(|s| s.current.clone())
    }

    /// The current version number of a map.
    pub fn map_version(&self, map_id: &str) -> Option<u64> {
        self.map(map_id).map(|m| m.version)
    }

    /// Ids of the maps held, sorted.
    pub fn map_ids(&self) -> Vec<String> {
        let s = self.lock();
        let mut ids: Vec<String> = s.maps.iter().filter(|(_, v)| v.current.is_some()).map(|(k, _)| k.clone()).collect();
        ids.sort();
        ids
    }

    // ----- obstacles -----

    /// Stores an obstacle update that arrived now; see [`World::put_obstacle_at`].
    ///
    /// # Errors
    /// As [`World::put_obstacle_at`].
    pub fn put_obstacle(&self, map_id: &str, obstacle_id: &str, o: Obstacle) -> Result<(), Refused> {
        self.put_obstacle_at(map_id, obstacle_id, o, Instant::now())
    }

    /// Stores an obstacle update that arrived at `now`. An older `stamp` never overwrites a
    /// newer one, unless it is more than `session_rewind_s` behind (a new run reusing the
    /// id: it replaces the old one).
    ///
    /// Obstacles on maps the world holds are limited per map only; obstacles on maps it does
    /// not hold (yet) are kept for at most `max_maps` such map ids, so junk on made-up map
    /// ids can never take the place of obstacles on a real map (and it expires).
    ///
    /// # Errors
    /// [`Refused::Stale`], or [`Refused::Full`] when the obstacle is new and its map holds
    /// [`Limits::max_obstacles_per_map`], or its map is not held and obstacles are kept for
    /// `max_maps` unknown maps already.
    pub fn put_obstacle_at(&self, map_id: &str, obstacle_id: &str, o: Obstacle, now: Instant) -> Result<(), Refused> {
        let mut s = self.lock();
        if !s.obstacles.contains_key(map_id) && !s.maps.contains_key(map_id) {
            let unknown = s.obstacles.keys().filter(|m| !s.maps.contains_key(*m)).count();
            if unknown >= self.limits.max_maps {
                return Err(Refused::Full(format!("obstacles held for {} maps this service does not hold", self.limits.max_maps)));
            }
        }
        let held = s.obstacles.get(map_id).and_then(|m| m.get(obstacle_id));
        let count = s.obstacles.get(map_id).map_or(0, |m| m.len());
        match held {
            Some(h) if o.stamp < h.obstacle.stamp && h.obstacle.stamp - o.stamp <= self.lifetimes.session_rewind_s => {
                return Err(Refused::Stale { got: o.stamp, held: h.obstacle.stamp })
            }
            None if count >= self.limits.max_obstacles_per_map => {
                return Err(Refused::Full(format!("{} obstacles on map {map_id}", self.limits.max_obstacles_per_map)))
            }
            _ => {}
        }
        s.obstacles.entry(map_id.to_string()).or_default().insert(obstacle_id.to_string(), ObstacleEntry { obstacle: o, seen: now });
        drop(s);
        self.changed(Trigger::Obstacle(map_id.to_string(), obstacle_id.to_string()));
        Ok(())
    }

    /// Removes an obstacle (a delete on its key).
    pub fn remove_obstacle(&self, map_id: &str, obstacle_id: &str) -> bool {
        let removed = self.take_obstacle(map_id, obstacle_id);
        if removed {
            self.stats.obstacles_deleted.fetch_add(1, Ordering::Relaxed);
            self.changed(Trigger::Obstacle(map_id.to_string(), obstacle_id.to_string()));
        }
        removed
    }

    fn take_obstacle(&self, map_id: &str, obstacle_id: &str) -> bool {
        let mut s = self.lock();
        let Some(per_map) = s.obstacles.get_mut(map_id) else { return false };
        let removed = per_map.remove(obstacle_id).is_some();
        if per_map.is_empty() {
            s.obstacles.remove(map_id);
        }
        removed
    }

    /// The obstacles on a map, `(obstacle_id, obstacle)`, sorted by id.
    pub fn obstacles(&self, map_id: &str) -> Vec<(String, Obstacle)> {
        let s = self.lock();
        let mut v: Vec<(String, Obstacle)> =
            s.obstacles.get(map_id).map(|m| m.iter().map(|(k, e)| (k.clone(), e.obstacle)).collect()).unwrap_or_default();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }

    /// One obstacle of a map.
    pub fn obstacle(&self, map_id: &str, obstacle_id: &str) -> Option<Obstacle> {
        self.lock().obstacles.get(map_id).and_then(|m| m.get(obstacle_id)).map(|e| e.obstacle)
    }

    /// How many obstacles are held, on all maps.
    pub fn obstacle_count(&self) -> usize {
        self.lock().obstacles.values().map(|m| m.len()).sum()
    }

    // ----- robots -----

    /// Stores a robot state that arrived now; see [`World::put_robot_state_at`].
    ///
    /// # Errors
    /// As [`World::put_robot_state_at`].
    pub fn put_robot_state(&self, robot_id: &str, state: RobotState) -> Result<Arrival, Refused> {
        self.put_robot_state_at(robot_id, state, Instant::now())
    }

    /// Stores a robot state that arrived at `now`. Within a session an older `stamp` is
    /// refused as stale; a state that starts a new session (another `session` than held;
    /// another plan than the held state's with an older stamp; a stamp more than
    /// `session_rewind_s` behind) replaces what was held, its tracked plan included unless
    /// the state follows it.
    ///
    /// # Errors
    /// [`Refused::Stale`], or [`Refused::Full`] for a new robot beyond [`Limits::max_robots`].
    pub fn put_robot_state_at(&self, robot_id: &str, state: RobotState, now: Instant) -> Result<Arrival, Refused> {
        let mut s = self.lock();
        let n = s.robots.len();
        let rewind = self.lifetimes.session_rewind_s;
        let (arrival, dropped_plan) = match s.robots.get(robot_id) {
            Some(held) => {
                let h = &held.state;
                let new_session = state.session.as_ref().is_some_and(|tag| h.session.as_ref() != Some(tag))
                    || (state.stamp < h.stamp && (state.plan_id != h.plan_id || h.stamp - state.stamp > rewind));
                if !new_session && state.stamp < h.stamp {
                    return Err(Refused::Stale { got: state.stamp, held: h.stamp });
                }
                if new_session {
                    let session = held.session + 1;
                    // The old session's plan goes unless the new state follows it.
                    let keep_plan = s.tracked.get(robot_id).is_some_and(|p| state.plan_id.as_deref() == Some(p.plan_id.as_str()));
                    let dropped = if keep_plan { false } else { s.tracked.remove(robot_id).is_some() };
                    s.robots.insert(robot_id.to_string(), RobotEntry { state, session, seen: now });
                    (Arrival::NewSession, dropped)
                } else {
                    let session = held.session;
                    s.robots.insert(robot_id.to_string(), RobotEntry { state, session, seen: now });
                    (Arrival::Update, false)
                }
            }
            None if n >= self.limits.max_robots => return Err(Refused::Full(format!("{} robots", self.limits.max_robots))),
            None => {
                s.robots.insert(robot_id.to_string(), RobotEntry { state, session: 1, seen: now });
                (Arrival::NewRobot, false)
            }
        };
        drop(s);
        if dropped_plan {
            self.changed(Trigger::Plan(robot_id.to_string()));
        }
        self.changed(Trigger::RobotState(robot_id.to_string()));
        Ok(arrival)
    }

    /// Forgets a robot: its state and its tracked plan (a delete on its state key).
    pub fn remove_robot(&self, robot_id: &str) -> bool {
        let mut s = self.lock();
        let had_state = s.robots.remove(robot_id).is_some();
        let had_plan = s.tracked.remove(robot_id).is_some();
        drop(s);
        if had_plan {
            self.changed(Trigger::Plan(robot_id.to_string()));
        }
        had_state || had_plan
    }

    /// The latest state of a robot.
    pub fn robot_state(&self, robot_id: &str) -> Option<RobotState> {
        self.lock().robots.get(robot_id).map(|e| e.state.clone())
    }

    /// Every robot's latest state, sorted by id.
    pub fn robot_states(&self) -> Vec<(String, RobotState)> {
        let s = self.lock();
        let mut v: Vec<(String, RobotState)> = s.robots.iter().map(|(k, e)| (k.clone(), e.state.clone())).collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }

    /// Every robot held as the status reports it, sorted by id.
    pub fn robot_records(&self, now: Instant) -> Vec<RobotRecord> {
        let s = self.lock();
        let mut v: Vec<RobotRecord> = s
            .robots
            .iter()
            .map(|(k, e)| RobotRecord {
                robot_id: k.clone(),
                state: e.state.clone(),
                session: e.session,
                silent_s: now.saturating_duration_since(e.seen).as_secs_f64(),
            })
            .collect();
        v.sort_by(|a, b| a.robot_id.cmp(&b.robot_id));
        v
    }

    // ----- forgetting -----

    /// Forgets the robots silent for `robot_timeout` and expires the obstacles not updated
    /// for `obstacle_ttl`, as of `now`. Each goes the way a delete would.
    pub fn expire(&self, now: Instant) -> Expired {
        let (robot_timeout, obstacle_ttl) = (self.lifetimes.robot_timeout, self.lifetimes.obstacle_ttl);
        let mut s = self.lock();
        let robots: Vec<String> =
            s.robots.iter().filter(|(_, e)| now.saturating_duration_since(e.seen) >= robot_timeout).map(|(k, _)| k.clone()).collect();
        let obstacles: Vec<(String, String)> = s
            .obstacles
            .iter()
            .flat_map(|(m, per)| {
                per.iter().filter(|(_, e)| now.saturating_duration_since(e.seen) >= obstacle_ttl).map(move |(o, _)| (m.clone(), o.clone()))
            })
            .collect();
        let mut untracked = Vec::new();
        for r in &robots {
            s.robots.remove(r);
            if s.tracked.remove(r).is_some() {
                untracked.push(r.clone());
            }
        }
        for (m, o) in &obstacles {
            if let Some(per) = s.obstacles.get_mut(m) {
                per.remove(o);
                if per.is_empty() {
                    s.obstacles.remove(m);
                }
            }
        }
        drop(s);
        self.stats.robots_expired.fetch_add(robots.len() as u64, Ordering::Relaxed);
        self.stats.obstacles_expired.fetch_add(obstacles.len() as u64, Ordering::Relaxed);
        for r in untracked {
            self.changed(Trigger::Plan(r));
        }
        for (m, o) in &obstacles {
            self.changed(Trigger::Obstacle(m.clone(), o.clone()));
        }
        Expired { robots, obstacles }
    }

    // ----- tracked plans -----

    /// Registers a tracked plan; it replaces the robot's previous one.
    ///
    /// # Errors
    /// [`Refused::Full`] for a new robot beyond [`Limits::max_robots`] tracked plans.
    pub fn track(&self, plan: TrackedPlan) -> Result<(), Refused> {
        let mut s = self.lock();
        if !s.tracked.contains_key(&plan.robot_id) && s.tracked.len() >= self.limits.max_robots {
            return Err(Refused::Full(format!("{} tracked plans", self.limits.max_robots)));
        }
        let robot_id = plan.robot_id.clone();
        s.tracked.insert(robot_id.clone(), plan);
        drop(s);
        self.changed(Trigger::Plan(robot_id));
        Ok(())
    }

    /// The tracked plan of a robot.
    pub fn tracked_plan(&self, robot_id: &str) -> Option<TrackedPlan> {
        self.lock().tracked.get(robot_id).cloned()
    }

    /// Every tracked plan, sorted by robot id.
    pub fn tracked_plans(&self) -> Vec<TrackedPlan> {
        let s = self.lock();
        let mut v: Vec<TrackedPlan> = s.tracked.values().cloned().collect();
        v.sort_by(|a, b| a.robot_id.cmp(&b.robot_id));
        v
    }

    /// Ids of the robots with a tracked plan on `map_id`, sorted.
    pub fn tracked_robots_on(&self, map_id: &str) -> Vec<String> {
        let s = self.lock();
        let mut v: Vec<String> = s.tracked.values().filter(|p| p.map_id == map_id).map(|p| p.robot_id.clone()).collect();
        v.sort();
        v
    }

    /// Stops tracking a robot's plan.
    pub fn untrack(&self, robot_id: &str) -> Option<TrackedPlan> {
        let p = self.lock().tracked.remove(robot_id);
        if p.is_some() {
            self.changed(Trigger::Plan(robot_id.to_string()));
        }
        p
    }
}

impl WorldView for World {
    fn robot_state(&self, robot_id: &str) -> Option<RobotState> {
        World::robot_state(self, robot_id)
    }
    fn tracked_plan(&self, robot_id: &str) -> Option<TrackedPlan> {
        World::tracked_plan(self, robot_id)
    }
    fn tracked_plans(&self) -> Vec<TrackedPlan> {
        World::tracked_plans(self)
    }
    fn tracked_robots_on(&self, map_id: &str) -> Vec<String> {
        World::tracked_robots_on(self, map_id)
    }
    fn obstacle(&self, map_id: &str, obstacle_id: &str) -> Option<Obstacle> {
        World::obstacle(self, map_id, obstacle_id)
    }
    fn obstacles(&self, map_id: &str) -> Vec<(String, Obstacle)> {
        World::obstacles(self, map_id)
    }
    fn map(&self, map_id: &str) -> Option<Arc<MapVersion>> {
        World::map(self, map_id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nomopp_planning::grid::OccupancyGrid;
    use nomopp_proto::msg::Pose;

    fn grid() -> OccupancyGrid {
        OccupancyGrid::free(4, 4, 1.0, (0.0, 0.0)).unwrap()
    }

    fn obstacle(stamp: f64) -> Obstacle {
        Obstacle { x: 1.0, y: 1.0, radius: 0.5, vx: 0.0, vy: 0.0, stamp }
    }

    #[test]
    fn an_older_map_build_never_replaces_a_newer_one() {
        let w = World::new(Limits::default());
        let t1 = w.map_arriving("m").unwrap();
        let t2 = w.map_arriving("m").unwrap();
        w.map_built(&t2, Some(MapVersion::build("m".into(), t2.seq, grid()))).unwrap();
        let held = w.map("m").unwrap();
        assert_eq!(w.map_built(&t1, Some(MapVersion::build("m".into(), t1.seq, grid()))), Err(Refused::Superseded));
        assert_eq!(w.map_version("m"), Some(t2.seq));
        // A reader keeps its Arc across a replacement.
        let t3 = w.map_arriving("m").unwrap();
        w.map_built(&t3, Some(MapVersion::build("m".into(), t3.seq, grid()))).unwrap();
        assert_eq!(held.version, t2.seq);
        assert_eq!(w.map_version("m"), Some(t3.seq));
    }

    #[test]
    fn a_refused_payload_keeps_the_last_good_map_and_deletes_win() {
        let w = World::new(Limits::default());
        let t = w.map_arriving("m").unwrap();
        w.map_built(&t, Some(MapVersion::build("m".into(), t.seq, grid()))).unwrap();
        let bad = w.map_arriving("m").unwrap();
        w.map_built(&bad, None).unwrap();
        assert_eq!(w.map_version("m"), Some(t.seq));
        let late = w.map_arriving("m").unwrap();
        assert!(w.remove_map("m"));
        assert!(w.map_built(&late, Some(MapVersion::build("m".into(), late.seq, grid()))).is_err());
        assert!(w.map("m").is_none());
        // A refused first payload leaves no empty slot behind.
        let t = w.map_arriving("x").unwrap();
        w.map_built(&t, None).unwrap();
        assert!(w.map_ids().is_empty());
    }

    #[test]
    fn limits_hold() {
        let w = World::new(Limits { max_maps: 1, max_obstacles_per_map: 1, max_robots: 1, ..Limits::default() });
        w.map_arriving("a").unwrap();
        assert!(matches!(w.map_arriving("b"), Err(Refused::Full(_))));
        w.put_obstacle("a", "o1", obstacle(1.0)).unwrap();
        assert!(matches!(w.put_obstacle("a", "o2", obstacle(1.0)), Err(Refused::Full(_))));
        let st = RobotState { map_id: "a".into(), pose: Pose::new(0.0, 0.0, 0.0), speed: 0.0, stamp: 1.0, plan_id: None, session: None };
        w.put_robot_state("r1", st.clone()).unwrap();
        assert!(matches!(w.put_robot_state("r2", st), Err(Refused::Full(_))));
    }

    #[test]
    fn stamps_only_move_forward() {
        let w = World::new(Limits::default());
        w.put_obstacle("m", "o", obstacle(5.0)).unwrap();
        assert!(matches!(w.put_obstacle("m", "o", obstacle(4.0)), Err(Refused::Stale { .. })));
        w.put_obstacle("m", "o", obstacle(6.0)).unwrap();
        assert_eq!(w.obstacles("m")[0].1.stamp, 6.0);
        assert!(w.remove_obstacle("m", "o"));
        assert!(w.obstacles("m").is_empty());
        let st = |t| RobotState { map_id: "m".into(), pose: Pose::new(0.0, 0.0, 0.0), speed: 0.0, stamp: t, plan_id: None, session: None };
        w.put_robot_state("r", st(2.0)).unwrap();
        assert!(w.put_robot_state("r", st(1.0)).is_err());
        assert_eq!(w.robot_state("r").unwrap().stamp, 2.0);
    }

    fn state(stamp: f64, plan: Option<&str>, session: Option<&str>) -> RobotState {
        RobotState {
            map_id: "m".into(),
            pose: Pose::new(0.0, 0.0, 0.0),
            speed: 0.0,
            stamp,
            plan_id: plan.map(str::to_string),
            session: session.map(str::to_string),
        }
    }

    fn tracked(robot_id: &str, plan_id: &str) -> TrackedPlan {
        TrackedPlan {
            plan_id: plan_id.into(),
            robot_id: robot_id.into(),
            map_id: "m".into(),
            map_version: 1,
            planner: nomopp_proto::msg::PlannerKind::HybridAstar,
            path: Arc::new(vec![Pose::new(0.0, 0.0, 0.0), Pose::new(1.0, 0.0, 0.0)]),
            robot: nomopp_proto::msg::RobotParams::default(),
            allow_unknown: false,
            stamp: None,
            directions: None,
        }
    }

    #[test]
    fn a_restarted_robot_starts_a_new_session_instead_of_being_refused() {
        let w = World::new(Limits::default());
        w.track(tracked("r", "p1")).unwrap();
        assert_eq!(w.put_robot_state("r", state(300.0, Some("p1"), None)), Ok(Arrival::NewRobot));
        assert_eq!(w.put_robot_state("r", state(300.1, Some("p1"), None)), Ok(Arrival::Update));
        // A little behind, same plan: a late message, refused.
        assert!(matches!(w.put_robot_state("r", state(300.0, Some("p1"), None)), Err(Refused::Stale { .. })));
        // The simulator run again: a new plan, the clock from 0. The old plan goes.
        w.track(tracked("r", "p2")).unwrap();
        assert_eq!(w.put_robot_state("r", state(0.0, Some("p2"), None)), Ok(Arrival::NewSession));
        assert_eq!(w.tracked_plan("r").map(|p| p.plan_id), Some("p2".into()), "the plan the new session follows is kept");
        assert_eq!(w.robot_records(Instant::now())[0].session, 2);
        assert_eq!(w.put_robot_state("r", state(0.1, Some("p2"), None)), Ok(Arrival::Update));
        // No plan id: a stamp far behind starts afresh too, and drops the plan it does not follow.
        assert_eq!(w.put_robot_state("r", state(-50.0, None, None)), Ok(Arrival::NewSession));
        assert!(w.tracked_plan("r").is_none());
        // An explicit session token wins whatever the stamps say.
        assert_eq!(w.put_robot_state("r", state(-49.0, None, Some("boot-7"))), Ok(Arrival::NewSession));
        assert_eq!(w.put_robot_state("r", state(-48.9, None, Some("boot-7"))), Ok(Arrival::Update));
        assert_eq!(w.put_robot_state("r", state(-48.0, None, Some("boot-8"))), Ok(Arrival::NewSession));
        assert_eq!(w.robot_records(Instant::now())[0].session, 5);
    }

    #[test]
    fn an_obstacle_id_reused_by_a_new_run_replaces_the_old_one() {
        let w = World::new(Limits::default());
        w.put_obstacle("m", "o", obstacle(120.0)).unwrap();
        assert!(matches!(w.put_obstacle("m", "o", obstacle(119.5)), Err(Refused::Stale { .. })));
        w.put_obstacle("m", "o", obstacle(0.0)).unwrap();
        assert_eq!(w.obstacle("m", "o").unwrap().stamp, 0.0);
    }

    #[test]
    fn obstacles_on_made_up_maps_never_starve_a_real_one() {
        let w = World::new(Limits { max_maps: 4, ..Limits::default() });
        let refused = (0..64).filter(|i| w.put_obstacle(&format!("junk{i}"), "o", obstacle(1.0)).is_err()).count();
        assert_eq!(refused, 60, "obstacles kept for at most max_maps maps the service does not hold");
        let t = w.map_arriving("real").unwrap();
        w.map_built(&t, Some(MapVersion::build("real".into(), t.seq, grid()))).unwrap();
        for i in 0..10 {
            w.put_obstacle("real", &format!("o{i}"), obstacle(1.0)).unwrap();
        }
        assert_eq!(w.obstacles("real").len(), 10);
        // The junk expires; the real obstacles updated since stay.
        let later = Instant::now() + w.lifetimes().obstacle_ttl;
        for i in 0..10 {
            w.put_obstacle_at("real", &format!("o{i}"), obstacle(2.0), later).unwrap();
        }
        let gone = w.expire(later);
        assert_eq!(gone.obstacles.len(), 4);
        assert_eq!(w.obstacle_count(), 10);
    }

    #[test]
    fn silent_robots_and_stale_obstacles_are_forgotten() {
        let w = World::new(Limits::default());
        let t0 = Instant::now();
        for i in 0..100 {
            let id = format!("r{i}");
            w.track(tracked(&id, &format!("p{i}"))).unwrap();
            w.put_robot_state_at(&id, state(1.0, None, None), t0).unwrap();
        }
        w.put_obstacle_at("m", "o", obstacle(1.0), t0).unwrap();
        let still = t0 + w.lifetimes().robot_timeout - Duration::from_millis(1);
        w.put_robot_state_at("r7", state(2.0, None, None), still).unwrap();
        assert_eq!(w.expire(still), Expired::default());
        let later = t0 + w.lifetimes().robot_timeout.max(w.lifetimes().obstacle_ttl);
        let gone = w.expire(later);
        assert_eq!(gone.robots.len(), 99);
        assert_eq!(gone.obstacles, vec![("m".to_string(), "o".to_string())]);
        assert_eq!(w.robot_states().len(), 1, "the robot table shrinks");
        assert_eq!(w.tracked_plans().len(), 1);
        assert!(w.remove_robot("r7"));
        assert!(w.robot_states().is_empty() && w.tracked_plans().is_empty());
        assert_eq!(w.stats().robots_expired.load(Ordering::Relaxed), 99);
    }
}
