//! The view in a real browser: a real planner service and the view on zenoh over loopback
//! (multicast off), a tracked plan that the service replans around a dropped box, and
//! headless Chromium loading the page. The page writes what it drew into `#drawn`; the
//! test checks it against positions computed here from the map and the documented
//! transform (docs/view.md), and checks the screenshot's pixels at each marker.
//!
//! Needs `chromium` (Debian: `apt-get install -y chromium`; CI installs it). Without one
//! on PATH (or `NOMOPP_CHROMIUM`), the test says so and passes. `NOMOPP_VIEW_SCREENSHOT=FILE`
//! keeps the screenshot there.
use nomopp_e2e::*;
use nomopp_net::MapPublisher;
use nomopp_proto::keys;
use nomopp_proto::msg::{Map, Obstacle, PlanResponse, Pose, RobotState};
use nomopp_view::{View, ViewSettings};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Duration;
use zenoh::bytes::Encoding;

/// The page's margin around a fitted map (view.js `MARGIN`).
const MARGIN: f64 = 36.0;
const WINDOW: (u32, u32) = (1200, 800);
/// The canvas size the page is asked for (`?canvas=`), smaller than what the window leaves.
const CANVAS: (u32, u32) = (760, 640);

fn chromium() -> Option<String> {
    let candidates: Vec<String> = match std::env::var("NOMOPP_CHROMIUM") {
        Ok(c) if !c.is_empty() => vec![c],
        _ => ["chromium", "chromium-browser", "google-chrome"].iter().map(|s| s.to_string()).collect(),
    };
    candidates.into_iter().find(|c| std::process::Command::new(c).arg("--version").output().is_ok_and(|o| o.status.success()))
}

/// Runs headless Chromium on `url` with `extra` flags; returns its stdout.
async fn browse(browser: &str, url: &str, extra: &[String], profile: &Path) -> String {
    let mut cmd = tokio::process::Command::new(browser);
    cmd.args([
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--no-default-browser-check",
        "--disable-extensions",
        "--hide-scrollbars",
        "--force-device-scale-factor=1",
    ])
    .arg(format!("--window-size={},{}", WINDOW.0, WINDOW.1))
    .arg(format!("--user-data-dir={}", profile.display()))
    .args(extra)
    .arg(url)
    .kill_on_drop(true)
    .stdin(std::process::Stdio::null());
    let out = tokio::time::timeout(Duration::from_secs(90), cmd.output())
        .await
        .unwrap_or_else(|_| panic!("{browser} did not finish within 90 s on {url}"))
        .unwrap_or_else(|e| panic!("{browser}: {e}"));
    assert!(out.status.success(), "{browser} failed: {}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The attributes of the first tag of `html` that starts with `open` (e.g. `<div id="drawn"`).
fn attrs_of(tag: &str) -> HashMap<String, String> {
    let mut out = HashMap::new();
    let mut rest = tag;
    while let Some(eq) = rest.find("=\"") {
        let name = rest[..eq].rsplit(|c: char| c.is_whitespace()).next().unwrap_or("").to_string();
        let after = &rest[eq + 2..];
        let Some(end) = after.find('"') else { break };
        out.insert(name, after[..end].replace("&amp;", "&").replace("&quot;", "\""));
        rest = &after[end + 1..];
    }
    out
}

fn tags<'h>(html: &'h str, open: &str) -> Vec<&'h str> {
    let mut found = Vec::new();
    let mut at = 0;
    while let Some(i) = html[at..].find(open) {
        let start = at + i;
        let end = html[start..].find('>').map(|e| start + e).unwrap_or(html.len());
        found.push(&html[start..end]);
        at = end;
    }
    found
}

fn num(a: &HashMap<String, String>, k: &str) -> f64 {
    a.get(k).and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("no number data-{k} in {a:?}"))
}

/// Where the page must draw `(x, y)` on a `w x h` canvas fitted to `map` (docs/view.md).
fn expected_px(map: &Map, w: f64, h: f64, x: f64, y: f64) -> (f64, f64) {
    let (wm, hm) = (map.width as f64 * map.resolution, map.height as f64 * map.resolution);
    let scale = ((w - 2.0 * MARGIN) / wm).min((h - 2.0 * MARGIN) / hm);
    let (cx, cy) = (map.origin.x + wm / 2.0, map.origin.y + hm / 2.0);
    (w / 2.0 + (x - cx) * scale, h / 2.0 - (y - cy) * scale)
}

fn hex(c: &str) -> [u8; 3] {
    let v = u32::from_str_radix(c.trim_start_matches('#'), 16).unwrap_or_else(|e| panic!("colour {c}: {e}"));
    [(v >> 16) as u8, (v >> 8) as u8, v as u8]
}

fn read_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("png frame");
    let channels = info.color_type.samples();
    let rgb = buf[..info.buffer_size()].chunks(channels).flat_map(|p| [p[0], p[1], p[2]]).collect();
    (info.width, info.height, rgb)
}

async fn put_json(session: &zenoh::Session, key: String, v: &impl serde::Serialize) {
    within("put", session.put(key, serde_json::to_vec(v).unwrap()).encoding(Encoding::APPLICATION_JSON)).await.unwrap();
}

/// Waits until the view's fleet satisfies `pred`.
async fn until(view: &View, what: &str, pred: impl Fn(&nomopp_view::Fleet) -> bool) {
    let mut changes = nomopp_view::ingest::lock(view.fleet()).subscribe();
    let waited = tokio::time::timeout(STEP, async {
        loop {
            if pred(&nomopp_view::ingest::lock(view.fleet())) {
                return;
            }
            changes.changed().await.expect("fleet dropped");
        }
    })
    .await;
    if waited.is_err() {
        panic!("timed out after {STEP:?}: {what}; the view holds {}", nomopp_view::ingest::lock(view.fleet()).snapshot_json());
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn the_page_draws_every_robot_where_its_state_puts_it_and_shows_the_replan() {
    let Some(browser) = chromium() else {
        eprintln!("SKIPPED: no chromium on PATH (Debian: apt-get install -y chromium; CI installs it), the browser test did not run");
        return;
    };
    let h = Harness::start(settings("view_browser")).await;
    let prefix = h.prefix().to_string();
    // The robots' side: a peer of its own, listening, connected to the planner.
    let robots_port = free_port();
    let robots = open(listen_and_connect_config(robots_port, &[h.port])).await;
    // The map is published before the view starts: it must come through a late-joiner get.
    let map = open_map(300, 120, 0.1);
    let _map_pub = within("map publisher", MapPublisher::declare(&robots, &prefix, "floor", &map)).await.unwrap();
    h.wait_map("floor", |v| v.is_some(), &mut h.world.changes()).await;
    let mut body = request("floor", "hybrid_astar", (2.0, 6.0, 0.0), (27.0, 6.0, 0.0));
    body["robot"] = serde_json::json!({"radius": 0.3, "min_turning_radius": 1.0, "speed": 1.0});
    let plan: PlanResponse = h.plan("r1", &body).await.expect("plan");

    let view_session = open(connect_config(&[h.port, robots_port])).await;
    let view = View::start(&view_session, ViewSettings { prefix: prefix.clone(), http: "127.0.0.1:0".parse().unwrap(), ..ViewSettings::default() })
        .await
        .expect("view starts");
    // Robots: r1 on its tracked plan, r2 and r3 standing; one obstacle walking.
    let poses: HashMap<&str, Pose> =
        [("r1", Pose::new(2.4, 6.0, 0.0)), ("r2", Pose::new(6.0, 2.0, 1.2)), ("r3", Pose::new(22.0, 10.0, -2.0))].into_iter().collect();
    let r1_state = |t: f64| RobotState {
        map_id: "floor".into(),
        pose: Pose::new(2.0 + t, 6.0, 0.0),
        speed: 1.0,
        stamp: t,
        plan_id: Some(plan.plan_id.clone()),
        session: None,
    };
    for k in 0..4 {
        put_json(&robots, keys::robot_state(&prefix, "r1"), &r1_state(k as f64 * 0.1)).await;
    }
    let walker = Obstacle { x: 15.0, y: 2.0, radius: 0.4, vx: 0.0, vy: 0.8, stamp: 0.4 };
    let instance = h.settings.instance.clone();
    // Links come up in their own time and a put reaches only the subscribers known then: like
    // a simulator, the robots' side keeps publishing until the view and the planner hold it all.
    let world_ready = |f: &nomopp_view::Fleet| {
        f.maps().contains_key("floor")
            && f.robots().values().filter(|r| r.state.is_some()).count() == 3
            && f.obstacles().len() == 1
            && f.planners().get(&instance).is_some_and(|p| p.alive && p.status.is_some())
            && h.world.robot_state("r1").is_some_and(|s| s.stamp >= 0.4)
            && h.world.obstacle("floor", "walker").is_some()
    };
    let mut changes = nomopp_view::ingest::lock(view.fleet()).subscribe();
    let published = tokio::time::timeout(STEP, async {
        while !world_ready(&nomopp_view::ingest::lock(view.fleet())) {
            put_json(&robots, keys::robot_state(&prefix, "r1"), &r1_state(0.4)).await;
            for id in ["r2", "r3"] {
                let s = RobotState { map_id: "floor".into(), pose: poses[id], speed: 0.0, stamp: 0.4, plan_id: None, session: None };
                put_json(&robots, keys::robot_state(&prefix, id), &s).await;
            }
            put_json(&robots, keys::obstacle(&prefix, "floor", "walker"), &walker).await;
            let _ = tokio::time::timeout(Duration::from_millis(100), changes.changed()).await;
        }
    })
    .await;
    assert!(published.is_ok(), "the view and the planner hold the world; the view holds {}", nomopp_view::ingest::lock(view.fleet()).snapshot_json());
    h.examined("r1", 0.4).await;
    assert_eq!(nomopp_view::ingest::lock(view.fleet()).refusals().total(), 0, "no refusals");

    // Page 1: opened before the Replan exists; it must show the Replan pushed while it is open.
    let tmp = std::env::temp_dir().join(format!("nomopp-view-browser-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let query = format!("?ready=3,1&canvas={}x{}", CANVAS.0, CANVAS.1);
    let url = format!("{}{query}", view.url());
    let mut clients = view.clients();
    let (b, u, p) = (browser.clone(), url.clone(), tmp.join("profile-dom"));
    let dom = tokio::spawn(async move { browse(&b, &u, &["--dump-dom".to_string()], &p).await });
    within("the page opens its live stream", clients.wait_for(|n| *n >= 1)).await.expect("clients");
    // A box dropped on r1's path ahead: the planner service pushes a Replan around it.
    let box_ = Obstacle { x: 10.5, y: 6.0, radius: 0.5, vx: 0.0, vy: 0.0, stamp: 0.5 };
    put_json(&robots, keys::obstacle(&prefix, "floor", "box"), &box_).await;
    until(&view, "the view holds the planner's Replan for r1", |f| f.robots()["r1"].last_replan.is_some()).await;
    let html = within("chromium --dump-dom", dom).await.expect("browser task");

    let drawn_tag = tags(&html, "<div id=\"drawn\"").into_iter().next().unwrap_or_else(|| panic!("no #drawn in the page:\n{html}"));
    let drawn = attrs_of(drawn_tag);
    assert_eq!(drawn.get("data-map-drawn").map(String::as_str), Some("floor"), "the map is drawn: {drawn:?}");
    let (w, hgt) = (num(&drawn, "data-canvas-w"), num(&drawn, "data-canvas-h"));
    assert_eq!((w, hgt), (CANVAS.0 as f64, CANVAS.1 as f64), "the canvas size asked for");
    let markers: Vec<HashMap<String, String>> = tags(&html, "<span class=\"robot\"").into_iter().map(attrs_of).collect();
    assert_eq!(markers.len(), 3, "one marker per robot: {markers:?}");
    let replan = nomopp_view::ingest::lock(view.fleet()).robots()["r1"].last_replan.clone().expect("replan");
    for m in &markers {
        let id = m["data-id"].as_str();
        let pose = poses.get(id).unwrap_or_else(|| panic!("a marker for an unknown robot {id}"));
        let (ex, ey) = expected_px(&map, w, hgt, pose.x, pose.y);
        let (x, y) = (num(m, "data-x"), num(m, "data-y"));
        assert!((x - ex).abs() <= 1.0 && (y - ey).abs() <= 1.0, "{id} drawn at ({x}, {y}), expected ({ex:.2}, {ey:.2})");
        let shown = m.get("data-replan").map(String::as_str).unwrap_or("");
        if id == "r1" {
            let action = serde_json::to_value(replan.action).unwrap();
            assert_eq!(shown, action.as_str().unwrap(), "r1's Replan is shown");
            assert!(num(m, "data-plan-points") > 1.0, "r1's plan is drawn");
            if let Some(at) = replan.reason.at {
                let (cx, cy) = expected_px(&map, w, hgt, at.x, at.y);
                let (dx, dy) = (num(m, "data-contact-x"), num(m, "data-contact-y"));
                assert!((dx - cx).abs() <= 1.0 && (dy - cy).abs() <= 1.0, "contact drawn at ({dx}, {dy}), expected ({cx:.2}, {cy:.2})");
            }
        } else {
            assert_eq!(shown, "", "{id} has no Replan");
        }
    }
    assert_eq!(num(&drawn, "data-obstacles"), 2.0, "the walker and the box are drawn");
    assert!(html.contains(&instance), "the planner is listed");
    assert!(html.contains("class=\"alive\""), "the planner is shown alive");
    assert!(num(&drawn, "data-frames") >= 1.0);

    // Page 2: the screenshot. Each marker's pixel must be its robot's colour.
    let shot = tmp.join("view.png");
    let url = format!("{}{query}", view.url());
    browse(&browser, &url, &[format!("--screenshot={}", shot.display())], &tmp.join("profile-shot")).await;
    if let Ok(keep) = std::env::var("NOMOPP_VIEW_SCREENSHOT") {
        let keep = PathBuf::from(keep);
        std::fs::copy(&shot, &keep).unwrap_or_else(|e| panic!("{}: {e}", keep.display()));
    }
    let (sw, sh, rgb) = read_png(&shot);
    assert_eq!((sw, sh), WINDOW, "screenshot size");
    let (left, top) = (num(&drawn, "data-canvas-left"), num(&drawn, "data-canvas-top"));
    for m in &markers {
        let (x, y) = ((left + num(m, "data-x")).round() as u32, (top + num(m, "data-y")).round() as u32);
        let i = ((y * sw + x) * 3) as usize;
        let got = [rgb[i], rgb[i + 1], rgb[i + 2]];
        let want = hex(&m["data-color"]);
        let close = got.iter().zip(want).all(|(g, w)| (*g as i32 - w as i32).abs() <= 24);
        assert!(close, "pixel ({x}, {y}) of {} is {got:?}, its colour is {want:?}", m["data-id"]);
    }
    let _ = std::fs::remove_dir_all(&tmp);
    view.stop().await;
    let _ = view_session.close().await;
    let _ = robots.close().await;
    h.stop().await.expect("service stops cleanly");
}
