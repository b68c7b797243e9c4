//! The robot's own look-ahead before it adopts a new path: it drives the path forward in
//! its head (the same car model and path tracker it really drives with) and refuses a
//! path it cannot join without touching a wall.
//!
//! Why: a Replan is computed from a state the robot has already left. When it arrives late
//! (the robot drove past where the repaired sub-path leaves the old one), joining it means a
//! hard turn from the wrong place, and planner paths pass walls with centimetres to spare.
//! A real robot's controller checks its trajectory against its map before it commits
//! (Nav2's controllers do the same against the costmap); ours does too, against the static
//! map it was given. A refused path makes the robot brake and ask for a new plan from
//! where it is. The check knows nothing of moving obstacles: those are the planner's.
use crate::truth::disc_hits_wall;
use crate::vehicle::{Car, CarParams, Follower, Mode};
use nomopp_planning::grid::OccupancyGrid;

/// Simulated seconds of the look-ahead drive.
pub const LOOKAHEAD_S: f64 = 3.0;

/// Whether the robot, now at `car`, can drive `follower`'s path for `horizon_s` seconds
/// from `now`, in steps of `dt`, without its disc touching a wall. Waits and stops in
/// `follower` count as standing still; the drive ends early at the goal.
pub fn joinable(follower: &Follower, car: &Car, params: &CarParams, grid: &OccupancyGrid, now: f64, horizon_s: f64, dt: f64) -> bool {
    let mut f = follower.clone();
    let mut c = *car;
    let dt = dt.max(1e-3);
    let steps = (horizon_s / dt).ceil() as usize;
    for k in 0..steps {
        let t = now + k as f64 * dt;
        let (v, kappa) = f.command(&c, params, t, dt);
        c.step(params, v, kappa, dt);
        if disc_hits_wall(grid, c.pose.x, c.pose.y, params.radius_m) {
            return false;
        }
        if f.mode == Mode::Done {
            break;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use nomopp_proto::msg::Pose;

    /// A 20 x 6 m room with a wall along y = 4 (cells 0.1 m).
    fn room() -> OccupancyGrid {
        let (w, h) = (200, 60);
        let mut data = vec![0i8; w * h];
        for x in 0..w {
            for y in 40..h {
                data[y * w + x] = 100;
            }
        }
        OccupancyGrid::new(w, h, 0.1, (0.0, 0.0), data).unwrap()
    }

    fn line(y: f64) -> Vec<Pose> {
        (0..150).map(|i| Pose { x: 1.0 + i as f64 * 0.1, y, theta: 0.0 }).collect()
    }

    #[test]
    fn a_path_the_robot_is_on_is_joinable() {
        let g = room();
        let p = CarParams::new(0.3, 1.0, 1.0);
        let car = Car { speed: 1.0, ..Car::at(Pose { x: 1.0, y: 2.0, theta: 0.0 }) };
        let f = Follower::new("p", line(2.0), &car.pose);
        assert!(joinable(&f, &car, &p, &g, 0.0, LOOKAHEAD_S, 0.02));
    }

    #[test]
    fn a_path_that_needs_a_hard_turn_towards_a_wall_is_not() {
        let g = room();
        let p = CarParams::new(0.3, 1.0, 1.0);
        // Heading straight at the wall 1 m away, fast, told to follow a path along it:
        // the turn it needs swings the disc into the wall.
        let car = Car { speed: 1.0, ..Car::at(Pose { x: 3.0, y: 2.9, theta: std::f64::consts::FRAC_PI_2 }) };
        let f = Follower::new("p", line(3.6), &car.pose);
        assert!(!joinable(&f, &car, &p, &g, 0.0, LOOKAHEAD_S, 0.02));
        // The same path from a pose along it is fine: the refusal is about the join.
        let along = Car { speed: 1.0, ..Car::at(Pose { x: 1.0, y: 3.6, theta: 0.0 }) };
        let f2 = Follower::new("p", line(3.6), &along.pose);
        assert!(joinable(&f2, &along, &p, &g, 0.0, LOOKAHEAD_S, 0.02));
    }
}
