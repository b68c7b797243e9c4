//! Local replanning in the service (NO-MOPP's second level): watches every tracked plan and
//! turns world updates into the Replan messages pushed on `{p}/robots/{id}/replan`.
//!
//! [`Tracker`] is synchronous: [`Tracker::handle`] takes one [`Trigger`] (a robot state, an
//! obstacle update, a map version, a new tracked plan), reads what it needs from the
//! [`World`], runs [`crate::replan::decide`] for the robots the trigger concerns, and returns
//! the Replans to publish ([`Tracker::handle_each`] hands each one over as soon as it is
//! decided). Only the robots an update can affect are re-examined: an obstacle
//! update re-checks the robots on its map against everything, a robot state re-checks that
//! robot (and the robots that yield to it). [`spawn`] runs it on a thread of its own fed by a
//! bounded channel, so the subscribers never wait for it.
//!
//! Per robot it keeps the current revision of the path (after splices), the revision
//! number, progress along the path, and a hold: after a `wait` it stays quiet until the wait
//! is over unless the conflict now needs a longer one; after a `stop` it re-examines on the
//! robot's states (a contact prediction while the blocker stands still, a full decision
//! every [`STOP_REDECIDE_S`]) and pushes a `follow` (reason `resume`) once the way is clear.
//! Updates of single movers (an obstacle, another robot) are first checked against that
//! mover alone: a robot with nothing to do stays untouched unless that mover now threatens
//! it, which keeps a busy map's cost near one contact test per robot per update.
//!
//! **Fleets.** Every other tracked robot on the same map is a mover predicted along its own
//! plan from its last state (not a straight-line extrapolation). Priority is by robot id:
//! the robot with the greater id yields (detours or waits) to the one with the smaller id,
//! which ignores it while it drives, so two robots never both swerve and the outcome does
//! not depend on message order. A yielding robot that holds still (waiting or stopped) is
//! a standing disc to everyone.
use super::world::{TrackedPlan, World};
use crate::geom::Pose;
use crate::patrol::{PatrolTrack, Sample};
use crate::predict::{cumulative_arc, project_onto_measured, Trajectory};
use crate::replan::window::WindowRepair;
use crate::replan::{decide, earliest_conflict, BroadPhase, Decision, Mover, ReplanParams, Watched};
use crate::search::hybrid_astar::HybridAstar;
use crate::search::{Budget, Planner, Problem, RobotModel};
use crate::sensing::Sensor;
use nomopp_proto::msg::{Point, Replan, ReplanAction, ReplanReason, RobotParams};
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

/// World seconds between re-decisions of a stopped robot (each one a sub-path search).
const STOP_RECHECK_S: f64 = 0.5;

/// Most world seconds a stop is kept without a full re-decision while what it was decided
/// against stands where it stood (see [`StopCause`]).
const STOP_REDECIDE_S: f64 = 2.0;

/// How far (metres) the blocking mover or the stopped robot may have moved for a stop to be
/// kept without a full re-decision.
const STOP_STILL_M: f64 = 0.05;

/// Most world seconds a Replan is assumed to lag behind the state it answers.
const MAX_LAG_S: f64 = 2.0;

/// World seconds a robot's predicted sweep is trusted past its horizon: its next state
/// (10 Hz) brings a full examination long before the sweep runs out.
const SWEEP_SLACK_S: f64 = 1.0;

/// Shortest wall interval over which the world clock's rate is measured.
const CLOCK_WINDOW: std::time::Duration = std::time::Duration::from_millis(100);

/// How fast one robot's world clock runs against the service's: from the stamps of its
/// states and the instants they arrived. A simulator running 20x faster than real time
/// reads 20; a real robot 1. The service's own latency (queueing plus the decision) is
/// wall time; times this rate it is the world time the robot drives on before a Replan
/// reaches it, which is how far ahead a repair must start.
#[derive(Debug, Clone, Copy)]
struct StateClock {
    anchor_stamp: f64,
    anchor_at: Instant,
    last_at: Instant,
    /// World seconds per wall second, once measured.
    rate: Option<f64>,
}

impl StateClock {
    fn new(stamp: f64, at: Instant) -> Self {
        StateClock { anchor_stamp: stamp, anchor_at: at, last_at: at, rate: None }
    }

    fn observe(&mut self, stamp: f64, at: Instant) {
        self.last_at = at;
        if stamp < self.anchor_stamp {
            *self = StateClock::new(stamp, at); // a new run of the world clock
            return;
        }
        let wall = at.saturating_duration_since(self.anchor_at);
        if wall >= CLOCK_WINDOW {
            let sample = (stamp - self.anchor_stamp) / wall.as_secs_f64();
            self.rate = Some(match self.rate {
                Some(r) => 0.5 * r + 0.5 * sample,
                None => sample,
            });
            self.anchor_stamp = stamp;
            self.anchor_at = at;
        }
    }
}

/// What woke the tracker.
#[derive(Debug, Clone, PartialEq)]
pub enum Trigger {
    /// A robot's state was stored.
    RobotState(String),
    /// An obstacle on a map was put or deleted: `(map_id, obstacle_id)`.
    Obstacle(String, String),
    /// A new version of a map was installed (or it was deleted).
    Map(String),
    /// A plan was tracked for this robot.
    Plan(String),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Hold {
    None,
    /// Waiting until this world time.
    Waiting(f64),
    /// Stopped until the way clears; last re-decided at this world time.
    Stopped(f64),
}

/// What a stop was decided against. While the same mover is still the first predicted
/// conflict and neither it nor the robot has moved, a full re-decision (a sub-path search
/// that failed, then the wait search) would repeat the same inputs and fail the same way:
/// the stop is kept on one contact prediction, and fully re-decided every
/// [`STOP_REDECIDE_S`] only (other movers may have left the way a detour needs).
#[derive(Debug, Clone)]
struct StopCause {
    mover_id: String,
    mover_at: (f64, f64),
    robot_at: (f64, f64),
    decided_at: f64,
}

#[derive(Debug, Clone)]
struct Watch {
    plan_id: String,
    map_id: String,
    map_version: u64,
    path: Arc<Vec<Pose>>,
    /// [`cumulative_arc`] of `path`, kept with it.
    arc: Arc<Vec<f64>>,
    revision: u32,
    robot: RobotModel,
    sensor: Sensor,
    cruise_speed_mps: f64,
    progress_index: usize,
    hold: Hold,
    /// The last examination found nothing to do (and no hold is on): an update of a single
    /// mover then only needs that mover checked.
    clear: bool,
    /// Whether any examination has run since the plan was tracked.
    examined: bool,
    /// What the last clear examination predicted of the robot, over the horizon and
    /// [`SWEEP_SLACK_S`] more: an obstacle's update it rules out needs no examination.
    sweep: Option<BroadPhase>,
    /// Set while stopped by a full decision: what it stopped for.
    stopped_by: Option<StopCause>,
}

impl Watch {
    /// Replaces the path (and its arc lengths with it).
    fn set_path(&mut self, path: Vec<Pose>) {
        self.arc = Arc::new(cumulative_arc(&path));
        self.path = Arc::new(path);
        self.sweep = None;
        self.stopped_by = None;
    }
}

/// What changed, when a single mover did.
#[derive(Debug, Clone, Copy)]
enum Focus<'a> {
    Obstacle(&'a str),
    Robot(&'a str),
}

fn robot_model(p: &RobotParams) -> (RobotModel, Sensor, f64) {
    (
        RobotModel { radius_m: p.radius_m(), min_turning_radius_m: p.min_turning_radius_m() },
        Sensor { range_m: p.sensor_range_m(), fov_deg: p.fov_deg() },
        p.speed_mps(),
    )
}

/// The watcher of tracked plans.
#[derive(Debug)]
pub struct Tracker {
    params: ReplanParams,
    repair: WindowRepair,
    watches: HashMap<String, Watch>,
    clocks: HashMap<String, StateClock>,
    /// Per map, per obstacle: its track, to recognise patrolling movers ([`crate::patrol`]).
    /// Holds only obstacles the world holds (an entry goes when its obstacle does).
    patrols: HashMap<String, HashMap<String, PatrolTrack>>,
    /// Running mean of a full decision's wall time, seconds.
    decide_wall_s: f64,
    /// Full decisions taken (a [`decide`] call each).
    decisions: u64,
}

impl Tracker {
    /// A tracker with these decision parameters.
    pub fn new(params: ReplanParams) -> Self {
        Tracker {
            params,
            repair: WindowRepair::default(),
            watches: HashMap::new(),
            clocks: HashMap::new(),
            patrols: HashMap::new(),
            decide_wall_s: 0.005,
            decisions: 0,
        }
    }

    /// World seconds from robot `id`'s last state to when a Replan decided now reaches it.
    fn lag_s(&self, id: &str) -> f64 {
        let Some(c) = self.clocks.get(id) else { return 0.0 };
        let rate = c.rate.unwrap_or(1.0).clamp(0.0, 1000.0);
        (rate * (c.last_at.elapsed().as_secs_f64() + self.decide_wall_s)).min(MAX_LAG_S)
    }

    /// Brings the watch of `robot_id` in line with the world's tracked plan (a new plan
    /// resets revision, progress and hold). Returns false when the robot has no tracked plan.
    fn sync_watch(&mut self, world: &World, robot_id: &str) -> bool {
        let Some(plan) = world.tracked_plan(robot_id) else {
            self.watches.remove(robot_id);
            self.clocks.remove(robot_id);
            return false;
        };
        let fresh = self.watches.get(robot_id).is_none_or(|w| w.plan_id != plan.plan_id);
        if fresh {
            self.watches.insert(robot_id.to_string(), Self::watch_for(&plan));
        }
        true
    }

    fn watch_for(plan: &TrackedPlan) -> Watch {
        let (robot, sensor, cruise) = robot_model(&plan.robot);
        Watch {
            plan_id: plan.plan_id.clone(),
            map_id: plan.map_id.clone(),
            map_version: plan.map_version,
            path: plan.path.clone(),
            arc: Arc::new(cumulative_arc(&plan.path)),
            revision: 0,
            robot,
            sensor,
            cruise_speed_mps: cruise,
            progress_index: 0,
            hold: Hold::None,
            clear: false,
            examined: false,
            sweep: None,
            stopped_by: None,
        }
    }

    /// Robots with a tracked plan on `map_id`, sorted by id.
    fn robots_on(&self, world: &World, map_id: &str) -> Vec<String> {
        world.tracked_robots_on(map_id)
    }

    /// Full decisions taken so far (each a [`decide`] call: contact prediction against every
    /// mover, and the sub-path and wait searches where one is predicted).
    pub fn decisions(&self) -> u64 {
        self.decisions
    }

    /// Handles one trigger that arrived just now; returns the Replans to publish, in order.
    pub fn handle(&mut self, world: &World, trigger: &Trigger) -> Vec<Replan> {
        let mut out = Vec::new();
        self.handle_each(world, trigger, Instant::now(), &mut |r| out.push(r));
        out
    }

    /// Handles one trigger whose update arrived at `arrived`, passing each Replan to `emit`
    /// as soon as it is decided (a trigger that concerns several robots does not hold the
    /// first one's Replan back until the last is decided).
    pub fn handle_each(&mut self, world: &World, trigger: &Trigger, arrived: Instant, emit: &mut dyn FnMut(Replan)) {
        if let Trigger::RobotState(id) = trigger {
            // Clocks are kept for tracked robots only (the map of them stays bounded).
            if let Some(st) = world.robot_state(id).filter(|_| world.tracked_plan(id).is_some()) {
                match self.clocks.get_mut(id) {
                    Some(c) => c.observe(st.stamp, arrived),
                    None => {
                        self.clocks.insert(id.clone(), StateClock::new(st.stamp, arrived));
                    }
                }
            }
        }
        match trigger {
            Trigger::Obstacle(map_id, oid) => self.observe_obstacle(world, map_id, oid),
            Trigger::Map(map_id) => {
                if let Some(tracks) = self.patrols.get_mut(map_id) {
                    tracks.retain(|oid, _| world.obstacle(map_id, oid).is_some());
                }
                self.patrols.retain(|_, tracks| !tracks.is_empty());
            }
            _ => {}
        }
        // Which robots to examine, and whether only one mover changed for them.
        let robots: Vec<(String, Option<Focus<'_>>)> = match trigger {
            Trigger::RobotState(id) | Trigger::Plan(id) => {
                // The robot itself, and the robots that yield to it (greater ids on its map).
                let mut v = vec![(id.clone(), None)];
                if let Some(plan) = world.tracked_plan(id) {
                    v.extend(
                        self.robots_on(world, &plan.map_id)
                            .into_iter()
                            .filter(|r| r > id)
                            .map(|r| (r, Some(Focus::Robot(id.as_str())))),
                    );
                }
                v
            }
            Trigger::Obstacle(map_id, oid) => {
                // Before any lookup: robots this update cannot concern. A holding robot is
                // re-decided on its own states only; a clear one whose predicted sweep the
                // obstacle's motion stays apart from has nothing to check.
                let moved = world.obstacle(map_id, oid).map(|o| self.obstacle_trajectory(map_id, oid, &o, o.stamp + 3.0 * self.params.horizon_s + SWEEP_SLACK_S));
                let unconcerned = |w: &Watch| {
                    w.examined
                        && (!(w.clear && matches!(w.hold, Hold::None))
                            || moved.as_ref().zip(w.sweep.as_ref()).is_some_and(|(m, sw)| !sw.may_meet(m)))
                };
                self.robots_on(world, map_id)
                    .into_iter()
                    .filter(|r| !self.watches.get(r).is_some_and(unconcerned))
                    .map(|r| (r, Some(Focus::Obstacle(oid.as_str()))))
                    .collect()
            }
            Trigger::Map(map_id) => self.robots_on(world, map_id).into_iter().map(|r| (r, None)).collect(),
        };
        let map_changed = matches!(trigger, Trigger::Map(_));
        for (id, focus) in robots {
            if !self.sync_watch(world, &id) {
                continue;
            }
            if let Some(r) = self.examine(world, &id, map_changed, focus) {
                emit(r);
            }
        }
    }

    /// Adds an obstacle's update to its track (or drops the track with the obstacle).
    fn observe_obstacle(&mut self, world: &World, map_id: &str, oid: &str) {
        let Some(o) = world.obstacle(map_id, oid) else {
            if let Some(tracks) = self.patrols.get_mut(map_id) {
                tracks.remove(oid);
                if tracks.is_empty() {
                    self.patrols.remove(map_id);
                }
            }
            return;
        };
        let sample = Sample { stamp: o.stamp, x: o.x, y: o.y, vx: o.vx, vy: o.vy };
        let tracks = self.patrols.entry(map_id.to_string()).or_default();
        match tracks.get_mut(oid) {
            Some(t) => t.observe(sample),
            None => {
                tracks.insert(oid.to_string(), PatrolTrack::new(sample));
            }
        }
    }

    /// An obstacle predicted until `until`: bouncing on its beat if its track shows it
    /// patrols one and the track is up to date, else the contract's straight line.
    fn obstacle_trajectory(&self, map_id: &str, oid: &str, o: &nomopp_proto::msg::Obstacle, until: f64) -> Trajectory {
        match self.patrols.get(map_id).and_then(|t| t.get(oid)) {
            Some(t) if self.params.predict_patrols && t.last_stamp() == o.stamp => t.trajectory(o.radius, until),
            _ => Trajectory::linear(o.x, o.y, o.vx, o.vy, o.stamp, o.radius),
        }
    }

    /// The movers robot `id` must keep clear of: obstacles on its map (patrolling ones
    /// predicted on their beat), and the tracked robots it yields to, predicted along their
    /// plans.
    fn movers_for(&self, world: &World, id: &str, map_id: &str, until: f64, focus: Option<Focus<'_>>) -> Vec<Mover> {
        let obstacles = match focus {
            Some(Focus::Obstacle(f)) => world.obstacle(map_id, f).map(|o| vec![(f.to_string(), o)]).unwrap_or_default(),
            Some(Focus::Robot(_)) => Vec::new(),
            None => world.obstacles(map_id),
        };
        let mut movers: Vec<Mover> = obstacles
            .into_iter()
            .map(|(oid, o)| Mover {
                trajectory: self.obstacle_trajectory(map_id, &oid, &o, until),
                id: oid,
                needs_sensing: true,
            })
            .collect();
        let others = match focus {
            Some(Focus::Obstacle(_)) => Vec::new(),
            Some(Focus::Robot(f)) => world.tracked_plan(f).into_iter().collect(),
            None => world.tracked_plans(),
        };
        for plan in others {
            let other = &plan.robot_id;
            if other.as_str() == id || plan.map_id != map_id {
                continue;
            }
            if other.as_str() > id {
                // A robot that yields to this one keeps out of its way and is not predicted
                // while it drives. One that holds still (waiting, or stopped for want of
                // anything better) stands where it is until told otherwise: an obstacle, or
                // the robot with priority drives into it (one following it down an aisle
                // did, in the fleet scenario).
                let stopped = self.watches.get(other).filter(|w| w.plan_id == plan.plan_id && !matches!(w.hold, Hold::None));
                if let (Some(w), Some(st)) = (stopped, world.robot_state(other)) {
                    movers.push(Mover {
                        id: other.clone(),
                        trajectory: Trajectory::stationary(st.pose.x, st.pose.y, w.robot.radius_m),
                        needs_sensing: false,
                    });
                }
                continue;
            }
            match focus {
                Some(Focus::Robot(f)) if f != other => continue,
                Some(Focus::Obstacle(_)) => continue,
                _ => {}
            }
            let Some(st) = world.robot_state(other) else { continue };
            // The other robot's current revision if we watch it, else the plan it was given.
            let fallback;
            let w = match self.watches.get(other).filter(|w| w.plan_id == plan.plan_id) {
                Some(w) => w,
                None => {
                    fallback = Self::watch_for(&plan);
                    &fallback
                }
            };
            let speed = match w.hold {
                Hold::None if st.speed > 0.05 => st.speed,
                Hold::None => w.cruise_speed_mps,
                _ => 0.0,
            };
            let (s0, _, _) = project_onto_measured(&w.path, &w.arc, st.pose.x, st.pose.y, w.progress_index);
            movers.push(Mover {
                id: other.clone(),
                trajectory: Trajectory::along_measured_until(&w.path, &w.arc, s0, st.stamp, speed, w.robot.radius_m, until),
                needs_sensing: false,
            });
        }
        movers
    }

    fn examine(&mut self, world: &World, id: &str, map_changed: bool, focus: Option<Focus<'_>>) -> Option<Replan> {
        let state = world.robot_state(id)?;
        let watch = self.watches.get(id)?.clone();
        if state.map_id != watch.map_id || state.plan_id.as_deref().is_some_and(|p| p != watch.plan_id) {
            return None; // the robot is not following this plan
        }
        let map = world.map(&watch.map_id)?;
        let plan_allow_unknown = world.tracked_plan(id).is_some_and(|p| p.allow_unknown);
        let env = map.env_for(plan_allow_unknown);
        let (_, progress, _) = project_onto_measured(&watch.path, &watch.arc, state.pose.x, state.pose.y, watch.progress_index);
        if let Some(w) = self.watches.get_mut(id) {
            w.progress_index = progress;
        }
        // A new map version: re-check the rest of the path on it, replan to the goal if blocked.
        if map_changed && map.version != watch.map_version {
            if let Some(w) = self.watches.get_mut(id) {
                w.map_version = map.version;
            }
            let rest = &watch.path[progress..];
            if env.first_blocked_segment(rest, watch.robot.radius_m).is_some() {
                return Some(self.replan_to_goal(id, &watch, env, &state.pose, progress));
            }
        }
        // Predictions look at most a wait plus a horizon ahead.
        let until = state.stamp + 2.0 * self.params.horizon_s;
        let watched = Watched {
            path: &watch.path,
            arc: &watch.arc,
            robot: watch.robot,
            sensor: watch.sensor,
            cruise_speed_mps: watch.cruise_speed_mps,
            pose: state.pose,
            speed_mps: if matches!(watch.hold, Hold::None) { state.speed } else { 0.0 },
            stamp: state.stamp,
            progress_index: progress,
            lag_s: self.lag_s(id),
        };
        // Only one mover changed. If nothing was to be done before and that one predicts no
        // contact, nothing is to be done now. A robot that is waiting or stopped is not
        // re-decided on other movers' updates: its own next state (10 Hz) does that, which
        // bounds the cost of a busy map to one full decision per robot state.
        if let Some(f) = focus.filter(|_| watch.examined) {
            if !(watch.clear && matches!(watch.hold, Hold::None)) {
                return None;
            }
            let one = self.movers_for(world, id, &watch.map_id, until, Some(f));
            if earliest_conflict(&watched, &one, &self.params).is_none() {
                return None;
            }
        }
        let movers = self.movers_for(world, id, &watch.map_id, until, None);
        // A stopped robot is re-decided at most every `STOP_RECHECK_S` of world time.
        if let Hold::Stopped(last) = watch.hold {
            if state.stamp - last < STOP_RECHECK_S {
                return None;
            }
            if let Some(cause) = watch.stopped_by.as_ref().filter(|c| state.stamp - c.decided_at < STOP_REDECIDE_S) {
                let near = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1) <= STOP_STILL_M;
                let unchanged = near((state.pose.x, state.pose.y), cause.robot_at)
                    && earliest_conflict(&watched, &movers, &self.params).is_some_and(|(c, _, _)| {
                        c.mover_id == cause.mover_id
                            && movers.iter().find(|m| m.id == c.mover_id).is_some_and(|m| near(m.trajectory.position(state.stamp), cause.mover_at))
                    });
                if unchanged {
                    if let Some(w) = self.watches.get_mut(id) {
                        w.hold = Hold::Stopped(state.stamp);
                    }
                    return None;
                }
            }
        }
        // Mid-wait, the wait stands while standing still stays safe until it ends (one
        // contact test per mover); only then, or when the wait is over, is it re-decided.
        if let Hold::Waiting(t_end) = watch.hold {
            if state.stamp < t_end {
                let here = Trajectory::stationary(state.pose.x, state.pose.y, self.params.kept_radius(watch.robot.radius_m));
                if movers.iter().all(|m| crate::predict::first_contact(&here, &m.trajectory, state.stamp, t_end).is_none()) {
                    return None;
                }
            }
        }
        let t_decide = Instant::now();
        self.decisions += 1;
        let decision = decide(env, &watched, &movers, &self.params, &self.repair);
        if tracing::enabled!(tracing::Level::TRACE) {
            let movers_now: Vec<String> = movers
                .iter()
                .map(|m| {
                    let p = m.trajectory.position(state.stamp);
                    format!("{}@({:.2},{:.2})", m.id, p.0, p.1)
                })
                .collect();
            tracing::trace!(
                robot = id, stamp = state.stamp, x = state.pose.x, y = state.pose.y, speed = state.speed,
                lag_s = watched.lag_s, hold = ?watch.hold, ?decision, movers = ?movers_now, "decision"
            );
        }
        let decide_s = t_decide.elapsed().as_secs_f64();
        self.decide_wall_s = 0.7 * self.decide_wall_s + 0.3 * decide_s;
        let replan = match (&decision, watch.hold) {
            (Decision::Clear, Hold::Stopped(_)) => {
                // The world changed and the way is clear again: resume the same path.
                Some(self.emit(id, ReplanAction::Follow, reason("resume", None), progress, progress, vec![watch.path[progress]], (*watch.path).clone(), None))
            }
            (Decision::Clear, _) => None,
            // Driving on is the lesser evil: a driving robot needs no message, a holding one
            // is told to go.
            (Decision::Proceed { .. }, Hold::None) => None,
            (Decision::Proceed { conflict }, _) => Some(self.emit(
                id,
                ReplanAction::Follow,
                reason("evade", Some(conflict)),
                progress,
                progress,
                vec![watch.path[progress]],
                (*watch.path).clone(),
                None,
            )),
            (Decision::Wait { wait_s, .. }, Hold::Waiting(until)) if state.stamp + watched.lag_s + wait_s <= until + 1e-6 => None,
            (Decision::Stop { .. }, Hold::Stopped(_)) => None,
            (Decision::Follow { conflict, from_index, rejoin_index, subpath, path }, _) => Some(self.emit(
                id,
                ReplanAction::Follow,
                reason("predicted_collision", Some(conflict)),
                *from_index,
                *rejoin_index,
                subpath.clone(),
                path.clone(),
                None,
            )),
            (Decision::Wait { conflict, wait_s }, _) => Some(self.emit(
                id,
                ReplanAction::Wait,
                reason("predicted_collision", Some(conflict)),
                progress,
                progress,
                vec![watch.path[progress]],
                (*watch.path).clone(),
                Some(*wait_s),
            )),
            (Decision::Stop { conflict }, _) => Some(self.emit(
                id,
                ReplanAction::Stop,
                reason("blocked", Some(conflict)),
                progress,
                progress,
                vec![watch.path[progress]],
                (*watch.path).clone(),
                None,
            )),
        };
        let replan = replan.map(|r| Replan { planning_time_s: Some(decide_s), ..r });
        if let Some(w) = self.watches.get_mut(id) {
            // A followed detour was checked clear of every mover.
            w.clear = matches!(decision, Decision::Clear | Decision::Follow { .. });
            w.examined = true;
            w.sweep = matches!(decision, Decision::Clear).then(|| BroadPhase::for_robot(&watched, &self.params, SWEEP_SLACK_S));
            w.stopped_by = None;
            match &decision {
                Decision::Clear if matches!(w.hold, Hold::Stopped(_)) => w.hold = Hold::None,
                Decision::Clear => {
                    if let Hold::Waiting(until) = w.hold {
                        if state.stamp >= until {
                            w.hold = Hold::None;
                        }
                    }
                }
                Decision::Wait { wait_s, .. } => w.hold = Hold::Waiting(state.stamp + watched.lag_s + wait_s),
                Decision::Stop { conflict } => {
                    w.hold = Hold::Stopped(state.stamp);
                    w.stopped_by = movers.iter().find(|m| m.id == conflict.mover_id).map(|m| StopCause {
                        mover_id: m.id.clone(),
                        mover_at: m.trajectory.position(state.stamp),
                        robot_at: (state.pose.x, state.pose.y),
                        decided_at: state.stamp,
                    });
                }
                Decision::Proceed { .. } => w.hold = Hold::None,
                Decision::Follow { path, .. } => {
                    w.set_path(path.clone());
                    w.hold = Hold::None;
                }
            }
        }
        replan
    }

    /// Replans the rest of the path from the robot's position to the goal on a changed map.
    fn replan_to_goal(&mut self, id: &str, watch: &Watch, env: &crate::collision::Env, pose: &Pose, progress: usize) -> Replan {
        let goal = *watch.path.last().unwrap_or(pose);
        let from_index = progress.min(watch.path.len().saturating_sub(1));
        let start = watch.path[from_index];
        let problem = Problem { start, goal, robot: watch.robot };
        match HybridAstar::default().plan(&problem, env, &Budget::with_time_limit(1.0)) {
            Ok(sol) => {
                let mut path: Vec<Pose> = watch.path[..from_index].to_vec();
                path.extend_from_slice(&sol.path);
                let rejoin = watch.path.len() - 1;
                if let Some(w) = self.watches.get_mut(id) {
                    w.set_path(path.clone());
                    w.hold = Hold::None;
                }
                self.emit(id, ReplanAction::Follow, reason("map_changed", None), from_index, rejoin, sol.path, path, None)
            }
            Err(_) => {
                if let Some(w) = self.watches.get_mut(id) {
                    w.hold = Hold::Stopped(f64::NEG_INFINITY);
                    w.stopped_by = None;
                }
                self.emit(id, ReplanAction::Stop, reason("blocked", None), from_index, from_index, vec![start], (*watch.path).clone(), None)
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn emit(
        &mut self,
        id: &str,
        action: ReplanAction,
        reason: ReplanReason,
        from_index: usize,
        rejoin_index: usize,
        subpath: Vec<Pose>,
        path: Vec<Pose>,
        wait_s: Option<f64>,
    ) -> Replan {
        let w = self.watches.get_mut(id);
        let (plan_id, revision) = match w {
            Some(w) => {
                w.revision += 1;
                (w.plan_id.clone(), w.revision)
            }
            None => (String::new(), 0),
        };
        Replan {
            robot_id: id.to_string(),
            plan_id,
            revision,
            action,
            reason,
            from_index: from_index as u32,
            rejoin_index: rejoin_index as u32,
            subpath,
            path,
            wait_s,
            planning_time_s: None,
        }
    }
}

fn reason(kind: &str, conflict: Option<&crate::replan::Conflict>) -> ReplanReason {
    ReplanReason {
        kind: kind.to_string(),
        obstacle_id: conflict.map(|c| c.mover_id.clone()),
        at: conflict.map(|c| Point { x: c.at.0, y: c.at.1 }),
        time_to_collision_s: conflict.map(|c| c.time_to_collision_s),
    }
}

/// The sending side of a running tracker: subscribers hand it triggers without waiting.
#[derive(Debug, Clone)]
pub struct TrackerHandle {
    tx: tokio::sync::mpsc::Sender<(Trigger, Instant)>,
}

impl TrackerHandle {
    /// Queues a trigger, stamped with the service clock for the latency figures. A full
    /// queue drops it with a warning: the next update of the same robot or map triggers the
    /// same examination, so nothing is lost for long.
    pub fn notify(&self, trigger: Trigger) {
        if let Err(e) = self.tx.try_send((trigger, Instant::now())) {
            tracing::warn!(error = %e, "tracker queue full, trigger dropped");
        }
    }
}

/// Latency figures of a tracker: from an update's arrival in the world to the end of its
/// examination, and, for updates that produced a Replan, to the Replan's publication.
#[derive(Debug, Default)]
pub struct TrackerStats {
    inner: std::sync::Mutex<StatsInner>,
}

#[derive(Debug, Default)]
struct StatsInner {
    examined_s: Vec<f32>,
    replanned_s: Vec<f32>,
    dropped: u64,
}

/// Most samples kept of each kind (the oldest are dropped beyond it).
const MAX_SAMPLES: usize = 1 << 20;

impl TrackerStats {
    fn record(&self, seconds: f64, replanned: bool) {
        let mut s = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let v = if replanned { &mut s.replanned_s } else { &mut s.examined_s };
        if v.len() >= MAX_SAMPLES {
            v.clear();
        }
        v.push(seconds as f32);
    }

    /// `(examined, replanned)` latencies in seconds recorded so far, and clears them.
    pub fn take(&self) -> (Vec<f32>, Vec<f32>) {
        let mut s = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        (std::mem::take(&mut s.examined_s), std::mem::take(&mut s.replanned_s))
    }

    /// Triggers coalesced with an identical one already queued.
    pub fn coalesced(&self) -> u64 {
        self.inner.lock().unwrap_or_else(|p| p.into_inner()).dropped
    }
}

/// Runs a [`Tracker`] on a thread of its own. Each Replan it produces is passed to
/// `publish` (which puts it on zenoh). The thread ends when every [`TrackerHandle`] is dropped.
///
/// # Errors
/// The OS refused to start the thread.
pub fn spawn(
    world: Arc<World>,
    params: ReplanParams,
    queue: usize,
    stats: Arc<TrackerStats>,
    mut publish: impl FnMut(Replan) + Send + 'static,
) -> std::io::Result<(TrackerHandle, std::thread::JoinHandle<()>)> {
    let (tx, mut rx) = tokio::sync::mpsc::channel::<(Trigger, Instant)>(queue.max(1));
    let thread = std::thread::Builder::new()
        .name("nomopp-tracker".into())
        .spawn(move || {
            let mut tracker = Tracker::new(params);
            while let Some(first) = rx.blocking_recv() {
                // Coalesce a burst: identical triggers queued behind each other are handled once.
                let mut batch = vec![first];
                while let Ok(t) = rx.try_recv() {
                    if batch.iter().any(|(b, _)| *b == t.0) {
                        stats.inner.lock().unwrap_or_else(|p| p.into_inner()).dropped += 1;
                    } else {
                        batch.push(t);
                    }
                }
                for (t, arrived) in &batch {
                    let t_examine = Instant::now();
                    let mut replans = 0usize;
                    // Each Replan is published the moment it is decided; its latency is
                    // taken then.
                    let mut emit = |r: Replan| {
                        tracing::info!(robot_id = %r.robot_id, revision = r.revision, action = ?r.action, kind = %r.reason.kind, "replan");
                        publish(r);
                        stats.record(arrived.elapsed().as_secs_f64(), true);
                        replans += 1;
                    };
                    if std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| tracker.handle_each(&world, t, *arrived, &mut emit))).is_err() {
                        tracing::error!(?t, "tracker panicked on a trigger; state reset");
                        tracker = Tracker::new(params);
                    }
                    let took = t_examine.elapsed();
                    if took.as_secs_f64() > 0.002 {
                        tracing::debug!(trigger = ?t, took_ms = took.as_secs_f64() * 1e3, replans, "slow examination");
                    }
                    if replans == 0 {
                        stats.record(arrived.elapsed().as_secs_f64(), false);
                    }
                }
            }
        })?;
    Ok((TrackerHandle { tx }, thread))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::OccupancyGrid;
    use crate::service::world::MapVersion;
    use nomopp_proto::msg::{Obstacle, PlannerKind, RobotState};
    use nomopp_proto::validate::Limits;
    use std::time::Instant;

    /// Tracks `path` as plan `plan_id` of `robot_id` on the current version of `map_id`.
    fn track(world: &World, robot_id: &str, plan_id: &str, map_id: &str, path: &[Pose]) {
        world
            .track(TrackedPlan {
                plan_id: plan_id.into(),
                robot_id: robot_id.into(),
                map_id: map_id.into(),
                map_version: world.map_version(map_id).unwrap(),
                planner: PlannerKind::HybridAstar,
                path: Arc::new(path.to_vec()),
                robot: RobotParams::default(),
                allow_unknown: false,
                stamp: None,
                created: Instant::now(),
            })
            .unwrap();
    }

    fn world_with_robot(path: &[Pose]) -> World {
        let world = World::new(Limits::default());
        let grid = OccupancyGrid::free(300, 120, 0.1, (0.0, 0.0)).unwrap();
        let t = world.map_arriving("floor").unwrap();
        world.map_built(&t, Some(MapVersion::build("floor".into(), t.seq, grid))).unwrap();
        track(&world, "r1", "p1", "floor", path);
        world
    }

    fn state(x: f64, stamp: f64) -> RobotState {
        RobotState { map_id: "floor".into(), pose: Pose::new(x, 6.0, 0.0), speed: 1.0, stamp, plan_id: Some("p1".into()) }
    }

    fn straight() -> Vec<Pose> {
        (0..=250).map(|i| Pose::new(2.0 + i as f64 * 0.1, 6.0, 0.0)).collect()
    }

    #[test]
    fn nothing_is_pushed_while_nothing_threatens() {
        let path = straight();
        let world = world_with_robot(&path);
        let mut t = Tracker::new(ReplanParams::default());
        world.put_robot_state("r1", state(2.0, 0.0)).unwrap();
        assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
        let far = Obstacle { x: 10.0, y: 10.0, radius: 0.3, vx: 1.0, vy: 0.0, stamp: 0.0 };
        world.put_obstacle("floor", "o1", far).unwrap();
        assert!(t.handle(&world, &Trigger::Obstacle("floor".into(), "o1".into())).is_empty());
    }

    /// A guard patrolling y in [4.8, 7.2] on x = 12 at 0.4 m/s, across the path; at t = 0 it
    /// is at y = 7.1 heading away from the path, about to turn back.
    fn guard(t: f64) -> Obstacle {
        let u = (t + 5.75).rem_euclid(12.0);
        let (y, vy) = if u < 6.0 { (4.8 + 0.4 * u, 0.4) } else { (7.2 - 0.4 * (u - 6.0), -0.4) };
        Obstacle { x: 12.0, y, radius: 0.3, vx: 0.0, vy, stamp: t }
    }

    /// The robot's replies after watching the guard for 20 s and then reporting at x = 2.
    fn decide_against_the_guard(params: ReplanParams) -> Vec<Replan> {
        let path = straight();
        let world = world_with_robot(&path);
        let mut t = Tracker::new(params);
        for k in -200..=0 {
            world.put_obstacle("floor", "guard", guard(k as f64 * 0.1)).unwrap();
            assert!(t.handle(&world, &Trigger::Obstacle("floor".into(), "guard".into())).is_empty());
        }
        world.put_robot_state("r1", state(2.0, 0.0)).unwrap();
        t.handle(&world, &Trigger::RobotState("r1".into()))
    }

    #[test]
    fn a_patrolling_guard_is_expected_back() {
        // On its straight line the guard is leaving the path: nothing to do.
        let linear = decide_against_the_guard(ReplanParams { predict_patrols: false, ..ReplanParams::default() });
        assert!(linear.is_empty(), "{linear:?}");
        // It turns back and crosses the path again about when the robot gets there (x = 12
        // at t = 10, the guard at y = 6 at t = 9.25).
        let out = decide_against_the_guard(ReplanParams::default());
        assert_eq!(out.len(), 1, "{out:?}");
        let r = &out[0];
        assert_eq!(r.reason.obstacle_id.as_deref(), Some("guard"));
        // Judged against the guard's true motion, stepped every 10 ms: the robot driving the
        // pushed path at 1 m/s (after standing for the wait, if it is one) keeps clear.
        let wait = if r.action == ReplanAction::Wait { r.wait_s.unwrap_or(0.0) } else { 0.0 };
        assert!(r.action != ReplanAction::Stop);
        let total = crate::geom::path_length(&r.path);
        let mut closest = f64::INFINITY;
        for k in 0..2000 {
            let t = k as f64 * 0.01;
            let (x, y, _) = crate::predict::point_at_arc_length(&r.path, (t - wait).clamp(0.0, total));
            let g = guard(t);
            closest = closest.min((x - g.x).hypot(y - g.y) - 0.3 - g.radius);
        }
        assert!(closest > 0.0, "the robot meets the guard: {closest:.3} m ({:?})", r.action);
    }

    #[test]
    fn a_box_dropped_on_the_path_is_one_follow_then_quiet() {
        let path = straight();
        let world = world_with_robot(&path);
        let mut t = Tracker::new(ReplanParams::default());
        world.put_robot_state("r1", state(2.0, 0.0)).unwrap();
        world.put_obstacle("floor", "box", Obstacle { x: 9.0, y: 6.0, radius: 0.5, vx: 0.0, vy: 0.0, stamp: 0.0 }).unwrap();
        let out = t.handle(&world, &Trigger::Obstacle("floor".into(), "box".into()));
        assert_eq!(out.len(), 1);
        let r = &out[0];
        assert_eq!((r.robot_id.as_str(), r.plan_id.as_str(), r.revision), ("r1", "p1", 1));
        assert_eq!(r.action, ReplanAction::Follow);
        assert_eq!(r.reason.kind, "predicted_collision");
        assert_eq!(r.reason.obstacle_id.as_deref(), Some("box"));
        // The splice is consistent with the previous revision's path.
        let (f, j) = (r.from_index as usize, r.rejoin_index as usize);
        let mut spliced = path[..f].to_vec();
        spliced.extend_from_slice(&r.subpath);
        spliced.extend_from_slice(&path[j + 1..]);
        assert_eq!(spliced, r.path);
        // The next state on the new path brings nothing new.
        world.put_robot_state("r1", state(2.1, 0.1)).unwrap();
        assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
    }

    #[test]
    fn two_robots_crossing_resolve_by_priority() {
        let path = straight();
        let world = world_with_robot(&path);
        // r2 drives down across r1's path at x = 8, both reaching (8, 6) at t = 6.
        let down: Vec<Pose> = (0..=110).map(|i| Pose::new(8.0, 12.0 - i as f64 * 0.1, -std::f64::consts::FRAC_PI_2)).collect();
        track(&world, "r2", "p2", "floor", &down);
        world.put_robot_state("r1", state(2.0, 0.0)).unwrap();
        world
            .put_robot_state(
                "r2",
                RobotState { map_id: "floor".into(), pose: down[0], speed: 1.0, stamp: 0.0, plan_id: Some("p2".into()) },
            )
            .unwrap();
        let mut t = Tracker::new(ReplanParams::default());
        // Message order must not matter: r2's state first, then r1's.
        let mut out = t.handle(&world, &Trigger::RobotState("r2".into()));
        out.extend(t.handle(&world, &Trigger::RobotState("r1".into())));
        // r1 has priority (smaller id): only r2 yields.
        assert!(out.iter().all(|r| r.robot_id == "r2"), "{out:?}");
        assert_eq!(out.len(), 1, "{out:?}");
        assert!(matches!(out[0].action, ReplanAction::Follow | ReplanAction::Wait));
        assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("r1"));
    }

    #[test]
    fn a_robot_that_yields_is_avoided_once_it_has_stopped_in_the_way() {
        let path = straight();
        let world = world_with_robot(&path);
        // r2 (yields to r1) stands on r1's path at x = 8, across it.
        let down: Vec<Pose> = (0..=110).map(|i| Pose::new(8.0, 12.0 - i as f64 * 0.1, -std::f64::consts::FRAC_PI_2)).collect();
        track(&world, "r2", "p2", "floor", &down);
        let r2_state = RobotState { map_id: "floor".into(), pose: down[60], speed: 0.0, stamp: 0.0, plan_id: Some("p2".into()) };
        world.put_robot_state("r2", r2_state).unwrap();
        world.put_robot_state("r1", state(2.0, 0.0)).unwrap();
        let mut t = Tracker::new(ReplanParams::default());
        assert!(t.sync_watch(&world, "r2"));
        // While r2 may drive on, r1 has priority and ignores it (r2 itself is told to yield).
        let first = t.handle(&world, &Trigger::RobotState("r1".into()));
        assert!(first.iter().all(|r| r.robot_id == "r2"), "{first:?}");
        // r2 has stopped where it stands: r1 must not drive into it.
        if let Some(w) = t.watches.get_mut("r2") {
            w.hold = Hold::Stopped(0.0);
        }
        world.put_robot_state("r1", state(2.1, 0.1)).unwrap();
        let out: Vec<Replan> = t.handle(&world, &Trigger::RobotState("r1".into())).into_iter().filter(|r| r.robot_id == "r1").collect();
        assert_eq!(out.len(), 1, "{out:?}");
        assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("r2"));
        // Whatever r1 is told keeps it off r2's disc: judged by stepping the new path.
        let r = &out[0];
        if r.action == ReplanAction::Follow {
            let gap = r.path.iter().map(|p| (p.x - down[60].x).hypot(p.y - down[60].y)).fold(f64::INFINITY, f64::min);
            assert!(gap > 0.6, "the detour passes {gap} m from the stopped robot's centre");
        }
    }

    /// A corridor 1.2 m wide (y 1.4 to 2.6 m, 30 m long) with `r1` tracked along its middle.
    fn corridor_with_robot() -> (World, Vec<Pose>) {
        let world = World::new(Limits::default());
        let mut grid = OccupancyGrid::free(300, 40, 0.1, (0.0, 0.0)).unwrap();
        for cx in 0..300 {
            for cy in (0..40).filter(|cy| !(14..26).contains(cy)) {
                grid.set(cx, cy, 100);
            }
        }
        let tk = world.map_arriving("corridor").unwrap();
        world.map_built(&tk, Some(MapVersion::build("corridor".into(), tk.seq, grid))).unwrap();
        let path: Vec<Pose> = (0..=250).map(|i| Pose::new(2.0 + i as f64 * 0.1, 2.0, 0.0)).collect();
        track(&world, "r1", "p1", "corridor", &path);
        (world, path)
    }

    #[test]
    fn a_stopped_robot_resumes_when_the_way_clears() {
        // A box in the corridor leaves no detour and nothing to wait for.
        let (world, path) = corridor_with_robot();
        let st = |stamp: f64| RobotState { map_id: "corridor".into(), pose: path[0], speed: 1.0, stamp, plan_id: None };
        world.put_robot_state("r1", st(0.0)).unwrap();
        world.put_obstacle("corridor", "box", Obstacle { x: 10.0, y: 2.0, radius: 0.4, vx: 0.0, vy: 0.0, stamp: 0.0 }).unwrap();
        let mut t = Tracker::new(ReplanParams::default());
        let out = t.handle(&world, &Trigger::Obstacle("corridor".into(), "box".into()));
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].action, ReplanAction::Stop);
        // Still blocked: quiet.
        world.put_robot_state("r1", st(0.1)).unwrap();
        assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
        // The box is taken away: resume at the robot's next state once STOP_RECHECK_S has
        // passed (a stopped robot is re-decided on its own states, not on every update).
        world.remove_obstacle("corridor", "box");
        assert!(t.handle(&world, &Trigger::Obstacle("corridor".into(), "box".into())).is_empty());
        world.put_robot_state("r1", st(0.6)).unwrap();
        let out = t.handle(&world, &Trigger::RobotState("r1".into()));
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].action, ReplanAction::Follow);
        assert_eq!(out[0].reason.kind, "resume");
        assert_eq!(out[0].revision, 2);
    }

    #[test]
    fn a_stop_against_a_blocker_that_stands_still_is_not_searched_again_and_again() {
        let (world, path) = corridor_with_robot();
        let st = |stamp: f64| RobotState { map_id: "corridor".into(), pose: path[0], speed: 0.0, stamp, plan_id: None };
        let boxed = |x: f64, stamp: f64| Obstacle { x, y: 2.0, radius: 0.4, vx: 0.0, vy: 0.0, stamp };
        world.put_robot_state("r1", st(0.0)).unwrap();
        world.put_obstacle("corridor", "box", boxed(10.0, 0.0)).unwrap();
        let mut t = Tracker::new(ReplanParams::default());
        let out = t.handle(&world, &Trigger::RobotState("r1".into()));
        assert_eq!(out.iter().map(|r| r.action).collect::<Vec<_>>(), [ReplanAction::Stop]);
        let after_stop = t.decisions();
        // The robot reports at 10 Hz, the box has not moved: the stop is kept without a
        // full decision until STOP_REDECIDE_S has passed, then decided again (still a stop,
        // so nothing is published).
        for k in 1..20 {
            world.put_robot_state("r1", st(k as f64 * 0.1)).unwrap();
            assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
        }
        assert_eq!(t.decisions(), after_stop, "a stop was searched again with nothing changed");
        world.put_robot_state("r1", st(2.05)).unwrap();
        assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
        assert_eq!(t.decisions(), after_stop + 1, "no full re-decision after STOP_REDECIDE_S");
        // The box is pushed 20 cm along the corridor (still in the way): decided again at
        // the next re-check.
        world.put_obstacle("corridor", "box", boxed(10.2, 2.1)).unwrap();
        world.put_robot_state("r1", st(2.6)).unwrap();
        assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
        assert_eq!(t.decisions(), after_stop + 2, "a blocker that moved did not bring a re-decision");
    }
}
