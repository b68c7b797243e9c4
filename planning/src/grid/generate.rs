//! Generated worlds, deterministic from a seed: the paper-sized maze and warehouse maps
//! used by benchmarks, tests and the simulator's built-in scenarios.
//!
//! Both are 50 x 40 m at 0.1 m cells (500 x 400) and come with a start and a goal pose
//! 50-60 m apart, free for a 0.3 m-radius robot and connected for one that turns no tighter
//! than 1 m while driving forward (their headings point along an open passage). They stand
//! in for the paper's case studies (complex maze, direct distance 51.86 m; warehouse pickup,
//! 62.15 m). The same seed always gives the same grid, on every platform (ChaCha8).
use super::OccupancyGrid;
use crate::geom::Pose;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::FRAC_PI_2;

/// A generated map with its documented query.
#[derive(Debug, Clone)]
pub struct World {
    /// The map.
    pub grid: OccupancyGrid,
    /// Start pose of the documented query.
    pub start: Pose,
    /// Goal pose of the documented query.
    pub goal: Pose,
}

/// Cells along x of every generated world.
pub const WIDTH: usize = 500;
/// Cells along y of every generated world.
pub const HEIGHT: usize = 400;
/// Cell edge of every generated world, metres.
pub const RESOLUTION: f64 = 0.1;

const OCCUPIED: i8 = 100;

/// Fills the cell rectangle `[x0, x1) x [y0, y1)` (clipped to the grid) with `v`.
fn fill(g: &mut OccupancyGrid, x0: usize, y0: usize, x1: usize, y1: usize, v: i8) {
    for cy in y0..y1.min(g.height()) {
        for cx in x0..x1.min(g.width()) {
            g.set(cx, cy, v);
        }
    }
}

/// Maze cell pitch in grid cells (3.2 m) and wall thickness (0.4 m): corridors are 2.8 m wide.
const MAZE_PITCH: usize = 32;
const MAZE_WALL: usize = 4;
/// Maze size in maze cells, and where its lower-left corner sits in the grid.
const MAZE_NX: usize = 15;
const MAZE_NY: usize = 12;
const MAZE_OFF_X: usize = 8;
const MAZE_OFF_Y: usize = 6;
/// Share of the walls left standing by the perfect maze that are knocked down afterwards,
/// so that the maze has loops (several routes, like the paper's complex map).
const MAZE_BRAID: f64 = 0.3;

/// Centre of maze cell `(i, j)` in metres.
fn maze_cell_centre(i: usize, j: usize) -> (f64, f64) {
    let half = (MAZE_WALL + (MAZE_PITCH - MAZE_WALL) / 2) as f64;
    (
        (MAZE_OFF_X + i * MAZE_PITCH) as f64 * RESOLUTION + half * RESOLUTION,
        (MAZE_OFF_Y + j * MAZE_PITCH) as f64 * RESOLUTION + half * RESOLUTION,
    )
}

/// A 50 x 40 m maze of 15 x 12 square cells of 3.2 m (corridors 2.8 m wide between 0.4 m
/// walls), everything outside it blocked. A randomised depth-first search carves a perfect
/// maze, then 30% of the remaining inner walls are removed to make loops.
///
/// Query: from the centre of the lower-left maze cell to the centre of the upper-right one
/// (about 57 m apart), the start heading pointing out through one of the start cell's
/// openings and the goal heading pointing in through the goal cell's opening nearest (in
/// maze cells) to the start.
pub fn maze(seed: u64) -> World {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (nx, ny) = (MAZE_NX, MAZE_NY);
    // open_e[i][j]: passage between (i, j) and (i+1, j); open_n: between (i, j) and (i, j+1).
    let mut open_e = vec![vec![false; ny]; nx];
    let mut open_n = vec![vec![false; ny]; nx];
    let mut seen = vec![vec![false; ny]; nx];
    let mut stack = vec![(0usize, 0usize)];
    seen[0][0] = true;
    while let Some(&(i, j)) = stack.last() {
        let mut next = Vec::with_capacity(4);
        if i + 1 < nx && !seen[i + 1][j] {
            next.push((i + 1, j));
        }
        if i > 0 && !seen[i - 1][j] {
            next.push((i - 1, j));
        }
        if j + 1 < ny && !seen[i][j + 1] {
            next.push((i, j + 1));
        }
        if j > 0 && !seen[i][j - 1] {
            next.push((i, j - 1));
        }
        if next.is_empty() {
            stack.pop();
            continue;
        }
        let (a, b) = next[rng.random_range(0..next.len())];
        if a != i {
            open_e[a.min(i)][j] = true;
        } else {
            open_n[i][b.min(j)] = true;
        }
        seen[a][b] = true;
        stack.push((a, b));
    }
    for i in 0..nx {
        for j in 0..ny {
            if i + 1 < nx && !open_e[i][j] && rng.random_bool(MAZE_BRAID) {
                open_e[i][j] = true;
            }
            if j + 1 < ny && !open_n[i][j] && rng.random_bool(MAZE_BRAID) {
                open_n[i][j] = true;
            }
        }
    }
    let mut grid = OccupancyGrid::new(WIDTH, HEIGHT, RESOLUTION, (0.0, 0.0), vec![OCCUPIED; WIDTH * HEIGHT])
        .expect("constant sizes are consistent");
    for i in 0..nx {
        for j in 0..ny {
            let x0 = MAZE_OFF_X + i * MAZE_PITCH + MAZE_WALL;
            let y0 = MAZE_OFF_Y + j * MAZE_PITCH + MAZE_WALL;
            let inner = MAZE_PITCH - MAZE_WALL;
            fill(&mut grid, x0, y0, x0 + inner, y0 + inner, 0);
            if open_e[i][j] {
                fill(&mut grid, x0 + inner, y0, x0 + MAZE_PITCH, y0 + inner, 0);
            }
            if open_n[i][j] {
                fill(&mut grid, x0, y0 + inner, x0 + inner, y0 + MAZE_PITCH, 0);
            }
        }
    }
    let (sx, sy) = maze_cell_centre(0, 0);
    // The start cell has at least one opening (the search left it): east or north.
    let start_theta = if open_e[0][0] { 0.0 } else { FRAC_PI_2 };
    let (gi, gj) = (nx - 1, ny - 1);
    let (gx, gy) = maze_cell_centre(gi, gj);
    // Arrive from the west (heading east) or from the south (heading north), whichever open
    // neighbour is fewer maze cells from the start: the way a shortest route comes in, so the
    // robot does not have to turn round in the goal cell.
    let hops = maze_hops_from_start(&open_e, &open_n);
    let from_west = open_e[gi - 1][gj].then_some(hops[gi - 1][gj]);
    let from_south = open_n[gi][gj - 1].then_some(hops[gi][gj - 1]);
    let goal_theta = match (from_west, from_south) {
        (Some(w), Some(s)) if s < w => FRAC_PI_2,
        (Some(_), _) => 0.0,
        _ => FRAC_PI_2,
    };
    World { grid, start: Pose::new(sx, sy, start_theta), goal: Pose::new(gx, gy, goal_theta) }
}

/// Breadth-first hop counts over the maze's cells from cell (0, 0).
fn maze_hops_from_start(open_e: &[Vec<bool>], open_n: &[Vec<bool>]) -> Vec<Vec<u32>> {
    let (nx, ny) = (open_e.len(), open_e[0].len());
    let mut hops = vec![vec![u32::MAX; ny]; nx];
    let mut queue = std::collections::VecDeque::from([(0usize, 0usize)]);
    hops[0][0] = 0;
    while let Some((i, j)) = queue.pop_front() {
        let d = hops[i][j] + 1;
        let mut visit = |a: usize, b: usize, hops: &mut Vec<Vec<u32>>| {
            if hops[a][b] == u32::MAX {
                hops[a][b] = d;
                queue.push_back((a, b));
            }
        };
        if i + 1 < nx && open_e[i][j] {
            visit(i + 1, j, &mut hops);
        }
        if i > 0 && open_e[i - 1][j] {
            visit(i - 1, j, &mut hops);
        }
        if j + 1 < ny && open_n[i][j] {
            visit(i, j + 1, &mut hops);
        }
        if j > 0 && open_n[i][j - 1] {
            visit(i, j - 1, &mut hops);
        }
    }
    hops
}

/// Warehouse layout, metres: outer wall, rack rows (1 m deep, back to back shelves) in three
/// blocks along x separated by 3 m cross aisles, 2.6 m aisles between rows.
const WALL_M: f64 = 0.3;
const RACK_DEPTH_M: f64 = 1.0;
const AISLE_M: f64 = 2.6;
const RACK_Y0_M: f64 = 5.0;
const RACK_ROWS: usize = 9;
const BLOCKS_M: [(f64, f64); 3] = [(5.0, 17.0), (20.0, 32.0), (35.0, 46.0)];
/// Chance that a rack of a block has a 3 m gap (an extra cross passage) somewhere along it.
const RACK_GAP_P: f64 = 0.3;
const RACK_GAP_M: f64 = 3.0;

fn m_to_cell(m: f64) -> usize {
    (m / RESOLUTION).round() as usize
}

/// A 50 x 40 m warehouse: a 0.3 m outer wall, nine rows of 1 m deep racks from y = 5 m with
/// 2.6 m aisles between them, in three blocks (x 5-17, 20-32, 35-46 m) separated by 3 m cross
/// aisles, a 4.7 m wide dock area on the left, a 3.7 m corridor on the right and a 4.9 m one at
/// the top. The seed splits some racks with a 3 m gap (extra passages); aisles never narrow.
///
/// Query: from the dock at (1.5, 1.5), heading east, to a pickup in the aisle between the
/// last two rack rows of the right block at (43.5, 32.5), heading east, i.e. driven into from
/// the cross aisle on its left (about 52 m apart).
pub fn warehouse(seed: u64) -> World {
    let grid = warehouse_of(&WarehouseLayout::CASE_STUDY, seed);
    let last_aisle_y = RACK_Y0_M + (RACK_ROWS - 1) as f64 * (RACK_DEPTH_M + AISLE_M) - AISLE_M / 2.0;
    World {
        grid,
        start: Pose::new(1.5, 1.5, 0.0),
        goal: Pose::new(43.5, (last_aisle_y * 10.0).round() / 10.0, 0.0),
    }
}

/// The shape of a generated warehouse: its size, rack blocks along x (separated by cross
/// aisles) and rack rows from `rack_y0_m` up, 1 m deep with 2.6 m aisles between them.
#[derive(Debug, Clone, PartialEq)]
pub struct WarehouseLayout {
    /// Width, metres.
    pub width_m: f64,
    /// Height, metres.
    pub height_m: f64,
    /// Rack blocks, `(x0, x1)` metres.
    pub blocks_m: Vec<(f64, f64)>,
    /// Rack rows.
    pub rows: usize,
    /// Where the first row starts, metres.
    pub rack_y0_m: f64,
}

impl WarehouseLayout {
    /// The 50 x 40 m case-study warehouse.
    pub const CASE_STUDY: WarehouseLayout = WarehouseLayout { width_m: 50.0, height_m: 40.0, blocks_m: Vec::new(), rows: RACK_ROWS, rack_y0_m: RACK_Y0_M };

    /// A 100 x 60 m warehouse: a 5 m dock on the left, four blocks of 20 m racks with 3 m
    /// cross aisles between them, a 4.7 m corridor on the right, 13 rows of racks from
    /// y = 5 m and a top corridor above them.
    pub fn large() -> WarehouseLayout {
        WarehouseLayout { width_m: 100.0, height_m: 60.0, blocks_m: vec![(5.0, 25.0), (28.0, 48.0), (51.0, 71.0), (74.0, 95.0)], rows: 13, rack_y0_m: RACK_Y0_M }
    }

    /// The y of the middle of aisle `k` (below row `k`; `k = 0` is the corridor under the
    /// first row), metres.
    pub fn aisle_y(&self, k: usize) -> f64 {
        if k == 0 {
            return self.rack_y0_m / 2.0;
        }
        self.rack_y0_m + k as f64 * (RACK_DEPTH_M + AISLE_M) - AISLE_M / 2.0
    }

    /// The y of the middle of the corridor above the last row, metres.
    pub fn top_corridor_y(&self) -> f64 {
        let top = self.rack_y0_m + self.rows as f64 * (RACK_DEPTH_M + AISLE_M) - AISLE_M;
        0.5 * (top + self.height_m - WALL_M)
    }
}

/// A generated warehouse of `layout` (the case study's blocks when `layout.blocks_m` is
/// empty): outer wall, rack rows, some racks split by a 3 m gap (from the seed).
pub fn warehouse_of(layout: &WarehouseLayout, seed: u64) -> OccupancyGrid {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (w_cells, h_cells) = (m_to_cell(layout.width_m).max(1), m_to_cell(layout.height_m).max(1));
    let mut grid = OccupancyGrid::free(w_cells, h_cells, RESOLUTION, (0.0, 0.0)).expect("positive sizes");
    let w = m_to_cell(WALL_M);
    fill(&mut grid, 0, 0, w_cells, w, OCCUPIED);
    fill(&mut grid, 0, h_cells - w, w_cells, h_cells, OCCUPIED);
    fill(&mut grid, 0, 0, w, h_cells, OCCUPIED);
    fill(&mut grid, w_cells - w, 0, w_cells, h_cells, OCCUPIED);
    let blocks: Vec<(f64, f64)> = if layout.blocks_m.is_empty() { BLOCKS_M.to_vec() } else { layout.blocks_m.clone() };
    for row in 0..layout.rows {
        let y0 = layout.rack_y0_m + row as f64 * (RACK_DEPTH_M + AISLE_M);
        let (cy0, cy1) = (m_to_cell(y0), m_to_cell(y0 + RACK_DEPTH_M));
        for &(x0, x1) in &blocks {
            if rng.random_bool(RACK_GAP_P) {
                // The gap starts at least 2 m in from either end of the block.
                let at = rng.random_range(x0 + 2.0..x1 - 2.0 - RACK_GAP_M);
                fill(&mut grid, m_to_cell(x0), cy0, m_to_cell(at), cy1, OCCUPIED);
                fill(&mut grid, m_to_cell(at + RACK_GAP_M), cy0, m_to_cell(x1), cy1, OCCUPIED);
            } else {
                fill(&mut grid, m_to_cell(x0), cy0, m_to_cell(x1), cy1, OCCUPIED);
            }
        }
    }
    grid
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::Env;
    use crate::geom::distance;
    use std::f64::consts::PI;
    use std::sync::Arc;

    fn check_world(w: &World) {
        assert_eq!((w.grid.width(), w.grid.height()), (WIDTH, HEIGHT));
        let d = distance(&w.start, &w.goal);
        assert!((50.0..=60.0).contains(&d), "start-goal distance {d}");
        let env = Env::new(Arc::new(w.grid.clone()), false);
        assert!(env.disc_free(w.start.x, w.start.y, 0.3), "start blocked");
        assert!(env.disc_free(w.goal.x, w.goal.y, 0.3), "goal blocked");
        // 1.3 m ahead of the start (turning radius + robot radius) is free too.
        let ahead = crate::geom::drive_arc(&w.start, 0.0, 1.3);
        assert!(env.segment_free(w.start.x, w.start.y, ahead.x, ahead.y, 0.3));
        let behind = crate::geom::drive_arc(&Pose::new(w.goal.x, w.goal.y, w.goal.theta + PI), 0.0, 1.3);
        assert!(env.segment_free(w.goal.x, w.goal.y, behind.x, behind.y, 0.3));
    }

    #[test]
    fn worlds_are_deterministic_and_seeds_differ() {
        assert_eq!(maze(7).grid, maze(7).grid);
        assert_ne!(maze(7).grid, maze(8).grid);
        assert_eq!(warehouse(7).grid, warehouse(7).grid);
        assert!((0..10).any(|s| warehouse(s).grid != warehouse(s + 1).grid));
    }

    #[test]
    fn queries_are_free_and_far_apart() {
        for seed in 0..5 {
            check_world(&maze(seed));
            check_world(&warehouse(seed));
        }
    }

    #[test]
    fn maze_corridors_are_wide_enough() {
        // Every free cell of the maze lies in a corridor at least 2.8 m wide: the narrowest
        // gap between walls is MAZE_PITCH - MAZE_WALL cells.
        assert!((MAZE_PITCH - MAZE_WALL) as f64 * RESOLUTION >= 2.5);
        assert!(AISLE_M >= 2.5 && RACK_GAP_M >= 2.5 && BLOCKS_M[1].0 - BLOCKS_M[0].1 >= 2.5);
    }
}
