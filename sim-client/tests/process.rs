//! `sim-client` run as a process, with real pipes and signals: a reader that closes standard
//! output early, Ctrl-C (SIGINT from `kill -INT`) in the middle of a run, and a robot that
//! starts inside a wall.
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sim-client"))
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("process-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Kills the child if a test fails before it ends.
struct Running(Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn wait_exit(c: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = c.try_wait().unwrap() {
            return s;
        }
        assert!(t0.elapsed() < limit, "still running after {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn show_into_a_closed_pipe_ends_cleanly() {
    for name in ["fleet", "complex-maze"] {
        let mut c = sim().args(["show", name]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        // Close the only read end before the child writes: its write gets EPIPE.
        drop(c.stdout.take());
        let out = c.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{err}");
        assert!(out.status.success(), "{:?}: {err}", out.status);
    }
}

/// A demo-room scenario (maps/demo.yaml) with one robot starting at `start`.
fn demo_scenario(dir: &Path, start: (f64, f64)) -> PathBuf {
    let map = Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps/demo.yaml");
    let text = serde_json::json!({
        "name": "demo-test",
        "map": {"file": map.display().to_string()},
        "step_s": 0.05,
        "time_limit_s": 60,
        "robots": [{
            "id": "r1", "start": {"x": start.0, "y": start.1, "theta": 0.0}, "goal": {"x": 3.8, "y": 0.125, "theta": 0.0},
            "robot": {"radius": 0.15, "min_turning_radius": 0.4, "speed": 0.5}, "planner": "hybrid_astar"
        }],
        "jitter": {"start_m": 0.0, "start_rad": 0.0, "obstacle_time_s": 0.0}
    });
    let p = dir.join("scenario.json");
    std::fs::write(&p, serde_json::to_vec_pretty(&text).unwrap()).unwrap();
    p
}

#[test]
fn ctrl_c_writes_the_report_and_picture_of_what_ran() {
    let dir = scratch("sigint");
    let scenario = demo_scenario(&dir, (-0.4, 0.125));
    let (report, picture) = (dir.join("report.json"), dir.join("run.svg"));
    let child = sim()
        .args(["run", "--embedded-planner", "--no-progress", "--speedup", "0.5", "--scenario"])
        .arg(&scenario)
        .arg("--report")
        .arg(&report)
        .arg("--render")
        .arg(&picture)
        .env("RUST_LOG", "warn,nomopp_service::plan=debug")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut c = Running(child);
    // The first plan answered: the run's world loop is under way (60 s of simulated time at
    // half speed would take two minutes).
    let mut lines = BufReader::new(c.0.stderr.take().unwrap()).lines();
    let t0 = Instant::now();
    loop {
        let line = lines.next().expect("stderr ended before a plan was answered").unwrap();
        if line.contains("plan answered") {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no plan answered");
    }
    std::thread::spawn(move || for _ in lines {});
    assert!(Command::new("kill").args(["-INT", &c.0.id().to_string()]).status().unwrap().success());
    let status = wait_exit(&mut c.0, Duration::from_secs(30));
    assert_eq!(status.code(), Some(130), "{status:?}");
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).expect("the report is written")).unwrap();
    assert_eq!(r["interrupted"], true, "{r}");
    assert_eq!(r["runs"], 1);
    assert_eq!(r["per_run"][0]["interrupted"], true);
    assert_eq!(r["per_run"][0]["failure"], "interrupted");
    assert!(r["per_run"][0]["sim_time_s"].as_f64().unwrap() < 60.0);
    let svg = std::fs::read_to_string(&picture).expect("the picture is written");
    assert!(svg.starts_with("<svg") && svg.contains("interrupted"), "{}", &svg[..svg.len().min(200)]);
}

#[test]
fn a_start_inside_a_wall_is_start_blocked_not_a_collision() {
    let dir = scratch("blocked");
    // x = -0.9 is in the demo room's left wall (the map starts at x = -1 with a wall column).
    let scenario = demo_scenario(&dir, (-0.9, 0.125));
    let report = dir.join("report.json");
    let out = sim()
        .args(["run", "--embedded-planner", "--no-progress", "--speedup", "0", "--scenario"])
        .arg(&scenario)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("start_blocked") && !text.contains("collision(s)"), "{text}");
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(r["collisions"], 0, "{r}");
    assert_eq!(r["per_run"][0]["robot_outcomes"][0]["error"]["code"], "start_blocked", "{r}");
}
