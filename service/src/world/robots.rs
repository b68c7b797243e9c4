//! Robot states and robot sessions: each state in stamp order within a session, a restarted
//! stream starting a new session, deletes and what the status reports of each robot.
use super::{Refused, World};
use nomopp_planning::supervise::Trigger;
use nomopp_proto::msg::RobotState;
use std::time::Instant;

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

/// A robot held: its latest state and its session.
#[derive(Debug, Clone)]
pub(super) struct RobotEntry {
    state: RobotState,
    /// Sessions seen of this robot id, 1 for the first.
    session: u64,
    /// When its latest state arrived (service clock).
    pub(super) seen: Instant,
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

impl World {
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
        s.asked.remove(robot_id);
        drop(s);
        if had_plan {
            self.changed(Trigger::Plan(robot_id.to_string()));
        }
        had_state || had_plan
    }

    /// The latest states of the robots on `map_id` without a tracked plan, sorted by id.
    pub fn untracked_robots_on(&self, map_id: &str) -> Vec<(String, nomopp_proto::msg::RobotState)> {
        let s = self.lock();
        let mut v: Vec<_> = s
            .robots
            .iter()
            .filter(|(id, e)| e.state.map_id == map_id && !s.tracked.contains_key(*id))
            .map(|(id, e)| (id.clone(), e.state.clone()))
            .collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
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
}
