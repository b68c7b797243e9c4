//! From a decision to the Replan a robot is sent, and to what the tracker keeps of it.
//!
//! [`draft_for`] is the mapping (pure: the decision and the robot's hold in, the message
//! without its revision out); [`Tracker::issue`] numbers it; [`settle`] updates the watch.
use super::watch::{Hold, StopCause, Watch};
use super::Tracker;
use crate::geom::Pose;
use crate::replan::{Conflict, Decision, Mover};
use nomopp_proto::msg::{Direction, Point, Replan, ReplanAction, ReplanReason};

/// A Replan before it is numbered: what to tell the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct Draft {
    /// What to do.
    pub action: ReplanAction,
    /// Why.
    pub reason: ReplanReason,
    /// First replaced index of the previous revision's path.
    pub from_index: usize,
    /// Last replaced index.
    pub rejoin_index: usize,
    /// Replaces `path[from_index..=rejoin_index]`.
    pub subpath: Vec<Pose>,
    /// The whole path from now on.
    pub path: Vec<Pose>,
    /// Seconds to wait, with `wait`.
    pub wait_s: Option<f64>,
}

impl Draft {
    /// A Replan that keeps the path as it is and changes what the robot does on it (wait,
    /// stop, resume, go on): the sub-path is the one pose at `progress`.
    pub fn on_the_same_path(action: ReplanAction, reason: ReplanReason, path: &[Pose], progress: usize, wait_s: Option<f64>) -> Self {
        let at = progress.min(path.len().saturating_sub(1));
        Draft { action, reason, from_index: at, rejoin_index: at, subpath: path.get(at).copied().into_iter().collect(), path: path.to_vec(), wait_s }
    }

    /// A Replan that replaces `path[from_index..=rejoin_index]` of the previous revision.
    pub fn spliced(reason: ReplanReason, from_index: usize, rejoin_index: usize, subpath: Vec<Pose>, path: Vec<Pose>) -> Self {
        Draft { action: ReplanAction::Follow, reason, from_index, rejoin_index, subpath, path, wait_s: None }
    }
}

/// The reason of a Replan: its kind and, when a conflict was predicted, with whom, where and
/// how soon.
pub fn reason(kind: &str, conflict: Option<&Conflict>) -> ReplanReason {
    ReplanReason {
        kind: kind.to_string(),
        obstacle_id: conflict.map(|c| c.mover_id.clone()),
        at: conflict.map(|c| Point { x: c.at.0, y: c.at.1 }),
        time_to_collision_s: conflict.map(|c| c.time_to_collision_s),
    }
}

/// What to send a robot holding `hold` at world time `stamp` (Replans land `lag_s` later)
/// after `decision`, on its current `path` with progress `progress`; `None` when nothing
/// needs saying (it drives on, or it is told already).
pub fn draft_for(decision: &Decision, hold: Hold, path: &[Pose], progress: usize, stamp: f64, lag_s: f64) -> Option<Draft> {
    let same = |action, why| Draft::on_the_same_path(action, why, path, progress, None);
    match (decision, hold) {
        // The world changed and the way is clear again: resume the same path.
        (Decision::Clear, Hold::Stopped(_)) => Some(same(ReplanAction::Follow, reason("resume", None))),
        (Decision::Clear, _) => None,
        // Driving on is the lesser evil: a driving robot needs no message, a holding one is
        // told to go.
        (Decision::Proceed { .. }, Hold::None) => None,
        (Decision::Proceed { conflict }, _) => Some(same(ReplanAction::Follow, reason("evade", Some(conflict)))),
        // A wait it is in already covers this one.
        (Decision::Wait { wait_s, .. }, Hold::Waiting(until)) if stamp + lag_s + wait_s <= until + 1e-6 => None,
        (Decision::Stop { .. }, Hold::Stopped(_)) => None,
        (Decision::Follow { conflict, from_index, rejoin_index, subpath, path }, _) => Some(Draft::spliced(
            reason("predicted_collision", Some(conflict)),
            *from_index,
            *rejoin_index,
            subpath.clone(),
            path.clone(),
        )),
        (Decision::Wait { conflict, wait_s }, _) => Some(Draft::on_the_same_path(
            ReplanAction::Wait,
            reason("predicted_collision", Some(conflict)),
            path,
            progress,
            Some(*wait_s),
        )),
        (Decision::Stop { conflict }, _) => Some(same(ReplanAction::Stop, reason("blocked", Some(conflict)))),
    }
}

/// Updates a watch after `decision` at world time `stamp` (robot at `robot_at`, Replans
/// landing `lag_s` later), given the movers it was decided against.
pub fn settle(w: &mut Watch, decision: &Decision, movers: &[Mover], stamp: f64, lag_s: f64, robot_at: (f64, f64)) {
    // A followed detour was checked clear of every mover.
    w.clear = matches!(decision, Decision::Clear | Decision::Follow { .. });
    w.examined = true;
    w.stopped_by = None;
    w.cleared = None;
    w.proceeding = match decision {
        Decision::Proceed { conflict } => Some(super::watch::Proceeding {
            mover_id: conflict.mover_id.clone(),
            contact_at: stamp + conflict.time_to_collision_s,
            decided_at: stamp,
        }),
        _ => None,
    };
    match decision {
        Decision::Clear if matches!(w.hold, Hold::Stopped(_)) => w.hold = Hold::None,
        Decision::Clear => {
            if matches!(w.hold, Hold::Waiting(until) if stamp >= until) {
                w.hold = Hold::None;
            }
        }
        Decision::Wait { wait_s, .. } => w.hold = Hold::Waiting(stamp + lag_s + wait_s),
        Decision::Stop { conflict } => {
            w.hold = Hold::Stopped(stamp);
            w.stopped_by = movers.iter().find(|m| m.id == conflict.mover_id).map(|m| StopCause {
                mover_id: m.id.clone(),
                mover_at: m.trajectory.position(stamp),
                robot_at,
                decided_at: stamp,
            });
        }
        Decision::Proceed { .. } => w.hold = Hold::None,
        Decision::Follow { path, from_index, rejoin_index, subpath, .. } => {
            w.splice_path(path.clone(), *from_index, *rejoin_index, subpath.len());
            w.hold = Hold::None;
        }
    }
}

impl Tracker {
    /// Numbers a draft for robot `id` (its watch's next revision) and makes it the Replan.
    pub(crate) fn issue(&mut self, id: &str, d: Draft) -> Replan {
        // The draft's directions: the watch's as they stand when the path is kept, spliced
        // like the path when it is replaced (the watch itself is spliced after issuing).
        let directions = self.watches.get(id).and_then(|w| w.directions.as_deref()).and_then(|old| {
            let dirs = if old.len() == d.path.len() && d.subpath.is_empty() {
                old.to_vec()
            } else {
                crate::replan::decide::splice_directions(old, d.from_index, d.rejoin_index, d.subpath.len())
            };
            (dirs.len() == d.path.len() && dirs.contains(&Direction::Reverse)).then_some(dirs)
        });
        let (plan_id, revision) = match self.watches.get_mut(id) {
            Some(w) => {
                w.revision += 1;
                match d.action {
                    ReplanAction::Follow => w.sent.0 += 1,
                    ReplanAction::Wait => w.sent.1 += 1,
                    ReplanAction::Stop => w.sent.2 += 1,
                }
                (w.plan_id.clone(), w.revision)
            }
            None => (String::new(), 0),
        };
        Replan {
            robot_id: id.to_string(),
            plan_id,
            revision,
            action: d.action,
            reason: d.reason,
            from_index: d.from_index as u32,
            rejoin_index: d.rejoin_index as u32,
            subpath: d.subpath,
            path: d.path,
            wait_s: d.wait_s,
            planning_time_s: None,
            directions,
        }
    }
}
