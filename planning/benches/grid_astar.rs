//! Grid A* on every Moving AI scenario (4560 rows over 7 maps): nomopp's [`GridAstar`]
//! against `pathfinding::directed::astar::astar` on the same queries, same costs, same
//! neighbour rules, same process.
//!
//! `pathfinding` needs `Ord` costs, so its search uses u64 fixed point: cardinal `2^20`,
//! diagonal `round(sqrt(2) * 2^20)`, the octile heuristic in the same units (exact and
//! consistent on integer costs), the same 8-connectivity without corner cutting. It runs
//! with two successor functions, both built once per map outside the timings:
//! `pf_moves` reads a precomputed byte of allowed moves per cell (the same rules and the
//! same kind of table nomopp's search reads), `pf_grid` tests a passable mask per
//! neighbour. The reference for the ratios is `pf_moves`, the faster of the two. Their
//! rounding error is below 5e-7 per diagonal, so all lengths must agree to 1e-3 cells with
//! each other and with the file's optimum: the bench asserts it on every row before timing.
//!
//! nomopp figures, each with both searches (`plain_*`: plain A*, [`GridSearch::Plain`];
//! `jps_*`: jump point search, [`GridSearch::JumpPoint`], which `astar` uses for radius 0
//! as here): `*_plan` is the full [`Planner::plan`] (endpoint checks, path of poses through
//! cell centres, densify, headings), `*_cells` is [`GridAstar::search_cells`] (the search
//! and the cell path only, what `pathfinding` returns). Environments (distance
//! field) are built once per map outside the timings; nomopp's per-cell move table is
//! filled by the queries themselves (the check pass before timing fills it).
//!
//! Timing: `NOMOPP_GRID_BENCH_PASSES` passes (default 5); in each pass every row of every
//! map runs every implementation back to back, in an order rotated per row, so that all
//! implementations see the same load (and none gets caches warmed by its own previous
//! query). The table gives, per map, the best pass's mean time
//! per scenario; then over all rows the best and median pass and the range of the
//! per-pass ratios. Criterion then times each map's scenario set per implementation.
//! Run with `cargo bench -p nomopp-planning --bench grid_astar`.
//!
//! `NOMOPP_GRID_BENCH_ONLY=NAME` (one of the names in the table, or `none`) runs just that
//! implementation once over all rows, unchecked, inside `one_pass`: for
//! `valgrind --tool=callgrind --toggle-collect='*one_pass*'`, a load-independent count.
//!
//! The data folder is `$NOMOPP_MOVINGAI_DIR`, else the repository's `bench/movingai`.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nomopp_planning::collision::Env;
use nomopp_planning::geom::Pose;
use nomopp_planning::grid::load::{movingai::load_movingai, scen::load_scen, scen::ScenEntry};
use nomopp_planning::search::astar::{GridAstar, GridSearch};
use nomopp_planning::search::{Budget, Planner, Problem, RobotModel};
use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[path = "../tests/common/mod.rs"]
mod common;
use common::{benchmark_dir, scenario_files};

const ONE: u64 = 1 << 20;

fn diag() -> u64 {
    (std::f64::consts::SQRT_2 * ONE as f64).round() as u64
}

/// The 8 moves `(dx, dy)`: cardinals, then diagonals.
const MOVES: [(i64, i64); 8] = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, -1), (-1, 1), (1, 1)];

/// One map with all its scenario rows (from every .scen file naming it).
struct Case {
    name: String,
    env: Env,
    /// Passable cells, row-major.
    passable: Vec<bool>,
    /// Allowed moves per cell (bit k for `MOVES[k]`), row-major.
    moves: Vec<u8>,
    rows: Vec<ScenEntry>,
}

/// The allowed moves of every cell: a cardinal move needs its target passable, a diagonal
/// one its target and both cardinal cells it passes between (no corner cutting).
fn move_table(w: usize, h: usize, pass: &[bool]) -> Vec<u8> {
    let ok = |x: i64, y: i64| x >= 0 && y >= 0 && x < w as i64 && y < h as i64 && pass[y as usize * w + x as usize];
    let mut out = vec![0u8; w * h];
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            if !ok(x, y) {
                continue;
            }
            let mut m = 0u8;
            for (k, &(dx, dy)) in MOVES.iter().enumerate() {
                if ok(x + dx, y + dy) && (k < 4 || (ok(x + dx, y) && ok(x, y + dy))) {
                    m |= 1 << k;
                }
            }
            out[y as usize * w + x as usize] = m;
        }
    }
    out
}

fn load_cases() -> Vec<Case> {
    let dir = benchmark_dir();
    let scens = scenario_files();
    let mut cases: Vec<Case> = Vec::new();
    for s in scens {
        let rows = load_scen(&s).unwrap();
        let map = Path::new(&rows[0].map).file_name().unwrap().to_string_lossy().into_owned();
        if let Some(c) = cases.iter_mut().find(|c| c.name == map) {
            c.rows.extend(rows);
            continue;
        }
        let grid = load_movingai(&dir.join(&map)).unwrap();
        let (w, h) = (grid.width(), grid.height());
        let passable: Vec<bool> =
            (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).map(|(x, y)| !grid.is_blocked(x, y, false)).collect();
        let moves = move_table(w, h, &passable);
        cases.push(Case { name: map, env: Env::new(Arc::new(grid), false), passable, moves, rows });
    }
    cases
}

fn octile(i: usize, w: usize, goal: (usize, usize)) -> u64 {
    let dx = ((i % w) as i64 - goal.0 as i64).unsigned_abs();
    let dy = ((i / w) as i64 - goal.1 as i64).unsigned_abs();
    let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
    ONE * (hi - lo) + diag() * lo
}

/// `pathfinding`'s A* reading the per-cell move byte; returns the cost in cells.
fn pf_moves(case: &Case, start: (usize, usize), goal: (usize, usize)) -> Option<f64> {
    let w = case.env.grid().width();
    let d = diag();
    let off: [isize; 8] = MOVES.map(|(dx, dy)| dx as isize + dy as isize * w as isize);
    let moves = &case.moves;
    let successors = |&i: &usize| {
        let m = moves[i];
        (0..8).filter(move |k| m & (1 << k) != 0).map(move |k| ((i as isize + off[k]) as usize, if k < 4 { ONE } else { d }))
    };
    let g = goal.1 * w + goal.0;
    pathfinding::directed::astar::astar(&(start.1 * w + start.0), successors, |&i| octile(i, w, goal), |&i| i == g)
        .map(|(_, c)| c as f64 / ONE as f64)
}

/// `pathfinding`'s A* testing a passable mask per neighbour; returns the cost in cells.
fn pf_grid(case: &Case, start: (usize, usize), goal: (usize, usize)) -> Option<f64> {
    let (w, h) = (case.env.grid().width(), case.env.grid().height());
    let pass = &case.passable;
    let d = diag();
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
        for (a, b) in [(0usize, 2usize), (1, 2), (0, 3), (1, 3)] {
            let dx = if a == 0 { -1 } else { 1 };
            let dy = if b == 2 { -1 } else { 1 };
            if card[a] && card[b] && ok(x + dx, y + dy) {
                out[k] = (((y + dy) * w as i64 + x + dx) as usize, d);
                k += 1;
            }
        }
        out.into_iter().take(k)
    };
    let g = goal.1 * w + goal.0;
    pathfinding::directed::astar::astar(&(start.1 * w + start.0), successors, |&i| octile(i, w, goal), |&i| i == g)
        .map(|(_, c)| c as f64 / ONE as f64)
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

/// The implementations timed, by name.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Imp {
    /// nomopp, [`Planner::plan`], with this search.
    Plan(GridSearch),
    /// nomopp, [`GridAstar::search_cells`], with this search.
    Cells(GridSearch),
    PfMoves,
    PfGrid,
}

const IMPS: [Imp; 6] = [
    Imp::Plan(GridSearch::Plain),
    Imp::Cells(GridSearch::Plain),
    Imp::Plan(GridSearch::JumpPoint),
    Imp::Cells(GridSearch::JumpPoint),
    Imp::PfMoves,
    Imp::PfGrid,
];

impl Imp {
    fn name(self) -> &'static str {
        match self {
            Imp::Plan(GridSearch::Plain) => "plain_plan",
            Imp::Cells(GridSearch::Plain) => "plain_cells",
            Imp::Plan(GridSearch::JumpPoint) => "jps_plan",
            Imp::Cells(GridSearch::JumpPoint) => "jps_cells",
            Imp::PfMoves => "pf_moves",
            Imp::PfGrid => "pf_grid",
        }
    }

    /// The length in cells of row `e`.
    fn length(self, case: &Case, e: &ScenEntry) -> f64 {
        let b = Budget::unlimited();
        match self {
            Imp::Plan(search) => {
                GridAstar { search }.plan(&problem(case, e), &case.env, &b).unwrap().length_m / case.env.grid().resolution()
            }
            Imp::Cells(search) => GridAstar { search }.search_cells(&case.env, e.start, e.goal, 0.0, &b).unwrap().cost_cells,
            Imp::PfMoves => pf_moves(case, e.start, e.goal).unwrap(),
            Imp::PfGrid => pf_grid(case, e.start, e.goal).unwrap(),
        }
    }

    /// Runs row `e` of `case` once.
    #[inline(always)]
    fn run_row(self, case: &Case, e: &ScenEntry) {
        let b = Budget::unlimited();
        match self {
            Imp::Plan(search) => drop(black_box(GridAstar { search }.plan(&problem(case, e), &case.env, &b))),
            Imp::Cells(search) => drop(black_box(GridAstar { search }.search_cells(&case.env, e.start, e.goal, 0.0, &b))),
            Imp::PfMoves => drop(black_box(pf_moves(case, e.start, e.goal))),
            Imp::PfGrid => drop(black_box(pf_grid(case, e.start, e.goal))),
        }
    }

    /// Runs every row of `case` once.
    fn run(self, case: &Case) {
        for e in &case.rows {
            self.run_row(case, e);
        }
    }
}

/// One implementation over every row of every map (the unit `NOMOPP_GRID_BENCH_ONLY` runs).
#[inline(never)]
fn one_pass(imp: Imp, cases: &[Case]) {
    for c in cases {
        imp.run(c);
    }
}

fn verify(cases: &[Case]) {
    for c in cases {
        for e in &c.rows {
            for imp in IMPS {
                let len = imp.length(c, e);
                let what = format!("{} line {} ({})", c.name, e.line, imp.name());
                assert!((len - e.optimal_length).abs() < 1e-3, "{what}: {len}, optimal {}", e.optimal_length);
            }
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn table(cases: &[Case], passes: usize) {
    // t[pass][map][imp], seconds for all rows of that map. Each row runs every
    // implementation back to back (order rotated per row), so that a change of load on
    // the machine hits all of them alike.
    let mut t = vec![vec![[0.0f64; IMPS.len()]; cases.len()]; passes];
    for (p, tp) in t.iter_mut().enumerate() {
        for (m, c) in cases.iter().enumerate() {
            for (r, e) in c.rows.iter().enumerate() {
                for i in 0..IMPS.len() {
                    let k = (i + r + p) % IMPS.len();
                    let start = Instant::now();
                    IMPS[k].run_row(c, e);
                    tp[m][k] += start.elapsed().as_secs_f64();
                }
            }
        }
    }
    let rows: usize = cases.iter().map(|c| c.rows.len()).sum();
    let us = |s: f64, n: usize| 1e6 * s / n as f64;
    let reference = IMPS.iter().position(|&i| i == Imp::PfMoves).unwrap_or(0);
    eprintln!();
    eprintln!("grid A* on the Moving AI scenarios: mean us per scenario, best of {passes} passes; ratio to pf_moves");
    eprint!("{:<27} {:>4}", "map", "rows");
    for imp in IMPS {
        eprint!(" {:>11}", imp.name());
    }
    eprint!("   ratios to pf_moves, in the same order");
    eprintln!();
    for (m, c) in cases.iter().enumerate() {
        let best: Vec<f64> = (0..IMPS.len()).map(|k| t.iter().map(|tp| tp[m][k]).fold(f64::INFINITY, f64::min)).collect();
        eprint!("{:<27} {:>4}", c.name, c.rows.len());
        for b in &best {
            eprint!(" {:>11.1}", us(*b, c.rows.len()));
        }
        eprint!("  ");
        for k in (0..IMPS.len()).filter(|&k| k != reference) {
            eprint!(" {:.3}", best[k] / best[reference]);
        }
        eprintln!();
    }
    // Over all rows: per-pass totals.
    let total = |p: usize, k: usize| t[p].iter().map(|tm| tm[k]).sum::<f64>();
    eprintln!("all {rows} rows, per pass (mean us per scenario: best / median; ratio to pf_moves: min / median / max):");
    for (k, imp) in IMPS.iter().enumerate() {
        let tot: Vec<f64> = (0..passes).map(|p| total(p, k)).collect();
        let ratios: Vec<f64> = (0..passes).map(|p| total(p, k) / total(p, reference)).collect();
        let (lo, hi) = ratios.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
        eprintln!(
            "  {:<11} {:>8.1} / {:>8.1} us   {:.3}x / {:.3}x / {:.3}x",
            imp.name(),
            us(tot.iter().copied().fold(f64::INFINITY, f64::min), rows),
            us(median(tot.clone()), rows),
            lo,
            median(ratios),
            hi
        );
    }
    eprintln!("(target: jps_plan / pf_moves <= 0.25; `astar` is jps for radius 0, plain for radius > 0)");
    eprintln!();
}

fn bench(c: &mut Criterion) {
    let cases = load_cases();
    if let Ok(only) = std::env::var("NOMOPP_GRID_BENCH_ONLY") {
        if let Some(&imp) = IMPS.iter().find(|i| i.name() == only) {
            one_pass(imp, &cases);
        } else if only != "none" {
            panic!("NOMOPP_GRID_BENCH_ONLY={only}: not one of {:?} or none", IMPS.map(Imp::name));
        }
        return;
    }
    assert_eq!(cases.iter().map(|c| c.rows.len()).sum::<usize>(), 4560);
    verify(&cases);
    // `cargo bench` passes `--bench`; under `cargo test --benches` only the check runs.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let passes = std::env::var("NOMOPP_GRID_BENCH_PASSES").ok().and_then(|v| v.parse().ok()).unwrap_or(5usize).max(1);
    table(&cases, passes);
    for case in &cases {
        let mut g = c.benchmark_group(format!("grid_astar/{}", case.name));
        g.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
        for imp in [Imp::Plan(GridSearch::Plain), Imp::Plan(GridSearch::JumpPoint), Imp::PfMoves] {
            g.bench_function(BenchmarkId::new(imp.name(), case.rows.len()), |b| b.iter(|| imp.run(case)));
        }
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
