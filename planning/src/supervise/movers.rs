//! What a watched robot must keep clear of: the obstacles on its map (patrolling ones
//! predicted on their beat, [`crate::patrol`]) and the other tracked robots it yields to,
//! predicted along their own plans. Fleet priority is by robot id: the greater id yields.
use super::view::WorldView;
use super::watch::{Hold, Watch};
use super::Tracker;
use crate::grid::blockers::STANDING_SPEED_MPS;
use crate::patrol::{PatrolTrack, Sample};
use crate::predict::{project_onto_measured, SpeedUp, Trajectory};
use crate::replan::Mover;
use nomopp_proto::msg::{Obstacle, RobotState};

/// What changed, when a single mover did.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Focus<'a> {
    /// This obstacle of the robot's map.
    Obstacle(&'a str),
    /// This robot, which the examined one yields to (or which backs away from it).
    Robot(&'a str),
}

/// Whether `robot` yields to `other` (the greater id yields, so the outcome does not depend
/// on message order).
pub fn yields_to(robot: &str, other: &str) -> bool {
    robot > other
}

/// Seconds of the service's clock without a state after which a robot counts as silent.
pub const SILENT_AFTER_S: f64 = 1.0;

/// Centre to centre, metres: how near a robot backing away from one it yields to
/// ([`super::TrackedPlan::backs_off_from`]) must be for that one to predict it. Two robots
/// that stood nose to nose are 0.7-1 m apart; a back-off drives them 2-3 m apart before
/// either turns away, and beyond that the yielding robot keeps out of the way as any other.
pub const BACK_OFF_RANGE_M: f64 = 3.0;

/// Whether two robots seen in `p` and `q` are within [`BACK_OFF_RANGE_M`] of each other
/// (centre to centre).
fn within_back_off_range(p: &RobotState, q: &RobotState) -> bool {
    (p.pose.x - q.pose.x).hypot(p.pose.y - q.pose.y) < BACK_OFF_RANGE_M
}

/// Metres along its path within which a robot follows one that yields to it and drives
/// ahead of it in its lane ([`Tracker::leads`]): its braking distance and a few seconds of
/// closing speed.
pub const LEADER_RANGE_M: f64 = 5.0;

/// Most heading difference, radians, for a robot ahead to count as driving the same way.
const LEADER_HEADING_RAD: f64 = std::f64::consts::FRAC_PI_3;

/// World seconds a robot free to drive must have stood still to be predicted standing
/// ([`Tracker::stands_still`]): longer than a car takes to move off after a `follow` (its
/// first states after one are still at rest), short against the seconds a robot waits for
/// a new plan.
pub const STANDING_GRACE_S: f64 = 0.5;

/// Metres of path left under which a robot counts as arrived (it no longer sets off).
const ARRIVED_M: f64 = 0.5;

impl Tracker {
    /// A robot that robot `id` yields to, within [`BACK_OFF_RANGE_M`] of it and free to
    /// drive (no hold, not silent, not arrived), unless `id` is backing away from it. A
    /// stopped robot does not set off while there is one: of two robots that stopped close
    /// to each other, only one moves at a time. Both set off in the same instant when each
    /// found its way clear of the other standing still, and touched within a second (their
    /// cars swing off the path as they start; `fleet` seed 30).
    pub(crate) fn priority_free_near(&self, world: &dyn WorldView, id: &str) -> Option<String> {
        let mine = world.tracked_plan(id)?;
        let me = world.robot_state(id);
        world.tracked_robots_on(&mine.map_id).into_iter().find(|other| {
            if other.as_str() == id || !yields_to(id, other) || mine.backs_off_from.contains(other) || self.is_silent(other) {
                return false;
            }
            let Some(plan) = world.tracked_plan(other) else { return false };
            let free = self
                .watches
                .get(other)
                .filter(|w| w.plan_id == plan.plan_id)
                .is_some_and(|w| matches!(w.hold, Hold::None) && w.remaining_m() > ARRIVED_M);
            free && me.as_ref().zip(world.robot_state(other)).is_some_and(|(p, q)| within_back_off_range(p, &q))
        })
    }

    /// Whether a robot seen in `them` (of radius `other_radius_m`) drives ahead of robot `id`,
    /// seen in `me`, in its lane: within [`LEADER_RANGE_M`] ahead of it along its path, no
    /// further off the path than the two discs and the margin, heading the same way (within
    /// [`LEADER_HEADING_RAD`]).
    pub(crate) fn leads(&self, id: &str, me: &RobotState, them: &RobotState, other_radius_m: f64) -> bool {
        let Some(w) = self.watches.get(id) else { return false };
        let (dx, dy) = (them.pose.x - me.pose.x, them.pose.y - me.pose.y);
        let (c, s) = (me.pose.theta.cos(), me.pose.theta.sin());
        if dx * dx + dy * dy > LEADER_RANGE_M * LEADER_RANGE_M || dx * c + dy * s <= 0.0 {
            return false;
        }
        if nomopp_proto::validate::wrap_angle(them.pose.theta - me.pose.theta).abs() > LEADER_HEADING_RAD {
            return false;
        }
        let (s_me, i, _) = project_onto_measured(&w.path, &w.arc, me.pose.x, me.pose.y, w.progress_index);
        let (s_them, _, off) = project_onto_measured(&w.path, &w.arc, them.pose.x, them.pose.y, i);
        s_them > s_me && s_them - s_me <= LEADER_RANGE_M && off < w.robot.radius_m + other_radius_m + self.params.clearance_margin_m
    }

    /// Whether robot `id` has sent no state for [`SILENT_AFTER_S`] (a robot never heard from
    /// since its plan was tracked is not silent: it has no state to stand at).
    pub(crate) fn is_silent(&self, id: &str) -> bool {
        self.clocks.get(id).is_some_and(|c| self.clock.now_s() - c.last_at_s > SILENT_AFTER_S)
    }

    /// Robot `id`, driving its watch `w` from state `st`, predicted until at least `until`:
    /// from its speed up to its cruise speed along its path. Made once per state, path
    /// revision and plan, and shared by every robot that yields to it (each made it again
    /// before: a quarter of the tracker's time at 40 robots).
    fn driving(&self, id: &str, w: &Watch, st: &RobotState, until: f64) -> Trajectory {
        let key = |p: &Predicted| p.stamp == st.stamp && p.revision == w.revision && p.plan_id == w.plan_id && p.until >= until;
        if let Some(p) = self.predicted.borrow().get(id).filter(|p| key(p)) {
            return p.trajectory.clone();
        }
        // Made a little longer than asked: the robots that ask for it next are a few
        // milliseconds of world time further on.
        let until = until + PREDICTED_SLACK_S;
        let profile = SpeedUp::from(st.speed, w.cruise_speed_mps, self.params.accel_mps2);
        let (s0, _, _) = project_onto_measured(&w.path, &w.arc, st.pose.x, st.pose.y, w.progress_index);
        let trajectory = Trajectory::speeding_up_until(&w.path, &w.arc, s0, st.stamp, profile, w.robot.radius_m, until);
        let entry = Predicted { stamp: st.stamp, revision: w.revision, plan_id: w.plan_id.clone(), until, trajectory: trajectory.clone() };
        self.predicted.borrow_mut().insert(id.to_string(), entry);
        trajectory
    }

    /// Robot `id`, on its watch `w` and seen in `st`, as the robots that keep clear of it
    /// predict it until at least `until`: driving, from its speed up to its cruise speed
    /// ([`Tracker::driving`]); holding, or standing still though free to drive
    /// ([`Tracker::stands_still`]), braking to rest where it is ([`Tracker::held`]).
    pub(super) fn predicted(&self, id: &str, w: &Watch, st: &RobotState, until: f64) -> Trajectory {
        if matches!(w.hold, Hold::None) && !self.stands_still(id, st) {
            self.driving(id, w, st, until)
        } else {
            self.held(w, st)
        }
    }

    /// Whether robot `id`, seen in `st`, has stood still for [`STANDING_GRACE_S`] of world
    /// time or more. A robot is predicted by what it does, not by what it was told: one that
    /// waits for a new plan of its own, or has not taken up a `follow` (a client that was
    /// asking for a new plan ignores Replans meanwhile), stands where it is. Predicted as
    /// driving, it was driven into where it stood: ignored by the robots it yields to, and
    /// passed behind by the ones yielding to it (`fleet-large`).
    pub(crate) fn stands_still(&self, id: &str, st: &RobotState) -> bool {
        st.speed.abs() < STANDING_SPEED_MPS && self.standing_since.get(id).is_some_and(|since| st.stamp - since >= STANDING_GRACE_S)
    }

    /// Notes robot `id`'s state `st` for [`Tracker::stands_still`].
    pub(super) fn observe_standing(&mut self, id: &str, st: &RobotState) {
        if st.speed.abs() < STANDING_SPEED_MPS {
            let since = self.standing_since.entry(id.to_string()).or_insert(st.stamp);
            *since = since.min(st.stamp);
        } else {
            self.standing_since.remove(id);
        }
    }

    /// A robot that holds (told to wait or stop), seen in `st`: braking along its path at
    /// `brake_decel_mps2` from its last speed to rest, then standing
    /// ([`Trajectory::braking_along`]). Taken for standing at its last pose, a robot
    /// still rolling a third of a metre into a lane was driven into.
    pub(crate) fn held(&self, w: &Watch, st: &RobotState) -> Trajectory {
        let (s0, _, _) = project_onto_measured(&w.path, &w.arc, st.pose.x, st.pose.y, w.progress_index);
        Trajectory::braking_along(&w.path, &w.arc, s0, (st.pose.x, st.pose.y), st.stamp, st.speed.abs(), self.params.brake_decel_mps2, w.robot.radius_m)
    }

    /// A robot of radius `radius` that holds or stands, seen in `st`: braking to rest along
    /// the path it is watched on, `w` ([`Tracker::held`]), standing where it is when not
    /// watched on the plan it follows.
    pub(crate) fn coming_to_rest(&self, w: Option<&Watch>, st: &RobotState, radius: f64) -> Trajectory {
        w.map_or_else(|| Trajectory::stationary(st.pose.x, st.pose.y, radius), |w| self.held(w, st))
    }

    /// Robot `plan.robot_id`, last seen in `st`, as a mover when it is not predicted along
    /// its tracked `plan`, whatever its priority: gone silent, it stands where it was last
    /// seen until it reports again (or the service forgets it); following another plan than
    /// its tracked one, it is predicted by what it does ([`by_its_state`]).
    pub(crate) fn off_its_plan(&self, plan: &super::TrackedPlan, st: &RobotState) -> Option<Mover> {
        let radius = nomopp_proto::msg::RobotParams::radius_m(&plan.robot);
        let trajectory = if self.is_silent(&plan.robot_id) {
            Trajectory::stationary(st.pose.x, st.pose.y, radius)
        } else if follows_another_plan(st, plan) {
            by_its_state(st, radius)
        } else {
            return None;
        };
        Some(Mover { id: plan.robot_id.clone(), trajectory, needs_sensing: false })
    }

    /// Adds an obstacle's update to its track (or drops the track with the obstacle).
    pub(crate) fn observe_obstacle(&mut self, world: &dyn WorldView, map_id: &str, oid: &str) {
        let Some(o) = world.obstacle(map_id, oid) else {
            if let Some(tracks) = self.patrols.get_mut(map_id) {
                tracks.remove(oid);
                if tracks.is_empty() {
                    self.patrols.remove(map_id);
                }
            }
            return;
        };
        let sample = sample_of(&o);
        let tracks = self.patrols.entry(map_id.to_string()).or_default();
        match tracks.get_mut(oid) {
            Some(t) => t.observe(sample),
            None => {
                tracks.insert(oid.to_string(), PatrolTrack::new(sample));
            }
        }
    }

    /// Drops the tracks of obstacles the world no longer holds on `map_id`.
    pub(crate) fn forget_gone_obstacles(&mut self, world: &dyn WorldView, map_id: &str) {
        if let Some(tracks) = self.patrols.get_mut(map_id) {
            tracks.retain(|oid, _| world.obstacle(map_id, oid).is_some());
        }
        self.patrols.retain(|_, tracks| !tracks.is_empty());
    }

    /// An obstacle predicted until `until`: bouncing on its beat if its track shows it
    /// patrols one, else the contract's straight line.
    ///
    /// The world can be one update ahead of the track: the obstacle's newer state is in the
    /// world while its trigger still waits in the tracker's queue behind a robot's state.
    /// That update is taken into a copy of the track here (taking it again with its trigger
    /// changes nothing: it is not newer). Falling back to the straight line instead made the
    /// prediction of a patroller flip from one examination to the next, at 10 Hz each, and
    /// a robot drove into a crossing on the straight line's word that the mover was leaving.
    pub(crate) fn obstacle_trajectory(&self, map_id: &str, oid: &str, o: &Obstacle, until: f64) -> Trajectory {
        match self.patrols.get(map_id).and_then(|t| t.get(oid)) {
            Some(t) if self.params.predict_patrols && t.last_stamp() == o.stamp => t.trajectory(o.radius, until),
            Some(t) if self.params.predict_patrols && o.stamp > t.last_stamp() => {
                let mut ahead = t.clone();
                ahead.observe(sample_of(o));
                ahead.trajectory(o.radius, until)
            }
            _ => Trajectory::linear(o.x, o.y, o.vx, o.vy, o.stamp, o.radius),
        }
    }

    /// The obstacles on `map_id` as movers, predicted until `until`.
    pub(crate) fn obstacle_movers(&self, world: &dyn WorldView, map_id: &str, until: f64) -> Vec<Mover> {
        world
            .obstacles(map_id)
            .into_iter()
            .map(|(oid, o)| Mover { trajectory: self.obstacle_trajectory(map_id, &oid, &o, until), id: oid, needs_sensing: true })
            .collect()
    }

    /// The movers robot `id` must keep clear of until world time `until`: obstacles on its
    /// map, and the tracked robots it yields to, predicted along their plans (and a robot
    /// that yields to it but backs away from it near by, [`BACK_OFF_RANGE_M`], or drives
    /// ahead of it in its lane, [`Tracker::leads`]; one that holds, braking to rest), and
    /// the robots that follow no plan it watches ([`unwatched_robots`]). `me` is the robot's
    /// state being examined. With a `focus`, only that one mover.
    pub(crate) fn movers_for(&self, world: &dyn WorldView, id: &str, me: &RobotState, map_id: &str, until: f64, focus: Option<Focus<'_>>) -> Vec<Mover> {
        let obstacles = match focus {
            Some(Focus::Obstacle(f)) => world.obstacle(map_id, f).map(|o| vec![(f.to_string(), o)]).unwrap_or_default(),
            Some(Focus::Robot(_)) => Vec::new(),
            None => world.obstacles(map_id),
        };
        let mut movers: Vec<Mover> = obstacles
            .into_iter()
            .map(|(oid, o)| Mover { trajectory: self.obstacle_trajectory(map_id, &oid, &o, until), id: oid, needs_sensing: true })
            .collect();
        let others = match focus {
            Some(Focus::Obstacle(_)) => Vec::new(),
            Some(Focus::Robot(f)) => world.tracked_plan(f).into_iter().collect(),
            None => world.tracked_plans(),
        };
        for plan in others {
            let other = &plan.robot_id;
            if other.as_str() == id || plan.map_id != map_id {
                continue;
            }
            let Some(st) = world.robot_state(other) else { continue };
            if let Some(m) = self.off_its_plan(&plan, &st) {
                movers.push(m);
                continue;
            }
            let backing_off = || plan.backs_off_from.iter().any(|b| b == id) && within_back_off_range(me, &st);
            if yields_to(other, id) && !backing_off() {
                // A robot that yields to this one keeps out of its way and is not predicted
                // while it drives. One that holds still (waiting, or stopped for want of
                // anything better) stands where it is until told otherwise: an obstacle, or
                // the robot with priority drives into it (one following it down an aisle
                // did, in the fleet scenario). So does one that stands still though free to
                // drive ([`Tracker::stands_still`]), watched on the plan it follows or not.
                // One that backs away from this one near by is predicted along its plan
                // below: it is still in the way.
                let watched = self.watches.get(other).filter(|w| w.plan_id == plan.plan_id);
                if self.stands_still(other, &st) || watched.is_some_and(|w| !matches!(w.hold, Hold::None)) {
                    let radius = nomopp_proto::msg::RobotParams::radius_m(&plan.robot);
                    movers.push(Mover { id: other.clone(), trajectory: self.coming_to_rest(watched, &st, radius), needs_sensing: false });
                    continue;
                }
                // One that drives ahead of it in its lane is followed, predicted along its
                // plan below: ignored, a slower one ahead was caught up with to a few
                // centimetres, and driven into when it braked (`fleet-large`).
                if !self.leads(id, me, &st, nomopp_proto::msg::RobotParams::radius_m(&plan.robot)) {
                    continue;
                }
            }
            if matches!(focus, Some(Focus::Robot(f)) if f != other) {
                continue;
            }
            // The other robot's current revision if we watch it, else the plan it was given.
            let fallback;
            let w = match self.watches.get(other).filter(|w| w.plan_id == plan.plan_id) {
                Some(w) => w,
                None => {
                    fallback = Watch::of(&plan);
                    &fallback
                }
            };
            movers.push(Mover { id: other.clone(), trajectory: self.predicted(other, w, &st, until), needs_sensing: false });
        }
        if focus.is_none() {
            movers.extend(unwatched_robots(world, id, map_id));
        }
        movers
    }
}

/// Whether robot state `st` follows another plan than `plan`, its robot's tracked one.
fn follows_another_plan(st: &RobotState, plan: &super::TrackedPlan) -> bool {
    st.plan_id.as_deref().is_some_and(|p| p != plan.plan_id)
}

/// A robot that follows no plan the service watches, predicted as the others keep clear of
/// it: by what it does, as the contract predicts an obstacle. Straight on at its speed
/// along its heading, or standing where it is below [`STANDING_SPEED_MPS`].
pub(crate) fn by_its_state(st: &RobotState, radius: f64) -> Trajectory {
    if st.speed.abs() < STANDING_SPEED_MPS {
        return Trajectory::stationary(st.pose.x, st.pose.y, radius);
    }
    let (vx, vy) = (st.speed * st.pose.theta.cos(), st.speed * st.pose.theta.sin());
    Trajectory::linear(st.pose.x, st.pose.y, vx, vy, st.stamp, radius)
}

/// The robots on `map_id` other than `id` with a state and no tracked plan, as movers
/// everyone keeps clear of, whatever the priorities ([`by_its_state`], of the contract's
/// default radius): a robot whose first plan was refused stands at its start, one planned
/// elsewhere drives its own way. Left out, they were invisible to the fleet. A robot whose
/// state follows another plan than its tracked one (an answer it never took up) is
/// predicted the same way where its plan is looked at ([`Tracker::off_its_plan`]).
pub(crate) fn unwatched_robots(world: &dyn WorldView, id: &str, map_id: &str) -> Vec<Mover> {
    world
        .untracked_robots_on(map_id)
        .into_iter()
        .filter(|(other, _)| other != id)
        .map(|(other, st)| Mover { trajectory: by_its_state(&st, nomopp_proto::msg::RobotParams::DEFAULT_RADIUS_M), id: other, needs_sensing: false })
        .collect()
}

/// World seconds a shared prediction ([`Tracker::driving`]) is made past what was asked.
const PREDICTED_SLACK_S: f64 = 2.0;

/// A driving robot's prediction from one of its states, for the robots that yield to it.
#[derive(Debug, Clone)]
pub(crate) struct Predicted {
    /// The state's stamp.
    stamp: f64,
    /// The path revision and plan it was made on.
    revision: u32,
    plan_id: String,
    /// World time it reaches (it stands still after: never queried past this).
    until: f64,
    trajectory: Trajectory,
}

/// An obstacle's state as a patrol track's sample.
fn sample_of(o: &Obstacle) -> Sample {
    Sample { stamp: o.stamp, x: o.x, y: o.y, vx: o.vx, vy: o.vy }
}
