//! Hybrid-A*, the paper's global planner (MOHC-OPF, section III): A* over continuous poses
//! `(x, y, theta)` of a car-like robot, closed per discrete state (cell x heading bin),
//! expanded with five steering arcs and finished by an analytic Dubins shot to the exact
//! goal pose. Optionally ([`ReverseParams`], off by default) the robot also drives backward:
//! the five arcs driven in reverse join the expansion, the shot is a Reeds-Shepp curve and
//! the heuristic uses the Reeds-Shepp distance instead of the Dubins one.
//!
//! # Modules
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

pub use clearance::ClearanceCost;
pub use heuristic::{Heuristic, ObstacleHeuristic};
pub use smooth::SmoothParams;
pub use motion::{Direction, MotionTable, Primitive, Steering};
pub use node::{Node, NodeId, OpenEntry, SearchTree, StateKey};

use super::{check_endpoints, Budget, GoalHeading, PlanOptions, Planner, Problem, Solution};
use crate::collision::Env;
use crate::error::PlanError;
use crate::geom::{distance, path_length, Pose};
use analytic::{dubins_shot, reeds_shepp_shot, ShotSpec};

/// Reverse driving (off by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReverseParams {
    /// Whether the robot may drive backward. Default false.
    pub enabled: bool,
    /// Cost multiplier of a backward metre, at least 1. Default 2 (Nav2 Smac's
    /// `reverse_penalty`).
    pub penalty: f64,
    /// Extra cost of each change of direction, metres. Default 1.
    pub switch_penalty_m: f64,
}

impl Default for ReverseParams {
    fn default() -> Self {
        let wire = nomopp_proto::msg::ReverseMotion::default();
        ReverseParams { enabled: false, penalty: wire.penalty(), switch_penalty_m: wire.switch_penalty_m() }
    }
}

impl From<&nomopp_proto::msg::ReverseMotion> for ReverseParams {
    fn from(r: &nomopp_proto::msg::ReverseMotion) -> Self {
        ReverseParams { enabled: r.enabled, penalty: r.penalty(), switch_penalty_m: r.switch_penalty_m() }
    }
}

/// Hybrid-A* parameters. The defaults are the ones the benchmark was measured with.
#[derive(Debug, Clone, PartialEq)]
pub struct HybridAstarParams {
    /// Heading bins over a full turn. Default 72 (5 degrees).
    pub heading_bins: u32,
    /// Requested primitive arc length, metres; raised to at least `sqrt(2) * resolution`
    /// (paper eq. 4) and then to a whole even number of heading bins at max turn (Nav2 Smac's
    /// rule). `None` asks for the shortest such arc (0.175 m for 0.1 m cells and a 1 m
    /// turning radius). Default `Some(0.5)`: 0.524 m (6 bins at max turn) for those numbers;
    /// on the generated 50 x 40 m worlds it needs about 8 times fewer expansions than the
    /// shortest arc for paths of the same length.
    pub primitive_length_m: Option<f64>,
    /// Largest distance between a chord piece and its arc, metres. Default 0.002.
    pub max_chord_error_m: f64,
    /// Extra cost share of a turning primitive (`length * (1 + p)`). Default 0.05: among
    /// equally long routes, prefer straight driving.
    pub non_straight_penalty: f64,
    /// The paper's switching-orientation cost SO: extra `length * p * |delta curvature| /
    /// kappa_max` when the steering differs from the parent's. Default 0.1.
    pub steering_change_penalty: f64,
    /// Analytic (Dubins) shot to the goal at most every this many expansions. Default 8.
    pub analytic_interval: u32,
    /// Below `analytic_interval * this` metres of estimated cost to go the shot is tried more
    /// often, every `max(1, h / this)` expansions (Nav2's idea). Default 2.0 m.
    pub analytic_near_goal_m: f64,
    /// Expansions after which the search gives up with `NoPath` (bounds memory: about 100
    /// bytes per node). Default 1,000,000.
    pub max_expansions: u64,
    /// Heuristic. Default [`Heuristic::DubinsAndObstacle`].
    pub heuristic: Heuristic,
    /// Weighted A*: `f = g + w * h`. Both heuristics are lower bounds, so a path costs at
    /// most `w` times the optimum over the motion table; `1.0` is plain (optimal) A*, which on
    /// a 50 x 40 m map explores far too many states (the 2-D bound ignores heading, the
    /// Dubins one ignores walls). Default 1.5: on the generated worlds the paths come out
    /// within 1% of those found with 1.3, with half the expansions.
    pub heuristic_weight: f64,
    /// Coarsening factor of the 2-D obstacle search (computed per query, and used by both
    /// heuristics to detect unreachable goals and prune states that cannot reach the goal).
    /// Default 2.
    pub obstacle_grid_factor: usize,
    /// Poll the budget every this many expansions. Default 256.
    pub budget_check_interval: u64,
    /// Reverse driving. Default off.
    pub reverse: ReverseParams,
    /// The smoother run on the found path by [`Planner::plan_with`] ([`smooth`]); `None`
    /// returns the lattice path as searched. Default `None` in these parameters, which local
    /// replanning's window repairs use (they want the lattice path within a 3 ms budget);
    /// the planner for a request or a wire name ([`crate::search::planner_for_request`],
    /// [`crate::search::planner_for`], [`HybridAstar::smoothed`]) smooths unless the
    /// request says `"smooth": false`.
    pub smooth: Option<SmoothParams>,
    /// Extra cost near obstacles ([`clearance`]). Default none.
    pub clearance: Option<ClearanceCost>,
}

impl Default for HybridAstarParams {
    fn default() -> Self {
        HybridAstarParams {
            heading_bins: 72,
            primitive_length_m: Some(0.5),
            max_chord_error_m: 0.002,
            non_straight_penalty: 0.05,
            steering_change_penalty: 0.1,
            analytic_interval: 8,
            analytic_near_goal_m: 2.0,
            max_expansions: 1_000_000,
            heuristic: Heuristic::DubinsAndObstacle,
            heuristic_weight: 1.5,
            obstacle_grid_factor: 2,
            budget_check_interval: 256,
            reverse: ReverseParams::default(),
            smooth: None,
            clearance: None,
        }
    }
}

/// The Hybrid-A* planner (wire name `"hybrid_astar"`). Forward only unless
/// [`HybridAstarParams::reverse`] enables reverse driving.
#[derive(Debug, Clone, Default)]
pub struct HybridAstar {
    /// Its parameters.
    pub params: HybridAstarParams,
}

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
    /// A planner with these parameters.
    pub fn new(params: HybridAstarParams) -> Self {
        HybridAstar { params }
    }

    /// The default planner with the default smoother: what a request gets.
    pub fn smoothed() -> Self {
        HybridAstar::new(HybridAstarParams { smooth: Some(SmoothParams::default()), ..Default::default() })
    }

    fn validate(&self) -> Result<(), PlanError> {
        let p = &self.params;
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !ok(p.non_straight_penalty) || !ok(p.steering_change_penalty) {
            return Err(PlanError::Invalid("penalties must be finite and not negative".into()));
        }
        if !(p.heuristic_weight.is_finite() && p.heuristic_weight >= 1.0) {
            return Err(PlanError::Invalid(format!("heuristic weight {} must be at least 1", p.heuristic_weight)));
        }
        if !(p.analytic_near_goal_m.is_finite() && p.analytic_near_goal_m > 0.0) {
            return Err(PlanError::Invalid("analytic_near_goal_m must be positive".into()));
        }
        if p.analytic_interval == 0 || p.budget_check_interval == 0 || p.obstacle_grid_factor == 0 {
            return Err(PlanError::Invalid("intervals and the grid factor must be at least 1".into()));
        }
        if p.clearance.is_some_and(|c| !c.is_valid()) {
            return Err(PlanError::Invalid("the clearance weight must be finite and not negative, its band positive".into()));
        }
        let rev = &p.reverse;
        if !(rev.penalty.is_finite() && rev.penalty >= 1.0) || !ok(rev.switch_penalty_m) {
            return Err(PlanError::Invalid("the reverse penalty must be at least 1 and the switch penalty not negative".into()));
        }
        Ok(())
    }

    /// Searches and keeps the search tree.
    ///
    /// # Errors
    /// `OutOfBounds`, `StartBlocked`, `GoalBlocked` (from [`check_endpoints`]); `Invalid` for
    /// bad parameters or robot model; `NoPath` when the 2-D search proves the goal
    /// unreachable, the open list empties or `max_expansions` is reached; `Timeout` when the
    /// budget runs out.
    pub fn search(&self, problem: &Problem, env: &Env, budget: &Budget) -> Result<SearchOutcome, PlanError> {
        self.search_with(problem, env, budget, &PlanOptions::default())
    }

    /// Searches under goal and time `options` and keeps the search tree. A goal tolerance
    /// ends the search at the first expanded node that [`PlanOptions::arrived`]; the analytic
    /// shot aims at the accepted goal headings (both for `either`; for `any`, the three of
    /// nine candidates with the shortest curves), and the heuristic takes the least over
    /// them, less the xy tolerance. With `best_effort`, a spent budget returns the path to
    /// the expanded node nearest the goal by the heuristic, flagged `partial`.
    ///
    /// # Errors
    /// As [`HybridAstar::search`]; no `Timeout` under `best_effort`.
    pub fn search_with(&self, problem: &Problem, env: &Env, budget: &Budget, options: &PlanOptions) -> Result<SearchOutcome, PlanError> {
        // 1. Validate the query and build the per-query tables.
        check_endpoints(problem, env)?;
        self.validate()?;
        if !(problem.start.theta.is_finite() && problem.goal.theta.is_finite()) {
            return Err(PlanError::Invalid("start and goal headings must be finite".into()));
        }
        let p = &self.params;
        let grid = env.grid();
        let res = grid.resolution();
        let rho = problem.robot.min_turning_radius_m;
        let radius = problem.robot.radius_m;
        let mut motion = MotionTable::new(res, rho, p.heading_bins, p.primitive_length_m, p.max_chord_error_m)?;
        let reverse = p.reverse.enabled;
        if reverse {
            motion = motion.with_reverse();
        }
        let (start, goal) = (problem.start, problem.goal);

        // 2. The 2-D search from the goal: proves early that no path exists.
        let obstacle = ObstacleHeuristic::new(env, &goal, radius, p.obstacle_grid_factor);
        if !obstacle.reachable(start.x, start.y) {
            return Err(PlanError::NoPath(format!(
                "the start is not connected to the goal for a {radius} m disc ({} coarse cells reachable from the goal)",
                obstacle.settled()
            )));
        }
        let flipped = Pose::new(goal.x, goal.y, crate::geom::wrap_angle(goal.theta + std::f64::consts::PI));
        let curve = |q: &Pose, g: &Pose| {
            if reverse {
                reeds_shepp::reeds_shepp_distance(q, g, rho)
            } else {
                heuristic::dubins_distance(q, g, rho)
            }
        };
        let tol_xy = options.goal_xy_tolerance_m;
        let heuristic = |q: &Pose| -> Option<f64> {
            let lb = obstacle.lower_bound(q.x, q.y)?;
            let h = match (p.heuristic, options.goal_heading) {
                (Heuristic::Euclidean, _) | (_, GoalHeading::Any) => distance(q, &goal).max(lb),
                (Heuristic::DubinsAndObstacle, GoalHeading::Exact) => curve(q, &goal).max(lb),
                (Heuristic::DubinsAndObstacle, GoalHeading::Either) => curve(q, &goal).min(curve(q, &flipped)).max(lb),
            };
            Some(p.heuristic_weight * (h - tol_xy).max(0.0))
        };
        let clearance = p.clearance.filter(|c| c.weight > 0.0);
        let relaxed = options.relaxed();
        let shot = ShotSpec {
            turning_radius_m: rho,
            max_piece_m: 2.0 * res,
            max_chord_error_m: p.max_chord_error_m,
            robot_radius_m: radius,
        };
        let bins = motion.heading_bins;
        let width = grid.width();
        let key_of = |q: &Pose| -> Option<StateKey> {
            let (cx, cy) = grid.world_to_cell(q.x, q.y)?;
            Some(StateKey::new(cx, cy, width, motion.heading_bin(q.theta), bins))
        };

        // 3. Seed the tree with the start.
        let mut tree = SearchTree::default();
        let start_key = key_of(&start).ok_or(PlanError::OutOfBounds { which: "start", x: start.x, y: start.y })?;
        let h0 = heuristic(&start).unwrap_or(f64::INFINITY);
        let id0 = tree.push_node(Node {
            pose: start,
            g: 0.0,
            parent: None,
            action: Steering::Straight,
            direction: Direction::Forward,
            key: start_key,
        });
        tree.best.insert(start_key, (0.0, id0));
        tree.open.push(OpenEntry { f: h0, g: 0.0, node: id0 });
        if budget.exhausted() {
            if options.best_effort {
                return Ok(self.finish_partial(tree, id0, 0, motion, obstacle));
            }
            return Err(budget.timeout(0));
        }

        // The expanded node nearest the goal (by the heuristic), for `best_effort`.
        let mut nearest = (f64::INFINITY, id0);
        let mut expansions: u64 = 0;
        let mut countdown: u32 = 1;
        // 4. Main loop: pop, skip stale, close, maybe shoot, expand.
        while let Some(entry) = tree.open.pop() {
            let node = *tree.node(entry.node);
            if tree.closed.contains(&node.key) || tree.best.get(&node.key).is_some_and(|&(_, id)| id != entry.node) {
                continue;
            }
            tree.closed.insert(node.key);
            expansions += 1;
            if entry.f - entry.g < nearest.0 {
                nearest = (entry.f - entry.g, entry.node);
            }
            if expansions.is_multiple_of(p.budget_check_interval) && budget.exhausted() {
                if options.best_effort {
                    return Ok(self.finish_partial(tree, nearest.1, expansions, motion, obstacle));
                }
                return Err(budget.timeout(expansions));
            }
            if relaxed && options.arrived(&node.pose, &goal) {
                return Ok(self.finish(tree, entry.node, Vec::new(), expansions, motion, obstacle));
            }
            if expansions > p.max_expansions {
                return Err(PlanError::NoPath(format!("gave up after {} expansions", p.max_expansions)));
            }

            // 4a. Analytic expansion, more often near the goal.
            countdown = countdown.saturating_sub(1);
            if countdown == 0 {
                let tail = goal_targets(&node.pose, &goal, options.goal_heading, &curve).iter().find_map(|target| {
                    if reverse {
                        // The cheapest curve under the search's own reverse costs.
                        let w = reeds_shepp::Weights {
                            reverse: p.reverse.penalty,
                            switch_m: p.reverse.switch_penalty_m,
                            arriving_reverse: node.parent.map(|_| node.direction == Direction::Reverse),
                        };
                        reeds_shepp_shot(env, &node.pose, target, &shot, &w)
                    } else {
                        dubins_shot(env, &node.pose, target, &shot).map(|t| t.into_iter().map(|q| (q, Direction::Forward)).collect())
                    }
                });
                if let Some(tail) = tail {
                    return Ok(self.finish(tree, entry.node, tail, expansions, motion, obstacle));
                }
                let h = (entry.f - entry.g) / p.heuristic_weight;
                let every = (h / p.analytic_near_goal_m).floor();
                countdown = if every.is_finite() { (every as u32).clamp(1, p.analytic_interval) } else { p.analytic_interval };
            }

            // 4b. The five primitives (ten with reverse driving).
            let parent_share = node.action.curvature_share();
            for prim in motion.all() {
                let end = geom_end(&node.pose, prim);
                let Some(key) = key_of(&end) else { continue };
                if tree.closed.contains(&key) {
                    continue;
                }
                let share = prim.steering.curvature_share();
                let mut cost = prim.length_m;
                if prim.direction == Direction::Reverse {
                    cost *= p.reverse.penalty;
                }
                if share != 0.0 {
                    cost += prim.length_m * p.non_straight_penalty;
                }
                cost += prim.length_m * p.steering_change_penalty * (share - parent_share).abs();
                if let Some(c) = &clearance {
                    cost += prim.length_m * c.density(env, end.x, end.y, radius);
                }
                // A change of direction (the start may leave either way).
                if node.parent.is_some() && prim.direction != node.direction {
                    cost += p.reverse.switch_penalty_m;
                }
                let g = node.g + cost;
                if tree.best.get(&key).is_some_and(|&(old, _)| old <= g) {
                    continue;
                }
                if !primitive_free(env, &node.pose, prim, radius) {
                    continue;
                }
                let Some(h) = heuristic(&end) else { continue };
                let id = tree.push_node(Node {
                    pose: end,
                    g,
                    parent: Some(entry.node),
                    action: prim.steering,
                    direction: prim.direction,
                    key,
                });
                tree.best.insert(key, (g, id));
                tree.open.push(OpenEntry { f: g + h, g, node: id });
            }
        }
        Err(PlanError::NoPath(format!("search space exhausted after {expansions} expansions")))
    }

    /// Builds the path from the tree chain to `goal_node` and the analytic tail (each pose
    /// with the direction driven to reach it).
    fn finish(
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
}

impl HybridAstar {
    /// The path to `node` (the budget ran out), flagged partial.
    fn finish_partial(&self, tree: SearchTree, node: NodeId, expansions: u64, motion: MotionTable, obstacle: ObstacleHeuristic) -> SearchOutcome {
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

/// The goal poses an analytic shot from `from` aims at, nearest (by `curve`) first.
pub(crate) fn goal_targets(from: &Pose, goal: &Pose, mode: GoalHeading, curve: &dyn Fn(&Pose, &Pose) -> f64) -> Vec<Pose> {
    let at = |theta: f64| Pose::new(goal.x, goal.y, crate::geom::wrap_angle(theta));
    let mut targets = match mode {
        GoalHeading::Exact => return vec![*goal],
        GoalHeading::Either => vec![*goal, at(goal.theta + std::f64::consts::PI)],
        GoalHeading::Any => {
            let bearing = (goal.y - from.y).atan2(goal.x - from.x);
            let mut v: Vec<Pose> = (0..8).map(|k| at(bearing + k as f64 * std::f64::consts::FRAC_PI_4)).collect();
            v.push(*goal);
            v
        }
    };
    let mut keyed: Vec<(f64, Pose)> = targets.drain(..).map(|t| (curve(from, &t), t)).collect();
    keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
    keyed.into_iter().take(3).map(|k| k.1).collect()
}

/// The end pose of primitive `prim` from `from` (the same value as its last chord pose).
fn geom_end(from: &Pose, prim: &Primitive) -> Pose {
    let s = if prim.direction == Direction::Reverse { -prim.length_m } else { prim.length_m };
    crate::geom::drive_arc(from, prim.curvature, s)
}

/// Whether every chord piece of `prim` driven from `from` is free for a disc of `radius`.
fn primitive_free(env: &Env, from: &Pose, prim: &Primitive, radius: f64) -> bool {
    let mut prev = *from;
    for q in MotionTable::chord_poses(from, prim) {
        if !env.segment_free(prev.x, prev.y, q.x, q.y, radius) {
            return false;
        }
        prev = q;
    }
    true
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
mod tests {
    use super::*;
    use crate::grid::{generate, OccupancyGrid};
    use crate::path_check::{check_path, PathContract};
    use crate::search::RobotModel;
    use std::f64::consts::{FRAC_PI_2, PI};
    use std::sync::Arc;

    const ROBOT: RobotModel = RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 };

    fn problem(start: Pose, goal: Pose) -> Problem {
        Problem { start, goal, robot: ROBOT }
    }

    fn env_of(grid: OccupancyGrid) -> Env {
        Env::new(Arc::new(grid), false)
    }

    /// A 10 x 8 m room at 0.1 m with `walls` (cell rectangles `x0, y0, x1, y1`, exclusive).
    fn room(walls: &[(usize, usize, usize, usize)]) -> OccupancyGrid {
        let mut g = OccupancyGrid::free(100, 80, 0.1, (0.0, 0.0)).unwrap();
        for &(x0, y0, x1, y1) in walls {
            for cy in y0..y1 {
                for cx in x0..x1 {
                    g.set(cx, cy, 100);
                }
            }
        }
        g
    }

    /// Plans and checks the result against the path contract with the independent checker.
    fn plan_and_check(planner: &HybridAstar, grid: &OccupancyGrid, pb: &Problem) -> SearchOutcome {
        let env = env_of(grid.clone());
        let out = planner.search(pb, &env, &Budget::unlimited()).unwrap_or_else(|e| panic!("no plan: {e}"));
        let sol = &out.solution;
        let contract = PathContract {
            start: pb.start,
            goal: pb.goal,
            goal_tolerance_m: 1e-6,
            goal_heading_tolerance_rad: Some(1e-6),
            radius_m: pb.robot.radius_m,
            max_step_m: 2.0 * grid.resolution(),
            max_curvature: Some(1.0 / pb.robot.min_turning_radius_m),
            allow_unknown: false,
        };
        check_path(grid, &sol.path, &contract).unwrap_or_else(|e| panic!("contract: {e}"));
        assert_eq!(sol.path.first(), Some(&pb.start));
        assert_eq!(sol.path.last(), Some(&pb.goal));
        assert!((sol.length_m - path_length(&sol.path)).abs() < 1e-9);
        assert!(sol.length_m >= distance(&pb.start, &pb.goal) - 1e-9);
        // Every segment also passes the planner's own check.
        assert_eq!(env.first_blocked_segment(&sol.path, pb.robot.radius_m), None);
        out
    }

    #[test]
    fn crosses_an_empty_room_with_a_turn() {
        let pb = problem(Pose::new(1.0, 1.0, 0.0), Pose::new(8.0, 6.0, FRAC_PI_2));
        let out = plan_and_check(&HybridAstar::default(), &room(&[]), &pb);
        // A free room: the first analytic shot already succeeds.
        assert_eq!(out.solution.expansions, 1);
    }

    #[test]
    fn goes_around_a_wall_through_its_gap() {
        // A wall across the room at x = 5 m with a 2.5 m gap at the top.
        let grid = room(&[(48, 0, 52, 55)]);
        let pb = problem(Pose::new(2.0, 2.0, 0.0), Pose::new(8.0, 2.0, 0.0));
        for heuristic in [Heuristic::DubinsAndObstacle, Heuristic::Euclidean] {
            let planner = HybridAstar::new(HybridAstarParams { heuristic, ..Default::default() });
            let out = plan_and_check(&planner, &grid, &pb);
            assert!(out.solution.path.iter().any(|q| q.y > 5.5), "must pass through the gap");
            assert!(out.solution.expansions > 1);
        }
    }

    #[test]
    fn the_kept_tree_is_consistent() {
        let grid = room(&[(48, 0, 52, 55)]);
        let pb = problem(Pose::new(2.0, 2.0, 0.0), Pose::new(8.0, 2.0, 0.0));
        let out = plan_and_check(&HybridAstar::default(), &grid, &pb);
        let t = &out.tree;
        assert_eq!(t.closed.len() as u64, out.solution.expansions);
        assert!(!t.open.is_empty());
        let chain = out.path_nodes();
        assert_eq!(chain[0], NodeId(0));
        assert_eq!(t.node(chain[0]).pose, pb.start);
        for w in chain.windows(2) {
            let (a, b) = (t.node(w[0]), t.node(w[1]));
            assert_eq!(b.parent, Some(w[0]));
            assert!(b.g > a.g);
            assert_eq!(t.best[&b.key].0, b.g);
        }
        assert_eq!(out.tail.last(), Some(&pb.goal));
    }

    #[test]
    fn a_walled_off_goal_is_no_path_before_any_search() {
        // A closed box around the goal.
        let grid = room(&[(60, 20, 90, 23), (60, 50, 90, 53), (60, 20, 63, 53), (87, 20, 90, 53)]);
        let pb = problem(Pose::new(2.0, 2.0, 0.0), Pose::new(75.0 * 0.1, 3.6, 0.0));
        let planner = HybridAstar::new(HybridAstarParams { max_expansions: 1, ..Default::default() });
        match planner.plan(&pb, &env_of(grid), &Budget::unlimited()) {
            Err(PlanError::NoPath(m)) => assert!(m.contains("not connected"), "{m}"),
            other => panic!("expected no_path, got {other:?}"),
        }
    }

    #[test]
    fn a_gap_too_narrow_for_the_disc_is_no_path() {
        // A wall across the room with a 0.5 m gap: too narrow for a 0.6 m disc.
        let grid = room(&[(48, 0, 52, 40), (48, 45, 52, 80)]);
        let pb = problem(Pose::new(2.0, 2.0, 0.0), Pose::new(8.0, 2.0, 0.0));
        let planner = HybridAstar::new(HybridAstarParams { max_expansions: 1, ..Default::default() });
        assert!(matches!(planner.plan(&pb, &env_of(grid), &Budget::unlimited()), Err(PlanError::NoPath(_))));
    }

    #[test]
    fn the_expansion_cap_is_no_path() {
        let grid = room(&[(48, 0, 52, 55)]);
        let pb = problem(Pose::new(2.0, 2.0, 0.0), Pose::new(8.0, 2.0, 0.0));
        let planner = HybridAstar::new(HybridAstarParams { max_expansions: 5, ..Default::default() });
        match planner.plan(&pb, &env_of(grid), &Budget::unlimited()) {
            Err(PlanError::NoPath(m)) => assert!(m.contains("gave up"), "{m}"),
            other => panic!("expected no_path, got {other:?}"),
        }
    }

    #[test]
    fn endpoint_errors() {
        let grid = room(&[(40, 40, 50, 50)]);
        let env = env_of(grid);
        let p = HybridAstar::default();
        let b = Budget::unlimited();
        let free = Pose::new(1.0, 1.0, 0.0);
        let r = p.plan(&problem(Pose::new(4.5, 4.5, 0.0), free), &env, &b);
        assert!(matches!(r, Err(PlanError::StartBlocked { .. })), "{r:?}");
        // Free cell but the disc touches the block.
        let r = p.plan(&problem(free, Pose::new(3.85, 4.5, 0.0)), &env, &b);
        assert!(matches!(r, Err(PlanError::GoalBlocked { .. })), "{r:?}");
        let r = p.plan(&problem(Pose::new(-1.0, 1.0, 0.0), free), &env, &b);
        assert!(matches!(r, Err(PlanError::OutOfBounds { which: "start", .. })), "{r:?}");
        let r = p.plan(&problem(free, Pose::new(1.0, 8.5, 0.0)), &env, &b);
        assert!(matches!(r, Err(PlanError::OutOfBounds { which: "goal", .. })), "{r:?}");
        let bad = Problem { robot: RobotModel { radius_m: 0.3, min_turning_radius_m: 0.0 }, ..problem(free, Pose::new(5.0, 1.0, 0.0)) };
        assert!(matches!(p.plan(&bad, &env, &b), Err(PlanError::Invalid(_))));
    }

    #[test]
    fn a_tiny_time_limit_on_a_big_problem_times_out() {
        let w = generate::maze(1);
        let env = env_of(w.grid.clone());
        let pb = problem(w.start, w.goal);
        let p = HybridAstar::default();
        match p.plan(&pb, &env, &Budget::with_time_limit(0.0)) {
            Err(PlanError::Timeout { expansions, .. }) => assert_eq!(expansions, 0),
            other => panic!("expected timeout, got {other:?}"),
        }
        // A cancel flag set mid-search is seen at the next poll.
        let flag = Arc::new(std::sync::atomic::AtomicBool::new(false));
        // Plain A* with the Euclidean heuristic needs seconds here: the flag comes first.
        let slow = HybridAstar::new(HybridAstarParams {
            heuristic: Heuristic::Euclidean,
            heuristic_weight: 1.0,
            primitive_length_m: None,
            budget_check_interval: 64,
            ..Default::default()
        });
        let budget = Budget::unlimited().with_cancel(flag.clone());
        let setter = std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(300));
            flag.store(true, std::sync::atomic::Ordering::Relaxed);
        });
        let r = slow.plan(&pb, &env, &budget);
        setter.join().unwrap();
        match r {
            Err(PlanError::Timeout { expansions, .. }) => assert!(expansions >= 64 && expansions % 64 == 0),
            other => panic!("expected timeout, got {:?}", other.map(|s| s.expansions)),
        }
    }

    #[test]
    fn solves_generated_mazes_and_warehouses() {
        for seed in 0..3 {
            for w in [generate::maze(seed), generate::warehouse(seed)] {
                let pb = problem(w.start, w.goal);
                let out = plan_and_check(&HybridAstar::default(), &w.grid, &pb);
                assert!(out.solution.length_m < 3.0 * distance(&w.start, &w.goal), "{}", out.solution.length_m);
            }
        }
    }

    #[test]
    fn euclidean_heuristic_solves_a_warehouse() {
        let w = generate::warehouse(0);
        let planner = HybridAstar::new(HybridAstarParams { heuristic: Heuristic::Euclidean, ..Default::default() });
        plan_and_check(&planner, &w.grid, &problem(w.start, w.goal));
    }

    #[test]
    fn start_equal_to_goal_is_a_one_segment_path() {
        let pose = Pose::new(3.0, 3.0, PI / 3.0);
        let out = plan_and_check(&HybridAstar::default(), &room(&[]), &problem(pose, pose));
        assert!(out.solution.length_m < 1e-9);
    }
}
