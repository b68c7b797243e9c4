//! `sim-client compare` end to end on a small room: two iterations of NO-MOPP (simulator
//! against the embedded planner service on loopback) and of the RRT / RRT* global-plan
//! baselines; checks that the files have the right rows and that every summary figure is
//! the one its iterations give.
use nomopp_proto::msg::Point;
use sim_client::compare::output::{self, ITERATION_COLUMNS, SUMMARY_COLUMNS};
use sim_client::compare::summary::{mean, percentile, std_dev};
use sim_client::compare::{self, BaselineProtocol, CompareConfig, Method};
use sim_client::scenario::{Jitter, MapSpec, Motion, ObstacleSpec, PoseSpec, RobotSpec, ScenarioFile};
use sim_client::{Scenario, SimOptions};
use std::sync::Arc;
use std::time::Duration;

mod common;

/// A 14 x 6 m room (0.1 m cells) with a wall round it, a wall across the lower 3.4 m of its
/// middle (so that no straight shot reaches the goal) and a box off the robot's way.
fn room_scenario() -> Scenario {
    let mut g = common::walled_room();
    for cy in 0..34 {
        for cx in 68..72 {
            g.set(cx, cy, 100);
        }
    }
    let file = ScenarioFile {
        name: Some("room".into()),
        map: MapSpec::default(),
        map_id: None,
        robots: vec![RobotSpec {
            id: "r1".into(),
            start: PoseSpec { x: 1.5, y: 2.0, theta: 0.0 },
            goal: PoseSpec { x: 12.0, y: 2.2, theta: 0.0 },
            robot: Default::default(),
            planner: Default::default(),
        }],
        obstacles: vec![ObstacleSpec {
            id: "box".into(),
            radius: 0.3,
            appear_s: 1.0,
            trigger_distance_m: None,
            trigger_robot: None,
            motion: Motion::Stationary { at: Some(Point { x: 11.0, y: 5.0 }), on_path: None },
        }],
        step_s: 0.05,
        time_limit_s: 60.0,
        jitter: Jitter { start_m: 0.05, start_rad: 0.02, obstacle_time_s: 0.5 },
    };
    Scenario::with_grid(file, "room".into(), g).unwrap()
}

/// Splits one CSV line, honouring double quotes.
fn fields(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted, mut chars) = (Vec::new(), String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    out.push(cur);
    out
}

#[tokio::test(flavor = "multi_thread")]
async fn two_iterations_give_consistent_tables_json_and_csv() {
    let cfg = CompareConfig {
        iterations: 2,
        seed: 4,
        sim: SimOptions {
            prefix: format!("compare_test/{}", std::process::id()),
            speedup: 40.0,
            planner_patience: Duration::from_secs(60),
            ..SimOptions::default()
        },
        baselines: BaselineProtocol::Global,
        baseline_time_limit_s: 0.5,
        rrt_star_max_samples: None,
        progress: false,
    };
    let scenarios = vec![Arc::new(room_scenario())];
    let result = tokio::time::timeout(Duration::from_secs(240), compare::run(&scenarios, &cfg))
        .await
        .expect("the comparison finishes within 240 s")
        .expect("the comparison runs");
    print!("{}", result.table());
    assert_eq!(result.scenarios.len(), 1);
    let sc = &result.scenarios[0];
    assert_eq!(sc.iterations.len(), 6);

    for m in Method::ALL {
        let its: Vec<_> = sc.iterations.iter().filter(|i| i.method == m).collect();
        assert_eq!(its.iter().map(|i| i.iteration).collect::<Vec<_>>(), vec![0, 1], "{m:?}");
        assert_eq!(its.iter().map(|i| i.seed).collect::<Vec<_>>(), vec![4, 5], "{m:?}");
        for it in &its {
            assert!(it.reached_goal, "{m:?} iteration {}: {:?}", it.iteration, it.failure);
            // Nothing is shorter than the straight line (less the 0.25 m arrival tolerance).
            assert!(it.path_length_m >= it.direct_distance_m - 0.26, "{m:?}: {} < {}", it.path_length_m, it.direct_distance_m);
            assert!(it.execution_time_s > 0.0);
            assert!((it.execution_time_s - (it.global_planning_time_s + it.replanning_time_s)).abs() < 1e-12);
        }
        // The row is what its iterations give.
        let row = sc.method(m).expect("a row per method");
        let lengths: Vec<f64> = its.iter().filter(|i| i.reached_goal).map(|i| i.path_length_m).collect();
        let times: Vec<f64> = its.iter().map(|i| i.execution_time_s).collect();
        assert_eq!(row.iterations, 2);
        assert_eq!(row.successes as usize, its.iter().filter(|i| i.success).count());
        assert!((row.path_length_mean_m - mean(&lengths)).abs() < 1e-9);
        assert!((row.path_length_std_m - std_dev(&lengths)).abs() < 1e-9);
        assert!((row.execution_time_mean_s - mean(&times)).abs() < 1e-12);
        assert_eq!(row.execution_time_p95_s, percentile(&times, 95.0));
        assert!(row.execution_time_p50_s <= row.execution_time_p95_s);
        assert!(row.paper.is_none(), "the room is not a case study");
    }
    // Baselines start where NO-MOPP's iteration started.
    for i in 0..2 {
        let start = |m: Method| sc.iterations.iter().find(|it| it.method == m && it.iteration == i).map(|it| it.start);
        assert_eq!(start(Method::Rrt), start(Method::NoMopp));
        assert_eq!(start(Method::RrtStar), start(Method::NoMopp));
    }
    let rrt = sc.method(Method::Rrt).map(|r| r.path_length_mean_m).unwrap_or(f64::NAN);
    let ours = sc.method(Method::NoMopp).map(|r| r.path_length_mean_m).unwrap_or(f64::NAN);
    let margin = sc.margins.iter().find(|g| g.baseline == Method::Rrt).expect("a margin against RRT");
    assert!((margin.shorter_pct - 100.0 * (1.0 - ours / rrt)).abs() < 1e-9);
    assert!(result.table().contains("NO-MOPP vs RRT"));

    // Files.
    let dir = std::env::temp_dir().join(format!("sim-compare-{}", std::process::id()));
    let written = output::write_all(&dir, &result).expect("files written");
    assert_eq!(written.len(), 5);
    let csv = std::fs::read_to_string(dir.join("iterations.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(fields(lines[0]), ITERATION_COLUMNS.to_vec());
    assert_eq!(lines.len(), 1 + 6);
    let col = |name: &str| ITERATION_COLUMNS.iter().position(|c| *c == name).unwrap();
    for (line, it) in lines[1..].iter().zip(&sc.iterations) {
        let f = fields(line);
        assert_eq!(f.len(), ITERATION_COLUMNS.len(), "{line}");
        assert_eq!(f[col("method")], it.method.id());
        assert_eq!(f[col("path_length_m")].parse::<f64>().unwrap(), it.path_length_m);
        assert_eq!(f[col("execution_time_s")].parse::<f64>().unwrap(), it.execution_time_s);
    }
    let summary = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    let rows: Vec<Vec<String>> = summary.lines().map(fields).collect();
    assert_eq!(rows[0], SUMMARY_COLUMNS.to_vec());
    assert_eq!(rows.len(), 1 + 3);
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("compare.json")).unwrap()).unwrap();
    let js = &json["scenarios"][0];
    assert_eq!(js["iterations"].as_array().map(|a| a.len()), Some(6));
    for (row, m) in rows[1..].iter().zip(js["methods"].as_array().unwrap()) {
        assert_eq!(row[1], m["method"].as_str().unwrap());
        let (csv, json) = (row[6].parse::<f64>().unwrap(), m["path_length_mean_m"].as_f64().unwrap());
        assert!((csv - json).abs() <= 1e-9 * csv.abs(), "{csv} vs {json}");
    }
    for name in ["room-length.svg", "room-time.svg"] {
        let svg = std::fs::read_to_string(dir.join(name)).unwrap();
        assert!(svg.starts_with("<svg") && svg.matches("<polyline").count() + svg.matches("r=\"2\"").count() >= 3, "{name}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
