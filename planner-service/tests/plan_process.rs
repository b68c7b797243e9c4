//! `planner-service plan` run as a process: its exit code (1 when a query failed, with the
//! Error line still printed), the demo RRT query that used to panic inside the k-d tree, a
//! reader that closes standard output early, and map files that never end (`/dev/zero`).
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn demo() -> String {
    repo().join("maps/demo.yaml").display().to_string()
}

fn plan(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_planner-service")).arg("plan").args(args).output().expect("run planner-service plan")
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("plan-process-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn lines(out: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).expect("a JSON line")).collect()
}

#[test]
fn the_demo_rrt_query_answers_instead_of_panicking() {
    let map = demo();
    // The default car (radius 0.3 m, turning radius 1 m) cannot turn through the 0.75 m
    // door (hybrid_astar says no_path as well): a typed no_path, exit 1, no panic.
    let q = ["--map", map.as_str(), "--start", "0.5,-1.25,0", "--goal", "3.5,1.25,0", "--planner", "rrt"];
    let out = plan(&q);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(1), "{err}");
    let l = lines(&out);
    assert_eq!((l.len(), &l[0]["code"]), (1, &serde_json::json!("no_path")), "{l:?}");
    // A smaller car on the same query gets its path.
    let out = plan(&[&q[..], &["--radius", "0.1", "--min-turning-radius", "0.4"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let l = lines(&out);
    assert_eq!(l[0]["planner"], "rrt");
    assert!(l[0]["path"].as_array().unwrap().len() >= 2, "{}", l[0]);
}

#[test]
fn a_failed_query_prints_its_error_and_exits_1() {
    let map = demo();
    // x = -0.9 is in the left wall of the demo room.
    let out = plan(&["--map", &map, "--start=-0.9,0.125,0", "--goal", "3.5,1.25,0", "--planner", "astar"]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(lines(&out)[0]["code"], "start_blocked");
    assert!(String::from_utf8_lossy(&out.stderr).contains("1 of 1 queries failed"));

    let dir = scratch("requests");
    let req = |x: f64| format!(r#"{{"map_id":"demo","planner":"astar","start":{{"x":{x},"y":0.125,"theta":0}},"goal":{{"x":3.5,"y":1.25,"theta":0}}}}"#);
    let file = dir.join("r.jsonl");
    std::fs::write(&file, format!("{}\n{}\n", req(-0.9), req(-0.4))).unwrap();
    let out = plan(&["--map", &map, "--requests", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "one of two failed");
    let l = lines(&out);
    assert_eq!((l.len(), &l[0]["code"], l[1]["path"].is_array()), (2, &serde_json::json!("start_blocked"), true));

    let ok = plan(&["--map", &map, "--start=-0.4,0.125,0", "--goal", "3.5,1.25,0", "--planner", "astar"]);
    assert_eq!(ok.status.code(), Some(0));
}

#[test]
fn the_help_says_what_the_exit_codes_mean() {
    let out = Command::new(env!("CARGO_BIN_EXE_planner-service")).args(["plan", "--help"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("1 when any query failed"), "{text}");
}

#[test]
fn a_closed_pipe_ends_the_command_quietly() {
    // A requests file long enough to fill any pipe buffer.
    let dir = scratch("pipe");
    let line = r#"{"map_id":"demo","planner":"astar","start":{"x":-0.4,"y":0.125,"theta":0},"goal":{"x":3.5,"y":1.25,"theta":0}}"#;
    let file = dir.join("r.jsonl");
    std::fs::write(&file, format!("{line}\n").repeat(400)).unwrap();
    let map = demo();
    let mut c = Command::new(env!("CARGO_BIN_EXE_planner-service"))
        .args(["plan", "--map", &map, "--requests", file.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(c.stdout.take());
    let out = c.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.status.success(), "{:?}: {err}", out.status);
}

#[test]
fn map_files_that_never_end_are_refused_quickly() {
    let dir = scratch("zero");
    let yaml = dir.join("zero.yaml");
    std::fs::write(&yaml, "image: /dev/zero\nresolution: 0.05\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    // A yaml that is itself endless, and an oversized (sparse) map file.
    std::os::unix::fs::symlink("/dev/zero", dir.join("endless.yaml")).unwrap();
    let big = dir.join("big.map");
    std::fs::File::create(&big).unwrap().set_len(65 << 20).unwrap();
    for map in [&yaml, &dir.join("endless.yaml"), &big] {
        let t0 = Instant::now();
        let out = plan(&["--map", map.to_str().unwrap(), "--start", "1,1,0", "--goal", "2,2,0"]);
        assert!(t0.elapsed() < Duration::from_secs(20), "{map:?} took {:?}", t0.elapsed());
        assert_eq!(out.status.code(), Some(2), "{map:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("limit of"), "{map:?}: {err}");
    }
    let map = demo();
    let out = plan(&["--map", &map, "--requests", "/dev/zero"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("limit of"));
}
