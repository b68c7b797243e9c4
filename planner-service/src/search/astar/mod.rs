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
//! only cells in that narrow band get the exact [`Env::disc_free`]. Each cell is decided at
//! most once per query, when the search first touches it.
//!
//! # Moves
//! A cardinal move between two passable centres is always free: every blocked square is
//! nearest to the segment at one of its ends or straight across from one, so both end discs
//! being free proves the capsule free. With `r = 0` a diagonal move between passable cells
//! whose two cardinal cells are passable stays inside those four free cells. With `r > 0` a
//! diagonal move is proven free when both ends have `D >= r + sqrt(2)*res` (each half of the
//! move lies within `res/sqrt(2)` of its end), and otherwise checked with
//! [`Env::segment_free`].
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
//! One flat array of 16-byte records (`g: f64`, `parent: u32`, a generation-stamped tag
//! holding the per-cell flags) over the grid padded by a one-cell blocked frame, so that
//! neighbours need no bounds checks; a monotone radix heap on `f` (in fixed point, so that
//! equal `f` values tie exactly) with ties broken toward the larger `g`; stale entries
//! skipped on pop; no hash maps. The array is kept per thread and reused across queries
//! for maps of up to [`SCRATCH_KEEP_CELLS`] cells (the generation stamp makes reuse O(1));
//! bigger maps get a fresh array that is freed when the query ends. The budget is polled
//! every [`POLL_INTERVAL`] expansions.
use super::{check_endpoints, Budget, Planner, Problem, Solution};
use crate::collision::Env;
use crate::error::PlanError;
use crate::geom::{self, Pose};
use std::cell::RefCell;
use std::f64::consts::{FRAC_1_SQRT_2, SQRT_2};

/// Expansions between two polls of the [`Budget`] (a power of two).
pub const POLL_INTERVAL: u64 = 1024;

/// Largest padded map (cells) whose search array a thread keeps for the next query:
/// 2^21 cells, 32 MiB.
pub const SCRATCH_KEEP_CELLS: usize = 1 << 21;

/// Grid A* parameters (none yet: the costs, connectivity and heuristic are fixed).
#[derive(Debug, Clone, Default)]
pub struct GridAstar {}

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

const NONE: u32 = u32::MAX;
// Flags in the low bits of a cell's tag; the generation is the rest.
const KNOWN: u32 = 1;
const PASS: u32 = 2;
const CLOSED: u32 = 4;
const TARGET: u32 = 8;
const DEEP: u32 = 16;
const FLAG_BITS: u32 = 5;
const FLAG_MASK: u32 = (1 << FLAG_BITS) - 1;
const MAX_GEN: u32 = (u32::MAX >> FLAG_BITS) - 1;

/// Scale of the queue's fixed-point `f` keys: 2^32 per cell.
const KEY_SCALE: f64 = 4294967296.0;

/// The queue key of `f` (cells): fixed point, so that `f` values equal up to float rounding
/// (`1 + sqrt(2)` and `sqrt(2) + 1` summed in another order) tie exactly and the tie goes to
/// the larger `g`. Without this, the many equal-`f` cells of an octile grid are popped in
/// ulp order and A* sweeps whole open areas.
#[inline(always)]
fn key(f: f64) -> u64 {
    (f * KEY_SCALE + 0.5) as u64
}

/// Search state of one node (a cell of the padded grid, or the virtual goal).
#[derive(Debug, Clone, Copy, Default)]
struct Node {
    g: f64,
    parent: u32,
    /// Generation (high bits) and flags (low [`FLAG_BITS`] bits).
    tag: u32,
}

/// A monotone priority queue (radix heap) on the fixed-point `f` keys. With a consistent
/// heuristic the popped keys never decrease, which is all a radix heap needs; a key pushed
/// below the last popped one (float rounding) is raised to it. Entries whose key equals the
/// last popped key wait in `ties`, a stack: the tie-break toward larger `g`. When a batch of
/// equal keys moves in from a radix bucket its largest `g` goes on top; the only pushes onto
/// the stack during an expansion are children of the node just popped, whose `g` is larger
/// than the popped one's, cardinal (`g + 1`) before diagonal (`g + sqrt(2)`), so they pop
/// first and deepest first. (Below the top of a batch the order is the batch's, not sorted:
/// a full sort cost 14% of the search time and saved under 1% of the expansions on the
/// Moving AI set.)
/// Stale entries (a node already expanded) are skipped by the caller through its `CLOSED`
/// flag.
#[derive(Debug)]
struct Queue {
    last: u64,
    /// Bucket `b` (1..=64) holds keys whose highest bit differing from `last` is `b - 1`.
    buckets: [Vec<(u64, u32)>; 65],
    /// Bit `b` set when bucket `b` is not empty.
    occupied: u64,
    /// `(g bits, node)` of the entries whose key is `last` (bits of a non-negative f64
    /// order like the f64).
    ties: Vec<(u64, u32)>,
}

impl Default for Queue {
    fn default() -> Self {
        Queue { last: 0, buckets: std::array::from_fn(|_| Vec::new()), occupied: 0, ties: Vec::new() }
    }
}

impl Queue {
    fn clear(&mut self) {
        self.last = 0;
        self.buckets.iter_mut().for_each(Vec::clear);
        self.occupied = 0;
        self.ties.clear();
    }

    #[inline(always)]
    fn bucket(&self, key: u64) -> usize {
        (64 - (key ^ self.last).leading_zeros()) as usize
    }

    /// Pushes `node` with key `key` and cost-so-far `g` (`g >= 0`).
    #[inline(always)]
    fn push(&mut self, key: u64, g: f64, node: u32) {
        let key = key.max(self.last);
        if key == self.last {
            self.ties.push((g.to_bits(), node));
        } else {
            let b = self.bucket(key);
            self.buckets[b].push((key, node));
            self.occupied |= 1 << b;
        }
    }

    /// Pops a node of least key (largest `g` among equals); `g_of` gives a node's current
    /// `g` for entries moved into the tie stack.
    #[inline]
    fn pop(&mut self, g_of: impl Fn(u32) -> f64) -> Option<u32> {
        if let Some((_, n)) = self.ties.pop() {
            return Some(n);
        }
        if self.occupied == 0 {
            return None;
        }
        let b = self.occupied.trailing_zeros() as usize;
        let mut items = std::mem::take(&mut self.buckets[b]);
        self.occupied &= !(1 << b);
        self.last = items.iter().map(|e| e.0).min().unwrap_or(self.last);
        for &(k, n) in &items {
            if k == self.last {
                self.ties.push((g_of(n).to_bits(), n));
            } else {
                let nb = self.bucket(k);
                self.buckets[nb].push((k, n));
                self.occupied |= 1 << nb;
            }
        }
        // The batch pops its largest `g` first; that node's children go on top of it.
        if let Some(top) = (0..self.ties.len()).max_by_key(|&i| self.ties[i].0) {
            let last = self.ties.len() - 1;
            self.ties.swap(top, last);
        }
        // Give the emptied vector back to its bucket to keep its capacity (every entry
        // moved to a lower bucket).
        items.clear();
        self.buckets[b] = items;
        self.ties.pop().map(|(_, n)| n)
    }
}

/// Per-node search state over the grid padded by a one-cell blocked frame (so neighbours
/// need no bounds checks), plus one slot for the virtual goal.
#[derive(Debug, Default)]
struct Scratch {
    gen: u32,
    nodes: Vec<Node>,
    queue: Queue,
}

impl Scratch {
    /// Readies the arrays for a padded grid of `pw x ph` and a new generation, with the
    /// frame marked blocked.
    fn prepare(&mut self, pw: usize, ph: usize) {
        let n = pw * ph + 1;
        if self.nodes.len() != n {
            self.nodes = vec![Node::default(); n];
            self.gen = 0;
        }
        if self.gen >= MAX_GEN {
            self.nodes.iter_mut().for_each(|v| v.tag = 0);
            self.gen = 0;
        }
        self.gen += 1;
        self.queue.clear();
        let frame = Node { g: f64::INFINITY, parent: NONE, tag: (self.gen << FLAG_BITS) | KNOWN };
        for x in 0..pw {
            self.nodes[x] = frame;
            self.nodes[(ph - 1) * pw + x] = frame;
        }
        for y in 0..ph {
            self.nodes[y * pw] = frame;
            self.nodes[y * pw + pw - 1] = frame;
        }
    }

    /// Resets a slot the first time this generation touches it; returns its flags.
    #[inline(always)]
    fn touch(&mut self, i: usize) -> u32 {
        let gen = self.gen;
        let n = &mut self.nodes[i];
        if n.tag >> FLAG_BITS == gen {
            return n.tag & FLAG_MASK;
        }
        *n = Node { g: f64::INFINITY, parent: NONE, tag: gen << FLAG_BITS };
        0
    }
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Runs `f` on this thread's kept scratch, or on a fresh one for big maps (or if the kept
/// one is in use further up the stack).
fn with_scratch<R>(pw: usize, ph: usize, f: impl FnOnce(&mut Scratch) -> R) -> R {
    if pw * ph <= SCRATCH_KEEP_CELLS {
        let mut f = Some(f);
        let kept = SCRATCH.with(|s| {
            s.try_borrow_mut().ok().map(|mut s| {
                s.prepare(pw, ph);
                (f.take().expect("first use"))(&mut s)
            })
        });
        if let Some(r) = kept {
            return r;
        }
        let mut s = Scratch::default();
        s.prepare(pw, ph);
        return (f.take().expect("not used yet"))(&mut s);
    }
    let mut s = Scratch::default();
    s.prepare(pw, ph);
    f(&mut s)
}

/// One query's fixed inputs.
struct Query<'a> {
    env: &'a Env,
    w: usize,
    h: usize,
    /// Padded width, `w + 2`.
    pw: usize,
    res: f64,
    r: f64,
    /// Field value at or above which a cell is proven passable.
    pass_sure: f64,
    /// Field value below which a cell is proven blocked.
    block_sure: f64,
    /// Field value at or above which all diagonal moves from the cell are proven free.
    deep: f64,
    goal_cell: (usize, usize),
    /// Subtracted from the octile heuristic when the goal is reached through neighbours.
    h_slack: f64,
}

impl Query<'_> {
    /// Padded index of cell `(x, y)`.
    #[inline(always)]
    fn pidx(&self, x: usize, y: usize) -> usize {
        (y + 1) * self.pw + x + 1
    }

    /// Cell of a padded index.
    #[inline(always)]
    fn cell(&self, p: usize) -> (usize, usize) {
        (p % self.pw - 1, p / self.pw - 1)
    }

    #[inline(always)]
    fn heuristic(&self, x: usize, y: usize) -> f64 {
        let dx = x.abs_diff(self.goal_cell.0) as f64;
        let dy = y.abs_diff(self.goal_cell.1) as f64;
        let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
        let h = hi + (SQRT_2 - 1.0) * lo;
        if self.h_slack > 0.0 {
            (h - self.h_slack).max(0.0)
        } else {
            h
        }
    }

    /// Whether cell `(x, y)` at padded index `p` is passable, deciding it (and whether it is
    /// deep) the first time. Frame cells are known blocked, so `(x, y)` may wrap there.
    #[inline(always)]
    fn passable(&self, s: &mut Scratch, p: usize, x: usize, y: usize) -> bool {
        let t = s.nodes[p].tag;
        if t >> FLAG_BITS == s.gen && t & KNOWN != 0 {
            return t & PASS != 0;
        }
        s.touch(p);
        let d = self.env.field().at_cell(x, y);
        let mut flags = KNOWN;
        if self.r == 0.0 {
            if d > 0.0 {
                flags |= PASS;
            }
        } else {
            let pass = if d >= self.pass_sure {
                true
            } else if d < self.block_sure || d == 0.0 {
                false
            } else {
                let (px, py) = self.env.grid().cell_to_world(x, y);
                self.env.disc_free(px, py, self.r)
            };
            if pass {
                flags |= PASS;
                if d >= self.deep {
                    flags |= DEEP;
                }
            }
        }
        s.nodes[p].tag |= flags;
        flags & PASS != 0
    }

    /// Whether the diagonal move from cell `a` to cell `b` (both passable, padded indices
    /// `pa`, `pb`) sweeps a free capsule.
    #[inline]
    fn diagonal_free(&self, s: &Scratch, pa: usize, pb: usize, a: (usize, usize), b: (usize, usize)) -> bool {
        if self.r == 0.0 {
            return true;
        }
        if s.nodes[pa].tag & DEEP != 0 && s.nodes[pb].tag & DEEP != 0 {
            return true;
        }
        let g = self.env.grid();
        let (ax, ay) = g.cell_to_world(a.0, a.1);
        let (bx, by) = g.cell_to_world(b.0, b.1);
        self.env.segment_free(ax, ay, bx, by, self.r)
    }
}

/// The search proper: multi-source A* from `seeds` (padded index, g in cells) to the
/// virtual goal node, reached from each target cell at its leg cost (cells). Returns the
/// cells from a seed to a target, the total cost in cells (legs included) and the expansions.
fn search(
    q: &Query<'_>,
    s: &mut Scratch,
    seeds: &[(usize, f64)],
    targets: &[(usize, f64)],
    budget: &Budget,
) -> Result<CellPath, PlanError> {
    let pw = q.pw;
    let goal = s.nodes.len() - 1;
    s.touch(goal);
    for &(t, _) in targets {
        s.touch(t);
        s.nodes[t].tag |= TARGET;
    }
    for &(p, g0) in seeds {
        s.touch(p);
        if g0 < s.nodes[p].g {
            s.nodes[p].g = g0;
            s.nodes[p].parent = NONE;
            let (x, y) = q.cell(p);
            s.queue.push(key(g0 + q.heuristic(x, y)), g0, p as u32);
        }
    }
    let mut expansions: u64 = 0;
    loop {
        let nodes = &s.nodes;
        let Some(node) = s.queue.pop(|n| nodes[n as usize].g) else { break };
        let p = node as usize;
        if p == goal {
            let mut cells = Vec::new();
            let mut c = s.nodes[goal].parent;
            while c != NONE {
                cells.push(q.cell(c as usize));
                c = s.nodes[c as usize].parent;
            }
            cells.reverse();
            return Ok(CellPath { cells, cost_cells: s.nodes[goal].g, expansions });
        }
        let fl = s.nodes[p].tag;
        if fl & CLOSED != 0 {
            continue;
        }
        s.nodes[p].tag |= CLOSED;
        let g = s.nodes[p].g;
        expansions += 1;
        if expansions & (POLL_INTERVAL - 1) == 0 && budget.exhausted() {
            return Err(budget.timeout(expansions));
        }
        if fl & TARGET != 0 {
            let leg = targets.iter().find(|t| t.0 == p).map_or(0.0, |t| t.1);
            let ng = g + leg;
            if ng < s.nodes[goal].g {
                s.nodes[goal].g = ng;
                s.nodes[goal].parent = node;
                s.queue.push(key(ng), ng, goal as u32);
            }
        }
        let (x, y) = q.cell(p);
        // Cardinal neighbours -x, +x, -y, +y; frame cells are known blocked.
        let (xm, xp, ym, yp) = (x.wrapping_sub(1), x + 1, y.wrapping_sub(1), y + 1);
        let left = q.passable(s, p - 1, xm, y);
        let right = q.passable(s, p + 1, xp, y);
        let down = q.passable(s, p - pw, x, ym);
        let up = q.passable(s, p + pw, x, yp);
        if left {
            relax(q, s, p - 1, xm, y, g + 1.0, node);
        }
        if right {
            relax(q, s, p + 1, xp, y, g + 1.0, node);
        }
        if down {
            relax(q, s, p - pw, x, ym, g + 1.0, node);
        }
        if up {
            relax(q, s, p + pw, x, yp, g + 1.0, node);
        }
        // Diagonals need both cardinal cells they pass between.
        let g_diag = g + SQRT_2;
        for (ok, j, nx, ny) in [
            (left && down, p - 1 - pw, xm, ym),
            (right && down, p + 1 - pw, xp, ym),
            (left && up, p - 1 + pw, xm, yp),
            (right && up, p + 1 + pw, xp, yp),
        ] {
            if ok && q.passable(s, j, nx, ny) && q.diagonal_free(s, p, j, (x, y), (nx, ny)) {
                relax(q, s, j, nx, ny, g_diag, node);
            }
        }
    }
    Err(PlanError::NoPath(format!("the goal is not reachable ({expansions} cells explored)")))
}

#[inline(always)]
fn relax(q: &Query<'_>, s: &mut Scratch, j: usize, x: usize, y: usize, ng: f64, from: u32) {
    let n = &mut s.nodes[j];
    if ng < n.g && n.tag & CLOSED == 0 {
        n.g = ng;
        n.parent = from;
        s.queue.push(key(ng + q.heuristic(x, y)), ng, j as u32);
    }
}

impl GridAstar {
    fn query<'a>(env: &'a Env, r: f64, goal_cell: (usize, usize), h_slack: f64) -> Query<'a> {
        let g = env.grid();
        let res = g.resolution();
        Query {
            env,
            w: g.width(),
            h: g.height(),
            pw: g.width() + 2,
            res,
            r,
            pass_sure: r + FRAC_1_SQRT_2 * res,
            block_sure: r + 0.5 * res,
            deep: r + SQRT_2 * res,
            goal_cell,
            h_slack,
        }
    }

    /// Searches from the centre of `start` to the centre of `goal` (cells `(cx, cy)`) for a
    /// robot of radius `radius_m`: the cell-level search behind [`Planner::plan`], for
    /// benchmarks and callers that want cells.
    ///
    /// # Errors
    /// `OutOfBounds` for a cell outside the map, `StartBlocked` / `GoalBlocked` for a cell
    /// that is not passable, `NoPath`, or `Timeout` once `budget` is exhausted.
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
        let q = Self::query(env, radius_m, goal, 0.0);
        with_scratch(w + 2, h + 2, |s| {
            let (ps, pg) = (q.pidx(start.0, start.1), q.pidx(goal.0, goal.1));
            if !q.passable(s, ps, start.0, start.1) {
                return Err(PlanError::StartBlocked { x: start.0 as f64, y: start.1 as f64 });
            }
            if !q.passable(s, pg, goal.0, goal.1) {
                return Err(PlanError::GoalBlocked { x: goal.0 as f64, y: goal.1 as f64 });
            }
            search(&q, s, &[(ps, 0.0)], &[(pg, 0.0)], budget)
        })
    }
}

/// Cells whose centre can be joined to `p` by a free segment: `p`'s own cell if it can,
/// else its passable neighbours that can. Each as (padded index, segment length in cells).
fn end_cells(q: &Query<'_>, s: &mut Scratch, p: Pose) -> Vec<(usize, f64)> {
    let g = q.env.grid();
    let Some((cx, cy)) = g.world_to_cell(p.x, p.y) else { return Vec::new() };
    let reach = |s: &mut Scratch, x: usize, y: usize| -> Option<(usize, f64)> {
        let i = q.pidx(x, y);
        if !q.passable(s, i, x, y) {
            return None;
        }
        let (px, py) = g.cell_to_world(x, y);
        q.env.segment_free(p.x, p.y, px, py, q.r).then(|| (i, (px - p.x).hypot(py - p.y) / q.res))
    };
    if let Some(own) = reach(s, cx, cy) {
        return vec![own];
    }
    let mut out = Vec::new();
    for dy in -1i64..=1 {
        for dx in -1i64..=1 {
            let (x, y) = (cx as i64 + dx, cy as i64 + dy);
            if (dx, dy) == (0, 0) || x < 0 || y < 0 || x >= q.w as i64 || y >= q.h as i64 {
                continue;
            }
            if let Some(c) = reach(s, x as usize, y as usize) {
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

    fn plan(&self, problem: &Problem, env: &Env, budget: &Budget) -> Result<Solution, PlanError> {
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
            Solution { length_m: geom::path_length(&path), path, expansions }
        };
        let (Some(sc), Some(gc)) = (grid.world_to_cell(start.x, start.y), grid.world_to_cell(goal.x, goal.y)) else {
            return Err(PlanError::Invalid("start or goal outside the map".into()));
        };
        // Both in one cell with a free straight line: no search needed.
        if sc == gc && env.segment_free(start.x, start.y, goal.x, goal.y, r) {
            return Ok(finish(vec![start, goal], 0));
        }
        let (w, h) = (grid.width(), grid.height());
        let probe = Self::query(env, r, gc, 0.0);
        with_scratch(w + 2, h + 2, |s| {
            let seeds = end_cells(&probe, s, start);
            if seeds.is_empty() {
                return Err(PlanError::NoPath("no cell centre next to the start is reachable by a free segment".into()));
            }
            let targets = end_cells(&probe, s, goal);
            if targets.is_empty() {
                return Err(PlanError::NoPath("no cell centre next to the goal is reachable by a free segment".into()));
            }
            let slack = if targets.len() == 1 && targets[0].0 == probe.pidx(gc.0, gc.1) { 0.0 } else { SQRT_2 };
            let q = Self::query(env, r, gc, slack);
            let CellPath { cells, expansions, .. } = search(&q, s, &seeds, &targets, budget)?;
            let mut path = Vec::with_capacity(cells.len() + 2);
            path.push(start);
            for (cx, cy) in cells {
                let (x, y) = grid.cell_to_world(cx, cy);
                path.push(Pose::new(x, y, 0.0));
            }
            path.push(goal);
            Ok(finish(path, expansions))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::OccupancyGrid;
    use crate::path_check::{check_path, PathContract};
    use crate::search::RobotModel;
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
        assert!((c.cost_cells - (3.0 + 2.0 * SQRT_2)).abs() < 1e-12);
        assert_eq!(c.cells.first(), Some(&(0, 0)));
        assert_eq!(c.cells.last(), Some(&(5, 2)));
    }

    #[test]
    fn corners_are_not_cut() {
        // Going from (0,0) to (1,1) past a wall at (1,0) must take two cardinal steps.
        let env = env_from(&[".#", ".."], 1.0);
        let c = GridAstar::default().search_cells(&env, (0, 0), (1, 1), 0.0, &Budget::unlimited()).unwrap();
        assert!((c.cost_cells - 2.0).abs() < 1e-12, "{}", c.cost_cells);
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
        let g = OccupancyGrid::free(300, 300, 1.0, (0.0, 0.0)).unwrap();
        let mut g = g;
        for y in 0..299 {
            g.set(150, y, 100);
        }
        let env = Env::new(Arc::new(g), false);
        let cancel = Arc::new(std::sync::atomic::AtomicBool::new(true));
        let b = Budget::unlimited().with_cancel(cancel);
        let e = GridAstar::default().plan(&problem((0.5, 0.5), (299.5, 0.5), 0.0), &env, &b).unwrap_err();
        assert!(matches!(e, PlanError::Timeout { expansions, .. } if expansions == POLL_INTERVAL));
    }
}
