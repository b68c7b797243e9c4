//! Unit tests of the fleet: limits and refusals, map classes, schedules vs Replans, thinning
//! and colours.
use super::plan::thin;
use super::*;

fn fleet() -> Fleet {
    Fleet::new("p", ViewLimits { max_robots: 2, max_obstacles: 1, max_maps: 1, max_map_cells: 100, ..ViewLimits::default() }, Lifetimes::default())
}

fn state(x: f64) -> String {
    format!(r#"{{"map_id":"m","pose":{{"x":{x},"y":2,"theta":0}},"speed":1,"stamp":1,"extra":true}}"#)
}

#[test]
fn states_replans_and_limits() {
    let mut f = fleet();
    f.put_robot_state("r1", "k", state(1.0).as_bytes());
    f.put_robot_state("r2", "k", state(2.0).as_bytes());
    f.put_robot_state("r3", "k", state(3.0).as_bytes());
    f.put_robot_state("r1", "k", b"{\"map_id\":\"m\"}");
    f.put_robot_state("a*b", "k", state(3.0).as_bytes());
    assert_eq!(f.robots().len(), 2);
    assert_eq!(f.refusals().get(Reason::TooManyRobots), 1);
    assert_eq!(f.refusals().get(Reason::Malformed), 1);
    assert_eq!(f.refusals().get(Reason::BadKey), 1);
    assert_ne!(f.robots()["r1"].color, f.robots()["r2"].color);
    let replan = r#"{"robot_id":"r1","plan_id":"p-1","revision":1,"action":"wait","reason":{"kind":"predicted_collision","at":{"x":3,"y":2}},
        "from_index":0,"rejoin_index":0,"subpath":[],"path":[{"x":1,"y":2,"theta":0},{"x":4,"y":2,"theta":0},{"x":4,"y":6,"theta":0}],"wait_s":1.5}"#;
    f.put_replan("r1", "k", replan.as_bytes());
    let r = &f.robots()["r1"];
    assert_eq!((r.replans, r.waits), (1, 1));
    assert_eq!(r.plan.as_ref().map(|p| p.points.len()), Some(3));
    let left = length_left(&r.plan.as_ref().unwrap().points, 1.0, 2.0).unwrap();
    assert!((left - 7.0).abs() < 1e-9, "{left}");
    assert_eq!(f.maps_to_fetch(Duration::from_secs(2)), vec!["m".to_string()]);
    assert!(f.maps_to_fetch(Duration::from_secs(2)).is_empty(), "asked once per period");
    let mut c = Cursor::default();
    let first: serde_json::Value = serde_json::from_str(&f.frame_json(&mut c)).unwrap();
    assert_eq!(first["details"]["r1"]["replan"]["action"], "wait");
    assert_eq!(first["robots"][0]["left_m"], 7.0);
    let second: serde_json::Value = serde_json::from_str(&f.frame_json(&mut c)).unwrap();
    assert!(second["details"].as_object().unwrap().is_empty(), "{second}");
    let snap: serde_json::Value = serde_json::from_str(&f.snapshot_json()).unwrap();
    assert_eq!(snap["replans"]["r1"]["reason"]["at"]["x"], 3.0);
    assert_eq!(snap["plans"]["r1"]["source"], "replan");
}

#[test]
fn maps_are_classified_and_bounded() {
    let limits = ViewLimits { max_map_cells: 100, ..ViewLimits::default() };
    let m = decode_map(br#"{"width":3,"height":1,"resolution":0.5,"origin":{"x":0,"y":0},"data":[0,100,-1]}"#, &limits).unwrap();
    assert_eq!(m.cells, vec![cell::FREE, cell::OCCUPIED, cell::UNKNOWN]);
    let big = format!(r#"{{"width":11,"height":10,"resolution":0.5,"origin":{{"x":0,"y":0}},"data":[{}]}}"#, vec!["0"; 110].join(","));
    assert_eq!(decode_map(big.as_bytes(), &limits).unwrap_err().0, Reason::MapTooLarge);
    assert_eq!(decode_map(b"{}", &limits).unwrap_err().0, Reason::Malformed);
    let mut f = fleet();
    f.put_map("a", "k", m);
    let m2 = decode_map(br#"{"width":1,"height":1,"resolution":0.5,"origin":{"x":0,"y":0},"data":[0]}"#, &limits).unwrap();
    f.put_map("b", "k", m2);
    assert_eq!(f.maps().len(), 1);
    assert_eq!(f.refusals().get(Reason::TooManyMaps), 1);
}

#[test]
fn schedules_give_plans_without_overriding_replans() {
    let mut f = fleet();
    f.put_robot_state("r1", "k", state(0.0).as_bytes());
    let sched = r#"{"map_id":"m","instance":"i","stamp":1,"coordination":"schedule","robots":[
        {"robot_id":"r1","plan_id":"p-1","revision":0,"radius":0.4,"state":"driving","itinerary":[{"x":0,"y":2,"t":1},{"x":5,"y":2,"t":6}],"waits":[]}]}"#;
    f.put_schedule("m", "k", sched.as_bytes());
    let r = &f.robots()["r1"];
    assert_eq!(r.radius, 0.4);
    assert_eq!(r.plan.as_ref().map(|p| p.source), Some(PlanSource::Schedule));
    let rev = r.rev;
    f.put_schedule("m", "k", sched.as_bytes());
    assert_eq!(f.robots()["r1"].rev, rev, "the same plan revision is not resent");
}

#[test]
fn thinning_keeps_the_ends() {
    let pts: Vec<[f64; 2]> = (0..1000).map(|i| [i as f64, 0.0]).collect();
    let t = thin(pts.into_iter(), 10);
    assert_eq!(t.len(), 10);
    assert_eq!(t[0], [0.0, 0.0]);
    assert_eq!(t[9], [999.0, 0.0]);
    assert_eq!(robot_color(0), "#1f77b4");
    assert_eq!(robot_color(40).len(), 7);
}
