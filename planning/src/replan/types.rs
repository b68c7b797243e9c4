//! What the decision takes and gives: its parameters, the watched robot, the movers, the
//! predicted conflict and the decision; and the [`Repair`] seam through which a sub-path
//! search is handed in.
use crate::collision::Env;
use crate::geom::Pose;
use crate::predict::{SpeedUp, Trajectory};
use crate::search::RobotModel;
use crate::sensing::Sensor;
use nomopp_proto::msg::Direction;

/// Tunables of the decision, with the documented defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplanParams {
    /// How far ahead contacts are predicted, seconds. Default 10.
    pub horizon_s: f64,
    /// Surface-to-surface distance below which the robot waits instead of swerving,
    /// metres. Default 1.0 (a robot at 1 m/s covers it in 1 s, more than a replan takes).
    pub safety_distance_m: f64,
    /// The repaired sub-path starts where the robot will be after this long, seconds.
    /// Default 0.5.
    pub reaction_s: f64,
    /// ... and at least this far ahead of it, metres. Default 0.5.
    pub min_lead_m: f64,
    /// The sub-path rejoins the old path this far past the end of the contact zone,
    /// metres. Default 2.0.
    pub rejoin_margin_m: f64,
    /// Resolution of the wait search, seconds. Default 0.25.
    pub wait_step_s: f64,
    /// Separation kept from every mover, surface to surface, metres: a contact is predicted
    /// when the discs come closer than this, and repairs and waits keep at least this much.
    /// Linear prediction is wrong whenever a mover turns; passing a few centimetres from
    /// one that is "moving away" is how robots get hit when it turns back. Default 0.2.
    pub clearance_margin_m: f64,
    /// Speed assumed for a robot that reports standing still (it is about to drive its
    /// plan), m/s; its own cruise speed is used when known. Default 1.0.
    pub assumed_speed_mps: f64,
    /// Deceleration assumed of a robot told to wait, m/s²: it comes to rest `v²/2a` past
    /// where the Replan reaches it, and the wait is judged from there. Default 1.5.
    pub brake_decel_mps2: f64,
    /// Acceleration assumed of a robot that sets off or speeds up to its cruise speed,
    /// m/s²: it is predicted on that ramp ([`crate::predict::SpeedUp`]), not at the speed
    /// it happens to report while it speeds up. Default 1.5.
    pub accel_mps2: f64,
    /// Whether the service predicts an obstacle seen patrolling back and forth on its beat
    /// ([`crate::patrol`]) rather than on its straight line. Default true.
    pub predict_patrols: bool,
    /// How robots of a fleet are kept apart. Default [`Coordination::Reactive`]: the
    /// schedule is measured worse in the simulator (docs/algorithms.md, "Fleets").
    pub coordination: Coordination,
}

/// How the robots of a fleet are kept apart.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Coordination {
    /// Every robot's plan is timed against the schedule of the robots it gives way to
    /// (first come, first served): waits at safe points, decided when plans are made and
    /// kept current from every state ([`crate::schedule`]).
    Schedule,
    /// Each robot reacts to the others' predicted motion within the horizon: the one with
    /// the greater id yields, by detour or wait.
    #[default]
    Reactive,
}

impl std::str::FromStr for Coordination {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "schedule" => Ok(Coordination::Schedule),
            "reactive" => Ok(Coordination::Reactive),
            other => Err(format!("unknown coordination {other:?} (expected schedule or reactive)")),
        }
    }
}

impl ReplanParams {
    /// A disc of `radius_m` grown by the clearance margin: the radius contacts are predicted with.
    pub fn kept_radius(&self, radius_m: f64) -> f64 {
        radius_m + self.clearance_margin_m.max(0.0)
    }
}

impl Default for ReplanParams {
    fn default() -> Self {
        ReplanParams {
            horizon_s: 10.0,
            safety_distance_m: 1.0,
            reaction_s: 0.5,
            min_lead_m: 0.5,
            rejoin_margin_m: 2.0,
            wait_step_s: 0.25,
            clearance_margin_m: 0.1,
            assumed_speed_mps: 1.0,
            brake_decel_mps2: 1.5,
            accel_mps2: 1.5,
            predict_patrols: true,
            coordination: Coordination::Reactive,
        }
    }
}

/// Something that moves and may collide: an obstacle or another robot.
#[derive(Debug, Clone)]
pub struct Mover {
    /// Its id (obstacle id, or robot id for fleet members).
    pub id: String,
    /// Its predicted motion.
    pub trajectory: Trajectory,
    /// Whether the robot's sensor must see it first (true for obstacles; fleet members are
    /// known through the service).
    pub needs_sensing: bool,
}

/// The robot whose plan is being watched.
#[derive(Debug, Clone, Copy)]
pub struct Watched<'a> {
    /// The path it follows.
    pub path: &'a [Pose],
    /// Arc length from the path's start to each of its poses
    /// ([`crate::predict::cumulative_arc`] of `path`).
    pub arc: &'a [f64],
    /// Its disc and turning radius.
    pub robot: RobotModel,
    /// Its sensor.
    pub sensor: Sensor,
    /// Its cruise speed, m/s.
    pub cruise_speed_mps: f64,
    /// Last reported pose.
    pub pose: Pose,
    /// Last reported speed, m/s.
    pub speed_mps: f64,
    /// Stamp of that report, world seconds.
    pub stamp: f64,
    /// Index of the path segment it was last known to be on (it does not drive backwards).
    pub progress_index: usize,
    /// World seconds between `stamp` and the moment a Replan decided now reaches the robot:
    /// the age of the state plus the service's own latency, in world time (the world may
    /// run faster than the service's clock). The robot keeps driving meanwhile, so repairs
    /// start and waits are judged that much further along. 0 for a decision acted on at once.
    pub lag_s: f64,
    /// The driving direction from each pose of `path` (the reverse extension), if any
    /// segment is driven backward: a repair never replaces a stretch that holds one.
    pub directions: Option<&'a [Direction]>,
}

/// A predicted conflict, as reported in a Replan's reason.
#[derive(Debug, Clone, PartialEq)]
pub struct Conflict {
    /// The mover's id.
    pub mover_id: String,
    /// Predicted contact point.
    pub at: (f64, f64),
    /// Seconds from the state's stamp to the contact.
    pub time_to_collision_s: f64,
    /// Surface-to-surface distance now, metres.
    pub distance_now_m: f64,
}

/// What the service should push.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    /// Nothing predicted to collide: push nothing.
    Clear,
    /// Follow `subpath` in place of `path[from_index..=rejoin_index]`.
    Follow {
        /// The conflict avoided.
        conflict: Conflict,
        /// First replaced index of the old path.
        from_index: usize,
        /// Last replaced index of the old path.
        rejoin_index: usize,
        /// The new poses, from `path[from_index]` to `path[rejoin_index]` inclusive.
        subpath: Vec<Pose>,
        /// The whole new path.
        path: Vec<Pose>,
    },
    /// Hold position for `wait_s`, then go on along the same path.
    Wait {
        /// The conflict avoided.
        conflict: Conflict,
        /// How long, seconds.
        wait_s: f64,
    },
    /// Too close to swerve or wait: standing (or braking to rest) would be hit sooner than
    /// driving on along the same path, so drive on (a robot holding still is told to go).
    /// Re-decided on the next update, like everything else.
    Proceed {
        /// The conflict that could not be avoided outright.
        conflict: Conflict,
    },
    /// No safe sub-path and no sensible wait.
    Stop {
        /// The conflict that could not be avoided.
        conflict: Conflict,
    },
}

/// A sub-path search problem handed to a [`Repair`].
#[derive(Debug, Clone)]
pub struct RepairProblem<'a> {
    /// Where the sub-path starts (a pose of the old path).
    pub from: Pose,
    /// Where it must end (a pose of the old path).
    pub to: Pose,
    /// World time at which the robot will be at `from`.
    pub t_from: f64,
    /// The robot's speed along the sub-path, m/s.
    pub speed_mps: f64,
    /// The robot.
    pub robot: RobotModel,
    /// The movers to keep clear of, in time.
    pub movers: &'a [Mover],
    /// Extra separation, metres.
    pub clearance_margin_m: f64,
}

/// Finds a collision-free sub-path (static map and movers in time), start and end included.
pub trait Repair {
    /// The sub-path from `problem.from` to `problem.to`, or `None`.
    fn repair(&self, env: &Env, problem: &RepairProblem<'_>) -> Option<Vec<Pose>>;
}

/// The robot's cruise speed: its own when known, else the assumed one.
pub(crate) fn cruise_speed(w: &Watched<'_>, params: &ReplanParams) -> f64 {
    if w.cruise_speed_mps > 0.0 {
        w.cruise_speed_mps
    } else {
        params.assumed_speed_mps
    }
}

/// How the robot is predicted to drive on from its state: from the speed it reports,
/// speeding up to its cruise speed (a robot reporting standing still is about to drive).
pub(crate) fn speed_profile(w: &Watched<'_>, params: &ReplanParams) -> SpeedUp {
    SpeedUp::from(w.speed_mps, cruise_speed(w, params), params.accel_mps2)
}

/// How the robot drives once it sets off again from rest (after a wait).
pub(crate) fn setting_off(w: &Watched<'_>, params: &ReplanParams) -> SpeedUp {
    SpeedUp::from(0.0, cruise_speed(w, params), params.accel_mps2)
}

/// The speed the robot is predicted at: its own, or its cruise speed when it reports
/// standing still (it is about to drive), else the assumed one.
pub(crate) fn effective_speed(w: &Watched<'_>, params: &ReplanParams) -> f64 {
    if w.speed_mps > 0.05 {
        w.speed_mps
    } else {
        cruise_speed(w, params)
    }
}

