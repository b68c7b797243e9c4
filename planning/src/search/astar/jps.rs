//! Jump point search (Harabor and Grastien, AAAI 2011; the no-corner-cutting rules of their
//! ICAPS 2014 "Improving Jump Point Search"): A* over the same 8-connected graph, the same
//! costs and the same heuristic as [`super::plain`], optimal like it, that expands only
//! *jump points* and skips the cells in between.
//!
//! Of the many optimal paths of an open grid, it keeps one canonical kind (diagonal moves
//! first, then straight), so from a cell reached moving in direction `d` only some
//! neighbours need a look:
//! - reached straight (say +x, from `b` = the cell behind): straight on; and for each side
//!   `s`, if the side cell is free but the one beside `b` is not (a *forced* neighbour: the
//!   diagonal from `b` that would reach it is corner-cut), the side and the diagonal
//!   forward on that side;
//! - reached diagonally: the diagonal on and its two straight components (with no corner
//!   cutting a diagonal arrival has no forced neighbours: both cells it passed between are
//!   free);
//! - a source: every allowed move.
//!
//! Each such move is then *jumped*: repeated until it is blocked (nothing there), reaches a
//! target, or reaches a cell with a forced neighbour (straight), or a cell from which a
//! straight jump along either component finds a jump point (diagonal). Only that cell is
//! queued, with `g` increased by the steps times the move's cost (exact in the same fixed
//! point as plain A*).
//!
//! The rules need moves to be decided by cell passability alone, which holds for a robot
//! of radius 0 only (with `r > 0` a diagonal between four passable cells may still sweep a
//! wall): [`super::GridAstar`] uses this search for `r = 0` and plain A* otherwise.
//! `tests/movingai.rs` and the unit tests below check it against plain A* and the
//! published optima. Expansions counted are jump points.
use super::moves::MOVES;
use super::plain::{g_of_word, lower_word, reach_goal, target_range, Found, Query, Scratch, CLOSED, NO_PARENT, POLL_INTERVAL};
use crate::error::PlanError;
use crate::search::Budget;

// Move bits (see `MOVES`).
const LEFT: u8 = 1 << 0;
const RIGHT: u8 = 1 << 1;
const DOWN: u8 = 1 << 2;
const UP: u8 = 1 << 3;

/// The move index of direction `(dx, dy)` (each -1, 0 or 1), by `(dy + 1) * 3 + dx + 1`;
/// 8 for `(0, 0)`.
const DIR: [usize; 9] = [4, 2, 5, 0, 8, 1, 6, 3, 7];

/// The two straight components of diagonal move `k` (4..8): `(x part, y part)`.
const COMPONENTS: [(usize, usize); 4] = [(0, 2), (1, 2), (0, 3), (1, 3)];

/// The move index from `(dx, dy)`.
#[inline(always)]
fn dir(dx: i32, dy: i32) -> usize {
    DIR[((dy + 1) * 3 + dx + 1) as usize]
}

/// The side bits of straight move `k` (the moves at right angles to it).
#[inline(always)]
fn sides(k: usize) -> u8 {
    if k < 2 {
        DOWN | UP
    } else {
        LEFT | RIGHT
    }
}

/// Fixed inputs of one jump point search.
struct Jps<'a, 'q> {
    q: &'a Query<'q>,
    off: [isize; 8],
    targets: &'a [(usize, u64)],
    t_lo: usize,
    t_hi: usize,
}

impl Jps<'_, '_> {
    #[inline(always)]
    fn moves(&self, p: usize) -> u8 {
        self.q.table.moves(self.q.env, p)
    }

    #[inline(always)]
    fn is_target(&self, p: usize) -> bool {
        p >= self.t_lo && p <= self.t_hi && self.targets.iter().any(|t| t.0 == p)
    }

    /// Jumps from `p` along straight move `k`: the jump point and the steps to it.
    #[inline(always)]
    fn jump_straight(&self, p: usize, k: usize) -> Option<(usize, u32)> {
        let side = sides(k);
        let (mut c, mut mc, mut steps) = (p, self.moves(p), 0u32);
        loop {
            if mc & (1 << k) == 0 {
                return None;
            }
            let n = (c as isize + self.off[k]) as usize;
            let mn = self.moves(n);
            steps += 1;
            // A side cell free beside `n` but not beside `c`: forced.
            if (mn & !mc) & side != 0 || self.is_target(n) {
                return Some((n, steps));
            }
            (c, mc) = (n, mn);
        }
    }

    /// Jumps from `p` along diagonal move `k`: the jump point and the steps to it.
    #[inline(always)]
    fn jump_diagonal(&self, p: usize, k: usize) -> Option<(usize, u32)> {
        let (kx, ky) = COMPONENTS[k - 4];
        let (mut c, mut steps) = (p, 0u32);
        loop {
            if self.moves(c) & (1 << k) == 0 {
                return None;
            }
            c = (c as isize + self.off[k]) as usize;
            steps += 1;
            if self.is_target(c) || self.jump_straight(c, kx).is_some() || self.jump_straight(c, ky).is_some() {
                return Some((c, steps));
            }
        }
    }

    /// The moves worth jumping from `p`, reached along move `from` (`None` for a source).
    #[inline(always)]
    fn successors(&self, p: usize, from: Option<usize>) -> u8 {
        let m = self.moves(p);
        match from {
            None => m,
            Some(k) if k >= 4 => {
                let (kx, ky) = COMPONENTS[k - 4];
                m & (1 << k | 1 << kx | 1 << ky)
            }
            Some(k) => {
                let behind = (p as isize - self.off[k]) as usize;
                let forced = (m & !self.moves(behind)) & sides(k);
                let mut keep = 1u8 << k | forced;
                for s in [LEFT, RIGHT, DOWN, UP] {
                    if forced & s != 0 {
                        let (dx, dy) = (MOVES[k].0 + MOVES[s.trailing_zeros() as usize].0, MOVES[k].1 + MOVES[s.trailing_zeros() as usize].1);
                        keep |= 1 << dir(dx as i32, dy as i32);
                    }
                }
                m & keep
            }
        }
    }
}

/// Jump point search from `sources` (padded index, `g`) to the virtual goal node, reached
/// from each target at its leg cost. Same contract as [`super::plain::search`].
///
/// # Errors
/// `NoPath` when the open list runs dry, `Timeout` once `budget` is exhausted.
pub fn search(
    q: &Query<'_>,
    s: &mut Scratch,
    sources: &[(usize, u64)],
    targets: &[(usize, u64)],
    budget: &Budget,
) -> Result<Found, PlanError> {
    let (t_lo, t_hi) = target_range(targets);
    let j = Jps { q, off: *q.table.offsets(), targets, t_lo, t_hi };
    let goal = s.goal();
    {
        let (nodes, queue, parents, stamp) = s.parts();
        for &(p, g0) in sources {
            if lower_word(nodes, stamp, p, g0) {
                parents[p] = NO_PARENT;
                let (x, y) = q.xy(p);
                queue.push(g0 + q.h(x, y), g0, p as u32);
            }
        }
    }
    let mut goal_from = usize::MAX;
    let mut expansions: u64 = 0;
    let mut nearest = (u64::MAX, usize::MAX);
    loop {
        let (nodes, queue, parents, stamp) = s.parts();
        let Some(node) = queue.pop() else { break };
        let p = node as usize;
        if p == goal {
            let cost = g_of_word(nodes[goal], stamp);
            return Ok(Found { cells: trace(&j, parents, goal_from), cost, expansions, partial: false });
        }
        let w = nodes[p];
        if w & CLOSED != 0 {
            continue;
        }
        nodes[p] = w | CLOSED;
        let g = g_of_word(w, stamp);
        expansions += 1;
        let (x, y) = q.xy(p);
        if q.best_effort {
            nearest = nearest.min((q.h(x, y), p));
        }
        if expansions & (POLL_INTERVAL - 1) == 0 && budget.exhausted() {
            if q.best_effort {
                let cost = g_of_word(nodes[nearest.1], stamp);
                return Ok(Found { cells: trace(&j, parents, nearest.1), cost, expansions, partial: true });
            }
            return Err(budget.timeout(expansions));
        }
        let from = match parents[p] {
            NO_PARENT => None,
            a => {
                let (ax, ay) = q.xy(a as usize);
                Some(dir((x as i32 - ax as i32).signum(), (y as i32 - ay as i32).signum()))
            }
        };
        let mut succ = j.successors(p, from);
        while succ != 0 {
            let k = succ.trailing_zeros() as usize;
            succ &= succ - 1;
            let found = if k < 4 { j.jump_straight(p, k) } else { j.jump_diagonal(p, k) };
            if let Some((n, steps)) = found {
                let ng = g + steps as u64 * q.fx.cost(k);
                if lower_word(nodes, stamp, n, ng) {
                    parents[n] = node;
                    let (dx, dy, _) = MOVES[k];
                    let (nx, ny) = (x as i64 + dx as i64 * steps as i64, y as i64 + dy as i64 * steps as i64);
                    queue.push(ng + q.h(nx as u32, ny as u32), ng, n as u32);
                }
            }
        }
        if p >= t_lo && p <= t_hi {
            reach_goal(s, targets, p, g, &mut goal_from);
        }
    }
    Err(PlanError::NoPath(format!("the goal is not reachable ({expansions} jump points explored)")))
}

/// The cells from a source to `end`: the jump points by their parents, with the straight
/// runs between them filled in.
fn trace(j: &Jps<'_, '_>, parents: &[u32], end: usize) -> Vec<usize> {
    let mut points = vec![end];
    let mut n = end;
    while parents[n] != NO_PARENT {
        n = parents[n] as usize;
        points.push(n);
    }
    points.reverse();
    let mut cells = vec![points[0]];
    for w in points.windows(2) {
        let ((ax, ay), (bx, by)) = (j.q.xy(w[0]), j.q.xy(w[1]));
        let k = dir((bx as i32 - ax as i32).signum(), (by as i32 - ay as i32).signum());
        let mut c = w[0];
        while c != w[1] {
            c = (c as isize + j.off[k]) as usize;
            cells.push(c);
        }
    }
    cells
}

#[cfg(test)]
mod tests {
    use super::super::{GridAstar, GridSearch};
    use crate::collision::Env;
    use crate::grid::OccupancyGrid;
    use crate::search::Budget;
    use std::sync::Arc;

    /// A reproducible random grid with about `fill` percent blocked cells.
    fn random_env(w: usize, h: usize, fill: u64, seed: u64) -> Env {
        let mut g = OccupancyGrid::free(w, h, 1.0, (0.0, 0.0)).unwrap();
        let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407) | 1;
        for y in 0..h {
            for x in 0..w {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                if state % 100 < fill {
                    g.set(x, y, 100);
                }
            }
        }
        Env::new(Arc::new(g), false)
    }

    #[test]
    fn jump_point_search_matches_plain_astar_on_random_grids() {
        let plain = GridAstar { search: GridSearch::Plain };
        let jps = GridAstar { search: GridSearch::JumpPoint };
        let b = Budget::unlimited();
        let mut compared = 0;
        for seed in 0..40u64 {
            let (w, h) = (20 + (seed % 7) as usize * 5, 15 + (seed % 5) as usize * 6);
            let env = random_env(w, h, 10 + seed % 30, seed);
            let free: Vec<(usize, usize)> =
                (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).filter(|&(x, y)| !env.grid().is_blocked(x, y, false)).collect();
            for i in 0..12 {
                let (s, t) = (free[(i * 7919 + seed as usize) % free.len()], free[(i * 104729 + 3 * seed as usize) % free.len()]);
                let a = plain.search_cells(&env, s, t, 0.0, &b);
                let j = jps.search_cells(&env, s, t, 0.0, &b);
                match (a, j) {
                    (Ok(a), Ok(j)) => {
                        assert!((a.cost_cells - j.cost_cells).abs() < 1e-9, "seed {seed} {s:?}->{t:?}: {} vs {}", a.cost_cells, j.cost_cells);
                        // The cells form a path of that cost with allowed moves.
                        let mut cost = 0.0;
                        for w in j.cells.windows(2) {
                            let (dx, dy) = (w[1].0.abs_diff(w[0].0), w[1].1.abs_diff(w[0].1));
                            assert!(dx <= 1 && dy <= 1 && dx + dy > 0);
                            assert!(!env.grid().is_blocked(w[1].0, w[1].1, false));
                            if dx + dy == 2 {
                                assert!(!env.grid().is_blocked(w[1].0, w[0].1, false) && !env.grid().is_blocked(w[0].0, w[1].1, false), "corner cut");
                                cost += std::f64::consts::SQRT_2;
                            } else {
                                cost += 1.0;
                            }
                        }
                        assert!((cost - j.cost_cells).abs() < 1e-6);
                        assert_eq!((j.cells[0], *j.cells.last().unwrap()), (s, t));
                        compared += 1;
                    }
                    (Err(a), Err(j)) => assert_eq!(std::mem::discriminant(&a), std::mem::discriminant(&j)),
                    (a, j) => panic!("seed {seed} {s:?}->{t:?}: plain {a:?}, jps {j:?}"),
                }
            }
        }
        assert!(compared > 300, "{compared}");
    }
}
