//! Predicted contacts: the earliest contact of the robot driving its path with any mover it
//! must keep clear of ([`earliest_conflict`], closed form per piece), and the box test that
//! rules most movers out before it ([`BroadPhase`]).
use super::types::{speed_profile, Conflict, Mover, ReplanParams, Watched};
use crate::predict::{first_contact, project_onto_measured, Contact, Trajectory};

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
        let keep = params.kept_radius(w.robot.radius_m);
        let me = Trajectory::speeding_up_until(w.path, w.arc, s0, w.stamp, speed_profile(w, params), keep, t1);
        Self::new(&me, w.stamp, t1)
    }

    fn new(me: &Trajectory, t0: f64, t1: f64) -> Self {
        Self::around(me.bounds(t0, t1), me.radius, t0, t1)
    }

    /// A robot whose centre stays in `centre_box` over `[t0, t1]`.
    pub(crate) fn around(centre_box: (f64, f64, f64, f64), r: f64, t0: f64, t1: f64) -> Self {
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
    // The robot's disc grown by the margin: contacts are predicted at that separation.
    let keep = params.kept_radius(w.robot.radius_m);
    let t_end = w.stamp + params.horizon_s;
    let me = Trajectory::speeding_up_until(w.path, w.arc, s0, w.stamp, speed_profile(w, params), keep, t_end);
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

