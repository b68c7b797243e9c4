//! Hybrid-A* with reverse driving (the nomopp extension): parking-style scenarios where
//! forward-only driving fails or drives far longer, every produced path checked against
//! the path contract with its directions by the independent checker, and the wiring from
//! the wire's `reverse` options to the planner.
use nomopp_proto::msg::{Direction, PlannerKind, ReverseMotion};
use nomopp_planning::collision::Env;
use nomopp_planning::geom::{distance, Pose};
use nomopp_planning::grid::OccupancyGrid;
use nomopp_planning::path_check::{check_path_with_directions, PathContract};
use nomopp_planning::search::hybrid_astar::reeds_shepp::reeds_shepp_distance;
use nomopp_planning::search::hybrid_astar::{HybridAstar, HybridAstarParams, ReverseParams};
use nomopp_planning::search::{planner_with, Budget, Planner, Problem, RobotModel, Solution};
use nomopp_planning::PlanError;
use std::f64::consts::FRAC_PI_2;
use std::sync::Arc;

const ROBOT: RobotModel = RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 };

fn reverse_planner() -> HybridAstar {
    HybridAstar::new(HybridAstarParams { reverse: ReverseParams { enabled: true, ..Default::default() }, ..Default::default() })
}

/// A 16 x 10 m room at 0.1 m; the part east of x = 9 m is solid except a 1 m wide
/// dead-end bay along y = 5 m, closed at x = 15 m.
fn garage() -> OccupancyGrid {
    let mut g = OccupancyGrid::free(160, 100, 0.1, (0.0, 0.0)).unwrap();
    for cy in 0..100 {
        for cx in 90..160 {
            let in_bay = (45..55).contains(&cy) && cx < 150;
            if !in_bay {
                g.set(cx, cy, 100);
            }
        }
    }
    g
}

/// Checks `sol` against the path contract, directions included, and returns it.
fn checked(grid: &OccupancyGrid, pb: &Problem, sol: Solution) -> Solution {
    let c = PathContract::car(pb.start, pb.goal, &pb.robot, grid.resolution());
    check_path_with_directions(grid, &sol.path, sol.directions.as_deref(), &c).unwrap_or_else(|e| panic!("contract: {e}"));
    if let Some(d) = &sol.directions {
        assert_eq!(d.len(), sol.path.len());
        assert!(d.contains(&Direction::Reverse), "directions are only sent when something is reversed");
    }
    let len: f64 = sol.path.windows(2).map(|w| distance(&w[0], &w[1])).sum();
    assert!((len - sol.length_m).abs() < 1e-9);
    sol
}

#[test]
fn backing_out_of_a_dead_end_bay_needs_reverse() {
    let grid = garage();
    let env = Env::new(Arc::new(grid.clone()), false);
    // Nose in at the end of the bay; the goal is in the room, facing north. The bay is too
    // narrow to turn in (1 m wide, turning radius 1 m).
    let pb = Problem { start: Pose::new(14.0, 5.0, 0.0), goal: Pose::new(4.0, 6.0, FRAC_PI_2), robot: ROBOT };
    let forward = HybridAstar::default().plan(&pb, &env, &Budget::with_time_limit(20.0));
    assert!(matches!(forward, Err(PlanError::NoPath(_))), "forward only: {:?}", forward.map(|s| s.length_m));
    let sol = checked(&grid, &pb, reverse_planner().plan(&pb, &env, &Budget::with_time_limit(20.0)).expect("reverse plans"));
    let d = sol.directions.as_ref().expect("the path reverses");
    // It leaves the bay backward: every pose still inside the bay is driven in reverse.
    for (p, dir) in sol.path.iter().zip(d) {
        if p.x > 9.5 {
            assert_eq!(*dir, Direction::Reverse, "at ({:.2}, {:.2})", p.x, p.y);
        }
    }
    assert!(sol.length_m >= 0.999 * reeds_shepp_distance(&pb.start, &pb.goal, 1.0));
}

#[test]
fn a_goal_just_behind_is_reached_backward_far_shorter() {
    let grid = OccupancyGrid::free(100, 80, 0.1, (0.0, 0.0)).unwrap();
    let env = Env::new(Arc::new(grid.clone()), false);
    let pb = Problem { start: Pose::new(5.0, 4.0, 0.0), goal: Pose::new(3.0, 4.0, 0.0), robot: ROBOT };
    let fwd = checked(&grid, &pb, HybridAstar::default().plan(&pb, &env, &Budget::unlimited()).expect("forward loops round"));
    assert!(fwd.directions.is_none(), "forward-only paths carry no directions");
    let rev = checked(&grid, &pb, reverse_planner().plan(&pb, &env, &Budget::unlimited()).expect("reverse plans"));
    assert!(rev.length_m < 0.5 * fwd.length_m, "reverse {} vs forward {}", rev.length_m, fwd.length_m);
    assert!((rev.length_m - 2.0).abs() < 1e-6, "straight back: {}", rev.length_m);
    assert!(rev.directions.unwrap().iter().all(|d| *d == Direction::Reverse));
}

/// Metres of `sol` driven backward.
fn reversed_m(sol: &Solution) -> f64 {
    let Some(d) = &sol.directions else { return 0.0 };
    sol.path.windows(2).zip(d).filter(|(_, d)| **d == Direction::Reverse).map(|(w, _)| distance(&w[0], &w[1])).sum()
}

#[test]
fn a_high_reverse_penalty_keeps_the_robot_driving_forward() {
    // Goal 2 m behind in a free room: the default penalties back straight up; with
    // backward metres costing 100 times the search and its Reeds-Shepp shot (costed the
    // same way) drive forward round instead.
    let grid = OccupancyGrid::free(100, 80, 0.1, (0.0, 0.0)).unwrap();
    let env = Env::new(Arc::new(grid.clone()), false);
    let pb = Problem { start: Pose::new(5.0, 4.0, 0.0), goal: Pose::new(3.0, 4.0, 0.0), robot: ROBOT };
    let cheap = checked(&grid, &pb, reverse_planner().plan(&pb, &env, &Budget::unlimited()).expect("plans"));
    assert!((reversed_m(&cheap) - 2.0).abs() < 1e-6);
    let planner = HybridAstar::new(HybridAstarParams {
        reverse: ReverseParams { enabled: true, penalty: 100.0, switch_penalty_m: 5.0 },
        ..Default::default()
    });
    let costly = checked(&grid, &pb, planner.plan(&pb, &env, &Budget::unlimited()).expect("plans"));
    assert!(reversed_m(&costly) < 0.1, "{} m backward", reversed_m(&costly));
    assert!(costly.length_m >= 0.999 * reeds_shepp_distance(&pb.start, &pb.goal, 1.0));
}

#[test]
fn the_wire_options_select_reverse_driving() {
    let grid = OccupancyGrid::free(100, 80, 0.1, (0.0, 0.0)).unwrap();
    let env = Env::new(Arc::new(grid.clone()), false);
    let pb = Problem { start: Pose::new(5.0, 4.0, 0.0), goal: Pose::new(3.0, 4.0, 0.0), robot: ROBOT };
    let on = ReverseMotion { enabled: true, ..Default::default() };
    let p = planner_with(PlannerKind::HybridAstar, Some(&on)).unwrap();
    let sol = checked(&grid, &pb, p.plan(&pb, &env, &Budget::unlimited()).unwrap());
    assert!(sol.directions.is_some());
    // Disabled or absent: forward only.
    let off = ReverseMotion { enabled: false, ..on };
    for r in [None, Some(&off)] {
        let p = planner_with(PlannerKind::HybridAstar, r).unwrap();
        assert!(p.plan(&pb, &env, &Budget::unlimited()).unwrap().directions.is_none());
    }
    assert!(matches!(planner_with(PlannerKind::Astar, Some(&on)), Err(PlanError::Invalid(_))));
    // Bad numbers are refused by the planner too, not only at the wire.
    let bad = HybridAstar::new(HybridAstarParams {
        reverse: ReverseParams { enabled: true, penalty: 0.5, switch_penalty_m: 0.0 },
        ..Default::default()
    });
    assert!(matches!(bad.plan(&pb, &env, &Budget::unlimited()), Err(PlanError::Invalid(_))));
}
