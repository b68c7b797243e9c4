//! RRT and RRT\* baselines for the same car (the paper's comparison, Tables III-IV).
//!
//! Both grow a tree from the start with Dubins curves at the robot's minimum turning radius
//! (LaValle 1998; Karaman and Frazzoli 2011), seeded so runs repeat. Each sample is a pose
//! drawn uniformly over the map's free cells with a random heading (or the goal, with
//! probability `goal_bias`); nearest nodes come from a kiddo k-d tree (not a linear scan);
//! every chord piece is checked with [`Env::segment_free`] (the same check and path contract
//! as Hybrid-A\*); after each new node, a Dubins shot to the goal pose is tried.
//!
//! **RRT** ([`Extension::Steer`], the default) is LaValle's: the node nearest the sample in
//! the Dubins metric (the shortest Dubins curve among its `k_nearest` Euclidean neighbours,
//! which bound the metric from below) drives that curve toward the sample for at most
//! `step_m`, and the new node is where the step ends. Its defaults are OMPL's (range 0.2 x
//! the maximum extent, goal bias 0.05), so that "our RRT" is the reference RRT on our maps:
//! first paths of 95.5 / 84.3 m on the case-study maze / warehouse (20 seeds,
//! `examples/rrt_variants`) against OMPL RRT's 98.2 / 81.6 m (10 seeds, bench/ompl/README.md).
//! It stops at the first path.
//! [`Extension::CheapestOfK`] keeps a strengthened variant (the
//! cheapest of the k nearest as the parent of a full curve), reported beside it.
//!
//! **RRT\*** pulls the sample to within `step_m` (4 m) of its nearest node, picks the
//! cheapest parent among the nodes within `r(n) = min(gamma * (ln n / n)^(1/2), step_m)`,
//! rewires them through the new node when cheaper, and keeps improving the best path until
//! its budget (time limit or `max_samples`) runs out. `expansions` counts samples drawn.
//!
//! A new node closer than [`SAME_POINT_M`] to a node of the tree is not added (the sample
//! counts, the tree stays as it was): steering the same node toward the same sample (the
//! goal, drawn with `goal_bias`) lands on the same point every time, and the k-d tree holds
//! at most 32 items at one point.
use super::hybrid_astar::analytic::{dubins_shot, dubins_steer, ShotSpec};
use super::hybrid_astar::heuristic::dubins_distance as dubins_length;
use super::{check_endpoints, Budget, GoalHeading, PlanOptions, Planner, Problem, Solution};
use crate::collision::Env;
use crate::error::PlanError;
use crate::geom::{path_length, Pose};
use kiddo::{KdTree, SquaredEuclidean};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Parameters shared by RRT and RRT\*.
#[derive(Debug, Clone, PartialEq)]
pub struct RrtParams {
    /// Seed of the sampler. Default 0.
    pub seed: u64,
    /// Probability of sampling the goal. Default 0.05 for RRT (OMPL's), 0.1 for RRT\*.
    pub goal_bias: f64,
    /// Longest reach of one extension, metres (RRT: along the Dubins curve; RRT\*: straight
    /// line to the pulled sample, and the cap of the rewiring radius). `None`: OMPL's default
    /// range, 0.2 x the map's maximum extent ([`ompl_default_range`]). Default `None` for RRT,
    /// 4 m for RRT\*.
    pub step_m: Option<f64>,
    /// Euclidean neighbours (k-d tree) among which the extension's node is chosen. Default 8.
    pub k_nearest: usize,
    /// How plain RRT extends its tree (RRT\* always chooses its parent and rewires).
    pub extension: Extension,
    /// Samples before giving up (RRT) or stopping (RRT\*). Default 50 000 for RRT, 4 000 for RRT\*.
    pub max_samples: u64,
    /// RRT\* rewiring constant `gamma` (metres); default 30, above Karaman and Frazzoli's
    /// bound `2*(1+1/d)^(1/d)*(free area/pi)^(1/d)` for d = 2 on the paper-sized maps.
    pub gamma: f64,
}

/// How plain RRT grows its tree toward a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Extension {
    /// LaValle's RRT (the default): the node nearest the sample in the Dubins metric (the
    /// shortest of the `k_nearest` Euclidean neighbours' Dubins curves to it) drives that
    /// curve for at most `step_m`; the new node is where the step ends. OMPL's RRT does the
    /// same with its range.
    #[default]
    Steer,
    /// A strengthened RRT: the sample, pulled to within
    /// `step_m` of its nearest node, is reached by a full Dubins curve from the cheapest
    /// (cost-to-come plus curve length) of the `k_nearest` neighbours: RRT\*'s choose-parent
    /// step without its rewiring. Its first paths are 10-12% shorter than LaValle's with
    /// OMPL's defaults on the case-study maps (`examples/rrt_variants`).
    CheapestOfK,
}

impl Default for RrtParams {
    fn default() -> Self {
        RrtParams { seed: 0, goal_bias: 0.05, step_m: None, k_nearest: 8, extension: Extension::Steer, max_samples: 50_000, gamma: 30.0 }
    }
}

/// OMPL's default range of RRT and RRT\* (`0.2 * maximumExtent`): for its SE(2) and Dubins
/// spaces the extent is the bounds' diagonal plus 0.5 * pi (SO(2) at weight 0.5). 13.1 m on
/// the 50 x 40 m case-study maps.
pub fn ompl_default_range(env: &Env) -> f64 {
    let (ox, oy) = env.grid().origin();
    let (fx, fy) = env.grid().far_corner();
    0.2 * ((fx - ox).hypot(fy - oy) + 0.5 * std::f64::consts::PI)
}

/// Plain RRT: the first path found.
#[derive(Debug, Clone, Default)]
pub struct Rrt {
    /// Parameters.
    pub params: RrtParams,
}

/// RRT\*: asymptotically optimal, improves until the budget runs out.
#[derive(Debug, Clone)]
pub struct RrtStar {
    /// Parameters.
    pub params: RrtParams,
}

impl Default for RrtStar {
    fn default() -> Self {
        RrtStar { params: RrtParams { goal_bias: 0.1, step_m: Some(4.0), max_samples: 4_000, ..RrtParams::default() } }
    }
}

struct TreeNode {
    pose: Pose,
    parent: Option<usize>,
    cost: f64,
    /// Poses from the parent (exclusive) to this node (inclusive).
    edge: Vec<Pose>,
}


/// Two tree nodes closer than this, metres, are one point: the second is not added.
pub const SAME_POINT_M: f64 = 1e-9;

struct Grower {
    spec: ShotSpec,
    nodes: Vec<TreeNode>,
    index: KdTree<f64, 2>,
    children: Vec<Vec<usize>>,
}

impl Grower {
    /// Whether a node of the tree is within [`SAME_POINT_M`] of `(x, y)`.
    fn has_point(&self, x: f64, y: f64) -> bool {
        !self.nodes.is_empty() && self.index.nearest_one::<SquaredEuclidean>(&[x, y]).distance <= SAME_POINT_M * SAME_POINT_M
    }

    fn add(&mut self, node: TreeNode) -> usize {
        let id = self.nodes.len();
        self.index.add(&[node.pose.x, node.pose.y], id as u64);
        if let Some(p) = node.parent {
            self.children[p].push(id);
        }
        self.children.push(Vec::new());
        self.nodes.push(node);
        id
    }

    fn path_to(&self, mut id: usize, tail: &[Pose]) -> Vec<Pose> {
        let mut pieces = vec![tail.to_vec()];
        while let Some(p) = self.nodes[id].parent {
            pieces.push(self.nodes[id].edge.clone());
            id = p;
        }
        let mut path = vec![self.nodes[id].pose];
        for piece in pieces.into_iter().rev() {
            path.extend(piece);
        }
        // A node steered onto the goal pose gets the trivial shot `[goal]`: one pose, not two.
        path.dedup();
        path
    }

    /// Re-parents `child` under `parent` with a new edge, propagating the cost change.
    fn rewire(&mut self, child: usize, parent: usize, edge: Vec<Pose>, cost: f64) {
        if let Some(old) = self.nodes[child].parent {
            self.children[old].retain(|c| *c != child);
        }
        self.children[parent].push(child);
        let delta = cost - self.nodes[child].cost;
        self.nodes[child].parent = Some(parent);
        self.nodes[child].edge = edge;
        let mut stack = vec![child];
        while let Some(n) = stack.pop() {
            self.nodes[n].cost += delta;
            stack.extend(self.children[n].iter().copied());
        }
    }
}

fn sample_free(env: &Env, rng: &mut ChaCha8Rng, r: f64) -> Option<Pose> {
    let g = env.grid();
    let (ox, oy) = g.origin();
    let (fx, fy) = g.far_corner();
    for _ in 0..1000 {
        let x = ox + rng.random::<f64>() * (fx - ox);
        let y = oy + rng.random::<f64>() * (fy - oy);
        if env.disc_free(x, y, r) {
            let theta = (rng.random::<f64>() * 2.0 - 1.0) * std::f64::consts::PI;
            return Some(Pose::new(x, y, theta));
        }
    }
    None
}

/// The shot from `from` to the goal under `options`: nothing to add when `from` already
/// counts as arrived, else the first free Dubins curve to an accepted goal heading.
fn goal_shot(env: &Env, from: &Pose, goal: &Pose, spec: &ShotSpec, options: &PlanOptions) -> Option<Vec<Pose>> {
    if options.relaxed() && options.arrived(from, goal) {
        return Some(Vec::new());
    }
    if options.goal_heading == GoalHeading::Exact {
        return dubins_shot(env, from, goal, spec);
    }
    let rho = spec.turning_radius_m;
    super::hybrid_astar::goal_targets(from, goal, options.goal_heading, &|a: &Pose, b: &Pose| dubins_length(a, b, rho))
        .iter()
        .find_map(|t| dubins_shot(env, from, t, spec))
}

fn grow(params: &RrtParams, star: bool, problem: &Problem, env: &Env, budget: &Budget, options: &PlanOptions) -> Result<Solution, PlanError> {
    check_endpoints(problem, env)?;
    let rho = problem.robot.min_turning_radius_m;
    if !(rho.is_finite() && rho > 0.0) {
        return Err(PlanError::Invalid(format!("min turning radius {rho} must be positive")));
    }
    let res = env.grid().resolution();
    let spec = ShotSpec {
        turning_radius_m: rho,
        max_piece_m: 2.0 * res,
        max_chord_error_m: 0.05 * res,
        robot_radius_m: problem.robot.radius_m,
    };
    let (start, goal) = (problem.start, problem.goal);
    let step_m = params.step_m.unwrap_or_else(|| ompl_default_range(env));
    if !(step_m.is_finite() && step_m > 0.0) {
        return Err(PlanError::Invalid(format!("RRT step {step_m} m must be positive")));
    }
    let mut g = Grower { spec, nodes: Vec::new(), index: KdTree::new(), children: Vec::new() };
    g.add(TreeNode { pose: start, parent: None, cost: 0.0, edge: Vec::new() });
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut best: Option<(f64, usize, Vec<Pose>)> = None;
    if let Some(tail) = goal_shot(env, &start, &goal, &g.spec, options) {
        let len = path_length(&[vec![start], tail.clone()].concat());
        best = Some((len, 0, tail));
        if !star {
            return finish(&g, best, 0);
        }
    }
    let mut samples = 0u64;
    while samples < params.max_samples {
        if samples % 64 == 0 && budget.exhausted() {
            if best.is_some() {
                break;
            }
            if options.best_effort {
                // The node nearest the goal, and the path to it.
                let near = g.index.nearest_one::<SquaredEuclidean>(&[goal.x, goal.y]).item as usize;
                let path = g.path_to(near, &[]);
                return Ok(Solution { length_m: path_length(&path), path, expansions: samples, directions: None, partial: true });
            }
            return Err(budget.timeout(samples));
        }
        samples += 1;
        let mut target = if rng.random::<f64>() < params.goal_bias {
            goal
        } else {
            match sample_free(env, &mut rng, problem.robot.radius_m) {
                Some(p) => p,
                None => continue,
            }
        };
        let near = g.index.nearest_n::<SquaredEuclidean>(&[target.x, target.y], params.k_nearest.max(1));
        let Some(closest) = near.first() else { continue };
        let cp = g.nodes[closest.item as usize].pose;
        let d = closest.distance.sqrt();
        if !star && params.extension == Extension::Steer {
            let nearest = near
                .iter()
                .map(|nn| (nn.item as usize, dubins_length(&g.nodes[nn.item as usize].pose, &target, rho)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let Some((from_id, _)) = nearest else { continue };
            let from = g.nodes[from_id].pose;
            let Some(edge) = dubins_steer(env, &from, &target, step_m, &g.spec) else { continue };
            let Some(&end) = edge.last() else { continue };
            if g.has_point(end.x, end.y) {
                continue;
            }
            let cost = g.nodes[from_id].cost + path_length(&[vec![from], edge.clone()].concat());
            let id = g.add(TreeNode { pose: end, parent: Some(from_id), cost, edge });
            if let Some(tail) = goal_shot(env, &end, &goal, &g.spec, options) {
                best = Some((cost + path_length(&[vec![end], tail.clone()].concat()), id, tail));
                break;
            }
            continue;
        }
        if d > step_m {
            let w = step_m / d;
            target.x = cp.x + w * (target.x - cp.x);
            target.y = cp.y + w * (target.y - cp.y);
            if !env.disc_free(target.x, target.y, problem.robot.radius_m) {
                continue;
            }
        }
        if d < 1e-6 {
            continue;
        }
        // Candidate parents: the k nearest (RRT), or everything within the RRT* radius.
        let n = g.nodes.len() as f64;
        let mut candidates: Vec<usize> = near.iter().map(|nn| nn.item as usize).collect();
        if star {
            let radius = (params.gamma * ((n + 1.0).ln() / (n + 1.0)).sqrt()).min(step_m).max(2.0 * rho);
            candidates = g
                .index
                .within::<SquaredEuclidean>(&[target.x, target.y], radius * radius)
                .iter()
                .map(|nn| nn.item as usize)
                .collect();
            if candidates.is_empty() {
                candidates.push(closest.item as usize);
            }
        }
        let mut ranked: Vec<(f64, usize)> = candidates
            .iter()
            .map(|&c| (g.nodes[c].cost + dubins_length(&g.nodes[c].pose, &target, rho), c))
            .filter(|(c, _)| c.is_finite())
            .collect();
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut chosen = None;
        for (cost, parent) in ranked.iter().take(if star { ranked.len() } else { params.k_nearest.max(1) }) {
            if let Some(edge) = dubins_shot(env, &g.nodes[*parent].pose, &target, &g.spec) {
                chosen = Some((*cost, *parent, edge));
                break;
            }
        }
        let Some((cost, parent, edge)) = chosen else { continue };
        if g.has_point(target.x, target.y) {
            continue;
        }
        let id = g.add(TreeNode { pose: target, parent: Some(parent), cost, edge });
        if star {
            for &c in &candidates {
                if c == parent || g.nodes[c].parent.is_none() {
                    continue;
                }
                let via = cost + dubins_length(&target, &g.nodes[c].pose, rho);
                if via + 1e-9 < g.nodes[c].cost && !is_ancestor(&g, c, id) {
                    if let Some(edge) = dubins_shot(env, &target, &g.nodes[c].pose, &g.spec) {
                        g.rewire(c, id, edge, via);
                    }
                }
            }
        }
        let to_goal = match options.goal_heading {
            GoalHeading::Exact => dubins_length(&target, &goal, rho),
            _ => crate::geom::distance(&target, &goal),
        };
        if best.as_ref().is_none_or(|b| cost + to_goal < b.0) {
            if let Some(tail) = goal_shot(env, &target, &goal, &g.spec, options) {
                best = Some((cost + path_length(&[vec![target], tail.clone()].concat()), id, tail));
                if !star {
                    break;
                }
            }
        }
        // Rewiring may have made the best path's node cheaper.
        if let Some(b) = best.as_mut() {
            let tail_len = path_length(&[vec![g.nodes[b.1].pose], b.2.clone()].concat());
            b.0 = g.nodes[b.1].cost + tail_len;
        }
    }
    finish(&g, best, samples)
}

fn is_ancestor(g: &Grower, maybe_ancestor: usize, mut node: usize) -> bool {
    while let Some(p) = g.nodes[node].parent {
        if p == maybe_ancestor {
            return true;
        }
        node = p;
    }
    false
}

fn finish(g: &Grower, best: Option<(f64, usize, Vec<Pose>)>, samples: u64) -> Result<Solution, PlanError> {
    match best {
        Some((_, id, tail)) => {
            let path = g.path_to(id, &tail);
            Ok(Solution { length_m: path_length(&path), path, expansions: samples, directions: None, partial: false })
        }
        None => Err(PlanError::NoPath(format!("no path after {samples} samples"))),
    }
}

impl Planner for Rrt {
    fn name(&self) -> &'static str {
        "rrt"
    }
    fn plan_with(&self, problem: &Problem, env: &Env, budget: &Budget, options: &PlanOptions) -> Result<Solution, PlanError> {
        grow(&self.params, false, problem, env, budget, options)
    }
}

impl Planner for RrtStar {
    fn name(&self) -> &'static str {
        "rrt_star"
    }
    fn plan_with(&self, problem: &Problem, env: &Env, budget: &Budget, options: &PlanOptions) -> Result<Solution, PlanError> {
        grow(&self.params, true, problem, env, budget, options)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::OccupancyGrid;
    use crate::path_check::{check_path, PathContract};
    use crate::search::RobotModel;
    use std::sync::Arc;

    fn walled() -> Env {
        // 20 x 12 m at 0.2 m, a wall across the middle with a gap at the top.
        let mut g = OccupancyGrid::free(100, 60, 0.2, (0.0, 0.0)).unwrap();
        for cy in 0..45 {
            for cx in 48..52 {
                g.set(cx, cy, 100);
            }
        }
        Env::new(Arc::new(g), false)
    }

    fn problem() -> Problem {
        Problem {
            start: Pose::new(3.0, 3.0, 0.0),
            goal: Pose::new(17.0, 3.0, 0.0),
            robot: RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 },
        }
    }

    fn contract(p: &Problem) -> PathContract {
        PathContract {
            start: p.start,
            goal: p.goal,
            goal_tolerance_m: 1e-6,
            goal_heading_tolerance_rad: Some(1e-6),
            radius_m: p.robot.radius_m,
            max_step_m: 0.4,
            max_curvature: Some(1.0),
            allow_unknown: false,
        }
    }

    #[test]
    fn rrt_and_rrt_star_find_drivable_paths_around_a_wall() {
        let env = walled();
        let p = problem();
        let a = Rrt::default().plan(&p, &env, &Budget::with_time_limit(10.0)).unwrap();
        check_path(env.grid(), &a.path, &contract(&p)).unwrap();
        let b = RrtStar::default().plan(&p, &env, &Budget::with_time_limit(10.0)).unwrap();
        check_path(env.grid(), &b.path, &contract(&p)).unwrap();
        // The detour over the wall's gap is at least 2 * sqrt(7^2 + 6^2) = 18.4 m.
        assert!(a.length_m > 18.0 && b.length_m > 18.0);
        assert!(a.path.windows(2).chain(b.path.windows(2)).all(|w| w[0] != w[1]), "a pose repeated");
    }

    #[test]
    fn the_strengthened_variant_also_finds_drivable_paths() {
        let env = walled();
        let p = problem();
        let params = RrtParams { extension: Extension::CheapestOfK, step_m: Some(4.0), goal_bias: 0.1, ..RrtParams::default() };
        let a = Rrt { params }.plan(&p, &env, &Budget::with_time_limit(10.0)).unwrap();
        check_path(env.grid(), &a.path, &contract(&p)).unwrap();
        assert!(a.length_m > 18.0);
    }

    #[test]
    fn the_default_range_is_ompls_and_a_bad_step_is_refused() {
        let g = OccupancyGrid::free(500, 400, 0.1, (0.0, 0.0)).unwrap();
        let env = Env::new(Arc::new(g), false);
        // 0.2 * (sqrt(50^2 + 40^2) + pi / 2) = 13.12 m: the 13.1 m OMPL reports on these maps.
        assert!((ompl_default_range(&env) - 13.12).abs() < 0.01);
        let bad = Rrt { params: RrtParams { step_m: Some(0.0), ..RrtParams::default() } };
        assert!(matches!(bad.plan(&problem(), &walled(), &Budget::unlimited()), Err(PlanError::Invalid(_))));
    }

    #[test]
    fn the_same_seed_gives_the_same_path() {
        let env = walled();
        let p = problem();
        let a = Rrt::default().plan(&p, &env, &Budget::unlimited()).unwrap();
        let b = Rrt::default().plan(&p, &env, &Budget::unlimited()).unwrap();
        assert_eq!(a.path, b.path);
        let other = Rrt { params: RrtParams { seed: 7, ..RrtParams::default() } };
        let c = other.plan(&p, &env, &Budget::unlimited()).unwrap();
        assert_ne!(a.path, c.path);
    }

    #[test]
    fn rrt_star_improves_on_rrt_with_more_samples() {
        let env = walled();
        let p = problem();
        let mut rrt_total = 0.0;
        let mut star_total = 0.0;
        for seed in 0..4 {
            let params = RrtParams { seed, ..RrtParams::default() };
            rrt_total += Rrt { params: params.clone() }.plan(&p, &env, &Budget::unlimited()).unwrap().length_m;
            let sp = RrtParams { seed, max_samples: 3000, ..RrtStar::default().params };
            star_total += RrtStar { params: sp }.plan(&p, &env, &Budget::unlimited()).unwrap().length_m;
        }
        assert!(star_total < rrt_total, "RRT* {star_total} vs RRT {rrt_total}");
    }

    #[test]
    fn the_demo_query_that_steered_onto_one_point_33_times_plans() {
        // `planner-service plan --map maps/demo.yaml --start 0.5,-1.25,0 --goal 3.5,1.25,0
        // --planner rrt`: the goal-biased steer from one node ended on the same point over
        // and over until the k-d tree's leaf overflowed (a panic inside kiddo).
        let grid = crate::grid::load::load_map(concat!(env!("CARGO_MANIFEST_DIR"), "/../maps/demo.yaml")).unwrap();
        let env = Env::new(Arc::new(grid), false);
        let p = Problem { start: Pose::new(0.5, -1.25, 0.0), goal: Pose::new(3.5, 1.25, 0.0), robot: RobotModel::default() };
        match Rrt::default().plan(&p, &env, &Budget::with_time_limit(10.0)) {
            Ok(sol) => check_path(env.grid(), &sol.path, &PathContract { max_step_m: 0.5, ..contract(&p) }).unwrap(),
            Err(e) => assert!(matches!(e, PlanError::NoPath(_) | PlanError::Timeout { .. }), "{e:?}"),
        }
        for extension in [Extension::Steer, Extension::CheapestOfK] {
            for seed in 0..8 {
                let rrt = Rrt { params: RrtParams { seed, extension, max_samples: 5000, ..RrtParams::default() } };
                let _ = rrt.plan(&p, &env, &Budget::with_time_limit(5.0));
            }
        }
    }

    #[test]
    fn an_unreachable_goal_is_no_path_not_a_hang() {
        let mut g = OccupancyGrid::free(60, 60, 0.2, (0.0, 0.0)).unwrap();
        for cy in 0..60 {
            g.set(30, cy, 100);
        }
        let env = Env::new(Arc::new(g), false);
        let p = Problem { start: Pose::new(2.0, 6.0, 0.0), goal: Pose::new(10.0, 6.0, 0.0), ..problem() };
        let rrt = Rrt { params: RrtParams { max_samples: 2000, ..RrtParams::default() } };
        assert!(matches!(rrt.plan(&p, &env, &Budget::unlimited()), Err(PlanError::NoPath(_))));
    }
}
