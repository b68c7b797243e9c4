//! The paper's repair (Algorithm 2, lines 21-32): from the pose where the sub-path starts,
//! take the search's neighbours in order of cost, "the next minimum cost from the open list"
//! (the five steering successors, each possibly driven for a few primitives), keep the first
//! one that is collision free, and join it back to the path with "a minimum turning radius
//! path segment" (the shortest Dubins curve) to the rejoin pose.
//!
//! The successors are exactly the global search's (same [`MotionTable`], same costs), so
//! this is what reusing the stored open list yields, without keeping every plan's search
//! tree alive: their costs are recomputed in microseconds. Each candidate is checked against
//! the static map ([`Env::segment_free`] through the Dubins shot) and against every mover in
//! time (the robot driving it at its speed from `t_from`), with [`first_contact`].
//!
//! It fails where the way round is wider than a few primitives sideways or the Dubins
//! rejoin cuts back through the obstacle, which on the case-study worlds is most of the
//! time (8 detours found in 25 dropped-box cases, bench `repair`); the service therefore
//! uses [`super::window::WindowRepair`]. [`OpenListThenWindow`] (this first, the window
//! search as fallback) is kept for comparison.
use super::window::WindowRepair;
use super::{Repair, RepairProblem};
use crate::collision::Env;
use crate::geom::{path_length, Pose};
use crate::predict::{first_contact, Trajectory};
use crate::search::hybrid_astar::analytic::{dubins_shot, ShotSpec};
use crate::search::hybrid_astar::heuristic::dubins_distance;
use crate::search::hybrid_astar::motion::MotionTable;

/// The paper's open-list repair.
#[derive(Debug, Clone)]
pub struct OpenListRepair {
    /// How many primitives a successor may be driven for before the Dubins rejoin. Default 8.
    pub max_chain: u32,
    /// Primitive arc length, metres (the global planner's default). Default 0.5.
    pub primitive_length_m: f64,
    /// Heading bins (the global planner's default). Default 72.
    pub heading_bins: u32,
    /// Candidates tried (each a Dubins shot) before giving up. Default 40 (all of them).
    pub max_candidates: usize,
}

impl Default for OpenListRepair {
    fn default() -> Self {
        OpenListRepair { max_chain: 8, primitive_length_m: 0.5, heading_bins: 72, max_candidates: 40 }
    }
}

/// Whether the robot driving `sub` from `t_from` at `speed` keeps clear of every mover
/// (discs inflated by `margin`).
pub(crate) fn clear_in_time(sub: &[Pose], problem: &RepairProblem<'_>) -> bool {
    let r = problem.robot.radius_m + problem.clearance_margin_m;
    let me = Trajectory::along_path(sub, 0.0, problem.t_from, problem.speed_mps, r);
    let t_end = problem.t_from + path_length(sub) / problem.speed_mps.max(1e-6);
    problem.movers.iter().all(|m| first_contact(&me, &m.trajectory, problem.t_from, t_end).is_none())
}

impl Repair for OpenListRepair {
    fn repair(&self, env: &Env, problem: &RepairProblem<'_>) -> Option<Vec<Pose>> {
        let res = env.grid().resolution();
        let rho = problem.robot.min_turning_radius_m;
        let table = MotionTable::new(res, rho, self.heading_bins, Some(self.primitive_length_m), 0.002).ok()?;
        let spec = ShotSpec { turning_radius_m: rho, max_piece_m: 2.0 * res, max_chord_error_m: 0.002, robot_radius_m: problem.robot.radius_m };
        // Candidates: each successor driven 1..=max_chain primitives, ranked by
        // g (arc length so far) + h (Dubins distance to the rejoin pose), as A* would.
        let mut candidates: Vec<(f64, Vec<Pose>)> = Vec::new();
        for prim in &table.primitives {
            let mut poses = vec![problem.from];
            let mut free = true;
            for n in 1..=self.max_chain {
                let last = *poses.last()?;
                for p in MotionTable::chord_poses(&last, prim) {
                    let prev = *poses.last()?;
                    if !env.segment_free(prev.x, prev.y, p.x, p.y, problem.robot.radius_m) {
                        free = false;
                        break;
                    }
                    poses.push(p);
                }
                if !free {
                    break;
                }
                let end = *poses.last()?;
                let f = n as f64 * prim.length_m + dubins_distance(&end, &problem.to, rho);
                candidates.push((f, poses.clone()));
            }
        }
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, head) in candidates.into_iter().take(self.max_candidates) {
            let end = *head.last()?;
            let Some(tail) = dubins_shot(env, &end, &problem.to, &spec) else { continue };
            let mut sub = head;
            sub.extend(tail);
            if clear_in_time(&sub, problem) {
                return Some(sub);
            }
        }
        None
    }
}

/// The paper's repair first, the window search where it fails.
#[derive(Debug, Clone, Default)]
pub struct OpenListThenWindow {
    /// First try.
    pub open_list: OpenListRepair,
    /// Fallback.
    pub window: WindowRepair,
}

impl Repair for OpenListThenWindow {
    fn repair(&self, env: &Env, problem: &RepairProblem<'_>) -> Option<Vec<Pose>> {
        self.open_list.repair(env, problem).or_else(|| self.window.repair(env, problem))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::OccupancyGrid;
    use crate::replan::Mover;
    use crate::search::RobotModel;
    use std::sync::Arc;

    fn problem<'a>(movers: &'a [Mover]) -> RepairProblem<'a> {
        RepairProblem {
            from: Pose::new(5.0, 6.0, 0.0),
            to: Pose::new(14.0, 6.0, 0.0),
            t_from: 0.0,
            speed_mps: 1.0,
            robot: RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 },
            movers,
            clearance_margin_m: 0.1,
        }
    }

    #[test]
    fn goes_round_a_box_with_a_sidestep_and_a_dubins_rejoin() {
        let env = Env::new(Arc::new(OccupancyGrid::free(300, 120, 0.1, (0.0, 0.0)).unwrap()), false);
        let movers = [Mover { id: "box".into(), trajectory: Trajectory::stationary(9.5, 6.0, 0.5), needs_sensing: true }];
        let p = problem(&movers);
        let sub = OpenListRepair::default().repair(&env, &p).expect("a detour");
        assert_eq!(sub.first(), Some(&p.from));
        assert_eq!(sub.last(), Some(&p.to));
        let closest = sub.iter().map(|q| (q.x - 9.5).hypot(q.y - 6.0)).fold(f64::INFINITY, f64::min);
        assert!(closest >= 0.8 + 0.1 - 1e-9, "passes {closest} m from the box centre");
        assert!(env.first_blocked_segment(&sub, 0.3).is_none());
    }

    #[test]
    fn fails_where_only_a_wide_detour_exists_and_the_window_search_takes_over() {
        // A wall 8 m long across the way, open only far to the side.
        let mut g = OccupancyGrid::free(300, 200, 0.1, (0.0, 0.0)).unwrap();
        for cy in 20..180 {
            for cx in 95..100 {
                g.set(cx, cy, 100);
            }
        }
        let env = Env::new(Arc::new(g), false);
        let movers: [Mover; 0] = [];
        let p = RepairProblem { from: Pose::new(6.0, 10.0, 0.0), to: Pose::new(13.0, 10.0, 0.0), ..problem(&movers) };
        assert!(OpenListRepair::default().repair(&env, &p).is_none());
        let w = WindowRepair { margin_m: 9.0, time_limit_s: 1.0, ..WindowRepair::default() };
        let both = OpenListThenWindow { window: w, ..Default::default() };
        let sub = both.repair(&env, &p).expect("the window search goes round");
        assert!(env.first_blocked_segment(&sub, 0.3).is_none());
    }
}
