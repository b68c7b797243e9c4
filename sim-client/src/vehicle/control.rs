//! The follower's command for each step ([`Follower::command`]): progress along the stretch
//! it drives, turning round at a cusp, arriving, the steering law ([`Tracker`]) with the car
//! turned round while backing, and the speed profile that stops at the stretch's end.
use super::{Car, CarParams, Follower, Mode, Tracker};
use nomopp_proto::msg::Pose;

impl Follower {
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
}
