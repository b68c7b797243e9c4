//! Cost-to-goal estimates for Hybrid-A*: the paper's Euclidean distance (eq. 5), the
//! obstacle-free Dubins distance, and a 2-D Dijkstra distance from the goal over a coarse
//! copy of the grid inflated by the robot's radius, which also tells early whether the start
//! can reach the goal at all.
use crate::collision::Env;
use crate::geom::Pose;
use dubins_paths::f64::{DubinsPath, Intermediate, PosRot};
use dubins_paths::{PathType, SegmentType};

/// Which estimate of the cost to the goal guides the search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Heuristic {
    /// Straight-line distance to the goal (paper eq. 5). Ignores obstacles and heading.
    Euclidean,
    /// `max(Dubins distance at the turning radius, 2-D obstacle distance)`: the first knows
    /// the robot cannot turn on the spot, the second knows the walls.
    #[default]
    DubinsAndObstacle,
}

/// Largest ratio of the 8-connected (octile) distance to the Euclidean one, reached at
/// 22.5 degrees: `cos(pi/8) + (sqrt(2) - 1) * sin(pi/8)`.
const OCTILE_OVER_EUCLID: f64 = 1.082_392_200_292_394;

/// The shortest Dubins path of turning radius `rho` from `from` to `to` (dubins_paths
/// crate), with its rounding artefact removed: the crate wraps each turn angle into
/// [0, 2*pi), so a turn that should be zero but comes out slightly negative (rounding,
/// amplified by a square root: we have seen -5e-8 rad) becomes a full circle, and the
/// crate's "shortest" can then be a loop 2*pi*rho longer than needed. A full circle ends
/// where it starts, so each of the six words is cleaned first (a turn within 1e-6 rad of
/// `2*pi` loses the circle; the end pose moves by at most `1e-6 * rho`) and the shortest
/// cleaned word is returned. `None` if no word exists.
///
/// The crate also refuses a turn-straight-turn word whose straight part is zero when
/// rounding makes its squared length slightly negative (a pose exactly on one arc, or on
/// two tangent arcs, to the goal: every pose of a smoothed path's last curve). Such a
/// word is computed again toward the goal moved `1e-6 * rho` forward along its heading,
/// which gives the straight part that length; the curve then ends within `1e-6 * rho` of
/// the goal, inside the `1e-5 m` the shots snap to it.
pub fn dubins_path(from: &Pose, to: &Pose, rho: f64) -> Option<DubinsPath> {
    let q0 = PosRot::from_floats(from.x, from.y, from.theta);
    let q1 = PosRot::from_floats(to.x, to.y, to.theta);
    let words = Intermediate::new(q0, q1, rho);
    let eps = 1e-6 * rho;
    let nudged = Intermediate::new(q0, PosRot::from_floats(to.x + eps * to.theta.cos(), to.y + eps * to.theta.sin(), to.theta), rho);
    let mut best: Option<(f64, DubinsPath)> = None;
    for path_type in PathType::ALL {
        let word = words.word(path_type).or_else(|e| match path_type {
            PathType::LSL | PathType::RSR | PathType::LSR | PathType::RSL => nudged.word(path_type),
            _ => Err(e),
        });
        let Ok(mut param) = word else { continue };
        for (p, ty) in param.iter_mut().zip(path_type.to_segment_types()) {
            if ty != SegmentType::S && *p > std::f64::consts::TAU - 1e-6 {
                *p = (*p - std::f64::consts::TAU).max(0.0);
            }
        }
        let sum: f64 = param.iter().sum();
        if best.as_ref().is_none_or(|(b, _)| sum < *b) {
            best = Some((sum, DubinsPath { qi: q0, rho, param, path_type }));
        }
    }
    best.map(|(_, p)| p)
}

/// Length of the shortest forward path of turning radius `rho` from `from` to `to`,
/// ignoring obstacles; the Euclidean distance if the Dubins solver finds none.
pub fn dubins_distance(from: &Pose, to: &Pose, rho: f64) -> f64 {
    match dubins_path(from, to, rho) {
        Some(p) => p.length(),
        None => crate::geom::distance(from, to),
    }
}

/// Distance from the goal through cells the robot's disc can occupy, on a grid coarsened by
/// `factor`, computed once per query by Dijkstra from the goal (8-connected, integer costs,
/// bucket queue).
///
/// A fine cell counts as passable when its distance-field value is at least
/// `radius - (1/sqrt(2) - 1/2) * resolution`: that is the smallest value a cell can have and
/// still hold a disc centre the collision check accepts (the field is measured between cell
/// centres, the check against cell squares), so every reachable pose lies in a passable
/// cell. A coarse cell is passable when any of its fine cells is. The coarse grid therefore
/// over-approximates the free space, and its distances, divided by the worst octile/Euclid
/// ratio and reduced by a coarse cell diagonal, stay below the true shortest drivable length.
/// The same over-approximation makes "start unreachable here" a proof that no path exists.
#[derive(Debug, Clone)]
pub struct ObstacleHeuristic {
    factor: usize,
    width: usize,
    height: usize,
    cell_m: f64,
    origin: (f64, f64),
    /// Octile distance (5/7 costs) from the goal's coarse cell, metres; infinite where
    /// unreachable.
    dist_m: Vec<f32>,
    /// Cells settled by the Dijkstra (for reporting).
    settled: usize,
}

/// Integer step costs of the 2-D search: 5 per cell straight, 7 diagonally (7/5 = 1.4 is
/// just below sqrt(2), so distances stay below the exact octile ones). Small integers let a
/// bucket queue (Dial's algorithm) replace the binary heap: O(cells).
const STRAIGHT: u32 = 5;
const DIAGONAL: u32 = 7;

/// Dijkstra from `source` over the 8-connected `passable` cells of a `w x h` grid with the
/// costs above, as Dial's algorithm (a ring of `DIAGONAL + 1` buckets). Returns the
/// distances (`u32::MAX` where unreachable) and the number of cells settled.
fn dial(passable: &[bool], w: usize, h: usize, source: usize) -> (Vec<u32>, usize) {
    const RING: usize = DIAGONAL as usize + 1;
    let mut dist = vec![u32::MAX; w * h];
    let mut buckets: [Vec<u32>; RING] = Default::default();
    dist[source] = 0;
    buckets[0].push(source as u32);
    let mut pending = 1usize;
    let mut settled = 0usize;
    let mut d: u32 = 0;
    let mut current = Vec::new();
    while pending > 0 {
        std::mem::swap(&mut current, &mut buckets[d as usize % RING]);
        pending -= current.len();
        for &i in &current {
            let i = i as usize;
            if dist[i] != d {
                continue;
            }
            settled += 1;
            let (x, y) = (i % w, i / w);
            let (x0, x1) = (x.saturating_sub(1), (x + 1).min(w - 1));
            let (y0, y1) = (y.saturating_sub(1), (y + 1).min(h - 1));
            for ny in y0..=y1 {
                for nx in x0..=x1 {
                    let j = ny * w + nx;
                    if j == i || !passable[j] {
                        continue;
                    }
                    let nd = d + if nx != x && ny != y { DIAGONAL } else { STRAIGHT };
                    if nd < dist[j] {
                        dist[j] = nd;
                        buckets[nd as usize % RING].push(j as u32);
                        pending += 1;
                    }
                }
            }
        }
        current.clear();
        d += 1;
    }
    (dist, settled)
}

impl ObstacleHeuristic {
    /// Runs the 2-D Dijkstra from `goal` over `env`'s grid coarsened by `factor` (>= 1), for a
    /// disc of `radius` metres.
    pub fn new(env: &Env, goal: &Pose, radius: f64, factor: usize) -> Self {
        let factor = factor.max(1);
        let field = env.field();
        let res = env.grid().resolution();
        let (fw, fh) = (field.width(), field.height());
        let (w, h) = (fw.div_ceil(factor), fh.div_ceil(factor));
        let threshold = radius - (std::f64::consts::FRAC_1_SQRT_2 - 0.5) * res - 1e-6;
        let mut passable = vec![false; w * h];
        for cy in 0..fh {
            let row = (cy / factor) * w;
            for cx in 0..fw {
                if field.at_cell(cx, cy) >= threshold && field.at_cell(cx, cy) > 0.0 {
                    passable[row + cx / factor] = true;
                }
            }
        }
        let cell_m = res * factor as f64;
        let origin = env.grid().origin();
        let goal_cell = env
            .grid()
            .world_to_cell(goal.x, goal.y)
            .map(|(cx, cy)| (cx / factor, cy / factor));
        let (dist, settled) = match goal_cell {
            Some((gx, gy)) if passable[gy * w + gx] => dial(&passable, w, h, gy * w + gx),
            _ => (vec![u32::MAX; w * h], 0),
        };
        let unit = cell_m / STRAIGHT as f64;
        let dist_m = dist.iter().map(|&d| if d == u32::MAX { f32::INFINITY } else { (d as f64 * unit) as f32 }).collect();
        ObstacleHeuristic { factor, width: w, height: h, cell_m, origin, dist_m, settled }
    }

    fn coarse_index(&self, x: f64, y: f64) -> Option<usize> {
        let cx = ((x - self.origin.0) / self.cell_m).floor();
        let cy = ((y - self.origin.1) / self.cell_m).floor();
        if cx < 0.0 || cy < 0.0 || cx >= self.width as f64 || cy >= self.height as f64 {
            return None;
        }
        Some(cy as usize * self.width + cx as usize)
    }

    /// The raw octile distance (metres) from the goal's coarse cell to the coarse cell of
    /// `(x, y)`; `None` when that cell is unreachable or outside the map.
    pub fn raw_distance(&self, x: f64, y: f64) -> Option<f64> {
        let d = self.dist_m[self.coarse_index(x, y)?];
        d.is_finite().then_some(d as f64)
    }

    /// A lower bound on the drivable length from `(x, y)` to the goal: the raw distance
    /// divided by the worst octile/Euclid ratio and reduced by a coarse cell
    /// diagonal (the goal and the point may each sit anywhere in their coarse cells); `None`
    /// when no path can exist from there.
    pub fn lower_bound(&self, x: f64, y: f64) -> Option<f64> {
        let d = self.raw_distance(x, y)?;
        Some((d / OCTILE_OVER_EUCLID - std::f64::consts::SQRT_2 * self.cell_m).max(0.0))
    }

    /// Whether `(x, y)` can possibly reach the goal.
    pub fn reachable(&self, x: f64, y: f64) -> bool {
        self.raw_distance(x, y).is_some()
    }

    /// The coarsening factor.
    pub fn factor(&self) -> usize {
        self.factor
    }

    /// Coarse cells settled by the Dijkstra.
    pub fn settled(&self) -> usize {
        self.settled
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::OccupancyGrid;
    use std::sync::Arc;

    fn walled(w: usize, h: usize, wall_x: usize, gap: Option<(usize, usize)>) -> Env {
        let mut g = OccupancyGrid::free(w, h, 0.1, (0.0, 0.0)).unwrap();
        for cy in 0..h {
            let in_gap = gap.is_some_and(|(a, b)| cy >= a && cy < b);
            if !in_gap {
                g.set(wall_x, cy, 100);
                g.set(wall_x + 1, cy, 100);
            }
        }
        Env::new(Arc::new(g), false)
    }

    #[test]
    fn a_wall_cuts_the_goal_off_and_a_gap_reconnects_it() {
        let goal = Pose::new(4.5, 2.0, 0.0);
        let env = walled(60, 40, 30, None);
        for factor in [1, 2, 3] {
            let h = ObstacleHeuristic::new(&env, &goal, 0.3, factor);
            assert!(!h.reachable(1.0, 2.0), "factor {factor}");
            assert!(h.reachable(4.0, 1.0));
        }
        let env = walled(60, 40, 30, Some((10, 20)));
        let h = ObstacleHeuristic::new(&env, &goal, 0.3, 2);
        assert!(h.reachable(1.0, 2.0));
        // A gap of 1 m lets a 0.3 m disc through but not a 0.6 m one.
        assert!(!ObstacleHeuristic::new(&env, &goal, 0.6, 1).reachable(1.0, 2.0));
    }

    #[test]
    fn the_bound_stays_below_the_euclidean_distance_in_free_space() {
        let g = OccupancyGrid::free(200, 150, 0.1, (0.0, 0.0)).unwrap();
        let env = Env::new(Arc::new(g), false);
        let goal = Pose::new(17.3, 12.1, 0.0);
        for factor in [1, 2, 3] {
            let h = ObstacleHeuristic::new(&env, &goal, 0.3, factor);
            for i in 0..40 {
                for j in 0..30 {
                    let (x, y) = (0.45 + i as f64 * 0.47, 0.4 + j as f64 * 0.46);
                    let lb = h.lower_bound(x, y).unwrap();
                    let e = (x - goal.x).hypot(y - goal.y);
                    assert!(lb <= e + 1e-9, "({x},{y}) {lb} > {e}");
                    assert!(lb >= e - 2.0, "bound too weak: {lb} vs {e}");
                }
            }
        }
    }

    #[test]
    fn dial_gives_octile_distances_in_free_space() {
        let g = OccupancyGrid::free(50, 50, 0.1, (0.0, 0.0)).unwrap();
        let env = Env::new(Arc::new(g), false);
        let h = ObstacleHeuristic::new(&env, &Pose::new(2.05, 2.05, 0.0), 0.0, 1);
        // 10 cells east: 1 m; 10 cells diagonal: 10 * 1.4 cells; (12, 5) away: 7 diag + 5 straight.
        assert!((h.raw_distance(3.05, 2.05).unwrap() - 1.0).abs() < 1e-6);
        assert!((h.raw_distance(3.05, 3.05).unwrap() - 1.4).abs() < 1e-6);
        assert!((h.raw_distance(0.85, 1.55).unwrap() - (0.5 * 1.4 + 0.7)).abs() < 1e-6);
        assert_eq!(h.settled(), 50 * 50);
    }

    #[test]
    fn poses_on_one_arc_or_two_tangent_arcs_to_the_goal_get_that_length() {
        // A pose on the last arc of a smoothed path: the crate refuses RSR (squared straight
        // length -1e-16).
        let a = Pose::new(46.40221463061622, 36.66651583754022, 1.5042313430455536);
        let goal = crate::geom::drive_arc(&a, -1.0, 1.5042313430455536);
        assert!((dubins_distance(&a, &goal, 1.0) - 1.5042313430455536).abs() < 1e-5);
        let mut rng_like = 0.37f64;
        for _ in 0..500 {
            rng_like = (rng_like * 9301.0 + 0.4929).fract();
            let (t1, t2) = (0.05 + 2.5 * rng_like, 0.05 + 2.5 * (1.0 - rng_like));
            let start = Pose::new(3.0 * rng_like, -2.0 * rng_like, 6.0 * rng_like - 3.0);
            for (k1, k2) in [(1.0, -1.0), (-1.0, 1.0), (1.0, 1.0), (-1.0, -1.0)] {
                let mid = crate::geom::drive_arc(&start, k1, t1);
                let end = crate::geom::drive_arc(&mid, k2, t2);
                // Two tangent arcs, no straight: never longer than that.
                let d = dubins_distance(&start, &end, 1.0);
                assert!(d <= t1 + t2 + 1e-5, "{d} > {} for {start:?} -> {end:?}", t1 + t2);
                assert!(dubins_distance(&mid, &end, 1.0) <= t2 + 1e-5);
            }
        }
    }

    #[test]
    fn a_single_exact_arc_is_not_turned_into_a_loop() {
        // The end of one right arc of radius 1: the crate's RSR has a zero straight and a
        // zero last turn, which rounding can wrap to a full circle.
        let a = Pose::new(46.51981060431213, 37.07462261610528, 1.0762610977231688);
        let b = crate::geom::drive_arc(&a, -1.0, 1.0762610977231688);
        let d = dubins_distance(&a, &b, 1.0);
        assert!((d - 1.0762610977231688).abs() < 1e-6, "{d}");
        // The same from the maze's goal: here the crate's own pick is an RLR with a loop.
        let d = dubins_distance(&a, &Pose::new(47.4, 37.6, 0.0), 1.0);
        assert!(d < 1.1, "{d}");
    }

    #[test]
    fn dubins_distance_knows_the_robot_cannot_turn_on_the_spot() {
        let a = Pose::new(0.0, 0.0, 0.0);
        assert!((dubins_distance(&a, &Pose::new(5.0, 0.0, 0.0), 1.0) - 5.0).abs() < 1e-9);
        // Facing away from a goal 1 m behind: at least a half turn.
        let d = dubins_distance(&a, &Pose::new(-1.0, 0.0, std::f64::consts::PI), 1.0);
        assert!(d > 3.0, "{d}");
    }
}
