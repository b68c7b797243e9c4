//! Exports the case-study worlds (maze and warehouse, seed 1) for the OMPL side-by-side
//! comparison in `bench/ompl/`, with our planners' results on them.
//!
//! For each world it writes `OUTDIR/<name>.json` with:
//! - `map`: the contract Map JSON (`grid.to_map()`), `start`, `goal`, `robot_radius_m`,
//!   `min_turning_radius_m`, `allow_unknown`;
//! - `distance_field`: our exact field (`DistanceField::at_cell`, metres from the cell centre
//!   to the nearest blocked cell centre, map edge as a wall), flat, row-major (`cy * width + cx`),
//!   f32 values as stored;
//! - `probe`: random points with `Env::disc_free` at the robot radius, so that the Python
//!   checker can prove it agrees with ours;
//! - `ours`: Hybrid-A* (one run, deterministic; its path too), RRT (`--seeds` seeds, first
//!   path; LaValle's with OMPL's defaults, and `rrt_cheapest_of_k`, the strengthened variant:
//!   cheapest of 8 neighbours, 4 m step, goal bias 0.1) and RRT* (the same seeds, 1 s and 5 s budgets via `Budget::with_time_limit`, sample
//!   cap lifted so the time budget is what stops it), each with length and planning time.
//!
//! Run (no zenoh):
//! `CARGO_TARGET_DIR=/work/target-ompl cargo run --release -p nomopp-planning --example export_worlds -- OUTDIR [--seeds N] [--budgets 1,5]`
use nomopp_proto::msg::PlannerKind;
use nomopp_planning::geom::Pose;
use nomopp_planning::grid::generate::{maze, warehouse, World};
use nomopp_planning::search::rrt::{Extension, Rrt, RrtParams, RrtStar};
use nomopp_planning::search::{planner_for, Budget, Planner, Problem, RobotModel};
use nomopp_planning::Env;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::Instant;

const ROBOT_RADIUS_M: f64 = 0.3;
const TURNING_RADIUS_M: f64 = 1.0;
const WORLD_SEED: u64 = 1;
const PROBES: usize = 20_000;

fn pose_json(p: &Pose) -> Value {
    json!({ "x": p.x, "y": p.y, "theta": p.theta })
}

/// Runs one planner once and records success, length, time (and the error when it fails).
fn run(planner: &dyn Planner, problem: &Problem, env: &Env, budget_s: Option<f64>, keep_path: bool) -> Value {
    let budget = budget_s.map_or_else(Budget::unlimited, Budget::with_time_limit);
    let t0 = Instant::now();
    let out = planner.plan(problem, env, &budget);
    let time_s = t0.elapsed().as_secs_f64();
    match out {
        Ok(sol) => {
            let mut v = json!({
                "ok": true,
                "length_m": sol.length_m,
                "time_s": time_s,
                "expansions": sol.expansions,
            });
            if keep_path {
                v["path"] = Value::Array(sol.path.iter().map(|p| json!([p.x, p.y, p.theta])).collect());
            }
            // Is it collision free under the shared check? (sanity, cheap)
            v["path_free"] = json!(env.first_blocked_segment(&sol.path, problem.robot.radius_m).is_none());
            v
        }
        Err(e) => json!({ "ok": false, "time_s": time_s, "error": e.to_string() }),
    }
}

fn summary(runs: &[Value]) -> Value {
    let lens: Vec<f64> = runs.iter().filter_map(|r| r["length_m"].as_f64()).collect();
    let times: Vec<f64> = runs.iter().filter(|r| r["ok"] == json!(true)).filter_map(|r| r["time_s"].as_f64()).collect();
    let mean = |v: &[f64]| if v.is_empty() { Value::Null } else { json!(v.iter().sum::<f64>() / v.len() as f64) };
    let min = |v: &[f64]| v.iter().copied().reduce(f64::min).map_or(Value::Null, |x| json!(x));
    json!({
        "runs": runs.len(),
        "successes": lens.len(),
        "length_mean_m": mean(&lens),
        "length_min_m": min(&lens),
        "time_mean_s": mean(&times),
    })
}

fn export(name: &str, world: &World, seeds: u64, budgets: &[f64], outdir: &str) -> std::io::Result<()> {
    let grid = Arc::new(world.grid.clone());
    let env = Env::new(grid.clone(), false);
    let robot = RobotModel { radius_m: ROBOT_RADIUS_M, min_turning_radius_m: TURNING_RADIUS_M };
    let problem = Problem { start: world.start, goal: world.goal, robot };
    let (w, h) = (grid.width(), grid.height());
    let field: Vec<f32> = (0..h).flat_map(|cy| (0..w).map(move |cx| (cx, cy))).map(|(cx, cy)| env.field().at_cell(cx, cy) as f32).collect();

    // Probe points: uniform over the map, plus points near walls (where the narrow band is).
    let mut rng = ChaCha8Rng::seed_from_u64(12345);
    let (ox, oy) = grid.origin();
    let (fx, fy) = grid.far_corner();
    let mut probe = Vec::with_capacity(PROBES);
    while probe.len() < PROBES {
        let x = ox + rng.random::<f64>() * (fx - ox);
        let y = oy + rng.random::<f64>() * (fy - oy);
        let lb = env.clearance_lower_bound(x, y);
        // Keep every point inside the band around r, a tenth of the others.
        let in_band = (lb - ROBOT_RADIUS_M).abs() < 0.3;
        if in_band || rng.random::<f64>() < 0.1 {
            probe.push(json!([x, y, env.disc_free(x, y, ROBOT_RADIUS_M)]));
        }
    }

    eprintln!("[{name}] hybrid_astar ...");
    let ha = planner_for(PlannerKind::HybridAstar).expect("hybrid_astar is built in");
    let hybrid = run(ha.as_ref(), &problem, &env, Some(30.0), true);
    eprintln!("[{name}] hybrid_astar: {}", json!({"ok": hybrid["ok"], "length_m": hybrid["length_m"], "time_s": hybrid["time_s"], "error": hybrid["error"]}));

    // Our RRT (LaValle's, OMPL's defaults) and the strengthened variant (cheapest of k).
    let cheapest = RrtParams { extension: Extension::CheapestOfK, step_m: Some(4.0), goal_bias: 0.1, ..RrtParams::default() };
    let mut rrt = serde_json::Map::new();
    for (key, params) in [("rrt", RrtParams::default()), ("rrt_cheapest_of_k", cheapest)] {
        let mut runs = Vec::new();
        for seed in 0..seeds {
            let p = Rrt { params: RrtParams { seed, ..params.clone() } };
            let mut r = run(&p, &problem, &env, Some(30.0), false);
            r["seed"] = json!(seed);
            runs.push(r);
        }
        let s = summary(&runs);
        eprintln!("[{name}] {key}: {s}");
        rrt.insert(key.into(), json!({ "params": format!("{params:?}"), "runs": runs, "summary": s }));
    }

    let mut star = serde_json::Map::new();
    for &b in budgets {
        let mut runs = Vec::new();
        for seed in 0..seeds {
            let mut params = RrtStar::default().params;
            params.seed = seed;
            params.max_samples = u64::MAX;
            let p = RrtStar { params };
            let mut r = run(&p, &problem, &env, Some(b), false);
            r["seed"] = json!(seed);
            runs.push(r);
        }
        let s = summary(&runs);
        eprintln!("[{name}] rrt_star {b} s: {s}");
        star.insert(format!("{b}"), json!({ "budget_s": b, "runs": runs, "summary": s }));
    }

    let doc = json!({
        "name": name,
        "world_seed": WORLD_SEED,
        "map": grid.to_map(),
        "start": pose_json(&world.start),
        "goal": pose_json(&world.goal),
        "robot_radius_m": ROBOT_RADIUS_M,
        "min_turning_radius_m": TURNING_RADIUS_M,
        "allow_unknown": false,
        "distance_field": {
            "width": w,
            "height": h,
            "resolution": grid.resolution(),
            "layout": "row-major, index cy * width + cx, metres from the cell centre to the nearest blocked cell centre (map edge counts as a wall), f32",
            "data": field,
        },
        "probe": { "radius_m": ROBOT_RADIUS_M, "points": probe, "layout": "[x, y, Env::disc_free(x, y, radius)]" },
        "ours": {
            "hybrid_astar": hybrid,
            "rrt": rrt["rrt"],
            "rrt_cheapest_of_k": rrt["rrt_cheapest_of_k"],
            "rrt_star": Value::Object(star),
        },
    });
    let path = format!("{outdir}/{name}.json");
    std::fs::write(&path, serde_json::to_vec(&doc)?)?;
    eprintln!("[{name}] wrote {path}");
    Ok(())
}

fn main() -> std::io::Result<()> {
    let mut args = std::env::args().skip(1);
    let mut outdir = None;
    let mut seeds = 10u64;
    let mut budgets = vec![1.0, 5.0];
    let mut only: Option<String> = None;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seeds" => seeds = args.next().and_then(|s| s.parse().ok()).expect("--seeds N"),
            "--budgets" => {
                budgets = args
                    .next()
                    .expect("--budgets 1,5")
                    .split(',')
                    .map(|s| s.parse().expect("a number of seconds"))
                    .collect()
            }
            "--only" => only = args.next(),
            _ => outdir = Some(a),
        }
    }
    let outdir = outdir.unwrap_or_else(|| "bench/ompl/out".into());
    std::fs::create_dir_all(&outdir)?;
    for (name, world) in [("maze", maze(WORLD_SEED)), ("warehouse", warehouse(WORLD_SEED))] {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        export(name, &world, seeds, &budgets, &outdir)?;
    }
    Ok(())
}
