//! The simulated robot: a kinematic car (bicycle model) and the plan follower that drives it
//! (pure pursuit) and applies Replans.
//!
//! **Car.** State `(x, y, theta, v)`. Each step the speed moves towards the command within
//! the acceleration limit, the steering angle is limited by the minimum turning radius
//! (`tan(delta_max) = wheelbase / min_turning_radius`), and the pose advances along the exact
//! arc of curvature `tan(delta) / wheelbase` (the bicycle model with its rear axle at the
//! pose). It drives backward too (a negative speed), on the segments a plan with the
//! reverse extension flags `reverse`: it comes to rest at each cusp and sets off the other way.
//!
//! **Follower.** Keeps the plan being followed (its id, revision and path), how far along it
//! the robot is (arc length of its projection, searched in a window ahead so a path that
//! passes near itself does not make it jump), and a mode: driving, waiting until a time,
//! stopped, or done; and the stretch of one driving direction it is on (between cusps).
//! Steering is [`Tracker::Feedforward`] by default (the path's curvature
//! plus lateral/heading feedback with gains set by the lookahead) or classic pure pursuit
//! ([`Tracker::PurePursuit`]: the arc to the path point `lookahead` ahead, curvature
//! `2 * y_local / d^2`), which cuts corners by a few centimetres and so touches walls on
//! plans that pass them closer than that. Speed slows to stop at the path's end.
use nomopp_proto::msg::{Direction, Pose, Replan, ReplanAction};
use nomopp_planning::predict::cumulative_arc;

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

/// What the follower is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Driving the path.
    Driving,
    /// Holding until simulated time `until` (a `wait` Replan), then driving on.
    Waiting {
        /// Simulated time to drive on.
        until: f64,
    },
    /// Holding until told otherwise (a `stop` Replan, or the planner gone).
    Stopped {
        /// Simulated time it stopped.
        since: f64,
    },
    /// At the goal.
    Done,
}

/// What applying a Replan did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Applied {
    /// A new path (follow).
    Followed,
    /// Waiting.
    Waiting,
    /// Stopped.
    Stopped,
    /// Ignored: another plan, an old revision, or an unusable path.
    Ignored,
}

/// Follows one plan with pure pursuit and applies its Replans.
#[derive(Debug, Clone)]
pub struct Follower {
    /// The plan being followed.
    pub plan_id: String,
    /// Its latest revision applied (0: as first planned).
    pub revision: u32,
    path: Vec<Pose>,
    /// Cumulative arc length at each pose.
    cum: Vec<f64>,
    /// Arc length of the robot's projection on the path.
    progress_m: f64,
    /// What it is doing.
    pub mode: Mode,
    /// Stretches of one driving direction: `(from, to, backward)` in arc length.
    stretches: Vec<(f64, f64, bool)>,
    /// The stretch it is driving.
    stretch: usize,
}

/// The stretches of one driving direction of a path with `directions` (one per pose, the
/// direction from that pose to the next; empty: all forward).
fn stretches(cum: &[f64], directions: &[Direction]) -> Vec<(f64, f64, bool)> {
    let end = cum.last().copied().unwrap_or(0.0);
    if directions.len() != cum.len() || directions.iter().all(|d| *d == Direction::Forward) {
        return vec![(0.0, end, false)];
    }
    let mut out = Vec::new();
    let mut start = 0usize;
    for i in 1..cum.len() {
        if directions[i] != directions[start] && i < cum.len() - 1 {
            out.push((cum[start], cum[i], directions[start] == Direction::Reverse));
            start = i;
        }
    }
    out.push((cum[start], end, directions[start] == Direction::Reverse));
    out
}

/// Nearest point of segment `a`-`b` to `(x, y)`: (distance, parameter in [0, 1]).
fn project(a: &Pose, b: &Pose, x: f64, y: f64) -> (f64, f64) {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let l2 = dx * dx + dy * dy;
    let t = if l2 < 1e-18 { 0.0 } else { (((x - a.x) * dx + (y - a.y) * dy) / l2).clamp(0.0, 1.0) };
    ((a.x + t * dx - x).hypot(a.y + t * dy - y), t)
}

impl Follower {
    /// Starts following `path` (at least one pose) of plan `plan_id` from the robot at `pose`,
    /// every segment forward.
    pub fn new(plan_id: impl Into<String>, path: Vec<Pose>, pose: &Pose) -> Self {
        Self::with_directions(plan_id, path, &[], pose)
    }

    /// [`Follower::new`] with the plan's driving directions (one per pose; empty: forward).
    pub fn with_directions(plan_id: impl Into<String>, mut path: Vec<Pose>, directions: &[Direction], pose: &Pose) -> Self {
        if path.is_empty() {
            path.push(*pose);
        }
        let cum = cumulative_arc(&path);
        let stretches = stretches(&cum, directions);
        let mut f = Follower { plan_id: plan_id.into(), revision: 0, cum, path, progress_m: 0.0, mode: Mode::Driving, stretches, stretch: 0 };
        let (a, b, _) = f.stretches[0];
        f.progress_m = f.nearest_s(pose, a, b);
        f
    }

    /// Whether it is driving backward now (on a backward stretch).
    pub fn backward(&self) -> bool {
        self.stretches.get(self.stretch).is_some_and(|s| s.2)
    }

    /// The path being followed.
    pub fn path(&self) -> &[Pose] {
        &self.path
    }

    /// Length of the path being followed, metres.
    pub fn length(&self) -> f64 {
        self.cum.last().copied().unwrap_or(0.0)
    }

    /// Arc length of the robot's projection on the path, metres.
    pub fn progress_m(&self) -> f64 {
        self.progress_m
    }

    /// Arc length of the nearest path point to `pose` among segments overlapping [lo, hi].
    fn nearest_s(&self, pose: &Pose, lo: f64, hi: f64) -> f64 {
        if self.path.len() < 2 {
            return 0.0;
        }
        let mut best = (f64::INFINITY, lo.max(0.0));
        for i in 0..self.path.len() - 1 {
            if self.cum[i + 1] < lo || self.cum[i] > hi {
                continue;
            }
            let (d, t) = project(&self.path[i], &self.path[i + 1], pose.x, pose.y);
            if d < best.0 - 1e-12 {
                best = (d, self.cum[i] + t * (self.cum[i + 1] - self.cum[i]));
            }
        }
        best.1
    }

    /// The path point at arc length `s` (clamped to the ends).
    pub fn point_at(&self, s: f64) -> (f64, f64) {
        let n = self.path.len();
        if n == 1 || s <= 0.0 {
            return (self.path[0].x, self.path[0].y);
        }
        if s >= self.length() {
            return (self.path[n - 1].x, self.path[n - 1].y);
        }
        let i = match self.cum.binary_search_by(|c| c.partial_cmp(&s).unwrap_or(std::cmp::Ordering::Less)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i.saturating_sub(1).min(n - 2),
        };
        let seg = self.cum[i + 1] - self.cum[i];
        let t = if seg > 0.0 { (s - self.cum[i]) / seg } else { 0.0 };
        let (a, b) = (&self.path[i], &self.path[i + 1]);
        (a.x + t * (b.x - a.x), a.y + t * (b.y - a.y))
    }

    /// The path's frame at arc length `s`: position, heading of the travel and curvature.
    /// Pose headings (turned round on a backward stretch, where they point against the
    /// travel) are used when they agree with the segment's direction (within 0.35 rad), else
    /// the segment's direction (paths whose headings are not along travel).
    pub fn frame_at(&self, s: f64) -> (f64, f64, f64, f64) {
        self.frame_along(s, false)
    }

    fn frame_along(&self, s: f64, backward: bool) -> (f64, f64, f64, f64) {
        let n = self.path.len();
        if n < 2 {
            let p = self.path[0];
            return (p.x, p.y, p.theta, 0.0);
        }
        let s = s.clamp(0.0, self.length());
        let i = match self.cum.binary_search_by(|c| c.partial_cmp(&s).unwrap_or(std::cmp::Ordering::Less)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i.saturating_sub(1).min(n - 2),
        };
        let (a, b) = (&self.path[i], &self.path[i + 1]);
        let seg = self.cum[i + 1] - self.cum[i];
        let t = if seg > 0.0 { (s - self.cum[i]) / seg } else { 0.0 };
        let chord = (b.y - a.y).atan2(b.x - a.x);
        let wrap = nomopp_proto::validate::wrap_angle;
        let turn = if backward { std::f64::consts::PI } else { 0.0 };
        let (ta, tb) = (wrap(a.theta + turn), wrap(b.theta + turn));
        let consistent = seg > 1e-9 && wrap(ta - chord).abs() < 0.35 && wrap(tb - chord).abs() < 0.35;
        let (th, k) = if consistent {
            let d = wrap(tb - ta);
            (wrap(ta + t * d), d / seg)
        } else {
            (chord, 0.0)
        };
        (a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), th, k)
    }

    /// The command for the coming step of `dt` seconds: `(target speed, curvature)`. Updates progress and the mode
    /// (a finished wait drives on; arriving at the goal is `Done`).
    pub fn command(&mut self, car: &Car, p: &CarParams, now: f64, dt: f64) -> (f64, f64) {
        if let Mode::Waiting { until } = self.mode {
            if now >= until {
                self.mode = Mode::Driving;
            }
        }
        // Progress: nearest point in a window around the last one, on the stretch it drives.
        let (sa, sb, back) = self.stretches.get(self.stretch).copied().unwrap_or((0.0, self.length(), false));
        self.progress_m = self.nearest_s(&car.pose, (self.progress_m - 0.5).max(sa), (self.progress_m + 2.0 + p.lookahead_m).min(sb));
        // At a cusp: once at rest at the stretch's end, set off the other way.
        if self.stretch + 1 < self.stretches.len() && sb - self.progress_m <= 0.05 && car.speed.abs() < 0.05 {
            self.stretch += 1;
            return self.command(car, p, now, dt);
        }
        let goal = self.path[self.path.len() - 1];
        let to_goal = (goal.x - car.pose.x).hypot(goal.y - car.pose.y);
        let remaining = (self.length() - self.progress_m).max(0.0);
        if self.mode == Mode::Driving && to_goal <= p.goal_tolerance_m && remaining <= p.goal_tolerance_m + 0.5 {
            self.mode = Mode::Done;
        }
        if self.mode == Mode::Done {
            return (0.0, 0.0);
        }
        // Backing: steer the car turned round (heading + pi) along the path's frame turned
        // round; the bicycle's curvature is then the opposite of that car's.
        let flip = |th: f64| nomopp_proto::validate::wrap_angle(th + std::f64::consts::PI);
        let body = if back { Pose { theta: flip(car.pose.theta), ..car.pose } } else { car.pose };
        let k = match p.tracker {
            Tracker::PurePursuit => {
                let (lx, ly) = self.point_at((self.progress_m + p.lookahead_m).min(sb));
                let (c, s) = (body.theta.cos(), body.theta.sin());
                let (dx, dy) = (lx - body.x, ly - body.y);
                let (xl, yl) = (c * dx + s * dy, -s * dx + c * dy);
                let d2 = xl * xl + yl * yl;
                if d2 < 1e-12 {
                    0.0
                } else {
                    2.0 * yl / d2
                }
            }
            Tracker::Feedforward => {
                // The path's own curvature, plus feedback on lateral and heading error with
                // gains from the lookahead L (critically damped over a distance of L).
                // Feedforward: the mean curvature over the arc the coming step drives.
                let (px, py, pth, _) = self.frame_along(self.progress_m, back);
                let ds = (car.speed.abs().max(0.1) * dt).max(1e-3);
                let (_, _, pth2, _) = self.frame_along((self.progress_m + ds).min(sb.max(self.progress_m + 1e-3)), back);
                let kref = nomopp_proto::validate::wrap_angle(pth2 - pth) / ds;
                let (dx, dy) = (body.x - px, body.y - py);
                let e_y = -pth.sin() * dx + pth.cos() * dy;
                let e_th = nomopp_proto::validate::wrap_angle(body.theta - pth);
                let l = p.lookahead_m;
                kref - e_y / (l * l) - 2.0 * e_th / l
            }
        };
        let k = k.clamp(-p.max_curvature(), p.max_curvature());
        let k = if back { -k } else { k };
        if self.mode != Mode::Driving {
            // Waiting or held: brake, but keep steering along the path while still rolling
            // (braking straight on a curve runs the car off it, into the wall beside it).
            return (0.0, k);
        }
        // Slow down to stop at the end of the stretch (a cusp or the goal): v^2 = 2 a d, and a
        // little creep to get there.
        let last = self.stretch + 1 >= self.stretches.len();
        let stop_dist = if last { remaining.max(to_goal) } else { (sb - self.progress_m).max(0.0) };
        let top = if back { p.reverse_speed_mps.min(p.speed_mps) } else { p.speed_mps };
        let creep = if last || stop_dist > 0.05 { 0.15_f64.min(top) } else { 0.0 };
        let v = top.min((2.0 * p.accel_mps2 * stop_dist).sqrt()).max(creep);
        (if back { -v } else { v }, k)
    }

    /// Holds the robot until [`Follower::resume`] (planner lost).
    pub fn hold(&mut self, now: f64) {
        if self.mode != Mode::Done {
            self.mode = Mode::Stopped { since: now };
        }
    }

    /// Ends a hold or a wait.
    pub fn resume(&mut self) {
        if matches!(self.mode, Mode::Stopped { .. } | Mode::Waiting { .. }) {
            self.mode = Mode::Driving;
        }
    }

    /// Replaces the path (a follow) and its directions, re-projecting the robot on it: on the
    /// stretch of the direction it is driving nearest to it.
    fn set_path(&mut self, mut path: Vec<Pose>, directions: &[Direction], pose: &Pose) {
        if path.is_empty() {
            path.push(*pose);
        }
        let backward = self.backward();
        self.cum = cumulative_arc(&path);
        self.path = path;
        self.stretches = stretches(&self.cum, directions);
        self.progress_m = self.nearest_s(pose, 0.0, f64::INFINITY);
        let here = self.progress_m;
        self.stretch = self
            .stretches
            .iter()
            .position(|&(a, b, back)| here >= a - 1e-9 && here <= b + 1e-9 && back == backward)
            .or_else(|| self.stretches.iter().position(|&(a, b, _)| here >= a - 1e-9 && here <= b + 1e-9))
            .unwrap_or(0);
    }

    /// Applies a Replan for this plan (others and old revisions are ignored).
    ///
    /// `follow` takes the Replan's whole `path` when it has one, else splices `subpath` over
    /// `path[from_index..=rejoin_index]` of the current revision; `wait` holds for `wait_s`
    /// (1 s when absent) from `now`; `stop` holds until a later Replan.
    pub fn apply(&mut self, r: &Replan, pose: &Pose, now: f64) -> Applied {
        if r.plan_id != self.plan_id || r.revision <= self.revision || self.mode == Mode::Done {
            return Applied::Ignored;
        }
        let new_path = if !r.path.is_empty() {
            Some(r.path.clone())
        } else if !r.subpath.is_empty() {
            splice(&self.path, r.from_index as usize, r.rejoin_index as usize, &r.subpath)
        } else {
            None
        };
        if r.action == ReplanAction::Follow && new_path.is_none() {
            return Applied::Ignored;
        }
        self.revision = r.revision;
        if let Some(p) = new_path {
            let dirs = r.directions.as_deref().filter(|d| d.len() == p.len()).unwrap_or(&[]);
            self.set_path(p, dirs, pose);
        }
        match r.action {
            ReplanAction::Follow => {
                self.mode = Mode::Driving;
                Applied::Followed
            }
            ReplanAction::Wait => {
                let w = r.wait_s.filter(|w| w.is_finite() && *w >= 0.0).unwrap_or(1.0);
                self.mode = Mode::Waiting { until: now + w };
                Applied::Waiting
            }
            ReplanAction::Stop => {
                self.mode = Mode::Stopped { since: now };
                Applied::Stopped
            }
        }
    }
}

/// `old[..from] + sub + old[rejoin+1..]`, or `None` when the indices do not fit.
pub fn splice(old: &[Pose], from: usize, rejoin: usize, sub: &[Pose]) -> Option<Vec<Pose>> {
    if from > rejoin || rejoin >= old.len() {
        return None;
    }
    let mut out = Vec::with_capacity(old.len() + sub.len());
    out.extend_from_slice(&old[..from]);
    out.extend_from_slice(sub);
    out.extend_from_slice(&old[rejoin + 1..]);
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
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
}
