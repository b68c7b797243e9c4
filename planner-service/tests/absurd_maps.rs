//! `planner-service serve` run as a process on loopback against maps whose shape is valid
//! but whose numbers are absurd (resolution 1e300 or 1e-300, origin 1e308): each is refused
//! (`invalid`, counted in the status), a plan on it is answered `unknown_map`, the process
//! stays up and plans on a sane map, and SIGTERM still ends it within its grace period.
use nomopp_proto::msg::{Map, Point};
use nomopp_proto::status::Status;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::sample::SampleKind;

const STEP: Duration = Duration::from_secs(30);

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("a free port")
}

/// The service process; killed if a test fails before it is stopped.
struct Serve(Child);

impl Drop for Serve {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn client(port: u16) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", r#""peer""#).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    c.insert_json5("connect/endpoints", &format!(r#"["tcp/127.0.0.1:{port}"]"#)).unwrap();
    c.insert_json5("connect/retry", "{period_init_ms: 20, period_max_ms: 200, period_increase_factor: 2}").unwrap();
    c
}

fn map(resolution: f64, origin_x: f64) -> Map {
    Map { width: 20, height: 10, resolution, origin: Point { x: origin_x, y: 0.0 }, data: vec![0; 200] }
}

async fn plan(session: &zenoh::Session, prefix: &str, map_id: &str, planner: &str, start: (f64, f64), goal: (f64, f64)) -> Result<serde_json::Value, nomopp_proto::Error> {
    let body = serde_json::json!({
        "map_id": map_id, "planner": planner, "time_limit_s": 1.0,
        "start": {"x": start.0, "y": start.1, "theta": 0.0}, "goal": {"x": goal.0, "y": goal.1, "theta": 0.0},
        "robot": {"radius": 0.3, "min_turning_radius": 1.0},
    });
    let replies = session
        .get(format!("{prefix}/plan/r1"))
        .payload(serde_json::to_vec(&body).unwrap())
        .encoding(Encoding::APPLICATION_JSON)
        .timeout(Duration::from_secs(20))
        .await
        .expect("get");
    let reply = tokio::time::timeout(STEP, replies.recv_async()).await.expect("a reply in time").expect("a reply");
    match reply.result() {
        Ok(s) => Ok(serde_json::from_slice(&s.payload().to_bytes()).expect("PlanResponse JSON")),
        Err(e) => Err(serde_json::from_slice(&e.payload().to_bytes()).expect("Error JSON")),
    }
}

async fn status(session: &zenoh::Session, prefix: &str) -> Status {
    let replies = session.get(format!("{prefix}/status/absurd")).timeout(Duration::from_secs(10)).await.expect("status get");
    let reply = tokio::time::timeout(STEP, replies.recv_async()).await.expect("status in time").expect("a status reply");
    serde_json::from_slice(&reply.result().expect("status ok").payload().to_bytes()).expect("Status JSON")
}

#[tokio::test(flavor = "multi_thread")]
async fn absurd_maps_are_refused_and_the_service_stays_up() {
    let port = free_port();
    let prefix = format!("absurd/{}", std::process::id());
    let child = Command::new(env!("CARGO_BIN_EXE_planner-service"))
        .args(["serve", "-l", &format!("tcp/127.0.0.1:{port}"), "--no-multicast-scouting", "--prefix", &prefix])
        .args(["--instance", "absurd", "--workers", "2", "--shutdown-grace-s", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn planner-service serve");
    let mut serve = Serve(child);
    let session = tokio::time::timeout(STEP, zenoh::open(client(port))).await.expect("open in time").expect("open");
    let alive = session.liveliness().declare_subscriber(format!("{prefix}/alive/planner/absurd")).history(true).await.unwrap();
    loop {
        let s = tokio::time::timeout(STEP, alive.recv_async()).await.expect("the service's token in time").unwrap();
        if s.kind() == SampleKind::Put {
            break;
        }
    }
    let absurd = [("huge", map(1e300, 0.0)), ("tiny", map(1e-300, 0.0)), ("far", map(1.0, 1e308))];
    for (id, m) in &absurd {
        session.put(format!("{prefix}/maps/{id}"), serde_json::to_vec(m).unwrap()).encoding(Encoding::APPLICATION_JSON).await.unwrap();
    }
    session.put(format!("{prefix}/maps/sane"), serde_json::to_vec(&map(0.5, 0.0)).unwrap()).encoding(Encoding::APPLICATION_JSON).await.unwrap();
    // The sane map, put last, arrives last: once it plans, the absurd ones have been judged.
    let t0 = Instant::now();
    loop {
        match plan(&session, &prefix, "sane", "astar", (1.0, 1.0), (9.0, 4.0)).await {
            Ok(_) => break,
            Err(e) if e.code.as_str() == "unknown_map" && t0.elapsed() < STEP => tokio::time::sleep(Duration::from_millis(50)).await,
            Err(e) => panic!("sane map: {e:?}"),
        }
    }
    for (id, m) in &absurd {
        let (x, y) = (m.origin.x + 2.0 * m.resolution, 2.0 * m.resolution);
        for planner in ["rrt", "astar", "hybrid_astar"] {
            let e = plan(&session, &prefix, id, planner, (x, y), (x + 5.0 * m.resolution, y)).await.expect_err("no plan on an absurd map");
            assert_eq!(e.code.as_str(), "unknown_map", "{id} {planner}: {e:?}");
        }
    }
    let s = status(&session, &prefix).await;
    assert!(s.refused.get("invalid").copied().unwrap_or(0) >= absurd.len() as u64, "{:?}", s.refused);
    // Still planning, then a prompt exit on SIGTERM.
    let ok = plan(&session, &prefix, "sane", "rrt", (1.0, 1.0), (9.0, 4.0)).await.expect("rrt on the sane map");
    assert!(ok["path"].as_array().is_some_and(|p| p.len() >= 2));
    let _ = session.close().await;
    let pid = serve.0.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let t0 = Instant::now();
    let code = loop {
        if let Some(c) = serve.0.try_wait().unwrap() {
            break c;
        }
        assert!(t0.elapsed() < Duration::from_secs(15), "serve still running 15 s after SIGTERM");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(code.success(), "{code:?}");
}
