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
//! that holds still (waiting or stopped) is a standing disc to everyone, and so is any robot
//! that has stood still for [`movers::STANDING_GRACE_S`] though free to drive (one waiting
//! for a plan of its own): robots are predicted by what they do, not by what they were
//! told; a robot just told to hold is looked at at once by the robots it yields to
//! ([`Tracker::look_at_new_hold`]). A yielding robot re-planned away from one it yields to,
//! which stood touching its start ([`TrackedPlan::backs_off_from`]), is predicted along that
//! plan by the one it backs away from while the two are near: two robots jammed nose to nose
//! or side by side then part with the one that has priority held until the other is out of
//! its way.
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
//! - `summary`: [`RobotSummary`], [`Activity`], the published schedule and the counters.
//! - `examine`: one robot's examination after a change, down to the Replan to send.
pub mod clock;
pub mod coordinate;
pub mod movers;
pub mod reply;
pub mod view;
pub mod watch;
mod examine;
mod summary;

pub use clock::{Clock, ManualClock, StateClock, SystemClock};
pub use summary::{Activity, RobotSummary};
pub use view::{MapVersion, TrackedPlan, Trigger, WorldView};

use crate::patrol::PatrolTrack;
use crate::replan::window::WindowRepair;
use crate::replan::{Coordination, ReplanParams};
use crate::schedule::Schedule;
use movers::Focus;
use nomopp_proto::msg::Replan;
use std::collections::HashMap;
use std::sync::Arc;
use watch::{Hold, Watch};
#[cfg(test)]
use {crate::geom::Pose, nomopp_proto::msg::ReplanAction};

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
    /// Full decisions taken (a [`crate::replan::decide`] call each).
    decisions: u64,
    /// The fleet's schedule (coordination [`Coordination::Schedule`]).
    schedule: Schedule,
    /// Promotions of a robot above one whose way it could not leave in time.
    promotions: u64,
    /// Waiting cycles broken.
    cycles_broken: u64,
    /// Looks of a yielding robot at another's state ruled out by [`Tracker::rules_out`].
    looks_ruled_out: u64,
    /// States of clear robots that kept their last full decision ([`examine::clear_stands`]).
    clear_kept: u64,
    /// Looks of a robot at a robot yielding to it that was just told to hold
    /// ([`Tracker::look_at_new_hold`]).
    new_holds_looked_at: u64,
    /// Each driving robot's predicted trajectory, made once per state and shared by every
    /// robot that yields to it ([`movers::Predicted`]).
    predicted: std::cell::RefCell<HashMap<String, movers::Predicted>>,
    /// Per tracked robot standing still: the stamp of the first state of its standstill
    /// ([`Tracker::stands_still`]).
    standing_since: HashMap<String, f64>,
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
            looks_ruled_out: 0,
            clear_kept: 0,
            new_holds_looked_at: 0,
            predicted: std::cell::RefCell::new(HashMap::new()),
            standing_since: HashMap::new(),
        }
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
            self.predicted.get_mut().remove(robot_id);
            self.standing_since.remove(robot_id);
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
                self.observe_standing(id, &st);
            }
        }
        match trigger {
            Trigger::Obstacle(map_id, oid) => self.observe_obstacle(world, map_id, oid),
            Trigger::Map(map_id) => self.forget_gone_obstacles(world, map_id),
            _ => {}
        }
        let map_changed = matches!(trigger, Trigger::Map(_));
        let mut newly_held = Vec::new();
        for (id, focus) in self.concerned(world, trigger) {
            // Decided here, not in `concerned`: the state's own robot is examined first,
            // and a Replan it gets changes what the others must keep clear of.
            if let (Trigger::RobotState(_), Some(Focus::Robot(other))) = (trigger, focus) {
                if self.rules_out(world, &id, other) {
                    self.looks_ruled_out += 1;
                    continue;
                }
            }
            if !self.sync_watch(world, &id) {
                continue;
            }
            let was_free = self.watches.get(&id).is_some_and(|w| matches!(w.hold, Hold::None));
            if let Some(r) = self.examine(world, &id, map_changed, focus) {
                if was_free && self.watches.get(&id).is_some_and(|w| !matches!(w.hold, Hold::None)) {
                    newly_held.push(id.clone());
                }
                publish(r);
            }
        }
        for id in newly_held {
            self.look_at_new_hold(world, &id, publish);
        }
    }

    /// Robot `id` was just told to wait or stop: to the robots it yields to it is now a disc
    /// braking to rest where it is, no longer a robot keeping out of their way. Each of them
    /// whose last clear sweep that disc can reach looks at it now, not at its own next state:
    /// with the tracker behind (40 robots at 20 times real time), that state came up to a
    /// second of world time later, and a robot with priority drove into one that had stopped
    /// ahead of it (`fleet-large`). Reactive coordination only: on the schedule a hold is
    /// taken up at the next re-timing.
    fn look_at_new_hold(&mut self, world: &dyn WorldView, id: &str, publish: &mut dyn FnMut(Replan)) {
        if self.params.coordination == Coordination::Schedule {
            return;
        }
        let (Some(plan), Some(held)) = (world.tracked_plan(id), self.predicted_now(world, id)) else { return };
        for other in world.tracked_robots_on(&plan.map_id) {
            if other == id || !movers::yields_to(id, &other) {
                continue;
            }
            // Holding, or out of reach (one never examined is looked at, as on any update).
            if self.watches.get(&other).is_none_or(|w| w.needs_no_look(|sweep| !sweep.may_meet(&held))) {
                continue;
            }
            if !self.sync_watch(world, &other) {
                continue;
            }
            self.new_holds_looked_at += 1;
            if let Some(r) = self.examine(world, &other, false, Some(Focus::Robot(id))) {
                publish(r);
            }
        }
    }

    /// Whether robot `id`, which yields to robot `other`, needs no look at `other`'s new
    /// state: it holds (its own states re-decide it), or its last clear sweep stays apart
    /// from where `other` is now predicted to go. Ruled out this way, a robot's state costs
    /// one prediction and a box test per yielding robot instead of a contact search each
    /// (with 40 robots, 39 of them for the first robot's every state).
    fn rules_out(&self, world: &dyn WorldView, id: &str, other: &str) -> bool {
        if !movers::yields_to(id, other) {
            return false; // it backs away from `other`: always checked
        }
        self.watches
            .get(id)
            .is_some_and(|w| w.needs_no_look(|sweep| self.predicted_now(world, other).is_some_and(|t| !sweep.may_meet(&t))))
    }

    /// Robot `id` as the robots that yield to it predict it from its last state, if it is
    /// watched on the plan it follows ([`Tracker::movers_for`]).
    fn predicted_now(&self, world: &dyn WorldView, id: &str) -> Option<crate::predict::Trajectory> {
        let st = world.robot_state(id)?;
        let w = self.watches.get(id).filter(|w| st.plan_id.as_deref().is_none_or(|p| p == w.plan_id))?;
        if self.is_silent(id) {
            return None;
        }
        Some(self.predicted(id, w, &st, st.stamp + 2.0 * self.params.horizon_s))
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
                // The robot itself, the robots that yield to it, and the ones it backs away
                // from (they predict it while it is near).
                let mut v = vec![(id.clone(), None)];
                if let Some(plan) = world.tracked_plan(id) {
                    v.extend(
                        world
                            .tracked_robots_on(&plan.map_id)
                            .into_iter()
                            .filter(|r| movers::yields_to(r, id) || plan.backs_off_from.contains(r))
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
                let unconcerned = |w: &Watch| w.needs_no_look(|sweep| moved.as_ref().is_some_and(|m| !sweep.may_meet(m)));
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
}

#[cfg(test)]
mod tests;
