//! The wait search: the shortest wait, in steps of `wait_step_s`, after which driving on
//! meets no mover, given where the robot comes to rest when told to wait and that it must
//! not be hit while it stands.
use super::conflict::BroadPhase;
use super::types::{setting_off, Mover, ReplanParams, Watched};
use crate::predict::{first_contact, point_at_measured, project_onto_measured, Trajectory};

/// The shortest wait (a multiple of `wait_step_s`, up to the horizon, and no shorter than
/// the robot takes to brake to rest) after which driving the same path, setting off from
/// rest, meets none of `movers` within the horizon, with the robot standing still
/// meanwhile. `None` if the robot would be hit while standing, or no wait within the
/// horizon clears the conflict.
pub fn wait_to_clear(w: &Watched<'_>, movers: &[Mover], params: &ReplanParams) -> Option<f64> {
    wait_or_why(w, movers, params, f64::INFINITY).ok()
}

/// Why no wait helps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum NoWait {
    /// Braking to rest and standing, the robot would be hit at this world time.
    HitStanding(f64),
    /// Standing is safe, but no wait within the horizon clears the way.
    NeverClear,
}

/// As [`wait_to_clear`], with the drive after the wait checked only until the robot is
/// `s_clear` metres along its path (past the conflict the wait is for; what lies beyond is
/// decided when it comes near, with fresher predictions of those movers).
pub(crate) fn wait_or_why(w: &Watched<'_>, movers: &[Mover], params: &ReplanParams, s_clear: f64) -> Result<f64, NoWait> {
    let (s0, _, _) = project_onto_measured(w.path, w.arc, w.pose.x, w.pose.y, w.progress_index);
    // After the wait it sets off from rest and speeds up to its cruise speed.
    let drive = setting_off(w, params);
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
    let decel = params.brake_decel_mps2.max(crate::predict::MIN_BRAKE_DECEL_MPS2);
    let s_rest = s0 + crate::predict::stopping_distance(v, lag, decel);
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
    let drive_s = drive.time_for(s_far - s_rest).min(1e6);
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
    // A wait ends no sooner than the car is at rest (`v / decel` of braking): a shorter one
    // is a slow-down this model does not describe (the car would set off again from the
    // speed it had braked to, not from rest at `s_rest`, and be further on, sooner, than
    // judged here). Told to wait 0.25 s in a crossing, a car braking from 1 m/s was still
    // rolling into the crossing when the wait ended, and was stopped there.
    let k_min = ((v / decel) / params.wait_step_s - 1e-9).ceil().max(1.0) as usize;
    for k in k_min..=steps.max(k_min) {
        let wait = k as f64 * params.wait_step_s;
        // The wait starts when the Replan reaches the robot; it drives on once at rest.
        let t_go = (w.stamp + lag + wait).max(t_rest);
        if t_go >= t_hit {
            return Err(if t_hit.is_finite() { NoWait::HitStanding(t_hit) } else { NoWait::NeverClear });
        }
        let t_check = t_go + drive_s;
        let me = Trajectory::speeding_up_until(w.path, w.arc, s_rest, t_go, drive, keep, t_check);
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
pub(crate) fn stands_still(t: &Trajectory, t0: f64, span_s: f64) -> bool {
    let (x0, y0) = t.position(t0);
    (1..=4).all(|k| {
        let (x, y) = t.position(t0 + span_s * k as f64 / 4.0);
        (x - x0).hypot(y - y0) < 1e-3
    })
}

