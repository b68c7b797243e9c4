//! Tests of the car and the follower: the arc step, the turning limit, both trackers on
//! straight and tight paths, Replans (follow, splice, wait, stop) and reverse driving.
use super::path::project;
use super::*;
use nomopp_proto::msg::{Replan, ReplanAction};
use nomopp_proto::msg::ReplanReason;

fn straight(n: usize, step: f64) -> Vec<Pose> {
    (0..n).map(|i| Pose::new(i as f64 * step, 0.0, 0.0)).collect()
}

fn replan(action: ReplanAction, revision: u32) -> Replan {
    Replan {
        robot_id: "r1".into(),
        plan_id: "p1".into(),
        revision,
        action,
        reason: ReplanReason { kind: "predicted_collision".into(), obstacle_id: None, at: None, time_to_collision_s: None },
        from_index: 0,
        rejoin_index: 0,
        subpath: vec![],
        path: vec![],
        wait_s: None,
        planning_time_s: None,
        directions: None,
    }
}

fn drive(f: &mut Follower, car: &mut Car, p: &CarParams, t0: f64, secs: f64, dt: f64) -> f64 {
    let mut t = t0;
    let mut dist = 0.0;
    while t < t0 + secs {
        let (v, k) = f.command(car, p, t, dt);
        dist += car.step(p, v, k, dt);
        t += dt;
    }
    dist
}

#[test]
fn arc_turns_a_quarter_circle() {
    let p = arc(&Pose::new(0.0, 0.0, 0.0), 1.0, std::f64::consts::FRAC_PI_2);
    assert!((p.x - 1.0).abs() < 1e-9 && (p.y - 1.0).abs() < 1e-9, "{p:?}");
    assert!((p.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
}

#[test]
fn steering_respects_the_turning_radius() {
    let p = CarParams::new(0.3, 2.0, 1.0);
    let mut car = Car { pose: Pose::new(0.0, 0.0, 0.0), speed: 1.0 };
    // Ask for a 0.5 m radius; the car drives 2 m / reserve: after pi m it has turned
    // 90 deg times the reserve.
    let mut s = 0.0;
    while s < std::f64::consts::PI {
        s += car.step(&p, 1.0, 2.0, 0.001);
    }
    assert!((car.pose.theta - STEERING_RESERVE * std::f64::consts::FRAC_PI_2).abs() < 0.01, "{:?}", car.pose);
}

#[test]
fn pure_pursuit_reaches_the_end_of_a_straight_path() {
    let p = CarParams::new(0.3, 1.0, 1.0);
    let mut car = Car::at(Pose::new(0.0, 0.2, 0.0));
    let mut f = Follower::new("p1", straight(51, 0.2), &car.pose);
    drive(&mut f, &mut car, &p, 0.0, 20.0, 0.05);
    assert_eq!(f.mode, Mode::Done);
    assert!((car.pose.x - 10.0).abs() < 0.3 && car.pose.y.abs() < 0.05, "{:?}", car.pose);
}

/// A quarter circle of radius 1 m densified at 0.1 m, then straight on.
fn arc_path() -> Vec<Pose> {
    let mut p = vec![Pose::new(0.0, 0.0, 0.0)];
    for i in 1..=20 {
        p.push(Pose::new(0.1 * i as f64, 0.0, 0.0));
    }
    let n = 16;
    for i in 1..=n {
        let a = std::f64::consts::FRAC_PI_2 * i as f64 / n as f64;
        p.push(Pose::new(2.0 + a.sin(), 1.0 - a.cos(), a));
    }
    for i in 1..=20 {
        p.push(Pose::new(3.0, 1.0 + 0.1 * i as f64, std::f64::consts::FRAC_PI_2));
    }
    p
}

fn max_deviation(tracker: Tracker) -> f64 {
    let mut p = CarParams::new(0.3, 1.0, 1.0);
    p.tracker = tracker;
    let path = arc_path();
    let mut car = Car::at(path[0]);
    let mut f = Follower::new("p", path.clone(), &car.pose);
    let mut worst: f64 = 0.0;
    let mut t = 0.0;
    while t < 20.0 && f.mode != Mode::Done {
        let (v, k) = f.command(&car, &p, t, 0.05);
        car.step(&p, v, k, 0.05);
        t += 0.05;
        let d = path.windows(2).map(|w| project(&w[0], &w[1], car.pose.x, car.pose.y).0).fold(f64::INFINITY, f64::min);
        worst = worst.max(d);
    }
    assert_eq!(f.mode, Mode::Done, "{tracker:?}");
    worst
}

#[test]
fn feedforward_tracks_a_tight_arc_to_millimetres_and_pure_pursuit_cuts_it() {
    let ff = max_deviation(Tracker::Feedforward);
    let pp = max_deviation(Tracker::PurePursuit);
    assert!(ff < 0.005, "feedforward {ff}");
    assert!(pp > ff, "pure pursuit {pp} vs {ff}");
}

#[test]
fn follow_splices_the_subpath() {
    let old = straight(11, 1.0);
    let sub = vec![Pose::new(3.0, 1.0, 0.0), Pose::new(4.0, 1.0, 0.0), Pose::new(5.0, 1.0, 0.0)];
    let s = splice(&old, 3, 5, &sub).unwrap();
    assert_eq!(s.len(), 11);
    assert_eq!(s[4], Pose::new(4.0, 1.0, 0.0));
    assert_eq!(s[6], old[6]);
    assert!(splice(&old, 5, 3, &sub).is_none());
    assert!(splice(&old, 3, 11, &sub).is_none());

    let car = Car::at(Pose::new(1.0, 0.0, 0.0));
    let mut f = Follower::new("p1", old.clone(), &car.pose);
    let mut r = replan(ReplanAction::Follow, 1);
    r.from_index = 3;
    r.rejoin_index = 5;
    r.subpath = sub;
    assert_eq!(f.apply(&r, &car.pose, 0.0), Applied::Followed);
    assert_eq!(f.path()[4], Pose::new(4.0, 1.0, 0.0));
    assert_eq!(f.revision, 1);
    // The same revision again, another plan: ignored.
    assert_eq!(f.apply(&r, &car.pose, 0.0), Applied::Ignored);
    let mut other = replan(ReplanAction::Stop, 2);
    other.plan_id = "p0".into();
    assert_eq!(f.apply(&other, &car.pose, 0.0), Applied::Ignored);
}

#[test]
fn follow_with_a_whole_path_replaces_it_and_the_car_drives_it() {
    let p = CarParams::new(0.3, 1.0, 1.0);
    let mut car = Car::at(Pose::new(0.0, 0.0, 0.0));
    let mut f = Follower::new("p1", straight(51, 0.2), &car.pose);
    drive(&mut f, &mut car, &p, 0.0, 2.0, 0.05);
    // A new path: a gentle lane change to y = 1 and on to x = 10.
    let mut r = replan(ReplanAction::Follow, 1);
    r.path = (0..=50).map(|i| {
        let x = i as f64 * 0.2;
        let y = if x < 3.0 { 0.0 } else if x > 7.0 { 1.0 } else { (x - 3.0) / 4.0 };
        Pose::new(x, y, 0.0)
    }).collect();
    assert_eq!(f.apply(&r, &car.pose, 2.0), Applied::Followed);
    drive(&mut f, &mut car, &p, 2.0, 20.0, 0.05);
    assert_eq!(f.mode, Mode::Done);
    assert!((car.pose.y - 1.0).abs() < 0.1, "{:?}", car.pose);
}

#[test]
fn wait_holds_for_wait_s_then_goes_on() {
    let p = CarParams::new(0.3, 1.0, 1.0);
    let mut car = Car::at(Pose::new(0.0, 0.0, 0.0));
    let mut f = Follower::new("p1", straight(51, 0.2), &car.pose);
    let mut r = replan(ReplanAction::Wait, 1);
    r.wait_s = Some(3.0);
    assert_eq!(f.apply(&r, &car.pose, 0.0), Applied::Waiting);
    let moved = drive(&mut f, &mut car, &p, 0.0, 2.9, 0.05);
    assert_eq!(moved, 0.0);
    let moved = drive(&mut f, &mut car, &p, 3.0, 2.0, 0.05);
    assert!(moved > 0.5, "{moved}");
}

#[test]
fn a_car_told_to_wait_on_a_curve_brakes_along_it() {
    let p = CarParams::new(0.3, 1.0, 1.0);
    let path = arc_path();
    let mut car = Car::at(path[0]);
    let mut f = Follower::new("p1", path.clone(), &car.pose);
    // Up to speed and into the arc, then a wait.
    drive(&mut f, &mut car, &p, 0.0, 2.5, 0.05);
    assert!(car.speed > 0.9 && car.pose.x > 2.0, "{} {:?}", car.speed, car.pose);
    let mut r = replan(ReplanAction::Wait, 1);
    r.wait_s = Some(5.0);
    assert_eq!(f.apply(&r, &car.pose, 2.5), Applied::Waiting);
    let mut worst: f64 = 0.0;
    let mut t = 2.5;
    while t < 4.5 {
        let (v, k) = f.command(&car, &p, t, 0.05);
        car.step(&p, v, k, 0.05);
        t += 0.05;
        let d = path.windows(2).map(|w| project(&w[0], &w[1], car.pose.x, car.pose.y).0).fold(f64::INFINITY, f64::min);
        worst = worst.max(d);
    }
    assert_eq!(car.speed, 0.0);
    // Braking straight (0.33 m at 1.5 m/s² from 1 m/s) would leave a 1 m radius arc by
    // about 5 cm.
    assert!(worst < 0.01, "the braking car left the path by {worst:.3} m");
}

#[test]
fn stop_holds_until_a_later_replan() {
    let p = CarParams::new(0.3, 1.0, 1.0);
    let mut car = Car::at(Pose::new(0.0, 0.0, 0.0));
    let mut f = Follower::new("p1", straight(51, 0.2), &car.pose);
    drive(&mut f, &mut car, &p, 0.0, 2.0, 0.05);
    assert_eq!(f.apply(&replan(ReplanAction::Stop, 1), &car.pose, 2.0), Applied::Stopped);
    // Brakes to rest within a second, then stays.
    drive(&mut f, &mut car, &p, 2.0, 1.0, 0.05);
    assert_eq!(car.speed, 0.0);
    let x = car.pose.x;
    drive(&mut f, &mut car, &p, 3.0, 10.0, 0.05);
    assert_eq!(car.pose.x, x);
    let mut go = replan(ReplanAction::Follow, 2);
    go.path = f.path().to_vec();
    assert_eq!(f.apply(&go, &car.pose, 13.0), Applied::Followed);
    drive(&mut f, &mut car, &p, 13.0, 2.0, 0.05);
    assert!(car.pose.x > x + 0.5);
}

/// Drives `f` until it is done (or `t_max`), returning the car and the farthest it ever
/// was from its path, judged against the path's segments.
fn drive_home(f: &mut Follower, car: &mut Car, p: &CarParams, t_max: f64) -> f64 {
    let path = f.path().to_vec();
    let (mut t, dt) = (0.0, 0.01);
    let mut worst = 0.0f64;
    while t < t_max && f.mode != Mode::Done {
        let (v, k) = f.command(car, p, t, dt);
        car.step(p, v, k, dt);
        let off = path.windows(2).map(|w| project(&w[0], &w[1], car.pose.x, car.pose.y).0).fold(f64::INFINITY, f64::min);
        worst = worst.max(off);
        t += dt;
    }
    worst
}

#[test]
fn the_car_backs_out_along_a_reverse_plan_and_sets_off_forward_at_the_cusp() {
    use nomopp_planning::collision::Env;
    use nomopp_planning::grid::OccupancyGrid;
    use nomopp_planning::search::hybrid_astar::{HybridAstar, HybridAstarParams, ReverseParams};
    use nomopp_planning::search::{Budget, Planner, Problem, RobotModel};
    // A 1 m wide dead-end bay east of x = 9 m: nose in at its end, the goal in the room
    // facing north. Only backing out leaves it.
    let mut g = OccupancyGrid::free(160, 100, 0.1, (0.0, 0.0)).unwrap();
    for cy in 0..100 {
        for cx in 90..160 {
            if !((45..55).contains(&cy) && cx < 150) {
                g.set(cx, cy, 100);
            }
        }
    }
    let env = Env::new(std::sync::Arc::new(g), false);
    let planner = HybridAstar::new(HybridAstarParams { reverse: ReverseParams { enabled: true, ..Default::default() }, ..Default::default() });
    let pb = Problem {
        start: Pose::new(14.0, 5.0, 0.0),
        goal: Pose::new(4.0, 6.0, std::f64::consts::FRAC_PI_2),
        robot: RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 },
    };
    let sol = planner.plan(&pb, &env, &Budget::with_time_limit(20.0)).expect("a reverse plan");
    let dirs = sol.directions.clone().expect("it backs out");
    let p = CarParams::new(0.3, 1.0, 1.0);
    let mut car = Car::at(pb.start);
    let mut f = Follower::with_directions("p1", sol.path.clone(), &dirs, &car.pose);
    assert!(f.backward(), "it sets off backward");
    let worst = drive_home(&mut f, &mut car, &p, 120.0);
    assert_eq!(f.mode, Mode::Done, "not home: {:?}", car.pose);
    assert!((car.pose.x - 4.0).hypot(car.pose.y - 6.0) < p.goal_tolerance_m + 0.05, "{:?}", car.pose);
    assert!(worst < 0.1, "off its path by {worst} m");
    // Its disc never touched the walls on the way.
    let mut car = Car::at(pb.start);
    let mut f = Follower::with_directions("p1", sol.path, &dirs, &car.pose);
    let (mut t, dt) = (0.0, 0.01);
    while t < 120.0 && f.mode != Mode::Done {
        let (v, k) = f.command(&car, &p, t, dt);
        car.step(&p, v, k, dt);
        assert!(env.disc_free(car.pose.x, car.pose.y, 0.3 - 0.02), "wall at {:?} (t = {t})", car.pose);
        t += dt;
    }
}
