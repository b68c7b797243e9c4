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
use crate::stats::TrackerStats;
pub use nomopp_planning::supervise::{MapVersion, TrackedPlan};
use nomopp_planning::supervise::{Trigger, WorldView};
use nomopp_proto::msg::{Obstacle, RobotState};
use nomopp_proto::validate::Limits;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};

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
    obstacles: HashMap<String, HashMap<String, Obstacle>>,
    robots: HashMap<String, RobotState>,
    /// Tracked plans by robot id: a robot follows one plan, a new one replaces it.
    tracked: HashMap<String, TrackedPlan>,
    next_seq: u64,
}

/// The shared world model. Cheap to share: `Arc<World>`.
pub struct World {
    limits: Limits,
    state: Mutex<State>,
    changes: tokio::sync::watch::Sender<u64>,
    /// Where changes go for local replanning, once the service has started its tracker.
    tracker: Mutex<Option<ChangeSink>>,
    /// The tracker's latency figures.
    tracker_stats: Arc<TrackerStats>,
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
    /// An empty world under these limits.
    pub fn new(limits: Limits) -> Self {
        World {
            limits,
            state: Mutex::new(State::default()),
            changes: tokio::sync::watch::channel(0).0,
            tracker: Mutex::new(None),
            tracker_stats: Arc::new(TrackerStats::default()),
        }
    }

    /// The limits.
    pub fn limits(&self) -> &Limits {
        &self.limits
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

    /// The tracker's latency figures (update arrival to Replan published).
    pub fn tracker_stats(&self) -> Arc<TrackerStats> {
        self.tracker_stats.clone()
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

    /// Stores an obstacle update. An older `stamp` never overwrites a newer one.
    ///
    /// # Errors
    /// [`Refused::Stale`], or [`Refused::Full`] when the obstacle is new and the map holds
    /// [`Limits::max_obstacles_per_map`] (or obstacles are held for `max_maps` maps already).
    pub fn put_obstacle(&self, map_id: &str, obstacle_id: &str, o: Obstacle) -> Result<(), Refused> {
        let mut s = self.lock();
        if !s.obstacles.contains_key(map_id) && s.obstacles.len() >= self.limits.max_maps {
            return Err(Refused::Full(format!("obstacles held for {} maps", self.limits.max_maps)));
        }
        let held = s.obstacles.get(map_id).and_then(|m| m.get(obstacle_id));
        let count = s.obstacles.get(map_id).map_or(0, |m| m.len());
        match held {
            Some(h) if o.stamp < h.stamp => return Err(Refused::Stale { got: o.stamp, held: h.stamp }),
            None if count >= self.limits.max_obstacles_per_map => {
                return Err(Refused::Full(format!("{} obstacles on map {map_id}", self.limits.max_obstacles_per_map)))
            }
            _ => {}
        }
        s.obstacles.entry(map_id.to_string()).or_default().insert(obstacle_id.to_string(), o);
        drop(s);
        self.changed(Trigger::Obstacle(map_id.to_string(), obstacle_id.to_string()));
        Ok(())
    }

    /// Removes an obstacle (a delete on its key).
    pub fn remove_obstacle(&self, map_id: &str, obstacle_id: &str) -> bool {
        let mut s = self.lock();
        let Some(per_map) = s.obstacles.get_mut(map_id) else { return false };
        let removed = per_map.remove(obstacle_id).is_some();
        if per_map.is_empty() {
            s.obstacles.remove(map_id);
        }
        drop(s);
        if removed {
            self.changed(Trigger::Obstacle(map_id.to_string(), obstacle_id.to_string()));
        }
        removed
    }

    /// The obstacles on a map, `(obstacle_id, obstacle)`, sorted by id.
    pub fn obstacles(&self, map_id: &str) -> Vec<(String, Obstacle)> {
        let s = self.lock();
        let mut v: Vec<(String, Obstacle)> =
            s.obstacles.get(map_id).map(|m| m.iter().map(|(k, o)| (k.clone(), *o)).collect()).unwrap_or_default();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }

    /// One obstacle of a map.
    pub fn obstacle(&self, map_id: &str, obstacle_id: &str) -> Option<Obstacle> {
        self.lock().obstacles.get(map_id).and_then(|m| m.get(obstacle_id)).copied()
    }

    // ----- robots -----

    /// Stores a robot state; an older `stamp` is ignored.
    ///
    /// # Errors
    /// [`Refused::Stale`], or [`Refused::Full`] for a new robot beyond [`Limits::max_robots`].
    pub fn put_robot_state(&self, robot_id: &str, state: RobotState) -> Result<(), Refused> {
        let mut s = self.lock();
        let n = s.robots.len();
        match s.robots.get_mut(robot_id) {
            Some(held) if state.stamp < held.stamp => {
                return Err(Refused::Stale { got: state.stamp, held: held.stamp })
            }
            Some(held) => *held = state,
            None if n >= self.limits.max_robots => {
                return Err(Refused::Full(format!("{} robots", self.limits.max_robots)))
            }
            None => {
                s.robots.insert(robot_id.to_string(), state);
            }
        }
        drop(s);
        self.changed(Trigger::RobotState(robot_id.to_string()));
        Ok(())
    }

    /// The latest state of a robot.
    pub fn robot_state(&self, robot_id: &str) -> Option<RobotState> {
        self.lock().robots.get(robot_id).cloned()
    }

    /// Every robot's latest state, sorted by id.
    pub fn robot_states(&self) -> Vec<(String, RobotState)> {
        let s = self.lock();
        let mut v: Vec<(String, RobotState)> = s.robots.iter().map(|(k, r)| (k.clone(), r.clone())).collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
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
        let st = RobotState { map_id: "a".into(), pose: Pose::new(0.0, 0.0, 0.0), speed: 0.0, stamp: 1.0, plan_id: None };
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
        let st = |t| RobotState { map_id: "m".into(), pose: Pose::new(0.0, 0.0, 0.0), speed: 0.0, stamp: t, plan_id: None };
        w.put_robot_state("r", st(2.0)).unwrap();
        assert!(w.put_robot_state("r", st(1.0)).is_err());
        assert_eq!(w.robot_state("r").unwrap().stamp, 2.0);
    }
}
