//! The plain A* loop of grid A*: every passable neighbour of an expanded cell is relaxed.
//!
//! Costs are integers in fixed point ([`Fixed`]: a cardinal move `2^shift`, a diagonal
//! `round(sqrt(2) * 2^shift)`), so that sums are exact, `f` values that tie do so exactly,
//! and the octile heuristic in the same units is exactly consistent. A cell's search
//! state is one `u64` ([`Scratch`]): a generation stamp (a new query invalidates every
//! cell in O(1)), its `g` and a closed flag, laid out so that "is `ng` better than what
//! the cell holds, or is the cell from an older query" is one subtraction and one compare. There is no parent pointer: with exact integer `g`
//! a cell's predecessor is any neighbour it can be reached from whose `g` plus the move's
//! cost equals its own ([`Scratch::trace_back`]).
use super::moves::{MoveTable, MOVES};
use super::queue::Queue;
use crate::collision::Env;
use crate::error::PlanError;
use crate::search::Budget;
use std::cell::RefCell;

/// Expansions between two polls of the [`Budget`] (a power of two).
pub const POLL_INTERVAL: u64 = 1024;

/// Largest padded map (cells) whose search array a thread keeps for the next query:
/// 2^21 cells, 16 MiB.
pub const SCRATCH_KEEP_CELLS: usize = 1 << 21;

// A cell's word: the generation in the top GEN_BITS, then g (G_BITS), then one spare bit
// and the closed flag. `word - stamp` is below 2^GEN_SHIFT exactly when the word is of the
// current generation (older ones, 0 included, wrap around to huge values), and then it is
// `g << 2 | flags`.
const G_BITS: u32 = 54;
const GEN_SHIFT: u32 = G_BITS + 2;
const GEN_BITS: u32 = 64 - GEN_SHIFT;
const MAX_GEN: u64 = (1 << GEN_BITS) - 1;
/// `g` of a cell not reached yet.
pub const G_INF: u64 = (1 << G_BITS) - 1;
/// The closed flag of a node word.
pub const CLOSED: u64 = 1;
const FLAGS: u64 = 3;
/// Parent of a source.
pub const NO_PARENT: u32 = u32::MAX;

/// Fixed-point move costs for one map.
#[derive(Debug, Clone, Copy)]
pub struct Fixed {
    /// A cardinal move (one cell).
    pub one: u64,
    /// A diagonal move.
    pub diag: u64,
}

impl Fixed {
    /// Costs for a padded map of `cells` cells: the finest scale (at most `2^32` per cell)
    /// at which any simple path's cost, at most `sqrt(2)` per cell plus the end legs,
    /// stays below [`G_INF`].
    pub fn for_cells(cells: usize) -> Self {
        let bound = (1.5 * cells as f64 + 8.0).log2().ceil() as u32;
        // At least 2^16 per cell (any map that fits in memory leaves far more).
        let shift = (G_BITS - 1).saturating_sub(bound).clamp(16, 32);
        let one = 1u64 << shift;
        Fixed { one, diag: (std::f64::consts::SQRT_2 * one as f64).round() as u64 }
    }

    /// `cells` (a non-negative length in cells) in fixed point, rounded.
    pub fn from_cells(&self, cells: f64) -> u64 {
        (cells * self.one as f64).round() as u64
    }

    /// A fixed-point cost in cells.
    pub fn to_cells(&self, v: u64) -> f64 {
        v as f64 / self.one as f64
    }

    /// The cost of move `k` of [`MOVES`].
    #[inline(always)]
    pub fn cost(&self, k: usize) -> u64 {
        if k < 4 {
            self.one
        } else {
            self.diag
        }
    }

    /// Octile distance between two cells, `dx` and `dy` apart.
    #[inline(always)]
    pub fn octile(&self, dx: u32, dy: u32) -> u64 {
        let (lo, hi) = if dx < dy { (dx as u64, dy as u64) } else { (dy as u64, dx as u64) };
        self.one * (hi - lo) + self.diag * lo
    }
}

/// Per-cell search state over the padded grid, plus one slot for the virtual goal.
#[derive(Debug, Default)]
pub struct Scratch {
    gen: u64,
    nodes: Vec<u64>,
    /// The open list.
    pub queue: Queue,
    /// Parent of each cell, for jump point search only (read only along the found path,
    /// so it needs no reset).
    parents: Vec<u32>,
}

impl Scratch {
    /// Readies the array for `cells` padded cells and a new generation, and the queue for
    /// costs `fx`.
    fn prepare(&mut self, cells: usize, fx: &Fixed) {
        let n = cells + 1;
        if self.nodes.len() != n {
            self.nodes = vec![0; n];
            self.gen = 0;
        }
        if self.gen >= MAX_GEN {
            self.nodes.iter_mut().for_each(|v| *v = 0);
            self.gen = 0;
        }
        self.gen += 1;
        self.queue.clear(fx.one);
    }

    /// The node words, the open list, the parents (sized to the nodes) and the stamp, for
    /// a search loop.
    pub fn parts(&mut self) -> (&mut [u64], &mut Queue, &mut [u32], u64) {
        if self.parents.len() != self.nodes.len() {
            self.parents = vec![NO_PARENT; self.nodes.len()];
        }
        let stamp = self.stamp();
        (&mut self.nodes, &mut self.queue, &mut self.parents, stamp)
    }

    /// The stamp of this generation.
    #[inline(always)]
    fn stamp(&self) -> u64 {
        self.gen << GEN_SHIFT
    }

    /// `g` of node `i` in this generation ([`G_INF`] if not reached).
    #[inline(always)]
    pub fn g(&self, i: usize) -> u64 {
        let t = self.nodes[i].wrapping_sub(self.stamp());
        if t < 1 << GEN_SHIFT {
            t >> 2
        } else {
            G_INF
        }
    }

    /// Index of the virtual goal node.
    #[inline(always)]
    pub fn goal(&self) -> usize {
        self.nodes.len() - 1
    }

    /// Lowers `g` of node `i` to `ng` if that is an improvement; returns whether it was.
    #[inline(always)]
    pub fn lower(&mut self, i: usize, ng: u64) -> bool {
        let stamp = self.stamp();
        lower_word(&mut self.nodes, stamp, i, ng)
    }

    /// The cells from a source to `end` (padded indices), found by stepping to any
    /// neighbour whose `g` plus the move's cost is the current `g` (exact in integers).
    /// Every reached non-source cell has such a neighbour (the closed cell that last
    /// lowered it), and `g` strictly falls, so the walk ends at a source.
    pub fn trace_back(&self, t: &MoveTable, env: &Env, fx: &Fixed, end: usize) -> Vec<usize> {
        let off = t.offsets();
        let mut out = vec![end];
        let (mut n, mut gn) = (end, self.g(end));
        loop {
            let m = t.moves(env, n);
            let mut next = None;
            for (k, &o) in off.iter().enumerate() {
                if m & (1 << k) != 0 {
                    let j = (n as isize + o) as usize;
                    let gj = self.g(j);
                    if gj != G_INF && gj + fx.cost(k) == gn {
                        next = Some((j, gj));
                        break;
                    }
                }
            }
            match next {
                Some((j, gj)) => {
                    out.push(j);
                    (n, gn) = (j, gj);
                }
                None => break,
            }
        }
        out.reverse();
        out
    }
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Runs `f` on this thread's kept scratch readied for `cells` padded cells and costs `fx`,
/// or on a fresh one for big maps (or if the kept one is in use further up the stack).
pub fn with_scratch<R>(cells: usize, fx: &Fixed, f: impl FnOnce(&mut Scratch) -> R) -> R {
    if cells <= SCRATCH_KEEP_CELLS {
        let mut f = Some(f);
        let kept = SCRATCH.with(|s| {
            s.try_borrow_mut().ok().map(|mut s| {
                s.prepare(cells, fx);
                (f.take().expect("first use"))(&mut s)
            })
        });
        if let Some(r) = kept {
            return r;
        }
        let mut s = Scratch::default();
        s.prepare(cells, fx);
        return (f.take().expect("not used yet"))(&mut s);
    }
    let mut s = Scratch::default();
    s.prepare(cells, fx);
    f(&mut s)
}

/// One search's fixed inputs.
pub struct Query<'a> {
    /// The environment.
    pub env: &'a Env,
    /// Its move table.
    pub table: &'a MoveTable,
    /// Fixed-point costs.
    pub fx: Fixed,
    /// Padded cell of the goal.
    pub goal: (u32, u32),
    /// Subtracted from the octile heuristic (when the goal is reached through neighbours).
    pub slack: u64,
    /// On a spent budget, return the cells to the expanded cell nearest the goal (by the
    /// heuristic) as a partial [`Found`] instead of `Timeout`.
    pub best_effort: bool,
}

impl Query<'_> {
    /// The heuristic at padded cell `(x, y)`.
    #[inline(always)]
    pub fn h(&self, x: u32, y: u32) -> u64 {
        self.fx.octile(x.abs_diff(self.goal.0), y.abs_diff(self.goal.1)).saturating_sub(self.slack)
    }

    /// Padded coordinates of padded index `p`.
    #[inline(always)]
    pub fn xy(&self, p: usize) -> (u32, u32) {
        let (p, pw) = (p as u32, self.table.pw() as u32);
        (p % pw, p / pw)
    }
}

/// What a search found: the padded cells from a source to a target, the cost (fixed point,
/// legs included) and the expansions.
#[derive(Debug)]
pub struct Found {
    /// Padded indices, source first.
    pub cells: Vec<usize>,
    /// Total cost, fixed point.
    pub cost: u64,
    /// Nodes expanded.
    pub expansions: u64,
    /// The budget ran out: `cells` end at the expanded cell nearest the goal.
    pub partial: bool,
}

/// Queues the `sources` (padded index, `g`) of a search.
pub fn seed(q: &Query<'_>, s: &mut Scratch, sources: &[(usize, u64)]) {
    for &(p, g0) in sources {
        if s.lower(p, g0) {
            let (x, y) = q.xy(p);
            s.queue.push(g0 + q.h(x, y), g0, p as u32);
        }
    }
}

/// The least and greatest padded index of the targets: a cheap first test of whether an
/// expanded cell is one.
pub fn target_range(targets: &[(usize, u64)]) -> (usize, usize) {
    targets.iter().fold((usize::MAX, 0), |(lo, hi), t| (lo.min(t.0), hi.max(t.0)))
}

/// Called when a cell within the targets' range is expanded: if it is a target, offers the
/// goal its leg.
#[inline(never)]
pub fn reach_goal(s: &mut Scratch, targets: &[(usize, u64)], p: usize, g: u64, goal_from: &mut usize) {
    let Some(leg) = targets.iter().find(|t| t.0 == p).map(|t| t.1) else { return };
    let goal = s.goal();
    if s.lower(goal, g + leg) {
        *goal_from = p;
        s.queue.push(g + leg, g + leg, goal as u32);
    }
}

/// Lowers `g` of `nodes[j]` to `ng` (`< G_INF`) if that is an improvement (or the word is
/// from an older generation); returns whether it was. The word's flags are cleared: a
/// consistent heuristic never improves a closed cell.
#[inline(always)]
pub fn lower_word(nodes: &mut [u64], stamp: u64, j: usize, ng: u64) -> bool {
    let w = nodes[j];
    if (ng << 2 | FLAGS) < w.wrapping_sub(stamp) {
        nodes[j] = stamp | ng << 2;
        true
    } else {
        false
    }
}

/// `g` of a word of the current generation.
#[inline(always)]
pub fn g_of_word(w: u64, stamp: u64) -> u64 {
    w.wrapping_sub(stamp) >> 2
}

/// Plain A* from `sources` (padded index, `g`) to the virtual goal node, reached from each
/// target at its leg cost.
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
    seed(q, s, sources);
    let goal = s.goal();
    let off = *q.table.offsets();
    let (one, diag) = (q.fx.one, q.fx.diag);
    let stamp = s.stamp();
    let (t_lo, t_hi) = target_range(targets);
    let mut goal_from = usize::MAX;
    let mut expansions: u64 = 0;
    let mut nearest = (u64::MAX, usize::MAX);
    loop {
        let Scratch { queue, nodes, .. } = &mut *s;
        let Some(node) = queue.pop() else {
            break;
        };
        let p = node as usize;
        if p == goal {
            let cells = s.trace_back(q.table, q.env, &q.fx, goal_from);
            return Ok(Found { cells, cost: s.g(goal), expansions, partial: false });
        }
        let w = nodes[p];
        if w & CLOSED != 0 {
            continue;
        }
        nodes[p] = w | CLOSED;
        let g = g_of_word(w, stamp);
        expansions += 1;
        if q.best_effort {
            let (x, y) = q.xy(p);
            nearest = nearest.min((q.h(x, y), p));
        }
        if expansions & (POLL_INTERVAL - 1) == 0 && budget.exhausted() {
            if q.best_effort {
                let cells = s.trace_back(q.table, q.env, &q.fx, nearest.1);
                return Ok(Found { cells, cost: s.g(nearest.1), expansions, partial: true });
            }
            return Err(budget.timeout(expansions));
        }
        if p >= t_lo && p <= t_hi {
            reach_goal(s, targets, p, g, &mut goal_from);
        }
        let Scratch { queue, nodes, .. } = &mut *s;
        let m = q.table.moves(q.env, p);
        let (x, y) = q.xy(p);
        // The 8 moves unrolled, each with its constant offset index, cost and direction.
        macro_rules! relax {
            ($k:literal, $cost:expr) => {
                if m & (1 << $k) != 0 {
                    let j = (p as isize + off[$k]) as usize;
                    let ng = g + $cost;
                    if lower_word(nodes, stamp, j, ng) {
                        let (dx, dy, _) = MOVES[$k];
                        let h = q.h(x.wrapping_add(dx as u32), y.wrapping_add(dy as u32));
                        queue.push(ng + h, ng, j as u32);
                    }
                }
            };
        }
        relax!(0, one);
        relax!(1, one);
        relax!(2, one);
        relax!(3, one);
        relax!(4, diag);
        relax!(5, diag);
        relax!(6, diag);
        relax!(7, diag);
    }
    Err(PlanError::NoPath(format!("the goal is not reachable ({expansions} cells explored)")))
}
