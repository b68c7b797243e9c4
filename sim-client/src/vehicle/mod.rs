//! The simulated robot: a kinematic car (bicycle model) and the plan follower that drives it
//! (pure pursuit) and applies Replans.
//!
//! **Follower.** Keeps the plan being followed (its id, revision and path), how far along it
//! the robot is (arc length of its projection, searched in a window ahead so a path that
//! passes near itself does not make it jump), and a mode: driving, waiting until a time,
//! stopped, or done; and the stretch of one driving direction it is on (between cusps).
//! Steering is [`Tracker::Feedforward`] by default (the path's curvature
//! plus lateral/heading feedback with gains set by the lookahead) or classic pure pursuit
//! ([`Tracker::PurePursuit`]: the arc to the path point `lookahead` ahead, curvature
//! `2 * y_local / d^2`), which cuts corners by a few centimetres and so touches walls on
//! plans that pass them closer than that. Speed slows to stop at the path's end.
//!
//! # Layout
//! - `car`: the car model ([`Car`], [`CarParams`], [`Tracker`]) and its time step.
//! - this module: the [`Follower`]'s state ([`Mode`]), construction and hold / resume.
//! - `path`: the followed path as a curve: stretches of one driving direction (between
//!   cusps), projection of the robot on it, points and frames at an arc length.
//! - `control`: the command of each step ([`Follower::command`]): progress, cusps, the
//!   tracking law and the speed profile.
//! - `replan`: applying a Replan ([`Follower::apply`], [`splice`]).
use nomopp_proto::msg::{Direction, Pose};
use nomopp_planning::predict::cumulative_arc;

mod car;
mod control;
mod path;
mod replan;

pub use car::{arc, Car, CarParams, Tracker, STEERING_RESERVE};
pub use replan::splice;
use path::stretches;

/// What the follower is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Driving the path.
    Driving,
    /// Holding until simulated time `until` (a `wait` Replan), then driving on.
    Waiting {
        /// Simulated time to drive on.
        until: f64,
    },
    /// Holding until told otherwise (a `stop` Replan, or the planner gone).
    Stopped {
        /// Simulated time it stopped.
        since: f64,
    },
    /// At the goal.
    Done,
}

/// What applying a Replan did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Applied {
    /// A new path (follow).
    Followed,
    /// Waiting.
    Waiting,
    /// Stopped.
    Stopped,
    /// Ignored: another plan, an old revision, or an unusable path.
    Ignored,
}

/// Follows one plan with pure pursuit and applies its Replans.
#[derive(Debug, Clone)]
pub struct Follower {
    /// The plan being followed.
    pub plan_id: String,
    /// Its latest revision applied (0: as first planned).
    pub revision: u32,
    path: Vec<Pose>,
    /// Cumulative arc length at each pose.
    cum: Vec<f64>,
    /// Arc length of the robot's projection on the path.
    progress_m: f64,
    /// What it is doing.
    pub mode: Mode,
    /// Stretches of one driving direction: `(from, to, backward)` in arc length.
    stretches: Vec<(f64, f64, bool)>,
    /// The stretch it is driving.
    stretch: usize,
}

impl Follower {
    /// Starts following `path` (at least one pose) of plan `plan_id` from the robot at `pose`,
    /// every segment forward.
    pub fn new(plan_id: impl Into<String>, path: Vec<Pose>, pose: &Pose) -> Self {
        Self::with_directions(plan_id, path, &[], pose)
    }

    /// [`Follower::new`] with the plan's driving directions (one per pose; empty: forward).
    pub fn with_directions(plan_id: impl Into<String>, mut path: Vec<Pose>, directions: &[Direction], pose: &Pose) -> Self {
        if path.is_empty() {
            path.push(*pose);
        }
        let cum = cumulative_arc(&path);
        let stretches = stretches(&cum, directions);
        let mut f = Follower { plan_id: plan_id.into(), revision: 0, cum, path, progress_m: 0.0, mode: Mode::Driving, stretches, stretch: 0 };
        let (a, b, _) = f.stretches[0];
        f.progress_m = f.nearest_s(pose, a, b);
        f
    }

    /// Whether it is driving backward now (on a backward stretch).
    pub fn backward(&self) -> bool {
        self.stretches.get(self.stretch).is_some_and(|s| s.2)
    }

    /// The path being followed.
    pub fn path(&self) -> &[Pose] {
        &self.path
    }

    /// Length of the path being followed, metres.
    pub fn length(&self) -> f64 {
        self.cum.last().copied().unwrap_or(0.0)
    }

    /// Arc length of the robot's projection on the path, metres.
    pub fn progress_m(&self) -> f64 {
        self.progress_m
    }

    /// Holds the robot until [`Follower::resume`] (planner lost).
    pub fn hold(&mut self, now: f64) {
        if self.mode != Mode::Done {
            self.mode = Mode::Stopped { since: now };
        }
    }

    /// Ends a hold or a wait.
    pub fn resume(&mut self) {
        if matches!(self.mode, Mode::Stopped { .. } | Mode::Waiting { .. }) {
            self.mode = Mode::Driving;
        }
    }
}

#[cfg(test)]
mod tests;
