//! The Hybrid-A* search loop ([`HybridAstar::search_with`]): it checks the query, builds the
//! per-query tables (motion table, 2-D obstacle search, heuristic, state keys), seeds the
//! tree with the start, then pops, skips stale entries, closes, tries the analytic shot and
//! expands the primitives until a shot or the goal tolerance succeeds or the budget, the
//! expansion cap or the open list runs out.
use super::analytic::{dubins_shot, goal_targets, reeds_shepp_shot, ShotSpec};
use super::{heuristic, reeds_shepp};
use super::{Direction, Heuristic, HybridAstar, MotionTable, Node, ObstacleHeuristic, OpenEntry, Primitive, SearchOutcome, SearchTree, StateKey, Steering};
use crate::collision::Env;
use crate::error::PlanError;
use crate::geom::{distance, Pose};
use crate::search::{check_endpoints, Budget, GoalHeading, PlanOptions, Problem};

impl HybridAstar {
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
        self.params.validate()?;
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
