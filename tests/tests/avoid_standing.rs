//! End-to-end test of the `avoid_standing` plan option over real zenoh on loopback: a plan
//! goes around the robots and obstacles that stand on its map, not through them, and what
//! moves is left to the tracker.
use nomopp_e2e::*;
use nomopp_proto::keys;
use nomopp_proto::msg::{Map, Obstacle, PlanResponse, Pose, RobotState};
use nomopp_planning::grid::OccupancyGrid;
use nomopp_planning::path_check::{check_path, check_path_with_directions, PathContract};
use nomopp_planning::search::RobotModel;
use serde_json::json;
use zenoh::bytes::Encoding;

/// 30 x 10 m at 0.1 m: a one-lane aisle along the bottom (1.2 m wide, under a wall from
/// x = 5 to 25 m) and an open way round above the wall.
fn aisle_map() -> Map {
    let mut m = open_map(300, 100, 0.1);
    block(&mut m, 50..250, 12..16);
    m
}

const S: (f64, f64, f64) = (2.0, 0.6, 0.0);
const G: (f64, f64, f64) = (28.0, 0.6, 0.0);

async fn put(h: &Harness, key: String, body: Vec<u8>) {
    within("put", h.client.put(key, body).encoding(Encoding::APPLICATION_JSON)).await.unwrap();
}

async fn robot_at(h: &Harness, robot: &str, x: f64, y: f64, speed: f64) {
    let s = RobotState { map_id: "aisle".into(), pose: Pose { x, y, theta: 0.0 }, speed, stamp: 1.0, plan_id: None, session: None };
    put(h, keys::robot_state(h.prefix(), robot), serde_json::to_vec(&s).unwrap()).await;
}

/// The closest the path's centre line comes to `(x, y)`.
fn closest(p: &PlanResponse, x: f64, y: f64) -> f64 {
    p.path.iter().map(|q| (q.x - x).hypot(q.y - y)).fold(f64::INFINITY, f64::min)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_plan_goes_around_what_stands_and_through_what_moves() {
    let h = Harness::start(settings("avoid-standing")).await;
    let map = aisle_map();
    h.put_map("aisle", &map).await;
    let grid = OccupancyGrid::from_map(&map).unwrap();
    let car = PathContract::car(pose(S), pose(G), &RobotModel::default(), map.resolution);
    let mut plain = request("aisle", "hybrid_astar", S, G);
    plain["track"] = json!(false);
    let mut around = plain.clone();
    around["avoid_standing"] = json!(true);

    // r2 stands in the middle of the one-lane aisle.
    robot_at(&h, "r2", 15.0, 0.6, 0.0).await;
    h.settle("r2's state held", |w| w.robot_state("r2").is_some()).await;

    // On the map alone the way is the aisle, through r2.
    let through = h.plan("r1", &plain).await.expect("a plan on the map alone");
    check_path(&grid, &through.path, &car).unwrap();
    assert!(closest(&through, 15.0, 0.6) < 0.1, "the plain plan takes the aisle");

    // Around what stands: over the wall, clear of r2's disc (both radii and the margin).
    let over = h.plan("r1", &around).await.expect("a plan around r2");
    check_path(&grid, &over.path, &car).unwrap();
    assert!(closest(&over, 15.0, 0.6) >= 0.3 + 0.3 + 0.1 - 1e-6, "the plan passes r2 at {:.2} m", closest(&over, 15.0, 0.6));
    assert!(over.path.iter().any(|q| q.y > 1.6), "it takes the way round above the wall");

    // A robot that drives is not planned around (the tracker keeps plans clear of movers).
    robot_at(&h, "r2", 15.0, 0.6, 1.0).await;
    h.settle("r2 drives", |w| w.robot_state("r2").is_some_and(|s| s.speed == 1.0)).await;
    let moving = h.plan("r1", &around).await.expect("a plan past a driving robot");
    assert!(closest(&moving, 15.0, 0.6) < 0.1, "a driving robot is no blocker");

    // An obstacle that stands in the aisle is planned around the same way.
    let o = Obstacle { x: 12.0, y: 0.6, radius: 0.3, vx: 0.0, vy: 0.0, stamp: 1.0 };
    put(&h, keys::obstacle(h.prefix(), "aisle", "box"), serde_json::to_vec(&o).unwrap()).await;
    h.settle("the box held", |w| w.obstacle("aisle", "box").is_some()).await;
    let by_box = h.plan("r1", &around).await.expect("a plan around the box");
    assert!(closest(&by_box, 12.0, 0.6) >= 0.3 + 0.3 + 0.1 - 1e-6);

    // A blocker on the robot's own start is left out: a robot can plan out of where it is.
    robot_at(&h, "r3", 2.2, 0.6, 0.0).await;
    h.settle("r3 held", |w| w.robot_state("r3").is_some()).await;
    h.plan("r1", &around).await.expect("a plan from a start another robot touches");
    h.stop().await.unwrap();
}

/// Two robots nose to nose in the one-lane aisle, both asking to be planned around what
/// stands: the one that yields (the greater id) is planned away from the other, clear of it
/// all along; the one with priority is planned on through (the tracker holds it until the
/// way is clear). Re-planned through each other, both would drive back into the other.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn of_two_robots_nose_to_nose_the_one_that_yields_is_planned_away() {
    let h = Harness::start(settings("avoid-standing-priority")).await;
    let map = aisle_map();
    h.put_map("aisle", &map).await;
    // r0 (priority) faces -x at x = 15.0, r9 (yields to r0) faces +x 0.65 m behind it:
    // their discs (0.3 m each, grown by the 0.1 m margin) touch each other's start.
    let (r0, r9) = ((15.0, 0.6, std::f64::consts::PI), (14.35, 0.6, 0.0));
    robot_at(&h, "r0", r0.0, r0.1, 0.0).await;
    robot_at(&h, "r9", r9.0, r9.1, 0.0).await;
    h.settle("both states held", |w| w.robot_state("r0").is_some() && w.robot_state("r9").is_some()).await;
    let ask = |start: (f64, f64, f64), goal: (f64, f64, f64)| {
        let mut body = request("aisle", "hybrid_astar", start, goal);
        body["track"] = json!(false);
        body["avoid_standing"] = json!(true);
        body["reverse"] = json!({"enabled": true});
        body
    };

    // r9 wants to pass r0 (goal beyond it): planned away, never closer to r0 than where it
    // stands now, less a centimetre.
    let mut tracked = ask(r9, G);
    tracked["track"] = json!(true);
    let away_ext = h.plan_ext("r9", &tracked).await.expect("a way round r0 for r9");
    let grid = OccupancyGrid::from_map(&map).unwrap();
    let contract = |from: (f64, f64, f64), to: (f64, f64, f64)| PathContract::car(pose(from), pose(to), &RobotModel::default(), map.resolution);
    check_path_with_directions(&grid, &away_ext.base.path, away_ext.directions.as_deref(), &contract(r9, G)).unwrap();
    let away = away_ext.base;
    // Its tracked plan names r0 as the robot it backs away from: r0 predicts it while near.
    h.settle("r9's plan tracked as backing away from r0", |w| w.tracked_plan("r9").is_some_and(|p| p.backs_off_from == ["r0"])).await;
    let gap: f64 = (r0.0 - r9.0).abs();
    let nearest = closest(&away, r0.0, r0.1);
    assert!(nearest >= gap - 0.01, "r9's plan comes within {nearest:.3} m of r0 (stands {gap:.2} m away)");
    assert!(away.path.iter().any(|q| q.y > 1.6), "r9 is sent round above the wall");

    // r0 wants to pass r9 (goal behind it): r9 yields, so its disc is left out and r0's
    // plan goes straight down the aisle through where r9 stands.
    let back = (S.0, S.1, std::f64::consts::PI);
    let on_ext = h.plan_ext("r0", &ask(r0, back)).await.expect("a plan on for r0");
    check_path_with_directions(&grid, &on_ext.base.path, on_ext.directions.as_deref(), &contract(r0, back)).unwrap();
    let on = on_ext.base;
    assert!(closest(&on, r9.0, r9.1) < 0.1, "r0 is planned on through the aisle");
    assert!(on.path.iter().all(|q| q.y < 1.2), "r0 stays in the aisle");
    h.stop().await.unwrap();
}
