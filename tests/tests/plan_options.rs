//! End-to-end tests of the plan request's quality and goal options over real zenoh on
//! loopback: smoothing (on by default, `smooth: false` to turn it off), the clearance
//! preference, goal tolerance and heading modes, and `best_effort` answers flagged
//! `partial` instead of `timeout`, with the refusals of bad values as `invalid_request`.
use nomopp_e2e::*;
use nomopp_proto::msg::{Map, PlanResponse};
use nomopp_proto::{Error, ErrorCode};
use nomopp_planning::geom::{distance, path_length};
use nomopp_planning::grid::OccupancyGrid;
use nomopp_planning::path_check::{check_path, PathContract};
use nomopp_planning::search::RobotModel;
use serde_json::json;

fn grid(map: &Map) -> OccupancyGrid {
    OccupancyGrid::from_map(map).unwrap()
}

fn code(r: Result<PlanResponse, Error>) -> ErrorCode {
    match r {
        Ok(p) => panic!("expected an error, got a plan of {} poses", p.path.len()),
        Err(e) => e.code,
    }
}

/// 20 x 10 m at 0.1 m: two walls from alternate sides, so the path weaves.
fn weave_map() -> Map {
    let mut m = open_map(200, 100, 0.1);
    block(&mut m, 60..64, 0..65);
    block(&mut m, 130..134, 35..100);
    m
}

/// 100 x 100 m at 0.1 m with a long wall: a search needs far more than a microsecond.
fn big_map() -> Map {
    let mut m = open_map(1000, 1000, 0.1);
    block(&mut m, 500..506, 50..950);
    m
}

const S: (f64, f64, f64) = (2.0, 2.0, 0.0);
const G: (f64, f64, f64) = (18.0, 8.0, 0.0);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn quality_and_goal_options_are_honoured_over_the_wire() {
    let h = Harness::start(settings("options")).await;
    let map = weave_map();
    h.put_map("weave", &map).await;
    let g = grid(&map);
    let car = PathContract::car(pose(S), pose(G), &RobotModel::default(), map.resolution);
    let mut req = request("weave", "hybrid_astar", S, G);
    req["track"] = json!(false);

    // Smoothing on by default: shorter than the lattice path, and both pass the checker.
    let smooth = h.plan_ext("r1", &req).await.expect("a default plan");
    check_path(&g, &smooth.base.path, &car).unwrap();
    assert!(!smooth.partial);
    let mut raw_req = req.clone();
    raw_req["smooth"] = json!(false);
    let raw = h.plan_ext("r1", &raw_req).await.expect("an unsmoothed plan");
    check_path(&g, &raw.base.path, &car).unwrap();
    assert!(smooth.base.length < raw.base.length - 0.1, "smoothed {} vs raw {}", smooth.base.length, raw.base.length);
    assert!((smooth.base.length - path_length(&smooth.base.path)).abs() < 1e-6);

    // A clearance preference keeps the path valid.
    let mut clear = req.clone();
    clear["clearance"] = json!({"weight": 3.0, "band_m": 0.8});
    let c = h.plan_ext("r1", &clear).await.expect("a plan with a clearance preference");
    check_path(&g, &c.base.path, &car).unwrap();

    // Goal tolerance: the path may end 0.6 m and 0.3 rad off the goal.
    let mut tol = req.clone();
    tol["goal_tolerance"] = json!({"xy_m": 0.6, "yaw_rad": 0.3});
    let t = h.plan_ext("r1", &tol).await.expect("a plan with a goal tolerance");
    check_path(&g, &t.base.path, &car.with_goal_tolerance(0.6, Some(0.3))).unwrap();

    // Goal heading: the goal faces back toward the start; `either` may arrive facing +x.
    let back = (18.0, 8.0, std::f64::consts::PI);
    let mut exact = request("weave", "hybrid_astar", S, back);
    exact["track"] = json!(false);
    let e = h.plan_ext("r1", &exact).await.expect("an exact-heading plan");
    let mut either = exact.clone();
    either["goal_heading"] = json!("either");
    let ei = h.plan_ext("r1", &either).await.expect("an either-heading plan");
    let last = *ei.base.path.last().unwrap();
    assert!(distance(&last, &pose(back)) < 1e-6);
    // Arriving facing +x (the opposite of the goal's heading) is far shorter here.
    assert!(nomopp_proto::validate::wrap_angle(last.theta).abs() < 1e-6, "heading {}", last.theta);
    assert!(ei.base.length <= e.base.length + 1e-6, "either {} vs exact {}", ei.base.length, e.base.length);
    let either_contract = PathContract::car(pose(S), pose(back), &RobotModel::default(), map.resolution).with_goal_tolerance(1e-6, None);
    check_path(&g, &ei.base.path, &either_contract).unwrap();
    let mut any = exact.clone();
    any["goal_heading"] = json!("any");
    let an = h.plan_ext("r1", &any).await.expect("an any-heading plan");
    check_path(&g, &an.base.path, &either_contract).unwrap();
    assert!(an.base.length <= e.base.length + 1e-6);

    // Bad values are refused.
    for (field, value) in [
        ("goal_tolerance", json!({"xy_m": -1})),
        ("goal_tolerance", json!({"yaw_rad": 7})),
        ("goal_heading", json!("sideways")),
        ("clearance", json!({"band_m": 0})),
        ("best_effort", json!("yes")),
        ("smooth", json!(1)),
    ] {
        let mut bad = req.clone();
        bad[field] = value.clone();
        assert_eq!(code(h.plan("r1", &bad).await), ErrorCode::InvalidRequest, "{field}: {value}");
    }
    let mut astar_clear = request("weave", "astar", S, G);
    astar_clear["clearance"] = json!({});
    assert_eq!(code(h.plan("r1", &astar_clear).await), ErrorCode::InvalidRequest);
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn best_effort_answers_a_partial_path_instead_of_a_timeout() {
    // The last plan asks for 20 s to be sure to finish: the service's ceiling (5 s by
    // default) would cut it on a machine busy enough, and a cut plan is partial.
    let mut s = settings("best-effort");
    s.max_time_limit_s = 30.0;
    let h = Harness::start(s).await;
    let map = big_map();
    h.put_map("big", &map).await;
    let g = grid(&map);
    let (s, t) = ((30.0, 50.0, 0.0), (95.0, 50.0, 0.0));
    for planner in ["hybrid_astar", "astar", "rrt", "rrt_star"] {
        let mut req = request("big", planner, s, t);
        req["track"] = json!(false);
        req["time_limit_s"] = json!(1e-6);
        assert_eq!(code(h.plan("r1", &req).await), ErrorCode::Timeout, "{planner} without best_effort");
        req["best_effort"] = json!(true);
        let resp = h.plan_ext("r1", &req).await.unwrap_or_else(|e| panic!("{planner}: {e:?}"));
        assert!(resp.partial, "{planner}: a partial path is flagged");
        assert!(!resp.base.path.is_empty());
        // Valid from the start, ending anywhere (the goal was not reached).
        let far = if planner == "astar" {
            PathContract::grid(pose(s), pose(t), 0.3, map.resolution).with_goal_tolerance(1e3, None)
        } else {
            PathContract::car(pose(s), pose(t), &RobotModel::default(), map.resolution).with_goal_tolerance(1e3, None)
        };
        check_path(&g, &resp.base.path, &far).unwrap_or_else(|e| panic!("{planner}: {e}"));
        assert!(h.world.tracked_plan("r1").is_none(), "partial paths are not tracked");
    }
    // With time enough, best_effort changes nothing: a full path, not flagged.
    let mut ok = request("big", "hybrid_astar", s, t);
    ok["track"] = json!(false);
    ok["best_effort"] = json!(true);
    ok["time_limit_s"] = json!(20.0);
    let full = h.plan_ext("r1", &ok).await.expect("a full plan");
    assert!(!full.partial);
    assert!(distance(full.base.path.last().unwrap(), &pose(t)) < 1e-6);
    h.stop().await.unwrap();
}
