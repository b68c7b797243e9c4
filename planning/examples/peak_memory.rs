//! Peak memory of grid A* on a 2000 x 2000 map: builds the grid (a serpentine of walls, so
//! the search has to sweep most of the map), its [`Env`] (exact distance field), runs one
//! A* corner to corner for a robot of radius 0.3 m at 0.05 m cells, and prints the peak
//! resident set (`VmHWM` from `/proc/self/status`) after each step.
//!
//! `cargo run --release -p nomopp-planning --example peak_memory`
use nomopp_planning::collision::Env;
use nomopp_planning::geom::Pose;
use nomopp_planning::grid::OccupancyGrid;
use nomopp_planning::search::astar::GridAstar;
use nomopp_planning::search::{Budget, Planner, Problem, RobotModel};
use std::sync::Arc;
use std::time::Instant;

/// `VmHWM` and `VmRSS` in MiB, or `None` off Linux.
fn rss_mib() -> Option<(f64, f64)> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kib = |key: &str| -> Option<f64> {
        let line = status.lines().find(|l| l.starts_with(key))?;
        line.split_whitespace().nth(1)?.parse::<f64>().ok()
    };
    Some((kib("VmHWM:")? / 1024.0, kib("VmRSS:")? / 1024.0))
}

fn report(step: &str) {
    match rss_mib() {
        Some((hwm, rss)) => println!("{step:<28} peak RSS (VmHWM) {hwm:8.1} MiB   current {rss:8.1} MiB"),
        None => println!("{step:<28} (no /proc/self/status)"),
    }
}

fn main() {
    const N: usize = 2000;
    const RES: f64 = 0.05;
    report("start");
    let mut grid = OccupancyGrid::free(N, N, RES, (0.0, 0.0)).expect("a valid grid");
    // Horizontal walls 4 cells thick every 100 cells, each open at alternating ends (a
    // 40-cell gap), so the path snakes up the whole map.
    for (k, y0) in (100..N - 50).step_by(100).enumerate() {
        for y in y0..y0 + 4 {
            for x in 0..N {
                let gap = if k % 2 == 0 { x >= N - 40 } else { x < 40 };
                if !gap {
                    grid.set(x, y, 100);
                }
            }
        }
    }
    report("grid built (4 MB of cells)");
    let t = Instant::now();
    let env = Env::new(Arc::new(grid), false);
    println!("distance field: {:.3} s, {:.1} MiB", t.elapsed().as_secs_f64(), env.field().heap_bytes() as f64 / 1048576.0);
    report("env built");
    let problem = Problem {
        start: Pose::new(1.0, 1.0, 0.0),
        goal: Pose::new(N as f64 * RES - 1.0, N as f64 * RES - 1.0, 0.0),
        robot: RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 },
    };
    let t = Instant::now();
    let sol = GridAstar::default().plan(&problem, &env, &Budget::unlimited()).expect("a path exists");
    println!(
        "A*: {:.3} s, {} expansions, {} poses, {:.1} m",
        t.elapsed().as_secs_f64(),
        sol.expansions,
        sol.path.len(),
        sol.length_m
    );
    report("after one A*");
}
