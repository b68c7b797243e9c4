//! Grid A* on every Moving AI scenario (4560 rows over 7 maps): nomopp's [`GridAstar`]
//! against `pathfinding::directed::astar::astar` on the same queries, same costs, same
//! process.
//!
//! `pathfinding` needs `Ord` costs, so its search uses u64 fixed point: cardinal `2^20`,
//! diagonal `round(sqrt(2) * 2^20)`, the octile heuristic in the same units (exact and
//! consistent on integer costs), the same 8-connectivity without corner cutting. Its
//! rounding error is below 5e-7 per diagonal, so both lengths must agree to 1e-3 cells with
//! each other and with the file's optimum: the bench asserts it on every row before timing.
//!
//! Two nomopp figures: `plan` is the full [`Planner::plan`] (endpoint checks, path of poses
//! through cell centres, densify, headings), `cells` is [`GridAstar::search_cells`] (the
//! search and the cell path only, what `pathfinding` returns). Environments (distance field)
//! and pathfinding's passable mask are built once per map, outside the timings.
//!
//! A table of mean time per scenario goes to stderr first, then criterion times each map's
//! whole scenario set per implementation. Run with
//! `cargo bench -p planner-service --no-default-features --bench grid_astar`.
//! The data folder is `$NOMOPP_MOVINGAI_DIR`, else the repository's `bench/movingai`, else
//! `shared/benchmarks/movingai` beside the repository.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use planner_service::collision::Env;
use planner_service::geom::Pose;
use planner_service::grid::load::{movingai::load_movingai, scen::load_scen, scen::ScenEntry};
use planner_service::search::astar::GridAstar;
use planner_service::search::{Budget, Planner, Problem, RobotModel};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

const ONE: u64 = 1 << 20;

fn diag() -> u64 {
    (std::f64::consts::SQRT_2 * ONE as f64).round() as u64
}

#[path = "../tests/common/mod.rs"]
mod common;
use common::benchmark_dir;

/// One map with all its scenario rows (from every .scen file naming it).
struct Case {
    name: String,
    env: Env,
    passable: Vec<bool>,
    rows: Vec<ScenEntry>,
}

fn load_cases() -> Vec<Case> {
    let dir = benchmark_dir();
    let mut scens: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("benchmark folder {}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "scen"))
        .collect();
    scens.sort();
    let mut cases: Vec<Case> = Vec::new();
    for s in scens {
        let rows = load_scen(&s).unwrap();
        let map = Path::new(&rows[0].map).file_name().unwrap().to_string_lossy().into_owned();
        if let Some(c) = cases.iter_mut().find(|c| c.name == map) {
            c.rows.extend(rows);
            continue;
        }
        let grid = load_movingai(&dir.join(&map)).unwrap();
        let passable = (0..grid.height())
            .flat_map(|y| (0..grid.width()).map(move |x| (x, y)))
            .map(|(x, y)| !grid.is_blocked(x, y, false))
            .collect();
        cases.push(Case { name: map, env: Env::new(Arc::new(grid), false), passable, rows });
    }
    cases
}

/// `pathfinding`'s A* with fixed-point costs; returns the cost in cells.
fn pathfinding_astar(case: &Case, start: (usize, usize), goal: (usize, usize)) -> Option<f64> {
    let (w, h) = (case.env.grid().width(), case.env.grid().height());
    let pass = &case.passable;
    let d = diag();
    let s = start.1 * w + start.0;
    let g = goal.1 * w + goal.0;
    let (gx, gy) = (goal.0 as i64, goal.1 as i64);
    let successors = |&i: &usize| {
        let (x, y) = ((i % w) as i64, (i / w) as i64);
        let ok = |x: i64, y: i64| x >= 0 && y >= 0 && x < w as i64 && y < h as i64 && pass[y as usize * w + x as usize];
        let mut out = [(0usize, 0u64); 8];
        let mut k = 0;
        let card = [ok(x - 1, y), ok(x + 1, y), ok(x, y - 1), ok(x, y + 1)];
        for (c, (dx, dy)) in card.iter().zip([(-1i64, 0i64), (1, 0), (0, -1), (0, 1)]) {
            if *c {
                out[k] = (((y + dy) * w as i64 + x + dx) as usize, ONE);
                k += 1;
            }
        }
        for (a, b) in [(0usize, 2usize), (0, 3), (1, 2), (1, 3)] {
            let dx = if a == 0 { -1 } else { 1 };
            let dy = if b == 2 { -1 } else { 1 };
            if card[a] && card[b] && ok(x + dx, y + dy) {
                out[k] = (((y + dy) * w as i64 + x + dx) as usize, d);
                k += 1;
            }
        }
        out.into_iter().take(k)
    };
    let heuristic = |&i: &usize| {
        let dx = ((i % w) as i64 - gx).unsigned_abs();
        let dy = ((i / w) as i64 - gy).unsigned_abs();
        let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
        ONE * (hi - lo) + d * lo
    };
    pathfinding::directed::astar::astar(&s, successors, heuristic, |&i| i == g).map(|(_, c)| c as f64 / ONE as f64)
}

fn problem(case: &Case, e: &ScenEntry) -> Problem {
    let g = case.env.grid();
    let (sx, sy) = g.cell_to_world(e.start.0, e.start.1);
    let (gx, gy) = g.cell_to_world(e.goal.0, e.goal.1);
    Problem {
        start: Pose::new(sx, sy, 0.0),
        goal: Pose::new(gx, gy, 0.0),
        robot: RobotModel { radius_m: 0.0, min_turning_radius_m: 1.0 },
    }
}

fn run_plan(case: &Case) {
    let a = GridAstar::default();
    for e in &case.rows {
        black_box(a.plan(&problem(case, e), &case.env, &Budget::unlimited()).unwrap());
    }
}

fn run_cells(case: &Case) {
    let a = GridAstar::default();
    for e in &case.rows {
        black_box(a.search_cells(&case.env, e.start, e.goal, 0.0, &Budget::unlimited()).unwrap());
    }
}

fn run_pathfinding(case: &Case) {
    for e in &case.rows {
        black_box(pathfinding_astar(case, e.start, e.goal).unwrap());
    }
}

/// Best of `reps` runs of `f`, seconds.
fn best_of(reps: usize, f: impl Fn()) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn verify(cases: &[Case]) {
    let a = GridAstar::default();
    for c in cases {
        for e in &c.rows {
            let ours = a.plan(&problem(c, e), &c.env, &Budget::unlimited()).unwrap().length_m / c.env.grid().resolution();
            let cells = a.search_cells(&c.env, e.start, e.goal, 0.0, &Budget::unlimited()).unwrap().cost_cells;
            let theirs = pathfinding_astar(c, e.start, e.goal).unwrap();
            assert!((ours - theirs).abs() < 1e-3, "{} line {}: ours {ours}, pathfinding {theirs}", c.name, e.line);
            assert!((ours - cells).abs() < 1e-9, "{} line {}: plan {ours}, cells {cells}", c.name, e.line);
            assert!((ours - e.optimal_length).abs() < 1e-3, "{} line {}: ours {ours}, optimal {}", c.name, e.line, e.optimal_length);
        }
    }
}

fn table(cases: &[Case]) {
    let reps = 3;
    eprintln!();
    eprintln!("grid A* on the Moving AI scenarios: mean time per scenario, best of {reps} passes");
    eprintln!(
        "{:<28} {:>6} {:>12} {:>12} {:>14} {:>11} {:>11}",
        "map", "rows", "nomopp plan", "nomopp cells", "pathfinding", "plan/pf", "cells/pf"
    );
    let (mut tp, mut tc, mut tf, mut n) = (0.0, 0.0, 0.0, 0usize);
    for c in cases {
        let k = c.rows.len() as f64;
        let p = best_of(reps, || run_plan(c));
        let s = best_of(reps, || run_cells(c));
        let f = best_of(reps, || run_pathfinding(c));
        eprintln!(
            "{:<28} {:>6} {:>9.1} us {:>9.1} us {:>11.1} us {:>10.3}x {:>10.3}x",
            c.name,
            c.rows.len(),
            1e6 * p / k,
            1e6 * s / k,
            1e6 * f / k,
            p / f,
            s / f
        );
        tp += p;
        tc += s;
        tf += f;
        n += c.rows.len();
    }
    let k = n as f64;
    eprintln!(
        "{:<28} {:>6} {:>9.1} us {:>9.1} us {:>11.1} us {:>10.3}x {:>10.3}x",
        "all",
        n,
        1e6 * tp / k,
        1e6 * tc / k,
        1e6 * tf / k,
        tp / tf,
        tc / tf
    );
    eprintln!("(ratios are total time over all rows; target plan/pf <= 0.25)");
    eprintln!();
}

fn bench(c: &mut Criterion) {
    let cases = load_cases();
    assert_eq!(cases.iter().map(|c| c.rows.len()).sum::<usize>(), 4560);
    verify(&cases);
    // `cargo bench` passes `--bench`; under `cargo test --benches` only the check runs.
    if std::env::args().any(|a| a == "--bench") {
        table(&cases);
    }
    for case in &cases {
        let mut g = c.benchmark_group(format!("grid_astar/{}", case.name));
        g.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
        g.bench_function(BenchmarkId::new("nomopp_plan", case.rows.len()), |b| b.iter(|| run_plan(case)));
        g.bench_function(BenchmarkId::new("nomopp_cells", case.rows.len()), |b| b.iter(|| run_cells(case)));
        g.bench_function(BenchmarkId::new("pathfinding", case.rows.len()), |b| b.iter(|| run_pathfinding(case)));
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
