//! Hybrid-A* on the generated maze and warehouse worlds (robot radius 0.3 m, turning radius
//! 1 m), with the default heuristic (Dubins and 2-D obstacle distance), the same without the
//! path smoother (the lattice path as searched), and with the paper's Euclidean heuristic.
//!
//! First a table goes to stderr: per world and heuristic, the median planning time over
//! repeated runs, the expansions, the path length and its ratio to grid A*'s length on the
//! same grid for the same disc ([`GridAstar`] through the [`Planner`] trait), plus the mean
//! CPU time of the planning thread per run (the machine is shared with other builds, which
//! inflates wall-clock times; CPU time is counted in scheduler ticks, hence the mean over
//! many runs). Every path is
//! checked against the path contract before anything is timed. Then criterion times each
//! case. Environments (distance fields) are built once, outside the timings; the per-query
//! 2-D obstacle search is inside them. Run with
//! `cargo bench -p nomopp-planning --bench hybrid_astar`.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nomopp_planning::collision::Env;
use nomopp_planning::grid::generate::{self, World};
use nomopp_planning::path_check::{check_path, PathContract};
use nomopp_planning::search::astar::GridAstar;
use nomopp_planning::search::hybrid_astar::{Heuristic, HybridAstar, HybridAstarParams};
use nomopp_planning::search::{Budget, Planner, Problem, RobotModel};
use std::hint::black_box;
use std::sync::Arc;
use std::time::{Duration, Instant};

const ROBOT: RobotModel = RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 };
const RUNS: usize = 21;
const SEEDS: [u64; 3] = [0, 1, 2];

struct Case {
    name: String,
    world: World,
    env: Env,
}

fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    for seed in SEEDS {
        for (kind, world) in [("maze", generate::maze(seed)), ("warehouse", generate::warehouse(seed))] {
            let env = Env::new(Arc::new(world.grid.clone()), false);
            out.push(Case { name: format!("{kind}/{seed}"), world, env });
        }
    }
    out
}

fn planners() -> Vec<(&'static str, HybridAstar)> {
    vec![
        ("dubins+obstacle", HybridAstar::smoothed()),
        ("dubins+obstacle, unsmoothed", HybridAstar::default()),
        (
            "euclidean",
            HybridAstar::new(HybridAstarParams { heuristic: Heuristic::Euclidean, max_expansions: 400_000, ..Default::default() }),
        ),
    ]
}

fn problem(c: &Case) -> Problem {
    Problem { start: c.world.start, goal: c.world.goal, robot: ROBOT }
}

/// CPU time of this thread so far, nanoseconds (Linux `schedstat`; `None` elsewhere). The
/// machine is shared, so the table reports it beside the wall-clock median.
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat").ok()?.split_whitespace().next()?.parse().ok()
}

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn table(cases: &[Case]) {
    eprintln!(
        "{:<13} {:<16} {:>10} {:>9} {:>10} {:>10} {:>10} {:>7} {:>8}",
        "world", "heuristic", "median_ms", "cpu_ms", "expansions", "length_m", "astar_m", "ratio", "direct_m"
    );
    for c in cases {
        let pb = problem(c);
        let astar = GridAstar::default().plan(&pb, &c.env, &Budget::unlimited());
        let astar_len = astar.as_ref().map(|s| s.length_m).unwrap_or(f64::NAN);
        if let Err(e) = &astar {
            eprintln!("{}: grid A* failed: {e}", c.name);
        }
        for (hname, planner) in planners() {
            let sol = match planner.plan(&pb, &c.env, &Budget::with_time_limit(10.0)) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("{:<13} {:<16} failed: {e}", c.name, hname);
                    continue;
                }
            };
            let contract = PathContract::car(pb.start, pb.goal, &ROBOT, c.world.grid.resolution());
            if let Err(e) = check_path(&c.world.grid, &sol.path, &contract) {
                panic!("{} {hname}: path breaks the contract: {e}", c.name);
            }
            let runs = if sol.expansions > 50_000 { 3 } else { RUNS };
            let cpu0 = thread_cpu_ns();
            let times: Vec<Duration> = (0..runs)
                .map(|_| {
                    let t = Instant::now();
                    let s = planner.plan(&pb, &c.env, &Budget::unlimited());
                    let d = t.elapsed();
                    black_box(s).ok();
                    d
                })
                .collect();
            let cpu_ms = match (cpu0, thread_cpu_ns()) {
                (Some(a), Some(b)) => (b - a) as f64 / 1e6 / runs as f64,
                _ => f64::NAN,
            };
            eprintln!(
                "{:<13} {:<16} {:>10.2} {:>9.2} {:>10} {:>10.2} {:>10.2} {:>7.3} {:>8.2}",
                c.name,
                hname,
                median(times).as_secs_f64() * 1e3,
                cpu_ms,
                sol.expansions,
                sol.length_m,
                astar_len,
                sol.length_m / astar_len,
                nomopp_planning::geom::distance(&pb.start, &pb.goal),
            );
        }
    }
}

fn bench(cr: &mut Criterion) {
    let cases = cases();
    table(&cases);
    let mut group = cr.benchmark_group("hybrid_astar");
    group.sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    for c in cases.iter().filter(|c| c.name.ends_with("/0")) {
        let pb = problem(c);
        for (hname, planner) in planners() {
            group.bench_with_input(BenchmarkId::new(hname, &c.name), &pb, |b, pb| {
                b.iter(|| black_box(planner.plan(pb, &c.env, &Budget::unlimited())).ok())
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
