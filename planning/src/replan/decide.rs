//! The decision for one watched robot: no conflict, nothing to do; a far conflict, a
//! repaired sub-path; a near one, a wait; neither keeping the margin, the lesser evil on the
//! bare discs (wait, drive on, or stop).
use super::conflict::earliest_conflict;
use super::types::{effective_speed, Conflict, Decision, Mover, Repair, RepairProblem, ReplanParams, Watched};
use super::wait::{stands_still, wait_or_why, NoWait};
use crate::collision::Env;
use crate::predict::{cumulative_arc, project_onto_measured};
use nomopp_proto::msg::Direction;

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
        // The repair drives forward: a stretch with a backward segment (or a cusp) stays.
        if w.directions.is_some_and(|d| d.get(from_index..=rejoin_index).is_some_and(|s| s.iter().any(|x| *x == Direction::Reverse))) {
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
        let new_dirs = w.directions.map(|d| splice_directions(d, from_index, rejoin_index, sub.len()));
        let check = Watched { path: &new_path, arc: &new_arc, progress_index: w.progress_index.min(from_index), directions: new_dirs.as_deref(), ..*w };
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

/// The directions of a path spliced at `[from, rejoin]` with `sub_len` forward poses.
pub fn splice_directions(old: &[Direction], from: usize, rejoin: usize, sub_len: usize) -> Vec<Direction> {
    let mut d = old[..from.min(old.len())].to_vec();
    d.extend(std::iter::repeat_n(Direction::Forward, sub_len));
    d.extend_from_slice(old.get(rejoin + 1..).unwrap_or(&[]));
    d
}
