//! The kinematic car the simulator drives: its parameters ([`CarParams`], including the
//! follower's [`Tracker`] and gains), its state ([`Car`]) and one time step of the bicycle
//! model.
//!
//! The simulated car: State `(x, y, theta, v)`. Each step the speed moves towards the command within
//! the acceleration limit, the steering angle is limited by the minimum turning radius
//! (`tan(delta_max) = wheelbase / min_turning_radius`), and the pose advances along the exact
//! arc of curvature `tan(delta) / wheelbase` (the bicycle model with its rear axle at the
//! pose). It drives backward too (a negative speed), on the segments a plan with the
//! reverse extension flags `reverse`: it comes to rest at each cusp and sets off the other way.
use nomopp_proto::msg::Pose;

/// Curvature reserve of the car over the planner's minimum turning radius.
pub const STEERING_RESERVE: f64 = 1.05;

/// Car parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarParams {
    /// Disc radius, metres.
    pub radius_m: f64,
    /// Minimum turning radius, metres.
    pub min_turning_radius_m: f64,
    /// Cruise speed, m/s.
    pub speed_mps: f64,
    /// Acceleration and braking limit, m/s^2. Default 1.5: from 1 m/s to rest in 0.67 s.
    pub accel_mps2: f64,
    /// Wheelbase of the bicycle model, metres. Default 0.5.
    pub wheelbase_m: f64,
    /// Pure-pursuit lookahead, metres. Default 0.6.
    pub lookahead_m: f64,
    /// Distance to the goal at which the robot counts as arrived, metres. Default 0.25.
    pub goal_tolerance_m: f64,
    /// Path tracking law. Default [`Tracker::Feedforward`].
    pub tracker: Tracker,
    /// Top speed driving backward, m/s. Default 0.5.
    pub reverse_speed_mps: f64,
}

/// How the follower steers onto its path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tracker {
    /// Classic pure pursuit: the arc through the path point `lookahead` ahead. Cuts corners
    /// by about `lookahead^2 / (8 R)` on arcs of radius R (4.5 cm at 0.6 m and R = 1 m).
    PurePursuit,
    /// The path's curvature (from its pose headings) fed forward, plus feedback on lateral
    /// and heading error, `k = k_path - e_y / L^2 - 2 e_theta / L`, with L the lookahead:
    /// follows curvature-feasible paths to millimetres, which plans with under 1 cm of
    /// clearance to walls need.
    Feedforward,
}

impl CarParams {
    /// Parameters for a robot of the given radius, turning radius and speed, with the
    /// documented defaults for the rest.
    pub fn new(radius_m: f64, min_turning_radius_m: f64, speed_mps: f64) -> Self {
        CarParams {
            radius_m,
            min_turning_radius_m,
            speed_mps,
            accel_mps2: 1.5,
            wheelbase_m: 0.5,
            lookahead_m: 0.6,
            goal_tolerance_m: 0.25,
            tracker: Tracker::Feedforward,
            reverse_speed_mps: 0.5,
        }
    }
    /// Largest curvature the car can drive, 1/m: 5% tighter than the turning radius the
    /// planner is told, a steering reserve so that errors on a plan's tightest arcs can
    /// still be corrected (the planner's radius is the conservative one, as on a real car).
    pub fn max_curvature(&self) -> f64 {
        STEERING_RESERVE / self.min_turning_radius_m
    }
}

/// The car's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Car {
    /// Pose of the rear axle centre (the disc's centre).
    pub pose: Pose,
    /// Speed, m/s: negative while driving backward.
    pub speed: f64,
}

impl Car {
    /// A car at rest.
    pub fn at(pose: Pose) -> Self {
        Car { pose, speed: 0.0 }
    }

    /// Advances `dt` seconds towards `target_speed` (negative: backward) with steering for
    /// `curvature` (of the bicycle: while backing, a positive curvature turns the body
    /// clockwise); returns the distance driven.
    pub fn step(&mut self, p: &CarParams, target_speed: f64, curvature: f64, dt: f64) -> f64 {
        let target = target_speed.clamp(-p.reverse_speed_mps.min(p.speed_mps), p.speed_mps);
        let dv = (target - self.speed).clamp(-p.accel_mps2 * dt, p.accel_mps2 * dt);
        let v0 = self.speed;
        self.speed += dv;
        let ds = 0.5 * (v0 + self.speed) * dt;
        // Steering angle limited by the turning radius, then the bicycle's curvature.
        let delta_max = (p.wheelbase_m * p.max_curvature()).atan();
        let delta = (p.wheelbase_m * curvature).atan().clamp(-delta_max, delta_max);
        let k = delta.tan() / p.wheelbase_m;
        self.pose = arc(&self.pose, k, ds);
        ds.abs()
    }
}

/// The pose after driving `ds` along an arc of curvature `k` from `from`.
pub fn arc(from: &Pose, k: f64, ds: f64) -> Pose {
    let th = from.theta;
    let (x, y, t) = if (k * ds).abs() < 1e-9 {
        (from.x + ds * th.cos(), from.y + ds * th.sin(), th)
    } else {
        let t = th + k * ds;
        (from.x + (t.sin() - th.sin()) / k, from.y - (t.cos() - th.cos()) / k, t)
    };
    Pose::new(x, y, nomopp_proto::validate::wrap_angle(t))
}
