//! What the tracker reports of itself: each watched robot's [`RobotSummary`], the fleet's
//! schedule as published on `{p}/schedule/{map_id}`, and its counters.
use super::watch::{Hold, Watch};
use super::Tracker;
use crate::replan::Coordination;
use crate::schedule::Schedule;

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

impl Tracker {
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

    /// States of clear robots that kept their last full decision: driving as it
    /// predicted, less than 0.3 s of world time after it.
    pub fn clears_kept(&self) -> u64 {
        self.clear_kept
    }

    /// Looks of yielding robots at another robot's state that its prediction ruled out
    /// (no contact search made) so far.
    pub fn looks_ruled_out(&self) -> u64 {
        self.looks_ruled_out
    }

    /// Looks of robots at a robot yielding to them that was just told to wait or stop, taken
    /// at once instead of at their own next state, so far.
    pub fn new_holds_looked_at(&self) -> u64 {
        self.new_holds_looked_at
    }

    /// Full decisions taken so far (each a [`crate::replan::decide`] call: contact prediction
    /// against every mover, and the sub-path and wait searches where one is predicted).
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
                remaining_m: w.remaining_m(),
                follows: w.sent.0,
                waits: w.sent.1,
                stops: w.sent.2,
                examined_stamp: w.examined_stamp,
            })
            .collect();
        v.sort_by(|a, b| a.robot_id.cmp(&b.robot_id));
        v
    }
}
