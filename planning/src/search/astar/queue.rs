//! The open list of grid A*: a circular bucket queue on integer `f` keys, exact, ties broken
//! toward the larger `g`.
//!
//! With a consistent heuristic, a child's `f` exceeds its parent's by at most twice the
//! move's cost, so every queued key lies within a few cells of the last popped one. The
//! keys from `last` up to 4 cells above it map onto [`BUCKETS`] buckets of
//! `1/512` cell each (circularly, by the key's own bits); anything further (only the first
//! pushes, before the first pop) waits in an overflow heap. Buckets are narrow enough that
//! one almost always holds a single distinct key (two octile costs `a + b*sqrt(2)` closer
//! than `1/512` need `b` to differ by over 400), but the queue does not rely on it: when a
//! bucket is entered, only the entries of its least key move to `ties`; the rest stay for
//! the next visit. Each entry is thus moved about once (a radix heap moved each about ten
//! times and spent a third of the search time doing so).
//!
//! `ties` is a stack: when a batch of equal keys moves in from a bucket, its largest `g`
//! (kept in each entry to 1/256 cell, so that this reads no node state) goes on top, and the only pushes onto the stack during an expansion are children of
//! the node just popped (larger `g` than it), so they pop first. Below the top of a batch
//! the order is the batch's, not sorted (a full sort cost more time than the expansions it
//! saved on the Moving AI set).
//!
//! Stale entries (a node pushed again with a better `g`) are left in place; the caller
//! skips them when popped.
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Buckets in the circular array (a power of two).
pub const BUCKETS: usize = 2048;
/// Bucket width as a fraction of a cell: `1 / 2^WIDTH_BITS`.
const WIDTH_BITS: u32 = 9;
const WORDS: usize = BUCKETS / 64;

/// One queued node: its key, its padded index and its `g` coarsened to 32 bits (for the
/// tie-break only, so that entering a bucket reads no node state).
#[derive(Debug, Clone, Copy)]
struct Item {
    key: u64,
    node: u32,
    g32: u32,
}

/// See the module docs.
#[derive(Debug)]
pub struct Queue {
    /// The least key not yet fully popped: every queued key is at least this.
    last: u64,
    /// Key bits below the bucket index.
    shift: u32,
    /// Keys at or above `last + span` go to `overflow`.
    span: u64,
    buckets: Vec<Vec<Item>>,
    /// Bit `b % 64` of word `b / 64` set when bucket `b` is not empty.
    bits: [u64; WORDS],
    /// Bit `w` set when `bits[w] != 0`.
    summary: u64,
    overflow: BinaryHeap<Reverse<(u64, u32, u32)>>,
    /// The entries whose key is `last`.
    ties: Vec<Item>,
    /// `g >> g_shift` is an entry's `g32` (1/256 cell, saturating past 2^24 cells).
    g_shift: u32,
}

impl Default for Queue {
    fn default() -> Self {
        Queue {
            last: 0,
            shift: 0,
            span: 0,
            buckets: (0..BUCKETS).map(|_| Vec::new()).collect(),
            bits: [0; WORDS],
            summary: 0,
            overflow: BinaryHeap::new(),
            ties: Vec::new(),
            g_shift: 0,
        }
    }
}

impl Queue {
    /// Empties the queue (keeping its capacity) for keys in fixed point with `one` (a power
    /// of two, at least `2^WIDTH_BITS`) per cell.
    pub fn clear(&mut self, one: u64) {
        debug_assert!(one.is_power_of_two() && one >= 1 << WIDTH_BITS);
        while self.summary != 0 {
            let w = self.summary.trailing_zeros() as usize;
            while self.bits[w] != 0 {
                let b = w * 64 + self.bits[w].trailing_zeros() as usize;
                self.buckets[b].clear();
                self.bits[w] &= self.bits[w] - 1;
            }
            self.summary &= self.summary - 1;
        }
        self.overflow.clear();
        self.ties.clear();
        self.last = 0;
        self.shift = one.trailing_zeros() - WIDTH_BITS;
        self.g_shift = one.trailing_zeros() - 8;
        // One bucket short of the full circle, so a key never shares `last`'s bucket from
        // a lap ahead.
        self.span = ((BUCKETS - 1) as u64) << self.shift;
    }

    #[inline(always)]
    fn index(&self, key: u64) -> usize {
        (key >> self.shift) as usize & (BUCKETS - 1)
    }

    #[inline(always)]
    fn g32(&self, g: u64) -> u32 {
        (g >> self.g_shift).min(u32::MAX as u64) as u32
    }

    #[inline(always)]
    fn put(&mut self, key: u64, node: u32, g32: u32) {
        let b = self.index(key);
        self.buckets[b].push(Item { key, node, g32 });
        self.bits[b / 64] |= 1 << (b % 64);
        self.summary |= 1 << (b / 64);
    }

    /// Pushes `node` with key `key` and cost-so-far `g` (both fixed point with the `one`
    /// given to [`Queue::clear`]). A key below the last popped one (which a consistent
    /// heuristic never gives) is raised to it, so the order stays valid.
    #[inline(always)]
    pub fn push(&mut self, key: u64, g: u64, node: u32) {
        debug_assert!(key >= self.last, "key {key} below the last popped {}", self.last);
        let key = key.max(self.last);
        let g32 = self.g32(g);
        if key == self.last {
            self.ties.push(Item { key, node, g32 });
        } else if key - self.last < self.span {
            self.put(key, node, g32);
        } else {
            self.overflow.push(Reverse((key, node, g32)));
        }
    }

    /// Pops a node of least key (largest `g` among equals, to 1/256 cell).
    #[inline(always)]
    pub fn pop(&mut self) -> Option<u32> {
        if let Some(e) = self.ties.pop() {
            return Some(e.node);
        }
        self.refill()
    }

    /// The first non-empty bucket at or after `from`, circularly.
    #[inline(always)]
    fn next_bucket(&self, from: usize) -> Option<usize> {
        let w = from / 64;
        let here = self.bits[w] & (!0u64 << (from % 64));
        if here != 0 {
            return Some(w * 64 + here.trailing_zeros() as usize);
        }
        let later = if w + 1 < 64 { self.summary & (!0u64 << (w + 1)) } else { 0 };
        let ws = if later != 0 { later } else { self.summary };
        if ws == 0 {
            return None;
        }
        let w = ws.trailing_zeros() as usize;
        Some(w * 64 + self.bits[w].trailing_zeros() as usize)
    }

    #[inline(never)]
    fn refill(&mut self) -> Option<u32> {
        loop {
            // Overflow entries that now fit the window move into the buckets.
            while let Some(&Reverse((key, node, g32))) = self.overflow.peek() {
                if key - self.last >= self.span {
                    break;
                }
                self.overflow.pop();
                self.put(key, node, g32);
            }
            let Some(b) = self.next_bucket(self.index(self.last)) else {
                // Only overflow left (or nothing): jump to its least key.
                let Reverse((key, _, _)) = *self.overflow.peek()?;
                self.last = key;
                continue;
            };
            let items = &mut self.buckets[b];
            let (mut least, mut most, mut top) = (u64::MAX, 0u64, 0usize);
            for (i, e) in items.iter().enumerate() {
                least = least.min(e.key);
                most = most.max(e.key);
                if e.g32 >= items[top].g32 {
                    top = i;
                }
            }
            self.last = least;
            if least == most {
                // The usual case: the whole bucket is one key and becomes the tie stack (the
                // empty stack's vector becomes the bucket's).
                std::mem::swap(items, &mut self.ties);
                self.bits[b / 64] &= !(1 << (b % 64));
                if self.bits[b / 64] == 0 {
                    self.summary &= !(1 << (b / 64));
                }
            } else {
                let mut kept = 0;
                for i in 0..items.len() {
                    let e = items[i];
                    if e.key == least {
                        self.ties.push(e);
                    } else {
                        items[kept] = e;
                        kept += 1;
                    }
                }
                items.truncate(kept);
                top = (0..self.ties.len()).fold(0, |t, i| if self.ties[i].g32 >= self.ties[t].g32 { i } else { t });
            }
            // The batch pops its largest `g` first; that node's children go on top of it.
            let end = self.ties.len() - 1;
            self.ties.swap(top, end);
            return self.ties.pop().map(|e| e.node);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ONE: u64 = 1 << 32;

    #[test]
    fn pops_in_key_order_larger_g_first_on_ties() {
        let mut q = Queue::default();
        q.clear(ONE);
        let g = [0u64, 5, 3, 9, 1, 7].map(|g| g * ONE);
        for (n, k) in [(0u32, 10 * ONE), (1, 12 * ONE), (2, 12 * ONE), (3, 12 * ONE), (4, 40 * ONE), (5, 11 * ONE)] {
            q.push(k, g[n as usize], n);
        }
        let mut out = Vec::new();
        while let Some(n) = q.pop() {
            out.push(n);
        }
        assert_eq!(out[0], 0);
        assert_eq!(out[1], 5);
        assert_eq!(out[2], 3, "largest g of the three keyed 12 first");
        assert_eq!(out[5], 4);
        q.clear(ONE);
        assert!(q.pop().is_none());
    }

    #[test]
    fn matches_a_sort_on_random_monotone_pushes() {
        // A pseudo-random monotone workload: each pop pushes keys at or above it, some
        // within one bucket of each other, some beyond the window.
        for one in [ONE, 1 << 12] {
            let mut q = Queue::default();
            q.clear(one);
            let mut state = 12345u64;
            let mut next = || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                state
            };
            let mut keys = vec![7 * one];
            q.push(keys[0], 0, 0);
            let mut popped = Vec::new();
            while let Some(n) = q.pop() {
                let k = keys[n as usize];
                popped.push(k);
                if keys.len() < 20000 {
                    for _ in 0..3 {
                        let r = next();
                        let step = match r % 4 {
                            0 => r % (one / 1024),
                            1 => r % (3 * one),
                            2 => r % ((BUCKETS >> WIDTH_BITS) as u64 * 3 * one),
                            _ => 0,
                        };
                        keys.push(k + step);
                        q.push(k + step, 0, (keys.len() - 1) as u32);
                    }
                }
            }
            assert_eq!(popped.len(), keys.len());
            let mut sorted = keys.clone();
            sorted.sort_unstable();
            assert_eq!(popped, sorted);
        }
    }
}
