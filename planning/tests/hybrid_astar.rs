//! Hybrid-A* through the public API: the planner the wire name `hybrid_astar` selects, and
//! properties on random rooms: every returned path meets the path contract (checked by the
//! independent [`check_path`]), failures are only the expected typed ones, and both
//! heuristics stay below the length still to drive along every returned path.
use nomopp_proto::msg::PlannerKind;
use nomopp_planning::collision::Env;
use nomopp_planning::geom::{distance, Pose};
use nomopp_planning::grid::{generate, OccupancyGrid};
use nomopp_planning::path_check::{check_path, PathContract};
use nomopp_planning::search::hybrid_astar::heuristic::dubins_distance;
use nomopp_planning::search::hybrid_astar::{HybridAstar, HybridAstarParams, ObstacleHeuristic};
use nomopp_planning::search::{planner_for, Budget, Planner, Problem, RobotModel};
use nomopp_planning::PlanError;
use proptest::prelude::*;
use std::f64::consts::PI;
use std::sync::Arc;

const ROBOT: RobotModel = RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 };

fn contract(pb: &Problem, res: f64) -> PathContract {
    PathContract::car(pb.start, pb.goal, &pb.robot, res)
}

/// Remaining path length from each pose to the end.
fn remaining(path: &[Pose]) -> Vec<f64> {
    let mut rem = vec![0.0; path.len()];
    for i in (0..path.len().saturating_sub(1)).rev() {
        rem[i] = rem[i + 1] + distance(&path[i], &path[i + 1]);
    }
    rem
}

#[test]
fn the_wire_name_selects_this_planner_and_it_solves_the_maze() {
    let planner = planner_for(PlannerKind::HybridAstar).expect("hybrid_astar is available");
    assert_eq!(planner.name(), "hybrid_astar");
    let w = generate::maze(3);
    let env = Env::new(Arc::new(w.grid.clone()), false);
    let pb = Problem { start: w.start, goal: w.goal, robot: ROBOT };
    let sol = planner.plan(&pb, &env, &Budget::with_time_limit(30.0)).expect("the maze is connected");
    check_path(&w.grid, &sol.path, &contract(&pb, w.grid.resolution())).expect("contract");
}

#[test]
fn heuristics_stay_below_the_remaining_length_on_generated_worlds() {
    for w in [generate::maze(4), generate::warehouse(4)] {
        let env = Env::new(Arc::new(w.grid.clone()), false);
        let pb = Problem { start: w.start, goal: w.goal, robot: ROBOT };
        // Plain A* (weight 1) would take long here; the property holds for any path.
        let sol = HybridAstar::default().plan(&pb, &env, &Budget::unlimited()).expect("connected");
        let h2d = ObstacleHeuristic::new(&env, &w.goal, ROBOT.radius_m, 2);
        for (p, rem) in sol.path.iter().zip(remaining(&sol.path)) {
            let lb = h2d.lower_bound(p.x, p.y).expect("a pose on a found path can reach the goal");
            assert!(lb <= rem + 1e-9, "2-D bound {lb} above remaining {rem} at {p:?}");
            let d = dubins_distance(p, &w.goal, ROBOT.min_turning_radius_m);
            assert!(d <= rem * 1.01 + 1e-6, "Dubins {d} above remaining {rem} at {p:?}");
        }
    }
}

fn room(blocks: &[(usize, usize, usize, usize)]) -> OccupancyGrid {
    let mut g = OccupancyGrid::free(80, 60, 0.1, (0.0, 0.0)).expect("valid");
    for &(x, y, w, h) in blocks {
        for cy in y..(y + h).min(60) {
            for cx in x..(x + w).min(80) {
                g.set(cx, cy, 100);
            }
        }
    }
    g
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_rooms_give_valid_paths_or_typed_failures(
        blocks in proptest::collection::vec((0usize..80, 0usize..60, 1usize..25, 1usize..25), 0..5),
        sx in 0.4f64..7.6, sy in 0.4f64..5.6, st in -PI..PI,
        gx in 0.4f64..7.6, gy in 0.4f64..5.6, gt in -PI..PI,
    ) {
        let grid = room(&blocks);
        let env = Env::new(Arc::new(grid.clone()), false);
        let pb = Problem { start: Pose::new(sx, sy, st), goal: Pose::new(gx, gy, gt), robot: ROBOT };
        let planner = HybridAstar::new(HybridAstarParams { max_expansions: 20_000, ..Default::default() });
        match planner.search(&pb, &env, &Budget::unlimited()) {
            Ok(out) => {
                let sol = &out.solution;
                prop_assert!(check_path(&grid, &sol.path, &contract(&pb, 0.1)).is_ok(),
                    "{:?}", check_path(&grid, &sol.path, &contract(&pb, 0.1)));
                prop_assert_eq!(sol.path.last(), Some(&pb.goal));
                let rem = remaining(&sol.path);
                for (p, r) in sol.path.iter().zip(rem) {
                    let lb = out.obstacle.lower_bound(p.x, p.y);
                    prop_assert!(lb.is_some_and(|lb| lb <= r + 1e-9), "bound {:?} vs {}", lb, r);
                }
            }
            Err(PlanError::StartBlocked { .. } | PlanError::GoalBlocked { .. } | PlanError::NoPath(_)) => {}
            Err(e) => prop_assert!(false, "unexpected failure {e}"),
        }
    }
}
