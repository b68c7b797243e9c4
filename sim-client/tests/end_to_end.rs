//! End to end: a real planner service in-process on loopback (multicast scouting off, free
//! ports, a timeout on every await) and the simulator's library API against it.
use nomopp_proto::msg::Point;
use nomopp_service::Settings;
use sim_client::scenario::{Jitter, MapSpec, Motion, ObstacleSpec, PoseSpec, RobotSpec, ScenarioFile};
use sim_client::{run_scenario, RunConfig, Scenario, SimOptions};
use std::future::IntoFuture;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::oneshot;

mod common;
use common::walled_room;

const STEP: Duration = Duration::from_secs(120);

async fn within<T>(what: &str, f: impl IntoFuture<Output = T>) -> T {
    match tokio::time::timeout(STEP, f.into_future()).await {
        Ok(v) => v,
        Err(_) => panic!("timed out after {STEP:?}: {what}"),
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).unwrap()
}

fn prefix(name: &str) -> String {
    static N: AtomicUsize = AtomicUsize::new(0);
    format!("sim_test/{name}{}_{}", std::process::id(), N.fetch_add(1, Ordering::Relaxed))
}

fn config(listen: Option<u16>, connect: &[u16]) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", r#""peer""#).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    let l: Vec<String> = listen.iter().map(|p| format!(r#""tcp/127.0.0.1:{p}""#)).collect();
    c.insert_json5("listen/endpoints", &format!("[{}]", l.join(","))).unwrap();
    let e: Vec<String> = connect.iter().map(|p| format!(r#""tcp/127.0.0.1:{p}""#)).collect();
    c.insert_json5("connect/endpoints", &format!("[{}]", e.join(","))).unwrap();
    c
}

struct Planner {
    stop: Option<oneshot::Sender<()>>,
    task: tokio::task::JoinHandle<Result<(), nomopp_service::ServiceError>>,
}

impl Planner {
    /// The service on `port` with `prefix`, connecting to `connect` (the simulator's port).
    fn start(prefix: &str, port: u16, connect: &[u16]) -> Planner {
        let settings = Settings {
            prefix: prefix.to_string(),
            instance: format!("test-{}-{port}", std::process::id()),
            workers: 2,
            queue_depth: 16,
            ..Settings::default()
        };
        let (tx, rx) = oneshot::channel::<()>();
        let task = tokio::spawn(nomopp_service::run(config(Some(port), connect), settings, async move {
            let _ = rx.await;
        }));
        Planner { stop: Some(tx), task }
    }
    async fn stop(mut self) {
        let _ = self.stop.take().unwrap().send(());
        let _ = within("planner stop", self.task).await;
    }
}

fn corridor_scenario(name: &str, goal: PoseSpec, obstacles: Vec<ObstacleSpec>) -> Scenario {
    let file = ScenarioFile {
        name: Some(name.into()),
        map: MapSpec::default(),
        map_id: None,
        robots: vec![RobotSpec {
            id: "r1".into(),
            start: PoseSpec { x: 1.5, y: 2.0, theta: 0.0 },
            goal,
            robot: Default::default(),
            planner: Default::default(),
        }],
        obstacles,
        step_s: 0.05,
        time_limit_s: 60.0,
        jitter: Jitter { start_m: 0.05, start_rad: 0.02, obstacle_time_s: 0.5 },
    };
    Scenario::with_grid(file, name.into(), walled_room()).unwrap()
}

fn off_path_box() -> ObstacleSpec {
    ObstacleSpec {
        id: "box".into(),
        radius: 0.3,
        appear_s: 1.0,
        trigger_distance_m: None,
        trigger_robot: None,
        motion: Motion::Stationary { at: Some(Point { x: 7.0, y: 4.6 }), on_path: None },
    }
}

fn run_config(p: &str, runs: u32) -> RunConfig {
    RunConfig {
        runs,
        seed: 3,
        sim: SimOptions { prefix: p.to_string(), speedup: 40.0, planner_patience: Duration::from_secs(60), ..SimOptions::default() },
        progress: false,
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_robot_reaches_its_goal_past_a_stationary_obstacle_off_its_path() {
    let p = prefix("e2e");
    let port = free_port();
    let planner = Planner::start(&p, port, &[]);
    let session = within("open", zenoh::open(config(None, &[port]))).await.unwrap();
    let sc = Arc::new(corridor_scenario("corridor", PoseSpec { x: 12.0, y: 2.2, theta: 0.0 }, vec![off_path_box()]));
    let (report, trace) = within("runs", run_scenario(session.clone(), sc, &run_config(&p, 2))).await.unwrap();
    println!("{}", report.table());
    assert_eq!(report.runs, 2);
    assert_eq!(report.robots, 1);
    assert_eq!(report.collisions, 0, "{:#?}", report.per_run);
    assert_eq!(report.success_rate, 1.0, "{:#?}", report.per_run);
    for run in &report.per_run {
        let r = &run.robot_outcomes[0];
        assert!(r.reached_goal && r.error.is_none());
        // Straight line 10.5 m: the plan and the drive are about that, never shorter.
        assert!(r.direct_distance > 10.0 && r.direct_distance < 11.0, "{}", r.direct_distance);
        assert!(r.global_path_length >= r.direct_distance - 0.01, "{r:?}");
        assert!(r.travelled_length >= r.direct_distance - 0.5, "{r:?}");
        assert!(r.travelled_length <= 1.1 * r.global_path_length, "{r:?}");
        assert!(r.global_planning_time_s > 0.0);
        assert!(r.execution_time_s > 9.0 && r.execution_time_s < 30.0, "{r:?}");
        assert_eq!(run.success, true);
    }
    let mean_t: f64 = report.per_run.iter().map(|r| r.travelled_length).sum::<f64>() / 2.0;
    assert!((report.travelled_length_mean - mean_t).abs() < 1e-9);
    // The obstacle was published and tracked; the robot's drive was traced.
    assert!(!trace.obstacles[0].track.is_empty());
    assert!(trace.robots[0].travelled.len() > 50);
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(json["scenario"], "corridor");
    assert!(json["per_run"][0]["robot_outcomes"][0]["reached_goal"].as_bool().unwrap());
    let _ = session.close().await;
    planner.stop().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn the_simulator_waits_for_a_planner_that_starts_late() {
    let p = prefix("late");
    let sim_port = free_port();
    // The simulator first: it listens, the planner connects to it when it comes.
    let session = within("open", zenoh::open(config(Some(sim_port), &[]))).await.unwrap();
    let sc = Arc::new(corridor_scenario("late", PoseSpec { x: 6.0, y: 2.0, theta: 0.0 }, vec![]));
    let cfg = run_config(&p, 1);
    let s2 = session.clone();
    let sim = tokio::spawn(async move { run_scenario(s2, sc, &cfg).await });
    // The simulator is up (its map publisher answers) and, with no planner, still waits.
    let map_key = format!("{p}/maps/late");
    within("the simulator's map", async {
        loop {
            if let Ok(replies) = session.get(&map_key).await {
                if replies.recv_async().await.is_ok() {
                    return;
                }
            }
            tokio::task::yield_now().await;
        }
    })
    .await;
    assert!(!sim.is_finished(), "the simulator gave up with no planner instead of waiting");
    let planner = Planner::start(&p, free_port(), &[sim_port]);
    let (report, _) = within("late run", sim).await.unwrap().unwrap();
    assert_eq!(report.success_rate, 1.0, "{:#?}", report.per_run);
    let _ = session.close().await;
    planner.stop().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn planner_errors_are_reported_per_robot_not_panics() {
    let p = prefix("err");
    let port = free_port();
    let planner = Planner::start(&p, port, &[]);
    let session = within("open", zenoh::open(config(None, &[port]))).await.unwrap();
    // The goal inside the right wall.
    let sc = Arc::new(corridor_scenario("blocked", PoseSpec { x: 13.95, y: 3.0, theta: 0.0 }, vec![]));
    let (report, _) = within("run", run_scenario(session.clone(), sc, &run_config(&p, 1))).await.unwrap();
    assert_eq!(report.success_rate, 0.0);
    let r = &report.per_run[0].robot_outcomes[0];
    assert!(!r.reached_goal);
    let e = r.error.as_ref().expect("an error");
    assert!(e.code == "goal_blocked" || e.code == "out_of_bounds", "{e:?}");
    assert!(report.per_run[0].failure.as_deref().unwrap().contains("r1"));
    let _ = session.close().await;
    planner.stop().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn robots_stop_when_the_planner_goes_and_resume_when_it_is_back() {
    let p = prefix("gone");
    let sim_port = free_port();
    let session = within("open", zenoh::open(config(Some(sim_port), &[]))).await.unwrap();
    let first = Planner::start(&p, free_port(), &[sim_port]);
    let sc = Arc::new(corridor_scenario("gone", PoseSpec { x: 12.0, y: 2.2, theta: 0.0 }, vec![]));
    // Slow enough (5x) that the planner's absence spans many simulated seconds.
    let mut cfg = run_config(&p, 1);
    cfg.sim.speedup = 5.0;
    let states = within("state subscriber", session.declare_subscriber(format!("{p}/robots/r1/state"))).await.unwrap();
    let speed = |s: zenoh::sample::Sample| serde_json::from_slice::<nomopp_proto::msg::RobotState>(&s.payload().to_bytes()).unwrap().speed;
    let s2 = session.clone();
    let sim = tokio::spawn(async move { run_scenario(s2, sc, &cfg).await });
    // The robot drives on its plan; the planner goes away; the robot comes to a standstill.
    within("the robot drives", async {
        while speed(states.recv_async().await.unwrap()) < 0.5 {}
    })
    .await;
    first.stop().await;
    within("the robot stands still without a planner", async {
        while speed(states.recv_async().await.unwrap()) > 0.0 {}
    })
    .await;
    assert!(!sim.is_finished());
    let second = Planner::start(&p, free_port(), &[sim_port]);
    let (report, trace) = within("run across a planner restart", sim).await.unwrap().unwrap();
    let events: Vec<_> = trace.robots[0].events.iter().map(|e| e.kind).collect();
    assert!(events.contains(&"planner_lost"), "{events:?}");
    let lost_at = trace.robots[0].events.iter().find(|e| e.kind == "planner_lost").unwrap();
    assert_eq!(report.success_rate, 1.0, "{:#?}", report.per_run);
    let r = &report.per_run[0].robot_outcomes[0];
    assert!(r.replans >= 1, "{r:?}");
    // It came to a standstill while the planner was away (however short the outage was in
    // simulated time), and drove on only once it was back.
    let at = |kind: &str| trace.robots[0].events.iter().find(|e| e.kind == kind).map(|e| e.t);
    let (halted, back) = (at("halted").expect("halted while the planner was away"), at("planner_back").expect("planner back"));
    assert!(lost_at.t <= halted && halted <= back, "lost {lost_at:?}, halted at {halted}, back at {back}");
    let _ = session.close().await;
    second.stop().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn the_example_scenario_on_a_ros_map_file_runs_clean() {
    let p = prefix("file");
    let port = free_port();
    let planner = Planner::start(&p, port, &[]);
    let session = within("open", zenoh::open(config(None, &[port]))).await.unwrap();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo-room.json");
    let sc = Arc::new(Scenario::load(path.to_str().unwrap()).unwrap());
    let (report, trace) = within("demo-room", run_scenario(session.clone(), sc.clone(), &run_config(&p, 1))).await.unwrap();
    assert_eq!(report.success_rate, 1.0, "{:#?}", report.per_run);
    assert_eq!(report.collisions, 0);
    // The picture of it renders.
    let outcome = sim_client::render::Outcome::of_run(&report.per_run[0], &trace);
    let svg = sim_client::render::picture(&sc.grid, &trace, "demo-room", Some(&outcome));
    assert!(svg.contains("stroke-dasharray") && svg.contains(&nomopp_view::fleet::robot_color(0)));
    assert!(svg.contains("Outcome: success"), "the caption says how it went");
    let _ = session.close().await;
    planner.stop().await;
}
