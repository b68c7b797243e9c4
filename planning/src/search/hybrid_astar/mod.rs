//! Hybrid-A*, the paper's global planner (MOHC-OPF, section III): A* over continuous poses
//! `(x, y, theta)` of a car-like robot, closed per discrete state (cell x heading bin),
//! expanded with five steering arcs and finished by an analytic Dubins shot to the exact
//! goal pose. Optionally ([`ReverseParams`], off by default) the robot also drives backward:
//! the five arcs driven in reverse join the expansion, the shot is a Reeds-Shepp curve and
//! the heuristic uses the Reeds-Shepp distance instead of the Dubins one.
//!
//! # Modules
//! - this module: the [`HybridAstar`] planner, its [`Planner`] entry point.
//! - `params`: [`HybridAstarParams`] and [`ReverseParams`], their defaults and checks.
//! - `search_loop`: the search itself ([`HybridAstar::search_with`]): per-query tables, the
//!   2-D reachability proof, then pop, close, shoot, expand.
//! - `outcome`: the [`SearchOutcome`]: the path assembled from the tree chain and the
//!   analytic tail, partial paths, and the smoothing pass.
//! - [`motion`]: the five steering primitives, their arc length and chord pieces.
//! - [`node`]: nodes, state keys, the open list and the kept [`SearchTree`].
//! - [`heuristic`]: Euclidean (paper eq. 5), Dubins, and the coarse 2-D obstacle distance
//!   that also proves "no path" early.
//! - [`analytic`]: the collision-checked Dubins (or Reeds-Shepp) shot to the goal.
//! - [`reeds_shepp`]: shortest forward-and-backward curves.
//! - [`smooth`]: the smoother [`Planner::plan_with`] runs on the found path (Dubins
//!   shortcuts per same-direction stretch; on for requests, [`HybridAstarParams::smooth`]).
//! - [`clearance`]: the optional extra cost near obstacles ([`HybridAstarParams::clearance`]).
//!
//! # Cost
//! `f = g + w * h` with `g` the sum over primitives of `length * (1 + non_straight_penalty
//! if turning) + length * steering_change_penalty * |change of curvature / kappa_max|` (the
//! paper's SO term, eq. 1; DSO and DMO belong to local replanning). The penalties only add
//! cost, so a heuristic below the remaining length stays below the remaining cost, and the
//! weight `w` (default 1.5, weighted A*) bounds the path's cost by `w` times the optimum.
//! With reverse driving, a backward primitive's length counts `penalty` times (>= 1) and
//! each change of direction adds `switch_penalty_m` (Nav2 Smac's `reverse_penalty` and
//! `change_penalty`); the Reeds-Shepp distance counts backward metres once, so it stays
//! below the remaining cost too.
//!
//! # Budget and failures
//! The budget is polled once after the 2-D search and then every `budget_check_interval`
//! expansions (`Timeout` with the expansions done; under [`PlanOptions::best_effort`] the
//! path to the expanded node with the least heuristic instead, flagged partial). The
//! smoother polls the same budget and keeps the searched path where it runs out. `NoPath` comes from the 2-D search
//! (start not connected to the goal for the disc: no 3-D expansion at all), from the
//! `max_expansions` cap, or from an empty open list.
//!
//! # What is checked is what is returned
//! Each primitive is cut into chord pieces (at most `2 * resolution`, at most
//! `max_chord_error_m` off the arc) and each piece is checked with [`Env::segment_free`];
//! the returned path is exactly those chord poses, with the arc's tangent as heading.
//!
//! # Reuse by local replanning (paper Algorithm 2)
//! [`HybridAstar::search`] returns the whole [`SearchTree`]: node arena (pose, `g`, parent,
//! action), the open list as it stood at the end, the closed states and the best `g` per
//! state. The path's nodes are [`SearchOutcome::path_nodes`], and each of them has its
//! expanded neighbours (the five primitives, already costed) in the arena. When an obstacle
//! blocks the path after node `k`, Algorithm 2 picks "the neighbour with the next minimum
//! cost from the open list": the replanner takes the open entries and the arena children of
//! the path's nodes up to `k`, drops those whose primitive from their parent now fails
//! `segment_free` against the updated map, removes the blocked nodes' states from `closed`
//! and `best` so they can be reached again, and continues the same loop from that open list
//! (with the same motion table and heuristic) instead of starting from scratch. Costs `g` of
//! kept nodes stay valid because static obstacles only ever add to the map.
pub mod analytic;
pub mod clearance;
pub mod heuristic;
pub mod motion;
pub mod node;
pub mod reeds_shepp;
pub mod smooth;
mod outcome;
mod params;
mod search_loop;

pub use clearance::ClearanceCost;
pub use heuristic::{Heuristic, ObstacleHeuristic};
pub use smooth::SmoothParams;
pub use motion::{Direction, MotionTable, Primitive, Steering};
pub use node::{Node, NodeId, OpenEntry, SearchTree, StateKey};
pub use outcome::SearchOutcome;
pub use params::{HybridAstarParams, ReverseParams};
pub(crate) use analytic::goal_targets;

use super::{Budget, PlanOptions, Planner, Problem, Solution};
use crate::collision::Env;
use crate::error::PlanError;

/// The Hybrid-A* planner (wire name `"hybrid_astar"`). Forward only unless
/// [`HybridAstarParams::reverse`] enables reverse driving.
#[derive(Debug, Clone, Default)]
pub struct HybridAstar {
    /// Its parameters.
    pub params: HybridAstarParams,
}

impl HybridAstar {
    /// A planner with these parameters.
    pub fn new(params: HybridAstarParams) -> Self {
        HybridAstar { params }
    }

    /// The default planner with the default smoother: what a request gets.
    pub fn smoothed() -> Self {
        HybridAstar::new(HybridAstarParams { smooth: Some(SmoothParams::default()), ..Default::default() })
    }
}

impl Planner for HybridAstar {
    fn name(&self) -> &'static str {
        "hybrid_astar"
    }
    fn plan_with(&self, problem: &Problem, env: &Env, budget: &Budget, options: &PlanOptions) -> Result<Solution, PlanError> {
        let sol = self.search_with(problem, env, budget, options)?.solution;
        Ok(self.smooth_solution(sol, problem, env, budget))
    }
}

#[cfg(test)]
mod tests;
