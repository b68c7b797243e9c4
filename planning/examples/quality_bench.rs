//! Path quality of Hybrid-A* on generated worlds of three kinds: length, planning time
//! (smoothing included), minimum clearance and the independent checker's verdict, for the
//! default settings, without the smoother, with a clearance preference, and for a sweep of
//! search settings. Also writes each world for `bench/ompl/quality.py`, which runs OMPL
//! RRT* (Dubins) on the same queries.
//!
//! Worlds: `generate::maze(seed)` and `generate::warehouse(seed)` (50 x 40 m) and a random
//! clutter world of this file (60 x 40 m: boxes of 0.4-3 m on 10% of the floor), each for
//! the seeds given (default 10, 11, 12: none of them was used to choose a setting). Robot
//! radius 0.3 m, turning radius 1 m.
//!
//! Run (no zenoh):
//! `cargo run --release -p nomopp-planning --example quality_bench -- OUTDIR [--seeds 10,11,12] [--reps 7] [--sweep]`
use nomopp_planning::geom::Pose;
use nomopp_planning::grid::generate::{maze, warehouse, World};
use nomopp_planning::grid::OccupancyGrid;
use nomopp_planning::path_check::{check_path_with_directions, PathContract};
use nomopp_planning::search::hybrid_astar::clearance::min_clearance;
use nomopp_planning::search::hybrid_astar::{ClearanceCost, HybridAstar, HybridAstarParams, SmoothParams};
use nomopp_planning::search::{Budget, Planner, Problem, RobotModel};
use nomopp_planning::Env;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::Instant;

const ROBOT: RobotModel = RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 };
const PROBES: usize = 20_000;

/// A 60 x 40 m hall at 0.1 m with a 0.3 m outer wall and random boxes (0.4-3 m a side) on
/// about 10% of the floor, none within 2.5 m of the start (2.5, 20) or of the goal
/// (57.5, 20 +- 15); start heading east, goal heading drawn at random. Redrawn (same
/// generator, next draw) until Hybrid-A* connects them.
fn clutter(seed: u64) -> World {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xC1u64 << 32);
    loop {
        let (w, h) = (600usize, 400usize);
        let mut g = OccupancyGrid::free(w, h, 0.1, (0.0, 0.0)).expect("a valid grid");
        let start = Pose::new(2.5, 20.0, 0.0);
        let goal = Pose::new(57.5, 20.0 + rng.random_range(-15.0..15.0), rng.random_range(-3.0..3.0));
        let mut filled = 0usize;
        let keep_clear = |x: f64, y: f64| [start, goal].iter().any(|p| (p.x - x).hypot(p.y - y) < 2.5);
        while filled < w * h / 10 {
            let (bw, bh) = (rng.random_range(4..30usize), rng.random_range(4..30usize));
            let (x0, y0) = (rng.random_range(3..w - bw - 3), rng.random_range(3..h - bh - 3));
            let (cx, cy) = ((x0 + bw / 2) as f64 * 0.1, (y0 + bh / 2) as f64 * 0.1);
            if keep_clear(cx, cy) || keep_clear(x0 as f64 * 0.1, y0 as f64 * 0.1) || keep_clear((x0 + bw) as f64 * 0.1, (y0 + bh) as f64 * 0.1) {
                continue;
            }
            for y in y0..y0 + bh {
                for x in x0..x0 + bw {
                    g.set(x, y, 100);
                }
            }
            filled += bw * bh;
        }
        for x in 0..w {
            for t in 0..3 {
                g.set(x, t, 100);
                g.set(x, h - 1 - t, 100);
            }
        }
        for y in 0..h {
            for t in 0..3 {
                g.set(t, y, 100);
                g.set(w - 1 - t, y, 100);
            }
        }
        let env = Env::new(Arc::new(g.clone()), false);
        let pb = Problem { start, goal, robot: ROBOT };
        if HybridAstar::default().plan(&pb, &env, &Budget::with_time_limit(5.0)).is_ok() {
            return World { grid: g, start, goal };
        }
    }
}

/// One configuration of the benchmark.
struct Config {
    name: &'static str,
    params: HybridAstarParams,
}

fn configs(sweep: bool) -> Vec<Config> {
    let d = HybridAstarParams { smooth: Some(SmoothParams::default()), ..HybridAstarParams::default() };
    let mut v = vec![
        Config { name: "default", params: d.clone() },
        Config { name: "unsmoothed", params: HybridAstarParams { smooth: None, ..d.clone() } },
        Config { name: "clearance_w1_b0.5", params: HybridAstarParams { clearance: Some(ClearanceCost { weight: 1.0, band_m: 0.5 }), ..d.clone() } },
        Config { name: "no_refine", params: HybridAstarParams { smooth: Some(SmoothParams { refine: false, ..SmoothParams::default() }), ..d.clone() } },
    ];
    if sweep {
        v.extend([
            Config { name: "refine_fine", params: HybridAstarParams { smooth: Some(SmoothParams { refine_min_step_m: 0.025, refine_rounds: 8, ..SmoothParams::default() }), ..d.clone() } },
            Config { name: "refine_fine_passes_8", params: HybridAstarParams { smooth: Some(SmoothParams { refine_min_step_m: 0.025, refine_rounds: 8, passes: 8, min_gain_m: 0.001, ..SmoothParams::default() }), ..d.clone() } },
            Config { name: "weight_1.2", params: HybridAstarParams { heuristic_weight: 1.2, ..d.clone() } },
            Config { name: "weight_2.0", params: HybridAstarParams { heuristic_weight: 2.0, ..d.clone() } },
            Config { name: "bins_36", params: HybridAstarParams { heading_bins: 36, ..d.clone() } },
            Config { name: "bins_144", params: HybridAstarParams { heading_bins: 144, ..d.clone() } },
            Config { name: "prim_shortest", params: HybridAstarParams { primitive_length_m: None, ..d.clone() } },
            Config { name: "prim_1.0", params: HybridAstarParams { primitive_length_m: Some(1.0), ..d.clone() } },
            Config { name: "analytic_2", params: HybridAstarParams { analytic_interval: 2, ..d.clone() } },
            Config { name: "analytic_32", params: HybridAstarParams { analytic_interval: 32, ..d.clone() } },
            Config { name: "weight_1.2_unsmoothed", params: HybridAstarParams { heuristic_weight: 1.2, smooth: None, ..d.clone() } },
            Config { name: "bins_144_unsmoothed", params: HybridAstarParams { heading_bins: 144, smooth: None, ..d.clone() } },
        ]);
    }
    v
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Runs `config` `reps` times on `world` and records the path and its numbers.
fn measure(config: &Config, world: &World, env: &Env, reps: usize) -> Value {
    let planner = HybridAstar::new(config.params.clone());
    let pb = Problem { start: world.start, goal: world.goal, robot: ROBOT };
    let mut times = Vec::new();
    let mut smooth_times = Vec::new();
    let mut last = None;
    for _ in 0..reps.max(1) {
        // What `plan` does, timed in two parts: the search, then the smoother.
        let budget = Budget::with_time_limit(30.0);
        let t0 = Instant::now();
        let r = planner.search(&pb, env, &budget).map(|o| o.solution);
        let t1 = Instant::now();
        let r = r.map(|sol| planner.smooth_solution(sol, &pb, env, &budget));
        let t2 = Instant::now();
        times.push((t2 - t0).as_secs_f64());
        smooth_times.push((t2 - t1).as_secs_f64());
        last = Some(r);
    }
    let time_min_s = times.iter().copied().fold(f64::INFINITY, f64::min);
    let smooth_median_s = median(&mut smooth_times);
    let time_median_s = median(&mut times);
    match last.expect("at least one run") {
        Ok(sol) => {
            let contract = PathContract::car(pb.start, pb.goal, &pb.robot, world.grid.resolution());
            let check = check_path_with_directions(&world.grid, &sol.path, sol.directions.as_deref(), &contract);
            json!({
                "ok": true,
                "length_m": sol.length_m,
                "time_median_s": time_median_s,
                "time_min_s": time_min_s,
                "smooth_median_s": smooth_median_s,
                "expansions": sol.expansions,
                "min_clearance_m": min_clearance(env, &sol.path, 5.0),
                "checker": check.err().unwrap_or_else(|| "ok".into()),
                "path": sol.path.iter().map(|p| json!([p.x, p.y, p.theta])).collect::<Vec<_>>(),
            })
        }
        Err(e) => json!({ "ok": false, "time_median_s": time_median_s, "error": e.to_string() }),
    }
}

/// The world file `bench/ompl/quality.py` reads (the layout of `examples/export_worlds`).
fn world_doc(name: &str, world: &World, env: &Env, ours: &Value) -> Value {
    let grid = env.grid();
    let (w, h) = (grid.width(), grid.height());
    let field: Vec<f32> = (0..h).flat_map(|cy| (0..w).map(move |cx| (cx, cy))).map(|(cx, cy)| env.field().at_cell(cx, cy) as f32).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(12345);
    let (ox, oy) = grid.origin();
    let (fx, fy) = grid.far_corner();
    let mut probe = Vec::with_capacity(PROBES);
    while probe.len() < PROBES {
        let x = ox + rng.random::<f64>() * (fx - ox);
        let y = oy + rng.random::<f64>() * (fy - oy);
        let in_band = (env.clearance_lower_bound(x, y) - ROBOT.radius_m).abs() < 0.3;
        if in_band || rng.random::<f64>() < 0.1 {
            probe.push(json!([x, y, env.disc_free(x, y, ROBOT.radius_m)]));
        }
    }
    let pose = |p: &Pose| json!({ "x": p.x, "y": p.y, "theta": p.theta });
    json!({
        "name": name,
        "map": grid.to_map(),
        "start": pose(&world.start),
        "goal": pose(&world.goal),
        "robot_radius_m": ROBOT.radius_m,
        "min_turning_radius_m": ROBOT.min_turning_radius_m,
        "allow_unknown": false,
        "distance_field": { "width": w, "height": h, "resolution": grid.resolution(), "data": field },
        "probe": { "radius_m": ROBOT.radius_m, "points": probe },
        "ours": ours,
    })
}

fn main() -> std::io::Result<()> {
    let mut args = std::env::args().skip(1);
    let mut outdir = "bench/ompl/out/quality".to_string();
    let mut seeds: Vec<u64> = vec![10, 11, 12];
    let mut reps = 7usize;
    let mut sweep = false;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seeds" => seeds = args.next().unwrap_or_default().split(',').filter_map(|s| s.parse().ok()).collect(),
            "--reps" => reps = args.next().and_then(|s| s.parse().ok()).unwrap_or(reps),
            "--sweep" => sweep = true,
            other => outdir = other.to_string(),
        }
    }
    std::fs::create_dir_all(&outdir)?;
    let configs = configs(sweep);
    let mut rows = Vec::new();
    for kind in ["maze", "warehouse", "clutter"] {
        for &seed in &seeds {
            let world = match kind {
                "maze" => maze(seed),
                "warehouse" => warehouse(seed),
                _ => clutter(seed),
            };
            let name = format!("{kind}_{seed}");
            let env = Env::new(Arc::new(world.grid.clone()), false);
            let mut ours = serde_json::Map::new();
            for c in &configs {
                let r = measure(c, &world, &env, reps);
                eprintln!(
                    "{name:14} {:24} ok={} length={:.2} m time={:.2} ms (min {:.2}, smoothing {:.2}) min_clearance={:.3} m checker={}",
                    c.name,
                    r["ok"],
                    r["length_m"].as_f64().unwrap_or(f64::NAN),
                    1e3 * r["time_median_s"].as_f64().unwrap_or(f64::NAN),
                    1e3 * r["time_min_s"].as_f64().unwrap_or(f64::NAN),
                    1e3 * r["smooth_median_s"].as_f64().unwrap_or(f64::NAN),
                    r["min_clearance_m"].as_f64().unwrap_or(f64::NAN),
                    r["checker"].as_str().unwrap_or("-"),
                );
                ours.insert(c.name.to_string(), r);
            }
            // The OMPL script reads `ours.hybrid_astar` (the default configuration).
            let default = ours.get("default").cloned().unwrap_or(Value::Null);
            let default = json!({ "ok": default["ok"], "length_m": default["length_m"], "time_s": default["time_median_s"], "path": default["path"] });
            ours.insert("hybrid_astar".into(), default);
            let doc = world_doc(&name, &world, &env, &Value::Object(ours.clone()));
            std::fs::write(format!("{outdir}/{name}.json"), serde_json::to_vec(&doc)?)?;
            let mut row = serde_json::Map::new();
            row.insert("world".into(), json!(name));
            row.insert("direct_m".into(), json!((world.goal.x - world.start.x).hypot(world.goal.y - world.start.y)));
            for (k, v) in &ours {
                if k != "hybrid_astar" {
                    let mut v = v.clone();
                    if let Some(o) = v.as_object_mut() {
                        o.remove("path");
                    }
                    row.insert(k.clone(), v);
                }
            }
            rows.push(Value::Object(row));
        }
    }
    // Summary per configuration.
    let mut summary = serde_json::Map::new();
    println!("\n{:24} | {:>6} | {:>10} | {:>9} | {:>9} | {:>9} | {:>9} | {:>22} | checker", "config", "solved", "mean len", "vs dflt", "med ms", "min ms", "smooth ms", "min clearance min/med");
    let dflt: Vec<f64> = rows.iter().map(|r| r["default"]["length_m"].as_f64().unwrap_or(f64::NAN)).collect();
    for c in &configs {
        let lens: Vec<f64> = rows.iter().filter_map(|r| r[c.name]["length_m"].as_f64()).collect();
        let ratio: Vec<f64> = rows.iter().zip(&dflt).filter_map(|(r, d)| r[c.name]["length_m"].as_f64().map(|l| l / d)).collect();
        let mut times: Vec<f64> = rows.iter().filter_map(|r| r[c.name]["time_median_s"].as_f64()).collect();
        let mut mins: Vec<f64> = rows.iter().filter_map(|r| r[c.name]["time_min_s"].as_f64()).collect();
        let mut smooth: Vec<f64> = rows.iter().filter_map(|r| r[c.name]["smooth_median_s"].as_f64()).collect();
        let mut clear: Vec<f64> = rows.iter().filter_map(|r| r[c.name]["min_clearance_m"].as_f64()).collect();
        let bad = rows.iter().filter(|r| r[c.name]["ok"] == json!(true) && r[c.name]["checker"] != json!("ok")).count();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let cmin = clear.iter().copied().fold(f64::INFINITY, f64::min);
        let s = json!({
            "solved": lens.len(),
            "worlds": rows.len(),
            "length_mean_m": mean(&lens),
            "length_over_default_mean": mean(&ratio),
            "time_median_of_medians_s": median(&mut times),
            "time_median_of_mins_s": median(&mut mins),
            "smooth_median_of_medians_s": median(&mut smooth),
            "min_clearance_min_m": cmin,
            "min_clearance_median_m": median(&mut clear),
            "checker_failures": bad,
        });
        println!(
            "{:24} | {:>3}/{:<2} | {:>8.2} m | {:>9.4} | {:>9.2} | {:>9.2} | {:>9.2} | {:>10.3} / {:>9.3} | {} failed",
            c.name,
            lens.len(),
            rows.len(),
            s["length_mean_m"].as_f64().unwrap_or(f64::NAN),
            s["length_over_default_mean"].as_f64().unwrap_or(f64::NAN),
            1e3 * s["time_median_of_medians_s"].as_f64().unwrap_or(f64::NAN),
            1e3 * s["time_median_of_mins_s"].as_f64().unwrap_or(f64::NAN),
            1e3 * s["smooth_median_of_medians_s"].as_f64().unwrap_or(f64::NAN),
            cmin,
            s["min_clearance_median_m"].as_f64().unwrap_or(f64::NAN),
            bad
        );
        summary.insert(c.name.to_string(), s);
    }
    let meta = json!({ "seeds": seeds, "reps": reps, "robot_radius_m": ROBOT.radius_m, "turning_radius_m": ROBOT.min_turning_radius_m });
    std::fs::write(format!("{outdir}/quality.json"), serde_json::to_vec_pretty(&json!({ "meta": meta, "summary": summary, "worlds": rows }))?)?;
    eprintln!("wrote {outdir}/quality.json and {} world files", rows.len());
    Ok(())
}
