//! Which of the 8 moves each cell allows, for one (grid, unknown-cell rule, robot radius),
//! decided once per cell and kept across queries.
//!
//! A [`MoveTable`] covers the grid padded by a one-cell blocked frame, so that a neighbour
//! is always `p + OFFSET[k]` with no bounds check. Per padded cell it holds two bytes:
//! whether the robot's disc at the cell's centre is free (and whether the cell is *deep*,
//! far enough from walls that every diagonal move from it is proven free), and the bitmask
//! of allowed moves (bit `k` for move `k` of [`MOVES`]). Both are filled lazily, the first
//! time any search touches the cell, so a query on a big map pays only for the cells it
//! reaches; later queries read one byte per expanded cell.
//!
//! The rules are those of [`super`]: a cardinal move needs both cells passable; a diagonal
//! move needs its two cardinal cells and its target passable (no corner cutting), and with
//! `r > 0` a free capsule (proven by depth, else [`Env::segment_free`]). They are symmetric,
//! so the mask of a cell also says which neighbours can reach it.
//!
//! Tables live in a process-wide cache of [`CACHE_ENTRIES`] entries keyed by the grid's
//! allocation (held through a `Weak`, so a dropped or replaced grid never matches), the
//! unknown-cell rule and the radius. Cells are `AtomicU8` written with relaxed stores:
//! every writer writes the same value for a cell, so threads sharing a table can only
//! duplicate work, never disagree.
use crate::collision::Env;
use crate::grid::OccupancyGrid;
use std::f64::consts::{FRAC_1_SQRT_2, SQRT_2};
use std::sync::atomic::{AtomicU8, Ordering::Relaxed};
use std::sync::{Arc, Mutex, Weak};

/// Tables kept in the process-wide cache (least recently used dropped first).
pub const CACHE_ENTRIES: usize = 8;

/// One move: `(dx, dy, diagonal)`. Cardinals first (-x, +x, -y, +y), then the diagonals
/// (-x-y, +x-y, -x+y, +x+y).
pub const MOVES: [(i8, i8, bool); 8] =
    [(-1, 0, false), (1, 0, false), (0, -1, false), (0, 1, false), (-1, -1, true), (1, -1, true), (-1, 1, true), (1, 1, true)];

/// For each diagonal move `4..8`, its two cardinal moves.
const DIAG_SIDES: [(usize, usize); 4] = [(0, 2), (1, 2), (0, 3), (1, 3)];

// `pass` byte values; 0 = not decided yet.
const KNOWN: u8 = 1;
const PASS: u8 = 2;
const DEEP: u8 = 4;

/// `moves` byte of a cell not decided yet: a diagonal without its cardinals, which no
/// decided cell has.
const UNDECIDED: u8 = 1 << 4;

/// The allowed moves of every cell of one grid for one robot radius (see the module docs).
#[derive(Debug)]
pub struct MoveTable {
    /// Padded width and height (`w + 2`, `h + 2`).
    pw: usize,
    ph: usize,
    /// Robot radius, metres.
    r: f64,
    /// Field value at or above which a cell is proven passable.
    pass_sure: f64,
    /// Field value below which a cell is proven blocked.
    block_sure: f64,
    /// Field value at or above which all diagonal moves from the cell are proven free.
    deep: f64,
    pass: Vec<AtomicU8>,
    moves: Vec<AtomicU8>,
    /// `p + OFFSET[k]` is the neighbour of padded cell `p` by move `k`.
    offset: [isize; 8],
}

impl MoveTable {
    /// An undecided table for `env`'s grid and radius `r` (metres, finite, `>= 0`).
    pub fn new(env: &Env, r: f64) -> Self {
        let g = env.grid();
        let (pw, ph) = (g.width() + 2, g.height() + 2);
        let res = g.resolution();
        let pass: Vec<AtomicU8> = (0..pw * ph).map(|_| AtomicU8::new(0)).collect();
        for x in 0..pw {
            pass[x].store(KNOWN, Relaxed);
            pass[(ph - 1) * pw + x].store(KNOWN, Relaxed);
        }
        for y in 0..ph {
            pass[y * pw].store(KNOWN, Relaxed);
            pass[y * pw + pw - 1].store(KNOWN, Relaxed);
        }
        let pwi = pw as isize;
        let offset = MOVES.map(|(dx, dy, _)| dx as isize + dy as isize * pwi);
        MoveTable {
            pw,
            ph,
            r,
            pass_sure: r + FRAC_1_SQRT_2 * res,
            block_sure: r + 0.5 * res,
            deep: r + SQRT_2 * res,
            pass,
            moves: (0..pw * ph).map(|_| AtomicU8::new(UNDECIDED)).collect(),
            offset,
        }
    }

    /// Padded width.
    #[inline(always)]
    pub fn pw(&self) -> usize {
        self.pw
    }

    /// Padded height.
    #[inline(always)]
    pub fn ph(&self) -> usize {
        self.ph
    }

    /// Neighbour offsets, in the order of [`MOVES`].
    #[inline(always)]
    pub fn offsets(&self) -> &[isize; 8] {
        &self.offset
    }

    /// Padded index of cell `(x, y)`.
    #[inline(always)]
    pub fn pidx(&self, x: usize, y: usize) -> usize {
        (y + 1) * self.pw + x + 1
    }

    /// Cell `(x, y)` of an interior padded index.
    #[inline(always)]
    pub fn cell(&self, p: usize) -> (usize, usize) {
        let (p, pw) = (p as u32, self.pw as u32);
        ((p % pw) as usize - 1, (p / pw) as usize - 1)
    }

    /// The `pass` byte of padded cell `p`, deciding it the first time.
    #[inline(always)]
    fn pass_byte(&self, env: &Env, p: usize) -> u8 {
        let b = self.pass[p].load(Relaxed);
        if b != 0 {
            return b;
        }
        self.decide_pass(env, p)
    }

    #[cold]
    #[inline(never)]
    fn decide_pass(&self, env: &Env, p: usize) -> u8 {
        let (x, y) = self.cell(p);
        let d = env.field().at_cell(x, y);
        let mut b = KNOWN;
        if self.r == 0.0 {
            if d > 0.0 {
                b |= PASS | DEEP;
            }
        } else {
            let pass = if d >= self.pass_sure {
                true
            } else if d < self.block_sure || d == 0.0 {
                false
            } else {
                let (px, py) = env.grid().cell_to_world(x, y);
                env.disc_free(px, py, self.r)
            };
            if pass {
                b |= PASS;
                if d >= self.deep {
                    b |= DEEP;
                }
            }
        }
        self.pass[p].store(b, Relaxed);
        b
    }

    /// Whether the robot's disc at the centre of padded cell `p` is free (frame cells are not).
    #[inline(always)]
    pub fn passable(&self, env: &Env, p: usize) -> bool {
        self.pass_byte(env, p) & PASS != 0
    }

    /// The allowed moves from padded cell `p` (bit `k` for `MOVES[k]`); 0 for a cell that
    /// is not passable.
    #[inline(always)]
    pub fn moves(&self, env: &Env, p: usize) -> u8 {
        let m = self.moves[p].load(Relaxed);
        if m != UNDECIDED {
            return m;
        }
        self.decide_moves(env, p)
    }

    #[cold]
    #[inline(never)]
    fn decide_moves(&self, env: &Env, p: usize) -> u8 {
        let own = self.pass_byte(env, p);
        let mut m = 0u8;
        if own & PASS != 0 {
            let at = |k: usize| (p as isize + self.offset[k]) as usize;
            for k in 0..4 {
                if self.passable(env, at(k)) {
                    m |= 1 << k;
                }
            }
            for (i, &(a, b)) in DIAG_SIDES.iter().enumerate() {
                let k = 4 + i;
                if m & (1 << a) == 0 || m & (1 << b) == 0 {
                    continue;
                }
                let q = at(k);
                let other = self.pass_byte(env, q);
                if other & PASS == 0 {
                    continue;
                }
                if self.r == 0.0 || (own & DEEP != 0 && other & DEEP != 0) || self.capsule_free(env, p, q) {
                    m |= 1 << k;
                }
            }
        }
        self.moves[p].store(m, Relaxed);
        m
    }

    /// Exact capsule test of the straight move between two cell centres.
    fn capsule_free(&self, env: &Env, p: usize, q: usize) -> bool {
        let g = env.grid();
        let (a, b) = (self.cell(p), self.cell(q));
        let (ax, ay) = g.cell_to_world(a.0, a.1);
        let (bx, by) = g.cell_to_world(b.0, b.1);
        env.segment_free(ax, ay, bx, by, self.r)
    }
}

/// One cached table and what it was built for.
struct Entry {
    grid: Weak<OccupancyGrid>,
    allow_unknown: bool,
    r_bits: u64,
    table: Arc<MoveTable>,
}

static CACHE: Mutex<Vec<Entry>> = Mutex::new(Vec::new());

/// The table for `env` and radius `r`: the cached one if this grid allocation, unknown-cell
/// rule and radius were seen before, else a new undecided one (cached, evicting the least
/// recently used).
pub fn table_for(env: &Env, r: f64) -> Arc<MoveTable> {
    let key = (Arc::downgrade(env.grid_arc()), env.allow_unknown(), r.to_bits());
    // A poisoned lock only means another query panicked mid-lookup; the list stays valid.
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    cache.retain(|e| e.grid.strong_count() > 0);
    if let Some(i) = cache.iter().position(|e| e.grid.ptr_eq(&key.0) && e.allow_unknown == key.1 && e.r_bits == key.2) {
        let e = cache.remove(i);
        let t = e.table.clone();
        cache.insert(0, e);
        return t;
    }
    let table = Arc::new(MoveTable::new(env, r));
    cache.insert(0, Entry { grid: key.0, allow_unknown: key.1, r_bits: key.2, table: table.clone() });
    cache.truncate(CACHE_ENTRIES);
    table
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::OccupancyGrid;

    fn env_from(rows: &[&str]) -> Env {
        let (h, w) = (rows.len(), rows[0].len());
        let mut g = OccupancyGrid::free(w, h, 1.0, (0.0, 0.0)).unwrap();
        for (cy, row) in rows.iter().enumerate() {
            for (cx, c) in row.bytes().enumerate() {
                if c == b'#' {
                    g.set(cx, cy, 100);
                }
            }
        }
        Env::new(Arc::new(g), false)
    }

    /// The moves by brute force from the rules, for radius 0.
    fn brute(env: &Env, x: i64, y: i64) -> u8 {
        let free = |x: i64, y: i64| !env.cell_blocked(x, y);
        if !free(x, y) {
            return 0;
        }
        let mut m = 0;
        for (k, &(dx, dy, diag)) in MOVES.iter().enumerate() {
            let (dx, dy) = (dx as i64, dy as i64);
            let ok = free(x + dx, y + dy) && (!diag || (free(x + dx, y) && free(x, y + dy)));
            if ok {
                m |= 1 << k;
            }
        }
        m
    }

    #[test]
    fn radius_zero_moves_follow_the_rules() {
        let env = env_from(&["..#..", ".#...", ".....", "#...#"]);
        let t = MoveTable::new(&env, 0.0);
        for y in 0..4 {
            for x in 0..5 {
                let p = t.pidx(x, y);
                assert_eq!(t.moves(&env, p), brute(&env, x as i64, y as i64), "cell ({x}, {y})");
                assert_eq!(t.cell(p), (x, y));
            }
        }
    }

    #[test]
    fn moves_are_symmetric_for_a_fat_robot() {
        let env = env_from(&["........", "..#.....", "........", ".....#..", "........", "........"]);
        let t = MoveTable::new(&env, 0.4);
        for y in 0..6 {
            for x in 0..8 {
                let p = t.pidx(x, y);
                let m = t.moves(&env, p);
                for k in 0..8 {
                    let q = (p as isize + t.offsets()[k]) as usize;
                    // The reverse of move k is k ^ 1 for cardinals, 7 - (k - 4) + ... : find it.
                    let back = (0..8).find(|&j| t.offsets()[j] == -t.offsets()[k]).unwrap();
                    let reverse = t.moves(&env, q) & (1 << back) != 0;
                    assert_eq!(m & (1 << k) != 0, reverse, "cell ({x}, {y}) move {k}");
                }
            }
        }
    }

    #[test]
    fn the_cache_keys_on_the_grid_allocation_and_radius() {
        let env = env_from(&["...", "..."]);
        let a = table_for(&env, 0.0);
        assert!(Arc::ptr_eq(&a, &table_for(&env, 0.0)));
        assert!(!Arc::ptr_eq(&a, &table_for(&env, 0.3)));
        // Same contents, another allocation: another table.
        let other = env_from(&["...", "..."]);
        assert!(!Arc::ptr_eq(&a, &table_for(&other, 0.0)));
    }
}
