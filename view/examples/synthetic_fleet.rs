//! A synthetic fleet for the view: publishes a map, N robots driving circles, M obstacles
//! crossing, their plans (as Replans) and now and then a wait with a predicted contact, at
//! 10 Hz over a real zenoh session on loopback, and serves the view on it.
//!
//! ```sh
//! cargo run --release -p nomopp-view --example synthetic_fleet -- --robots 40 --obstacles 50 --http 127.0.0.1:8090 --seconds 60
//! ```
//! then open http://127.0.0.1:8090/ (the figure script `view/bench/page_rate.sh` loads it in
//! headless chromium and reads the page's own update rate and draw time).
use nomopp_net::MapPublisher;
use nomopp_proto::msg::{Map, Obstacle, Point, Pose, Replan, ReplanAction, ReplanReason, RobotState};
use nomopp_view::{View, ViewSettings};
use std::time::{Duration, Instant};

struct Args {
    robots: usize,
    obstacles: usize,
    http: String,
    seconds: f64,
    prefix: String,
}

fn args() -> Result<Args, String> {
    let mut a = Args { robots: 40, obstacles: 50, http: "127.0.0.1:8090".into(), seconds: 60.0, prefix: "nomopp".into() };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut val = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--robots" => a.robots = val()?.parse().map_err(|e| format!("--robots: {e}"))?,
            "--obstacles" => a.obstacles = val()?.parse().map_err(|e| format!("--obstacles: {e}"))?,
            "--http" => a.http = val()?,
            "--seconds" => a.seconds = val()?.parse().map_err(|e| format!("--seconds: {e}"))?,
            "--prefix" => a.prefix = val()?,
            other => return Err(format!("unknown flag {other}")),
        }
    }
    Ok(a)
}

fn world(w: u32, h: u32) -> Map {
    let mut data = vec![0i8; (w * h) as usize];
    for cy in 0..h {
        for cx in 0..w {
            let wall = cx == 0 || cy == 0 || cx == w - 1 || cy == h - 1 || (cx % 100 == 50 && cy % 80 > 20);
            if wall {
                data[(cy * w + cx) as usize] = 100;
            }
        }
    }
    Map { width: w, height: h, resolution: 0.1, origin: Point { x: 0.0, y: 0.0 }, data }
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let a = args()?;
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", r#""peer""#)?;
    c.insert_json5("scouting/multicast/enabled", "false")?;
    c.insert_json5("listen/endpoints", "[]")?;
    let session = zenoh::open(c).await?;
    let settings = ViewSettings { prefix: a.prefix.clone(), http: a.http.parse()?, ..ViewSettings::default() };
    let view = View::start(&session, settings).await?;
    println!("view: {}", view.url());
    let map = world(500, 400);
    let _map = MapPublisher::declare(&session, &a.prefix, "synthetic", &map).await?;
    let start = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    let mut n = 0u64;
    while start.elapsed().as_secs_f64() < a.seconds {
        tick.tick().await;
        n += 1;
        let t = start.elapsed().as_secs_f64();
        for i in 0..a.robots {
            let (cx, cy) = (5.0 + (i % 8) as f64 * 5.5, 5.0 + (i / 8) as f64 * 6.5);
            let ph = t * 0.4 + i as f64;
            let pose = Pose::new(cx + 1.5 * ph.cos(), cy + 1.5 * ph.sin(), ph + std::f64::consts::FRAC_PI_2);
            let st = RobotState { map_id: "synthetic".into(), pose, speed: 0.6, stamp: t, plan_id: Some(format!("p-{i}")), session: None };
            session.put(nomopp_proto::keys::robot_state(&a.prefix, &format!("r{i}")), serde_json::to_vec(&st)?).await?;
            if n % 50 == (i as u64 % 50) {
                let path: Vec<Pose> = (0..=64).map(|k| {
                    let q = ph + k as f64 * 0.1;
                    Pose::new(cx + 1.5 * q.cos(), cy + 1.5 * q.sin(), q)
                }).collect();
                let wait = i % 3 == 0;
                let r = Replan {
                    robot_id: format!("r{i}"),
                    plan_id: format!("p-{i}"),
                    revision: n as u32,
                    action: if wait { ReplanAction::Wait } else { ReplanAction::Follow },
                    reason: ReplanReason {
                        kind: "predicted_collision".into(),
                        obstacle_id: Some("o1".into()),
                        at: wait.then(|| Point { x: path[10].x, y: path[10].y }),
                        time_to_collision_s: wait.then_some(1.2),
                    },
                    from_index: 0,
                    rejoin_index: 10,
                    subpath: path[..12].to_vec(),
                    path,
                    wait_s: wait.then_some(1.0),
                    planning_time_s: Some(0.001),
                    directions: None,
                };
                session.put(nomopp_proto::keys::replan(&a.prefix, &format!("r{i}")), serde_json::to_vec(&r)?).await?;
            }
        }
        for j in 0..a.obstacles {
            let x = (j as f64 * 0.97 + t * 0.5) % 48.0 + 1.0;
            let o = Obstacle { x, y: 2.0 + (j as f64 * 0.73) % 36.0, radius: 0.3, vx: if j % 5 == 0 { 0.0 } else { 0.5 }, vy: 0.0, stamp: t };
            session.put(nomopp_proto::keys::obstacle(&a.prefix, "synthetic", &format!("o{j}")), serde_json::to_vec(&o)?).await?;
        }
    }
    view.stop().await;
    session.close().await?;
    Ok(())
}
