//! Tests of the whole planner on small hand-drawn rooms and generated worlds: each path is
//! checked against the path contract by the independent checker.
use super::*;
use crate::collision::Env;
use crate::error::PlanError;
use crate::geom::{distance, path_length, Pose};
use crate::search::{Budget, Planner, Problem};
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
