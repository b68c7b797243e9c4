//! The tracker on a hand-built world, driven by a manual clock: every decision here is
//! deterministic. Each outcome is judged by stepping geometry in the test, not by the
//! tracker's own prediction.
use super::*;
use crate::grid::OccupancyGrid;
use nomopp_proto::msg::{Obstacle, PlannerKind, RobotParams, RobotState};
use std::collections::BTreeMap;
use std::sync::Mutex;

/// A world held in plain maps: what the service's world holds, without the service.
#[derive(Default)]
struct TestWorld {
    maps: Mutex<BTreeMap<String, Arc<MapVersion>>>,
    obstacles: Mutex<BTreeMap<(String, String), Obstacle>>,
    robots: Mutex<BTreeMap<String, RobotState>>,
    tracked: Mutex<BTreeMap<String, Arc<TrackedPlan>>>,
}

impl TestWorld {
    fn put_map(&self, id: &str, grid: OccupancyGrid) {
        let mut maps = self.maps.lock().unwrap();
        let version = maps.len() as u64 + 1;
        maps.insert(id.into(), Arc::new(MapVersion::build(id.into(), version, grid)));
    }
    fn map_version(&self, id: &str) -> Option<u64> {
        self.maps.lock().unwrap().get(id).map(|m| m.version)
    }
    fn put_obstacle(&self, map_id: &str, id: &str, o: Obstacle) {
        self.obstacles.lock().unwrap().insert((map_id.into(), id.into()), o);
    }
    fn remove_obstacle(&self, map_id: &str, id: &str) {
        self.obstacles.lock().unwrap().remove(&(map_id.to_string(), id.to_string()));
    }
    fn put_robot_state(&self, id: &str, st: RobotState) {
        self.robots.lock().unwrap().insert(id.into(), st);
    }
    fn track(&self, plan: TrackedPlan) {
        self.tracked.lock().unwrap().insert(plan.robot_id.clone(), Arc::new(plan));
    }
}

impl WorldView for TestWorld {
    fn robot_state(&self, robot_id: &str) -> Option<RobotState> {
        self.robots.lock().unwrap().get(robot_id).cloned()
    }
    fn tracked_plan(&self, robot_id: &str) -> Option<Arc<TrackedPlan>> {
        self.tracked.lock().unwrap().get(robot_id).cloned()
    }
    fn tracked_plans(&self) -> Vec<Arc<TrackedPlan>> {
        self.tracked.lock().unwrap().values().cloned().collect()
    }
    fn tracked_robots_on(&self, map_id: &str) -> Vec<String> {
        self.tracked.lock().unwrap().values().filter(|p| p.map_id == map_id).map(|p| p.robot_id.clone()).collect()
    }
    fn untracked_robots_on(&self, map_id: &str) -> Vec<(String, RobotState)> {
        let tracked = self.tracked.lock().unwrap();
        let mut v: Vec<(String, RobotState)> =
            self.robots.lock().unwrap().iter().filter(|(id, st)| st.map_id == map_id && !tracked.contains_key(*id)).map(|(id, st)| (id.clone(), st.clone())).collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }
    fn obstacle(&self, map_id: &str, obstacle_id: &str) -> Option<Obstacle> {
        self.obstacles.lock().unwrap().get(&(map_id.to_string(), obstacle_id.to_string())).copied()
    }
    fn obstacles(&self, map_id: &str) -> Vec<(String, Obstacle)> {
        self.obstacles.lock().unwrap().iter().filter(|((m, _), _)| m == map_id).map(|((_, o), v)| (o.clone(), *v)).collect()
    }
    fn map(&self, map_id: &str) -> Option<Arc<MapVersion>> {
        self.maps.lock().unwrap().get(map_id).cloned()
    }
}

/// A tracker on a manual clock that stands still (decisions take no service time).
fn tracker(params: ReplanParams) -> Tracker {
    Tracker::new(params, Arc::new(ManualClock::at(0.0)))
}

/// The decision parameters with the reactive coordination of fleets.
fn reactive() -> ReplanParams {
    ReplanParams { coordination: crate::replan::Coordination::Reactive, ..ReplanParams::default() }
}


/// Tracks `path` as plan `plan_id` of `robot_id` on the current version of `map_id`.
fn track(world: &TestWorld, robot_id: &str, plan_id: &str, map_id: &str, path: &[Pose]) {
    world.track(TrackedPlan {
            plan_id: plan_id.into(),
            robot_id: robot_id.into(),
            map_id: map_id.into(),
            map_version: world.map_version(map_id).unwrap(),
            planner: PlannerKind::HybridAstar,
            path: Arc::new(path.to_vec()),
            robot: RobotParams::default(),
            allow_unknown: false,
            stamp: None,
            directions: None,
            backs_off_from: Vec::new(),
        });
}

fn world_with_robot(path: &[Pose]) -> TestWorld {
    let world = TestWorld::default();
    world.put_map("floor", OccupancyGrid::free(300, 120, 0.1, (0.0, 0.0)).unwrap());
    track(&world, "r1", "p1", "floor", path);
    world
}

fn state(x: f64, stamp: f64) -> RobotState {
    RobotState { map_id: "floor".into(), pose: Pose::new(x, 6.0, 0.0), speed: 1.0, stamp, plan_id: Some("p1".into()), session: None }
}

/// A path down x = `x` from y = 12 to y = 1, across [`straight`] at y = 6 (pose 60).
fn down_across(x: f64) -> Vec<Pose> {
    (0..=110).map(|i| Pose::new(x, 12.0 - i as f64 * 0.1, -std::f64::consts::FRAC_PI_2)).collect()
}

fn straight() -> Vec<Pose> {
    (0..=250).map(|i| Pose::new(2.0 + i as f64 * 0.1, 6.0, 0.0)).collect()
}

/// The stepped judge of a Replan `r` to a robot seen at `at`, driving at 1 m/s along its
/// heading, that must keep off a robot at rest at `centre`: a new path keeps more than two
/// radii off it; a wait or a stop brings the robot to rest (braking at the tracker's
/// deceleration, 0.1 s late) more than two radii from it.
fn assert_keeps_off(r: &Replan, at: Pose, centre: (f64, f64)) {
    let two_radii = 2.0 * RobotParams::default().radius_m();
    if r.action == ReplanAction::Follow {
        let gap = r.path.iter().map(|p| (p.x - centre.0).hypot(p.y - centre.1)).fold(f64::INFINITY, f64::min);
        assert!(gap > two_radii, "the detour passes {gap} m from the centre of the robot at rest");
    } else {
        let d = crate::predict::stopping_distance(1.0, 0.1, ReplanParams::default().brake_decel_mps2);
        let gap = (at.x + d * at.theta.cos() - centre.0).hypot(at.y + d * at.theta.sin() - centre.1);
        assert!(gap > two_radii, "{:?}: at rest {gap} m from the centre of the robot at rest", r.action);
    }
}

#[test]
fn nothing_is_pushed_while_nothing_threatens() {
    let path = straight();
    let world = world_with_robot(&path);
    let mut t = tracker(ReplanParams::default());
    world.put_robot_state("r1", state(2.0, 0.0));
    assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
    let far = Obstacle { x: 10.0, y: 10.0, radius: 0.3, vx: 1.0, vy: 0.0, stamp: 0.0 };
    world.put_obstacle("floor", "o1", far);
    assert!(t.handle(&world, &Trigger::Obstacle("floor".into(), "o1".into())).is_empty());
}

/// A guard patrolling y in [4.8, 7.2] on x = 12 at 0.4 m/s, across the path; at t = 0 it
/// is at y = 7.1 heading away from the path, about to turn back.
fn guard(t: f64) -> Obstacle {
    let u = (t + 5.75).rem_euclid(12.0);
    let (y, vy) = if u < 6.0 { (4.8 + 0.4 * u, 0.4) } else { (7.2 - 0.4 * (u - 6.0), -0.4) };
    Obstacle { x: 12.0, y, radius: 0.3, vx: 0.0, vy, stamp: t }
}

/// The robot's replies after watching the guard for 20 s and then reporting at x = 2.
fn decide_against_the_guard(params: ReplanParams) -> Vec<Replan> {
    decide_against_the_guard_seen(params, 0)
}

/// As [`decide_against_the_guard`], with the world `ahead` guard updates (10 Hz) further on
/// than the tracker's triggers: their triggers still wait in the queue behind the robot's.
fn decide_against_the_guard_seen(params: ReplanParams, ahead: i32) -> Vec<Replan> {
    let path = straight();
    let world = world_with_robot(&path);
    let mut t = tracker(params);
    for k in -200..=0 {
        world.put_obstacle("floor", "guard", guard(k as f64 * 0.1));
        assert!(t.handle(&world, &Trigger::Obstacle("floor".into(), "guard".into())).is_empty());
    }
    for k in 1..=ahead {
        world.put_obstacle("floor", "guard", guard(k as f64 * 0.1));
    }
    world.put_robot_state("r1", state(2.0, 0.0));
    t.handle(&world, &Trigger::RobotState("r1".into()))
}

#[test]
fn a_patrolling_guard_is_expected_back() {
    // On its straight line the guard is leaving the path: nothing to do.
    let linear = decide_against_the_guard(ReplanParams { predict_patrols: false, ..ReplanParams::default() });
    assert!(linear.is_empty(), "{linear:?}");
    // It turns back and crosses the path again about when the robot gets there (x = 12
    // at t = 10, the guard at y = 6 at t = 9.25).
    let out = decide_against_the_guard(ReplanParams::default());
    assert_eq!(out.len(), 1, "{out:?}");
    let r = &out[0];
    assert_eq!(r.reason.obstacle_id.as_deref(), Some("guard"));
    // Judged against the guard's true motion, stepped every 10 ms: the robot driving the
    // pushed path at 1 m/s (after standing for the wait, if it is one) keeps clear.
    let wait = if r.action == ReplanAction::Wait { r.wait_s.unwrap_or(0.0) } else { 0.0 };
    assert!(r.action != ReplanAction::Stop);
    let total = crate::geom::path_length(&r.path);
    let mut closest = f64::INFINITY;
    for k in 0..2000 {
        let t = k as f64 * 0.01;
        let (x, y, _) = crate::predict::point_at_arc_length(&r.path, (t - wait).clamp(0.0, total));
        let g = guard(t);
        closest = closest.min((x - g.x).hypot(y - g.y) - 0.3 - g.radius);
    }
    assert!(closest > 0.0, "the robot meets the guard: {closest:.3} m ({:?})", r.action);
}

#[test]
fn a_patrolling_guard_is_expected_back_while_its_newest_update_waits_in_the_queue() {
    // The world holds the guard's next update (still heading away, 0.1 s before it turns)
    // before the tracker has taken its trigger: the patrol is still predicted.
    let out = decide_against_the_guard_seen(ReplanParams::default(), 1);
    assert_eq!(out.len(), 1, "the guard is taken for leaving the path: {out:?}");
    assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("guard"));
    assert!(out[0].action != ReplanAction::Stop);
}

#[test]
fn a_box_dropped_on_the_path_is_one_follow_then_quiet() {
    let path = straight();
    let world = world_with_robot(&path);
    let mut t = tracker(ReplanParams::default());
    world.put_robot_state("r1", state(2.0, 0.0));
    world.put_obstacle("floor", "box", Obstacle { x: 9.0, y: 6.0, radius: 0.5, vx: 0.0, vy: 0.0, stamp: 0.0 });
    let out = t.handle(&world, &Trigger::Obstacle("floor".into(), "box".into()));
    assert_eq!(out.len(), 1);
    let r = &out[0];
    assert_eq!((r.robot_id.as_str(), r.plan_id.as_str(), r.revision), ("r1", "p1", 1));
    assert_eq!(r.action, ReplanAction::Follow);
    assert_eq!(r.reason.kind, "predicted_collision");
    assert_eq!(r.reason.obstacle_id.as_deref(), Some("box"));
    // The splice is consistent with the previous revision's path.
    let (f, j) = (r.from_index as usize, r.rejoin_index as usize);
    let mut spliced = path[..f].to_vec();
    spliced.extend_from_slice(&r.subpath);
    spliced.extend_from_slice(&path[j + 1..]);
    assert_eq!(spliced, r.path);
    // The next state on the new path brings nothing new.
    world.put_robot_state("r1", state(2.1, 0.1));
    assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
}

#[test]
fn two_robots_crossing_resolve_by_priority() {
    let path = straight();
    let world = world_with_robot(&path);
    // r2 drives down across r1's path at x = 8, both reaching (8, 6) at t = 6.
    let down = down_across(8.0);
    track(&world, "r2", "p2", "floor", &down);
    world.put_robot_state("r1", state(2.0, 0.0));
    world.put_robot_state("r2", RobotState { map_id: "floor".into(), pose: down[0], speed: 1.0, stamp: 0.0, plan_id: Some("p2".into()), session: None });
    let mut t = tracker(reactive());
    // Message order must not matter: r2's state first, then r1's.
    let mut out = t.handle(&world, &Trigger::RobotState("r2".into()));
    out.extend(t.handle(&world, &Trigger::RobotState("r1".into())));
    // r1 has priority (smaller id): only r2 yields.
    assert!(out.iter().all(|r| r.robot_id == "r2"), "{out:?}");
    assert_eq!(out.len(), 1, "{out:?}");
    assert!(matches!(out[0].action, ReplanAction::Follow | ReplanAction::Wait));
    assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("r1"));
}

#[test]
fn a_state_is_looked_at_only_by_the_yielding_robots_its_prediction_can_reach() {
    let path = straight();
    let world = world_with_robot(&path);
    // r2 drives west along y = 11, far from r1's lane; r3 drives down across r1's path at
    // x = 8, both reaching (8, 6) at t = 6. Both yield to r1.
    let west: Vec<Pose> = (0..=130).map(|i| Pose::new(28.0 - i as f64 * 0.1, 11.0, std::f64::consts::PI)).collect();
    let down = down_across(8.0);
    track(&world, "r2", "p2", "floor", &west);
    track(&world, "r3", "p3", "floor", &down);
    let at = |pose: Pose, plan: &str| RobotState { map_id: "floor".into(), pose, speed: 1.0, stamp: 0.0, plan_id: Some(plan.into()), session: None };
    world.put_robot_state("r2", at(west[0], "p2"));
    world.put_robot_state("r3", at(down[0], "p3"));
    let mut t = tracker(reactive());
    // Before r1 is heard of, both find their ways clear.
    assert!(t.handle(&world, &Trigger::RobotState("r2".into())).is_empty());
    assert!(t.handle(&world, &Trigger::RobotState("r3".into())).is_empty());
    // The stepped judge: r1 and r3 driven at 1 m/s come within two radii of each other.
    let radius = RobotParams::default().radius_m();
    let meet = (0..=100).any(|k| {
        let s = k as f64 * 0.1;
        (2.0 + s - 8.0).hypot(6.0 - (12.0 - s)) < 2.0 * radius
    });
    assert!(meet, "the test's crossing does not cross");
    world.put_robot_state("r1", state(2.0, 0.0));
    let out = t.handle(&world, &Trigger::RobotState("r1".into()));
    // r2's lane stays apart from r1's prediction: no look. r3's does not: it gives way.
    assert_eq!(t.looks_ruled_out(), 1, "{out:?}");
    assert_eq!(out.len(), 1, "{out:?}");
    assert_eq!(out[0].robot_id, "r3");
    assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("r1"));
}

#[test]
fn a_robot_that_yields_is_avoided_once_it_has_stopped_in_the_way() {
    let path = straight();
    let world = world_with_robot(&path);
    // r2 (yields to r1) stands on r1's path at x = 8, across it.
    let down = down_across(8.0);
    track(&world, "r2", "p2", "floor", &down);
    let r2_state = RobotState { map_id: "floor".into(), pose: down[60], speed: 0.0, stamp: 0.0, plan_id: Some("p2".into()), session: None };
    world.put_robot_state("r2", r2_state);
    world.put_robot_state("r1", state(2.0, 0.0));
    let mut t = tracker(reactive());
    assert!(t.sync_watch(&world, "r2"));
    // While r2 may drive on, r1 has priority and ignores it (r2 itself is told to yield).
    let first = t.handle(&world, &Trigger::RobotState("r1".into()));
    assert!(first.iter().all(|r| r.robot_id == "r2"), "{first:?}");
    // r2 has stopped where it stands: r1 must not drive into it.
    if let Some(w) = t.watches.get_mut("r2") {
        w.hold = Hold::Stopped(0.0);
    }
    // (Its next full decision: past CLEAR_RECHECK_S, a clear robot's state re-decides it.)
    let next = state(2.0 + examine::CLEAR_RECHECK_S, examine::CLEAR_RECHECK_S);
    world.put_robot_state("r1", next.clone());
    let out: Vec<Replan> = t.handle(&world, &Trigger::RobotState("r1".into())).into_iter().filter(|r| r.robot_id == "r1").collect();
    assert_eq!(out.len(), 1, "{out:?}");
    assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("r2"));
    // Whatever r1 is told keeps it off r2's disc.
    assert_keeps_off(&out[0], next.pose, (down[60].x, down[60].y));
}

#[test]
fn a_robot_that_yields_and_stands_still_though_free_to_drive_is_avoided() {
    // r2 (yields to r1) stands across r1's path at x = 8 and was never told to hold: a
    // client asking for a new plan of its own ignores Replans meanwhile.
    let path = straight();
    let world = world_with_robot(&path);
    let down = down_across(8.0);
    track(&world, "r2", "p2", "floor", &down);
    let mut t = tracker(reactive());
    let r2_at = |stamp: f64| RobotState { map_id: "floor".into(), pose: down[60], speed: 0.0, stamp, plan_id: Some("p2".into()), session: None };
    // Before r1 is heard of, r2's way is clear: it stays free to drive, and stands.
    for stamp in [0.0, 0.3, 0.6] {
        world.put_robot_state("r2", r2_at(stamp));
        assert!(t.handle(&world, &Trigger::RobotState("r2".into())).is_empty());
    }
    assert!(t.watches.get("r2").is_some_and(|w| matches!(w.hold, Hold::None)));
    world.put_robot_state("r1", state(2.0, 0.6));
    let out: Vec<Replan> = t.handle(&world, &Trigger::RobotState("r1".into())).into_iter().filter(|r| r.robot_id == "r1").collect();
    assert_eq!(out.len(), 1, "r1 drives into r2: {out:?}");
    assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("r2"));
    assert_keeps_off(&out[0], state(2.0, 0.6).pose, (down[60].x, down[60].y));
}

#[test]
fn a_robot_with_priority_that_stands_still_though_free_to_drive_is_kept_clear_of() {
    // r1 stands at the start of its path (x = 2, y = 6) and does not set off. r2, which
    // yields to it, drives down x = 2.5 through where r1 stands, there at t = 6.5: predicted
    // driving off at once, r1 would be long gone by then.
    let path = straight();
    let world = world_with_robot(&path);
    let down = down_across(2.5);
    track(&world, "r2", "p2", "floor", &down);
    let mut t = tracker(reactive());
    let r1_at = |stamp: f64| RobotState { speed: 0.0, ..state(2.0, stamp) };
    for stamp in [0.0, 0.3] {
        world.put_robot_state("r1", r1_at(stamp));
        t.handle(&world, &Trigger::RobotState("r1".into()));
    }
    // Not yet standing long enough: r2's way is clear of r1 driving off.
    world.put_robot_state("r2", RobotState { map_id: "floor".into(), pose: down[0], speed: 1.0, stamp: 0.3, plan_id: Some("p2".into()), session: None });
    assert!(t.handle(&world, &Trigger::RobotState("r2".into())).is_empty(), "r1 counted as standing too soon");
    // r1 has stood for half a second: r2 gives way to it where it stands (told on r1's state).
    world.put_robot_state("r1", r1_at(0.6));
    let mut out = t.handle(&world, &Trigger::RobotState("r1".into()));
    world.put_robot_state("r2", RobotState { map_id: "floor".into(), pose: down[3], speed: 1.0, stamp: 0.6, plan_id: Some("p2".into()), session: None });
    out.extend(t.handle(&world, &Trigger::RobotState("r2".into())));
    assert!(!out.is_empty() && out.iter().all(|r| r.robot_id == "r2" && r.reason.obstacle_id.as_deref() == Some("r1")), "r2 drives into r1: {out:?}");
    // Judged on what r2 was told last.
    if let Some(last) = out.last() {
        assert_keeps_off(last, down[3], (2.0, 6.0));
    }
}

/// The stepped judge of a Replan `r` to a robot at `at` that drives at 1 m/s (after
/// standing for a wait; not at all after a stop), against a disc of the default radius
/// moving straight from `(x, y)` at `(vx, vy)` from the same instant: the closest the two discs come
/// over 15 s, stepped every 10 ms.
fn closest_to_a_straight_mover(r: &Replan, at: Pose, (x, y, vx, vy): (f64, f64, f64, f64)) -> f64 {
    let radius = RobotParams::default().radius_m();
    let wait = match r.action {
        ReplanAction::Wait => r.wait_s.unwrap_or(0.0),
        ReplanAction::Stop => f64::INFINITY,
        _ => 0.0,
    };
    let (s0, _, _) = crate::predict::project_onto_measured(&r.path, &crate::predict::cumulative_arc(&r.path), at.x, at.y, 0);
    let total = crate::geom::path_length(&r.path);
    (0..1500)
        .map(|k| {
            let dt = k as f64 * 0.01;
            let (px, py, _) = crate::predict::point_at_arc_length(&r.path, (s0 + (dt - wait).max(0.0)).min(total));
            let (mx, my) = (x + vx * dt, y + vy * dt);
            (px - mx).hypot(py - my) - 2.0 * radius
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn a_robot_without_a_tracked_plan_is_kept_clear_of_whatever_its_id() {
    // r0 would have priority over r1 by id, but has no tracked plan: it reports states only
    // (its first plan refused, or planned elsewhere). Standing across r1's path at x = 8, it
    // is a standing disc to r1.
    let path = straight();
    let world = world_with_robot(&path);
    let mut t = tracker(reactive());
    let r0 = |x: f64, y: f64, speed: f64| RobotState { map_id: "floor".into(), pose: Pose::new(x, y, -std::f64::consts::FRAC_PI_2), speed, stamp: 0.0, plan_id: None, session: None };
    world.put_robot_state("r0", r0(8.0, 6.0, 0.0));
    world.put_robot_state("r1", state(2.0, 0.0));
    let out = t.handle(&world, &Trigger::RobotState("r1".into()));
    assert_eq!(out.len(), 1, "r1 drives into a robot it does not track: {out:?}");
    assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("r0"));
    assert_keeps_off(&out[0], state(2.0, 0.0).pose, (8.0, 6.0));
    // Driving down x = 8 from y = 12 at 1 m/s, it reaches r1's lane when r1 does: predicted straight
    // on, as an obstacle of the contract, and kept clear of on its true motion.
    let world = world_with_robot(&path);
    let mut t = tracker(reactive());
    world.put_robot_state("r0", r0(8.0, 12.0, 1.0));
    world.put_robot_state("r1", state(2.0, 0.0));
    let out = t.handle(&world, &Trigger::RobotState("r1".into()));
    assert_eq!(out.len(), 1, "{out:?}");
    assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("r0"));
    let gap = closest_to_a_straight_mover(&out[0], state(2.0, 0.0).pose, (8.0, 12.0, 0.0, -1.0));
    assert!(gap > 0.0, "{:?}: the discs overlap by {} m", out[0].action, -gap);
}

#[test]
fn a_robot_that_follows_another_plan_than_its_tracked_one_is_predicted_by_its_state() {
    // r2 (yields to r1) is tracked on a path down x = 8, but its states follow a plan the
    // service does not watch (an answer it took up that was not tracked): it stands across
    // r1's path, just stopped. Taken along its tracked plan it would keep out of r1's way.
    let path = straight();
    let world = world_with_robot(&path);
    let down = down_across(8.0);
    track(&world, "r2", "p2", "floor", &down);
    let mut t = tracker(reactive());
    world.put_robot_state("r2", RobotState { map_id: "floor".into(), pose: down[60], speed: 0.0, stamp: 0.0, plan_id: Some("p2-untracked".into()), session: None });
    assert!(t.handle(&world, &Trigger::RobotState("r2".into())).is_empty(), "a robot not following its tracked plan is told nothing");
    world.put_robot_state("r1", state(2.0, 0.0));
    let out = t.handle(&world, &Trigger::RobotState("r1".into()));
    assert_eq!(out.len(), 1, "r1 drives into r2: {out:?}");
    assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("r2"));
    assert_keeps_off(&out[0], state(2.0, 0.0).pose, (down[60].x, down[60].y));
}

/// r1 on [`straight`] at x = 2, examined and clear, then left as a
/// [`crate::replan::Decision::Proceed`] leaves its watch: driving, not clear, no sweep, and
/// driving on against `proceeding` (the mover, the world time of the contact).
fn driving_on(proceeding: Option<(&str, f64)>) -> (TestWorld, Tracker) {
    let world = world_with_robot(&straight());
    let mut t = tracker(reactive());
    world.put_robot_state("r1", state(2.0, 0.0));
    assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
    if let Some(w) = t.watches.get_mut("r1") {
        w.clear = false;
        w.sweep = None;
        w.proceeding = proceeding.map(|(m, at)| super::watch::Proceeding { mover_id: m.to_string(), contact_at: at, decided_at: 0.0 });
    }
    (world, t)
}

#[test]
fn a_robot_driving_on_into_a_conflict_is_looked_at_on_a_mover_s_update() {
    // r1 was told to drive on into a conflict it could not avoid (`Decision::Proceed`: no
    // hold, not clear). A crate then drops 4 m ahead of it: that update concerns it.
    let (world, mut t) = driving_on(None);
    world.put_obstacle("floor", "crate", Obstacle { x: 6.0, y: 6.0, radius: 0.3, vx: 0.0, vy: 0.0, stamp: 0.0 });
    let out = t.handle(&world, &Trigger::Obstacle("floor".into(), "crate".into()));
    assert_eq!(out.len(), 1, "left to its own next state: {out:?}");
    assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("crate"));
    assert_keeps_off(&out[0], state(2.0, 0.0).pose, (6.0, 6.0));
}

#[test]
fn a_robot_driving_on_against_a_mover_is_re_decided_on_its_update_only_when_contact_comes_sooner() {
    // r1 drives on against a crate, the contact predicted for t = 3.0 (at 1 m/s from x = 2,
    // its kept disc meets the crate at x = 6 at about t = 3.3). The crate's update that
    // changes nothing waits for r1's own next state; one that brings the contact two
    // seconds sooner is acted on at once.
    let (world, mut t) = driving_on(Some(("crate", 3.0)));
    let crate_at = |x: f64, stamp: f64| Obstacle { x, y: 6.0, radius: 0.3, vx: 0.0, vy: 0.0, stamp };
    world.put_obstacle("floor", "crate", crate_at(6.0, 0.0));
    assert!(t.handle(&world, &Trigger::Obstacle("floor".into(), "crate".into())).is_empty(), "re-decided on an update that changes nothing");
    world.put_obstacle("floor", "crate", crate_at(4.0, 0.1));
    let out = t.handle(&world, &Trigger::Obstacle("floor".into(), "crate".into()));
    assert_eq!(out.len(), 1, "the contact came sooner: {out:?}");
    assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("crate"));
    assert_keeps_off(&out[0], state(2.0, 0.0).pose, (4.0, 6.0));
}

#[test]
fn a_robot_driving_on_against_a_mover_is_fully_re_decided_on_its_own_state_only_when_it_is_due() {
    // r1 drives on against a crate 4 m ahead, decided at t = 0. Its own states re-decide it
    // in full only when the contact comes sooner than predicted then, when the first conflict
    // is with another mover, or STOP_RECHECK_S after the decision; otherwise one contact
    // prediction keeps it driving on.
    let crate_ahead = Obstacle { x: 6.0, y: 6.0, radius: 0.3, vx: 0.0, vy: 0.0, stamp: 0.0 };
    let decisions_on_state = |proceeding: (&str, f64), stamp: f64| {
        let (world, mut t) = driving_on(Some(proceeding));
        world.put_obstacle("floor", "crate", crate_ahead);
        world.put_robot_state("r1", state(2.0 + stamp, stamp));
        let before = t.decisions();
        t.handle(&world, &Trigger::RobotState("r1".into()));
        t.decisions() - before
    };
    // The contact predicted at the decision came no sooner (t = 0 is as early as it gets).
    assert_eq!(decisions_on_state(("crate", 0.0), 0.1), 0, "re-decided on a state that changes nothing");
    assert_eq!(decisions_on_state(("crate", 0.0), 0.1 + STOP_RECHECK_S), 1, "not re-decided when due");
    // Predicted at the decision for t = 100: it comes sooner now.
    assert_eq!(decisions_on_state(("crate", 100.0), 0.1), 1, "the contact came sooner");
    // Driving on against another mover: the crate is a new conflict.
    assert_eq!(decisions_on_state(("walker", 0.0), 0.1), 1, "a new conflict");
}

#[test]
fn a_clear_robot_s_own_state_keeps_its_decision_only_while_it_drives_as_predicted() {
    // r1 drives its lane at 1 m/s with nothing in its way, decided in full at x = 4, t = 0.
    let decisions_on = |next: RobotState| {
        let world = world_with_robot(&straight());
        let mut t = tracker(reactive());
        world.put_robot_state("r1", state(4.0, 0.0));
        assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
        let before = t.decisions();
        world.put_robot_state("r1", next);
        assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
        t.decisions() - before
    };
    // Where and as fast as predicted, 0.1 s on: nothing to decide.
    assert_eq!(decisions_on(state(4.1, 0.1)), 0, "decided again on a state as predicted");
    // Behind its prediction (it braked), slower than predicted, or due again: decided in full.
    assert_eq!(decisions_on(state(3.9, 0.1)), 1, "a robot off its prediction kept it");
    assert_eq!(decisions_on(RobotState { speed: 0.5, ..state(4.1, 0.1) }), 1, "a slower robot kept its prediction");
    let due = examine::CLEAR_RECHECK_S;
    assert_eq!(decisions_on(state(4.0 + due, due)), 1, "not decided again when due");
}

#[test]
fn a_robot_told_to_hold_ahead_is_looked_at_at_once_by_the_robot_behind_it() {
    // r2 (yields to r1) drives 2.5 m ahead of r1 in its lane, both at 1 m/s; a crate standing
    // 0.75 m ahead of r2 (centre to centre) makes it hold. r1 has not reported since.
    let path = straight();
    let world = world_with_robot(&path);
    let ahead: Vec<Pose> = path.iter().copied().filter(|p| p.x >= 4.5 - 1e-9).collect();
    track(&world, "r2", "p2", "floor", &ahead);
    let mut t = tracker(reactive());
    world.put_robot_state("r1", state(2.0, 0.0));
    // r2's state before was decided 0.4 s earlier: the next one is decided in full
    // (CLEAR_RECHECK_S). The crate is put without its own update: r2's state finds it.
    world.put_robot_state("r2", RobotState { plan_id: Some("p2".into()), ..state(4.2, -0.3) });
    assert!(t.handle(&world, &Trigger::RobotState("r2".into())).is_empty());
    assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty(), "r1 follows r2 driving on");
    world.put_obstacle("floor", "crate", Obstacle { x: 5.35, y: 6.0, radius: 0.3, vx: 0.0, vy: 0.0, stamp: 0.1 });
    world.put_robot_state("r2", RobotState { plan_id: Some("p2".into()), ..state(4.6, 0.1) });
    let out = t.handle(&world, &Trigger::RobotState("r2".into()));
    let r2: Vec<&Replan> = out.iter().filter(|r| r.robot_id == "r2").collect();
    assert!(r2.iter().any(|r| matches!(r.action, ReplanAction::Wait | ReplanAction::Stop)), "the test's obstacle does not hold r2: {out:?}");
    // r1 is told on r2's state, not at its own next one.
    let r1: Vec<&Replan> = out.iter().filter(|r| r.robot_id == "r1").collect();
    assert_eq!(r1.len(), 1, "r1 drives on behind a robot that holds: {out:?}");
    assert_eq!(r1[0].reason.obstacle_id.as_deref(), Some("r2"));
    assert_eq!(t.new_holds_looked_at(), 1);
    // Judged against r2 at rest, braking the same way from where it is.
    let stop_r2 = 4.6 + crate::predict::stopping_distance(1.0, 0.0, ReplanParams::default().brake_decel_mps2);
    assert_keeps_off(r1[0], state(2.0, 0.0).pose, (stop_r2, 6.0));
}

/// r1 stands at the start of its path along y = 6 (x from 2); r2, which yields to it, stood
/// nose to nose with it 1 m ahead and now drives away along r1's path at 0.3 m/s, slower
/// than r1 will. `backs_off_from` is r2's plan's list.
fn backing_off(backs_off_from: &[&str]) -> (TestWorld, Tracker) {
    let world = world_with_robot(&straight());
    let away: Vec<Pose> = (0..=90).map(|i| Pose::new(3.0 + i as f64 * 0.1, 6.0, std::f64::consts::PI)).collect();
    let mut plan = TrackedPlan {
        plan_id: "p2".into(),
        robot_id: "r2".into(),
        map_id: "floor".into(),
        map_version: world.map_version("floor").unwrap(),
        planner: PlannerKind::HybridAstar,
        path: Arc::new(away.clone()),
        robot: RobotParams::default(),
        allow_unknown: false,
        stamp: Some(0.0),
        directions: None,
        backs_off_from: backs_off_from.iter().map(|s| s.to_string()).collect(),
    };
    plan.backs_off_from.sort();
    world.track(plan);
    world.put_robot_state("r2", RobotState { map_id: "floor".into(), pose: away[0], speed: 0.3, stamp: 0.0, plan_id: Some("p2".into()), session: None });
    world.put_robot_state("r1", RobotState { speed: 0.0, ..state(2.0, 0.0) });
    (world, tracker(reactive()))
}

#[test]
fn a_robot_backing_away_is_predicted_by_the_one_it_backs_away_from() {
    // A yielding robot that drives is ignored by the one with priority...
    let (world, mut t) = backing_off(&[]);
    let out: Vec<Replan> = t.handle(&world, &Trigger::RobotState("r1".into())).into_iter().filter(|r| r.robot_id == "r1").collect();
    assert!(out.is_empty(), "{out:?}");
    // ...and its states do not concern it.
    assert!(t.handle(&world, &Trigger::RobotState("r2".into())).iter().all(|r| r.robot_id == "r2"));
    // Backing away from r1, it is still in r1's way: r1 is held (or sent round it) until
    // it is out of it, on r1's own state and on r2's.
    for trigger in ["r1", "r2"] {
        let (world, mut t) = backing_off(&["r1"]);
        let out: Vec<Replan> = t.handle(&world, &Trigger::RobotState(trigger.into())).into_iter().filter(|r| r.robot_id == "r1").collect();
        assert_eq!(out.len(), 1, "on {trigger}'s state: {out:?}");
        let r = &out[0];
        assert_eq!(r.reason.obstacle_id.as_deref(), Some("r2"), "{r:?}");
        // Judged by stepping both: r1 on what it is told at 1 m/s (after its wait), r2 on
        // its plan at 0.3 m/s.
        if r.action != ReplanAction::Stop {
            let wait = if r.action == ReplanAction::Wait { r.wait_s.unwrap_or(0.0) } else { 0.0 };
            let total = crate::geom::path_length(&r.path);
            let closest = (0..1000)
                .map(|k| {
                    let t = k as f64 * 0.01;
                    let (x, y, _) = crate::predict::point_at_arc_length(&r.path, (t - wait).clamp(0.0, total));
                    (x - (3.0 + 0.3 * t)).hypot(y - 6.0) - 0.6
                })
                .fold(f64::INFINITY, f64::min);
            assert!(closest > 0.0, "r1 drives into r2: {closest:.3} m ({:?})", r.action);
        }
    }
    // Beyond the range it keeps out of the way like any other.
    let (world, mut t) = backing_off(&["r1"]);
    let far = Pose::new(3.0 + movers::BACK_OFF_RANGE_M, 6.0, std::f64::consts::PI);
    world.put_robot_state("r2", RobotState { map_id: "floor".into(), pose: far, speed: 0.3, stamp: 0.0, plan_id: Some("p2".into()), session: None });
    let out: Vec<Replan> = t.handle(&world, &Trigger::RobotState("r1".into())).into_iter().filter(|r| r.robot_id == "r1").collect();
    assert!(out.is_empty(), "{out:?}");
}

#[test]
fn a_stopped_robot_stays_stopped_while_one_it_yields_to_is_close_and_free_to_drive() {
    let world = world_with_robot(&straight());
    // r2 stopped 2 m beside r1's start; its own way leads up, away from r1's.
    let up: Vec<Pose> = (0..=60).map(|i| Pose::new(2.0, 8.0 + i as f64 * 0.1, std::f64::consts::FRAC_PI_2)).collect();
    track(&world, "r2", "p2", "floor", &up);
    let r2_at = |stamp: f64| RobotState { map_id: "floor".into(), pose: up[0], speed: 0.0, stamp, plan_id: Some("p2".into()), session: None };
    world.put_robot_state("r1", RobotState { speed: 0.0, ..state(2.0, 0.0) });
    world.put_robot_state("r2", r2_at(0.0));
    let mut t = tracker(reactive());
    assert!(t.sync_watch(&world, "r1") && t.sync_watch(&world, "r2"));
    if let Some(w) = t.watches.get_mut("r2") {
        w.hold = Hold::Stopped(0.0);
    }
    // r1 (priority, no hold, its path ahead) is 2 m away: r2 is not let go.
    world.put_robot_state("r2", r2_at(1.0));
    let out = t.handle(&world, &Trigger::RobotState("r2".into()));
    assert!(out.iter().all(|r| r.robot_id != "r2"), "{out:?}");
    assert_eq!(t.priority_free_near(&world, "r2").as_deref(), Some("r1"));
    // r1 has driven on, 4.5 m away: r2 resumes.
    world.put_robot_state("r1", state(6.0, 1.5));
    world.put_robot_state("r2", r2_at(2.0));
    let out: Vec<Replan> = t.handle(&world, &Trigger::RobotState("r2".into())).into_iter().filter(|r| r.robot_id == "r2").collect();
    assert_eq!(out.len(), 1, "{out:?}");
    assert_eq!((out[0].action, out[0].reason.kind.as_str()), (ReplanAction::Follow, "resume"));
}

/// A corridor 1.2 m wide (y 1.4 to 2.6 m, 30 m long) with `r1` tracked along its middle.
fn corridor_with_robot() -> (TestWorld, Vec<Pose>) {
    let world = TestWorld::default();
    let mut grid = OccupancyGrid::free(300, 40, 0.1, (0.0, 0.0)).unwrap();
    for cx in 0..300 {
        for cy in (0..40).filter(|cy| !(14..26).contains(cy)) {
            grid.set(cx, cy, 100);
        }
    }
    world.put_map("corridor", grid);
    let path: Vec<Pose> = (0..=250).map(|i| Pose::new(2.0 + i as f64 * 0.1, 2.0, 0.0)).collect();
    track(&world, "r1", "p1", "corridor", &path);
    (world, path)
}

#[test]
fn a_stopped_robot_resumes_when_the_way_clears() {
    // A box in the corridor leaves no detour and nothing to wait for.
    let (world, path) = corridor_with_robot();
    let st = |stamp: f64| RobotState { map_id: "corridor".into(), pose: path[0], speed: 1.0, stamp, plan_id: None, session: None };
    world.put_robot_state("r1", st(0.0));
    world.put_obstacle("corridor", "box", Obstacle { x: 10.0, y: 2.0, radius: 0.4, vx: 0.0, vy: 0.0, stamp: 0.0 });
    let mut t = tracker(ReplanParams::default());
    let out = t.handle(&world, &Trigger::Obstacle("corridor".into(), "box".into()));
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].action, ReplanAction::Stop);
    // Still blocked: quiet.
    world.put_robot_state("r1", st(0.1));
    assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
    // The box is taken away: resume at the robot's next state once STOP_RECHECK_S has
    // passed (a stopped robot is re-decided on its own states, not on every update).
    world.remove_obstacle("corridor", "box");
    assert!(t.handle(&world, &Trigger::Obstacle("corridor".into(), "box".into())).is_empty());
    world.put_robot_state("r1", st(0.6));
    let out = t.handle(&world, &Trigger::RobotState("r1".into()));
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].action, ReplanAction::Follow);
    assert_eq!(out[0].reason.kind, "resume");
    assert_eq!(out[0].revision, 2);
}

#[test]
fn a_stop_against_a_blocker_that_stands_still_is_not_searched_again_and_again() {
    let (world, path) = corridor_with_robot();
    let st = |stamp: f64| RobotState { map_id: "corridor".into(), pose: path[0], speed: 0.0, stamp, plan_id: None, session: None };
    let boxed = |x: f64, stamp: f64| Obstacle { x, y: 2.0, radius: 0.4, vx: 0.0, vy: 0.0, stamp };
    world.put_robot_state("r1", st(0.0));
    world.put_obstacle("corridor", "box", boxed(10.0, 0.0));
    let mut t = tracker(ReplanParams::default());
    let out = t.handle(&world, &Trigger::RobotState("r1".into()));
    assert_eq!(out.iter().map(|r| r.action).collect::<Vec<_>>(), [ReplanAction::Stop]);
    let after_stop = t.decisions();
    // The robot reports at 10 Hz, the box has not moved: the stop is kept without a
    // full decision until STOP_REDECIDE_S has passed, then decided again (still a stop,
    // so nothing is published).
    for k in 1..20 {
        world.put_robot_state("r1", st(k as f64 * 0.1));
        assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
    }
    assert_eq!(t.decisions(), after_stop, "a stop was searched again with nothing changed");
    world.put_robot_state("r1", st(2.05));
    assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
    assert_eq!(t.decisions(), after_stop + 1, "no full re-decision after STOP_REDECIDE_S");
    // The box is pushed 20 cm along the corridor (still in the way): decided again at
    // the next re-check.
    world.put_obstacle("corridor", "box", boxed(10.2, 2.1));
    world.put_robot_state("r1", st(2.6));
    assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty());
    assert_eq!(t.decisions(), after_stop + 2, "a blocker that moved did not bring a re-decision");
}

#[test]
fn a_robot_gone_silent_stands_where_it_was_last_seen() {
    let path = straight();
    let world = world_with_robot(&path);
    // r0 (priority over r1) drives the same lane 8 m ahead at r1's speed: never in the way.
    let ahead: Vec<Pose> = (0..=170).map(|i| Pose::new(10.0 + i as f64 * 0.1, 6.0, 0.0)).collect();
    track(&world, "r0", "p0", "floor", &ahead);
    let clock = Arc::new(ManualClock::at(0.0));
    let mut t = Tracker::new(ReplanParams::default(), clock.clone());
    world.put_robot_state("r0", RobotState { map_id: "floor".into(), pose: ahead[0], speed: 1.0, stamp: 0.0, plan_id: Some("p0".into()), session: None });
    assert!(t.handle(&world, &Trigger::RobotState("r0".into())).is_empty());
    world.put_robot_state("r1", state(2.0, 0.0));
    assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty(), "r0 drives away ahead of r1");
    // r0 falls silent: after SILENT_AFTER_S of the service's clock it is a standing disc.
    // (r1's states are CLEAR_RECHECK_S apart: each is decided in full.)
    let dt = examine::CLEAR_RECHECK_S;
    clock.advance(movers::SILENT_AFTER_S * 0.5);
    world.put_robot_state("r1", state(2.0 + dt, dt));
    assert!(t.handle(&world, &Trigger::RobotState("r1".into())).is_empty(), "not silent yet");
    clock.advance(movers::SILENT_AFTER_S);
    world.put_robot_state("r1", state(2.0 + 2.0 * dt, 2.0 * dt));
    let out = t.handle(&world, &Trigger::RobotState("r1".into()));
    assert_eq!(out.len(), 1, "{out:?}");
    assert_eq!(out[0].reason.obstacle_id.as_deref(), Some("r0"));
    // Whatever r1 is told keeps its disc off r0's, standing at x = 10.
    assert_keeps_off(&out[0], state(2.0 + 2.0 * dt, 2.0 * dt).pose, (10.0, 6.0));
}

mod fleet;

#[test]
fn a_yielding_robot_told_to_hold_while_rolling_is_avoided_where_it_comes_to_rest() {
    // r1 drives east along y = 6; r2, which yields to it, drives north along x = 12 across
    // r1's lane and is told to stop 0.85 m short of the lane's centre while still at 1 m/s.
    // Standing where it was seen, it would leave r1 0.25 m (more than the 0.1 m margin); it
    // rolls another v^2 / 2a = 0.33 m first, to 0.52 m from the lane's centre: into r1's disc.
    let path = straight();
    let world = world_with_robot(&path);
    let across: Vec<Pose> = (0..=90).map(|i| Pose::new(12.0, 2.0 + i as f64 * 0.1, std::f64::consts::FRAC_PI_2)).collect();
    track(&world, "r2", "p2", "floor", &across);
    let mut t = tracker(reactive());
    world.put_robot_state("r1", state(8.0, 0.0));
    let r2 = RobotState { map_id: "floor".into(), pose: Pose::new(12.0, 5.15, std::f64::consts::FRAC_PI_2), speed: 1.0, stamp: 0.0, plan_id: Some("p2".into()), session: None };
    world.put_robot_state("r2", r2);
    t.handle(&world, &Trigger::RobotState("r2".into()));
    t.watches.get_mut("r2").expect("r2 is watched").hold = Hold::Stopped(0.0);
    let replans = t.handle(&world, &Trigger::RobotState("r1".into()));
    // The judge: r2 braking at 1.5 m/s² along x = 12 from y = 5.15, stepped; r1 at 1 m/s
    // along y = 6 from x = 8. Their discs (0.3 m each) meet when r1 passes x = 12.
    let (mut y2, mut v2, mut closest) = (5.15_f64, 1.0_f64, f64::INFINITY);
    for k in 0..8000 {
        let tt = k as f64 * 1e-3;
        closest = closest.min((8.0 + tt - 12.0).hypot(6.0 - y2) - 0.6);
        y2 += v2 * 1e-3;
        v2 = (v2 - 1.5e-3).max(0.0);
    }
    assert!(closest < 0.0, "the scene is a contact if r1 drives on: closest {closest}");
    let for_r2 = replans.iter().find(|r| r.robot_id == "r1" && r.reason.obstacle_id.as_deref() == Some("r2"));
    assert!(for_r2.is_some_and(|r| r.action != ReplanAction::Follow || !r.path.is_empty()), "r1 must give r2's rest place room: {replans:?}");
}
