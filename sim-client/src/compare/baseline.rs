//! One global-plan baseline attempt (protocol `global`): the service's own RRT or RRT\*
//! (`nomopp_planning::search::rrt`, the parameters `planner: "rrt"` / `"rrt_star"` get,
//! except RRT\*'s sample cap: by default lifted, so that RRT\* improves until the time limit,
//! as an anytime planner given the same budget as a plan request) with the iteration's seed,
//! from the iteration's start to the goal on the scenario's static map, timed around `plan`
//! exactly as the service times `planning_time_s`.
//!
//! A returned path counts as a success only if it also passes
//! [`nomopp_planning::path_check::check_path`] (independent geometry) at the radius it was
//! planned for: start and goal poses, steps of at most `2*resolution`, the disc off every
//! blocked cell, curvature within `1/min_turning_radius`.
use super::{Iteration, Method};
use nomopp_proto::msg::Pose;
use nomopp_planning::path_check::{check_path, PathContract};
use nomopp_planning::search::rrt::{Rrt, RrtParams, RrtStar};
use nomopp_planning::{Budget, Env, Planner, Problem, RobotModel};
use std::time::Instant;

/// What one attempt needs.
#[derive(Debug, Clone)]
pub struct Job {
    /// Scenario name (for the record).
    pub scenario: String,
    /// The static map with its distance field.
    pub env: Env,
    /// [`Method::Rrt`] or [`Method::RrtStar`].
    pub method: Method,
    /// Iteration number.
    pub iteration: u32,
    /// The sampler's seed.
    pub seed: u64,
    /// Start pose (NO-MOPP's iteration's start).
    pub start: Pose,
    /// Goal pose.
    pub goal: Pose,
    /// The robot as planned for (radius including the plan margin).
    pub robot: RobotModel,
    /// Planning time limit, seconds.
    pub time_limit_s: f64,
    /// RRT\*'s sample cap; `None`: no cap, the time limit stops it (RRT stops at its first
    /// path and keeps its default cap).
    pub rrt_star_max_samples: Option<u64>,
}

/// The planner of `method` with sampler seed `seed` (and, for RRT\*, sample cap
/// `star_cap`, `None` for none); `None` for NO-MOPP (not a baseline).
pub fn planner(method: Method, seed: u64, star_cap: Option<u64>) -> Option<Box<dyn Planner>> {
    match method {
        Method::Rrt => Some(Box::new(Rrt { params: RrtParams { seed, ..Rrt::default().params } })),
        Method::RrtStar => Some(Box::new(RrtStar {
            params: RrtParams { seed, max_samples: star_cap.unwrap_or(u64::MAX), ..RrtStar::default().params },
        })),
        Method::NoMopp => None,
    }
}

/// Plans once and records the attempt. Never fails: a planner error is a failed iteration.
pub fn attempt(job: &Job) -> Iteration {
    let mut it = Iteration {
        scenario: job.scenario.clone(),
        method: job.method,
        iteration: job.iteration,
        seed: job.seed,
        start: job.start,
        direct_distance_m: (job.goal.x - job.start.x).hypot(job.goal.y - job.start.y),
        reached_goal: false,
        success: false,
        path_length_m: 0.0,
        global_path_length_m: 0.0,
        execution_time_s: 0.0,
        global_planning_time_s: 0.0,
        replanning_time_s: 0.0,
        drive_time_s: None,
        collisions: 0,
        replans: 0.0,
        waits: 0.0,
        failure: None,
    };
    let Some(planner) = planner(job.method, job.seed, job.rrt_star_max_samples) else {
        it.failure = Some("NO-MOPP is not a global-plan baseline".into());
        return it;
    };
    let problem = Problem { start: job.start, goal: job.goal, robot: job.robot };
    let budget = Budget::with_time_limit(job.time_limit_s);
    let t0 = Instant::now();
    let result = planner.plan(&problem, &job.env, &budget);
    let spent = t0.elapsed().as_secs_f64();
    it.execution_time_s = spent;
    it.global_planning_time_s = spent;
    match result {
        Ok(sol) => {
            it.reached_goal = true;
            it.path_length_m = sol.length_m;
            it.global_path_length_m = sol.length_m;
            let contract = PathContract {
                max_step_m: 2.0 * job.env.grid().resolution() + 1e-9,
                ..PathContract::car(job.start, job.goal, &job.robot, job.env.grid().resolution()).with_goal_tolerance(1e-3, Some(1e-3))
            };
            match check_path(job.env.grid(), &sol.path, &contract) {
                Ok(()) => it.success = true,
                Err(e) => it.failure = Some(format!("path check: {e}")),
            }
        }
        Err(e) => it.failure = Some(e.to_string()),
    }
    it
}

#[cfg(test)]
mod tests {
    use super::*;
    use nomopp_planning::grid::OccupancyGrid;
    use std::sync::Arc;

    fn job(method: Method, goal_x: f64) -> Job {
        // 12 x 6 m at 0.1 m with a wall across the middle, open at the top.
        let mut g = OccupancyGrid::free(120, 60, 0.1, (0.0, 0.0)).unwrap();
        for cy in 0..40 {
            for cx in 58..62 {
                g.set(cx, cy, 100);
            }
        }
        Job {
            scenario: "t".into(),
            env: Env::new(Arc::new(g), false),
            method,
            iteration: 0,
            seed: 3,
            start: Pose::new(2.0, 2.0, 0.0),
            goal: Pose::new(goal_x, 2.0, 0.0),
            robot: RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 },
            time_limit_s: 1.0,
            rrt_star_max_samples: None,
        }
    }

    #[test]
    fn a_baseline_attempt_records_a_checked_path_and_its_time() {
        for m in [Method::Rrt, Method::RrtStar] {
            let it = attempt(&job(m, 10.0));
            assert!(it.reached_goal && it.success, "{m:?}: {:?}", it.failure);
            // Around the wall: at least twice the diagonal to the gap's corner.
            assert!(it.path_length_m > 2.0 * (4.0f64.hypot(2.2)), "{}", it.path_length_m);
            assert!(it.execution_time_s > 0.0 && it.execution_time_s == it.global_planning_time_s);
        }
    }

    #[test]
    fn a_blocked_goal_is_a_failed_iteration_not_an_error() {
        let it = attempt(&job(Method::Rrt, 6.0));
        assert!(!it.reached_goal && !it.success);
        assert!(it.failure.as_deref().unwrap_or("").contains("goal"), "{:?}", it.failure);
        assert!(attempt(&job(Method::NoMopp, 10.0)).failure.is_some());
    }
}
