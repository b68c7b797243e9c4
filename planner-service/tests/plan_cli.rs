//! `planner-service plan`, run as the library function behind it (`plan::run`) writing
//! into a buffer: every query source, per-query errors on their own line, whole-command
//! errors, and the `--scen` lengths against the benchmark's optimum.
use planner_service::plan::{self as cli, PlanArgs};
use nomopp_planning::geom::Pose;
use nomopp_planning::grid::load::load_map;
use nomopp_planning::path_check::{check_path, PathContract};
use nomopp_proto::msg::{PlanResponse, PlannerKind};
use std::path::Path;

#[path = "../../planning/tests/common/mod.rs"]
mod common;
use common::{benchmark_dir, repo};

fn demo(name: &str) -> String {
    repo().join("maps").join(name).display().to_string()
}

fn run(args: &PlanArgs) -> Vec<serde_json::Value> {
    let mut out = Vec::new();
    cli::run(args, &mut out).unwrap();
    String::from_utf8(out).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn contract(start: Pose, goal: Pose, r: f64, res: f64) -> PathContract {
    PathContract::grid(start, goal, r, res)
}

#[test]
fn start_goal_through_the_demo_door() {
    let map = demo("demo.yaml");
    let (start, goal) = (Pose::new(-0.4, 0.4, 0.0), Pose::new(3.0, -0.5, 1.0));
    let args = PlanArgs {
        map: map.clone(),
        start: Some(start),
        goal: Some(goal),
        planner: Some(PlannerKind::Astar),
        ..Default::default()
    };
    let lines = run(&args);
    assert_eq!(lines.len(), 1);
    let resp: PlanResponse = serde_json::from_value(lines[0].clone()).unwrap();
    assert_eq!((resp.plan_id.as_str(), resp.robot_id.as_str(), resp.map_id.as_str()), ("cli-1", "cli", "demo"));
    assert_eq!(resp.planner, "astar");
    assert!(resp.expansions > 0 && resp.planning_time_s >= 0.0);
    let grid = load_map(&map).unwrap();
    // The default radius is 0.3 m.
    check_path(&grid, &resp.path, &contract(start, goal, 0.3, grid.resolution())).unwrap();
    assert!((nomopp_planning::geom::path_length(&resp.path) - resp.length).abs() < 1e-9);
    // Through the door: some pose lies in the wall's column (x in [2, 2.25)).
    assert!(resp.path.iter().any(|p| p.x >= 2.0 && p.x < 2.25));
}

/// A 12 x 8 m room at 0.1 m with a wall in the middle, written to `dir` as a JSON Map.
fn room_file(dir: &Path) -> String {
    let (w, h) = (120u32, 80u32);
    let data = (0..h).flat_map(|cy| (0..w).map(move |cx| if (58..62).contains(&cx) && cy < 50 { 100 } else { 0 })).collect();
    let map = nomopp_proto::msg::Map { width: w, height: h, resolution: 0.1, origin: nomopp_proto::msg::Point { x: 0.0, y: 0.0 }, data };
    let path = dir.join("room.json");
    std::fs::write(&path, serde_json::to_vec(&map).unwrap()).unwrap();
    path.display().to_string()
}

#[test]
fn the_default_planner_is_hybrid_astar() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("plan-cli-default");
    std::fs::create_dir_all(&dir).unwrap();
    let args = PlanArgs {
        map: room_file(&dir),
        start: Some(Pose::new(2.0, 2.0, 0.0)),
        goal: Some(Pose::new(10.0, 2.0, 0.0)),
        time_limit: Some(10.0),
        ..Default::default()
    };
    let lines = run(&args);
    assert_eq!(lines.len(), 1);
    assert_eq!(lines[0]["planner"], "hybrid_astar", "{}", lines[0]);
}

#[test]
fn a_request_line_s_goal_and_quality_options_reach_the_planner() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("plan-cli-options");
    std::fs::create_dir_all(&dir).unwrap();
    let req = |extra: &str| {
        format!(r#"{{"map_id":"room","start":{{"x":2,"y":2,"theta":0}},"goal":{{"x":10,"y":2,"theta":3.141592653589793}},"time_limit_s":10{extra}}}"#)
    };
    let text = [req(""), req(r#","goal_tolerance":{"xy_m":0.5},"goal_heading":"any""#), req(r#","smooth":false"#), req(r#","planner":"astar","clearance":{}"#)].join("\n");
    let path = dir.join("options.jsonl");
    std::fs::write(&path, text).unwrap();
    let lines = run(&PlanArgs { map: room_file(&dir), requests: Some(path.display().to_string()), ..Default::default() });
    let last = |l: &serde_json::Value| {
        let p = l["path"].as_array().unwrap_or_else(|| panic!("a path in {l}"));
        let q = p.last().unwrap();
        (q["x"].as_f64().unwrap(), q["y"].as_f64().unwrap())
    };
    let gap = |l: &serde_json::Value| {
        let (x, y) = last(l);
        (x - 10.0).hypot(y - 2.0)
    };
    assert!(gap(&lines[0]) < 1e-9, "the exact goal by default: {}", lines[0]);
    // The goal faces back the way the robot comes: the exact heading needs a loop, any
    // heading (within 0.5 m) does not.
    let g = gap(&lines[1]);
    assert!(g <= 0.5 + 1e-9, "ends {g} m from the goal");
    let (exact, any) = (lines[0]["length"].as_f64().unwrap(), lines[1]["length"].as_f64().unwrap());
    assert!(any < exact - 0.5, "any heading {any:.2} m, exact {exact:.2} m");
    // Unsmoothed: never shorter than the smoothed default.
    assert!(lines[2]["length"].as_f64().unwrap() >= lines[0]["length"].as_f64().unwrap() - 1e-9, "{}", lines[2]);
    // A clearance preference with grid A* is refused as on the wire.
    assert_eq!(lines[3]["code"], "invalid_request", "{}", lines[3]);
}

#[test]
fn requests_print_one_line_each_with_errors_in_place() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("plan-cli");
    std::fs::create_dir_all(&dir).unwrap();
    let req = |s: (f64, f64), g: (f64, f64), extra: &str| {
        format!(
            r#"{{"map_id":"whatever","start":{{"x":{},"y":{},"theta":0}},"goal":{{"x":{},"y":{},"theta":0}},"planner":"astar"{extra}}}"#,
            s.0, s.1, g.0, g.1
        )
    };
    let text = [
        req((-0.4, 0.4), (3.0, -0.5), ""),
        "{not json".to_string(),
        String::new(),
        req((2.125, 1.5), (3.0, -0.5), ""), // inside the wall
        req((-0.4, 0.4), (30.0, 0.0), ""),  // outside the map
        req((-0.4, 0.4), (3.0, -0.5), r#","robot":{"radius":0.1}"#),
        req((-0.4, 0.4), (3.0, -0.5), r#","robot":{"radius":-1}"#),
    ]
    .join("\n");
    let path = dir.join("requests.jsonl");
    std::fs::write(&path, text).unwrap();
    let args = PlanArgs { map: demo("demo.yaml"), requests: Some(path.display().to_string()), ..Default::default() };
    let lines = run(&args);
    assert_eq!(lines.len(), 6, "{lines:?}");
    assert_eq!(lines[0]["plan_id"], "cli-1");
    assert_eq!(lines[0]["map_id"], "demo");
    assert_eq!(lines[1]["code"], "invalid_request");
    assert!(lines[1]["message"].as_str().unwrap().contains("requests.jsonl:2"));
    assert_eq!(lines[2]["code"], "start_blocked");
    assert_eq!(lines[3]["code"], "out_of_bounds");
    assert_eq!(lines[4]["plan_id"], "cli-5");
    assert!(lines[4]["length"].as_f64().unwrap() <= lines[0]["length"].as_f64().unwrap() + 1e-9);
    assert_eq!(lines[5]["code"], "invalid_request");
    // --radius overrides each request's radius: 0.45 m cannot pass the 0.75 m door.
    let path = dir.join("door.jsonl");
    std::fs::write(&path, req((0.5, -1.0), (3.0, -0.5), "")).unwrap();
    let args = PlanArgs { requests: Some(path.display().to_string()), ..args };
    assert_eq!(run(&args)[0]["plan_id"], "cli-1");
    let args = PlanArgs { radius: Some(0.45), ..args };
    let lines = run(&args);
    assert_eq!(lines[0]["code"], "no_path", "{}", lines[0]);
}

#[test]
fn scen_lengths_are_in_cells_and_optimal() {
    let dir = benchmark_dir();
    let scen = dir.join("maze-32-32-2-even-1.scen");
    let args = PlanArgs {
        map: dir.join("maze-32-32-2.map").display().to_string(),
        scen: Some(scen.display().to_string()),
        ..Default::default()
    };
    let lines = run(&args);
    let rows = nomopp_planning::grid::load::scen::load_scen(&scen).unwrap();
    assert_eq!(lines.len(), rows.len());
    for (i, (l, r)) in lines.iter().zip(&rows).enumerate() {
        assert_eq!(l["plan_id"], format!("cli-{}", i + 1));
        assert_eq!(l["planner"], "astar");
        assert_eq!(l["map_id"], "maze-32-32-2");
        let len = l["length"].as_f64().unwrap();
        assert!((len - r.optimal_length).abs() < 1e-3, "row {}: {len} vs {}", r.line, r.optimal_length);
        let p0 = &l["path"][0];
        assert_eq!((p0["x"].as_f64().unwrap(), p0["y"].as_f64().unwrap()), (r.start.0 as f64 + 0.5, r.start.1 as f64 + 0.5));
    }
    // A scenario made for another map size prints an Error per row.
    let args = PlanArgs { map: demo("demo.map"), ..args };
    let lines = run(&args);
    assert_eq!(lines.len(), rows.len());
    assert!(lines.iter().all(|l| l["code"] == "invalid_request"));
}

#[test]
fn whole_command_errors() {
    let mut out = Vec::new();
    let none = PlanArgs { map: demo("demo.map"), ..Default::default() };
    assert!(cli::run(&none, &mut out).is_err());
    let both = PlanArgs {
        map: demo("demo.map"),
        start: Some(Pose::new(1.5, 1.5, 0.0)),
        goal: Some(Pose::new(2.5, 1.5, 0.0)),
        scen: Some("x.scen".into()),
        ..Default::default()
    };
    assert!(cli::run(&both, &mut out).is_err());
    let missing = PlanArgs { map: "/nonexistent/m.map".into(), scen: Some("x.scen".into()), ..Default::default() };
    assert!(cli::run(&missing, &mut out).unwrap_err().contains("/nonexistent/m.map"));
    let no_scen = PlanArgs { map: demo("demo.map"), scen: Some("/nonexistent/x.scen".into()), ..Default::default() };
    assert!(cli::run(&no_scen, &mut out).unwrap_err().contains("/nonexistent/x.scen"));
    let bad_radius = PlanArgs { radius: Some(f64::NAN), ..no_scen.clone() };
    assert!(cli::run(&bad_radius, &mut out).unwrap_err().contains("radius"));
    assert!(out.is_empty());
}

/// A 16 x 10 m room at 0.1 m, solid east of x = 9 m but for a 1 m wide dead-end bay along
/// y = 5 m (too narrow to turn in), written as a contract Map file.
fn garage_file(dir: &Path) -> String {
    let (w, h) = (160u32, 100u32);
    let data = (0..h)
        .flat_map(|cy| (0..w).map(move |cx| if cx >= 90 && !((45..55).contains(&cy) && cx < 150) { 100 } else { 0 }))
        .collect();
    let map = nomopp_proto::msg::Map {
        width: w,
        height: h,
        resolution: 0.1,
        origin: nomopp_proto::msg::Point { x: 0.0, y: 0.0 },
        data,
    };
    let path = dir.join("garage.json");
    std::fs::write(&path, serde_json::to_vec(&map).unwrap()).unwrap();
    path.display().to_string()
}

#[test]
fn reverse_flags_and_request_fields_reach_the_planner() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("plan-cli-reverse");
    std::fs::create_dir_all(&dir).unwrap();
    let map = garage_file(&dir);
    let (start, goal) = (Pose::new(14.0, 5.0, 0.0), Pose::new(4.0, 6.0, std::f64::consts::FRAC_PI_2));
    let base = PlanArgs { map: map.clone(), start: Some(start), goal: Some(goal), time_limit: Some(20.0), ..Default::default() };
    assert_eq!(run(&base)[0]["code"], "no_path", "forward only cannot leave the bay");
    let line = run(&PlanArgs { reverse: true, ..base.clone() }).remove(0);
    let dirs = line["directions"].as_array().unwrap_or_else(|| panic!("directions in {line}"));
    assert_eq!(dirs.len(), line["path"].as_array().unwrap().len());
    assert_eq!(dirs[0], "reverse", "it backs out of the bay");
    // A huge reversing cost cannot make a forward path exist: still a plan, still reversing.
    let costly = run(&PlanArgs { reverse: true, reverse_penalty: Some(50.0), ..base.clone() }).remove(0);
    assert!(costly["directions"].is_array(), "{costly}");
    // Not hybrid_astar: refused per query.
    let astar = run(&PlanArgs { reverse: true, planner: Some(PlannerKind::Astar), ..base.clone() }).remove(0);
    assert_eq!(astar["code"], "invalid_request", "{astar}");
    let mut out = Vec::new();
    assert!(cli::run(&PlanArgs { reverse: true, reverse_penalty: Some(0.5), ..base.clone() }, &mut out).is_err());

    // The same through a request file: the line's own `reverse` object.
    let req = |extra: &str| {
        format!(
            r#"{{"map_id":"g","start":{{"x":14,"y":5,"theta":0}},"goal":{{"x":4,"y":6,"theta":1.5707963267948966}},"time_limit_s":20{extra}}}"#
        )
    };
    let text = [req(r#","reverse":{"enabled":true}"#), req(r#","planner":"astar","reverse":{"enabled":true}"#), req("")].join("\n");
    let path = dir.join("reverse.jsonl");
    std::fs::write(&path, text).unwrap();
    let lines = run(&PlanArgs { map, requests: Some(path.display().to_string()), ..Default::default() });
    assert!(lines[0]["directions"].is_array(), "{}", lines[0]);
    assert_eq!(lines[1]["code"], "invalid_request", "{}", lines[1]);
    assert_eq!(lines[2]["code"], "no_path", "{}", lines[2]);
}
