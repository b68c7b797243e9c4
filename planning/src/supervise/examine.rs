//! The examination of one robot after a change: the reactive decision ([`decide`]) or
//! the schedule's, whether a hold still stands, and a new plan to the goal when the path
//! cannot be repaired; the Replan to send, if any.
use super::movers::Focus;
use super::reply::{draft_for, reason, settle, Draft};
use super::watch::{Cleared, Hold, Watch};
use super::{coordinate, Tracker, WorldView, STOP_RECHECK_S, STOP_REDECIDE_S, STOP_STILL_M, SWEEP_SLACK_S};
use crate::collision::Env;
use crate::geom::Pose;
use crate::predict::{first_contact, project_onto_measured, Trajectory};
use crate::replan::{decide, earliest_conflict, BroadPhase, Coordination, Decision, Mover, Watched};
use crate::search::hybrid_astar::HybridAstar;
use crate::search::{Budget, Planner, Problem};
use nomopp_proto::msg::{Replan, ReplanAction};

/// World seconds sooner than predicted at its last decision a contact with the mover a
/// robot drives on against must come for that mover's update to re-decide it (a state
/// period and a half: less is the prediction's jitter from one state to the next).
const PROCEED_SOONER_S: f64 = 0.15;

/// Most world seconds a robot drives on into a conflict without a full re-decision on its
/// own states, while the contact comes no sooner ([`Tracker::proceeding_stands`]): as often
/// as a stopped robot is re-decided ([`STOP_RECHECK_S`]).
const PROCEED_REDECIDE_S: f64 = STOP_RECHECK_S;

impl Tracker {
    /// Examines robot `id` after a change (of one mover, with `focus`): the Replan to send,
    /// if any.
    pub(super) fn examine(&mut self, world: &dyn WorldView, id: &str, map_changed: bool, focus: Option<Focus<'_>>) -> Option<Replan> {
        let state = world.robot_state(id)?;
        let watch = self.watches.get(id)?.clone();
        if state.map_id != watch.map_id || state.plan_id.as_deref().is_some_and(|p| p != watch.plan_id) {
            return None; // the robot is not following this plan
        }
        let map = world.map(&watch.map_id)?;
        let allow_unknown = world.tracked_plan(id).is_some_and(|p| p.allow_unknown);
        let env = map.env_for(allow_unknown);
        let (s_now, progress, _) = project_onto_measured(&watch.path, &watch.arc, state.pose.x, state.pose.y, watch.progress_index);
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
        if focus.is_none() && !map_changed && !scheduled && clear_stands(&watch, &watched, s_now) {
            self.clear_kept += 1;
            return None;
        }
        // Only one mover changed. If nothing was to be done before and that one predicts no
        // contact, nothing is to be done now. A robot that is waiting or stopped is not
        // re-decided on other movers' updates: its own next state (10 Hz) does that, which
        // bounds the cost of a busy map to one full decision per robot state. One that
        // drives on into a conflict it could not avoid is checked too
        // ([`Watch::needs_no_look`]).
        if let Some(f) = focus.filter(|_| watch.examined) {
            if !matches!(watch.hold, Hold::None) {
                return None;
            }
            let one = self.movers_for(world, id, &state, &watch.map_id, until, Some(f));
            let (c, _, _) = earliest_conflict(&watched, &one, &self.params)?;
            // Driving on against this very mover: re-decided now only if the contact comes
            // sooner than it did (the mover braked, stopped, turned in), else at the robot's
            // own next state. Each such decision tries every way out (2-3 ms); re-made on
            // every state of the mover too, a few of them held the tracker up in a jam.
            if watch.proceeding.as_ref().is_some_and(|p| p.still_against(&c.mover_id, state.stamp, c.time_to_collision_s, PROCEED_SOONER_S)) {
                return None;
            }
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
                let v = if matches!(watch.hold, Hold::None) { state.speed.max(0.0) } else { 0.0 };
                let t = crate::predict::Trajectory::along_measured_until(&watch.path, &watch.arc, s_now, state.stamp, v, watch.robot.radius_m, f64::INFINITY);
                self.schedule.set(id, t, Vec::new(), false, false);
                self.movers_for(world, id, &state, &watch.map_id, until, None)
            }
        };
        if retimed.is_none() && self.proceeding_stands(&watch, &watched, &movers) {
            return None;
        }
        let on_schedule_wait = watch.waiting_for.as_ref().is_some_and(|w| w.scheduled) && matches!(watch.hold, Hold::Waiting(_));
        if !on_schedule_wait && self.hold_stands(id, &watch, &watched, &movers) {
            return None;
        }
        // Reactive: a stopped robot stays stopped while one it yields to is close and free
        // to drive ([`Tracker::priority_free_near`]).
        if retimed.is_none() && matches!(watch.hold, Hold::Stopped(_)) && self.priority_free_near(world, id).is_some() {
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
        let speed = crate::replan::types::effective_speed(&watched, &self.params);
        if let Some(w) = self.watches.get_mut(id) {
            settle(w, &decision, &movers, state.stamp, watched.lag_s, (state.pose.x, state.pose.y));
            if matches!(decision, Decision::Clear) && matches!(w.hold, Hold::None) && retimed.is_none() {
                w.cleared = Some(Cleared { stamp: state.stamp, s: s_now, speed_mps: speed });
            }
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
        let stop_at = s0 + crate::predict::stopping_distance(v, watched.lag_s, self.params.brake_decel_mps2);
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

    /// Whether a robot driving on into a conflict keeps doing so on its own state without a
    /// full decision: decided less than [`PROCEED_REDECIDE_S`] ago, and the first predicted
    /// conflict is still with the mover it drives on against, no sooner than
    /// [`PROCEED_SOONER_S`] before the contact predicted then. The full decision tries
    /// every way out (a detour, the waits, with the margin and without: 1.3-3 ms each) and
    /// on unchanged inputs finds none again; made on each state at 10 Hz, the robots driving
    /// past a parked one or on into a mover they could not escape took a third of the
    /// tracker's decision time at 40 robots (bench `replan_latency`).
    fn proceeding_stands(&self, watch: &Watch, watched: &Watched<'_>, movers: &[Mover]) -> bool {
        let Some(p) = watch.proceeding.as_ref().filter(|p| matches!(watch.hold, Hold::None) && watched.stamp - p.decided_at < PROCEED_REDECIDE_S) else {
            return false;
        };
        earliest_conflict(watched, movers, &self.params).is_some_and(|(c, _, _)| p.still_against(&c.mover_id, watched.stamp, c.time_to_collision_s, PROCEED_SOONER_S))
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

/// World seconds a clear robot's own states keep its last full decision while it drives
/// as predicted ([`clear_stands`]): three states at 10 Hz.
pub(crate) const CLEAR_RECHECK_S: f64 = 0.3;

/// How far along its path (metres) and how far from its predicted speed (m/s) a clear
/// robot's state may be for its last full decision to stand ([`clear_stands`]).
const CLEAR_TOL_M: f64 = 0.15;
const CLEAR_TOL_MPS: f64 = 0.2;

/// Whether a robot whose last full decision found its way clear, seen in `watched` at arc
/// length `s_now`, keeps that decision on this state of its own: decided less than
/// [`CLEAR_RECHECK_S`] ago, and driving where and as fast as the decision predicted
/// ([`Cleared::as_predicted`]). Every mover's update since was checked against it (a
/// clear robot's sweep is tested on each one, and a mover that may reach it is checked in
/// full), so its own state brings nothing new but the horizon moving on by a few tenths of
/// a second, which the sweep's slack covers. Deciding in full on each state (every
/// obstacle and every robot it yields to predicted again) was most of the tracker's work
/// at 40 robots, and the fleet's states arrive together: the last of a burst waited behind
/// all the others.
fn clear_stands(watch: &Watch, watched: &Watched<'_>, s_now: f64) -> bool {
    watch.clear
        && matches!(watch.hold, Hold::None)
        && watch.sweep.is_some()
        && watch.cleared.is_some_and(|c| watched.stamp - c.stamp < CLEAR_RECHECK_S && c.as_predicted(watched.stamp, s_now, watched.speed_mps, CLEAR_TOL_M, CLEAR_TOL_MPS))
}

/// The reason of a scheduled wait: `scheduled`, naming the robot waited for when known.
fn scheduled_reason(c: &crate::replan::Conflict) -> nomopp_proto::msg::ReplanReason {
    let mut r = reason("scheduled", Some(c));
    if c.mover_id.is_empty() {
        r.obstacle_id = None;
    }
    r
}
