//! The planner service on loopback, in one process: query overhead against a raw zenoh get,
//! sustained plans per second, and resident memory with big maps loaded.
//!
//! ```text
//! CARGO_TARGET_DIR=/work/target-service cargo bench -p nomopp-service --bench service_roundtrip
//! ```
//! (a) overhead = plan round trip - planning_time_s, median over sequential queries on a small
//!     map, against the round trip of a trivial echo queryable with the same payload (target: at
//!     most 1.5x). (b) plans per second with many concurrent requests on 100 x 100-cell maps, for
//!     `astar` and `hybrid_astar` (target: at least 1000/s on 2 cores). (c) VmRSS from
//!     /proc/self/status before and after 10 maps of 1000 x 1000 cells are loaded.
//! Two kinds of 100 x 100 maps (0.1 m cells) for (b): "pillars" (3 x 3-cell pillars every
//! 12 cells, an open floor) and "3 walls" (three walls with alternating gaps: every path
//! weaves through the whole map). Requests go from the left edge to the right edge.
//! Env: `BENCH_QUICK=1` shortens every phase (for a smoke run); `BENCH_CONCURRENCY=N` sets
//! the requests in flight in (b) (default 32 per core).
use nomopp_proto::keys;
use nomopp_proto::msg::{Map, PlanResponse, Point};
use nomopp_service::{Settings, World};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::qos::CongestionControl;
use zenoh::Session;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn config(listen: Option<u16>, connect: &[u16]) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", r#""peer""#).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    c.insert_json5("connect/retry", "{period_init_ms: 20, period_max_ms: 200, period_increase_factor: 2}").unwrap();
    let l: Vec<String> = listen.iter().map(|p| format!(r#""tcp/127.0.0.1:{p}""#)).collect();
    c.insert_json5("listen/endpoints", &format!("[{}]", l.join(","))).unwrap();
    let e: Vec<String> = connect.iter().map(|p| format!(r#""tcp/127.0.0.1:{p}""#)).collect();
    c.insert_json5("connect/endpoints", &format!("[{}]", e.join(","))).unwrap();
    c
}

/// Pillars of 3 x 3 cells every 12 cells: an open floor with scattered obstacles.
fn pillars(w: u32, h: u32, res: f64) -> Map {
    let mut data = vec![0i8; (w * h) as usize];
    for py in (8..h.saturating_sub(8)).step_by(12) {
        for px in (8..w.saturating_sub(8)).step_by(12) {
            for y in py..py + 3 {
                for x in px..px + 3 {
                    data[(y * w + x) as usize] = 100;
                }
            }
        }
    }
    Map { width: w, height: h, resolution: res, origin: Point { x: 0.0, y: 0.0 }, data }
}

fn map(w: u32, h: u32, res: f64, walls: bool) -> Map {
    let mut data = vec![0i8; (w * h) as usize];
    if walls {
        // Three walls with alternating gaps: a path must weave.
        for (k, x) in [w / 4, w / 2, 3 * w / 4].into_iter().enumerate() {
            for y in 0..h {
                let gap = if k % 2 == 0 { y > h * 4 / 5 } else { y < h / 5 };
                if !gap {
                    data[(y * w + x) as usize] = 100;
                }
            }
        }
    }
    Map { width: w, height: h, resolution: res, origin: Point { x: 0.0, y: 0.0 }, data }
}

fn request(map_id: &str, planner: &str, s: (f64, f64, f64), g: (f64, f64, f64)) -> Vec<u8> {
    serde_json::to_vec(&serde_json::json!({
        "map_id": map_id, "planner": planner, "track": false,
        "start": {"x": s.0, "y": s.1, "theta": s.2}, "goal": {"x": g.0, "y": g.1, "theta": g.2},
        "robot": {"radius": 0.2, "min_turning_radius": 0.5}, "time_limit_s": 2.0,
    }))
    .unwrap()
}

async fn get_once(session: &Session, key: &str, body: &[u8]) -> Result<Vec<u8>, String> {
    let replies = session
        .get(key)
        .payload(body.to_vec())
        .encoding(Encoding::APPLICATION_JSON)
        .timeout(Duration::from_secs(10))
        .await
        .map_err(|e| e.to_string())?;
    let reply = replies.recv_async().await.map_err(|_| "no reply".to_string())?;
    match reply.result() {
        Ok(s) => Ok(s.payload().to_bytes().into_owned()),
        Err(e) => Err(String::from_utf8_lossy(&e.payload().to_bytes()).into_owned()),
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn vm_rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

async fn wait_maps(world: &World, ids: &[String]) {
    let mut changes = world.changes();
    tokio::time::timeout(Duration::from_secs(300), async {
        while !ids.iter().all(|id| world.map_version(id).is_some()) {
            changes.changed().await.unwrap();
        }
    })
    .await
    .expect("maps not loaded in time");
}

/// Sustained plans per second with `concurrency` requests in flight for `duration`.
async fn throughput(
    client: &Session,
    prefix: &str,
    maps: &str,
    planner: &str,
    concurrency: usize,
    duration: Duration,
) -> (f64, u64, u64, f64) {
    let ok = Arc::new(AtomicU64::new(0));
    let failed = Arc::new(AtomicU64::new(0));
    let plan_time_us = Arc::new(AtomicU64::new(0));
    let deadline = Instant::now() + duration;
    let t0 = Instant::now();
    let mut tasks = Vec::new();
    for i in 0..concurrency {
        let (client, prefix, planner, maps) = (client.clone(), prefix.to_string(), planner.to_string(), maps.to_string());
        let (ok, failed, plan_time_us) = (ok.clone(), failed.clone(), plan_time_us.clone());
        tasks.push(tokio::spawn(async move {
            let key = keys::plan(&prefix, &format!("bench{i}"));
            let mut k = i;
            while Instant::now() < deadline {
                // From the left edge to the right edge, on rows that run between the pillars
                // (cells 15 + 12j): every request has a path for both planners.
                let y0 = 1.5 + 1.2 * (k % 7) as f64;
                let y1 = 1.5 + 1.2 * ((k / 7) % 7) as f64;
                let body = request(&format!("{maps}{}", k % 4), &planner, (0.5, y0, 0.0), (9.5, y1, 0.0));
                k += concurrency;
                match get_once(&client, &key, &body).await {
                    Ok(b) => {
                        let r: PlanResponse = serde_json::from_slice(&b).unwrap();
                        plan_time_us.fetch_add((r.planning_time_s * 1e6) as u64, Ordering::Relaxed);
                        ok.fetch_add(1, Ordering::Relaxed);
                    }
                    Err(e) => {
                        if failed.fetch_add(1, Ordering::Relaxed) < 3 {
                            eprintln!("{planner}: {e}");
                        }
                    }
                }
            }
        }));
    }
    for t in tasks {
        t.await.unwrap();
    }
    let secs = t0.elapsed().as_secs_f64();
    let n = ok.load(Ordering::Relaxed);
    let mean_plan_ms = if n > 0 { plan_time_us.load(Ordering::Relaxed) as f64 / n as f64 / 1e3 } else { 0.0 };
    (n as f64 / secs, n, failed.load(Ordering::Relaxed), mean_plan_ms)
}

fn main() {
    let quick = std::env::var("BENCH_QUICK").is_ok();
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().unwrap();
    rt.block_on(async move {
        let rss_start = vm_rss_kb();
        let (svc_port, echo_port) = (free_port(), free_port());
        let settings = Settings {
            prefix: "nomopp_bench".into(),
            instance: "bench".into(),
            workers: cores,
            queue_depth: 4096,
            ..Settings::default()
        };
        let prefix = settings.prefix.clone();
        let world = Arc::new(World::new(settings.limits));
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let svc = tokio::spawn(nomopp_service::run_with_world(config(Some(svc_port), &[]), settings, world.clone(), async move {
            let _ = stop_rx.await;
        }));

        // The raw baseline: a trivial queryable echoing the payload, in its own session.
        let echo_session = zenoh::open(config(Some(echo_port), &[])).await.unwrap();
        let echo = echo_session.declare_queryable("nomopp_bench/echo").complete(true).await.unwrap();
        let echo_task = tokio::spawn(async move {
            while let Ok(q) = echo.recv_async().await {
                let body = q.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
                let _ = q.reply(q.key_expr().clone(), body).encoding(Encoding::APPLICATION_JSON).await;
            }
        });

        let client = zenoh::open(config(None, &[svc_port, echo_port])).await.unwrap();
        let alive = client.liveliness().declare_subscriber(keys::alive_planner(&prefix, "bench")).history(true).await.unwrap();
        tokio::time::timeout(Duration::from_secs(30), alive.recv_async()).await.expect("service not up").unwrap();
        let rss_service_idle = vm_rss_kb();

        let put_map = |id: String, m: &Map| {
            let body = serde_json::to_vec(m).unwrap();
            let c = client.clone();
            let key = keys::map(&prefix, &id);
            async move { c.put(key, body).encoding(Encoding::APPLICATION_JSON).congestion_control(CongestionControl::Block).await.unwrap() }
        };

        // (a) overhead on a small map.
        put_map("small".into(), &map(20, 20, 0.25, false)).await;
        let mut tput_ids: Vec<String> = (0..4).map(|i| format!("t{i}")).collect();
        for id in &tput_ids {
            put_map(id.clone(), &map(100, 100, 0.1, true)).await;
        }
        for i in 0..4 {
            let id = format!("p{i}");
            put_map(id.clone(), &pillars(100, 100, 0.1)).await;
            tput_ids.push(id);
        }
        tput_ids.push("small".into());
        wait_maps(&world, &tput_ids).await;
        let body = request("small", "astar", (0.5, 0.5, 0.0), (4.5, 4.5, 0.0));
        let plan_key = keys::plan(&prefix, "overhead");
        let n = if quick { 200 } else { 3000 };
        for _ in 0..100 {
            get_once(&client, &plan_key, &body).await.unwrap();
            get_once(&client, "nomopp_bench/echo", &body).await.unwrap();
        }
        let (mut raw, mut over, mut total, mut plan_s) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for _ in 0..n {
            let t = Instant::now();
            get_once(&client, "nomopp_bench/echo", &body).await.unwrap();
            raw.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            let r: PlanResponse = serde_json::from_slice(&get_once(&client, &plan_key, &body).await.unwrap()).unwrap();
            let rtt = t.elapsed().as_secs_f64();
            total.push(rtt);
            plan_s.push(r.planning_time_s);
            over.push(rtt - r.planning_time_s);
        }
        let (raw_m, over_m, total_m, plan_m) = (median(&mut raw), median(&mut over), median(&mut total), median(&mut plan_s));

        // (b) throughput.
        let dur = Duration::from_secs(if quick { 1 } else { 5 });
        let conc = std::env::var("BENCH_CONCURRENCY").ok().and_then(|v| v.parse().ok()).unwrap_or(32 * cores.max(2));
        let mut tput = Vec::new();
        for (maps, label) in [("p", "pillars"), ("t", "3 walls")] {
            for planner in ["astar", "hybrid_astar"] {
                tput.push((planner, label, throughput(&client, &prefix, maps, planner, conc, dur).await));
            }
        }

        // (c) memory with 10 maps of 1000 x 1000 cells.
        let rss_before_big = vm_rss_kb();
        let big = map(1000, 1000, 0.05, true);
        let big_ids: Vec<String> = (0..10).map(|i| format!("big{i}")).collect();
        let t_load = Instant::now();
        for id in &big_ids {
            put_map(id.clone(), &big).await;
        }
        drop(big);
        wait_maps(&world, &big_ids).await;
        let load_s = t_load.elapsed().as_secs_f64();
        let rss_after_big = vm_rss_kb();

        println!();
        println!("planner-service loopback benchmark ({cores} cores, {} workers, one process)", cores);
        println!("{:<58} {:>14} {:>10}", "measure", "value", "target");
        println!("{:<58} {:>11.1} us {:>10}", "(a) raw zenoh get round trip (echo queryable), median", raw_m * 1e6, "");
        println!("{:<58} {:>11.1} us {:>10}", "(a) plan round trip, median (small map, astar)", total_m * 1e6, "");
        println!("{:<58} {:>11.1} us {:>10}", "(a) planning_time_s, median", plan_m * 1e6, "");
        println!("{:<58} {:>11.1} us {:>10}", "(a) query overhead = round trip - planning_time_s, median", over_m * 1e6, "");
        println!("{:<58} {:>13.2}x {:>10}", "(a) overhead / raw get", over_m / raw_m, "<= 1.5x");
        for (name, label, (rate, okn, failed, mean_ms)) in tput {
            println!(
                "{:<58} {:>12.0}/s {:>10}",
                format!("(b) {name}, 100x100 {label}, {conc} in flight ({okn} ok, {failed} err)"),
                rate,
                ">= 1000/s"
            );
            println!("{:<58} {:>11.3} ms {:>10}", format!("(b)   {name} {label}: mean planning_time_s"), mean_ms, "");
        }
        println!("{:<58} {:>11.1} MB {:>10}", "(c) VmRSS at start (runtime only)", rss_start as f64 / 1024.0, "");
        println!("{:<58} {:>11.1} MB {:>10}", "(c) VmRSS, service + client idle", rss_service_idle as f64 / 1024.0, "");
        println!("{:<58} {:>11.1} MB {:>10}", "(c) VmRSS before the big maps", rss_before_big as f64 / 1024.0, "");
        println!("{:<58} {:>11.1} MB {:>10}", "(c) VmRSS with 10 maps of 1000x1000 cells", rss_after_big as f64 / 1024.0, "");
        println!(
            "{:<58} {:>11.1} MB {:>10}",
            "(c) increase for the 10 maps",
            (rss_after_big as f64 - rss_before_big as f64) / 1024.0,
            ""
        );
        println!("{:<58} {:>12.2} s {:>10}", "(c) time to put and load the 10 maps", load_s, "");

        let _ = stop_tx.send(());
        tokio::time::timeout(Duration::from_secs(30), svc).await.expect("service did not stop").unwrap().unwrap();
        echo_task.abort();
        let _ = client.close().await;
        let _ = echo_session.close().await;
    });
}
