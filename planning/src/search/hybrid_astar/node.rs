//! The search tree of Hybrid-A*: nodes with their continuous pose, the discrete state key
//! (cell x heading bin) they are closed under, the open list and the per-state best cost.
//!
//! The tree is kept after the search (see [`super::SearchOutcome`]) so that local replanning
//! can reuse it the way the paper's Algorithm 2 reuses the global planner's open and closed
//! lists.
use super::motion::{Direction, Steering};
use crate::geom::Pose;
use rustc_hash::{FxHashMap, FxHashSet};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Index of a node in [`SearchTree::nodes`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub u32);

/// A discrete state: `(cell index * heading_bins + heading bin)`, cell index `cy*width + cx`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct StateKey(pub u64);

impl StateKey {
    /// The key of cell `(cx, cy)` of a grid `width` cells wide, heading bin `bin` of `bins`.
    pub fn new(cx: usize, cy: usize, width: usize, bin: u32, bins: u32) -> Self {
        StateKey(((cy * width + cx) as u64) * bins as u64 + bin as u64)
    }
}

/// One node: a continuous pose reached from its parent by one primitive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Node {
    /// The continuous pose (never snapped to the bin).
    pub pose: Pose,
    /// Cost from the start, metres plus penalties.
    pub g: f64,
    /// The node it was expanded from; `None` for the start.
    pub parent: Option<NodeId>,
    /// The steering action that led here from `parent` (`Straight` for the start).
    pub action: Steering,
    /// Whether that primitive was driven forward or backward (`Forward` for the start).
    pub direction: Direction,
    /// Its discrete state.
    pub key: StateKey,
}

/// An open-list entry: a node and its `f = g + h`. The heap pops the least `f`, ties to the
/// larger `g` (deeper node).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenEntry {
    /// `g + h`.
    pub f: f64,
    /// `g` when pushed.
    pub g: f64,
    /// The node.
    pub node: NodeId,
}

impl Eq for OpenEntry {}

impl Ord for OpenEntry {
    fn cmp(&self, other: &Self) -> Ordering {
        other.f.total_cmp(&self.f).then_with(|| self.g.total_cmp(&other.g)).then_with(|| other.node.cmp(&self.node))
    }
}

impl PartialOrd for OpenEntry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Everything the search built: the node arena, the open list as it was when the search
/// stopped, the closed states and the best cost seen per state.
#[derive(Debug, Clone, Default)]
pub struct SearchTree {
    /// Every node created, the start first (`NodeId(0)`).
    pub nodes: Vec<Node>,
    /// The entries still open when the search stopped (some may be stale: their node's state
    /// was closed or reached more cheaply since; check [`SearchTree::is_stale`]).
    pub open: BinaryHeap<OpenEntry>,
    /// States already expanded.
    pub closed: FxHashSet<StateKey>,
    /// Per state, the least `g` reached and the node that reached it.
    pub best: FxHashMap<StateKey, (f64, NodeId)>,
}

impl SearchTree {
    /// The node `id`. Ids come from this tree, so they are in range.
    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.0 as usize]
    }

    /// Adds a node and returns its id.
    pub fn push_node(&mut self, node: Node) -> NodeId {
        let id = NodeId(self.nodes.len() as u32);
        self.nodes.push(node);
        id
    }

    /// Whether an open entry no longer stands for the best way into its state.
    pub fn is_stale(&self, e: &OpenEntry) -> bool {
        let key = self.node(e.node).key;
        self.closed.contains(&key) || self.best.get(&key).is_some_and(|&(_, id)| id != e.node)
    }

    /// The node ids from the start to `id`, inclusive.
    pub fn chain_to(&self, id: NodeId) -> Vec<NodeId> {
        let mut chain = vec![id];
        let mut cur = id;
        while let Some(p) = self.node(cur).parent {
            chain.push(p);
            cur = p;
        }
        chain.reverse();
        chain
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_heap_pops_least_f_then_deepest() {
        let mut h = BinaryHeap::new();
        h.push(OpenEntry { f: 3.0, g: 1.0, node: NodeId(0) });
        h.push(OpenEntry { f: 2.0, g: 0.5, node: NodeId(1) });
        h.push(OpenEntry { f: 2.0, g: 1.5, node: NodeId(2) });
        assert_eq!(h.pop().unwrap().node, NodeId(2));
        assert_eq!(h.pop().unwrap().node, NodeId(1));
        assert_eq!(h.pop().unwrap().node, NodeId(0));
    }

    #[test]
    fn keys_are_distinct_per_cell_and_bin() {
        assert_ne!(StateKey::new(1, 0, 10, 0, 72), StateKey::new(0, 0, 10, 1, 72));
        assert_eq!(StateKey::new(3, 2, 10, 5, 72).0, (23 * 72 + 5) as u64);
    }
}
