//! Exact 8-connected grid A*: cardinal moves cost `res`, diagonal moves `sqrt(2)*res`, no
//! corner cutting (a diagonal move needs both cardinal cells it passes between to be
//! passable), octile heuristic. On the Moving AI benchmarks it returns the published optimal
//! lengths (see `tests/movingai.rs`).
//!
//! # Passable cells
//! A cell is passable when the robot's disc centred on the cell's centre is free
//! ([`Env::disc_free`]). Radius 0 is read straight from the distance field (`D > 0`). For
//! `r > 0` the field value `D` (centre to nearest blocked centre) bounds the centre's true
//! clearance within `[D - res/sqrt(2), D - res/2]`, which settles almost every cell in O(1);
//! only cells in that narrow band get the exact [`Env::disc_free`].
//!
//! # Moves
//! A cardinal move between two passable centres is always free: every blocked square is
//! nearest to the segment at one of its ends or straight across from one, so both end discs
//! being free proves the capsule free. With `r = 0` a diagonal move between passable cells
//! whose two cardinal cells are passable stays inside those four free cells. With `r > 0` a
//! diagonal move is proven free when both ends have `D >= r + sqrt(2)*res` (each half of the
//! move lies within `res/sqrt(2)` of its end), and otherwise checked with
//! [`Env::segment_free`]. Each cell's passability and allowed moves are decided once, the
//! first time a search touches it, and kept for later queries on the same grid and radius
//! ([`moves`]).
//!
//! # Ends
//! The path runs from the exact start position to the centre of its cell, through cell
//! centres, to the centre of the goal's cell and on to the exact goal position. If the
//! start's own centre is not passable or not reachable by a free segment, the search starts
//! from whichever of the 8 neighbouring centres are (each with its segment's length);
//! likewise at the goal, through a virtual goal node, with the heuristic lowered by
//! `sqrt(2)*res` so that it stays admissible and consistent. Consecutive poses are at most
//! `2*res` apart ([`geom::densify`] where the end legs are longer), headings point along the
//! travel ([`geom::headings_along_travel`]; the goal's own heading is not kept).
//!
//! # Data structures
//! Integer fixed-point costs, one `u64` of search state per cell (its `g`, a generation
//! stamp and two flags; no parent pointer) over the grid padded by a one-cell blocked
//! frame, so that neighbours need no bounds checks; a circular bucket queue on `f`, exact,
//! with ties broken toward the larger `g` ([`queue`]); stale entries skipped on pop; no hash maps.
//! The array is kept per thread and reused across queries for maps of up to
//! [`SCRATCH_KEEP_CELLS`] cells (the generation stamp makes reuse O(1)); bigger maps get a
//! fresh array that is freed when the query ends. The budget is polled every
//! [`POLL_INTERVAL`] expansions.
//!
//! # Which search
//! [`GridAstar::search`] picks one of two exact searches over the same graph, costs and
//! heuristic. The default, [`GridSearch::JumpPoint`], runs jump point search ([`jps`]) for
//! a robot of radius 0 (moves then depend on cell passability alone, which its pruning
//! needs) and plain A* ([`plain`]) for any larger robot; [`GridSearch::Plain`] runs plain
//! A* always. Both return optimal lengths; `expansions` counts jump points for the first,
//! cells for the second.
mod jps;
mod moves;
mod plain;
mod queue;

pub use moves::CACHE_ENTRIES;
pub use plain::{POLL_INTERVAL, SCRATCH_KEEP_CELLS};

use super::{check_endpoints, Budget, PlanOptions, Planner, Problem, Solution};
use crate::collision::Env;
use crate::error::PlanError;
use crate::geom::{self, Pose};
use moves::{table_for, MoveTable};
use plain::{with_scratch, Fixed, Query, Scratch};

/// Which search runs the queries (both exact A* on the same graph, costs and heuristic).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum GridSearch {
    /// Jump point search ([`jps`]) when the robot's radius is 0, plain A* otherwise (jump
    /// point search needs moves decided by cell passability alone).
    #[default]
    JumpPoint,
    /// Plain A* for every radius: every passable neighbour of an expanded cell is relaxed
    /// ([`plain`]).
    Plain,
}

/// Grid A* parameters: which search (the costs, connectivity and heuristic are fixed).
#[derive(Debug, Clone, Default)]
pub struct GridAstar {
    /// The search; the default is [`GridSearch::JumpPoint`].
    pub search: GridSearch,
}

/// The search to run for `search` and radius `r`.
fn run(
    search: GridSearch,
    r: f64,
    q: &Query<'_>,
    s: &mut Scratch,
    sources: &[(usize, u64)],
    targets: &[(usize, u64)],
    budget: &Budget,
) -> Result<plain::Found, PlanError> {
    if search == GridSearch::JumpPoint && r == 0.0 {
        jps::search(q, s, sources, targets, budget)
    } else {
        plain::search(q, s, sources, targets, budget)
    }
}

/// A path through cell centres, as [`GridAstar::search_cells`] returns it.
#[derive(Debug, Clone, PartialEq)]
pub struct CellPath {
    /// Cells `(cx, cy)` from the start cell to the goal cell.
    pub cells: Vec<(usize, usize)>,
    /// Cost in cells (cardinal 1, diagonal sqrt(2)); times the resolution gives metres.
    pub cost_cells: f64,
    /// Nodes expanded.
    pub expansions: u64,
}

impl GridAstar {
    /// Searches from the centre of `start` to the centre of `goal` (cells `(cx, cy)`) for a
    /// robot of radius `radius_m`: the cell-level search behind [`Planner::plan`], for
    /// benchmarks and callers that want cells.
    ///
    /// # Errors
    /// `OutOfBounds` for a cell outside the map, `StartBlocked` / `GoalBlocked` for a cell
    /// that is not passable, `Invalid` for a radius that is negative or not finite,
    /// `NoPath`, or `Timeout` once `budget` is exhausted.
    pub fn search_cells(
        &self,
        env: &Env,
        start: (usize, usize),
        goal: (usize, usize),
        radius_m: f64,
        budget: &Budget,
    ) -> Result<CellPath, PlanError> {
        let g = env.grid();
        let (w, h) = (g.width(), g.height());
        for (which, c) in [("start", start), ("goal", goal)] {
            if c.0 >= w || c.1 >= h {
                return Err(PlanError::OutOfBounds { which, x: c.0 as f64, y: c.1 as f64 });
            }
        }
        if !(radius_m.is_finite() && radius_m >= 0.0) {
            return Err(PlanError::Invalid(format!("robot radius {radius_m} must be finite and not negative")));
        }
        let table = table_for(env, radius_m);
        let t = &*table;
        let (ps, pg) = (t.pidx(start.0, start.1), t.pidx(goal.0, goal.1));
        if !t.passable(env, ps) {
            return Err(PlanError::StartBlocked { x: start.0 as f64, y: start.1 as f64 });
        }
        if !t.passable(env, pg) {
            return Err(PlanError::GoalBlocked { x: goal.0 as f64, y: goal.1 as f64 });
        }
        let cells = t.pw() * t.ph();
        let q = Query { env, table: t, fx: Fixed::for_cells(cells), goal: ((goal.0 + 1) as u32, (goal.1 + 1) as u32), slack: 0, best_effort: false };
        with_scratch(cells, &q.fx, |s: &mut Scratch| {
            let f = run(self.search, radius_m, &q, s, &[(ps, 0)], &[(pg, 0)], budget)?;
            Ok(CellPath {
                cells: f.cells.iter().map(|&p| t.cell(p)).collect(),
                cost_cells: q.fx.to_cells(f.cost),
                expansions: f.expansions,
            })
        })
    }
}

/// Cells whose centre can be joined to `p` by a free segment: `p`'s own cell if it can,
/// else its passable neighbours that can. Each as (padded index, segment length in cells).
fn end_cells(env: &Env, t: &MoveTable, r: f64, p: Pose) -> Vec<(usize, f64)> {
    let g = env.grid();
    let res = g.resolution();
    let Some((cx, cy)) = g.world_to_cell(p.x, p.y) else { return Vec::new() };
    let reach = |x: usize, y: usize| -> Option<(usize, f64)> {
        let i = t.pidx(x, y);
        if !t.passable(env, i) {
            return None;
        }
        let (px, py) = g.cell_to_world(x, y);
        env.segment_free(p.x, p.y, px, py, r).then(|| (i, (px - p.x).hypot(py - p.y) / res))
    };
    if let Some(own) = reach(cx, cy) {
        return vec![own];
    }
    let mut out = Vec::new();
    for dy in -1i64..=1 {
        for dx in -1i64..=1 {
            let (x, y) = (cx as i64 + dx, cy as i64 + dy);
            if (dx, dy) == (0, 0) || x < 0 || y < 0 || x >= g.width() as i64 || y >= g.height() as i64 {
                continue;
            }
            if let Some(c) = reach(x as usize, y as usize) {
                out.push(c);
            }
        }
    }
    out
}

impl Planner for GridAstar {
    fn name(&self) -> &'static str {
        "astar"
    }

    /// The goal options: the exact goal position meets any tolerance, and grid paths carry
    /// no goal heading, so only `best_effort` changes the search (the path to the expanded
    /// cell nearest the goal when the budget runs out).
    fn plan_with(&self, problem: &Problem, env: &Env, budget: &Budget, options: &PlanOptions) -> Result<Solution, PlanError> {
        check_endpoints(problem, env)?;
        let (start, goal) = (problem.start, problem.goal);
        let r = problem.robot.radius_m;
        let grid = env.grid();
        let res = grid.resolution();
        let max_step = 2.0 * res;
        let finish = |mut path: Vec<Pose>, expansions: u64| -> Solution {
            path.dedup_by(|b, a| a.x == b.x && a.y == b.y);
            let mut path = geom::densify(&path, max_step);
            geom::headings_along_travel(&mut path);
            Solution { length_m: geom::path_length(&path), path, expansions, directions: None, partial: false }
        };
        let (Some(sc), Some(gc)) = (grid.world_to_cell(start.x, start.y), grid.world_to_cell(goal.x, goal.y)) else {
            return Err(PlanError::Invalid("start or goal outside the map".into()));
        };
        // Both in one cell with a free straight line: no search needed.
        if sc == gc && env.segment_free(start.x, start.y, goal.x, goal.y, r) {
            return Ok(finish(vec![start, goal], 0));
        }
        let table = table_for(env, r);
        let t = &*table;
        let seeds = end_cells(env, t, r, start);
        if seeds.is_empty() {
            return Err(PlanError::NoPath("no cell centre next to the start is reachable by a free segment".into()));
        }
        let targets = end_cells(env, t, r, goal);
        if targets.is_empty() {
            return Err(PlanError::NoPath("no cell centre next to the goal is reachable by a free segment".into()));
        }
        let cells = t.pw() * t.ph();
        let fx = Fixed::for_cells(cells);
        let slack = if targets.len() == 1 && targets[0].0 == t.pidx(gc.0, gc.1) { 0 } else { fx.diag };
        let q = Query { env, table: t, fx, goal: ((gc.0 + 1) as u32, (gc.1 + 1) as u32), slack, best_effort: options.best_effort };
        let fixed = |v: &[(usize, f64)]| v.iter().map(|&(p, c)| (p, fx.from_cells(c))).collect::<Vec<_>>();
        let (seeds, targets) = (fixed(&seeds), fixed(&targets));
        let found = with_scratch(cells, &q.fx, |s: &mut Scratch| run(self.search, r, &q, s, &seeds, &targets, budget))?;
        let mut path = Vec::with_capacity(found.cells.len() + 2);
        path.push(start);
        for p in found.cells {
            let (cx, cy) = t.cell(p);
            let (x, y) = grid.cell_to_world(cx, cy);
            path.push(Pose::new(x, y, 0.0));
        }
        if found.partial {
            let mut sol = finish(path, found.expansions);
            sol.partial = true;
            return Ok(sol);
        }
        path.push(goal);
        Ok(finish(path, found.expansions))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::OccupancyGrid;
    use crate::path_check::{check_path, PathContract};
    use crate::search::RobotModel;
    use std::f64::consts::SQRT_2;
    use std::sync::Arc;

    fn env_from(rows: &[&str], res: f64) -> Env {
        let h = rows.len();
        let w = rows[0].len();
        let mut g = OccupancyGrid::free(w, h, res, (0.0, 0.0)).unwrap();
        for (cy, row) in rows.iter().enumerate() {
            for (cx, c) in row.bytes().enumerate() {
                if c == b'#' {
                    g.set(cx, cy, 100);
                }
            }
        }
        Env::new(Arc::new(g), false)
    }

    fn problem(s: (f64, f64), t: (f64, f64), r: f64) -> Problem {
        Problem {
            start: Pose::new(s.0, s.1, 0.0),
            goal: Pose::new(t.0, t.1, 0.0),
            robot: RobotModel { radius_m: r, min_turning_radius_m: 1.0 },
        }
    }

    fn check(env: &Env, p: &Problem, sol: &Solution) {
        let c = PathContract {
            start: p.start,
            goal: p.goal,
            goal_tolerance_m: 1e-9,
            goal_heading_tolerance_rad: None,
            radius_m: p.robot.radius_m,
            max_step_m: 2.0 * env.grid().resolution(),
            max_curvature: None,
            allow_unknown: false,
        };
        check_path(env.grid(), &sol.path, &c).unwrap();
        assert!((geom::path_length(&sol.path) - sol.length_m).abs() < 1e-9);
    }

    #[test]
    fn open_grid_gives_the_octile_distance() {
        let env = env_from(&["......", "......", "......", "......"], 0.5);
        let c = GridAstar::default().search_cells(&env, (0, 0), (5, 2), 0.0, &Budget::unlimited()).unwrap();
        // Fixed point: each diagonal is within 2^-33 cells of sqrt(2).
        assert!((c.cost_cells - (3.0 + 2.0 * SQRT_2)).abs() < 1e-9);
        assert_eq!(c.cells.first(), Some(&(0, 0)));
        assert_eq!(c.cells.last(), Some(&(5, 2)));
    }

    #[test]
    fn corners_are_not_cut() {
        // Going from (0,0) to (1,1) past a wall at (1,0) must take two cardinal steps.
        let env = env_from(&[".#", ".."], 1.0);
        let c = GridAstar::default().search_cells(&env, (0, 0), (1, 1), 0.0, &Budget::unlimited()).unwrap();
        assert!((c.cost_cells - 2.0).abs() < 1e-9, "{}", c.cost_cells);
        let env = env_from(&[".#", "#."], 1.0);
        let e = GridAstar::default().search_cells(&env, (0, 0), (1, 1), 0.0, &Budget::unlimited()).unwrap_err();
        assert!(matches!(e, PlanError::NoPath(_)));
    }

    #[test]
    fn plans_from_exact_start_to_exact_goal() {
        let env = env_from(&["..........", "....#.....", "....#.....", "....#....."], 1.0);
        let p = problem((0.2, 2.7), (9.9, 3.1), 0.0);
        let sol = GridAstar::default().plan(&p, &env, &Budget::unlimited()).unwrap();
        check(&env, &p, &sol);
    }

    #[test]
    fn an_inflated_robot_detours_around_a_narrow_gap() {
        // A wall across the map with a one-cell gap at x=4 and a three-cell gap at x=9..=11.
        let rows = [
            "..............",
            "..............",
            "..............",
            "####.####...##",
            "####.####...##",
            "..............",
            "..............",
            "..............",
        ];
        let env = env_from(&rows, 1.0);
        let p0 = problem((1.5, 1.5), (1.5, 6.5), 0.0);
        let thin = GridAstar::default().plan(&p0, &env, &Budget::unlimited()).unwrap();
        check(&env, &p0, &thin);
        let p1 = problem((1.5, 1.5), (1.5, 6.5), 0.6);
        let fat = GridAstar::default().plan(&p1, &env, &Budget::unlimited()).unwrap();
        check(&env, &p1, &fat);
        // The thin robot squeezes through x=4; the fat one goes round by x >= 9.
        assert!(thin.path.iter().any(|p| p.x > 4.0 && p.x < 5.0 && p.y > 3.0 && p.y < 5.0));
        assert!(fat.path.iter().filter(|p| p.y > 3.0 && p.y < 5.0).all(|p| p.x > 9.0));
        assert!(fat.length_m > thin.length_m + 4.0);
    }

    #[test]
    fn an_off_centre_start_next_to_a_wall_still_plans() {
        // Radius 0.45 at res 1: a centre in a one-cell corridor is free (0.5 clearance); the
        // start sits off centre but free.
        let env = env_from(&["#########", "#.......#", "#########"], 1.0);
        let p = problem((1.52, 1.5), (7.4, 1.5), 0.45);
        let sol = GridAstar::default().plan(&p, &env, &Budget::unlimited()).unwrap();
        check(&env, &p, &sol);
        let p = problem((1.5, 1.5), (7.5, 1.5), 0.55);
        assert!(matches!(GridAstar::default().plan(&p, &env, &Budget::unlimited()), Err(PlanError::StartBlocked { .. })));
    }

    #[test]
    fn same_cell_start_and_goal() {
        let env = env_from(&["...", "...", "..."], 1.0);
        let p = problem((1.2, 1.2), (1.7, 1.4), 0.1);
        let sol = GridAstar::default().plan(&p, &env, &Budget::unlimited()).unwrap();
        assert_eq!(sol.path.len(), 2);
        check(&env, &p, &sol);
    }

    #[test]
    fn errors_are_typed() {
        let env = env_from(&["..#", "..#", "..#"], 1.0);
        let a = GridAstar::default();
        let b = Budget::unlimited();
        assert!(matches!(a.plan(&problem((-1.0, 0.5), (0.5, 0.5), 0.0), &env, &b), Err(PlanError::OutOfBounds { .. })));
        assert!(matches!(a.plan(&problem((2.5, 0.5), (0.5, 0.5), 0.0), &env, &b), Err(PlanError::StartBlocked { .. })));
        assert!(matches!(a.plan(&problem((0.5, 0.5), (2.5, 1.5), 0.0), &env, &b), Err(PlanError::GoalBlocked { .. })));
        let env = env_from(&[".#.", ".#.", ".#."], 1.0);
        assert!(matches!(a.plan(&problem((0.5, 0.5), (2.5, 0.5), 0.0), &env, &b), Err(PlanError::NoPath(_))));
    }

    #[test]
    fn the_budget_is_polled() {
        // A wall with a gap at the far end, and a lattice of pillars (a jump point at
        // every pillar) so that jump point search too needs thousands of expansions.
        let mut g = OccupancyGrid::free(300, 300, 1.0, (0.0, 0.0)).unwrap();
        for y in 0..299 {
            g.set(150, y, 100);
        }
        for y in (1..300).step_by(3) {
            for x in (1..300).step_by(3) {
                g.set(x, y, 100);
            }
        }
        let env = Env::new(Arc::new(g), false);
        let cancel = Arc::new(std::sync::atomic::AtomicBool::new(true));
        let b = Budget::unlimited().with_cancel(cancel);
        for search in [GridSearch::Plain, GridSearch::JumpPoint] {
            let r = GridAstar { search }.plan(&problem((0.5, 0.5), (299.5, 0.5), 0.0), &env, &b);
            let ok = matches!(r, Err(PlanError::Timeout { expansions, .. }) if expansions == POLL_INTERVAL);
            assert!(ok, "{search:?}: {:?}", r.map(|s| s.expansions));
        }
    }
}
