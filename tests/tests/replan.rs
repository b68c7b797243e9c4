//! Local replanning end to end over real zenoh on loopback: a tracked plan, robot states and
//! obstacles put by a client, Replans received on `{p}/robots/{id}/replan`. Each outcome is
//! judged by geometry written here (distances stepped in time), not by the service's
//! prediction code.
use nomopp_e2e::*;
use nomopp_proto::keys;
use nomopp_proto::msg::{Map, Obstacle, PlanResponse, Pose, Replan, ReplanAction, RobotState};
use nomopp_planning::grid::OccupancyGrid;
use nomopp_planning::path_check::{check_path, PathContract};
use nomopp_planning::search::RobotModel;
use std::time::Duration;
use zenoh::bytes::Encoding;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

const R: f64 = 0.3;

async fn put_json(h: &Harness, key: String, v: &impl serde::Serialize) {
    within("put", h.client.put(key, serde_json::to_vec(v).unwrap()).encoding(Encoding::APPLICATION_JSON)).await.unwrap();
}

async fn state(h: &Harness, robot: &str, plan: &PlanResponse, pose: Pose, speed: f64, stamp: f64) {
    let s = RobotState { map_id: plan.map_id.clone(), pose, speed, stamp, plan_id: Some(plan.plan_id.clone()), session: None };
    put_json(h, keys::robot_state(h.prefix(), robot), &s).await;
}

async fn obstacle(h: &Harness, map: &str, id: &str, o: Obstacle) {
    put_json(h, keys::obstacle(h.prefix(), map, id), &o).await;
}

async fn replans(h: &Harness, robot: &str) -> Subscriber<FifoChannelHandler<Sample>> {
    within("replan subscriber", h.client.declare_subscriber(keys::replan(h.prefix(), robot))).await.unwrap()
}

/// A Replan already received, if any (call it once the tracker has examined what could
/// have brought one: it is published before the examination ends).
fn try_replan(sub: &Subscriber<FifoChannelHandler<Sample>>) -> Option<Replan> {
    sub.try_recv().ok().flatten().map(|s| serde_json::from_slice(&s.payload().to_bytes()).expect("Replan JSON"))
}

/// The next Replan, or None if none comes within `wait`.
async fn next_replan(sub: &Subscriber<FifoChannelHandler<Sample>>, wait: Duration) -> Option<Replan> {
    match tokio::time::timeout(wait, sub.recv_async()).await {
        Ok(Ok(s)) => Some(serde_json::from_slice(&s.payload().to_bytes()).expect("Replan JSON")),
        _ => None,
    }
}

fn floor() -> Map {
    open_map(300, 120, 0.1)
}

async fn tracked_plan(h: &Harness, robot: &str, map: &str, start: (f64, f64, f64), goal: (f64, f64, f64)) -> PlanResponse {
    let mut body = request(map, "hybrid_astar", start, goal);
    body["track"] = serde_json::json!(true);
    body["robot"] = serde_json::json!({"radius": R, "min_turning_radius": 1.0, "speed": 1.0});
    h.plan(robot, &body).await.expect("plan")
}

/// Smallest surface-to-surface distance between a robot driving `path` at `speed` from
/// `t0` (standing at path[0] before) and an obstacle moving linearly, stepped every 5 ms.
fn min_gap(path: &[Pose], speed: f64, t0: f64, o: &Obstacle, t_end: f64) -> f64 {
    let mut cum = vec![0.0];
    for w in path.windows(2) {
        cum.push(cum.last().unwrap() + ((w[1].x - w[0].x).powi(2) + (w[1].y - w[0].y).powi(2)).sqrt());
    }
    let total = *cum.last().unwrap();
    let mut best = f64::INFINITY;
    let mut t = o.stamp.min(t0);
    while t <= t_end {
        let s = ((t - t0).max(0.0) * speed).min(total);
        let k = cum.partition_point(|c| *c <= s).clamp(1, path.len() - 1) - 1;
        let seg = (cum[k + 1] - cum[k]).max(1e-12);
        let u = ((s - cum[k]) / seg).clamp(0.0, 1.0);
        let (x, y) = (path[k].x + u * (path[k + 1].x - path[k].x), path[k].y + u * (path[k + 1].y - path[k].y));
        let (ox, oy) = (o.x + o.vx * (t - o.stamp), o.y + o.vy * (t - o.stamp));
        best = best.min(((x - ox).powi(2) + (y - oy).powi(2)).sqrt() - R - o.radius);
        t += 0.005;
    }
    best
}

fn check_on(map: &Map, path: &[Pose], start: Pose, goal: Pose) {
    let grid = OccupancyGrid::from_map(map).unwrap();
    let robot = RobotModel { radius_m: R, min_turning_radius_m: 1.0 };
    let c = PathContract::car(start, goal, &robot, map.resolution);
    check_path(&grid, path, &c).unwrap_or_else(|e| panic!("replanned path breaks the contract: {e}"));
}

#[tokio::test(flavor = "multi_thread")]
async fn far_parallel_obstacle_is_quiet_and_a_dropped_box_gets_a_detour() {
    let h = Harness::start(settings("replan_box")).await;
    let map = floor();
    h.put_map("floor", &map).await;
    let plan = tracked_plan(&h, "r1", "floor", (2.0, 6.0, 0.0), (27.0, 6.0, 0.0)).await;
    let sub = replans(&h, "r1").await;
    // An obstacle 3 m to the side driving alongside: nothing may be pushed.
    let side = Obstacle { x: 2.0, y: 9.0, radius: 0.4, vx: 1.0, vy: 0.0, stamp: 0.0 };
    obstacle(&h, "floor", "side", side).await;
    h.settle("the side obstacle is held", |w| w.obstacle("floor", "side").is_some()).await;
    for k in 0..5 {
        let t = k as f64 * 0.1;
        state(&h, "r1", &plan, Pose::new(2.0 + t, 6.0, 0.0), 1.0, t).await;
    }
    h.examined("r1", 0.4).await;
    assert_eq!(try_replan(&sub), None, "spurious replan");
    // A box dropped on the path 8 m ahead: one follow around it.
    let box_ = Obstacle { x: 10.5, y: 6.0, radius: 0.5, vx: 0.0, vy: 0.0, stamp: 0.5 };
    obstacle(&h, "floor", "box", box_).await;
    let r = next_replan(&sub, Duration::from_secs(10)).await.expect("a replan for the box");
    assert_eq!((r.robot_id.as_str(), r.plan_id.as_str(), r.revision), ("r1", plan.plan_id.as_str(), 1));
    assert_eq!(r.action, ReplanAction::Follow);
    assert_eq!(r.reason.kind, "predicted_collision");
    assert_eq!(r.reason.obstacle_id.as_deref(), Some("box"));
    let ttc = r.reason.time_to_collision_s.expect("time to collision");
    assert!(ttc > 3.0 && ttc < 10.0, "{ttc}");
    let (f, j) = (r.from_index as usize, r.rejoin_index as usize);
    let mut spliced = plan.path[..f].to_vec();
    spliced.extend_from_slice(&r.subpath);
    spliced.extend_from_slice(&plan.path[j + 1..]);
    assert_eq!(spliced, r.path, "subpath must replace path[from_index..=rejoin_index]");
    check_on(&map, &r.path, plan.path[0], *plan.path.last().unwrap());
    let gap = min_gap(&r.path, 1.0, 0.5 - 0.5, &box_, 40.0);
    assert!(gap > 0.0, "the detour touches the box: {gap}");
    assert!(min_gap(&plan.path, 1.0, 0.0, &box_, 40.0) < 0.0, "the old path had to hit it");
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn a_crossing_obstacle_is_avoided_in_time() {
    let h = Harness::start(settings("replan_cross")).await;
    h.put_map("floor", &floor()).await;
    let plan = tracked_plan(&h, "r1", "floor", (2.0, 6.0, 0.0), (27.0, 6.0, 0.0)).await;
    let sub = replans(&h, "r1").await;
    state(&h, "r1", &plan, plan.path[0], 1.0, 0.0).await;
    // Crosses the path downwards at x = 9.5, at y = 6 when the robot gets there.
    let ob = Obstacle { x: 9.5, y: 9.75, radius: 0.4, vx: 0.0, vy: -0.5, stamp: 0.0 };
    assert!(min_gap(&plan.path, 1.0, 0.0, &ob, 40.0) < 0.0, "the test must start on a collision course");
    obstacle(&h, "floor", "walker", ob).await;
    let r = next_replan(&sub, Duration::from_secs(10)).await.expect("a replan");
    match r.action {
        ReplanAction::Follow => {
            let gap = min_gap(&r.path, 1.0, 0.0, &ob, 40.0);
            assert!(gap > 0.0, "the new path still meets the obstacle: {gap}");
        }
        ReplanAction::Wait => {
            let w = r.wait_s.expect("wait_s");
            assert!(min_gap(&plan.path, 1.0, w, &ob, 40.0) > 0.0, "waiting {w} s does not clear it");
        }
        ReplanAction::Stop => panic!("stop where a detour or a wait exists"),
    }
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn close_crossing_means_wait_long_enough() {
    let h = Harness::start(settings("replan_wait")).await;
    h.put_map("floor", &floor()).await;
    let plan = tracked_plan(&h, "r1", "floor", (2.0, 6.0, 0.0), (27.0, 6.0, 0.0)).await;
    let sub = replans(&h, "r1").await;
    state(&h, "r1", &plan, plan.path[0], 1.0, 0.0).await;
    let ob = Obstacle { x: 3.2, y: 6.8, radius: 0.3, vx: 0.0, vy: -0.5, stamp: 0.0 };
    obstacle(&h, "floor", "close", ob).await;
    let r = next_replan(&sub, Duration::from_secs(10)).await.expect("a replan");
    assert_eq!(r.action, ReplanAction::Wait, "{r:?}");
    let w = r.wait_s.expect("wait_s");
    let standing = min_gap(&[plan.path[0], plan.path[0]], 1.0, 0.0, &ob, 40.0);
    assert!(standing > 0.0, "hit while standing: {standing}");
    assert!(min_gap(&plan.path, 1.0, w, &ob, 40.0) > 0.0, "waiting {w} s does not clear it");
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn an_obstacle_outside_the_field_of_view_counts_only_once_seen() {
    let h = Harness::start(settings("replan_fov")).await;
    let map = open_map(200, 200, 0.1);
    h.put_map("floor", &map).await;
    // A U-turn to the left: what lies on its second half is off to the side at first.
    let mut body = request("floor", "hybrid_astar", (3.0, 5.0, 0.0), (4.0, 13.0, std::f64::consts::PI));
    body["robot"] = serde_json::json!({"radius": R, "min_turning_radius": 1.0, "speed": 1.0, "fov_deg": 90.0, "sensor_range": 10.0});
    let plan = h.plan("r1", &body).await.expect("plan");
    let path = &plan.path;
    let box_at = path[path.len() * 7 / 10];
    let box_ = Obstacle { x: box_at.x, y: box_at.y, radius: 0.4, vx: 0.0, vy: 0.0, stamp: 0.0 };
    let in_view = |p: &Pose| {
        let (dx, dy) = (box_.x - p.x, box_.y - p.y);
        let d = dx.hypot(dy);
        let off = (dy.atan2(dx) - p.theta + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
        d - box_.radius <= 10.0 && off.abs() <= 45f64.to_radians() + (box_.radius / d).asin()
    };
    assert!(!in_view(&path[0]), "the box must start out of view");
    let seen_at = path.iter().position(in_view).expect("the box comes into view");
    assert!(seen_at < path.len() * 6 / 10, "it must come into view well before the robot gets there");
    let sub = replans(&h, "r1").await;
    state(&h, "r1", &plan, path[0], 1.0, 0.0).await;
    obstacle(&h, "floor", "box", box_).await;
    h.settle("the box is held", |w| w.obstacle("floor", "box").is_some()).await;
    state(&h, "r1", &plan, path[0], 1.0, 0.01).await;
    h.examined("r1", 0.01).await;
    assert_eq!(try_replan(&sub), None, "acted on an obstacle it cannot see");
    // Drive on to where it is in view: now it counts.
    let mut s = 0.0;
    for w in path[..=seen_at].windows(2) {
        s += (w[1].x - w[0].x).hypot(w[1].y - w[0].y);
    }
    state(&h, "r1", &plan, path[seen_at], 1.0, s).await;
    let r = next_replan(&sub, Duration::from_secs(10)).await.expect("once in view it must be acted on");
    assert_eq!(r.reason.obstacle_id.as_deref(), Some("box"));
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn stale_and_out_of_order_updates_are_ignored() {
    let h = Harness::start(settings("replan_stale")).await;
    h.put_map("floor", &floor()).await;
    let plan = tracked_plan(&h, "r1", "floor", (2.0, 6.0, 0.0), (27.0, 6.0, 0.0)).await;
    let sub = replans(&h, "r1").await;
    state(&h, "r1", &plan, plan.path[0], 1.0, 5.0).await;
    // The newest report of "o" puts it far away; an older one (stamp 1) would put it on the path.
    // Half a second older (within the session rewind): a late message, not a new run.
    obstacle(&h, "floor", "o", Obstacle { x: 20.0, y: 11.0, radius: 0.3, vx: 0.0, vy: 0.0, stamp: 5.0 }).await;
    obstacle(&h, "floor", "o", Obstacle { x: 9.0, y: 6.0, radius: 0.5, vx: 0.0, vy: 0.0, stamp: 4.5 }).await;
    let stale = |w: &nomopp_service::World| w.stats().refusals.count(nomopp_service::stats::Refusal::Stale);
    h.settle("the older obstacle update is refused as stale", |w| stale(w) == 1).await;
    state(&h, "r1", &plan, plan.path[0], 1.0, 5.1).await;
    h.examined("r1", 5.1).await;
    assert_eq!(try_replan(&sub), None, "an older obstacle update was applied");
    let held = h.world.obstacles("floor");
    assert_eq!(held.len(), 1);
    assert_eq!(held[0].1.stamp, 5.0);
    // An older robot state of the same session is ignored too, and counted.
    state(&h, "r1", &plan, Pose::new(2.0, 6.0, 0.0), 1.0, 4.8).await;
    h.settle("the older robot state is refused as stale", |w| stale(w) == 2).await;
    assert_eq!(h.world.robot_state("r1").map(|s| s.stamp), Some(5.1));
    assert_eq!(h.status().await.refused["stale"], 2);
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn two_robots_crossing_get_one_resolution_by_priority_when_reactive() {
    let mut st = settings("replan_fleet");
    st.replan.coordination = nomopp_planning::replan::Coordination::Reactive;
    let h = Harness::start(st).await;
    let mut map = open_map(300, 200, 0.1);
    block(&mut map, 0..1, 0..1);
    h.put_map("floor", &map).await;
    let a = tracked_plan(&h, "r1", "floor", (2.0, 8.0, 0.0), (27.0, 8.0, 0.0)).await;
    let b = tracked_plan(&h, "r2", "floor", (9.0, 18.0, -std::f64::consts::FRAC_PI_2), (9.0, 1.5, -std::f64::consts::FRAC_PI_2)).await;
    let sub1 = replans(&h, "r1").await;
    let sub2 = replans(&h, "r2").await;
    // Both start at t = 0 at 1 m/s: r1 reaches x = 9 after ~7 m, r2 reaches y = 8 after ~10 m;
    // start r2 3 s early so that they meet.
    state(&h, "r2", &b, b.path[0], 1.0, -3.0).await;
    state(&h, "r1", &a, a.path[0], 1.0, 0.0).await;
    let r2 = next_replan(&sub2, Duration::from_secs(10)).await.expect("r2 (greater id) yields");
    assert!(matches!(r2.action, ReplanAction::Follow | ReplanAction::Wait), "{r2:?}");
    assert_eq!(r2.reason.obstacle_id.as_deref(), Some("r1"));
    h.examined("r1", 0.0).await;
    assert_eq!(try_replan(&sub1), None, "r1 has priority and keeps its path");
    h.stop().await.unwrap();
}

/// Where an itinerary puts its robot at world time `t` (standing before the first knot and
/// after the last).
fn at_time(knots: &[nomopp_proto::schedule::Knot], t: f64) -> (f64, f64) {
    let first = knots[0];
    if t <= first.t {
        return (first.x, first.y);
    }
    for w in knots.windows(2) {
        if t <= w[1].t {
            let f = if w[1].t > w[0].t { (t - w[0].t) / (w[1].t - w[0].t) } else { 1.0 };
            return (w[0].x + f * (w[1].x - w[0].x), w[0].y + f * (w[1].y - w[0].y));
        }
    }
    let last = knots[knots.len() - 1];
    (last.x, last.y)
}

#[tokio::test(flavor = "multi_thread")]
async fn two_robots_crossing_on_the_schedule_get_itineraries_that_never_meet() {
    let mut st = settings("replan_schedule");
    st.replan.coordination = nomopp_planning::replan::Coordination::Schedule;
    let h = Harness::start(st).await;
    let mut map = open_map(300, 200, 0.1);
    block(&mut map, 0..1, 0..1);
    h.put_map("floor", &map).await;
    let schedules = within("schedule subscriber", h.client.declare_subscriber(keys::schedule(h.prefix(), "floor"))).await.unwrap();
    let a = tracked_plan(&h, "r1", "floor", (2.0, 8.0, 0.0), (27.0, 8.0, 0.0)).await;
    let b = tracked_plan(&h, "r2", "floor", (9.0, 18.0, -std::f64::consts::FRAC_PI_2), (9.0, 1.5, -std::f64::consts::FRAC_PI_2)).await;
    // The same crossing as the reactive test: driven as planned they would meet near (9, 8).
    // r2 reports first, then r1, then r2 again three seconds on: each state re-times the
    // robot that sent it against those it gives way to.
    state(&h, "r2", &b, b.path[0], 1.0, -3.0).await;
    state(&h, "r1", &a, a.path[0], 1.0, 0.0).await;
    h.examined("r1", 0.0).await;
    let mut s = 0.0;
    let mut at = 0;
    while s < 3.0 && at + 1 < b.path.len() {
        s += (b.path[at + 1].x - b.path[at].x).hypot(b.path[at + 1].y - b.path[at].y);
        at += 1;
    }
    state(&h, "r2", &b, b.path[at], 1.0, 0.0).await;
    h.examined("r2", 0.0).await;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    let schedule = loop {
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        let sample = tokio::time::timeout(left, schedules.recv_async())
            .await
            .expect("a schedule with both robots timed")
            .expect("schedule subscriber open");
        let s: nomopp_proto::schedule::Schedule = serde_json::from_slice(&sample.payload().to_bytes()).expect("Schedule JSON");
        if s.stamp >= 0.0 && s.robots.len() == 2 && s.robots.iter().all(|r| !r.itinerary.is_empty()) && s.robots.iter().any(|r| r.scheduled) {
            break s;
        }
    };
    assert_eq!(schedule.coordination, "schedule");
    let (r1, r2) = (&schedule.robots[0], &schedule.robots[1]);
    let clear = r1.radius + r2.radius;
    let end = r1.itinerary.last().unwrap().t.max(r2.itinerary.last().unwrap().t);
    let mut t = schedule.stamp;
    let mut closest = f64::INFINITY;
    while t <= end {
        let (p, q) = (at_time(&r1.itinerary, t), at_time(&r2.itinerary, t));
        closest = closest.min((p.0 - q.0).hypot(p.1 - q.1));
        t += 0.05;
    }
    assert!(closest >= clear, "itineraries come within {closest:.2} m of each other (discs need {clear:.2} m)");
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn a_new_map_version_rechecks_tracked_paths() {
    let h = Harness::start(settings("replan_map")).await;
    let mut map = floor();
    h.put_map("floor", &map).await;
    let plan = tracked_plan(&h, "r1", "floor", (2.0, 6.0, 0.0), (27.0, 6.0, 0.0)).await;
    let sub = replans(&h, "r1").await;
    state(&h, "r1", &plan, plan.path[0], 1.0, 0.0).await;
    // A wall across the path at x = 15 m, open at the top.
    block(&mut map, 150..153, 0..90);
    h.put_map("floor", &map).await;
    let r = next_replan(&sub, Duration::from_secs(10)).await.expect("a replan for the new map");
    assert_eq!(r.action, ReplanAction::Follow);
    assert_eq!(r.reason.kind, "map_changed");
    check_on(&map, &r.path, plan.path[0], *plan.path.last().unwrap());
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn a_tracked_reverse_plan_is_watched_with_its_directions() {
    let h = Harness::start(settings("replan_reverse")).await;
    // A 1 m wide dead-end bay east of x = 9 m in a 16 x 10 m room.
    let mut map = open_map(160, 100, 0.1);
    block(&mut map, 90..160, 0..45);
    block(&mut map, 90..160, 55..100);
    block(&mut map, 150..160, 45..55);
    h.put_map("garage", &map).await;
    let mut body = request("garage", "hybrid_astar", (14.0, 5.0, 0.0), (4.0, 6.0, std::f64::consts::FRAC_PI_2));
    body["robot"] = serde_json::json!({"radius": R, "min_turning_radius": 1.0, "speed": 1.0});
    body["time_limit_s"] = serde_json::json!(5.0);
    body["reverse"] = serde_json::json!({"enabled": true});
    let plan = h.plan_ext("r1", &body).await.expect("a tracked reverse plan");
    let dirs = plan.directions.clone().expect("it backs out of the bay");
    let sub = replans(&h, "r1").await;
    // The robot has backed out of the bay and stands at the cusp, facing the room. A box
    // three metres ahead on the forward part of its way (in view): the Replan around it
    // keeps the backward stretch as it was and says so.
    let cusp = dirs.iter().position(|d| *d == nomopp_proto::msg::Direction::Forward).expect("it drives forward after backing out");
    assert!(cusp > 0 && dirs[..cusp].iter().all(|d| *d == nomopp_proto::msg::Direction::Reverse));
    let path = &plan.base.path;
    let along = |i: usize| -> f64 { path[..=i].windows(2).map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y)).sum() };
    let now = along(cusp) / 0.5;
    state(&h, "r1", &plan.base, path[cusp], 0.5, now).await;
    let ahead = (cusp..path.len()).find(|&i| along(i) - along(cusp) >= 3.0).expect("three metres of forward path");
    let at = path[ahead];
    obstacle(&h, "garage", "box", Obstacle { x: at.x, y: at.y, radius: 0.3, vx: 0.0, vy: 0.0, stamp: now }).await;

    let r = next_replan(&sub, Duration::from_secs(10)).await.expect("a replan for the box");
    let rd = r.directions.as_ref().expect("a Replan of a path that backs up carries its directions");
    assert_eq!(rd.len(), r.path.len());
    let f = r.from_index as usize;
    assert_eq!(&rd[..f], &dirs[..f], "the stretch before the splice keeps its directions");
    assert!(rd[..f].contains(&nomopp_proto::msg::Direction::Reverse), "the backward stretch is not replaced");
    h.stop().await.unwrap();
}
