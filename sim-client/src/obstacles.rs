//! Obstacles in simulated time: where each disc is and how fast it moves, step by step.
//!
//! Built from an [`ObstacleSpec`] with the run's randomness applied (appearance time and
//! motion phase). Path-anchored obstacles (`on_path`, `cross_path`) have no place until the
//! anchoring robot's first global plan arrives: [`SimObstacle::anchor`] places them on it.
//! A hidden obstacle (not yet appeared, or not yet placed) is neither published nor checked.
use crate::scenario::{Motion, ObstacleSpec, PathAnchor};
use crate::truth::clearance;
use nomopp_proto::msg::{Obstacle, Pose};
use nomopp_planning::grid::OccupancyGrid;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

enum Kind {
    Fixed { at: Option<(f64, f64)>, anchor: Option<PathAnchor> },
    /// Ping-pong (open) or round (closed) along a polyline.
    Poly { pts: Vec<(f64, f64)>, closed: bool, speed: f64 },
    Cross { anchor: PathAnchor, half_span_m: f64, speed: f64, pts: Option<Vec<(f64, f64)>> },
    Walk { rng: ChaCha8Rng, heading: f64, speed: f64, turn_every_s: f64, next_turn: f64 },
}

/// One obstacle of a run.
pub struct SimObstacle {
    /// Id (its key chunk).
    pub id: String,
    /// Disc radius, metres.
    pub radius: f64,
    /// Appears at this simulated time (jitter applied).
    pub appear_s: f64,
    /// Motion phase, seconds (jitter applied).
    pub phase_s: f64,
    /// Appears only once this robot (index) is within `.1` metres.
    pub trigger: Option<(usize, f64)>,
    kind: Kind,
    /// Whether it is in the world now.
    pub visible: bool,
    /// Position now.
    pub pos: (f64, f64),
    /// Velocity now.
    pub vel: (f64, f64),
    /// Positions while visible, sampled at 10 Hz (for pictures).
    pub track: Vec<(f64, f64)>,
    /// Seconds spent giving way to standing robots: its beat runs that much later.
    paused_s: f64,
}

/// Gap a mover keeps to a robot standing in its way, metres (surface to surface).
pub const GIVE_WAY_GAP_M: f64 = 0.1;

/// Polyline lengths and the point and direction at arc length `s`.
fn poly_at(pts: &[(f64, f64)], closed: bool, s: f64) -> ((f64, f64), (f64, f64)) {
    let mut segs: Vec<((f64, f64), (f64, f64), f64)> = pts.windows(2).map(|w| (w[0], w[1], dist(w[0], w[1]))).collect();
    if closed && pts.len() > 2 {
        segs.push((pts[pts.len() - 1], pts[0], dist(pts[pts.len() - 1], pts[0])));
    }
    let total: f64 = segs.iter().map(|s| s.2).sum();
    if total <= 1e-9 {
        return (pts[0], (0.0, 0.0));
    }
    let (mut s, sign) = if closed {
        (s.rem_euclid(total), 1.0)
    } else {
        let m = s.rem_euclid(2.0 * total);
        if m <= total {
            (m, 1.0)
        } else {
            (2.0 * total - m, -1.0)
        }
    };
    let last = segs.len() - 1;
    for (i, (a, b, l)) in segs.iter().enumerate() {
        if s <= *l || i == last {
            let t = if *l > 0.0 { (s / l).min(1.0) } else { 0.0 };
            let dir = if *l > 0.0 { ((b.0 - a.0) / l, (b.1 - a.1) / l) } else { (0.0, 0.0) };
            return ((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)), (dir.0 * sign, dir.1 * sign));
        }
        s -= l;
    }
    (pts[0], (0.0, 0.0))
}

fn dist(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0).hypot(a.1 - b.1)
}

/// The point at `fraction` of `path`'s length and the unit left normal there.
pub fn path_point(path: &[Pose], fraction: f64) -> ((f64, f64), (f64, f64)) {
    let total: f64 = path.windows(2).map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y)).sum();
    let mut s = fraction.clamp(0.0, 1.0) * total;
    for w in path.windows(2) {
        let l = (w[1].x - w[0].x).hypot(w[1].y - w[0].y);
        if s <= l && l > 0.0 {
            let t = s / l;
            let (dx, dy) = ((w[1].x - w[0].x) / l, (w[1].y - w[0].y) / l);
            return ((w[0].x + t * (w[1].x - w[0].x), w[0].y + t * (w[1].y - w[0].y)), (-dy, dx));
        }
        s -= l;
    }
    let p = path[path.len() - 1];
    ((p.x, p.y), (-p.theta.sin(), p.theta.cos()))
}

impl SimObstacle {
    /// The obstacle of `spec` for a run: `rng` draws its jitter (up to `jitter_s` seconds
    /// of appearance delay and motion phase); `robot_index` finds trigger robots; `run_seed`
    /// is mixed into random walkers' seeds.
    pub fn new(spec: &ObstacleSpec, rng: &mut ChaCha8Rng, jitter_s: f64, run_seed: u64, robot_index: impl Fn(&str) -> Option<usize>) -> Self {
        let j = |rng: &mut ChaCha8Rng| if jitter_s > 0.0 { rng.random_range(0.0..jitter_s) } else { 0.0 };
        let appear_s = spec.appear_s + j(rng);
        let phase_s = j(rng);
        let (kind, pos) = match &spec.motion {
            Motion::Stationary { at, on_path } => (
                Kind::Fixed { at: at.map(|p| (p.x, p.y)), anchor: on_path.clone() },
                at.map(|p| (p.x, p.y)).unwrap_or((f64::NAN, f64::NAN)),
            ),
            Motion::Line { from, to, speed } => {
                (Kind::Poly { pts: vec![(from.x, from.y), (to.x, to.y)], closed: false, speed: *speed }, (from.x, from.y))
            }
            Motion::Loop { waypoints, speed } => (
                Kind::Poly { pts: waypoints.iter().map(|p| (p.x, p.y)).collect(), closed: true, speed: *speed },
                (waypoints[0].x, waypoints[0].y),
            ),
            Motion::CrossPath { anchor, half_span_m, speed } => (
                Kind::Cross { anchor: anchor.clone(), half_span_m: *half_span_m, speed: *speed, pts: None },
                (f64::NAN, f64::NAN),
            ),
            Motion::RandomWalk { start, speed, seed, turn_every_s } => {
                let mut r = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ run_seed);
                let heading = r.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                (Kind::Walk { rng: r, heading, speed: *speed, turn_every_s: *turn_every_s, next_turn: 0.0 }, (start.x, start.y))
            }
        };
        let anchor_robot = match &spec.motion {
            Motion::Stationary { on_path: Some(a), .. } | Motion::CrossPath { anchor: a, .. } => Some(a.robot.as_str()),
            _ => None,
        };
        let trigger = spec.trigger_distance_m.and_then(|d| {
            let who = spec.trigger_robot.as_deref().or(anchor_robot)?;
            robot_index(who).map(|i| (i, d))
        });
        let trigger = trigger.or_else(|| spec.trigger_distance_m.map(|d| (0, d)));
        SimObstacle { id: spec.id.clone(), radius: spec.radius, appear_s, phase_s, trigger, kind, visible: false, pos, vel: (0.0, 0.0), track: Vec::new(), paused_s: 0.0 }
    }

    /// The robot whose first path places this obstacle, if it is anchored and not yet placed.
    pub fn waiting_for_anchor(&self) -> Option<&str> {
        match &self.kind {
            Kind::Fixed { at: None, anchor: Some(a) } => Some(&a.robot),
            Kind::Cross { anchor, pts: None, .. } => Some(&anchor.robot),
            _ => None,
        }
    }

    /// Places an anchored obstacle on `path` (the anchoring robot's first plan), keeping its
    /// disc out of the walls.
    pub fn anchor(&mut self, path: &[Pose], grid: &OccupancyGrid) {
        if path.len() < 2 {
            return;
        }
        let r = self.radius;
        match &mut self.kind {
            Kind::Fixed { at, anchor: Some(a) } if at.is_none() => {
                let ((x, y), (nx, ny)) = path_point(path, a.fraction);
                for k in [1.0, 0.5, 0.0] {
                    let p = (x + nx * a.offset_m * k, y + ny * a.offset_m * k);
                    if clearance(grid, p.0, p.1, r + 0.1) >= r + 0.05 || k == 0.0 {
                        *at = Some(p);
                        self.pos = p;
                        break;
                    }
                }
            }
            Kind::Cross { anchor, half_span_m, pts, .. } if pts.is_none() => {
                let ((x, y), (nx, ny)) = path_point(path, anchor.fraction);
                let reach = |sign: f64| {
                    let mut d = 0.0;
                    while d + 0.05 <= *half_span_m {
                        let q = (x + sign * nx * (d + 0.05), y + sign * ny * (d + 0.05));
                        if clearance(grid, q.0, q.1, r + 0.1) < r + 0.05 {
                            break;
                        }
                        d += 0.05;
                    }
                    (x + sign * nx * d, y + sign * ny * d)
                };
                let (a, b) = (reach(1.0), reach(-1.0));
                self.pos = a;
                *pts = Some(vec![a, b]);
            }
            _ => {}
        }
    }

    /// Advances to simulated time `t` (step `dt`); `robots` are the robots' positions (for
    /// triggers). Returns true when it appeared at this step.
    pub fn update(&mut self, t: f64, dt: f64, robots: &[(f64, f64)], grid: &OccupancyGrid) -> bool {
        let placed = self.waiting_for_anchor().is_none();
        let mut appeared = false;
        if !self.visible && placed && t >= self.appear_s {
            let near = match self.trigger {
                Some((i, d)) => robots.get(i).map(|p| dist(*p, self.pos) <= d).unwrap_or(true),
                None => true,
            };
            if near {
                self.visible = true;
                appeared = true;
            }
        }
        if !self.visible {
            return false;
        }
        let since = t - self.appear_s + self.phase_s - self.paused_s;
        let r = self.radius;
        match &mut self.kind {
            Kind::Fixed { .. } => self.vel = (0.0, 0.0),
            Kind::Poly { pts, closed, speed } => {
                let (p, d) = poly_at(pts, *closed, since * *speed);
                self.pos = p;
                self.vel = (d.0 * *speed, d.1 * *speed);
            }
            Kind::Cross { pts: Some(pts), speed, .. } => {
                let (p, d) = poly_at(pts, false, since * *speed);
                self.pos = p;
                self.vel = (d.0 * *speed, d.1 * *speed);
            }
            Kind::Cross { pts: None, .. } => {}
            Kind::Walk { rng, heading, speed, turn_every_s, next_turn } => {
                if t >= *next_turn {
                    *heading = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                    *next_turn = t + *turn_every_s;
                }
                self.vel = (0.0, 0.0);
                for _ in 0..8 {
                    let q = (self.pos.0 + heading.cos() * *speed * dt, self.pos.1 + heading.sin() * *speed * dt);
                    if clearance(grid, q.0, q.1, r + 0.1) >= r + 0.05 {
                        self.pos = q;
                        self.vel = (heading.cos() * *speed, heading.sin() * *speed);
                        break;
                    }
                    *heading = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                }
            }
        }
        appeared
    }

    /// People and forklifts do not walk into a robot that stands still on its way (the
    /// caller leaves out robots parked at their goals): a step from `before` that brings
    /// this mover closer than [`GIVE_WAY_GAP_M`] to one of the `standing` robots
    /// (x, y, radius) is taken back, and it stands this step (its beat resumes where it
    /// stopped). Moving robots get no such courtesy: keeping clear of movers is the
    /// planner's job. Without it a robot held by a planner outage (it may not drive
    /// unsupervised) is walked into by the crowd, which no planner could prevent.
    pub fn give_way(&mut self, before: (f64, f64), dt: f64, standing: &[(f64, f64, f64)]) {
        if !self.visible || !before.0.is_finite() || !before.1.is_finite() {
            return;
        }
        let blocked = standing.iter().any(|&(x, y, r)| {
            let reach = self.radius + r + GIVE_WAY_GAP_M;
            let now = dist(self.pos, (x, y));
            now < reach && now < dist(before, (x, y))
        });
        if blocked {
            self.pos = before;
            self.vel = (0.0, 0.0);
            self.paused_s += dt;
        }
    }

    /// The wire message for its state at `stamp`.
    pub fn message(&self, stamp: f64) -> Obstacle {
        Obstacle { x: self.pos.0, y: self.pos.1, radius: self.radius, vx: self.vel.0, vy: self.vel.1, stamp }
    }

    /// Whether it moves at all (for pictures: green movers, purple standers).
    pub fn is_moving(&self) -> bool {
        !matches!(self.kind, Kind::Fixed { .. })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mover_stands_for_a_standing_robot_and_resumes_its_beat() {
        let g = OccupancyGrid::free(200, 100, 0.1, (0.0, 0.0)).unwrap();
        let line = Motion::Line { from: Point { x: 1.0, y: 5.0 }, to: Point { x: 19.0, y: 5.0 }, speed: 1.0 };
        let mut o = SimObstacle::new(&spec(line), &mut ChaCha8Rng::seed_from_u64(1), 0.0, 1, |_| None);
        let robot = [(6.0, 5.0, 0.3)];
        let mut t = 1.0;
        let mut closest = f64::INFINITY;
        while t < 12.0 {
            let before = o.pos;
            o.update(t, 0.05, &[], &g);
            o.give_way(before, 0.05, &robot);
            closest = closest.min(dist(o.pos, (6.0, 5.0)));
            t += 0.05;
        }
        assert!(closest >= 0.2 + 0.3 + GIVE_WAY_GAP_M - 1e-9, "walked into the standing robot: {closest}");
        // The robot leaves; the mover goes on from where it stood.
        let before = o.pos;
        o.update(t, 0.05, &[], &g);
        o.give_way(before, 0.05, &[]);
        assert!(o.pos.0 > before.0 && o.vel.0 > 0.0);
    }
    use nomopp_proto::msg::Point;

    fn spec(motion: Motion) -> ObstacleSpec {
        ObstacleSpec { id: "o".into(), radius: 0.2, appear_s: 1.0, trigger_distance_m: None, trigger_robot: None, motion }
    }

    #[test]
    fn a_line_walker_goes_back_and_forth() {
        let g = OccupancyGrid::free(100, 100, 0.1, (0.0, 0.0)).unwrap();
        let s = spec(Motion::Line { from: Point { x: 1.0, y: 1.0 }, to: Point { x: 3.0, y: 1.0 }, speed: 1.0 });
        let mut o = SimObstacle::new(&s, &mut ChaCha8Rng::seed_from_u64(0), 0.0, 0, |_| None);
        assert!(!o.update(0.5, 0.05, &[], &g) && !o.visible);
        assert!(o.update(1.0, 0.05, &[], &g));
        o.update(2.5, 0.05, &[], &g);
        assert!((o.pos.0 - 2.5).abs() < 1e-9 && o.vel.0 > 0.0);
        o.update(4.5, 0.05, &[], &g);
        assert!((o.pos.0 - 1.5).abs() < 1e-9 && o.vel.0 < 0.0, "{:?} {:?}", o.pos, o.vel);
    }

    #[test]
    fn an_anchored_obstacle_waits_for_its_path() {
        let g = OccupancyGrid::free(100, 100, 0.1, (0.0, 0.0)).unwrap();
        let s = spec(Motion::Stationary { at: None, on_path: Some(PathAnchor { robot: "r1".into(), fraction: 0.5, offset_m: 0.5 }) });
        let mut o = SimObstacle::new(&s, &mut ChaCha8Rng::seed_from_u64(0), 0.0, 0, |_| Some(0));
        assert_eq!(o.waiting_for_anchor(), Some("r1"));
        assert!(!o.update(5.0, 0.05, &[(0.0, 0.0)], &g));
        let path: Vec<Pose> = (0..=10).map(|i| Pose::new(1.0 + i as f64 * 0.8, 5.0, 0.0)).collect();
        o.anchor(&path, &g);
        assert!(o.update(5.0, 0.05, &[(0.0, 0.0)], &g));
        assert!((o.pos.0 - 5.0).abs() < 1e-9 && (o.pos.1 - 5.5).abs() < 1e-9, "{:?}", o.pos);
    }

    #[test]
    fn a_random_walker_stays_out_of_walls() {
        let mut g = OccupancyGrid::free(40, 40, 0.1, (0.0, 0.0)).unwrap();
        for c in 0..40 {
            g.set(c, 20, 100);
        }
        let s = spec(Motion::RandomWalk { start: Point { x: 2.0, y: 1.0 }, speed: 1.0, seed: 3, turn_every_s: 0.5 });
        let mut o = SimObstacle::new(&s, &mut ChaCha8Rng::seed_from_u64(0), 0.0, 9, |_| None);
        let mut t = 1.0;
        while t < 30.0 {
            o.update(t, 0.05, &[], &g);
            assert!(!crate::truth::disc_hits_wall(&g, o.pos.0, o.pos.1, 0.2), "{:?}", o.pos);
            t += 0.05;
        }
    }
}
