//! Fleet coordination on the schedule ([`crate::schedule`]): each robot's itinerary is made
//! again from each of its states against the itineraries of the robots it gives way to,
//! and its first scheduled wait is handed to it as a `wait` Replan when it must start
//! braking for it. Obstacles stay with the reactive decision; robots off the schedule (a
//! robot with no schedule, a robot standing where the schedule did not put it) are movers
//! of the reactive decision too, so nothing the schedule cannot know goes unseen.
//!
//! Waits on robots form a graph; a cycle in it is broken by promoting the robot of the
//! cycle that waits on the schedule above the others of the cycle (module docs of
//! [`crate::schedule`] say why this ends every wait).
use super::view::WorldView;
use super::watch::{Hold, Watch};
use super::Tracker;
use crate::geom::Pose;
use crate::predict::{project_onto_measured, Trajectory};
use crate::replan::{Conflict, Mover};
use crate::collision::Env;
use crate::predict::cumulative_arc;
use crate::schedule::lanes::{side_step, SideStep};
use crate::schedule::{met_stretch, time_along, PlannedWait, Unscheduled};
use nomopp_proto::msg::RobotState;

/// Service seconds within which two robots are not promoted back over each other.
const PROMOTION_COOLDOWN_S: f64 = 5.0;

/// Room kept beyond the two discs and the margin when passing side by side, metres.
const SIDE_STEP_SPARE_M: f64 = 0.15;

/// Length of the ramps into and out of a side step, metres.
const SIDE_STEP_RAMP_M: f64 = 3.0;

/// Pose spacing of a side step, metres.
const SIDE_STEP_POSE_M: f64 = 0.1;

/// Distance to its goal under which a robot that stands is parked there, metres.
const PARKED_M: f64 = 0.3;

/// How long a state period lasts at most (10 Hz plus slack), world seconds: a wait that must
/// begin within one is handed over now.
pub(crate) const STATE_PERIOD_S: f64 = 0.15;

/// What a robot is waiting for, when it waits on a robot.
#[derive(Debug, Clone, PartialEq)]
pub struct WaitingFor {
    /// The robot.
    pub robot_id: String,
    /// On the schedule (it has the right of way), or because it stands in the way.
    pub scheduled: bool,
}

/// The outcome of timing a robot against the schedule.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Retimed {
    /// Scheduled; its first wait, if any, with whom it waits for.
    On { first_wait: Option<(PlannedWait, Option<String>)> },
    /// Scheduled on a side step of its path, to pass one it meets head-on.
    Aside { step: SideStep, passing: String },
    /// No schedule: the reactive decision must see these robots (those it gives way to).
    Off,
}

impl Tracker {
    /// Robot `id`'s itinerary, timed from `state` against those it gives way to; promotes
    /// it (at most twice) when its own place is about to be taken by one of them.
    pub(crate) fn retime(&mut self, env: &Env, id: &str, watch: &Watch, state: &RobotState, lag_s: f64) -> Retimed {
        let (s0, _, off) = project_onto_measured(&watch.path, &watch.arc, state.pose.x, state.pose.y, watch.progress_index);
        let total = watch.arc.last().copied().unwrap_or(0.0);
        let radius = watch.robot.radius_m;
        let standing_still = state.speed.abs() < 0.05 || !matches!(watch.hold, Hold::None);
        // Parked at its goal: a fixed obstacle to everyone.
        if total - s0 < PARKED_M && standing_still {
            self.schedule.set(id, Trajectory::stationary(state.pose.x, state.pose.y, radius), Vec::new(), true, true);
            return Retimed::On { first_wait: None };
        }
        let t0 = match watch.hold {
            // Held by an obstacle: it stands until then, whatever the schedule says.
            Hold::Waiting(until) if !watch.waiting_for.as_ref().is_some_and(|w| w.scheduled) => until.max(state.stamp),
            _ => state.stamp,
        };
        // Holding but still rolling: it brakes to rest along its path first, and its
        // itinerary goes on from there.
        let decel = self.params.brake_decel_mps2;
        let braking = (!matches!(watch.hold, Hold::None) && state.speed.abs() > 0.05 && decel > 0.0).then(|| self.held(watch, state));
        let (s0, t0) = match &braking {
            Some(b) => ((s0 + crate::predict::stopping_distance(state.speed, 0.0, decel)).min(total.max(s0)), t0.max(b.end_time())),
            None => (s0, t0),
        };
        let speed = if matches!(watch.hold, Hold::None) { state.speed.max(0.0) } else { 0.0 };
        let me = crate::schedule::Mover {
            radius_m: radius,
            margin_m: self.params.clearance_margin_m,
            cruise_mps: watch.cruise_speed_mps,
            speed_mps: speed,
            decel_mps2: self.params.brake_decel_mps2,
            lag_s,
        };
        let _ = off;
        for _ in 0..3 {
            let others: Vec<(String, Trajectory)> = self.schedule.right_of_way(id).into_iter().map(|(o, t)| (o.to_string(), t.clone())).collect();
            let refs: Vec<&Trajectory> = others.iter().map(|(_, t)| t).collect();
            match time_along(&watch.path, &watch.arc, s0, t0, &me, &refs) {
                Ok(mut timed) => {
                    if t0 > state.stamp {
                        // Braking to rest, or standing until its obstacle wait ends: the
                        // itinerary starts with that.
                        let mut knots = braking.as_ref().map_or_else(|| vec![(state.stamp, state.pose.x, state.pose.y)], |b| b.knots().to_vec());
                        knots.extend_from_slice(timed.trajectory.knots());
                        timed.trajectory = Trajectory::from_knots(knots, radius).unwrap_or(timed.trajectory);
                    }
                    for w in &mut timed.waits {
                        w.for_robot = w.for_other.and_then(|k| others.get(k)).map(|(o, _)| o.clone());
                    }
                    let first = timed.waits.first().cloned().map(|w| {
                        let who = w.for_robot.clone();
                        (w, who)
                    });
                    self.schedule.set(id, timed.trajectory, timed.waits, true, false);
                    return Retimed::On { first_wait: first };
                }
                // No wait lets it through, or its own place is taken before it can leave: a
                // robot in the way of one it gives way to goes first (unless that one is
                // parked for good, which no promotion moves).
                Err(Unscheduled::InTheWay(Some(k)) | Unscheduled::Blocked(Some(k))) => {
                    let Some((blocker, blocker_t)) = others.get(k) else { break };
                    if self.schedule.is_fixed(blocker) {
                        break;
                    }
                    // Met head-on where no wait helps: pass it side by side, if there is room.
                    if let Some(step) = self.side_step_past(env, watch, s0, t0, &me, blocker_t, &refs) {
                        return Retimed::Aside { step, passing: blocker.clone() };
                    }
                    let now = self.clock.now_s();
                    if !self.schedule.promote(id, blocker, now, PROMOTION_COOLDOWN_S) {
                        break;
                    }
                    self.promotions += 1;
                }
                Err(_) => break,
            }
        }
        // Off the schedule: driving its path at its speed, for the others to see.
        let v = if standing_still { 0.0 } else { state.speed.max(watch.cruise_speed_mps) };
        let t = Trajectory::along_measured_until(&watch.path, &watch.arc, s0, state.stamp, v, radius, f64::INFINITY);
        self.schedule.set(id, t, Vec::new(), false, false);
        Retimed::Off
    }

    /// A side step of the robot's path past `other` (kept to the right first) on which it
    /// can be scheduled against all of `others`, if one fits the map and its turning radius.
    #[allow(clippy::too_many_arguments)]
    fn side_step_past(&self, env: &Env, watch: &Watch, s0: f64, t0: f64, me: &crate::schedule::Mover, other: &Trajectory, others: &[&Trajectory]) -> Option<SideStep> {
        let (a, b) = met_stretch(&watch.path, &watch.arc, s0, t0, me, other)?;
        let d = me.radius_m + other.radius + me.margin_m + SIDE_STEP_SPARE_M;
        let kappa = 1.0 / watch.robot.min_turning_radius_m.max(1e-3);
        // Not before the robot can get there: the step starts at least a braking distance on.
        let v = me.speed_mps.max(0.0);
        let earliest = s0 + crate::predict::stopping_distance(v, me.lag_s, me.decel_mps2) + SIDE_STEP_RAMP_M;
        for offset in [-d, d] {
            let Some(step) = side_step(&watch.path, &watch.arc, a.max(earliest), b, offset, SIDE_STEP_RAMP_M, SIDE_STEP_POSE_M, kappa) else { continue };
            if env.first_blocked_segment(&step.subpath, watch.robot.radius_m).is_some() {
                continue;
            }
            // The robot is on the unchanged part before the step: at the same arc length.
            let arc = cumulative_arc(&step.path);
            if time_along(&step.path, &arc, s0, t0, me, others).is_ok() {
                return Some(step);
            }
        }
        None
    }

    /// The robots robot `id` must see in the reactive decision on the schedule: those that
    /// stand where the schedule did not put them (silent, parked, holding for an obstacle),
    /// and, when it is off the schedule, every robot it gives way to along its itinerary.
    pub(crate) fn robots_off_schedule(&self, world: &dyn WorldView, id: &str, map_id: &str, off: bool) -> Vec<Mover> {
        let mut movers = Vec::new();
        for plan in world.tracked_plans() {
            let other = &plan.robot_id;
            if other.as_str() == id || plan.map_id != map_id {
                continue;
            }
            let Some(st) = world.robot_state(other) else { continue };
            if let Some(m) = self.off_its_plan(&plan, &st) {
                movers.push(m);
                continue;
            }
            let radius = nomopp_proto::msg::RobotParams::radius_m(&plan.robot);
            let w = self.watches.get(other).filter(|w| w.plan_id == plan.plan_id);
            // Holding: braking to rest where it is (standing, when not watched).
            let standing = |movers: &mut Vec<Mover>| {
                movers.push(Mover { id: other.clone(), trajectory: self.coming_to_rest(w, &st, radius), needs_sensing: false });
            };
            let holding = w.is_some_and(|w| !matches!(w.hold, Hold::None) && !w.waiting_for.as_ref().is_some_and(|f| f.scheduled));
            if self.schedule.gives_way(id, other) {
                if off {
                    if let Some((t, _, _)) = self.schedule.itinerary(other) {
                        movers.push(Mover { id: other.clone(), trajectory: t.clone(), needs_sensing: false });
                    }
                } else if holding {
                    standing(&mut movers);
                }
            } else if holding || w.is_some_and(|w| matches!(w.hold, Hold::Stopped(_))) {
                // One that gives way to it but stands, not on the schedule, in the way.
                standing(&mut movers);
            }
        }
        movers.extend(super::movers::unwatched_robots(world, id, map_id));
        movers
    }

    /// The conflict a scheduled wait is for, as a Replan reports it.
    pub(crate) fn scheduled_conflict(&self, world: &dyn WorldView, state: &RobotState, wait: &PlannedWait, who: Option<&str>, radius: f64) -> Conflict {
        let (at, t_meet) = wait.meet.unwrap_or(((wait.x, wait.y), wait.to_t));
        let distance_now_m = who
            .and_then(|o| world.robot_state(o))
            .map_or(f64::INFINITY, |o| (o.pose.x - state.pose.x).hypot(o.pose.y - state.pose.y) - 2.0 * radius);
        Conflict { mover_id: who.unwrap_or("").to_string(), at, time_to_collision_s: (t_meet - state.stamp).max(0.0), distance_now_m }
    }

    /// The robot cycle robot `id`'s wait closes, if any: the robots in it, in order from `id`.
    pub(crate) fn waiting_cycle(&self, id: &str) -> Option<Vec<String>> {
        let mut seen = vec![id.to_string()];
        let mut at = id.to_string();
        for _ in 0..self.watches.len() {
            let next = self.watches.get(&at).filter(|w| !matches!(w.hold, Hold::None)).and_then(|w| w.waiting_for.as_ref())?;
            if next.robot_id == id {
                return Some(seen);
            }
            if seen.contains(&next.robot_id) {
                return None;
            }
            seen.push(next.robot_id.clone());
            at = next.robot_id.clone();
        }
        None
    }

    /// Breaks a waiting cycle: the robot of the cycle that waits on the schedule and stands in
    /// another's way goes first (promoted above the others of the cycle).
    pub(crate) fn break_cycle(&mut self, cycle: &[String]) {
        let waits_on_schedule = |r: &String| self.watches.get(r).and_then(|w| w.waiting_for.as_ref()).is_some_and(|f| f.scheduled);
        let first = cycle.iter().find(|r| waits_on_schedule(r)).or(cycle.first()).cloned();
        if let Some(r) = first {
            let others: Vec<String> = cycle.iter().filter(|o| **o != r).cloned().collect();
            self.schedule.promote_above_all(&r, &others);
            self.cycles_broken += 1;
        }
    }

    /// Registers a fresh watch in the schedule (a new mission, or a re-plan to the same goal).
    pub(crate) fn enter_schedule(&mut self, id: &str, watch: &Watch) {
        let goal = watch.path.last().copied().unwrap_or(Pose::new(0.0, 0.0, 0.0));
        let first = watch.path.first().copied().unwrap_or(goal);
        let now = self.clock.now_s();
        self.schedule.mission(id, &watch.map_id, (goal.x, goal.y), now, Trajectory::stationary(first.x, first.y, watch.robot.radius_m));
    }
}
