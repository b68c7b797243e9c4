//! What a Hybrid-A* search returns ([`SearchOutcome`]): the path assembled from the tree
//! chain and the analytic tail (with the direction driven to each pose), the partial path
//! when the budget runs out, and the optional smoothing pass over a found path.
use super::analytic::ShotSpec;
use super::{smooth, Direction, HybridAstar, MotionTable, NodeId, ObstacleHeuristic, SearchTree};
use crate::collision::Env;
use crate::geom::{path_length, Pose};
use crate::search::{Budget, Problem, Solution};

/// A successful search: the path and everything built to find it.
#[derive(Debug, Clone)]
pub struct SearchOutcome {
    /// The path, under the PlanResponse contract.
    pub solution: Solution,
    /// The search tree, for reuse by local replanning.
    pub tree: SearchTree,
    /// The node the analytic shot left from.
    pub goal_node: NodeId,
    /// The shot's poses after `goal_node`, ending at the goal pose.
    pub tail: Vec<Pose>,
    /// The direction driven to reach each pose of `tail`.
    pub tail_directions: Vec<Direction>,
    /// The primitives used.
    pub motion: MotionTable,
    /// The 2-D obstacle search from the goal.
    pub obstacle: ObstacleHeuristic,
}

impl SearchOutcome {
    /// The tree nodes the path goes through, start first, `goal_node` last.
    pub fn path_nodes(&self) -> Vec<NodeId> {
        self.tree.chain_to(self.goal_node)
    }
}

impl HybridAstar {
    /// Builds the path from the tree chain to `goal_node` and the analytic tail (each pose
    /// with the direction driven to reach it).
    pub(super) fn finish(
        &self,
        tree: SearchTree,
        goal_node: NodeId,
        tail: Vec<(Pose, Direction)>,
        expansions: u64,
        motion: MotionTable,
        obstacle: ObstacleHeuristic,
    ) -> SearchOutcome {
        let chain = tree.chain_to(goal_node);
        let mut path = vec![tree.node(chain[0]).pose];
        // `arriving[i]`: the direction driven to reach `path[i + 1]`.
        let mut arriving = Vec::new();
        for w in chain.windows(2) {
            let (from, to) = (tree.node(w[0]), tree.node(w[1]));
            let prim = motion.find(to.action, to.direction).unwrap_or(&motion.primitives[2]);
            let before = path.len();
            path.extend(MotionTable::chord_poses(&from.pose, prim));
            arriving.resize(arriving.len() + path.len() - before, to.direction);
        }
        path.extend(tail.iter().map(|t| t.0));
        arriving.extend(tail.iter().map(|t| t.1));
        let directions = arriving.contains(&Direction::Reverse).then(|| {
            // Per pose, the direction leaving it; the last pose repeats the last segment's.
            let mut d = arriving.clone();
            d.push(arriving.last().copied().unwrap_or_default());
            d
        });
        let length_m = path_length(&path);
        SearchOutcome {
            solution: Solution { path, length_m, expansions, directions, partial: false },
            tree,
            goal_node,
            tail: tail.iter().map(|t| t.0).collect(),
            tail_directions: tail.iter().map(|t| t.1).collect(),
            motion,
            obstacle,
        }
    }

    /// The path to `node` (the budget ran out), flagged partial.
    pub(super) fn finish_partial(&self, tree: SearchTree, node: NodeId, expansions: u64, motion: MotionTable, obstacle: ObstacleHeuristic) -> SearchOutcome {
        let mut out = self.finish(tree, node, Vec::new(), expansions, motion, obstacle);
        out.solution.partial = true;
        out
    }

    /// Smooths a found path with [`smooth::smooth_path`] under these parameters (as found
    /// when smoothing is off).
    pub fn smooth_solution(&self, mut sol: Solution, problem: &Problem, env: &Env, budget: &Budget) -> Solution {
        let Some(params) = &self.params.smooth else { return sol };
        let spec = smooth::SmoothSpec {
            env,
            shot: ShotSpec {
                turning_radius_m: problem.robot.min_turning_radius_m,
                max_piece_m: 2.0 * env.grid().resolution(),
                max_chord_error_m: self.params.max_chord_error_m,
                robot_radius_m: problem.robot.radius_m,
            },
            clearance: self.params.clearance.filter(|c| c.weight > 0.0),
        };
        let out = smooth::smooth_path(&sol.path, sol.directions.as_deref(), &spec, params, budget);
        sol.length_m = path_length(&out.path);
        sol.path = out.path;
        sol.directions = out.directions;
        sol
    }
}
