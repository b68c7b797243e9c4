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
//!
//! Layout: `maps` (versions in arrival order), `obstacles` (per map), `robots` (states
//! and their sessions), `tracked` (the plans local replanning watches) and `lifetimes`
//! (how long things are kept, and forgetting them); this module holds the shared state, its
//! lock and the change notification.
use crate::stats::ServiceStats;
pub use nomopp_planning::supervise::{MapVersion, TrackedPlan};
use nomopp_planning::supervise::{Trigger, WorldView};
use nomopp_proto::msg::{Obstacle, RobotState};
use nomopp_proto::validate::Limits;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};

mod lifetimes;
mod maps;
mod obstacles;
mod robots;
mod tracked;

pub use lifetimes::{Expired, Lifetimes};
use maps::MapSlot;
pub use maps::{Installed, MapTicket};
use obstacles::ObstacleEntry;
use robots::RobotEntry;
pub use robots::{Arrival, RobotRecord};
pub use tracked::TrackTicket;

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
    /// An older map version finished building after a newer one was installed, or a
    /// tracked plan was answered after its robot had asked for a newer one.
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

#[derive(Debug, Default)]
struct State {
    maps: HashMap<String, MapSlot>,
    obstacles: HashMap<String, HashMap<String, ObstacleEntry>>,
    robots: HashMap<String, RobotEntry>,
    /// Tracked plans by robot id: a robot follows one plan, a new one replaces it. Ordered
    /// and shared: the tracker reads every plan of a map on each full decision, in id order.
    tracked: std::collections::BTreeMap<String, Arc<TrackedPlan>>,
    /// Per robot, the ticket of its newest request for a tracked plan
    /// ([`World::ask_to_track`]): an older request answered later is not tracked.
    asked: HashMap<String, u64>,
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
    /// The last number a plan request was given ([`World::number_request`]): a counter of
    /// its own, so numbering a query does not wait for the world's lock.
    last_request: std::sync::atomic::AtomicU64,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World").field("limits", &self.limits).field("state", &self.state).finish_non_exhaustive()
    }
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
            last_request: std::sync::atomic::AtomicU64::new(0),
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
}

impl WorldView for World {
    fn robot_state(&self, robot_id: &str) -> Option<RobotState> {
        World::robot_state(self, robot_id)
    }
    fn tracked_plan(&self, robot_id: &str) -> Option<Arc<TrackedPlan>> {
        World::tracked_plan(self, robot_id)
    }
    fn tracked_plans(&self) -> Vec<Arc<TrackedPlan>> {
        World::tracked_plans(self)
    }
    fn tracked_robots_on(&self, map_id: &str) -> Vec<String> {
        World::tracked_robots_on(self, map_id)
    }
    fn untracked_robots_on(&self, map_id: &str) -> Vec<(String, RobotState)> {
        World::untracked_robots_on(self, map_id)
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
    use std::sync::atomic::Ordering;
    use std::time::{Duration, Instant};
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
        let other = OccupancyGrid::free(4, 4, 0.5, (0.0, 0.0)).unwrap();
        assert_eq!(w.map_built(&t3, Some(MapVersion::build("m".into(), t3.seq, other))), Ok(Installed::New));
        assert_eq!(held.version, t2.seq);
        assert_eq!(w.map_version("m"), Some(t3.seq));
    }

    #[test]
    fn the_same_grid_again_keeps_its_version_and_changes_nothing() {
        let w = World::new(Limits::default());
        let triggers = Arc::new(Mutex::new(Vec::new()));
        let seen = triggers.clone();
        w.attach_tracker(Arc::new(move |t| seen.lock().unwrap().push(t)));
        let t1 = w.map_arriving("m").unwrap();
        assert_eq!(w.map_built(&t1, Some(MapVersion::build("m".into(), t1.seq, grid()))), Ok(Installed::New));
        // Built again (a put crossing a fetch): the installed version stays, no trigger.
        let t2 = w.map_arriving("m").unwrap();
        assert_eq!(w.map_built(&t2, Some(MapVersion::build("m".into(), t2.seq, grid()))), Ok(Installed::Same));
        // Found equal before building.
        let t3 = w.map_arriving("m").unwrap();
        assert!(w.map_unchanged(&t3, &grid()));
        assert_eq!(w.map_version("m"), Some(t1.seq));
        assert_eq!(*triggers.lock().unwrap(), vec![Trigger::Map("m".into())]);
        // An older payload that arrived before the same one is still superseded by it.
        let other = OccupancyGrid::free(4, 4, 0.5, (0.0, 0.0)).unwrap();
        let t4 = w.map_arriving("m").unwrap();
        let t5 = w.map_arriving("m").unwrap();
        assert!(!w.map_unchanged(&t5, &other), "a different grid is built, not taken as the same");
        assert!(w.map_unchanged(&t5, &grid()));
        assert_eq!(w.map_built(&t4, Some(MapVersion::build("m".into(), t4.seq, other.clone()))), Err(Refused::Superseded));
        assert_eq!(w.map_version("m"), Some(t1.seq));
        // A different grid arrives, then the held one again; the different one is installed
        // first. The later payload is not the same as what is held any more: it is built
        // and becomes current, as the last put.
        let t6 = w.map_arriving("m").unwrap();
        let t7 = w.map_arriving("m").unwrap();
        assert_eq!(w.map_built(&t6, Some(MapVersion::build("m".into(), t6.seq, other.clone()))), Ok(Installed::New));
        assert!(!w.map_unchanged(&t7, &grid()));
        assert_eq!(w.map_built(&t7, Some(MapVersion::build("m".into(), t7.seq, grid()))), Ok(Installed::New));
        assert_eq!(*w.map("m").unwrap().grid, grid());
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
            backs_off_from: Vec::new(),
        }
    }

    #[test]
    fn only_the_answer_to_a_robot_s_newest_tracked_request_is_tracked() {
        let w = World::new(Limits::default());
        let ask = |robot: &str| {
            let ticket = w.number_request();
            w.ask_to_track(robot, ticket);
            ticket
        };
        // Asked twice (the client gave up on the first); the second is answered first.
        let first = ask("r");
        let second = ask("r");
        w.track_answer(tracked("r", "p2"), second).unwrap();
        assert_eq!(w.track_answer(tracked("r", "p1"), first), Err(Refused::Superseded));
        assert_eq!(w.tracked_plan("r").map(|p| p.plan_id.clone()), Some("p2".into()), "the late answer to the abandoned request is not watched");
        // Numbered in arrival order, noted out of order: the newest number stands.
        let (older, newer) = (w.number_request(), w.number_request());
        w.ask_to_track("r", newer);
        w.ask_to_track("r", older);
        assert_eq!(w.track_answer(tracked("r", "p-older"), older), Err(Refused::Superseded));
        w.track_answer(tracked("r", "p-newer"), newer).unwrap();
        // In order, each answer replaces the one before; another robot's tickets are its own.
        let third = ask("r");
        let other = ask("q");
        w.track_answer(tracked("r", "p3"), third).unwrap();
        w.track_answer(tracked("q", "q1"), other).unwrap();
        assert_eq!(w.tracked_plan("r").map(|p| p.plan_id.clone()), Some("p3".into()));
        assert_eq!(w.tracked_plan("q").map(|p| p.plan_id.clone()), Some("q1".into()));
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
        assert_eq!(w.tracked_plan("r").map(|p| p.plan_id.clone()), Some("p2".into()), "the plan the new session follows is kept");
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
