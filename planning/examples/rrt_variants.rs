//! How the first-path length of our RRT depends on its variant and parameters, on the
//! case-study worlds (maze and warehouse, seed 1), beside Hybrid-A\*'s length (the
//! "at most 0.75x our RRT" target depends on which RRT that is; this prints the sweep behind
//! the choice documented in `search/rrt.rs` and bench/ompl/README.md).
//!
//! Run (no zenoh, seconds):
//! `cargo run --release -p nomopp-planning --example rrt_variants -- [--seeds N]`
use nomopp_proto::msg::PlannerKind;
use nomopp_planning::grid::generate::{maze, warehouse};
use nomopp_planning::search::rrt::{Extension, Rrt, RrtParams};
use nomopp_planning::search::{planner_for, Budget, Planner, Problem, RobotModel};
use nomopp_planning::Env;
use std::sync::Arc;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let mut seeds = 20u64;
    while let Some(a) = args.next() {
        if a == "--seeds" {
            seeds = args.next().and_then(|s| s.parse().ok()).unwrap_or(seeds);
        }
    }
    let lavalle = RrtParams::default();
    let variants: Vec<(&str, RrtParams)> = vec![
        ("LaValle, OMPL defaults (range 0.2 x extent, goal bias 0.05): `rrt`", lavalle.clone()),
        ("LaValle, Euclidean nearest (k = 1), OMPL defaults", RrtParams { k_nearest: 1, ..lavalle.clone() }),
        ("LaValle, step 4 m, goal bias 0.05", RrtParams { step_m: Some(4.0), ..lavalle.clone() }),
        ("LaValle, step 4 m, goal bias 0.1", RrtParams { step_m: Some(4.0), goal_bias: 0.1, ..lavalle.clone() }),
        ("LaValle, step 8 m, goal bias 0.05", RrtParams { step_m: Some(8.0), ..lavalle.clone() }),
        (
            "cheapest of 8 neighbours, full curve, step 4 m, goal bias 0.1 (cheapest of k)",
            RrtParams { extension: Extension::CheapestOfK, step_m: Some(4.0), goal_bias: 0.1, ..lavalle.clone() },
        ),
    ];
    let robot = RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 };
    let worlds = [("maze", maze(1)), ("warehouse", warehouse(1))];
    println!("{seeds} seeds per variant; length = mean first-path length; ratio = Hybrid-A* length / that mean\n");
    println!("| RRT variant | {} |", worlds.iter().map(|(n, _)| format!("{n}: length m [found], ratio, time ms")).collect::<Vec<_>>().join(" | "));
    println!("| --- |{}", " --- |".repeat(worlds.len()));
    let mut hybrid = Vec::new();
    let envs: Vec<(Env, Problem)> = worlds
        .iter()
        .map(|(_, w)| (Env::new(Arc::new(w.grid.clone()), false), Problem { start: w.start, goal: w.goal, robot: robot.clone() }))
        .collect();
    for (env, problem) in &envs {
        let Ok(ha) = planner_for(PlannerKind::HybridAstar) else { return };
        let len = ha.plan(problem, env, &Budget::with_time_limit(30.0)).map(|s| s.length_m).unwrap_or(f64::NAN);
        hybrid.push(len);
    }
    println!("| Hybrid-A* (deterministic) | {} |", hybrid.iter().map(|l| format!("{l:.2}")).collect::<Vec<_>>().join(" | "));
    for (label, params) in variants {
        let mut cells = Vec::new();
        for ((env, problem), ha) in envs.iter().zip(&hybrid) {
            let (mut total, mut found, mut ms) = (0.0, 0u64, 0.0);
            for seed in 0..seeds {
                let rrt = Rrt { params: RrtParams { seed, ..params.clone() } };
                let t0 = Instant::now();
                if let Ok(sol) = rrt.plan(problem, env, &Budget::with_time_limit(30.0)) {
                    total += sol.length_m;
                    found += 1;
                }
                ms += t0.elapsed().as_secs_f64() * 1e3;
            }
            let mean = total / found.max(1) as f64;
            cells.push(format!("{mean:.2} [{found}/{seeds}], {:.3}, {:.1}", ha / mean, ms / seeds as f64));
        }
        println!("| {label} | {} |", cells.join(" | "));
    }
}
