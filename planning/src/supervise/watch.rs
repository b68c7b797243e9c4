//! What the tracker keeps per watched robot: the current revision of its path (after
//! splices), progress along it, and its hold (waiting until a world time, or stopped until
//! the way clears), with what a stop was decided against.
use super::view::TrackedPlan;
use crate::geom::Pose;
use crate::predict::cumulative_arc;
use crate::replan::BroadPhase;
use crate::search::RobotModel;
use crate::sensing::Sensor;
use nomopp_proto::msg::{Direction, RobotParams};
use std::sync::Arc;

/// What a robot has been told to do beyond following its path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hold {
    /// Driving its path.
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
/// `STOP_REDECIDE_S` only (other movers may have left the way a detour needs).
#[derive(Debug, Clone)]
pub struct StopCause {
    /// The mover the robot stopped for.
    pub mover_id: String,
    /// Where the mover was when the stop was decided.
    pub mover_at: (f64, f64),
    /// Where the robot was.
    pub robot_at: (f64, f64),
    /// World time of the decision.
    pub decided_at: f64,
}

/// One watched robot.
#[derive(Debug, Clone)]
pub struct Watch {
    /// The plan being followed.
    pub plan_id: String,
    /// Its map.
    pub map_id: String,
    /// The map version the path was last checked on.
    pub map_version: u64,
    /// The current revision of the path.
    pub path: Arc<Vec<Pose>>,
    /// Its driving direction from each pose, when some segment is driven backward.
    pub directions: Option<Arc<Vec<Direction>>>,
    /// [`cumulative_arc`] of `path`, kept with it.
    pub arc: Arc<Vec<f64>>,
    /// Revision number of `path` (0: as planned).
    pub revision: u32,
    /// The robot's disc and turning radius.
    pub robot: RobotModel,
    /// Its sensor.
    pub sensor: Sensor,
    /// Its cruise speed, m/s.
    pub cruise_speed_mps: f64,
    /// The path index last projected onto.
    pub progress_index: usize,
    /// What it was told beyond following its path.
    pub hold: Hold,
    /// The last examination found nothing to do (and no hold is on): an update of a single
    /// mover then only needs that mover checked.
    pub clear: bool,
    /// Whether any examination has run since the plan was tracked.
    pub examined: bool,
    /// What the last clear examination predicted of the robot, over the horizon and the
    /// sweep slack: an obstacle's update it rules out needs no examination.
    pub sweep: Option<BroadPhase>,
    /// Set while stopped by a full decision: what it stopped for.
    pub stopped_by: Option<StopCause>,
    /// Replans sent for this plan: (follow, wait, stop).
    pub sent: (u32, u32, u32),
    /// The stamp of the latest state of the robot examined.
    pub examined_stamp: Option<f64>,
    /// While it holds for a robot: which, and whether on the schedule.
    pub waiting_for: Option<super::coordinate::WaitingFor>,
    /// Set while it drives on into a conflict it could not avoid
    /// ([`crate::replan::Decision::Proceed`]).
    pub proceeding: Option<Proceeding>,
    /// Set by a full decision that found nothing to do: where and how fast it was predicted
    /// to drive from then on.
    pub cleared: Option<Cleared>,
}

/// A robot's state at a full decision that found its way clear, as the decision predicted
/// it: from arc length `s` along its path at world time `stamp`, at `speed_mps`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cleared {
    /// World time of the state decided on.
    pub stamp: f64,
    /// Its arc length along the path then, metres.
    pub s: f64,
    /// The speed it was predicted to drive at, m/s (a robot at rest is predicted at its
    /// cruise speed: it may set off at any time).
    pub speed_mps: f64,
}

impl Cleared {
    /// Whether a state at world time `stamp`, at arc length `s` and speed `speed_mps`, is
    /// where the decision predicted it (within `tol_m` along the path, and driving at the
    /// predicted speed within `tol_mps`).
    pub fn as_predicted(&self, stamp: f64, s: f64, speed_mps: f64, tol_m: f64, tol_mps: f64) -> bool {
        let expected = self.s + self.speed_mps * (stamp - self.stamp).max(0.0);
        (s - expected).abs() <= tol_m && (speed_mps - self.speed_mps).abs() <= tol_mps
    }
}

/// What a robot told to drive on into a conflict drives on against, as decided.
#[derive(Debug, Clone, PartialEq)]
pub struct Proceeding {
    /// The mover.
    pub mover_id: String,
    /// World time of the contact predicted at the decision.
    pub contact_at: f64,
    /// World time of the decision.
    pub decided_at: f64,
}

impl Proceeding {
    /// Whether a conflict with `mover_id` predicted at `stamp` with `time_to_collision_s`
    /// still is the one driven on against: the same mover, and the contact no sooner than
    /// `sooner_s` before the predicted one.
    pub fn still_against(&self, mover_id: &str, stamp: f64, time_to_collision_s: f64, sooner_s: f64) -> bool {
        self.mover_id == mover_id && stamp + time_to_collision_s > self.contact_at - sooner_s
    }
}

/// The planner's robot model, sensor and cruise speed from a request's parameters.
pub fn robot_model(p: &RobotParams) -> (RobotModel, Sensor, f64) {
    (
        RobotModel { radius_m: p.radius_m(), min_turning_radius_m: p.min_turning_radius_m() },
        Sensor { range_m: p.sensor_range_m(), fov_deg: p.fov_deg() },
        p.speed_mps(),
    )
}

impl Watch {
    /// A fresh watch of a tracked plan: revision 0, no progress, no hold.
    pub fn of(plan: &TrackedPlan) -> Self {
        let (robot, sensor, cruise) = robot_model(&plan.robot);
        Watch {
            plan_id: plan.plan_id.clone(),
            map_id: plan.map_id.clone(),
            map_version: plan.map_version,
            path: plan.path.clone(),
            directions: plan.directions.clone(),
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
            sent: (0, 0, 0),
            examined_stamp: None,
            waiting_for: None,
            proceeding: None,
            cleared: None,
        }
    }

    /// Replaces the path (and its arc lengths with it) by a splice of the current one:
    /// `path` is the current path with `[from, rejoin]` replaced by `sub_len` poses driven
    /// forward, which keeps the directions of what was not replaced.
    pub fn splice_path(&mut self, path: Vec<Pose>, from: usize, rejoin: usize, sub_len: usize) {
        self.directions = self.directions.as_ref().map(|d| Arc::new(crate::replan::decide::splice_directions(d, from, rejoin, sub_len)));
        if self.directions.as_ref().is_some_and(|d| d.len() != path.len() || d.iter().all(|x| *x == Direction::Forward)) {
            self.directions = None;
        }
        self.set_path(path);
    }

    /// Replaces the path (and its arc lengths with it).
    pub fn set_path(&mut self, path: Vec<Pose>) {
        if self.directions.as_ref().is_some_and(|d| d.len() != path.len()) {
            self.directions = None;
        }
        self.arc = Arc::new(cumulative_arc(&path));
        self.path = Arc::new(path);
        self.sweep = None;
        self.cleared = None;
        self.stopped_by = None;
    }

    /// Metres of path left from the pose last projected onto.
    pub fn remaining_m(&self) -> f64 {
        self.arc.last().copied().unwrap_or(0.0) - self.arc.get(self.progress_index).copied().unwrap_or(0.0)
    }

    /// Whether a single mover's change leaves this robot alone without a look: it was
    /// examined, and it holds (its own states re-decide it) or `sweep_misses` says its last
    /// clear sweep stays apart from the mover's new motion (asked only then, so a caller's
    /// prediction is made only when needed). A robot driving on into a conflict it could
    /// not avoid (told `follow` on the same path, [`crate::replan::Decision::Proceed`]) is
    /// always looked at: it is the one a change ahead of it concerns most. Left to its own
    /// next state, one drove on at 1 m/s into a robot that had stopped in front of it 0.7 s
    /// of world time before, with the tracker behind (`fleet-large`).
    pub fn needs_no_look(&self, sweep_misses: impl FnOnce(&BroadPhase) -> bool) -> bool {
        self.examined && (!matches!(self.hold, Hold::None) || (self.clear && self.sweep.as_ref().is_some_and(sweep_misses)))
    }
}
