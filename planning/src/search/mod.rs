//! The planners and what they share: the [`Planner`] trait, the [`Problem`] they solve, the
//! [`Budget`] they poll and the [`Solution`] they return (after OMPL's `solve(ptc)` and
//! nav2's typed failures), the goal and time [`PlanOptions`] every planner honours (goal
//! tolerance, goal heading mode, best-effort partial paths), and the mapping of a whole
//! request to a planner ([`planner_for_request`]).
//!
//! Each planner lives in its own module: [`astar`] (8-connected grid A*), [`hybrid_astar`]
//! (the paper's global planner), [`rrt`] (RRT and RRT\* baselines). All use [`crate::collision::Env`] for every check, so all
//! return paths under one contract (see [`crate::path_check`]).
pub mod astar;
pub mod hybrid_astar;
pub mod rrt;

use crate::collision::Env;
use crate::error::PlanError;
use crate::geom::Pose;
pub use nomopp_proto::msg::Direction;
use nomopp_proto::msg::{PlannerKind, ReverseMotion};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The parts of a robot a planner needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotModel {
    /// Disc radius, metres.
    pub radius_m: f64,
    /// Minimum turning radius, metres (ignored by grid A*).
    pub min_turning_radius_m: f64,
}

impl Default for RobotModel {
    fn default() -> Self {
        RobotModel {
            radius_m: nomopp_proto::msg::RobotParams::DEFAULT_RADIUS_M,
            min_turning_radius_m: nomopp_proto::msg::RobotParams::DEFAULT_MIN_TURNING_RADIUS_M,
        }
    }
}

/// One planning query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Problem {
    /// Start pose.
    pub start: Pose,
    /// Goal pose.
    pub goal: Pose,
    /// The robot.
    pub robot: RobotModel,
}

/// When to give up: a deadline and/or a cancel flag, polled every few hundred expansions.
#[derive(Debug, Clone, Default)]
pub struct Budget {
    deadline: Option<Instant>,
    limit_s: Option<f64>,
    cancel: Option<Arc<AtomicBool>>,
}

impl Budget {
    /// No limit at all.
    pub fn unlimited() -> Self {
        Budget::default()
    }
    /// A limit of `limit_s` seconds from now.
    pub fn with_time_limit(limit_s: f64) -> Self {
        let limit_s = limit_s.max(0.0);
        Budget {
            deadline: Some(Instant::now() + Duration::from_secs_f64(limit_s.min(1e9))),
            limit_s: Some(limit_s),
            cancel: None,
        }
    }
    /// Adds a cancel flag: the search stops soon after it is set.
    pub fn with_cancel(mut self, cancel: Arc<AtomicBool>) -> Self {
        self.cancel = Some(cancel);
        self
    }
    /// Whether the budget is spent (deadline passed or cancelled).
    pub fn exhausted(&self) -> bool {
        self.cancel.as_ref().is_some_and(|c| c.load(Ordering::Relaxed))
            || self.deadline.is_some_and(|d| Instant::now() >= d)
    }
    /// The time limit, seconds, if any.
    pub fn limit_s(&self) -> f64 {
        self.limit_s.unwrap_or(f64::INFINITY)
    }
    /// The [`PlanError::Timeout`] to return once exhausted.
    pub fn timeout(&self, expansions: u64) -> PlanError {
        PlanError::Timeout { limit_s: self.limit_s(), expansions }
    }
}

/// A found path.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Poses from start to goal, consecutive ones at most `2*resolution` apart.
    pub path: Vec<Pose>,
    /// Length of `path`, metres.
    pub length_m: f64,
    /// Nodes expanded (popped from the open list) or samples drawn.
    pub expansions: u64,
    /// With reverse driving: one per pose of `path`, the direction driven from it to the
    /// next (the last pose repeats the last segment's). `None`: all forward.
    pub directions: Option<Vec<Direction>>,
    /// The budget ran out under [`PlanOptions::best_effort`]: the path is the best found so
    /// far and ends short of the goal.
    pub partial: bool,
}

pub use nomopp_proto::msg::GoalHeading;

/// Goal and time options of a query; the default is the exact goal pose and a `Timeout`
/// error when the budget runs out.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlanOptions {
    /// The path may end this far from the goal position, metres (0: exactly there).
    pub goal_xy_tolerance_m: f64,
    /// Heading error allowed at the end, radians, against the headings `goal_heading` accepts.
    pub goal_yaw_tolerance_rad: f64,
    /// Which goal headings count.
    pub goal_heading: GoalHeading,
    /// When the budget runs out, return the best path found so far with
    /// [`Solution::partial`] set instead of `Timeout`.
    pub best_effort: bool,
}

impl PlanOptions {
    /// Options from the request's extensions.
    pub fn from_request(ext: &nomopp_proto::msg::PlanRequestExt) -> Self {
        let tol = ext.goal_tolerance.unwrap_or_default();
        PlanOptions {
            goal_xy_tolerance_m: tol.xy_m(),
            goal_yaw_tolerance_rad: tol.yaw_rad(),
            goal_heading: ext.goal_heading.unwrap_or_default(),
            best_effort: ext.best_effort,
        }
    }

    /// Whether `q` counts as arriving at `goal` (position within the tolerance, heading
    /// within the tolerance of an accepted heading).
    pub fn arrived(&self, q: &Pose, goal: &Pose) -> bool {
        crate::geom::distance(q, goal) <= self.goal_xy_tolerance_m + 1e-9 && self.heading_error(q.theta, goal.theta) <= self.goal_yaw_tolerance_rad + 1e-9
    }

    /// Heading error of `theta` against the goal heading `goal_theta` under `goal_heading`.
    pub fn heading_error(&self, theta: f64, goal_theta: f64) -> f64 {
        let e = crate::geom::angle_diff(goal_theta, theta).abs();
        match self.goal_heading {
            GoalHeading::Exact => e,
            GoalHeading::Either => e.min(std::f64::consts::PI - e),
            GoalHeading::Any => 0.0,
        }
    }

    /// Whether any goal other than the exact pose is accepted.
    pub fn relaxed(&self) -> bool {
        self.goal_xy_tolerance_m > 0.0 || self.goal_yaw_tolerance_rad > 0.0 || self.goal_heading != GoalHeading::Exact
    }
}

/// A planner: given a problem, an environment and a budget, a path or a typed failure.
pub trait Planner: Send + Sync {
    /// The wire name (`"astar"`, `"hybrid_astar"`, ...).
    fn name(&self) -> &'static str;
    /// Plans to the exact goal pose.
    ///
    /// # Errors
    /// A [`PlanError`] naming why no path was returned.
    fn plan(&self, problem: &Problem, env: &Env, budget: &Budget) -> Result<Solution, PlanError> {
        self.plan_with(problem, env, budget, &PlanOptions::default())
    }
    /// Plans under goal and time `options`.
    ///
    /// # Errors
    /// A [`PlanError`] naming why no path was returned.
    fn plan_with(&self, problem: &Problem, env: &Env, budget: &Budget, options: &PlanOptions) -> Result<Solution, PlanError>;
}

/// The checks every planner makes first: start and goal inside the map, then clear of
/// blocked cells for the robot's disc.
///
/// # Errors
/// `OutOfBounds`, `StartBlocked` or `GoalBlocked`.
pub fn check_endpoints(problem: &Problem, env: &Env) -> Result<(), PlanError> {
    let g = env.grid();
    for (which, p) in [("start", problem.start), ("goal", problem.goal)] {
        if !g.contains(p.x, p.y) {
            return Err(PlanError::OutOfBounds { which, x: p.x, y: p.y });
        }
    }
    let r = problem.robot.radius_m;
    if !(r.is_finite() && r >= 0.0) {
        return Err(PlanError::Invalid(format!("robot radius {r} must be finite and not negative")));
    }
    let (s, t) = (problem.start, problem.goal);
    if !env.disc_free(s.x, s.y, r) {
        return Err(PlanError::StartBlocked { x: s.x, y: s.y });
    }
    if !env.disc_free(t.x, t.y, r) {
        return Err(PlanError::GoalBlocked { x: t.x, y: t.y });
    }
    Ok(())
}

/// The planner for a wire name and the request's reverse-driving extension
/// ([`nomopp_proto::msg::PlanRequestExt::reverse`]): `hybrid_astar` with reverse driving
/// when it is enabled, otherwise as [`planner_for`].
///
/// # Errors
/// `Invalid` when reverse driving is enabled for a planner other than `hybrid_astar`.
pub fn planner_with(kind: PlannerKind, reverse: Option<&ReverseMotion>) -> Result<Box<dyn Planner>, PlanError> {
    match reverse.filter(|r| r.enabled) {
        None => planner_for(kind),
        Some(r) if kind == PlannerKind::HybridAstar => {
            let params = hybrid_astar::HybridAstarParams {
                reverse: r.into(),
                smooth: Some(hybrid_astar::SmoothParams::default()),
                ..Default::default()
            };
            Ok(Box::new(hybrid_astar::HybridAstar::new(params)))
        }
        Some(_) => Err(PlanError::Invalid(format!("reverse driving is only planned by hybrid_astar, not {kind}"))),
    }
}

/// The planner for a whole request: as [`planner_with`], and for `hybrid_astar` with the
/// request's smoothing switch and clearance preference.
///
/// # Errors
/// `Invalid` for reverse driving or a clearance preference with a planner other than
/// `hybrid_astar`.
pub fn planner_for_request(ext: &nomopp_proto::msg::PlanRequestExt) -> Result<Box<dyn Planner>, PlanError> {
    planner_for_parts(ext.base.planner, ext.reverse.as_ref(), ext.smooth, ext.clearance.as_ref())
}

/// [`planner_for_request`] from the request's parts: the planner, the reverse extension,
/// the smoothing switch and the clearance preference.
///
/// # Errors
/// `Invalid` for reverse driving or a clearance preference with a planner other than
/// `hybrid_astar`.
pub fn planner_for_parts(
    kind: PlannerKind,
    reverse: Option<&nomopp_proto::msg::ReverseMotion>,
    smooth: bool,
    clearance: Option<&nomopp_proto::msg::ClearancePreference>,
) -> Result<Box<dyn Planner>, PlanError> {
    if kind != PlannerKind::HybridAstar {
        if clearance.is_some() {
            return Err(PlanError::Invalid(format!("clearance is only planned by hybrid_astar, not {kind}")));
        }
        return planner_with(kind, reverse);
    }
    let params = hybrid_astar::HybridAstarParams {
        reverse: reverse.filter(|r| r.enabled).map(Into::into).unwrap_or_default(),
        smooth: smooth.then(hybrid_astar::SmoothParams::default),
        clearance: clearance.map(Into::into),
        ..Default::default()
    };
    Ok(Box::new(hybrid_astar::HybridAstar::new(params)))
}

/// The planner for a wire name, with the parameters a request without extensions gets
/// (`hybrid_astar` smoothed).
///
/// # Errors
/// None today; kept fallible for planners a build may leave out.
pub fn planner_for(kind: PlannerKind) -> Result<Box<dyn Planner>, PlanError> {
    match kind {
        PlannerKind::Astar => Ok(Box::new(astar::GridAstar::default())),
        PlannerKind::HybridAstar => Ok(Box::new(hybrid_astar::HybridAstar::smoothed())),
        PlannerKind::Rrt => Ok(Box::new(rrt::Rrt::default())),
        PlannerKind::RrtStar => Ok(Box::new(rrt::RrtStar::default())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::generate;
    use crate::path_check::{check_path, PathContract};
    use std::f64::consts::PI;

    const ROBOT: RobotModel = RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 };

    #[test]
    fn heading_modes_judge_the_arrival() {
        let goal = Pose::new(1.0, 1.0, 0.5);
        let exact = PlanOptions { goal_xy_tolerance_m: 0.2, goal_yaw_tolerance_rad: 0.1, ..Default::default() };
        assert!(exact.arrived(&Pose::new(1.1, 1.0, 0.55), &goal));
        assert!(!exact.arrived(&Pose::new(1.3, 1.0, 0.5), &goal));
        assert!(!exact.arrived(&Pose::new(1.0, 1.0, 0.5 + PI), &goal));
        let either = PlanOptions { goal_heading: GoalHeading::Either, ..exact };
        assert!(either.arrived(&Pose::new(1.0, 1.0, 0.5 - PI + 0.05), &goal));
        assert!(!either.arrived(&Pose::new(1.0, 1.0, 0.5 + PI / 2.0), &goal));
        let any = PlanOptions { goal_heading: GoalHeading::Any, ..exact };
        assert!(any.arrived(&Pose::new(1.0, 1.0, 2.0), &goal));
        assert!(!PlanOptions::default().relaxed() && any.relaxed());
    }

    /// Every planner under a goal tolerance ends within it, passing the checker.
    #[test]
    fn every_planner_honours_a_goal_tolerance() {
        let w = generate::warehouse(1);
        let env = Env::new(std::sync::Arc::new(w.grid.clone()), false);
        let pb = Problem { start: w.start, goal: w.goal, robot: ROBOT };
        let opts = PlanOptions { goal_xy_tolerance_m: 0.8, goal_yaw_tolerance_rad: 0.4, ..Default::default() };
        for kind in [PlannerKind::HybridAstar, PlannerKind::Astar, PlannerKind::Rrt, PlannerKind::RrtStar] {
            let p = planner_for(kind).unwrap();
            let sol = p.plan_with(&pb, &env, &Budget::with_time_limit(10.0), &opts).unwrap_or_else(|e| panic!("{kind}: {e}"));
            assert!(!sol.partial);
            let c = match kind {
                PlannerKind::Astar => PathContract::grid(pb.start, pb.goal, 0.3, 0.1).with_goal_tolerance(0.8, None),
                _ => PathContract::car(pb.start, pb.goal, &ROBOT, 0.1).with_goal_tolerance(0.8, Some(0.4)),
            };
            check_path(&w.grid, &sol.path, &c).unwrap_or_else(|e| panic!("{kind}: {e}"));
        }
    }

    /// Under `best_effort` a spent budget is a partial path from the start, never `Timeout`.
    #[test]
    fn best_effort_returns_partial_paths_in_every_planner() {
        let w = generate::maze(1);
        let env = Env::new(std::sync::Arc::new(w.grid.clone()), false);
        let pb = Problem { start: w.start, goal: w.goal, robot: ROBOT };
        let best = PlanOptions { best_effort: true, ..Default::default() };
        for kind in [PlannerKind::HybridAstar, PlannerKind::Astar, PlannerKind::Rrt, PlannerKind::RrtStar] {
            let p = planner_for(kind).unwrap();
            let r = p.plan(&pb, &env, &Budget::with_time_limit(0.0));
            assert!(matches!(r, Err(PlanError::Timeout { .. })), "{kind}: {r:?}");
            let sol = p.plan_with(&pb, &env, &Budget::with_time_limit(0.0), &best).unwrap_or_else(|e| panic!("{kind}: {e}"));
            assert!(sol.partial, "{kind}");
            assert!(crate::geom::distance(&sol.path[0], &pb.start) < 1e-9, "{kind}");
            let c = match kind {
                PlannerKind::Astar => PathContract::grid(pb.start, pb.goal, 0.3, 0.1),
                _ => PathContract::car(pb.start, pb.goal, &ROBOT, 0.1),
            };
            check_path(&w.grid, &sol.path, &c.with_goal_tolerance(1e3, None)).unwrap_or_else(|e| panic!("{kind}: {e}"));
        }
        // Grid A* gets a few hundred cells before its first poll: its partial path goes
        // somewhere, and ends nearer the goal than the start.
        let sol = planner_for(PlannerKind::Astar).unwrap().plan_with(&pb, &env, &Budget::with_time_limit(0.0), &best).unwrap();
        let end = sol.path.last().unwrap();
        assert!(crate::geom::distance(end, &pb.goal) < crate::geom::distance(&pb.start, &pb.goal));
    }
}
