//! The tracker's decision core (NO-MOPP's second level in the service): watches every
//! tracked plan and turns world updates into the Replans pushed to robots.
//!
//! [`Tracker`] is synchronous and reads the world through [`WorldView`]: [`Tracker::handle`]
//! takes one [`Trigger`] (a robot state, an obstacle update, a map version, a new tracked
//! plan), runs [`crate::replan::decide`] for the robots the trigger concerns, and returns
//! the Replans to publish ([`Tracker::handle_each`] hands each one over as soon as it is
//! decided). Only the robots an update can affect are re-examined: an obstacle update
//! re-checks the robots on its map against everything, a robot state re-checks that robot
//! (and the robots that yield to it). The service runs it on a thread of its own.
//!
//! Per robot it keeps a [`watch::Watch`]: the current revision of the path, progress along
//! it, and a hold: after a `wait` it stays quiet until the wait is over unless the conflict
//! now needs a longer one; after a `stop` it re-examines on the robot's states (a contact
//! prediction while the blocker stands still, a full decision every [`STOP_REDECIDE_S`])
//! and pushes a `follow` (reason `resume`) once the way is clear. Updates of single movers
//! (an obstacle, another robot) are first checked against that mover alone: a robot with
//! nothing to do stays untouched unless that mover now threatens it, which keeps a busy
//! map's cost near one contact test per robot per update.
//!
//! **Fleets** ([`movers`]): every other tracked robot on the same map is a mover predicted
//! along its own plan from its last state. The robot with the greater id yields (detours or
//! waits) to the one with the smaller id, which ignores it while it drives, so two robots
//! never both swerve and the outcome does not depend on message order. A yielding robot
//! that holds still (waiting or stopped) is a standing disc to everyone.
//!
//! **Time** ([`clock`]): decisions are in world time; the injected [`Clock`] only measures
//! how late a Replan lands, so a test on a [`ManualClock`] is deterministic.
//!
//! # Layout
//! - [`view`]: [`WorldView`], [`TrackedPlan`], [`MapVersion`], [`Trigger`].
//! - [`clock`]: [`Clock`], [`SystemClock`], [`ManualClock`], per-robot world-clock rates.
//! - [`watch`]: the per-robot [`watch::Watch`] and its [`watch::Hold`].
//! - [`movers`]: what a robot must keep clear of, and fleet priority.
//! - [`reply`]: decision to Replan, and the watch after it.
pub mod clock;
pub mod coordinate;
pub mod movers;
pub mod reply;
pub mod view;
pub mod watch;

pub use clock::{Clock, ManualClock, StateClock, SystemClock};
pub use view::{MapVersion, TrackedPlan, Trigger, WorldView};


use crate::collision::Env;
use crate::geom::Pose;
use crate::patrol::PatrolTrack;
use crate::predict::{first_contact, project_onto_measured, Trajectory};
use crate::replan::window::WindowRepair;
use crate::replan::{decide, earliest_conflict, BroadPhase, Coordination, Decision, Mover, ReplanParams, Watched};
use crate::schedule::Schedule;
use crate::search::hybrid_astar::HybridAstar;
use crate::search::{Budget, Planner, Problem};
use movers::Focus;
use nomopp_proto::msg::{Replan, ReplanAction};
use reply::{draft_for, reason, settle, Draft};
use std::collections::HashMap;
use std::sync::Arc;
use watch::{Hold, Watch};

/// World seconds between re-decisions of a stopped robot (each one a sub-path search).
pub const STOP_RECHECK_S: f64 = 0.5;

/// Most world seconds a stop is kept without a full re-decision while what it was decided
/// against stands where it stood (see [`watch::StopCause`]).
pub const STOP_REDECIDE_S: f64 = 2.0;

/// How far (metres) the blocking mover or the stopped robot may have moved for a stop to be
/// kept without a full re-decision.
const STOP_STILL_M: f64 = 0.05;

/// Most world seconds a Replan is assumed to lag behind the state it answers.
const MAX_LAG_S: f64 = 2.0;

/// World seconds a robot's predicted sweep is trusted past its horizon: its next state
/// (10 Hz) brings a full examination long before the sweep runs out.
const SWEEP_SLACK_S: f64 = 1.0;

/// What a watched robot is doing, as the service's status reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activity {
    /// Following its path.
    Driving,
    /// Told to wait.
    Waiting,
    /// Told to stop.
    Stopped,
}

impl Activity {
    /// The name on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            Activity::Driving => "driving",
            Activity::Waiting => "waiting",
            Activity::Stopped => "stopped",
        }
    }
}

/// One watched robot as the tracker sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSummary {
    /// The robot.
    pub robot_id: String,
    /// The plan it follows.
    pub plan_id: String,
    /// The map.
    pub map_id: String,
    /// The current revision of its path.
    pub revision: u32,
    /// What it is doing.
    pub activity: Activity,
    /// Path length from its last known progress to the goal, metres.
    pub remaining_m: f64,
    /// Replans sent for this plan: follow, wait, stop.
    pub follows: u32,
    /// `wait` Replans sent.
    pub waits: u32,
    /// `stop` Replans sent.
    pub stops: u32,
    /// The stamp of the latest state of the robot the tracker has examined (its decision
    /// on that state, and any Replan from it, are out).
    pub examined_stamp: Option<f64>,
}

/// The watcher of tracked plans.
#[derive(Debug)]
pub struct Tracker {
    params: ReplanParams,
    repair: WindowRepair,
    clock: Arc<dyn Clock>,
    watches: HashMap<String, Watch>,
    clocks: HashMap<String, StateClock>,
    /// Per map, per obstacle: its track, to recognise patrolling movers ([`crate::patrol`]).
    /// Holds only obstacles the world holds (an entry goes when its obstacle does).
    patrols: HashMap<String, HashMap<String, PatrolTrack>>,
    /// Running mean of a full decision's service time, seconds.
    decide_wall_s: f64,
    /// Full decisions taken (a [`decide`] call each).
    decisions: u64,
    /// The fleet's schedule (coordination [`Coordination::Schedule`]).
    schedule: Schedule,
    /// Promotions of a robot above one whose way it could not leave in time.
    promotions: u64,
    /// Waiting cycles broken.
    cycles_broken: u64,
}

impl Tracker {
    /// A tracker with these decision parameters, timing itself on `clock`.
    pub fn new(params: ReplanParams, clock: Arc<dyn Clock>) -> Self {
        Tracker {
            params,
            repair: WindowRepair::default(),
            clock,
            watches: HashMap::new(),
            clocks: HashMap::new(),
            patrols: HashMap::new(),
            decide_wall_s: 0.005,
            decisions: 0,
            schedule: Schedule::default(),
            promotions: 0,
            cycles_broken: 0,
        }
    }

    /// The fleet's schedule as it stands.
    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    /// The schedule of map `map_id` as published on `{p}/schedule/{map_id}`: at most
    /// `max_knots` knots per robot.
    pub fn schedule_message(&self, map_id: &str, instance: &str, max_knots: usize) -> nomopp_proto::schedule::Schedule {
        use nomopp_proto::schedule as wire;
        let order = self.schedule.priority_order(map_id);
        let robots = order
            .iter()
            .enumerate()
            .filter_map(|(i, id)| {
                let w = self.watches.get(*id)?;
                let (traj, waits, scheduled) = self.schedule.itinerary(id)?;
                let itinerary = traj.knots().iter().take(max_knots).map(|&(t, x, y)| wire::Knot { x, y, t }).collect();
                let waits = waits.iter().map(|p| wire::PlannedWait { x: p.x, y: p.y, from_t: p.from_t, to_t: p.to_t, for_robot: p.for_robot.clone() }).collect();
                let state = match w.hold {
                    Hold::None => "driving",
                    Hold::Waiting(_) => "waiting",
                    Hold::Stopped(_) => "stopped",
                };
                Some(wire::ScheduledRobot {
                    robot_id: id.to_string(),
                    plan_id: w.plan_id.clone(),
                    revision: w.revision,
                    radius: w.robot.radius_m,
                    state: state.to_string(),
                    scheduled,
                    priority: i as u32 + 1,
                    itinerary,
                    waits,
                })
            })
            .collect();
        let stamp = self.watches.values().filter(|w| w.map_id == map_id).filter_map(|w| w.examined_stamp).fold(f64::NEG_INFINITY, f64::max);
        wire::Schedule {
            map_id: map_id.to_string(),
            instance: instance.to_string(),
            stamp: if stamp.is_finite() { stamp } else { 0.0 },
            coordination: match self.params.coordination {
                Coordination::Schedule => "schedule",
                Coordination::Reactive => "reactive",
            }
            .to_string(),
            robots,
        }
    }

    /// `(promotions, waiting cycles broken)` so far.
    pub fn coordination_counts(&self) -> (u64, u64) {
        (self.promotions, self.cycles_broken)
    }

    /// Full decisions taken so far (each a [`decide`] call: contact prediction against every
    /// mover, and the sub-path and wait searches where one is predicted).
    pub fn decisions(&self) -> u64 {
        self.decisions
    }

    /// The watch of a robot, if its plan is watched.
    pub fn watch(&self, robot_id: &str) -> Option<&Watch> {
        self.watches.get(robot_id)
    }

    /// Every watched robot, sorted by id.
    pub fn summaries(&self) -> Vec<RobotSummary> {
        let mut v: Vec<RobotSummary> = self
            .watches
            .iter()
            .map(|(id, w)| RobotSummary {
                robot_id: id.clone(),
                plan_id: w.plan_id.clone(),
                map_id: w.map_id.clone(),
                revision: w.revision,
                activity: match w.hold {
                    Hold::None => Activity::Driving,
                    Hold::Waiting(_) => Activity::Waiting,
                    Hold::Stopped(_) => Activity::Stopped,
                },
                remaining_m: w.arc.last().copied().unwrap_or(0.0) - w.arc.get(w.progress_index).copied().unwrap_or(0.0),
                follows: w.sent.0,
                waits: w.sent.1,
                stops: w.sent.2,
                examined_stamp: w.examined_stamp,
            })
            .collect();
        v.sort_by(|a, b| a.robot_id.cmp(&b.robot_id));
        v
    }

    /// World seconds from robot `id`'s last state to when a Replan decided now reaches it.
    fn lag_s(&self, id: &str) -> f64 {
        let Some(c) = self.clocks.get(id) else { return 0.0 };
        let rate = c.rate.unwrap_or(1.0).clamp(0.0, 1000.0);
        (rate * ((self.clock.now_s() - c.last_at_s).max(0.0) + self.decide_wall_s)).min(MAX_LAG_S)
    }

    /// Brings the watch of `robot_id` in line with the world's tracked plan (a new plan
    /// resets revision, progress and hold). Returns false when the robot has no tracked plan.
    fn sync_watch(&mut self, world: &dyn WorldView, robot_id: &str) -> bool {
        let Some(plan) = world.tracked_plan(robot_id) else {
            self.watches.remove(robot_id);
            self.clocks.remove(robot_id);
            self.schedule.remove(robot_id);
            return false;
        };
        if self.watches.get(robot_id).is_none_or(|w| w.plan_id != plan.plan_id) {
            let w = Watch::of(&plan);
            self.enter_schedule(robot_id, &w);
            self.watches.insert(robot_id.to_string(), w);
        }
        true
    }

    /// Handles one trigger that arrived just now; returns the Replans to publish, in order.
    pub fn handle(&mut self, world: &dyn WorldView, trigger: &Trigger) -> Vec<Replan> {
        let mut out = Vec::new();
        let now = self.clock.now_s();
        self.handle_each(world, trigger, now, &mut |r| out.push(r));
        out
    }

    /// Handles one trigger whose update arrived at service time `arrived_s`, passing each
    /// Replan to `publish` as soon as it is decided (a trigger that concerns several robots
    /// does not hold the first one's Replan back until the last is decided).
    pub fn handle_each(&mut self, world: &dyn WorldView, trigger: &Trigger, arrived_s: f64, publish: &mut dyn FnMut(Replan)) {
        if let Trigger::RobotState(id) = trigger {
            // Clocks are kept for tracked robots only (the map of them stays bounded).
            if let Some(st) = world.robot_state(id).filter(|_| world.tracked_plan(id).is_some()) {
                self.clocks.entry(id.clone()).and_modify(|c| c.observe(st.stamp, arrived_s)).or_insert_with(|| StateClock::new(st.stamp, arrived_s));
            }
        }
        match trigger {
            Trigger::Obstacle(map_id, oid) => self.observe_obstacle(world, map_id, oid),
            Trigger::Map(map_id) => self.forget_gone_obstacles(world, map_id),
            _ => {}
        }
        let map_changed = matches!(trigger, Trigger::Map(_));
        for (id, focus) in self.concerned(world, trigger) {
            if !self.sync_watch(world, &id) {
                continue;
            }
            if let Some(r) = self.examine(world, &id, map_changed, focus) {
                publish(r);
            }
        }
    }

    /// Which robots a trigger concerns, and whether only one mover changed for them.
    fn concerned<'t>(&self, world: &dyn WorldView, trigger: &'t Trigger) -> Vec<(String, Option<Focus<'t>>)> {
        let scheduled = self.params.coordination == Coordination::Schedule;
        match trigger {
            // On the schedule a robot's state re-times that robot only: the robots that give
            // way to it re-time against it at their own next state.
            Trigger::RobotState(id) if scheduled => vec![(id.clone(), None)],
            Trigger::Plan(id) if scheduled => {
                let mut v = vec![(id.clone(), None)];
                if let Some(plan) = world.tracked_plan(id) {
                    v.extend(world.tracked_robots_on(&plan.map_id).into_iter().filter(|r| r != id && self.schedule.gives_way(r, id)).map(|r| (r, None)));
                }
                v
            }
            Trigger::RobotState(id) | Trigger::Plan(id) => {
                // The robot itself, and the robots that yield to it.
                let mut v = vec![(id.clone(), None)];
                if let Some(plan) = world.tracked_plan(id) {
                    v.extend(
                        world
                            .tracked_robots_on(&plan.map_id)
                            .into_iter()
                            .filter(|r| movers::yields_to(r, id))
                            .map(|r| (r, Some(Focus::Robot(id.as_str())))),
                    );
                }
                v
            }
            Trigger::Obstacle(map_id, oid) => {
                // Before any lookup: robots this update cannot concern. A holding robot is
                // re-decided on its own states only; a clear one whose predicted sweep the
                // obstacle's motion stays apart from has nothing to check.
                let moved = world
                    .obstacle(map_id, oid)
                    .map(|o| self.obstacle_trajectory(map_id, oid, &o, o.stamp + 3.0 * self.params.horizon_s + SWEEP_SLACK_S));
                let unconcerned = |w: &Watch| {
                    w.examined
                        && (!w.is_clear_and_driving() || moved.as_ref().zip(w.sweep.as_ref()).is_some_and(|(m, sw)| !sw.may_meet(m)))
                };
                world
                    .tracked_robots_on(map_id)
                    .into_iter()
                    .filter(|r| !self.watches.get(r).is_some_and(unconcerned))
                    .map(|r| (r, Some(Focus::Obstacle(oid.as_str()))))
                    .collect()
            }
            Trigger::Map(map_id) => world.tracked_robots_on(map_id).into_iter().map(|r| (r, None)).collect(),
        }
    }

    /// Examines robot `id` after a change (of one mover, with `focus`): the Replan to send,
    /// if any.
    fn examine(&mut self, world: &dyn WorldView, id: &str, map_changed: bool, focus: Option<Focus<'_>>) -> Option<Replan> {
        let state = world.robot_state(id)?;
        let watch = self.watches.get(id)?.clone();
        if state.map_id != watch.map_id || state.plan_id.as_deref().is_some_and(|p| p != watch.plan_id) {
            return None; // the robot is not following this plan
        }
        let map = world.map(&watch.map_id)?;
        let allow_unknown = world.tracked_plan(id).is_some_and(|p| p.allow_unknown);
        let env = map.env_for(allow_unknown);
        let (_, progress, _) = project_onto_measured(&watch.path, &watch.arc, state.pose.x, state.pose.y, watch.progress_index);
        if let Some(w) = self.watches.get_mut(id) {
            w.progress_index = progress;
            w.examined_stamp = Some(state.stamp);
        }
        // A new map version: re-check the rest of the path on it, replan to the goal if blocked.
        if map_changed && map.version != watch.map_version {
            if let Some(w) = self.watches.get_mut(id) {
                w.map_version = map.version;
            }
            if env.first_blocked_segment(&watch.path[progress..], watch.robot.radius_m).is_some() {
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
            directions: watch.directions.as_deref().map(Vec::as_slice),
        };
        let scheduled = self.params.coordination == Coordination::Schedule;
        // Only one mover changed. If nothing was to be done before and that one predicts no
        // contact, nothing is to be done now. A robot that is waiting or stopped is not
        // re-decided on other movers' updates: its own next state (10 Hz) does that, which
        // bounds the cost of a busy map to one full decision per robot state.
        if let Some(f) = focus.filter(|_| watch.examined) {
            if !watch.is_clear_and_driving() {
                return None;
            }
            let one = self.movers_for(world, id, &watch.map_id, until, Some(f));
            earliest_conflict(&watched, &one, &self.params)?;
        }
        // On the schedule: the robot's itinerary against those it gives way to.
        let retimed = scheduled.then(|| self.retime(env, id, &watch, &state, watched.lag_s));
        if let Some(coordinate::Retimed::Aside { step, passing }) = &retimed {
            // Pass the one it meets head-on side by side: the new path, on the schedule.
            let conflict = crate::replan::Conflict {
                mover_id: passing.clone(),
                at: (state.pose.x, state.pose.y),
                time_to_collision_s: 0.0,
                distance_now_m: f64::INFINITY,
            };
            let mut why = reason("scheduled", Some(&conflict));
            why.at = None;
            why.time_to_collision_s = None;
            let d = Draft::spliced(why, step.from_index, step.rejoin_index, step.subpath.clone(), step.path.clone());
            if let Some(w) = self.watches.get_mut(id) {
                w.splice_path(step.path.clone(), step.from_index, step.rejoin_index, step.subpath.len());
            }
            let replan = self.issue(id, d);
            if let Some(w) = self.watches.get_mut(id) {
                w.hold = Hold::None;
                w.waiting_for = None;
                w.examined = true;
                w.clear = false;
            }
            return Some(replan);
        }
        let movers = match &retimed {
            Some(r) => {
                let mut m = self.obstacle_movers(world, &watch.map_id, until);
                m.extend(self.robots_off_schedule(world, id, &watch.map_id, matches!(r, coordinate::Retimed::Off)));
                m
            }
            None => {
                // Reactive: what the schedule shows of it is its path driven at its speed.
                let (s0, _, _) = project_onto_measured(&watch.path, &watch.arc, state.pose.x, state.pose.y, watch.progress_index);
                let v = if matches!(watch.hold, Hold::None) { state.speed.max(0.0) } else { 0.0 };
                let t = crate::predict::Trajectory::along_measured_until(&watch.path, &watch.arc, s0, state.stamp, v, watch.robot.radius_m, f64::INFINITY);
                self.schedule.set(id, t, Vec::new(), false, false);
                self.movers_for(world, id, &watch.map_id, until, None)
            }
        };
        let on_schedule_wait = watch.waiting_for.as_ref().is_some_and(|w| w.scheduled) && matches!(watch.hold, Hold::Waiting(_));
        if !on_schedule_wait && self.hold_stands(id, &watch, &watched, &movers) {
            return None;
        }
        let t_decide = self.clock.now_s();
        self.decisions += 1;
        let decision = decide(env, &watched, &movers, &self.params, &self.repair);
        let decide_s = (self.clock.now_s() - t_decide).max(0.0);
        self.decide_wall_s = 0.7 * self.decide_wall_s + 0.3 * decide_s;
        if let (Decision::Clear, Some(coordinate::Retimed::On { first_wait })) = (&decision, &retimed) {
            let wait = first_wait.clone();
            return self.follow_schedule(world, id, &watch, &state, &watched, wait, decide_s, progress);
        }
        let waiting_for = match &decision {
            Decision::Wait { conflict, .. } | Decision::Stop { conflict } if world.tracked_plan(&conflict.mover_id).is_some() => {
                Some(coordinate::WaitingFor { robot_id: conflict.mover_id.clone(), scheduled: false })
            }
            _ => None,
        };
        let draft = draft_for(&decision, watch.hold, &watch.path, progress, state.stamp, watched.lag_s);
        let replan = draft.map(|d| Replan { planning_time_s: Some(decide_s), ..self.issue(id, d) });
        let sweep = matches!(decision, Decision::Clear).then(|| BroadPhase::for_robot(&watched, &self.params, SWEEP_SLACK_S));
        if let Some(w) = self.watches.get_mut(id) {
            settle(w, &decision, &movers, state.stamp, watched.lag_s, (state.pose.x, state.pose.y));
            w.sweep = sweep;
            if !matches!(decision, Decision::Clear) || matches!(w.hold, Hold::None) {
                w.waiting_for = waiting_for;
            }
        }
        if scheduled && !matches!(watch.hold, Hold::None) {
            if let Some(cycle) = self.waiting_cycle(id) {
                self.break_cycle(&cycle);
            }
        }
        replan
    }

    /// On the schedule, with nothing else to do: hands the robot its first scheduled wait
    /// when it must start braking for it, lengthens or shortens a scheduled wait it stands
    /// in, and lets it go when its wait is no longer needed.
    #[allow(clippy::too_many_arguments)]
    fn follow_schedule(
        &mut self,
        world: &dyn WorldView,
        id: &str,
        watch: &Watch,
        state: &nomopp_proto::msg::RobotState,
        watched: &Watched<'_>,
        first_wait: Option<(crate::schedule::PlannedWait, Option<String>)>,
        decide_s: f64,
        progress: usize,
    ) -> Option<Replan> {
        let lands = state.stamp + watched.lag_s;
        let v = watched.speed_mps.max(0.0);
        let (s0, _, _) = project_onto_measured(&watch.path, &watch.arc, state.pose.x, state.pose.y, watch.progress_index);
        let stop_at = s0 + v * watched.lag_s + v * v / (2.0 * self.params.brake_decel_mps2.max(0.1));
        let on_schedule_wait = watch.waiting_for.as_ref().is_some_and(|w| w.scheduled);
        let mut draft = None;
        let mut hold = watch.hold;
        let mut waiting_for = watch.waiting_for.clone();
        match (first_wait, watch.hold) {
            (Some((w, who)), Hold::None) if w.s - stop_at <= (v * coordinate::STATE_PERIOD_S).max(0.05) => {
                let wait_s = (w.to_t - lands).max(0.1);
                let conflict = self.scheduled_conflict(world, state, &w, who.as_deref(), watch.robot.radius_m);
                draft = Some(Draft::on_the_same_path(ReplanAction::Wait, scheduled_reason(&conflict), &watch.path, progress, Some(wait_s)));
                hold = Hold::Waiting(lands + wait_s);
                waiting_for = who.map(|robot_id| coordinate::WaitingFor { robot_id, scheduled: true });
            }
            // Still braking for its wait: let it come to rest first.
            (_, Hold::Waiting(_)) if on_schedule_wait && state.speed.abs() > 0.05 => {}
            (Some((w, who)), Hold::Waiting(until)) if w.s - s0 <= 0.3 && (w.to_t - until).abs() > 0.25 && (on_schedule_wait || w.to_t > until) => {
                // Standing at its wait: the schedule moved its departure.
                let wait_s = (w.to_t - lands).max(0.1);
                let conflict = self.scheduled_conflict(world, state, &w, who.as_deref(), watch.robot.radius_m);
                draft = Some(Draft::on_the_same_path(ReplanAction::Wait, scheduled_reason(&conflict), &watch.path, progress, Some(wait_s)));
                hold = Hold::Waiting(lands + wait_s);
                waiting_for = who.map(|robot_id| coordinate::WaitingFor { robot_id, scheduled: true });
            }
            (None, Hold::Waiting(until)) if on_schedule_wait && until > lands + 0.25 => {
                // At rest, and its wait is no longer needed: go now.
                draft = Some(Draft::on_the_same_path(ReplanAction::Follow, reason("resume", None), &watch.path, progress, None));
                hold = Hold::None;
                waiting_for = None;
            }
            (_, Hold::Waiting(until)) if state.stamp >= until => {
                hold = Hold::None;
                waiting_for = None;
            }
            (_, Hold::Stopped(_)) => {
                // The way is clear of obstacles and the schedule lets it go: resume.
                draft = Some(Draft::on_the_same_path(ReplanAction::Follow, reason("resume", None), &watch.path, progress, None));
                hold = Hold::None;
                waiting_for = None;
            }
            _ => {}
        }
        let replan = draft.map(|d| Replan { planning_time_s: Some(decide_s), ..self.issue(id, d) });
        let sweep = matches!(hold, Hold::None).then(|| BroadPhase::for_robot(watched, &self.params, SWEEP_SLACK_S));
        if let Some(w) = self.watches.get_mut(id) {
            w.examined = true;
            w.stopped_by = None;
            w.hold = hold;
            w.clear = matches!(hold, Hold::None);
            w.sweep = sweep;
            w.waiting_for = waiting_for;
        }
        if !matches!(hold, Hold::None) {
            if let Some(cycle) = self.waiting_cycle(id) {
                self.break_cycle(&cycle);
            }
        }
        replan
    }

    /// Whether a robot's hold stands without a full decision: a stopped robot is re-decided
    /// at most every [`STOP_RECHECK_S`] of world time, and while what it stopped for stands
    /// still it keeps the stop on one contact prediction (for up to [`STOP_REDECIDE_S`]);
    /// mid-wait, the wait stands while standing still stays safe until it ends.
    fn hold_stands(&mut self, id: &str, watch: &Watch, watched: &Watched<'_>, movers: &[Mover]) -> bool {
        let stamp = watched.stamp;
        match watch.hold {
            Hold::Stopped(last) => {
                if stamp - last < STOP_RECHECK_S {
                    return true;
                }
                let Some(cause) = watch.stopped_by.as_ref().filter(|c| stamp - c.decided_at < STOP_REDECIDE_S) else {
                    return false;
                };
                let near = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1) <= STOP_STILL_M;
                let unchanged = near((watched.pose.x, watched.pose.y), cause.robot_at)
                    && earliest_conflict(watched, movers, &self.params).is_some_and(|(c, _, _)| {
                        c.mover_id == cause.mover_id
                            && movers.iter().find(|m| m.id == c.mover_id).is_some_and(|m| near(m.trajectory.position(stamp), cause.mover_at))
                    });
                if unchanged {
                    if let Some(w) = self.watches.get_mut(id) {
                        w.hold = Hold::Stopped(stamp);
                    }
                }
                unchanged
            }
            Hold::Waiting(t_end) if stamp < t_end => {
                let here = Trajectory::stationary(watched.pose.x, watched.pose.y, self.params.kept_radius(watch.robot.radius_m));
                movers.iter().all(|m| first_contact(&here, &m.trajectory, stamp, t_end).is_none())
            }
            _ => false,
        }
    }

    /// Replans the rest of the path from the robot's position to the goal on a changed map.
    fn replan_to_goal(&mut self, id: &str, watch: &Watch, env: &Env, pose: &Pose, progress: usize) -> Replan {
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
                    w.splice_path(path.clone(), from_index, rejoin, sol.path.len());
                    w.hold = Hold::None;
                }
                self.issue(id, Draft::spliced(reason("map_changed", None), from_index, rejoin, sol.path, path))
            }
            Err(_) => {
                if let Some(w) = self.watches.get_mut(id) {
                    w.hold = Hold::Stopped(f64::NEG_INFINITY);
                    w.stopped_by = None;
                }
                self.issue(id, Draft::on_the_same_path(ReplanAction::Stop, reason("blocked", None), &watch.path, from_index, None))
            }
        }
    }
}

/// The reason of a scheduled wait: `scheduled`, naming the robot waited for when known.
fn scheduled_reason(c: &crate::replan::Conflict) -> nomopp_proto::msg::ReplanReason {
    let mut r = reason("scheduled", Some(c));
    if c.mover_id.is_empty() {
        r.obstacle_id = None;
    }
    r
}

#[cfg(test)]
mod tests;
