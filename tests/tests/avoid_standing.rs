//! End-to-end test of the `avoid_standing` plan option over real zenoh on loopback: a plan
//! goes around the robots and obstacles that stand on its map, not through them, and what
//! moves is left to the tracker.
use nomopp_e2e::*;
use nomopp_proto::keys;
use nomopp_proto::msg::{Map, Obstacle, PlanResponse, Pose, RobotState};
use nomopp_planning::grid::OccupancyGrid;
use nomopp_planning::path_check::{check_path, PathContract};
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
