//! A service that runs for weeks while robots, simulators and clients come and go: robot
//! sessions, forgetting, refusals counted by reason and the status that reports them, over
//! real zenoh on loopback.
use nomopp_e2e::*;
use nomopp_proto::keys;
use nomopp_proto::msg::{Obstacle, PlanResponse, Pose, Replan, ReplanAction, RobotState};
use nomopp_service::stats::Refusal;
use nomopp_service::world::Lifetimes;
use nomopp_service::World;
use std::time::Duration;
use zenoh::bytes::Encoding;

async fn put(h: &Harness, key: String, body: Vec<u8>) {
    within("put", h.client.put(key, body).encoding(Encoding::APPLICATION_JSON)).await.unwrap();
}

async fn state(h: &Harness, robot: &str, plan: Option<&PlanResponse>, pose: Pose, stamp: f64, session: Option<&str>) {
    let s = RobotState {
        map_id: "floor".into(),
        pose,
        speed: 1.0,
        stamp,
        plan_id: plan.map(|p| p.plan_id.clone()),
        session: session.map(str::to_string),
    };
    put(h, keys::robot_state(h.prefix(), robot), serde_json::to_vec(&s).unwrap()).await;
}

async fn obstacle(h: &Harness, map: &str, id: &str, o: Obstacle) {
    put(h, keys::obstacle(h.prefix(), map, id), serde_json::to_vec(&o).unwrap()).await;
}

async fn tracked_plan(h: &Harness, robot: &str) -> PlanResponse {
    let mut body = request("floor", "hybrid_astar", (2.0, 6.0, 0.0), (27.0, 6.0, 0.0));
    body["robot"] = serde_json::json!({"radius": 0.3, "min_turning_radius": 1.0, "speed": 1.0});
    h.plan(robot, &body).await.expect("plan")
}

fn refused(w: &World, r: Refusal) -> u64 {
    w.stats().refusals.count(r)
}

#[tokio::test(flavor = "multi_thread")]
async fn a_second_run_with_a_restarted_clock_is_a_new_session_and_is_watched() {
    let h = Harness::start(settings("life_session")).await;
    h.put_map("floor", &open_map(300, 120, 0.1)).await;
    let replans = within("replan subscriber", h.client.declare_subscriber(keys::replan(h.prefix(), "r1"))).await.unwrap();
    // Run 1: a tracked plan, states up to world time 300.
    let first = tracked_plan(&h, "r1").await;
    for k in 0..3 {
        state(&h, "r1", Some(&first), first.path[0], 300.0 + k as f64 * 0.1, None).await;
    }
    h.examined("r1", 300.2).await;
    // Run 2, as a second simulator process: a new plan, the clock from 0 again.
    let second = tracked_plan(&h, "r1").await;
    assert_ne!(second.plan_id, first.plan_id);
    state(&h, "r1", Some(&second), second.path[0], 0.0, None).await;
    h.examined("r1", 0.0).await;
    let st = h.status().await;
    let r1 = st.robots.iter().find(|r| r.robot_id == "r1").expect("r1 in the status");
    assert_eq!((r1.session, r1.plan_id.as_deref(), r1.last_stamp), (2, Some(second.plan_id.as_str()), 0.0));
    assert_eq!(st.refused["stale"], 0, "nothing of the new run was refused");
    // The new run is watched: a box dropped on its path brings a Replan of the new plan.
    obstacle(&h, "floor", "box", Obstacle { x: 10.5, y: 6.0, radius: 0.5, vx: 0.0, vy: 0.0, stamp: 0.0 }).await;
    let r: Replan = loop {
        let s = within("a replan for the new session", replans.recv_async()).await.unwrap();
        let r: Replan = serde_json::from_slice(&s.payload().to_bytes()).unwrap();
        if r.plan_id == second.plan_id {
            break r;
        }
    };
    assert_eq!(r.action, ReplanAction::Follow);
    assert_eq!(r.reason.obstacle_id.as_deref(), Some("box"));
    // An explicit session token starts afresh whatever the stamps say.
    state(&h, "r1", Some(&second), second.path[0], 5.0, Some("boot-2")).await;
    h.settle("the token's session", |w| w.robot_records(std::time::Instant::now())[0].session == 3).await;
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn silent_robots_and_stale_obstacles_are_forgotten_and_deletes_honoured() {
    let lifetimes = Lifetimes { robot_timeout: Duration::from_millis(600), obstacle_ttl: Duration::from_millis(600), ..Lifetimes::default() };
    let h = Harness::start(nomopp_service::Settings { lifetimes, ..settings("life_forget") }).await;
    h.put_map("floor", &open_map(300, 120, 0.1)).await;
    let plan = tracked_plan(&h, "r1").await;
    state(&h, "r1", Some(&plan), plan.path[0], 0.0, None).await;
    for i in 0..20 {
        state(&h, &format!("w{i}"), None, Pose::new(1.0 + i as f64, 1.0, 0.0), 0.0, None).await;
    }
    for i in 0..5 {
        obstacle(&h, "floor", &format!("o{i}"), Obstacle { x: 5.0 + i as f64, y: 10.0, radius: 0.3, vx: 0.0, vy: 0.0, stamp: 0.0 }).await;
    }
    h.settle("every robot and obstacle held", |w| w.robot_states().len() == 21 && w.obstacle_count() == 5).await;
    // A delete on a robot's state key forgets it at once, its tracked plan with it.
    within("delete", h.client.delete(keys::robot_state(h.prefix(), "w0"))).await.unwrap();
    within("delete", h.client.delete(keys::obstacle(h.prefix(), "floor", "o0"))).await.unwrap();
    h.settle("the deletes are honoured", |w| w.robot_state("w0").is_none() && w.obstacle("floor", "o0").is_none()).await;
    // Everything else falls silent: after the timeouts the world is empty again.
    h.settle("silent robots forgotten, stale obstacles expired", |w| w.robot_states().is_empty() && w.obstacle_count() == 0).await;
    assert!(h.world.tracked_plan("r1").is_none(), "a forgotten robot's plan is no longer tracked");
    let st = h.status().await;
    assert!(st.robots.is_empty(), "{:?}", st.robots);
    assert_eq!((st.robots_expired, st.obstacles.expired, st.obstacles.deleted, st.obstacles.held), (20, 4, 1, 0));
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn every_refused_update_is_counted_by_reason() {
    let mut s = settings("life_refuse");
    s.limits.max_robots = 2;
    s.limits.max_payload_bytes = 4096;
    let h = Harness::start(s).await;
    h.put_map("floor", &open_map(20, 20, 0.5)).await;
    let p = h.prefix().to_string();
    put(&h, keys::obstacle(&p, "floor", "o1"), b"{not json".to_vec()).await;
    put(&h, keys::obstacle(&p, "floor", "o2"), br#"{"x":1,"y":1,"radius":-1,"vx":0,"vy":0,"stamp":0}"#.to_vec()).await;
    put(&h, keys::robot_state(&p, &"r".repeat(200)), b"{}".to_vec()).await;
    put(&h, keys::obstacle(&p, "floor", "big"), vec![b' '; 5000]).await;
    for r in ["a", "b", "c"] {
        state(&h, r, None, Pose::new(1.0, 1.0, 0.0), 0.0, None).await;
    }
    h.settle("each refusal counted", |w| {
        refused(w, Refusal::Invalid) == 2 && refused(w, Refusal::BadKey) == 1 && refused(w, Refusal::Oversized) == 1 && refused(w, Refusal::OverLimit) == 1
    })
    .await;
    let st = h.status().await;
    assert_eq!((st.refused["invalid"], st.refused["bad_key"], st.refused["oversized"], st.refused["over_limit"]), (2, 1, 1, 1));
    assert_eq!(st.robots.len(), 2);
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn obstacles_on_made_up_maps_never_blind_the_real_one() {
    let mut s = settings("life_junk");
    s.limits.max_maps = 8;
    let h = Harness::start(s).await;
    h.put_map("floor", &open_map(300, 120, 0.1)).await;
    let replans = within("replan subscriber", h.client.declare_subscriber(keys::replan(h.prefix(), "r1"))).await.unwrap();
    let plan = tracked_plan(&h, "r1").await;
    state(&h, "r1", Some(&plan), plan.path[0], 0.0, None).await;
    let junk = Obstacle { x: 1.0, y: 1.0, radius: 0.3, vx: 0.0, vy: 0.0, stamp: 0.0 };
    for i in 0..64 {
        obstacle(&h, &format!("made-up-{i}"), "o", junk).await;
    }
    h.settle("junk beyond the limit refused", |w| refused(w, Refusal::OverLimit) == 56).await;
    obstacle(&h, "floor", "box", Obstacle { x: 10.5, y: 6.0, radius: 0.5, vx: 0.0, vy: 0.0, stamp: 0.0 }).await;
    let s = within("a replan for the real box", replans.recv_async()).await.unwrap();
    let r: Replan = serde_json::from_slice(&s.payload().to_bytes()).unwrap();
    assert_eq!(r.reason.obstacle_id.as_deref(), Some("box"));
    h.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn a_late_answer_to_a_request_asked_again_is_sent_but_not_tracked() {
    let h = Harness::start(settings("life_superseded")).await;
    h.put_map("floor", &open_map(300, 120, 0.1)).await;
    // The first request: RRT*, which keeps improving its path until its samples or its
    // budget run out (hundreds of milliseconds here).
    let mut slow = request("floor", "rrt_star", (2.0, 6.0, 0.0), (27.0, 6.0, 0.0));
    slow["time_limit_s"] = serde_json::json!(2.0);
    let pending = send_plan(&h.client, h.prefix(), "r1", serde_json::to_vec(&slow).unwrap()).await;
    // The client gives up on it and asks again: Hybrid-A*, a few milliseconds.
    let second = tracked_plan(&h, "r1").await;
    let first = pending.reply().await.expect("the first request is still answered");
    assert_ne!(first.plan_id, second.plan_id);
    // A plan is tracked before its reply is sent: both are settled now. Whichever finished
    // last, the plan watched is the answer to the newest request.
    assert_eq!(h.world.tracked_plan("r1").map(|p| p.plan_id.clone()), Some(second.plan_id.clone()), "the answer to the abandoned request replaced the newer plan");
    let superseded = refused(&h.world, Refusal::Superseded);
    eprintln!("first (rrt_star) planned in {:.3} s, second in {:.3} s; superseded {superseded}", first.planning_time_s, second.planning_time_s);
    if first.planning_time_s > second.planning_time_s + 0.1 {
        // It finished last: refused, and counted.
        assert_eq!(superseded, 1);
    }
    h.stop().await.unwrap();
}
