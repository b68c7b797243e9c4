//! The decision on hand-made scenes, judged by stepping the geometry in the test.
use super::window::WindowRepair;
use super::*;
use crate::collision::Env;
use crate::geom::Pose;
use crate::grid::OccupancyGrid;
use crate::predict::{cumulative_arc, Trajectory};
use crate::search::RobotModel;
use crate::sensing::Sensor;
use std::sync::Arc;

/// 30 x 12 m open floor at 0.1 m, robot driving +x along y = 6.
fn floor() -> (Env, Vec<Pose>) {
    let g = OccupancyGrid::free(300, 120, 0.1, (0.0, 0.0)).unwrap();
    let path: Vec<Pose> = (0..=250).map(|i| Pose::new(2.0 + i as f64 * 0.1, 6.0, 0.0)).collect();
    (Env::new(Arc::new(g), false), path)
}

fn watched(path: &[Pose], stamp: f64) -> Watched<'_> {
    Watched {
        path,
        // Leaked: a test's few paths live as long as the test process anyway.
        arc: Box::leak(cumulative_arc(path).into_boxed_slice()),
        robot: RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 },
        sensor: Sensor { range_m: 10.0, fov_deg: 360.0 },
        cruise_speed_mps: 1.0,
        pose: path[0],
        speed_mps: 1.0,
        stamp,
        progress_index: 0,
        lag_s: 0.0,
        directions: None,
    }
}

fn obstacle(id: &str, x: f64, y: f64, vx: f64, vy: f64, stamp: f64, r: f64) -> Mover {
    Mover { id: id.into(), trajectory: Trajectory::linear(x, y, vx, vy, stamp, r), needs_sensing: true }
}

/// Independent judge: step the robot along `path` at `speed` from `t0` every 10 ms and
/// the obstacle by its own formula; the smallest centre distance minus both radii.
fn min_separation(path: &[Pose], speed: f64, t0: f64, ob: (f64, f64, f64, f64, f64, f64), r: f64) -> f64 {
    let (ox, oy, vx, vy, stamp, or) = ob;
    let mut cum = vec![0.0];
    for w in path.windows(2) {
        let d = ((w[1].x - w[0].x).powi(2) + (w[1].y - w[0].y).powi(2)).sqrt();
        cum.push(cum.last().copied().unwrap_or(0.0) + d);
    }
    let total = *cum.last().unwrap();
    let mut best = f64::INFINITY;
    let mut k = 0usize;
    let mut t = t0;
    loop {
        let s = ((t - t0) * speed).min(total);
        while k + 1 < cum.len() - 1 && cum[k + 1] < s {
            k += 1;
        }
        let seg = (cum[k + 1] - cum[k]).max(1e-12);
        let u = ((s - cum[k]) / seg).clamp(0.0, 1.0);
        let (x, y) = (path[k].x + u * (path[k + 1].x - path[k].x), path[k].y + u * (path[k + 1].y - path[k].y));
        let (px, py) = (ox + vx * (t - stamp), oy + vy * (t - stamp));
        best = best.min(((x - px).powi(2) + (y - py).powi(2)).sqrt() - r - or);
        if s >= total && t > t0 + 40.0 {
            break;
        }
        t += 0.01;
        if t > t0 + 60.0 {
            break;
        }
    }
    best
}

#[test]
fn a_parallel_far_obstacle_changes_nothing() {
    let (env, path) = floor();
    let w = watched(&path, 0.0);
    let movers = [obstacle("o", 2.0, 8.0, 1.0, 0.0, 0.0, 0.4)];
    assert_eq!(decide(&env, &w, &movers, &ReplanParams::default(), &WindowRepair::default()), Decision::Clear);
}

#[test]
fn a_crossing_obstacle_gets_a_detour_that_keeps_the_discs_apart() {
    let (env, path) = floor();
    let w = watched(&path, 10.0);
    // Crosses the path at x = 9 going down, reaching y = 6 at t = 17: the robot is there too.
    let ob = (9.0, 9.5, 0.0, -0.5, 10.0, 0.4);
    let movers = [obstacle("o", ob.0, ob.1, ob.2, ob.3, ob.4, ob.5)];
    let before = min_separation(&path, 1.0, 10.0, ob, 0.3);
    assert!(before < 0.0, "the old path must collide for this test to mean anything: {before}");
    match decide(&env, &w, &movers, &ReplanParams::default(), &WindowRepair::default()) {
        Decision::Follow { path: new_path, from_index, rejoin_index, subpath, conflict } => {
            assert_eq!(conflict.mover_id, "o");
            assert!(conflict.time_to_collision_s > 0.0 && conflict.time_to_collision_s < 10.0);
            assert_eq!(subpath.first(), Some(&path[from_index]));
            assert_eq!(subpath.last(), Some(&path[rejoin_index]));
            let after = min_separation(&new_path, 1.0, 10.0, ob, 0.3);
            assert!(after > 0.0, "the new path still meets the obstacle: {after}");
            assert!(env.first_blocked_segment(&new_path, 0.3).is_none());
        }
        other => {
            // Waiting is also a correct answer if it keeps them apart.
            let Decision::Wait { wait_s, .. } = other else { panic!("expected follow or wait, got {other:?}") };
            assert!(wait_s > 0.0);
        }
    }
}

/// Independent judge for a robot that drives on at `v` for `lag` seconds from `t0`,
/// brakes at `decel` to rest, stands until `t0 + lag + wait`, then speeds up at the same
/// rate back to `v` (as the simulator's car does): stepped every 10 ms along `path`, the
/// smallest surface distance to the obstacle.
fn min_separation_braking(path: &[Pose], v: f64, t0: f64, lag: f64, decel: f64, wait: f64, ob: (f64, f64, f64, f64, f64, f64), r: f64) -> f64 {
    let (ox, oy, vx, vy, stamp, or) = ob;
    let t_brake = v / decel;
    let s_rest = v * lag + v * v / (2.0 * decel);
    let s_at = |dt: f64| {
        if dt <= lag {
            v * dt
        } else if dt <= lag + t_brake {
            let u = dt - lag;
            v * lag + v * u - 0.5 * decel * u * u
        } else if dt <= lag + wait.max(t_brake) {
            s_rest
        } else {
            let u = dt - lag - wait.max(t_brake);
            s_rest + if u < t_brake { 0.5 * decel * u * u } else { v * v / (2.0 * decel) + v * (u - t_brake) }
        }
    };
    let mut best = f64::INFINITY;
    let mut t = t0;
    while t < t0 + 30.0 {
        let (x, y, _) = crate::predict::point_at_arc_length(path, s_at(t - t0));
        let (px, py) = (ox + vx * (t - stamp), oy + vy * (t - stamp));
        best = best.min(((x - px).powi(2) + (y - py).powi(2)).sqrt() - r - or);
        t += 0.01;
    }
    best
}

#[test]
fn a_close_crossing_obstacle_makes_the_robot_wait_long_enough() {
    let (env, path) = floor();
    let w = watched(&path, 0.0);
    // 0.84 m (surface to surface) ahead-left, crossing the path at 0.5 m/s: too close to swerve.
    let ob = (3.2, 6.8, 0.0, -0.5, 0.0, 0.3);
    let movers = [obstacle("o", ob.0, ob.1, ob.2, ob.3, ob.4, ob.5)];
    assert!(min_separation(&path, 1.0, 0.0, ob, 0.3) < 0.0, "the old plan must collide");
    let params = ReplanParams::default();
    match decide(&env, &w, &movers, &params, &WindowRepair::default()) {
        Decision::Wait { wait_s, conflict } => {
            assert!(conflict.distance_now_m < params.safety_distance_m);
            // At 1 m/s the car needs 1/1.5 s to come to rest: no wait ends before it has.
            assert!(wait_s >= 1.0 / params.brake_decel_mps2 - 1e-9, "a {wait_s} s wait ends while the car still rolls");
            // Brake to rest, stand until wait_s, then drive: the independent judge must agree.
            let sep = min_separation_braking(&path, 1.0, 0.0, 0.0, params.brake_decel_mps2, wait_s, ob, 0.3);
            assert!(sep > 0.0, "braking, standing or driving after the wait it meets the obstacle: {sep}");
        }
        other => panic!("expected wait, got {other:?}"),
    }
}

#[test]
fn a_wait_counts_the_ground_covered_before_the_replan_arrives() {
    let (env, path) = floor();
    // 0.98 m ahead-left, crossing the path at x = 3.3 at t = 1.8: told at once the robot
    // stops short of it; told 0.4 s late it would stop in its way.
    let ob = (3.3, 6.9, 0.0, -0.5, 0.0, 0.3);
    let movers = [obstacle("o", ob.0, ob.1, ob.2, ob.3, ob.4, ob.5)];
    let params = ReplanParams::default();
    let on_time = match decide(&env, &watched(&path, 0.0), &movers, &params, &WindowRepair::default()) {
        Decision::Wait { wait_s, .. } => wait_s,
        other => panic!("expected wait, got {other:?}"),
    };
    let judge = |lag: f64, wait: f64| min_separation_braking(&path, 1.0, 0.0, lag, params.brake_decel_mps2, wait, ob, 0.3);
    assert!(judge(0.0, on_time) > 0.0);
    assert!(judge(0.4, on_time) < 0.0, "the late case must matter for this test to mean anything");
    let late = Watched { lag_s: 0.4, ..watched(&path, 0.0) };
    match decide(&env, &late, &movers, &params, &WindowRepair::default()) {
        Decision::Wait { wait_s, .. } => assert!(judge(0.4, wait_s) > 0.0, "a late wait of {wait_s} s meets the obstacle"),
        Decision::Follow { from_index, path: new_path, .. } => {
            // A detour starts past where the robot is when the Replan lands (poses 0.1 m apart).
            assert!(from_index as f64 * 0.1 >= 1.0 * (params.reaction_s + 0.4) - 1e-6, "detour starts at index {from_index}");
            assert!(min_separation(&new_path, 1.0, 0.0, ob, 0.3) > 0.0);
        }
        // Neither waits nor detours; driving on is judged in its own test below.
        Decision::Stop { .. } | Decision::Proceed { .. } => {}
        Decision::Clear => panic!("a crossing obstacle on the path is not clear"),
    }
}

#[test]
fn a_robot_that_would_be_hit_standing_drives_on() {
    let (env, path) = floor();
    // Standing at the start; something fast comes up from behind along the path, 0.8 m
    // away: standing it is hit in 0.4 s, driving on at 1 m/s only after 1.2 s.
    let w = Watched { speed_mps: 0.0, ..watched(&path, 0.0) };
    let movers = [obstacle("o", 0.6, 6.0, 1.5, 0.0, 0.0, 0.3)];
    match decide(&env, &w, &movers, &ReplanParams::default(), &WindowRepair::default()) {
        Decision::Proceed { conflict } | Decision::Follow { conflict, .. } => assert_eq!(conflict.mover_id, "o"),
        other => panic!("standing still is the worst choice here, got {other:?}"),
    }
    // The same mover standing still behind the robot is no reason to move at all.
    let parked = [obstacle("o", 0.6, 6.0, 0.0, 0.0, 0.0, 0.3)];
    assert_eq!(decide(&env, &w, &parked, &ReplanParams::default(), &WindowRepair::default()), Decision::Clear);
}

#[test]
fn a_stationary_obstacle_on_the_path_gets_a_detour() {
    let (env, path) = floor();
    let w = watched(&path, 0.0);
    let movers = [obstacle("box", 12.0, 6.0, 0.0, 0.0, 0.0, 0.5)];
    match decide(&env, &w, &movers, &ReplanParams::default(), &WindowRepair::default()) {
        Decision::Follow { path: new_path, .. } => {
            let d = new_path
                .iter()
                .map(|p| ((p.x - 12.0).powi(2) + (p.y - 6.0).powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min);
            assert!(d > 0.8, "detour passes {d} m from the box centre");
            assert_eq!(new_path.last(), path.last());
        }
        other => panic!("expected follow, got {other:?}"),
    }
}

#[test]
fn an_obstacle_behind_a_narrow_view_is_ignored_until_seen() {
    let (env, path) = floor();
    let mut w = watched(&path, 0.0);
    w.sensor = Sensor { range_m: 10.0, fov_deg: 90.0 };
    // Coming from behind-left, fast, to cross in front later: not in view now.
    let movers = [obstacle("o", 0.5, 8.0, 1.2, -0.35, 0.0, 0.3)];
    assert!(earliest_conflict(&w, &movers, &ReplanParams::default()).is_none());
    w.sensor.fov_deg = 360.0;
    assert!(earliest_conflict(&w, &movers, &ReplanParams::default()).is_some());
    let _ = env;
}

/// Finds no sub-path ever: for decisions where no detour exists.
struct NoDetour;
impl Repair for NoDetour {
    fn repair(&self, _: &Env, _: &RepairProblem<'_>) -> Option<Vec<Pose>> {
        None
    }
}

#[test]
fn passing_a_parked_mover_inside_the_margin_is_driven_not_waited_for() {
    let (env, path) = floor();
    let w = watched(&path, 0.0);
    let params = ReplanParams::default();
    // Parked beside the path 8 m ahead: the discs pass 5 cm apart, inside the margin.
    let gap = 0.5 * params.clearance_margin_m;
    let movers = [obstacle("parked", 10.0, 6.0 + 0.3 + 0.2 + gap, 0.0, 0.0, 0.0, 0.2)];
    assert!(earliest_conflict(&w, &movers, &params).is_some(), "the margin must be broken for this test to mean anything");
    assert!(min_separation(&path, 1.0, 0.0, (10.0, 6.0 + 0.5 + gap, 0.0, 0.0, 0.0, 0.2), 0.3) > 0.0);
    // No detour keeps the margin and waiting cannot change it: drive on (it used to be
    // a one-step wait, asked again when it ended, for as long as the mover stayed).
    match decide(&env, &w, &movers, &params, &NoDetour) {
        Decision::Proceed { conflict } => assert_eq!(conflict.mover_id, "parked"),
        other => panic!("expected proceed, got {other:?}"),
    }
}

#[test]
fn a_blocked_corridor_with_nothing_to_wait_for_is_stop() {
    // A 1.2 m-wide corridor with a box parked in it: no detour, waiting never clears it.
    let mut g = OccupancyGrid::free(300, 40, 0.1, (0.0, 0.0)).unwrap();
    for cx in 0..300 {
        for cy in 0..40 {
            if !(14..26).contains(&cy) {
                g.set(cx, cy, 100);
            }
        }
    }
    let env = Env::new(Arc::new(g), false);
    let path: Vec<Pose> = (0..=250).map(|i| Pose::new(2.0 + i as f64 * 0.1, 2.0, 0.0)).collect();
    let w = watched(&path, 0.0);
    let movers = [obstacle("box", 10.0, 2.0, 0.0, 0.0, 0.0, 0.4)];
    assert!(matches!(
        decide(&env, &w, &movers, &ReplanParams::default(), &WindowRepair::default()),
        Decision::Stop { .. }
    ));
}

#[test]
fn a_robot_speeding_up_is_not_taken_for_one_crawling_through_a_crossing() {
    let (env, path) = floor();
    // Just set off (0.15 m/s, cruise 1 m/s): on its ramp it is past x = 3 by t = 1.9 s. An
    // obstacle crosses the path at x = 3 at t = 5 s: a robot kept at 0.15 m/s would be
    // there then (x = 2.75), the real one is 4 m further on.
    let w = Watched { speed_mps: 0.15, ..watched(&path, 0.0) };
    let ob = (3.0, 8.5, 0.0, -0.5, 0.0, 0.3);
    let movers = [obstacle("o", ob.0, ob.1, ob.2, ob.3, ob.4, ob.5)];
    assert!(min_separation(&path, 0.15, 0.0, ob, 0.3) < 0.0, "at its reported speed the robot meets the obstacle");
    // Independent judge: the ramp stepped every 10 ms.
    let ramp = |t: f64| {
        let (v0, v1, a) = (0.15_f64, 1.0_f64, 1.5_f64);
        let ta = (v1 - v0) / a;
        if t < ta {
            v0 * t + 0.5 * a * t * t
        } else {
            (v1 * v1 - v0 * v0) / (2.0 * a) + v1 * (t - ta)
        }
    };
    let mut sep = f64::INFINITY;
    for k in 0..1500 {
        let t = k as f64 * 0.01;
        let (x, y, _) = crate::predict::point_at_arc_length(&path, ramp(t));
        let (px, py) = (ob.0 + ob.2 * t, ob.1 + ob.3 * t);
        sep = sep.min((x - px).hypot(y - py) - 0.6);
    }
    let params = ReplanParams::default();
    assert!(sep > params.clearance_margin_m, "the car on its ramp keeps clear ({sep} m)");
    match decide(&env, &w, &movers, &params, &WindowRepair::default()) {
        Decision::Clear => {}
        other => panic!("a robot that is speeding up clears the crossing long before the obstacle comes, got {other:?}"),
    }
}

#[test]
fn a_wait_never_ends_while_the_car_is_still_braking() {
    let (_env, path) = floor();
    // Driving at 1 m/s; something fast (1.5 m/s) crosses 1.5 m ahead and is gone within half
    // a second: the shortest wait that clears it is a 0.25 s step, but braking from 1 m/s
    // at 1.5 m/s² takes 0.67 s, and a car told to wait less is still rolling when it ends.
    let ob = (3.5, 6.8, 0.0, -1.5, 0.0, 0.3);
    let movers = [obstacle("o", ob.0, ob.1, ob.2, ob.3, ob.4, ob.5)];
    let params = ReplanParams::default();
    let wait_s = super::wait::wait_to_clear(&watched(&path, 0.0), &movers, &params).expect("a wait clears this crossing");
    assert!(wait_s >= 1.0 / params.brake_decel_mps2 - 1e-9, "a {wait_s} s wait ends while the car still rolls");
    // Braking to rest, standing to the end of that wait and setting off: clear of it.
    assert!(min_separation_braking(&path, 1.0, 0.0, 0.0, params.brake_decel_mps2, wait_s, ob, 0.3) > 0.0);
}
