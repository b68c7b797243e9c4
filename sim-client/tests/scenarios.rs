//! Scenario parsing: the built-ins by name, the example files in `scenarios/`, and errors
//! that name the field at fault.
use sim_client::scenario::{Motion, ScenarioError};
use sim_client::Scenario;
use std::path::PathBuf;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn builtins_load_by_name() {
    for name in sim_client::builtin::NAMES {
        let s = Scenario::load(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.name, name);
        assert!(!s.spec.obstacles.is_empty(), "{name} has obstacles");
    }
    let fleet = Scenario::load("fleet").unwrap();
    assert!(fleet.spec.robots.len() >= 10);
    assert!(fleet.spec.obstacles.iter().any(|o| !matches!(o.motion, Motion::Stationary { .. })));
}

#[test]
fn the_example_files_load() {
    let dir = repo().join("scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) == Some("json") {
            let s = Scenario::load(path.to_str().unwrap()).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(!s.spec.robots.is_empty());
            n += 1;
        }
    }
    assert!(n >= 2, "{n} example scenarios");
}

#[test]
fn a_builtin_round_trips_through_the_file_format() {
    let s = Scenario::load("warehouse-pickup").unwrap();
    let text = sim_client::builtin::to_json(&s.spec);
    let back = Scenario::from_json(&text, "copy", None).unwrap();
    assert_eq!(back.spec.robots, s.spec.robots);
    assert_eq!(back.spec.obstacles, s.spec.obstacles);
    assert_eq!(*back.grid, *s.grid);
}

fn err(text: &str) -> String {
    Scenario::from_json(text, "t", None).map(|_| ()).unwrap_err().to_string()
}

const ROBOT: &str = r#"{"id":"r1","start":{"x":1,"y":1},"goal":{"x":5,"y":5}}"#;

#[test]
fn errors_name_the_field() {
    let e = err(r#"{"map":{"builtin":"moon"},"robots":[]}"#);
    assert!(e.contains("map") && e.contains("moon"), "{e}");
    let e = err(r#"{"map":{"builtin":"maze","file":"x.map"},"robots":[]}"#);
    assert!(e.contains("exactly one"), "{e}");
    let e = err(r#"{"map":{"builtin":"maze"}}"#);
    assert!(e.contains("robots"), "{e}");
    let e = err(&format!(r#"{{"map":{{"builtin":"maze"}},"robots":[{ROBOT},{ROBOT}]}}"#));
    assert!(e.contains("robots[1].id") && e.contains("twice"), "{e}");
    let e = err(r#"{"map":{"builtin":"maze"},"robots":[{"id":"r1","start":{"x":-5,"y":1},"goal":{"x":5,"y":5}}]}"#);
    assert!(e.contains("robots[0].start") && e.contains("outside"), "{e}");
    let e = err(&format!(
        r#"{{"map":{{"builtin":"maze"}},"robots":[{ROBOT}],"obstacles":[{{"id":"o","kind":"line","radius":0.3,"from":{{"x":1,"y":1}},"to":{{"x":2,"y":1}},"speed":-1}}]}}"#
    ));
    assert!(e.contains("obstacles[0].speed"), "{e}");
    let e = err(&format!(
        r#"{{"map":{{"builtin":"maze"}},"robots":[{ROBOT}],"obstacles":[{{"id":"o","kind":"cross_path","radius":0.3,"robot":"r9","fraction":0.5,"half_span_m":1,"speed":1}}]}}"#
    ));
    assert!(e.contains("r9"), "{e}");
    let e = err(&format!(r#"{{"map":{{"builtin":"maze"}},"robots":[{ROBOT}],"obstacles":[{{"id":"o","kind":"teleport","radius":0.3}}]}}"#));
    assert!(e.contains("teleport"), "{e}");
    let e = err(&format!(r#"{{"map":{{"builtin":"maze"}},"robots":[{ROBOT}],"step_s":0}}"#));
    assert!(e.contains("step_s"), "{e}");
}

#[test]
fn a_missing_file_and_a_bad_map_file_are_named() {
    match Scenario::load("no-such-scenario.json") {
        Err(ScenarioError::NotFound { name, builtins, .. }) => {
            assert_eq!(name, "no-such-scenario.json");
            assert!(builtins.contains("complex-maze"));
        }
        other => panic!("{other:?}"),
    }
    let e = err(&format!(r#"{{"map":{{"file":"/nonexistent/x.map"}},"robots":[{ROBOT}]}}"#));
    assert!(e.contains("/nonexistent/x.map"), "{e}");
}
