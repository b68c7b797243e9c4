//! End-to-end tests of `planner-service serve`: the service runs in-process on its own
//! loopback port with multicast scouting off, clients are real zenoh sessions connected to it,
//! and every await has a timeout (see `nomopp_e2e::within`).
//!
//! Every error code that can be provoked from outside is provoked here. `internal` cannot:
//! it is the answer to a worker panic or a lost pool, which no input reaches (the pool's
//! panic path is covered by the unit test in `planner-service/src/service/workers.rs`).
use nomopp_e2e::*;
use nomopp_proto::msg::{Direction, Map, PlanResponse};
use nomopp_proto::{keys, Error, ErrorCode};
use nomopp_planning::grid::OccupancyGrid;
use nomopp_planning::path_check::{check_path, check_path_with_directions, PathContract};
use nomopp_planning::search::RobotModel;
use nomopp_net::MapPublisher;
use serde_json::json;
use std::sync::Arc;
use std::time::Duration;
use zenoh::bytes::Encoding;
use zenoh::sample::SampleKind;

fn grid(map: &Map) -> OccupancyGrid {
    OccupancyGrid::from_map(map).unwrap()
}

/// The contract of a grid A* path (headings along travel, goal within one cell).
fn astar_contract(map: &Map, start: (f64, f64, f64), goal: (f64, f64, f64), radius: f64) -> PathContract {
    PathContract::grid(pose(start), pose(goal), radius, map.resolution).with_goal_tolerance(map.resolution, None)
}

fn check_astar(map: &Map, resp: &PlanResponse, start: (f64, f64, f64), goal: (f64, f64, f64)) -> Result<(), String> {
    check_path(&grid(map), &resp.path, &astar_contract(map, start, goal, 0.3))
}

fn code(r: Result<PlanResponse, Error>) -> ErrorCode {
    match r {
        Ok(p) => panic!("expected an error, got a plan of {} poses", p.path.len()),
        Err(e) => {
            assert!(!e.message.is_empty());
            e.code
        }
    }
}

/// A 1000 x 1000 map (0.1 m cells) whose start sits in a cup facing the goal: A* floods the
/// cup (about 270 000 cells) before it finds the way round.
fn trap_map() -> Map {
    let mut m = open_map(1000, 1000, 0.1);
    block(&mut m, 500..506, 50..950);
    block(&mut m, 200..506, 50..56);
    block(&mut m, 200..506, 944..950);
    m
}
const TRAP_START: (f64, f64, f64) = (30.0, 50.0, 0.0);
const TRAP_GOAL: (f64, f64, f64) = (95.0, 50.0, 0.0);

fn slow_request(time_limit_s: f64) -> serde_json::Value {
    let mut r = request("trap", "astar", TRAP_START, TRAP_GOAL);
    r["time_limit_s"] = json!(time_limit_s);
    r
}

/// 40 x 40 cells of 0.25 m (10 m square) with a wall across the middle and a gap at the top.
fn wall_map() -> Map {
    let mut m = open_map(40, 40, 0.25);
    block(&mut m, 19..21, 0..32);
    m
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn plan_round_trip_returns_a_valid_tracked_path() {
    let h = Harness::start(settings("roundtrip")).await;
    let map = wall_map();
    h.put_map("w", &map).await;
    let (s, g) = ((1.0, 1.0, 0.0), (9.0, 1.0, 0.0));
    let resp = h.plan("r1", &request("w", "astar", s, g)).await.expect("astar plan");
    assert_eq!((resp.robot_id.as_str(), resp.map_id.as_str(), resp.planner.as_str()), ("r1", "w", "astar"));
    check_astar(&map, &resp, s, g).unwrap();
    assert!(resp.length >= 16.0, "the wall forces a detour, length {}", resp.length);
    assert!(resp.planning_time_s >= 0.0 && resp.expansions > 0);
    let tracked = h.world.tracked_plan("r1").expect("tracked");
    assert_eq!(tracked.plan_id, resp.plan_id);
    assert_eq!(tracked.path.len(), resp.path.len());

    // Plan ids are unique; track: false leaves the registry alone.
    let mut req = request("w", "astar", s, g);
    req["track"] = json!(false);
    let again = h.plan("r2", &req).await.unwrap();
    assert_ne!(again.plan_id, resp.plan_id);
    assert!(h.world.tracked_plan("r2").is_none());

    // The default planner is hybrid_astar.
    let mut req = request("w", "astar", (1.0, 1.0, 0.0), (9.0, 9.0, 0.0));
    req.as_object_mut().unwrap().remove("planner");
    let hy = h.plan("r3", &req).await.expect("hybrid_astar plan");
    assert_eq!(hy.planner, "hybrid_astar");
    let c = PathContract::car(pose((1.0, 1.0, 0.0)), pose((9.0, 9.0, 0.0)), &RobotModel::default(), map.resolution)
        .with_goal_tolerance(0.5, Some(0.35));
    check_path(&grid(&map), &hy.path, &c).unwrap();
    h.stop().await.unwrap();
}

/// A 16 x 10 m room at 0.1 m whose east part is solid but for a 1 m wide dead-end bay
/// along y = 5 m: too narrow to turn in with a 1 m turning radius.
fn garage_map() -> Map {
    let mut m = open_map(160, 100, 0.1);
    block(&mut m, 90..160, 0..45);
    block(&mut m, 90..160, 55..100);
    block(&mut m, 150..160, 45..55);
    m
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reverse_driving_is_planned_over_the_wire_when_asked() {
    let h = Harness::start(settings("reverse")).await;
    let map = garage_map();
    h.put_map("garage", &map).await;
    let (s, g) = ((14.0, 5.0, 0.0), (4.0, 6.0, std::f64::consts::FRAC_PI_2));
    let mut req = request("garage", "hybrid_astar", s, g);
    req["track"] = json!(false);
    req["time_limit_s"] = json!(20.0);
    // A v1 request: forward only, and the bay has no way out forward.
    assert_eq!(code(h.plan("r1", &req).await), ErrorCode::NoPath);

    req["reverse"] = json!({"enabled": true});
    let resp = h.plan_ext("r1", &req).await.expect("a reverse plan");
    let dirs = resp.directions.as_ref().expect("the path drives backward, so directions are sent");
    let c = PathContract::car(pose(s), pose(g), &RobotModel::default(), map.resolution);
    check_path_with_directions(&grid(&map), &resp.base.path, Some(dirs), &c).unwrap();
    for (p, d) in resp.base.path.iter().zip(dirs) {
        if p.x > 9.5 {
            assert_eq!(*d, Direction::Reverse, "inside the bay at ({:.2}, {:.2})", p.x, p.y);
        }
    }

    // Out of the bay's reach, reverse is allowed but not needed: no directions at all.
    let mut open = request("garage", "hybrid_astar", (2.0, 2.0, 0.0), (7.0, 2.0, 0.0));
    open["track"] = json!(false);
    open["reverse"] = json!({"enabled": true});
    let fwd = h.plan_ext("r2", &open).await.expect("a forward plan");
    assert!(fwd.directions.is_none(), "{:?}", fwd.directions);

    // A tracked reverse plan is watched with its directions (a car that braked to a stop
    // facing a wall backs out).
    let mut tracked = req.clone();
    tracked["track"] = json!(true);
    let t = h.plan_ext("r1", &tracked).await.expect("a tracked reverse plan");
    let held = h.world.tracked_plan("r1").expect("tracked");
    assert_eq!(held.plan_id, t.base.plan_id);
    assert_eq!(held.directions.as_deref(), t.directions.as_ref(), "the tracked plan keeps its directions");
    // Reverse is refused where it cannot be honoured: another planner, a penalty below 1.
    let mut astar = req.clone();
    astar["planner"] = json!("astar");
    assert_eq!(code(h.plan("r1", &astar).await), ErrorCode::InvalidRequest);
    let mut low = req.clone();
    low["reverse"] = json!({"enabled": true, "penalty": 0.5});
    assert_eq!(code(h.plan("r1", &low).await), ErrorCode::InvalidRequest);
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_provokable_error_code_comes_back() {
    let h = Harness::start(settings("errors")).await;
    let map = wall_map();
    h.put_map("w", &map).await;
    let ok = request("w", "astar", (1.0, 1.0, 0.0), (9.0, 1.0, 0.0));

    // invalid_request: bad JSON, missing field, wrong type, non-finite number, bad robot id,
    // no payload, unknown planner, a bad robot parameter.
    for body in [
        b"{not json".to_vec(),
        br#"{"map_id":"w","start":{"x":1,"y":1},"goal":{"x":9,"y":1,"theta":0}}"#.to_vec(),
        br#"{"map_id":"w","start":"here","goal":{"x":9,"y":1,"theta":0}}"#.to_vec(),
        br#"{"map_id":"w","start":{"x":1e999,"y":1,"theta":0},"goal":{"x":9,"y":1,"theta":0}}"#.to_vec(),
        br#"{"map_id":"w","start":{"x":1,"y":1,"theta":0},"goal":{"x":9,"y":1,"theta":0},"planner":"dijkstra"}"#.to_vec(),
        br#"{"map_id":"w","start":{"x":1,"y":1,"theta":0},"goal":{"x":9,"y":1,"theta":0},"robot":{"radius":-1}}"#.to_vec(),
        br#"{"map_id":"a/b","start":{"x":1,"y":1,"theta":0},"goal":{"x":9,"y":1,"theta":0}}"#.to_vec(),
        Vec::new(),
    ] {
        let text = String::from_utf8_lossy(&body).to_string();
        assert_eq!(code(h.plan_raw("r1", body).await), ErrorCode::InvalidRequest, "{text}");
    }
    let long_id = "r".repeat(keys::MAX_ID_LEN + 1);
    assert_eq!(code(h.plan(&long_id, &ok).await), ErrorCode::InvalidRequest);
    // A get without any payload at all.
    let replies = within("get", h.client.get(keys::plan(h.prefix(), "r1"))).await.unwrap();
    let reply = within("reply", replies.recv_async()).await.unwrap();
    let e: Error = serde_json::from_slice(&reply.result().unwrap_err().payload().to_bytes()).unwrap();
    assert_eq!(e.code, ErrorCode::InvalidRequest);

    assert_eq!(code(h.plan("r1", &request("nope", "astar", (1.0, 1.0, 0.0), (2.0, 2.0, 0.0))).await), ErrorCode::UnknownMap);
    assert_eq!(code(h.plan("r1", &request("w", "astar", (-1.0, 1.0, 0.0), (9.0, 1.0, 0.0))).await), ErrorCode::OutOfBounds);
    assert_eq!(code(h.plan("r1", &request("w", "astar", (1.0, 1.0, 0.0), (9.0, 11.0, 0.0))).await), ErrorCode::OutOfBounds);
    // The wall covers x in [4.75, 5.25): a centre at 5.0 is inside it.
    assert_eq!(code(h.plan("r1", &request("w", "astar", (5.0, 1.0, 0.0), (9.0, 1.0, 0.0))).await), ErrorCode::StartBlocked);
    assert_eq!(code(h.plan("r1", &request("w", "astar", (1.0, 1.0, 0.0), (5.0, 1.0, 0.0))).await), ErrorCode::GoalBlocked);
    // A goal walled in on every side.
    let mut boxed = open_map(40, 40, 0.25);
    block(&mut boxed, 28..40, 28..30);
    block(&mut boxed, 28..30, 28..40);
    h.put_map("boxed", &boxed).await;
    assert_eq!(code(h.plan("r1", &request("boxed", "astar", (1.0, 1.0, 0.0), (9.0, 9.0, 0.0))).await), ErrorCode::NoPath);

    // timeout: a tiny time limit on a big map.
    h.put_map("trap", &trap_map()).await;
    assert_eq!(code(h.plan("r1", &slow_request(0.001)).await), ErrorCode::Timeout);

    // After all that, the service still plans.
    check_astar(&map, &h.plan("r1", &ok).await.unwrap(), (1.0, 1.0, 0.0), (9.0, 1.0, 0.0)).unwrap();
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_service_answers_overloaded_at_once() {
    let mut s = settings("overload");
    s.workers = 1;
    s.queue_depth = 0;
    let h = Harness::start(s).await;
    h.put_map("trap", &trap_map()).await;
    let body = serde_json::to_vec(&slow_request(1.0)).unwrap();
    let mut tasks = Vec::new();
    for i in 0..8 {
        let (c, p, b) = (h.client.clone(), h.prefix().to_string(), body.clone());
        tasks.push(tokio::spawn(async move { plan_raw(&c, &p, &format!("r{i}"), b).await }));
    }
    let (mut overloaded, mut served) = (0, 0);
    for t in tasks {
        match within("concurrent plan", t).await.unwrap() {
            Err(e) if e.code == ErrorCode::Overloaded => overloaded += 1,
            Ok(_) => served += 1,
            Err(e) if e.code == ErrorCode::Timeout => served += 1,
            Err(e) => panic!("unexpected {e}"),
        }
    }
    assert!(overloaded >= 1, "no query was refused");
    assert!(served >= 1, "every query was refused");
    // Capacity comes back once the plans are done.
    let mut ok = request("trap", "astar", (1.0, 1.0, 0.0), (2.0, 1.0, 0.0));
    ok["track"] = json!(false);
    h.plan("r0", &ok).await.expect("plan after overload");
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_and_oversized_updates_are_dropped_and_the_last_good_state_kept() {
    let mut s = settings("malformed");
    s.limits.max_payload_bytes = 64 * 1024;
    s.limits.max_map_cells = 5000;
    s.limits.max_obstacles_per_map = 2;
    let h = Harness::start(s).await;
    let p = h.prefix().to_string();
    let map = wall_map();
    let v1 = h.put_map("w", &map).await;
    let put = |key: String, body: Vec<u8>| {
        let c = h.client.clone();
        async move { within("put", c.put(key, body).encoding(Encoding::APPLICATION_JSON)).await.unwrap() }
    };

    // Maps: bad JSON, wrong data length, a value out of range, NaN-ish resolution, too many
    // cells, too many bytes, a bad id chunk.
    let mut short = map.clone();
    short.data.pop();
    let mut bad_value = map.clone();
    bad_value.data[3] = 101;
    let big = open_map(100, 100, 0.1); // 10 000 cells > 5 000
    let huge = vec![b' '; 70 * 1024];
    for body in [
        b"{".to_vec(),
        serde_json::to_vec(&short).unwrap(),
        serde_json::to_vec(&bad_value).unwrap(),
        br#"{"width":1,"height":1,"resolution":1e999,"origin":{"x":0,"y":0},"data":[0]}"#.to_vec(),
        serde_json::to_vec(&big).unwrap(),
        huge.clone(),
    ] {
        put(keys::map(&p, "w"), body).await;
    }
    put(format!("{p}/maps/w x"), serde_json::to_vec(&map).unwrap()).await;
    // The maps subscription handles samples in order: once this sentinel is in, every bad
    // payload above has been seen.
    h.put_map("sentinel", &open_map(4, 4, 1.0)).await;
    assert_eq!(h.world.map_version("w"), Some(v1), "a bad map replaced the good one");
    assert_eq!(h.world.map_ids(), vec!["sentinel".to_string(), "w".to_string()]);

    // Obstacles: a good one, then bad ones, an older stamp, one beyond the per-map limit.
    let ob = |x: f64, stamp: f64| json!({"x": x, "y": 1.0, "radius": 0.2, "vx": 0.0, "vy": 0.0, "stamp": stamp});
    let okey = |id: &str| keys::obstacle(&p, "w", id);
    let mut changes = h.world.changes();
    put(okey("o1"), serde_json::to_vec(&ob(1.0, 10.0)).unwrap()).await;
    within("obstacle", async {
        while h.world.obstacles("w").is_empty() {
            changes.changed().await.unwrap();
        }
    })
    .await;
    for body in [
        b"[]".to_vec(),
        br#"{"x":1,"y":1,"radius":-0.2,"vx":0,"vy":0,"stamp":11}"#.to_vec(),
        br#"{"x":1,"y":1,"radius":0.2,"vx":0,"stamp":11}"#.to_vec(),
        serde_json::to_vec(&ob(2.0, 9.0)).unwrap(),
        huge.clone(),
    ] {
        put(okey("o1"), body).await;
    }
    put(okey("o2"), serde_json::to_vec(&ob(3.0, 1.0)).unwrap()).await;
    put(okey("o3"), serde_json::to_vec(&ob(4.0, 1.0)).unwrap()).await; // over the limit of 2
    put(okey("o2"), serde_json::to_vec(&ob(5.0, 2.0)).unwrap()).await; // sentinel: newer o2
    within("obstacle sentinel", async {
        while h.world.obstacles("w").iter().all(|(_, o)| o.x != 5.0) {
            changes.changed().await.unwrap();
        }
    })
    .await;
    let obs = h.world.obstacles("w");
    assert_eq!(obs.len(), 2, "{obs:?}");
    assert_eq!((obs[0].0.as_str(), obs[0].1.x, obs[0].1.stamp), ("o1", 1.0, 10.0));
    // A delete removes.
    within("delete", h.client.delete(okey("o1"))).await.unwrap();
    within("obstacle delete", async {
        while h.world.obstacles("w").len() != 1 {
            changes.changed().await.unwrap();
        }
    })
    .await;

    // Robot states: good, then malformed, older, oversized; then a newer sentinel.
    let st = |x: f64, stamp: f64| json!({"map_id": "w", "pose": {"x": x, "y": 1.0, "theta": 0.0}, "speed": 0.5, "stamp": stamp});
    let rkey = keys::robot_state(&p, "r1");
    put(rkey.clone(), serde_json::to_vec(&st(1.0, 5.0)).unwrap()).await;
    for body in [
        b"nope".to_vec(),
        br#"{"map_id":"w","pose":{"x":1,"y":1,"theta":0},"speed":-1,"stamp":6}"#.to_vec(),
        br#"{"map_id":"w b","pose":{"x":1,"y":1,"theta":0},"speed":1,"stamp":6}"#.to_vec(),
        serde_json::to_vec(&st(2.0, 4.0)).unwrap(),
        huge,
    ] {
        put(rkey.clone(), body).await;
    }
    put(keys::robot_state(&p, "r2"), serde_json::to_vec(&st(3.0, 1.0)).unwrap()).await;
    within("robot sentinel", async {
        while h.world.robot_state("r2").is_none() {
            changes.changed().await.unwrap();
        }
    })
    .await;
    let r1 = h.world.robot_state("r1").unwrap();
    assert_eq!((r1.pose.x, r1.stamp), (1.0, 5.0));

    // And the service still answers.
    let resp = h.plan("r1", &request("w", "astar", (1.0, 1.0, 0.0), (9.0, 1.0, 0.0))).await.unwrap();
    check_astar(&map, &resp, (1.0, 1.0, 0.0), (9.0, 1.0, 0.0)).unwrap();
    assert_eq!(h.world.tracked_plan("r1").unwrap().stamp, Some(5.0));
    // A map delete makes it unknown.
    within("delete map", h.client.delete(keys::map(&p, "sentinel"))).await.unwrap();
    h.wait_map("sentinel", |v| v.is_none(), &mut changes).await;
    assert_eq!(
        code(h.plan("r1", &request("sentinel", "astar", (1.0, 1.0, 0.0), (2.0, 2.0, 0.0))).await),
        ErrorCode::UnknownMap
    );
    h.stop().await.unwrap();
}

/// 2000 x 2000 cells (4 million) with the goal walled in: grid A* must expand every free cell
/// before it can say `no_path`, which keeps a worker busy for a while whatever its speed.
fn sealed_map() -> Map {
    let mut m = open_map(2000, 2000, 0.05);
    block(&mut m, 1900..2000, 1900..1902);
    block(&mut m, 1900..1902, 1900..2000);
    m
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_plan_in_flight_keeps_the_map_version_it_started_with() {
    let mut s = settings("replace");
    s.workers = 1;
    s.queue_depth = 1;
    s.max_time_limit_s = 8.0;
    let h = Harness::start(s).await;
    h.put_map("sealed", &sealed_map()).await;
    // The scenario needs the queued plan still waiting when the map is swapped; on a loaded
    // machine the blocker can end first. Such an attempt proves nothing either way and is
    // tried again on a fresh map (three attempts at most, then the test fails).
    let mut proved = false;
    for attempt in 0..3 {
        let (m, ra, rb) = (format!("m{attempt}"), format!("ra{attempt}"), format!("rb{attempt}"));
        if in_flight_keeps_its_version(&h, &m, &ra, &rb).await {
            proved = true;
            break;
        }
    }
    assert!(proved, "in three attempts the plan finished before the swap: the test proved nothing");
    h.stop().await.unwrap();
}

/// One attempt of [`a_plan_in_flight_keeps_the_map_version_it_started_with`] on map `m`:
/// false when the queued plan finished before the swap (nothing shown), else the checks.
async fn in_flight_keeps_its_version(h: &Harness, m: &str, ra: &str, rb: &str) -> bool {
    let v1_map = open_map(60, 20, 0.5);
    let v1 = h.put_map(m, &v1_map).await;
    let (st, go) = ((2.0, 5.0, 0.0), (28.0, 5.0, 0.0));

    // Occupy the only worker, then queue a plan on m (version 1). The blocker is an RRT for
    // the sealed corner: it never finds a path and tries a Dubins shot of up to 100 m at the
    // goal from each of up to 50 000 nodes, which takes seconds (about 5 s here, alone; its
    // 8 s limit if slower). (Grid A* was used
    // before: jump point search crosses the open map so fast that, on a loaded machine, it
    // could end before the probe below saw the queue full.) Its 8 s leave room for the
    // probes and the map swap on a machine loaded by other work (3 s did not, once).
    let mut slow = request("sealed", "rrt", (1.0, 1.0, 0.0), (97.5, 97.5, 0.0));
    slow["time_limit_s"] = json!(8.0);
    let blocker = send_plan(&h.client, h.prefix(), "blocker", serde_json::to_vec(&slow).unwrap()).await;
    let queued = send_plan(&h.client, h.prefix(), ra, serde_json::to_vec(&request(m, "astar", st, go)).unwrap()).await;
    let blocker = tokio::spawn(blocker.reply());
    let queued = tokio::spawn(queued.reply());
    // The service handles queries in order: once a probe sent after them is refused
    // `overloaded`, both are admitted, and the queued one holds version 1.
    loop {
        let probe = h.plan("probe", &request("nomap", "astar", (1.0, 1.0, 0.0), (2.0, 2.0, 0.0))).await;
        match probe {
            Err(e) if e.code == ErrorCode::Overloaded => break,
            Err(e) if e.code == ErrorCode::UnknownMap => assert!(!queued.is_finished(), "the blocker did not block"),
            other => panic!("unexpected probe answer {other:?}"),
        }
    }
    // Replace m while that plan waits: a wall across the straight line, a gap at the top.
    let mut v2_map = v1_map.clone();
    block(&mut v2_map, 28..32, 0..16);
    let v2 = h.put_map(m, &v2_map).await;
    assert!(v2 > v1);
    let in_flight_during_swap = !queued.is_finished();

    let old = within("queued plan", queued).await.unwrap().expect("plan on the old version");
    let blocked = within("blocker", blocker).await.unwrap();
    assert!(matches!(&blocked, Err(e) if matches!(e.code, ErrorCode::NoPath | ErrorCode::Timeout)), "{blocked:?}");
    check_astar(&v1_map, &old, st, go).expect("valid on version 1");
    assert!(check_astar(&v2_map, &old, st, go).is_err(), "the in-flight plan saw version 2");
    assert_eq!(h.world.tracked_plan(ra).unwrap().map_version, v1);
    if !in_flight_during_swap {
        return false;
    }

    let new = h.plan(rb, &request(m, "astar", st, go)).await.expect("plan on the new version");
    check_astar(&v2_map, &new, st, go).expect("valid on version 2");
    assert_eq!(h.world.tracked_plan(rb).unwrap().map_version, v2);
    true
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_late_joining_service_gets_maps_from_their_publishers() {
    // The publisher puts its map before any planner exists: the put reaches nobody.
    let pub_port = free_port();
    let publisher_session = open(listen_config(pub_port)).await;
    let s = settings("late");
    let map = wall_map();
    let publisher = within("map publisher", MapPublisher::declare(&publisher_session, &s.prefix, "late", &map))
        .await
        .unwrap();

    // The service starts afterwards, connected to the publisher.
    let port = free_port();
    let h = Harness::start_with(s, listen_and_connect_config(port, &[pub_port]), port).await;
    assert!(h.world.map_version("late").is_some(), "the start-up fetch did not load the map");
    let resp = h.plan("r1", &request("late", "astar", (1.0, 1.0, 0.0), (9.0, 1.0, 0.0))).await.unwrap();
    check_astar(&map, &resp, (1.0, 1.0, 0.0), (9.0, 1.0, 0.0)).unwrap();

    // A second map whose put the service misses (published on a session that only answers
    // gets): the first request naming it fetches it from the queryable.
    let quiet = within(
        "quiet publisher",
        publisher_session.declare_queryable(keys::map(h.prefix(), "quiet")).complete(true),
    )
    .await
    .unwrap();
    let body = serde_json::to_vec(&map).unwrap();
    let asked = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let counter = asked.clone();
    let answer = tokio::spawn(async move {
        while let Ok(q) = quiet.recv_async().await {
            counter.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            q.reply(q.key_expr().clone(), body.clone()).encoding(Encoding::APPLICATION_JSON).await.unwrap();
        }
    });
    // Declarations travel asynchronously: wait until the queryable is reachable through the
    // service (the client only talks to the service, which brokers for it), so that the
    // service's own fetch on a miss can reach it too.
    within("quiet queryable reachable", async {
        loop {
            let replies = h.client.get(keys::map(h.prefix(), "quiet")).timeout(Duration::from_secs(1)).await.unwrap();
            if replies.recv_async().await.is_ok() {
                break;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    // Eight requests naming it at once (a fleet's first plans, sent before its map arrives):
    // all are answered from one fetch, and the map is installed once.
    let asked_before = asked.load(std::sync::atomic::Ordering::SeqCst);
    let mut sent = Vec::new();
    for i in 0..8 {
        let body = serde_json::to_vec(&request("quiet", "astar", (1.0, 1.0, 0.0), (9.0, 1.0, 0.0))).unwrap();
        sent.push(send_plan(&h.client, h.prefix(), &format!("q{i}"), body).await);
    }
    for plan in sent {
        let resp = plan.reply().await.expect("fetched on miss");
        check_astar(&map, &resp, (1.0, 1.0, 0.0), (9.0, 1.0, 0.0)).unwrap();
    }
    assert_eq!(asked.load(std::sync::atomic::Ordering::SeqCst) - asked_before, 1, "each request fetched the missing map again");
    answer.abort();

    // A new version from the publisher reaches the running service by the ordinary put.
    let mut changes = h.world.changes();
    let before = h.world.map_version("late");
    let mut v2 = map.clone();
    block(&mut v2, 0..5, 30..32);
    within("republish", publisher.put(&v2)).await.unwrap();
    h.wait_map("late", |v| v != before, &mut changes).await;
    h.stop().await.unwrap();
    within("publisher delete", publisher.delete()).await.unwrap();
    let _ = within("close", publisher_session.close()).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_answers_plans_in_flight_then_drops_the_token() {
    let mut s = settings("shutdown");
    // A plan that runs past the grace period is cancelled and answered `timeout`.
    s.shutdown_grace = Duration::from_millis(300);
    let (prefix, instance) = (s.prefix.clone(), s.instance.clone());
    let mut h = Harness::start(s).await;
    h.put_map("sealed", &sealed_map()).await;
    let alive = within(
        "liveliness subscriber",
        h.client.liveliness().declare_subscriber(keys::alive_planner_all(&prefix)).history(true),
    )
    .await
    .unwrap();
    let first = within("token", alive.recv_async()).await.unwrap();
    assert_eq!((first.kind(), first.key_expr().as_str()), (SampleKind::Put, keys::alive_planner(&prefix, &instance).as_str()));

    // An RRT for the sealed corner with a 5 s limit (it cannot find a path, so only its
    // budget ends it), then a map put behind it on the same link: once the map is in, the
    // query has reached the service.
    let mut slow = request("sealed", "rrt", (1.0, 1.0, 0.0), (97.5, 97.5, 0.0));
    slow["time_limit_s"] = json!(5.0);
    let sent = send_plan(&h.client, &prefix, "r1", serde_json::to_vec(&slow).unwrap()).await;
    let in_flight = tokio::spawn(sent.reply());
    h.put_map("after", &open_map(4, 4, 1.0)).await;
    within("the plan is running", async {
        while h.status().await.plans.running == 0 {
            tokio::task::yield_now().await;
        }
    })
    .await;
    h.signal_stop();

    let answer = within("plan in flight", in_flight).await.unwrap();
    assert_eq!(answer.map(|_| ()).map_err(|e| e.code), Err(ErrorCode::Timeout), "cancelled at the end of the grace period");
    let gone = within("token removed", alive.recv_async()).await.unwrap();
    assert_eq!((gone.kind(), gone.key_expr().as_str()), (SampleKind::Delete, keys::alive_planner(&prefix, &instance).as_str()));
    // After the stop, nobody answers plans any more: zero replies, at once.
    let replies = within("get", h.client.get(keys::plan(&prefix, "r1")).payload("{}").timeout(Duration::from_secs(5)))
        .await
        .unwrap();
    assert!(within("no replies", replies.recv_async()).await.is_err());
    h.stop().await.expect("run returned an error");
}
