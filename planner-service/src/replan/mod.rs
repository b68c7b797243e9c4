//! NO-MOPP local replanning, the decision (paper section III.D.2-4, Algorithm 2): given a
//! tracked path, the robot's last state and what moves around it, is a collision predicted,
//! and if so: follow a repaired sub-path, wait, or stop.
//!
//! Pure and deterministic: every time is a world `stamp` passed in, nothing reads a clock,
//! and the sub-path search is handed in as a [`Repair`] so this module owns only the
//! decision. The steps, in the paper's order:
//! 1. **Sense** (III.D.3): only obstacles the robot's sensor sees count ([`Sensor::sees`]);
//!    other robots of the fleet are known through the service and always count.
//! 2. **Predict** (III.D.4, eqs. 7-10): the robot drives the rest of its path at its speed
//!    from its last state; each obstacle moves as predicted ([`predict::first_contact`],
//!    closed form). The earliest contact within `horizon_s` is the one acted on.
//! 3. **Decide**: no contact, nothing to do (a spurious replan is a defect). Contact and the
//!    obstacle at least `safety_distance_m` away (surface to surface): replan the sub-path
//!    from a point `lead` ahead of the robot to a rejoin point past the contact. Closer: wait
//!    until the conflict clears. Neither possible: stop.
//!
//! The sub-path search is a [`Repair`]: [`open_list::OpenListRepair`] (the paper's), and
//! [`window::WindowRepair`] (a local search). The service uses the window search: on the
//! case-study worlds the paper's repair found a detour in 8 of 25 dropped-box cases and
//! the window search in 25 of 25 (bench `repair`, docs/algorithms.md).
pub mod open_list;
pub mod window;

use crate::collision::Env;
use crate::geom::Pose;
use crate::predict::{cumulative_arc, first_contact, point_at_measured, project_onto_measured, Contact, Trajectory};
use crate::search::RobotModel;
use crate::sensing::Sensor;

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
    /// Whether the service predicts an obstacle seen patrolling back and forth on its beat
    /// ([`crate::patrol`]) rather than on its straight line. Default true.
    pub predict_patrols: bool,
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
            predict_patrols: true,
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

fn effective_speed(w: &Watched<'_>, params: &ReplanParams) -> f64 {
    if w.speed_mps > 0.05 {
        w.speed_mps
    } else if w.cruise_speed_mps > 0.0 {
        w.cruise_speed_mps
    } else {
        params.assumed_speed_mps
    }
}

/// The cheap first test of a contact search: the box the robot's disc sweeps over a time
/// window. A mover whose own swept box (exact, [`Trajectory::bounds`]) stays apart from it
/// cannot touch the robot in that window, so the closed-form search is skipped for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BroadPhase {
    t0: f64,
    t1: f64,
    /// The robot centre's box grown by its radius: `(min_x, min_y, max_x, max_y)`.
    swept: (f64, f64, f64, f64),
}

impl BroadPhase {
    /// What [`earliest_conflict`] predicts of the robot (its path from its last state, with
    /// the margin-grown disc), over the horizon and `extra_s` seconds more (and as much more
    /// path): a mover it rules out cannot conflict with the robot now, nor for `extra_s` of
    /// the robot's further driving along its path.
    pub fn for_robot(w: &Watched<'_>, params: &ReplanParams, extra_s: f64) -> Self {
        let (s0, _, _) = project_onto_measured(w.path, w.arc, w.pose.x, w.pose.y, w.progress_index);
        let t1 = w.stamp + params.horizon_s + extra_s.max(0.0);
        let speed = effective_speed(w, params);
        let keep = params.kept_radius(w.robot.radius_m);
        let me = Trajectory::along_measured_until(w.path, w.arc, s0, w.stamp, speed, keep, t1);
        Self::new(&me, w.stamp, t1)
    }

    fn new(me: &Trajectory, t0: f64, t1: f64) -> Self {
        Self::around(me.bounds(t0, t1), me.radius, t0, t1)
    }

    /// A robot whose centre stays in `centre_box` over `[t0, t1]`.
    fn around(centre_box: (f64, f64, f64, f64), r: f64, t0: f64, t1: f64) -> Self {
        let (x0, y0, x1, y1) = centre_box;
        BroadPhase { t0, t1, swept: (x0 - r, y0 - r, x1 + r, y1 + r) }
    }

    /// False only when `other` cannot touch the robot between `t0` and `t1`.
    pub fn may_meet(&self, other: &Trajectory) -> bool {
        let (x0, y0, x1, y1) = other.bounds(self.t0, self.t1);
        let r = other.radius;
        let b = self.swept;
        !(x1 + r < b.0 || y1 + r < b.1 || x0 - r > b.2 || y0 - r > b.3)
    }
}

/// The earliest predicted contact between the robot (driving its path) and any relevant
/// mover within the horizon.
pub fn earliest_conflict(w: &Watched<'_>, movers: &[Mover], params: &ReplanParams) -> Option<(Conflict, Contact, usize)> {
    let (s0, _, _) = project_onto_measured(w.path, w.arc, w.pose.x, w.pose.y, w.progress_index);
    let speed = effective_speed(w, params);
    // The robot's disc grown by the margin: contacts are predicted at that separation.
    let keep = params.kept_radius(w.robot.radius_m);
    let t_end = w.stamp + params.horizon_s;
    let me = Trajectory::along_measured_until(w.path, w.arc, s0, w.stamp, speed, keep, t_end);
    let mut best: Option<(Conflict, Contact, usize)> = None;
    for (i, m) in movers.iter().enumerate() {
        let (mx, my) = m.trajectory.position(w.stamp);
        if m.needs_sensing && !w.sensor.sees(&w.pose, mx, my, m.trajectory.radius) {
            continue;
        }
        let Some(c) = first_contact(&me, &m.trajectory, w.stamp, t_end) else { continue };
        if best.as_ref().is_some_and(|b| b.1.t <= c.t) {
            continue;
        }
        let distance_now_m = (mx - w.pose.x).hypot(my - w.pose.y) - w.robot.radius_m - m.trajectory.radius;
        let conflict = Conflict {
            mover_id: m.id.clone(),
            at: c.point(keep, m.trajectory.radius),
            time_to_collision_s: c.t - w.stamp,
            distance_now_m,
        };
        best = Some((conflict, c, i));
    }
    best
}

/// The shortest wait (a multiple of `wait_step_s`, up to the horizon) after which driving
/// the same path meets none of `movers` within the horizon, with the robot standing still
/// meanwhile. `None` if the robot would be hit while standing, or no wait within the
/// horizon clears the conflict.
pub fn wait_to_clear(w: &Watched<'_>, movers: &[Mover], params: &ReplanParams) -> Option<f64> {
    wait_or_why(w, movers, params, f64::INFINITY).ok()
}

/// Why no wait helps.
#[derive(Debug, Clone, Copy, PartialEq)]
enum NoWait {
    /// Braking to rest and standing, the robot would be hit at this world time.
    HitStanding(f64),
    /// Standing is safe, but no wait within the horizon clears the way.
    NeverClear,
}

/// As [`wait_to_clear`], with the drive after the wait checked only until the robot is
/// `s_clear` metres along its path (past the conflict the wait is for; what lies beyond is
/// decided when it comes near, with fresher predictions of those movers).
fn wait_or_why(w: &Watched<'_>, movers: &[Mover], params: &ReplanParams, s_clear: f64) -> Result<f64, NoWait> {
    let (s0, _, _) = project_onto_measured(w.path, w.arc, w.pose.x, w.pose.y, w.progress_index);
    let speed = effective_speed(w, params);
    let relevant: Vec<&Mover> = movers
        .iter()
        .filter(|m| {
            let (mx, my) = m.trajectory.position(w.stamp);
            !m.needs_sensing || w.sensor.sees(&w.pose, mx, my, m.trajectory.radius)
        })
        .collect();
    // Where the robot comes to rest: it drives on at its speed until the Replan reaches it
    // (`lag_s`), then brakes. The approach is modelled at constant speed over the same
    // distance (a little ahead of the braking robot, so on the safe side for what is ahead).
    let v = w.speed_mps.max(0.0);
    let lag = w.lag_s.max(0.0);
    let decel = params.brake_decel_mps2.max(0.1);
    let s_rest = s0 + v * lag + v * v / (2.0 * decel);
    let t_rest = w.stamp + if v > 0.0 { lag + v / (2.0 * decel) } else { 0.0 };
    let (rx, ry, _) = point_at_measured(w.path, w.arc, s_rest);
    let keep = params.kept_radius(w.robot.radius_m);
    let here = Trajectory::stationary(rx, ry, keep);
    let horizon_end = w.stamp + params.horizon_s;
    let steps = (params.horizon_s / params.wait_step_s).ceil() as usize;
    // Braking, standing and driving after any wait, the robot stays on the stretch of path
    // from `s0` to `s_far`, at times up to `t_last`: a mover whose box over those times stays
    // apart from that stretch's box takes no part in the search.
    // The drive after a wait is checked all the way to `s_clear`, not for a horizon's time
    // only: a contact near the horizon's end (a robot parked 9 m ahead) would otherwise drop
    // out of the check after any wait and be "cleared" by one wait step after another.
    let s_far = s_clear.max(s_rest);
    let drive_s = (s_far - s_rest) / speed.max(1e-3);
    let t_last = (w.stamp + lag + steps as f64 * params.wait_step_s).max(t_rest) + drive_s;
    let stretch = Trajectory::along_measured_until(w.path, w.arc, s0, 0.0, 1.0, keep, s_far - s0);
    let near = BroadPhase::around(stretch.bounds(0.0, s_far - s0), keep, w.stamp, t_last);
    let relevant: Vec<&Mover> = relevant.into_iter().filter(|m| near.may_meet(&m.trajectory)).collect();
    // Standing still is safe until the first mover would reach the robot on its way to rest
    // or where it stands.
    let approach = (v > 0.0).then(|| Trajectory::along_measured_until(w.path, w.arc, s0, w.stamp, v, keep, t_rest));
    let t_hit = relevant
        .iter()
        .filter_map(|m| {
            let on_way = approach.as_ref().and_then(|a| first_contact(a, &m.trajectory, w.stamp, t_rest)).map(|c| c.t);
            on_way.or_else(|| first_contact(&here, &m.trajectory, t_rest, horizon_end.max(t_rest)).map(|c| c.t))
        })
        .fold(f64::INFINITY, f64::min);
    // The mover that spoiled the last candidate wait is tried first on the next one.
    let mut last_bad = 0usize;
    for k in 1..=steps {
        let wait = k as f64 * params.wait_step_s;
        // The wait starts when the Replan reaches the robot; it drives on once at rest.
        let t_go = (w.stamp + lag + wait).max(t_rest);
        if t_go >= t_hit {
            return Err(if t_hit.is_finite() { NoWait::HitStanding(t_hit) } else { NoWait::NeverClear });
        }
        let t_check = t_go + drive_s;
        let me = Trajectory::along_measured_until(w.path, w.arc, s_rest, t_go, speed, keep, t_check);
        let hits = |m: &Mover| first_contact(&me, &m.trajectory, t_go, t_check).is_some();
        if relevant.get(last_bad).is_some_and(|m| hits(m)) {
            continue;
        }
        match relevant.iter().position(|m| hits(m)) {
            Some(i) => last_bad = i,
            None => return Ok(wait),
        }
    }
    Err(if t_hit.is_finite() { NoWait::HitStanding(t_hit) } else { NoWait::NeverClear })
}

/// Whether a trajectory stays where it is from `t0` over `span_s` (checked at five times, so
/// a patrol that comes back to its place is not taken for standing still).
fn stands_still(t: &Trajectory, t0: f64, span_s: f64) -> bool {
    let (x0, y0) = t.position(t0);
    (1..=4).all(|k| {
        let (x, y) = t.position(t0 + span_s * k as f64 / 4.0);
        (x - x0).hypot(y - y0) < 1e-3
    })
}

/// Index of the first pose at or after arc length `s` (the last pose if past the end).
fn index_at_or_after(arc: &[f64], s: f64) -> usize {
    arc.partition_point(|a| *a < s).min(arc.len().saturating_sub(1))
}

/// The full decision for one watched robot.
pub fn decide(env: &Env, w: &Watched<'_>, movers: &[Mover], params: &ReplanParams, repair: &dyn Repair) -> Decision {
    let Some((conflict, contact, _)) = earliest_conflict(w, movers, params) else { return Decision::Clear };
    let speed = effective_speed(w, params);
    let too_close = conflict.distance_now_m < params.safety_distance_m;
    // Where the conflict zone ends along the path: where the robot would be at contact, plus
    // both discs (the robot's with the margin). Repairs rejoin past it; waits are checked to it.
    let (s_contact, _, _) = project_onto_measured(w.path, w.arc, contact.a.0, contact.a.1, w.progress_index);
    let extent = params.kept_radius(w.robot.radius_m) + movers.iter().find(|m| m.id == conflict.mover_id).map_or(0.0, |m| m.trajectory.radius);
    let zone_end = s_contact + 2.0 * extent;
    if !too_close {
        if let Some(d) = try_repair(env, w, movers, params, repair, &conflict, zone_end, speed) {
            return d;
        }
    }
    // Neither a detour nor a wait keeps the margin. Judged on the bare discs (no margin):
    // a wait that still avoids contact, else driving on if that meets the mover later than
    // braking where it stands would, else stop.
    let lesser_evil = |conflict: Conflict, s_clear: f64| {
        let bare = ReplanParams { clearance_margin_m: 0.0, ..*params };
        let go_on = earliest_conflict(w, movers, &bare);
        // The mover stands still and driving on touches nothing: only the margin is given
        // up. Waiting would change nothing and the same conflict would ask for the same wait
        // when it ends (a robot passing a parked one was told to wait a step at a time, for
        // as long as it stayed). A mover that moves is waited for: the conflict may pass.
        let parked = movers.iter().find(|m| m.id == conflict.mover_id).is_some_and(|m| stands_still(&m.trajectory, w.stamp, params.horizon_s));
        let Some((_, go_on, _)) = go_on else {
            if parked {
                return Decision::Proceed { conflict };
            }
            return match wait_or_why(w, movers, &bare, s_clear) {
                Ok(wait_s) => Decision::Wait { conflict, wait_s },
                Err(_) => Decision::Proceed { conflict },
            };
        };
        let t_stand = match wait_or_why(w, movers, &bare, s_clear) {
            Ok(wait_s) => return Decision::Wait { conflict, wait_s },
            Err(NoWait::HitStanding(t)) => t,
            Err(NoWait::NeverClear) => f64::INFINITY,
        };
        let t_go_on = go_on.t;
        if t_go_on > t_stand + params.wait_step_s {
            Decision::Proceed { conflict }
        } else {
            Decision::Stop { conflict }
        }
    };
    // The wait is for this conflict: the drive after it is checked until the robot is past
    // the contact zone (as far as a repair would rejoin).
    let s_clear = zone_end + params.rejoin_margin_m;
    match wait_or_why(w, movers, params, s_clear) {
        Ok(wait_s) => Decision::Wait { conflict, wait_s },
        // Waiting does not help: swerving is the last resort.
        Err(_) if too_close => try_repair(env, w, movers, params, repair, &conflict, zone_end, speed).unwrap_or_else(|| lesser_evil(conflict, s_clear)),
        Err(_) => lesser_evil(conflict, s_clear),
    }
}

#[allow(clippy::too_many_arguments)]
fn try_repair(
    env: &Env,
    w: &Watched<'_>,
    movers: &[Mover],
    params: &ReplanParams,
    repair: &dyn Repair,
    conflict: &Conflict,
    zone_end: f64,
    speed: f64,
) -> Option<Decision> {
    let path = w.path;
    let (s0, _, _) = project_onto_measured(path, w.arc, w.pose.x, w.pose.y, w.progress_index);
    let lead = (speed * (params.reaction_s + w.lag_s.max(0.0))).max(params.min_lead_m);
    let from_index = index_at_or_after(w.arc, s0 + lead);
    let mut rejoin_margin = params.rejoin_margin_m;
    for _ in 0..3 {
        let rejoin_index = index_at_or_after(w.arc, zone_end + rejoin_margin).max(from_index + 1);
        if rejoin_index >= path.len() || from_index >= rejoin_index {
            return None;
        }
        let s_from = w.arc[from_index];
        let problem = RepairProblem {
            from: path[from_index],
            to: path[rejoin_index],
            t_from: w.stamp + (s_from - s0).max(0.0) / speed,
            speed_mps: speed,
            robot: w.robot,
            movers,
            clearance_margin_m: params.clearance_margin_m,
        };
        // No sub-path at all: a rejoin further on would only widen the same search.
        let sub = repair.repair(env, &problem)?;
        let mut new_path = Vec::with_capacity(path.len() + sub.len());
        new_path.extend_from_slice(&path[..from_index]);
        new_path.extend_from_slice(&sub);
        new_path.extend_from_slice(&path[rejoin_index + 1..]);
        // The whole new path must be clear from now on, not only the sub-path.
        let new_arc = cumulative_arc(&new_path);
        let check = Watched { path: &new_path, arc: &new_arc, progress_index: w.progress_index.min(from_index), ..*w };
        if earliest_conflict(&check, movers, params).is_none() {
            return Some(Decision::Follow {
                conflict: conflict.clone(),
                from_index,
                rejoin_index,
                subpath: sub,
                path: new_path,
            });
        }
        rejoin_margin *= 2.0;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::window::WindowRepair;
    use super::*;
    use crate::grid::OccupancyGrid;
    use std::sync::Arc;

    /// 30 x 12 m open floor at 0.1 m, robot driving +x along y = 6.
    fn floor() -> (Env, Vec<Pose>) {
        let g = OccupancyGrid::free(300, 120, 0.1, (0.0, 0.0)).unwrap();
        let path: Vec<Pose> = (0..=250).map(|i| Pose::new(2.0 + i as f64 * 0.1, 6.0, 0.0)).collect();
        (Env::new(Arc::new(g), false), path)
    }

    fn watched(path: &[Pose], stamp: f64) -> Watched<'_> {
        Watched {
            path,
            // Leaked: a test's few paths live as long as the test process anyway.
            arc: Box::leak(cumulative_arc(path).into_boxed_slice()),
            robot: RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 },
            sensor: Sensor { range_m: 10.0, fov_deg: 360.0 },
            cruise_speed_mps: 1.0,
            pose: path[0],
            speed_mps: 1.0,
            stamp,
            progress_index: 0,
            lag_s: 0.0,
        }
    }

    fn obstacle(id: &str, x: f64, y: f64, vx: f64, vy: f64, stamp: f64, r: f64) -> Mover {
        Mover { id: id.into(), trajectory: Trajectory::linear(x, y, vx, vy, stamp, r), needs_sensing: true }
    }

    /// Independent judge: step the robot along `path` at `speed` from `t0` every 10 ms and
    /// the obstacle by its own formula; the smallest centre distance minus both radii.
    fn min_separation(path: &[Pose], speed: f64, t0: f64, ob: (f64, f64, f64, f64, f64, f64), r: f64) -> f64 {
        let (ox, oy, vx, vy, stamp, or) = ob;
        let mut cum = vec![0.0];
        for w in path.windows(2) {
            let d = ((w[1].x - w[0].x).powi(2) + (w[1].y - w[0].y).powi(2)).sqrt();
            cum.push(cum.last().copied().unwrap_or(0.0) + d);
        }
        let total = *cum.last().unwrap();
        let mut best = f64::INFINITY;
        let mut k = 0usize;
        let mut t = t0;
        loop {
            let s = ((t - t0) * speed).min(total);
            while k + 1 < cum.len() - 1 && cum[k + 1] < s {
                k += 1;
            }
            let seg = (cum[k + 1] - cum[k]).max(1e-12);
            let u = ((s - cum[k]) / seg).clamp(0.0, 1.0);
            let (x, y) = (path[k].x + u * (path[k + 1].x - path[k].x), path[k].y + u * (path[k + 1].y - path[k].y));
            let (px, py) = (ox + vx * (t - stamp), oy + vy * (t - stamp));
            best = best.min(((x - px).powi(2) + (y - py).powi(2)).sqrt() - r - or);
            if s >= total && t > t0 + 40.0 {
                break;
            }
            t += 0.01;
            if t > t0 + 60.0 {
                break;
            }
        }
        best
    }

    #[test]
    fn a_parallel_far_obstacle_changes_nothing() {
        let (env, path) = floor();
        let w = watched(&path, 0.0);
        let movers = [obstacle("o", 2.0, 8.0, 1.0, 0.0, 0.0, 0.4)];
        assert_eq!(decide(&env, &w, &movers, &ReplanParams::default(), &WindowRepair::default()), Decision::Clear);
    }

    #[test]
    fn a_crossing_obstacle_gets_a_detour_that_keeps_the_discs_apart() {
        let (env, path) = floor();
        let w = watched(&path, 10.0);
        // Crosses the path at x = 9 going down, reaching y = 6 at t = 17: the robot is there too.
        let ob = (9.0, 9.5, 0.0, -0.5, 10.0, 0.4);
        let movers = [obstacle("o", ob.0, ob.1, ob.2, ob.3, ob.4, ob.5)];
        let before = min_separation(&path, 1.0, 10.0, ob, 0.3);
        assert!(before < 0.0, "the old path must collide for this test to mean anything: {before}");
        match decide(&env, &w, &movers, &ReplanParams::default(), &WindowRepair::default()) {
            Decision::Follow { path: new_path, from_index, rejoin_index, subpath, conflict } => {
                assert_eq!(conflict.mover_id, "o");
                assert!(conflict.time_to_collision_s > 0.0 && conflict.time_to_collision_s < 10.0);
                assert_eq!(subpath.first(), Some(&path[from_index]));
                assert_eq!(subpath.last(), Some(&path[rejoin_index]));
                let after = min_separation(&new_path, 1.0, 10.0, ob, 0.3);
                assert!(after > 0.0, "the new path still meets the obstacle: {after}");
                assert!(env.first_blocked_segment(&new_path, 0.3).is_none());
            }
            other => {
                // Waiting is also a correct answer if it keeps them apart.
                let Decision::Wait { wait_s, .. } = other else { panic!("expected follow or wait, got {other:?}") };
                assert!(wait_s > 0.0);
            }
        }
    }

    /// Independent judge for a robot that drives on at `v` for `lag` seconds from `t0`,
    /// brakes at `decel` to rest, stands until `t0 + lag + wait`, then drives at `v` again:
    /// stepped every 10 ms along `path`, the smallest surface distance to the obstacle.
    fn min_separation_braking(path: &[Pose], v: f64, t0: f64, lag: f64, decel: f64, wait: f64, ob: (f64, f64, f64, f64, f64, f64), r: f64) -> f64 {
        let (ox, oy, vx, vy, stamp, or) = ob;
        let t_brake = v / decel;
        let s_rest = v * lag + v * v / (2.0 * decel);
        let s_at = |dt: f64| {
            if dt <= lag {
                v * dt
            } else if dt <= lag + t_brake {
                let u = dt - lag;
                v * lag + v * u - 0.5 * decel * u * u
            } else if dt <= lag + wait.max(t_brake) {
                s_rest
            } else {
                s_rest + v * (dt - lag - wait.max(t_brake))
            }
        };
        let mut best = f64::INFINITY;
        let mut t = t0;
        while t < t0 + 30.0 {
            let (x, y, _) = crate::predict::point_at_arc_length(path, s_at(t - t0));
            let (px, py) = (ox + vx * (t - stamp), oy + vy * (t - stamp));
            best = best.min(((x - px).powi(2) + (y - py).powi(2)).sqrt() - r - or);
            t += 0.01;
        }
        best
    }

    #[test]
    fn a_close_crossing_obstacle_makes_the_robot_wait_long_enough() {
        let (env, path) = floor();
        let w = watched(&path, 0.0);
        // 0.84 m (surface to surface) ahead-left, crossing the path at 0.5 m/s: too close to swerve.
        let ob = (3.2, 6.8, 0.0, -0.5, 0.0, 0.3);
        let movers = [obstacle("o", ob.0, ob.1, ob.2, ob.3, ob.4, ob.5)];
        assert!(min_separation(&path, 1.0, 0.0, ob, 0.3) < 0.0, "the old plan must collide");
        let params = ReplanParams::default();
        match decide(&env, &w, &movers, &params, &WindowRepair::default()) {
            Decision::Wait { wait_s, conflict } => {
                assert!(conflict.distance_now_m < params.safety_distance_m);
                // Brake to rest, stand until wait_s, then drive: the independent judge must agree.
                let sep = min_separation_braking(&path, 1.0, 0.0, 0.0, params.brake_decel_mps2, wait_s, ob, 0.3);
                assert!(sep > 0.0, "braking, standing or driving after the wait it meets the obstacle: {sep}");
            }
            other => panic!("expected wait, got {other:?}"),
        }
    }

    #[test]
    fn a_wait_counts_the_ground_covered_before_the_replan_arrives() {
        let (env, path) = floor();
        // 0.98 m ahead-left, crossing the path at x = 3.3 at t = 1.8: told at once the robot
        // stops short of it; told 0.4 s late it would stop in its way.
        let ob = (3.3, 6.9, 0.0, -0.5, 0.0, 0.3);
        let movers = [obstacle("o", ob.0, ob.1, ob.2, ob.3, ob.4, ob.5)];
        let params = ReplanParams::default();
        let on_time = match decide(&env, &watched(&path, 0.0), &movers, &params, &WindowRepair::default()) {
            Decision::Wait { wait_s, .. } => wait_s,
            other => panic!("expected wait, got {other:?}"),
        };
        let judge = |lag: f64, wait: f64| min_separation_braking(&path, 1.0, 0.0, lag, params.brake_decel_mps2, wait, ob, 0.3);
        assert!(judge(0.0, on_time) > 0.0);
        assert!(judge(0.4, on_time) < 0.0, "the late case must matter for this test to mean anything");
        let late = Watched { lag_s: 0.4, ..watched(&path, 0.0) };
        match decide(&env, &late, &movers, &params, &WindowRepair::default()) {
            Decision::Wait { wait_s, .. } => assert!(judge(0.4, wait_s) > 0.0, "a late wait of {wait_s} s meets the obstacle"),
            Decision::Follow { from_index, path: new_path, .. } => {
                // A detour starts past where the robot is when the Replan lands (poses 0.1 m apart).
                assert!(from_index as f64 * 0.1 >= 1.0 * (params.reaction_s + 0.4) - 1e-6, "detour starts at index {from_index}");
                assert!(min_separation(&new_path, 1.0, 0.0, ob, 0.3) > 0.0);
            }
            // Neither waits nor detours; driving on is judged in its own test below.
            Decision::Stop { .. } | Decision::Proceed { .. } => {}
            Decision::Clear => panic!("a crossing obstacle on the path is not clear"),
        }
    }

    #[test]
    fn a_robot_that_would_be_hit_standing_drives_on() {
        let (env, path) = floor();
        // Standing at the start; something fast comes up from behind along the path, 0.8 m
        // away: standing it is hit in 0.4 s, driving on at 1 m/s only after 1.2 s.
        let w = Watched { speed_mps: 0.0, ..watched(&path, 0.0) };
        let movers = [obstacle("o", 0.6, 6.0, 1.5, 0.0, 0.0, 0.3)];
        match decide(&env, &w, &movers, &ReplanParams::default(), &WindowRepair::default()) {
            Decision::Proceed { conflict } | Decision::Follow { conflict, .. } => assert_eq!(conflict.mover_id, "o"),
            other => panic!("standing still is the worst choice here, got {other:?}"),
        }
        // The same mover standing still behind the robot is no reason to move at all.
        let parked = [obstacle("o", 0.6, 6.0, 0.0, 0.0, 0.0, 0.3)];
        assert_eq!(decide(&env, &w, &parked, &ReplanParams::default(), &WindowRepair::default()), Decision::Clear);
    }

    #[test]
    fn a_stationary_obstacle_on_the_path_gets_a_detour() {
        let (env, path) = floor();
        let w = watched(&path, 0.0);
        let movers = [obstacle("box", 12.0, 6.0, 0.0, 0.0, 0.0, 0.5)];
        match decide(&env, &w, &movers, &ReplanParams::default(), &WindowRepair::default()) {
            Decision::Follow { path: new_path, .. } => {
                let d = new_path
                    .iter()
                    .map(|p| ((p.x - 12.0).powi(2) + (p.y - 6.0).powi(2)).sqrt())
                    .fold(f64::INFINITY, f64::min);
                assert!(d > 0.8, "detour passes {d} m from the box centre");
                assert_eq!(new_path.last(), path.last());
            }
            other => panic!("expected follow, got {other:?}"),
        }
    }

    #[test]
    fn an_obstacle_behind_a_narrow_view_is_ignored_until_seen() {
        let (env, path) = floor();
        let mut w = watched(&path, 0.0);
        w.sensor = Sensor { range_m: 10.0, fov_deg: 90.0 };
        // Coming from behind-left, fast, to cross in front later: not in view now.
        let movers = [obstacle("o", 0.5, 8.0, 1.2, -0.35, 0.0, 0.3)];
        assert!(earliest_conflict(&w, &movers, &ReplanParams::default()).is_none());
        w.sensor.fov_deg = 360.0;
        assert!(earliest_conflict(&w, &movers, &ReplanParams::default()).is_some());
        let _ = env;
    }

    /// Finds no sub-path ever: for decisions where no detour exists.
    struct NoDetour;
    impl Repair for NoDetour {
        fn repair(&self, _: &Env, _: &RepairProblem<'_>) -> Option<Vec<Pose>> {
            None
        }
    }

    #[test]
    fn passing_a_parked_mover_inside_the_margin_is_driven_not_waited_for() {
        let (env, path) = floor();
        let w = watched(&path, 0.0);
        let params = ReplanParams::default();
        // Parked beside the path 8 m ahead: the discs pass 5 cm apart, inside the margin.
        let gap = 0.5 * params.clearance_margin_m;
        let movers = [obstacle("parked", 10.0, 6.0 + 0.3 + 0.2 + gap, 0.0, 0.0, 0.0, 0.2)];
        assert!(earliest_conflict(&w, &movers, &params).is_some(), "the margin must be broken for this test to mean anything");
        assert!(min_separation(&path, 1.0, 0.0, (10.0, 6.0 + 0.5 + gap, 0.0, 0.0, 0.0, 0.2), 0.3) > 0.0);
        // No detour keeps the margin and waiting cannot change it: drive on (it used to be
        // a one-step wait, asked again when it ended, for as long as the mover stayed).
        match decide(&env, &w, &movers, &params, &NoDetour) {
            Decision::Proceed { conflict } => assert_eq!(conflict.mover_id, "parked"),
            other => panic!("expected proceed, got {other:?}"),
        }
    }

    #[test]
    fn a_blocked_corridor_with_nothing_to_wait_for_is_stop() {
        // A 1.2 m-wide corridor with a box parked in it: no detour, waiting never clears it.
        let mut g = OccupancyGrid::free(300, 40, 0.1, (0.0, 0.0)).unwrap();
        for cx in 0..300 {
            for cy in 0..40 {
                if !(14..26).contains(&cy) {
                    g.set(cx, cy, 100);
                }
            }
        }
        let env = Env::new(Arc::new(g), false);
        let path: Vec<Pose> = (0..=250).map(|i| Pose::new(2.0 + i as f64 * 0.1, 2.0, 0.0)).collect();
        let w = watched(&path, 0.0);
        let movers = [obstacle("box", 10.0, 2.0, 0.0, 0.0, 0.0, 0.4)];
        assert!(matches!(
            decide(&env, &w, &movers, &ReplanParams::default(), &WindowRepair::default()),
            Decision::Stop { .. }
        ));
    }
}
