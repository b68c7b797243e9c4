//! Grid A* against the Moving AI benchmark: every row of every `.scen` file in the benchmark
//! folder (4560 rows) must come out at the file's optimal length (sqrt(2) diagonals, no
//! corner cutting), and every path must pass the independent [`path_check`], with both
//! searches ([`GridSearch::Plain`] and [`GridSearch::JumpPoint`], the default).
//!
//! Tolerance: 1e-3 cells on every row, and also half a unit of the last
//! printed digit (+1e-6) per row. The MAPF files print 8 decimals; `den312d.map.scen` prints
//! 6 significant digits, so its rows of length >= 100 carry 3 decimals and may be up to
//! 5e-4 off the true optimum: the per-row bound is then 5e-4 (+1e-6), which is still inside
//! the 1e-3 asked for.
//!
//! The folder is `$NOMOPP_MOVINGAI_DIR` if set, else the copy vendored in the repository
//! (`bench/movingai`).
use nomopp_planning::collision::Env;
use nomopp_planning::geom::Pose;
use nomopp_planning::grid::load::{movingai::load_movingai, scen::load_scen};
use nomopp_planning::path_check::{check_path, PathContract};
use nomopp_planning::search::astar::{GridAstar, GridSearch};
use nomopp_planning::search::{Budget, Planner, Problem, RobotModel};
use std::path::Path;
use std::sync::Arc;

mod common;
use common::{benchmark_dir, scenario_files};

/// Half a unit of the last printed digit of `text` (a decimal number).
fn print_precision(text: &str) -> f64 {
    match text.split_once('.') {
        Some((_, frac)) => 0.5 * 10f64.powi(-(frac.len() as i32)),
        None => 0.5,
    }
}

#[test]
fn every_scenario_row_has_the_optimal_length_and_a_valid_path() {
    let dir = benchmark_dir();
    let scens = scenario_files();
    assert_eq!(scens.len(), 9, "expected the 9 scenario files in {}", dir.display());
    let planners = [GridAstar { search: GridSearch::Plain }, GridAstar { search: GridSearch::JumpPoint }];
    let mut rows = 0usize;
    let mut worst = 0.0f64;
    for scen_path in &scens {
        let entries = load_scen(scen_path).unwrap();
        // The printed lengths, to know each row's precision.
        let text = std::fs::read_to_string(scen_path).unwrap();
        let printed: Vec<&str> = text
            .lines()
            .filter(|l| !l.trim().is_empty())
            .skip(1)
            .map(|l| l.split('\t').nth(8).unwrap_or("").trim())
            .collect();
        assert_eq!(printed.len(), entries.len());
        let map_name = Path::new(&entries[0].map).file_name().unwrap().to_owned();
        let grid = load_movingai(&dir.join(&map_name)).unwrap();
        let env = Env::new(Arc::new(grid), false);
        for (e, printed) in entries.iter().zip(printed) {
            assert_eq!((e.map_width, e.map_height), (env.grid().width(), env.grid().height()));
            let (sx, sy) = env.grid().cell_to_world(e.start.0, e.start.1);
            let (gx, gy) = env.grid().cell_to_world(e.goal.0, e.goal.1);
            let problem = Problem {
                start: Pose::new(sx, sy, 0.0),
                goal: Pose::new(gx, gy, 0.0),
                robot: RobotModel { radius_m: 0.0, min_turning_radius_m: 1.0 },
            };
            for planner in &planners {
            let where_ = format!("{}:{} ({:?})", scen_path.display(), e.line, planner.search);
            let sol = planner
                .plan(&problem, &env, &Budget::unlimited())
                .unwrap_or_else(|err| panic!("{where_}: {err}"));
            let cells = sol.length_m / env.grid().resolution();
            let diff = (cells - e.optimal_length).abs();
            worst = worst.max(diff);
            assert!(diff <= 1e-3, "{where_}: length {cells} vs optimal {}", e.optimal_length);
            let tight = print_precision(printed) + 1e-6;
            assert!(diff <= tight, "{where_}: length {cells} vs printed {printed} (tolerance {tight})");
            let contract = PathContract::grid(problem.start, problem.goal, 0.0, 1.0);
            check_path(env.grid(), &sol.path, &contract).unwrap_or_else(|err| panic!("{where_}: {err}"));
            }
            rows += 1;
        }
    }
    assert_eq!(rows, 4560);
    eprintln!("{rows} scenario rows match; largest difference {worst:.2e} cells");
}

#[test]
fn a_fat_robot_detours_on_a_benchmark_map() {
    // room-64-64-8: rooms joined by one-cell doors. A robot of radius 0.45 cells still fits
    // a door (clearance 0.5 at its centre) and its path must keep that clearance all along;
    // a robot of radius 0.6 fits no door, so its room is sealed. (The detour of an
    // inflated robot past a narrow gap to a wide one is the unit test
    // `an_inflated_robot_detours_around_a_narrow_gap` in `search::astar`.)
    let dir = benchmark_dir();
    let grid = load_movingai(&dir.join("room-64-64-8.map")).unwrap();
    let env = Env::new(Arc::new(grid), false);
    let planner = GridAstar::default();
    let fits = |x: usize, y: usize, r: f64| {
        let (px, py) = env.grid().cell_to_world(x, y);
        env.disc_free(px, py, r)
    };
    // The first and last cells (row-major) where a disc of radius 0.6 fits.
    let cells: Vec<(usize, usize)> = (0..64).flat_map(|y| (0..64).map(move |x| (x, y))).collect();
    let s = *cells.iter().find(|c| fits(c.0, c.1, 0.6)).unwrap();
    let t = *cells.iter().rev().find(|c| fits(c.0, c.1, 0.6)).unwrap();
    let (sx, sy) = env.grid().cell_to_world(s.0, s.1);
    let (gx, gy) = env.grid().cell_to_world(t.0, t.1);
    let p = |r: f64| Problem {
        start: Pose::new(sx, sy, 0.0),
        goal: Pose::new(gx, gy, 0.0),
        robot: RobotModel { radius_m: r, min_turning_radius_m: 1.0 },
    };
    let c = |r: f64| PathContract::grid(p(r).start, p(r).goal, r, 1.0);
    let zero = planner.plan(&p(0.0), &env, &Budget::unlimited()).unwrap();
    let cells_only = planner.search_cells(&env, s, t, 0.0, &Budget::unlimited()).unwrap();
    assert!((zero.length_m - cells_only.cost_cells).abs() < 1e-9);
    let mid = planner.plan(&p(0.45), &env, &Budget::unlimited()).unwrap();
    check_path(env.grid(), &mid.path, &c(0.45)).unwrap();
    assert!(mid.length_m >= zero.length_m - 1e-9);
    let e = planner.plan(&p(0.6), &env, &Budget::unlimited()).unwrap_err();
    assert!(matches!(e, nomopp_planning::PlanError::NoPath(_)), "{e}");
}
