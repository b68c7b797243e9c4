//! Itineraries timed against others, judged by stepping both discs in time (not by the
//! schedule's own interval arithmetic).
use super::*;
use crate::predict::cumulative_arc;

/// A straight path from `from` to `to`, poses `step` metres apart or less, headed along it.
pub(crate) fn line(from: (f64, f64), to: (f64, f64), step: f64) -> Vec<Pose> {
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let n = ((dx.hypot(dy)) / step).ceil() as usize;
    let th = dy.atan2(dx);
    (0..=n).map(|i| Pose::new(from.0 + dx * i as f64 / n as f64, from.1 + dy * i as f64 / n as f64, th)).collect()
}

/// Paths joined end to start (each joint pose once).
pub(crate) fn joined(parts: &[Vec<Pose>]) -> Vec<Pose> {
    let mut out: Vec<Pose> = Vec::new();
    for p in parts {
        let skip = usize::from(!out.is_empty());
        out.extend_from_slice(&p[skip..]);
    }
    out
}

const ME: Mover = Mover { radius_m: 0.3, margin_m: 0.1, cruise_mps: 1.0, speed_mps: 1.0, decel_mps2: 1.5, lag_s: 0.0 };

/// Smallest surface-to-surface gap of two discs over `[t0, t1]`, stepped every 10 ms.
fn closest(a: &Trajectory, b: &Trajectory, t0: f64, t1: f64) -> f64 {
    let mut best = f64::INFINITY;
    let mut t = t0;
    while t <= t1 {
        let (p, q) = (a.position(t), b.position(t));
        best = best.min((p.0 - q.0).hypot(p.1 - q.1) - a.radius - b.radius);
        t += 0.01;
    }
    best
}

#[test]
fn a_crossing_robot_is_waited_for_at_a_safe_point() {
    // The other drives north across x = 10 and reaches y = 0 when this one would.
    let other_path = line((10.0, -10.0), (10.0, 10.0), 0.1);
    let other = Trajectory::along_path(&other_path, 0.0, 0.0, 1.0, 0.3);
    let path = line((0.0, 0.0), (20.0, 0.0), 0.1);
    let arc = cumulative_arc(&path);
    let timed = time_along(&path, &arc, 0.0, 0.0, &ME, &[&other]).unwrap();
    assert_eq!(timed.waits.len(), 1, "{:?}", timed.waits);
    let w = &timed.waits[0];
    assert_eq!(w.for_other, Some(0));
    assert!(w.x < 10.0 - 0.6, "it waits before the crossing, at x = {}", w.x);
    let gap = closest(&timed.trajectory, &other, 0.0, 60.0);
    assert!(gap > 0.0, "they touch: {gap}");
    // Without the wait it would have hit.
    let unscheduled = Trajectory::along_path(&path, 0.0, 0.0, 1.0, 0.3);
    assert!(closest(&unscheduled, &other, 0.0, 60.0) < 0.0);
    // It reaches its goal and parks.
    assert!((timed.trajectory.position(1e3).0 - 20.0).abs() < 1e-6);
}

#[test]
fn a_robot_merging_into_a_lane_waits_outside_it_and_follows_behind() {
    // The other drives east along y = 0 from x = 0 to 30 and parks there.
    let lane = line((0.0, 0.0), (30.0, 0.0), 0.1);
    let other = Trajectory::along_path(&lane, 0.0, 0.0, 1.0, 0.3);
    // This one comes down from y = 6 to the lane at x = 10, then east to x = 25.
    let path = joined(&[line((10.0, 6.0), (10.0, 0.0), 0.1), line((10.0, 0.0), (25.0, 0.0), 0.1)]);
    let arc = cumulative_arc(&path);
    let timed = time_along(&path, &arc, 0.0, 4.0, &ME, &[&other]).unwrap();
    assert!(!timed.waits.is_empty());
    assert!(timed.waits.iter().all(|w| w.y > 0.6 + 0.1), "waits inside the lane: {:?}", timed.waits);
    assert!(closest(&timed.trajectory, &other, 4.0, 80.0) > 0.0);
}

#[test]
fn a_goal_the_other_parks_on_is_no_schedule() {
    let other_path = line((0.0, 5.0), (10.0, 0.0), 0.1);
    let other = Trajectory::along_path(&other_path, 0.0, 0.0, 2.0, 0.3);
    let path = line((20.0, 0.0), (10.0, 0.0), 0.1);
    let arc = cumulative_arc(&path);
    assert!(matches!(time_along(&path, &arc, 0.0, 0.0, &ME, &[&other]), Err(Unscheduled::Blocked(Some(0)))));
}

#[test]
fn standing_where_the_other_is_about_to_pass_is_in_the_way() {
    // This one stands on the other's lane, facing along it, and its own way runs into it.
    let lane = line((0.0, 0.0), (30.0, 0.0), 0.1);
    let other = Trajectory::along_path(&lane, 0.0, 0.0, 1.0, 0.3);
    let path = line((5.0, 0.0), (0.5, 0.0), 0.1);
    let arc = cumulative_arc(&path);
    let still = Mover { speed_mps: 0.0, ..ME };
    let r = time_along(&path, &arc, 0.0, 0.0, &still, &[&other]).err();
    assert!(matches!(r, Some(Unscheduled::InTheWay(Some(0)) | Unscheduled::Blocked(Some(0)))), "{r:?}");
    // Standing where it is until the other has gone by, then driving: not on the lane.
    let clear_path = line((5.0, 2.0), (0.5, 2.0), 0.1);
    let arc = cumulative_arc(&clear_path);
    assert!(time_along(&clear_path, &arc, 0.0, 0.0, &still, &[&other]).is_ok());
}

#[test]
fn ranks_are_first_come_first_served_and_kept_by_a_replan_to_the_same_goal() {
    let mut s = Schedule::default();
    let t = Trajectory::stationary(0.0, 0.0, 0.3);
    s.mission("b", "m", (10.0, 0.0), 1.0, t.clone());
    s.mission("a", "m", (5.0, 5.0), 2.0, t.clone());
    assert!(s.gives_way("a", "b") && !s.gives_way("b", "a"), "the earlier mission has the right of way");
    s.mission("b", "m", (10.3, 0.2), 9.0, t.clone());
    assert!(s.gives_way("a", "b"), "a re-plan to the same goal keeps its rank");
    s.mission("b", "m", (30.0, 0.0), 9.0, t.clone());
    assert!(s.gives_way("b", "a"), "a new mission starts at the back");
    // Promotion, refused back within the cooldown.
    assert!(s.promote("b", "a", 10.0, 5.0));
    assert!(s.gives_way("a", "b"));
    assert!(!s.promote("a", "b", 11.0, 5.0));
    // A parked robot is a fixed obstacle to everyone.
    s.set("a", t.clone(), Vec::new(), true, true);
    assert!(s.gives_way("b", "a"));
    assert_eq!(s.right_of_way("b").len(), 1);
}
