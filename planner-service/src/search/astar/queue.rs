//! The open list of grid A*: a monotone radix heap on integer `f` keys, ties broken toward
//! the larger `g`.
//!
//! With a consistent heuristic and integer costs the popped keys never decrease, which is
//! all a radix heap needs. Bucket `b` holds keys whose highest bit differing from the last
//! popped key is `b - 1`; popping empties the lowest non-empty bucket into lower ones.
//! Entries whose key equals the last popped key wait in `ties`, a stack: when a batch of
//! equal keys moves in from a bucket, its largest `g` goes on top, and the only pushes onto
//! the stack during an expansion are children of the node just popped (larger `g` than
//! it), so they pop first. Below the top of a batch the order is the batch's, not sorted (a
//! full sort cost more time than the expansions it saved on the Moving AI set).
//!
//! Stale entries (a node pushed again with a better `g`) are left in place; the caller
//! skips them when popped.

/// One queued node: its key and its padded index.
#[derive(Debug, Clone, Copy)]
struct Item {
    key: u64,
    node: u32,
}

/// See the module docs.
#[derive(Debug)]
pub struct Queue {
    last: u64,
    buckets: [Vec<Item>; 65],
    /// Bit `b` set when bucket `b` is not empty.
    occupied: u64,
    /// `(g, node)` of the entries whose key is `last`.
    ties: Vec<(u64, u32)>,
}

impl Default for Queue {
    fn default() -> Self {
        Queue { last: 0, buckets: std::array::from_fn(|_| Vec::new()), occupied: 0, ties: Vec::new() }
    }
}

impl Queue {
    /// Empties the queue, keeping its capacity.
    pub fn clear(&mut self) {
        self.last = 0;
        let mut occ = self.occupied;
        while occ != 0 {
            let b = occ.trailing_zeros() as usize;
            self.buckets[b].clear();
            occ &= occ - 1;
        }
        self.occupied = 0;
        self.ties.clear();
    }

    #[inline(always)]
    fn bucket(&self, key: u64) -> usize {
        (64 - (key ^ self.last).leading_zeros()) as usize
    }

    /// Pushes `node` with key `key` and cost-so-far `g`. A key below the last popped one
    /// (which a consistent heuristic never gives) is raised to it, so the heap stays valid.
    #[inline(always)]
    pub fn push(&mut self, key: u64, g: u64, node: u32) {
        debug_assert!(key >= self.last, "key {key} below the last popped {}", self.last);
        let key = key.max(self.last);
        if key == self.last {
            self.ties.push((g, node));
        } else {
            let b = self.bucket(key);
            self.buckets[b].push(Item { key, node });
            self.occupied |= 1 << b;
        }
    }

    /// Pops a node of least key (largest `g` among equals); `g_of` gives a node's current
    /// `g` for entries moved into the tie stack.
    #[inline(always)]
    pub fn pop(&mut self, g_of: impl Fn(u32) -> u64) -> Option<u32> {
        if let Some((_, n)) = self.ties.pop() {
            return Some(n);
        }
        self.refill(g_of)
    }

    #[inline(never)]
    fn refill(&mut self, g_of: impl Fn(u32) -> u64) -> Option<u32> {
        if self.occupied == 0 {
            return None;
        }
        let b = self.occupied.trailing_zeros() as usize;
        let mut items = std::mem::take(&mut self.buckets[b]);
        self.occupied &= !(1 << b);
        self.last = items.iter().map(|e| e.key).min().unwrap_or(self.last);
        let mut top = (0u64, 0usize);
        for &Item { key, node } in &items {
            if key == self.last {
                let g = g_of(node);
                if g >= top.0 {
                    top = (g, self.ties.len());
                }
                self.ties.push((g, node));
            } else {
                let nb = self.bucket(key);
                self.buckets[nb].push(Item { key, node });
                self.occupied |= 1 << nb;
            }
        }
        // The batch pops its largest `g` first; that node's children go on top of it.
        let last = self.ties.len() - 1;
        self.ties.swap(top.1, last);
        // Give the emptied vector back to its bucket to keep its capacity (every entry
        // moved to a lower bucket).
        items.clear();
        self.buckets[b] = items;
        self.ties.pop().map(|(_, n)| n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pops_in_key_order_larger_g_first_on_ties() {
        let mut q = Queue::default();
        let g = [0u64, 5, 3, 9, 1, 7];
        for (n, k) in [(0u32, 10u64), (1, 12), (2, 12), (3, 12), (4, 40), (5, 11)] {
            q.push(k, g[n as usize], n);
        }
        let mut out = Vec::new();
        while let Some(n) = q.pop(|n| g[n as usize]) {
            out.push(n);
        }
        assert_eq!(out[0], 0);
        assert_eq!(out[1], 5);
        assert_eq!(out[2], 3, "largest g of the three keyed 12 first");
        assert_eq!(out[5], 4);
        q.clear();
        assert!(q.pop(|_| 0).is_none());
    }

    #[test]
    fn matches_a_sort_on_random_monotone_pushes() {
        // A pseudo-random monotone workload: each pop pushes keys at or above it.
        let mut q = Queue::default();
        let mut state = 12345u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        q.push(0, 0, 0);
        let mut last = 0;
        let mut popped = 0;
        let mut keys = vec![0u64];
        while let Some(n) = q.pop(|_| 0) {
            let k = keys[n as usize];
            assert!(k >= last);
            last = k;
            popped += 1;
            if keys.len() < 5000 {
                for _ in 0..3 {
                    let nk = k + next() % 1000;
                    keys.push(nk);
                    q.push(nk, 0, (keys.len() - 1) as u32);
                }
            }
        }
        assert_eq!(popped, keys.len());
    }
}
