//! Local replanning under load, over zenoh on loopback, in one process:
//! the planner service and a client that plays 20 tracked robots and 50 moving obstacles on
//! the warehouse world, each publishing at a fixed rate in wall time.
//!
//! The robots obey their Replans (a detour is driven, a wait stood, a stop held until the
//! next Replan), and the world clock never goes back between the rates.
//!
//! Reported: trigger-to-Replan latency (an update's arrival in the service's world to the
//! Replan's publication) p50 / p99, the decision's own compute time for those Replans (the
//! rest is queueing behind other updates), the same latency for every examined update,
//! Replans per second, and how it moves as the obstacles' update rate rises. The 10 Hz row
//! (the target: p99 at most 5 ms) runs 30 s of wall time, the others 10 s; a first 3 s at 10 Hz (all
//! robots starting at once) is not reported.
//!
//! Before the run it prints the planning time of the tracked plans (asked one after another,
//! each against the robots tracked before it).
//!
//! `cargo bench -p nomopp-service --bench replan_latency`; the fleet and the coordination can
//! be changed with `NOMOPP_BENCH_ROBOTS` (default 20), `NOMOPP_BENCH_OBSTACLES` (default 50)
//! and `NOMOPP_BENCH_COORDINATION` (`schedule`, the default, or `reactive`);
//! `NOMOPP_BENCH_ONLY_10HZ=1` runs the 10 Hz row only (`bench/fleet/scaling.sh`).
use nomopp_proto::keys;
use nomopp_proto::msg::{Obstacle, PlanRequest, PlanResponse, PlannerKind, Pose, Replan, ReplanAction, RobotParams, RobotState};
use nomopp_planning::grid::generate;
use nomopp_planning::predict::{point_at_arc_length, project_onto_path};
use nomopp_net::MapPublisher;
use nomopp_service::{Settings, World};
use rand::{Rng, SeedableRng};
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;

fn config(listen: Option<u16>, connect: Option<u16>) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    c.insert_json5("listen/endpoints", &listen.map_or("[]".into(), |p| format!(r#"["tcp/127.0.0.1:{p}"]"#))).unwrap();
    if let Some(p) = connect {
        c.insert_json5("connect/endpoints", &format!(r#"["tcp/127.0.0.1:{p}"]"#)).unwrap();
    }
    c
}

fn pct(v: &mut [f32], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f32::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize] as f64 * 1e3
}

async fn plan(session: &zenoh::Session, prefix: &str, robot: &str, req: &PlanRequest) -> Option<PlanResponse> {
    let body = serde_json::to_vec(req).ok()?;
    let replies = session.get(keys::plan(prefix, robot)).payload(body).encoding(Encoding::APPLICATION_JSON).timeout(Duration::from_secs(10)).await.ok()?;
    let reply = replies.recv_async().await.ok()?;
    let sample = reply.result().ok()?;
    serde_json::from_slice(&sample.payload().to_bytes()).ok()
}

fn path_length(path: &[Pose]) -> f64 {
    path.windows(2).map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y)).sum()
}

/// A robot of the bench: drives its path at 1 m/s in world time and obeys its Replans.
struct BenchRobot {
    id: String,
    plan_id: String,
    path: Vec<Pose>,
    /// Arc length driven along `path`.
    s: f64,
    revision: u32,
    /// Stands until this world time (a wait; infinity for a stop).
    hold_until: f64,
}

impl BenchRobot {
    fn apply(&mut self, rp: &Replan, t: f64) {
        self.revision = rp.revision;
        let (x, y, _) = point_at_arc_length(&self.path, self.s);
        if !rp.path.is_empty() {
            self.path = rp.path.clone();
            self.s = project_onto_path(&self.path, x, y, 0).0;
        }
        self.hold_until = match rp.action {
            ReplanAction::Follow => t,
            ReplanAction::Wait => t + rp.wait_s.unwrap_or(1.0),
            ReplanAction::Stop => f64::INFINITY,
        };
    }
}

#[tokio::main(flavor = "multi_thread")]
async fn main() {
    let port = std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).unwrap();
    let count = |name: &str, default: usize| std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default);
    let (n_robots, n_obstacles) = (count("NOMOPP_BENCH_ROBOTS", 20), count("NOMOPP_BENCH_OBSTACLES", 50));
    let mut settings = Settings { prefix: "nomopp_bench_replan".into(), instance: "bench".into(), ..Settings::default() };
    if let Ok(c) = std::env::var("NOMOPP_BENCH_COORDINATION") {
        settings.replan.coordination = c.parse().expect("NOMOPP_BENCH_COORDINATION: schedule or reactive");
    }
    println!("coordination {:?}, {n_robots} robots, {n_obstacles} obstacles", settings.replan.coordination);
    let prefix = settings.prefix.clone();
    let world = Arc::new(World::new(settings.limits));
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(nomopp_service::run_with_world(config(Some(port), None), settings, world.clone(), async {
        let _ = stop_rx.await;
    }));
    let session = zenoh::open(config(None, Some(port))).await.unwrap();
    // The map is put once: wait until the service is up (its liveliness token reaches this
    // session, and with it its subscriptions), else the put and the service's start-up
    // query for maps can both miss, and the bench waits for its map forever.
    let token = keys::alive_planner(&prefix, "bench");
    let up = tokio::time::timeout(Duration::from_secs(30), async {
        loop {
            if let Ok(replies) = session.liveliness().get(&token).timeout(Duration::from_millis(500)).await {
                if replies.recv_async().await.is_ok_and(|r| r.result().is_ok()) {
                    return;
                }
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    assert!(up.is_ok(), "the service's liveliness token {token} did not appear within 30 s");
    let w = generate::warehouse(1);
    let _map = MapPublisher::declare(&session, &prefix, "wh", &w.grid.to_map()).await.unwrap();
    let t_map = Instant::now();
    while world.map_version("wh").is_none() {
        assert!(t_map.elapsed() < Duration::from_secs(30), "the service did not receive the map within 30 s");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    // Robots on free start/goal pairs at least 20 m apart.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let env = nomopp_planning::collision::Env::new(Arc::new(w.grid.clone()), false);
    let (ox, oy) = w.grid.origin();
    let (fx, fy) = w.grid.far_corner();
    let free_pose = |rng: &mut rand_chacha::ChaCha8Rng| loop {
        let (x, y) = (ox + 1.0 + rng.random::<f64>() * (fx - ox - 2.0), oy + 1.0 + rng.random::<f64>() * (fy - oy - 2.0));
        if env.disc_free(x, y, 1.2) {
            return Pose::new(x, y, (rng.random::<f64>() * 2.0 - 1.0) * std::f64::consts::PI);
        }
    };
    let mut robots: Vec<(String, PlanResponse)> = Vec::new();
    let mut plan_s: Vec<f32> = Vec::new();
    let mut tries = 0;
    while robots.len() < n_robots && tries < 10 * n_robots.max(20) {
        tries += 1;
        let (s, g) = (free_pose(&mut rng), free_pose(&mut rng));
        if (s.x - g.x).hypot(s.y - g.y) < 20.0 {
            continue;
        }
        let id = format!("r{:02}", robots.len());
        let req = PlanRequest {
            map_id: "wh".into(),
            start: s,
            goal: g,
            planner: PlannerKind::HybridAstar,
            robot: RobotParams { radius: Some(0.3), min_turning_radius: Some(1.0), speed: Some(1.0), ..RobotParams::default() },
            time_limit_s: Some(2.0),
            track: true,
            allow_unknown: false,
            seed: None,
        };
        if let Some(p) = plan(&session, &prefix, &id, &req).await {
            plan_s.push(p.planning_time_s as f32);
            robots.push((id, p));
        }
    }
    println!("robots tracked: {} (of {tries} tries)", robots.len());
    // Plans are asked one after another, each against the fleet tracked so far.
    println!("plan time (tracked plans, one at a time): p50 {:.2} ms, p99 {:.2} ms", pct(&mut plan_s.clone(), 0.5), pct(&mut plan_s, 0.99));
    let obstacles: Vec<(f64, f64, f64, f64)> = (0..n_obstacles)
        .map(|_| {
            let p = free_pose(&mut rng);
            let a = rng.random::<f64>() * std::f64::consts::TAU;
            (p.x, p.y, 0.5 * a.cos(), 0.5 * a.sin())
        })
        .collect();
    // The robots obey their Replans (follow: the new path from where they are; wait: stand
    // for wait_s; stop: stand until the next one), so conflicts get resolved as in a real
    // fleet instead of being re-raised on every state.
    let replans = session.declare_subscriber(format!("{prefix}/robots/*/replan")).await.unwrap();
    let mut fleet: Vec<BenchRobot> = robots
        .iter()
        .map(|(id, p)| BenchRobot { id: id.clone(), plan_id: p.plan_id.clone(), path: p.path.clone(), s: 0.0, revision: 0, hold_until: 0.0 })
        .collect();
    println!(
        "{:>12} {:>10} {:>10} {:>9} {:>9} {:>10} {:>10} {:>10} {:>10} {:>9}",
        "obstacle Hz", "updates/s", "replans/s", "rp p50 ms", "rp p99 ms", "dec p50 ms", "dec p99 ms", "all p50 ms", "all p99 ms", "coalesced"
    );
    // One world clock across the rates: stamps never go back (the service refuses stale ones).
    let mut t_base = 0.0;
    let rows = [(10.0, 3.0, false), (10.0, 30.0, true), (20.0, 10.0, true), (50.0, 10.0, true), (100.0, 10.0, true)];
    let rows = if std::env::var("NOMOPP_BENCH_ONLY_10HZ").is_ok_and(|v| v == "1") { &rows[..2] } else { &rows[..] };
    for &(rate_hz, run_s, report) in rows {
        let _ = world.stats().tracker.take();
        let mut decide_s: Vec<f32> = Vec::new();
        let t_start = Instant::now();
        let mut tick = 0u64;
        let mut sent = 0u64;
        let robot_period = 0.1;
        let mut next_robot = t_base;
        let mut last_t = t_base;
        while t_start.elapsed().as_secs_f64() < run_s {
            let t = t_base + tick as f64 / rate_hz;
            while let Ok(Some(s)) = replans.try_recv() {
                let Ok(rp) = serde_json::from_slice::<Replan>(&s.payload().to_bytes()) else { continue };
                decide_s.push(rp.planning_time_s.unwrap_or(f64::NAN) as f32);
                if let Some(r) = fleet.iter_mut().find(|r| r.id == rp.robot_id && r.plan_id == rp.plan_id && rp.revision > r.revision) {
                    r.apply(&rp, t);
                }
            }
            for r in fleet.iter_mut() {
                if t >= r.hold_until {
                    r.s += t - last_t.max(r.hold_until);
                }
            }
            last_t = t;
            // Obstacles at rate_hz, robots at 10 Hz; stamps are world time = t.
            for (i, (x, y, vx, vy)) in obstacles.iter().enumerate() {
                let o = Obstacle { x: x + vx * (t % 20.0), y: y + vy * (t % 20.0), radius: 0.3, vx: *vx, vy: *vy, stamp: t };
                let _ = session.put(keys::obstacle(&prefix, "wh", &format!("o{i}")), serde_json::to_vec(&o).unwrap()).encoding(Encoding::APPLICATION_JSON).await;
                sent += 1;
            }
            if t >= next_robot {
                next_robot += robot_period;
                for r in &fleet {
                    let (x, y, i) = point_at_arc_length(&r.path, r.s);
                    let speed = if t >= r.hold_until && r.s < path_length(&r.path) { 1.0 } else { 0.0 };
                    let st = RobotState { map_id: "wh".into(), pose: Pose::new(x, y, r.path[i].theta), speed, stamp: t, plan_id: Some(r.plan_id.clone()), session: None };
                    let _ = session.put(keys::robot_state(&prefix, &r.id), serde_json::to_vec(&st).unwrap()).encoding(Encoding::APPLICATION_JSON).await;
                    sent += 1;
                }
            }
            tick += 1;
            let due = t_start + Duration::from_secs_f64(tick as f64 / rate_hz);
            tokio::time::sleep_until(due.into()).await;
        }
        t_base = last_t + 1.0;
        tokio::time::sleep(Duration::from_millis(300)).await;
        let (all, mut rp) = world.stats().tracker.take();
        if !report {
            continue;
        }
        let replans_n = rp.len();
        let mut both: Vec<f32> = all.iter().chain(rp.iter()).copied().collect();
        println!(
            "{:>12.0} {:>10.0} {:>10.1} {:>9.3} {:>9.3} {:>10.3} {:>10.3} {:>10.3} {:>10.3} {:>9}",
            rate_hz,
            sent as f64 / run_s,
            replans_n as f64 / run_s,
            pct(&mut rp, 0.5),
            pct(&mut rp, 0.99),
            pct(&mut decide_s, 0.5),
            pct(&mut decide_s, 0.99),
            pct(&mut both, 0.5),
            pct(&mut both, 0.99),
            world.stats().tracker.coalesced()
        );
    }
    let _ = session.close().await;
    let _ = stop_tx.send(());
    let _ = tokio::time::timeout(Duration::from_secs(10), server).await;
}
