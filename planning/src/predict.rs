//! Motion in message time and the first predicted contact between two discs.
//!
//! Everything here is a pure function of its arguments: times are `stamp`s on the world's
//! clock (the simulator's, or the robots' shared one), passed in by the caller, never read
//! from a clock. This is what makes prediction deterministic and testable.
//!
//! A [`Trajectory`] is a disc whose centre moves piecewise linearly in time: a robot driving
//! its path at constant speed (one knot per path pose, parked at the goal afterwards) or
//! speeding up to it ([`SpeedUp`], knots at most [`SPEED_UP_KNOT_M`] apart meanwhile), or an
//! obstacle moving on a straight line (the contract's `x + vx*(t - stamp)`). Between two
//! consecutive knots of either trajectory both move linearly, so their relative position is
//! `D + W*tau` and the discs touch when `|D + W*tau| = ra + rb`: a quadratic in `tau`, solved
//! in closed form per interval. This is the paper's equations 7-10 (intersection of two
//! straight motions) generalised to discs with radii and to paths with many segments.
use crate::geom::Pose;

/// `sqrt(dx^2 + dy^2)`: libm's `hypot` guards against overflow we cannot meet here and
/// was a quarter of the tracker's time in the latency bench.
#[inline]
fn norm(dx: f64, dy: f64) -> f64 {
    (dx * dx + dy * dy).sqrt()
}

/// Most path length between two knots while a [`SpeedUp`] accelerates, metres: the chord
/// between two knots runs ahead of the accelerating car by at most `a*dt^2/8`, 2.6 cm at
/// 0.25 m from rest at 1.5 m/s².
pub const SPEED_UP_KNOT_M: f64 = 0.25;

/// Least braking deceleration, m/s², a stopping distance is computed with (a smaller or
/// unset one would put the rest point out of reach).
pub const MIN_BRAKE_DECEL_MPS2: f64 = 0.1;

/// How far a robot at speed `v` (m/s, either way) goes before it stands: on at that speed
/// for `lag_s` (until an order reaches it), then braking at `decel_mps2` (at least
/// [`MIN_BRAKE_DECEL_MPS2`]): `v * lag + v² / 2a`.
#[inline]
pub fn stopping_distance(v: f64, lag_s: f64, decel_mps2: f64) -> f64 {
    let v = v.abs();
    v * lag_s.max(0.0) + v * v / (2.0 * decel_mps2.max(MIN_BRAKE_DECEL_MPS2))
}

/// How a robot's speed evolves along its path: from `v0`, accelerating at `accel_mps2` to
/// `v_max`, then on at `v_max`. A car that sets off after a wait, or is still speeding up,
/// is at a place later than a constant `v0` would put it and earlier than a constant
/// `v_max`; both were wrong in opposite ways (the first took a car that had just set off
/// for one crawling through a crossing, and told it to wait again).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedUp {
    /// Speed at the start, m/s (at least 0).
    pub v0: f64,
    /// Cruise speed, m/s.
    pub v_max: f64,
    /// Acceleration up to the cruise speed, m/s².
    pub accel_mps2: f64,
}

impl SpeedUp {
    /// Constant `speed` (no acceleration phase).
    pub fn constant(speed: f64) -> Self {
        SpeedUp { v0: speed, v_max: speed, accel_mps2: 0.0 }
    }

    /// The profile from `v0` (clamped at 0) up to `v_max` (never below `v0`).
    pub fn from(v0: f64, v_max: f64, accel_mps2: f64) -> Self {
        let v0 = v0.max(0.0);
        SpeedUp { v0, v_max: v_max.max(v0), accel_mps2: accel_mps2.max(0.0) }
    }

    /// Whether the robot never moves on this profile.
    pub fn stands(&self) -> bool {
        self.v_max <= 0.0 || (self.v0 <= 0.0 && self.accel_mps2 <= 0.0)
    }

    /// Path length covered while accelerating, metres (0 without an acceleration phase).
    pub fn accel_distance_m(&self) -> f64 {
        if self.accel_mps2 > 0.0 && self.v_max > self.v0 {
            (self.v_max * self.v_max - self.v0 * self.v0) / (2.0 * self.accel_mps2)
        } else {
            0.0
        }
    }

    /// Seconds to drive `d` metres from the start (infinite if it never gets there).
    pub fn time_for(&self, d: f64) -> f64 {
        let d = d.max(0.0);
        if d == 0.0 {
            return 0.0;
        }
        if self.stands() {
            return f64::INFINITY;
        }
        let d_acc = self.accel_distance_m();
        if d_acc <= 0.0 {
            return d / self.v0.max(self.v_max);
        }
        let a = self.accel_mps2;
        if d <= d_acc {
            (-self.v0 + (self.v0 * self.v0 + 2.0 * a * d).sqrt()) / a
        } else {
            (self.v_max - self.v0) / a + (d - d_acc) / self.v_max
        }
    }
}

/// A disc moving piecewise linearly in time.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// `(t, x, y)` knots, strictly increasing in `t`; at least one.
    knots: Vec<(f64, f64, f64)>,
    /// Velocity before the first knot.
    v_before: (f64, f64),
    /// Velocity after the last knot.
    v_after: (f64, f64),
    /// Disc radius, metres.
    pub radius: f64,
}

/// One piece of a trajectory: over `[t0, t1]` the centre is at `p0 + v * (t - t0)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    /// Start time.
    pub t0: f64,
    /// End time (may be infinite for the tail after the last knot).
    pub t1: f64,
    /// Centre at `t0`.
    pub p0: (f64, f64),
    /// Velocity over the piece.
    pub v: (f64, f64),
}

impl Piece {
    /// Centre at `t`.
    pub fn at(&self, t: f64) -> (f64, f64) {
        (self.p0.0 + self.v.0 * (t - self.t0), self.p0.1 + self.v.1 * (t - self.t0))
    }
}

/// A predicted contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// World time of first contact.
    pub t: f64,
    /// Centre of the first disc then.
    pub a: (f64, f64),
    /// Centre of the second disc then.
    pub b: (f64, f64),
}

impl Contact {
    /// The contact point, on the line between the centres, weighted by the radii.
    pub fn point(&self, ra: f64, rb: f64) -> (f64, f64) {
        let w = if ra + rb > 0.0 { ra / (ra + rb) } else { 0.5 };
        (self.a.0 + w * (self.b.0 - self.a.0), self.a.1 + w * (self.b.1 - self.a.1))
    }
}

impl Trajectory {
    /// An obstacle at `(x, y)` at `stamp` moving with constant velocity `(vx, vy)` for ever
    /// (before and after `stamp`).
    pub fn linear(x: f64, y: f64, vx: f64, vy: f64, stamp: f64, radius: f64) -> Self {
        Trajectory { knots: vec![(stamp, x, y)], v_before: (vx, vy), v_after: (vx, vy), radius }
    }

    /// A disc standing still at `(x, y)`.
    pub fn stationary(x: f64, y: f64, radius: f64) -> Self {
        Self::linear(x, y, 0.0, 0.0, 0.0, radius)
    }

    /// A robot at arc length `s0` along `path` at time `t0`, driving the rest of it at
    /// `speed` and then parked at the last pose. Standing still at `s0` if `speed <= 0`.
    pub fn along_path(path: &[Pose], s0: f64, t0: f64, speed: f64, radius: f64) -> Self {
        Self::along_path_until(path, s0, t0, speed, radius, f64::INFINITY)
    }

    /// [`Trajectory::along_path`] cut after the first knot past `t_max`: the same motion up
    /// to `t_max`, for predictions that never look further (O(horizon) instead of O(path)).
    /// Past the cut the disc is taken to stand still, so only query up to `t_max`.
    pub fn along_path_until(path: &[Pose], s0: f64, t0: f64, speed: f64, radius: f64, t_max: f64) -> Self {
        if path.is_empty() {
            return Self::stationary(0.0, 0.0, radius);
        }
        Self::along_from(path, point_at_arc_length(path, s0), t0, SpeedUp::constant(speed), radius, t_max)
    }

    /// [`Trajectory::along_path_until`] with the path's [`cumulative_arc`].
    pub fn along_measured_until(path: &[Pose], arc: &[f64], s0: f64, t0: f64, speed: f64, radius: f64, t_max: f64) -> Self {
        Self::speeding_up_until(path, arc, s0, t0, SpeedUp::constant(speed), radius, t_max)
    }

    /// [`Trajectory::along_measured_until`] on a [`SpeedUp`] profile: from `s0` at `t0`
    /// with `profile.v0`, accelerating to `profile.v_max`.
    pub fn speeding_up_until(path: &[Pose], arc: &[f64], s0: f64, t0: f64, profile: SpeedUp, radius: f64, t_max: f64) -> Self {
        if path.is_empty() {
            return Self::stationary(0.0, 0.0, radius);
        }
        Self::along_from(path, point_at_measured(path, arc, s0), t0, profile, radius, t_max)
    }

    /// From `(x0, y0)` on segment `i0` of `path` at `t0`, the rest of the path on `profile`.
    fn along_from(path: &[Pose], (x0, y0, i0): (f64, f64, usize), t0: f64, profile: SpeedUp, radius: f64, t_max: f64) -> Self {
        let mut knots = Vec::with_capacity((path.len() - i0 + 1).min(256));
        knots.push((t0, x0, y0));
        if !profile.stands() {
            let d_acc = profile.accel_distance_m();
            // Path length driven so far, and where the last knot is.
            let mut s = 0.0;
            let (mut px, mut py) = (x0, y0);
            'path: for p in &path[i0 + 1..] {
                let d = norm(p.x - px, p.y - py);
                if d <= 1e-12 {
                    continue;
                }
                // While accelerating, a knot every SPEED_UP_KNOT_M along the segment (the
                // first one past the ramp's end included); then the segment's end.
                let ramp_knots = ((d_acc - s).clamp(0.0, d) / SPEED_UP_KNOT_M).ceil() as usize;
                let fractions = (1..=ramp_knots).map(|j| (j as f64 * SPEED_UP_KNOT_M / d).min(1.0)).chain(std::iter::once(1.0));
                let (sx, sy) = (px, py);
                for f in fractions {
                    let t = t0 + profile.time_for(s + f * d);
                    if !t.is_finite() {
                        break 'path;
                    }
                    let (x, y) = (sx + f * (p.x - sx), sy + f * (p.y - sy));
                    // A fraction clamped to the segment's end comes twice: kept once.
                    if knots.last().is_some_and(|l| t <= l.0) {
                        continue;
                    }
                    knots.push((t, x, y));
                    if t > t_max {
                        break 'path;
                    }
                }
                s += d;
                px = p.x;
                py = p.y;
            }
        }
        Trajectory { knots, v_before: (0.0, 0.0), v_after: (0.0, 0.0), radius }
    }

    /// A robot seen at `(x, y)` at `t0`, at arc length `s0` of `path` (with its
    /// [`cumulative_arc`]) and rolling at `v0`, braking at `decel_mps2` along the path to
    /// rest, then standing there. A robot told to wait or stop is not where it stands when
    /// the order goes out: at 1 m/s and 1.5 m/s² it rolls another 0.33 m, and a robot that
    /// took it for standing at its last pose drove into that third of a metre. The knots
    /// follow the path from the robot's own pose (the path's displacement from `s0`, so a
    /// car beside its path brakes beside it), at most [`SPEED_UP_KNOT_M`] apart.
    #[allow(clippy::too_many_arguments)]
    pub fn braking_along(path: &[Pose], arc: &[f64], s0: f64, (x, y): (f64, f64), t0: f64, v0: f64, decel_mps2: f64, radius: f64) -> Self {
        let v0 = v0.max(0.0);
        if path.len() < 2 || v0 <= 1e-9 || decel_mps2 <= 0.0 || !v0.is_finite() {
            return Trajectory { knots: vec![(t0, x, y)], v_before: (0.0, 0.0), v_after: (0.0, 0.0), radius };
        }
        let total = arc.last().copied().unwrap_or(0.0);
        let stop = stopping_distance(v0, 0.0, decel_mps2).min((total - s0).max(0.0));
        let n = ((stop / SPEED_UP_KNOT_M).ceil() as usize).max(1);
        let (bx, by, _) = point_at_measured(path, arc, s0);
        let mut knots = Vec::with_capacity(n + 1);
        knots.push((t0, x, y));
        for j in 1..=n {
            let d = stop * j as f64 / n as f64;
            // d = v0 t - a t^2 / 2, the earlier root.
            let t = t0 + (v0 - (v0 * v0 - 2.0 * decel_mps2 * d).max(0.0).sqrt()) / decel_mps2;
            let (px, py, _) = point_at_measured(path, arc, s0 + d);
            if knots.last().is_some_and(|l: &(f64, f64, f64)| t <= l.0) {
                continue;
            }
            knots.push((t, x + px - bx, y + py - by));
        }
        Trajectory { knots, v_before: (0.0, 0.0), v_after: (0.0, 0.0), radius }
    }

    /// A disc through `(t, x, y)` knots, standing still before the first and after the
    /// last. `None` unless there is at least one knot, all finite, strictly increasing in `t`
    /// (a knot at the same time as the one before it is dropped).
    pub fn from_knots(knots: Vec<(f64, f64, f64)>, radius: f64) -> Option<Self> {
        let mut kept: Vec<(f64, f64, f64)> = Vec::with_capacity(knots.len());
        for k in knots {
            if !(k.0.is_finite() && k.1.is_finite() && k.2.is_finite()) {
                return None;
            }
            match kept.last() {
                Some(p) if k.0 < p.0 => return None,
                Some(p) if k.0 == p.0 => continue,
                _ => kept.push(k),
            }
        }
        (!kept.is_empty()).then_some(Trajectory { knots: kept, v_before: (0.0, 0.0), v_after: (0.0, 0.0), radius })
    }

    /// Centre at time `t`.
    pub fn position(&self, t: f64) -> (f64, f64) {
        let k = &self.knots;
        let first = k[0];
        if t <= first.0 {
            return (first.1 + self.v_before.0 * (t - first.0), first.2 + self.v_before.1 * (t - first.0));
        }
        let last = k[k.len() - 1];
        if t >= last.0 {
            return (last.1 + self.v_after.0 * (t - last.0), last.2 + self.v_after.1 * (t - last.0));
        }
        let i = k.partition_point(|kn| kn.0 <= t) - 1;
        let (a, b) = (k[i], k[i + 1]);
        let w = (t - a.0) / (b.0 - a.0);
        (a.1 + w * (b.1 - a.1), a.2 + w * (b.2 - a.2))
    }

    /// The smallest axis-aligned box holding the centre over `[t0, t1]`, as
    /// `(min_x, min_y, max_x, max_y)`: exact, since the centre moves linearly between knots.
    pub fn bounds(&self, t0: f64, t1: f64) -> (f64, f64, f64, f64) {
        let (t0, t1) = if t0 <= t1 { (t0, t1) } else { (t1, t0) };
        let (a, b) = (self.position(t0), self.position(t1));
        let mut bb = (a.0.min(b.0), a.1.min(b.1), a.0.max(b.0), a.1.max(b.1));
        for &(t, x, y) in &self.knots {
            if t > t0 && t < t1 {
                bb = (bb.0.min(x), bb.1.min(y), bb.2.max(x), bb.3.max(y));
            }
        }
        bb
    }

    /// The centre's positions at `t0`, at every knot strictly between, and at `t1`: the
    /// polyline it moves along over `[t0, t1]` (straight between consecutive points).
    pub fn polyline(&self, t0: f64, t1: f64) -> Vec<(f64, f64)> {
        let (t0, t1) = if t0 <= t1 { (t0, t1) } else { (t1, t0) };
        let mut pts = vec![self.position(t0)];
        pts.extend(self.knots.iter().filter(|k| k.0 > t0 && k.0 < t1).map(|k| (k.1, k.2)));
        pts.push(self.position(t1));
        pts
    }

    /// Time of the last knot (for a robot: when it reaches the end of its path).
    pub fn end_time(&self) -> f64 {
        self.knots[self.knots.len() - 1].0
    }

    /// The `(t, x, y)` knots.
    pub fn knots(&self) -> &[(f64, f64, f64)] {
        &self.knots
    }

    /// The pieces covering `[t_from, t_to]` in order, each clipped to it (`t_to` may be
    /// infinite: the last piece is then the tail after the last knot).
    pub fn pieces(&self, t_from: f64, t_to: f64) -> Vec<Piece> {
        let k = &self.knots;
        let mut out = Vec::new();
        if !(t_to >= t_from) {
            return out;
        }
        let mut push = |t0: f64, t1: f64, p0: (f64, f64), v: (f64, f64)| {
            let (a, b) = (t0.max(t_from), t1.min(t_to));
            if b >= a {
                let start = (p0.0 + v.0 * (a - t0), p0.1 + v.1 * (a - t0));
                out.push(Piece { t0: a, t1: b, p0: start, v });
            }
        };
        let first = k[0];
        if t_from < first.0 {
            let dt = t_from - first.0;
            push(t_from, first.0, (first.1 + self.v_before.0 * dt, first.2 + self.v_before.1 * dt), self.v_before);
        }
        for w in k.windows(2) {
            let (a, b) = (w[0], w[1]);
            let dt = b.0 - a.0;
            if dt > 0.0 {
                push(a.0, b.0, (a.1, a.2), ((b.1 - a.1) / dt, (b.2 - a.2) / dt));
            }
        }
        let last = k[k.len() - 1];
        push(last.0, f64::INFINITY, (last.1, last.2), self.v_after);
        out
    }
}

/// Smallest `tau` in `[0, len]` with `|d + w*tau| <= r`, if any.
fn first_root(d: (f64, f64), w: (f64, f64), r: f64, len: f64) -> Option<f64> {
    let c = d.0 * d.0 + d.1 * d.1 - r * r;
    if c <= 0.0 {
        return Some(0.0);
    }
    let a = w.0 * w.0 + w.1 * w.1;
    let b = d.0 * w.0 + d.1 * w.1; // half the linear coefficient
    if a <= 1e-18 || b >= 0.0 {
        return None; // not moving relative to each other, or moving apart
    }
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    // The smaller root, written to avoid cancellation: c / (-b + sqrt(disc)).
    let tau = c / (-b + disc.sqrt());
    (tau <= len).then_some(tau)
}

/// The first time in `[t_from, t_to]` at which the discs of `a` and `b` overlap (touch or
/// interpenetrate), or `None`.
pub fn first_contact(a: &Trajectory, b: &Trajectory, t_from: f64, t_to: f64) -> Option<Contact> {
    if !(t_to >= t_from) {
        return None;
    }
    let r = a.radius + b.radius;
    // The boxes the two centres stay in over the window: apart by more than both radii,
    // no contact (most pairs a busy map asks about end here).
    let (ba, bb) = (a.bounds(t_from, t_to), b.bounds(t_from, t_to));
    if ba.0 - bb.2 > r || bb.0 - ba.2 > r || ba.1 - bb.3 > r || bb.1 - ba.3 > r {
        return None;
    }
    // Walk both trajectories' pieces forward together: between consecutive knot times of
    // either one, both move linearly.
    let (mut wa, mut wb) = (Walker::new(a, t_from), Walker::new(b, t_from));
    let mut t0 = t_from;
    loop {
        let t1 = wa.next_knot(t0).min(wb.next_knot(t0)).min(t_to);
        let (pa, va) = wa.at(t0);
        let (pb, vb) = wb.at(t0);
        let d = (pa.0 - pb.0, pa.1 - pb.1);
        let w = (va.0 - vb.0, va.1 - vb.1);
        if let Some(tau) = first_root(d, w, r, t1 - t0) {
            let t = t0 + tau;
            return Some(Contact { t, a: a.position(t), b: b.position(t) });
        }
        if t1 >= t_to {
            return None;
        }
        t0 = t1;
    }
}

/// A cursor on a trajectory's pieces for times that only move forward: position and
/// velocity at `t` as [`Trajectory::position`] and `velocity_after` give them, without a
/// binary search per query.
struct Walker<'a> {
    tr: &'a Trajectory,
    /// How many knots have times at or before the last query.
    i: usize,
}

impl<'a> Walker<'a> {
    fn new(tr: &'a Trajectory, t: f64) -> Self {
        Walker { tr, i: tr.knots.partition_point(|k| k.0 <= t) }
    }

    /// The first knot time after `t`, or infinity.
    fn next_knot(&mut self, t: f64) -> f64 {
        let k = &self.tr.knots;
        while self.i < k.len() && k[self.i].0 <= t {
            self.i += 1;
        }
        k.get(self.i).map_or(f64::INFINITY, |kn| kn.0)
    }

    /// Position and velocity (on the piece that starts at `t`) at `t`.
    fn at(&mut self, t: f64) -> ((f64, f64), (f64, f64)) {
        let k = &self.tr.knots;
        while self.i < k.len() && k[self.i].0 <= t {
            self.i += 1;
        }
        if self.i == 0 {
            let (t0, x, y) = k[0];
            let v = self.tr.v_before;
            return ((x + v.0 * (t - t0), y + v.1 * (t - t0)), v);
        }
        if self.i == k.len() {
            let (t1, x, y) = k[k.len() - 1];
            let v = self.tr.v_after;
            return ((x + v.0 * (t - t1), y + v.1 * (t - t1)), v);
        }
        let (p, q) = (k[self.i - 1], k[self.i]);
        let dt = q.0 - p.0;
        let v = ((q.1 - p.1) / dt, (q.2 - p.2) / dt);
        ((p.1 + v.0 * (t - p.0), p.2 + v.1 * (t - p.0)), v)
    }
}

/// The point at arc length `s` along `path` (clamped to its ends) and the index of the pose
/// that starts the segment holding it.
pub fn point_at_arc_length(path: &[Pose], s: f64) -> (f64, f64, usize) {
    let mut left = s.max(0.0);
    for i in 0..path.len().saturating_sub(1) {
        let (p, q) = (path[i], path[i + 1]);
        let d = norm(q.x - p.x, q.y - p.y);
        if left <= d {
            let w = if d > 0.0 { left / d } else { 0.0 };
            return (p.x + w * (q.x - p.x), p.y + w * (q.y - p.y), i);
        }
        left -= d;
    }
    let last = path.len().saturating_sub(1);
    path.get(last).map_or((0.0, 0.0, 0), |p| (p.x, p.y, last))
}

/// Projects `(x, y)` onto `path`, searching segments `from_index..` (a robot does not drive
/// backwards along its plan): returns `(arc length, segment index, distance off the path)`.
pub fn project_onto_path(path: &[Pose], x: f64, y: f64, from_index: usize) -> (f64, usize, f64) {
    let mut s_before = 0.0;
    for i in 0..from_index.min(path.len().saturating_sub(1)) {
        s_before += norm(path[i + 1].x - path[i].x, path[i + 1].y - path[i].y);
    }
    project_from(path, x, y, from_index, s_before)
}

/// Arc length from the start of `path` to each of its poses (`arc[0] = 0`): with it, the
/// lookups below cost O(log n) or O(what is searched) instead of a walk from the start.
pub fn cumulative_arc(path: &[Pose]) -> Vec<f64> {
    let mut arc = Vec::with_capacity(path.len());
    let mut s = 0.0;
    for (i, p) in path.iter().enumerate() {
        if i > 0 {
            s += norm(p.x - path[i - 1].x, p.y - path[i - 1].y);
        }
        arc.push(s);
    }
    arc
}

/// [`project_onto_path`] with the path's [`cumulative_arc`]: the same answer, without
/// summing the path up to `from_index`.
pub fn project_onto_measured(path: &[Pose], arc: &[f64], x: f64, y: f64, from_index: usize) -> (f64, usize, f64) {
    debug_assert_eq!(path.len(), arc.len());
    let i = from_index.min(path.len().saturating_sub(1));
    project_from(path, x, y, from_index, arc.get(i).copied().unwrap_or(0.0))
}

/// [`point_at_arc_length`] with the path's [`cumulative_arc`], by binary search.
pub fn point_at_measured(path: &[Pose], arc: &[f64], s: f64) -> (f64, f64, usize) {
    debug_assert_eq!(path.len(), arc.len());
    let n = path.len();
    if n < 2 {
        return path.first().map_or((0.0, 0.0, 0), |p| (p.x, p.y, 0));
    }
    let s = s.max(0.0);
    if s >= arc[n - 1] {
        return (path[n - 1].x, path[n - 1].y, n - 1);
    }
    // The segment i with arc[i] <= s < arc[i + 1] (first such, as the walk finds it).
    let i = arc.partition_point(|a| *a < s).saturating_sub(1).min(n - 2);
    let (p, q) = (path[i], path[i + 1]);
    let d = arc[i + 1] - arc[i];
    let w = if d > 0.0 { ((s - arc[i]) / d).clamp(0.0, 1.0) } else { 0.0 };
    (p.x + w * (q.x - p.x), p.y + w * (q.y - p.y), i)
}

fn project_from(path: &[Pose], x: f64, y: f64, from_index: usize, s_before: f64) -> (f64, usize, f64) {
    let mut best = (s_before, from_index.min(path.len().saturating_sub(1)), f64::INFINITY);
    let mut s = s_before;
    for i in from_index..path.len().saturating_sub(1) {
        // A match on the path, and 5 m of path past it without a better one: done (a robot
        // reports its state many times a second, so it is never far past `from_index`).
        if best.2 < 0.5 && s > best.0 + 5.0 {
            break;
        }
        let (p, q) = (path[i], path[i + 1]);
        let (ux, uy) = (q.x - p.x, q.y - p.y);
        let l2 = ux * ux + uy * uy;
        let t = if l2 > 0.0 { (((x - p.x) * ux + (y - p.y) * uy) / l2).clamp(0.0, 1.0) } else { 0.0 };
        let d = norm(x - (p.x + t * ux), y - (p.y + t * uy));
        if d < best.2 {
            best = (s + t * l2.sqrt(), i, d);
        }
        s += l2.sqrt();
    }
    if path.len() == 1 {
        best.2 = norm(x - path[0].x, y - path[0].y);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stepped_first_contact(a: &Trajectory, b: &Trajectory, t_from: f64, t_to: f64) -> Option<f64> {
        let n = 200_000;
        (0..=n).map(|k| t_from + (t_to - t_from) * k as f64 / n as f64).find(|t| {
            let (pa, pb) = (a.position(*t), b.position(*t));
            (pa.0 - pb.0).hypot(pa.1 - pb.1) <= a.radius + b.radius
        })
    }

    #[test]
    fn pieces_cover_a_window_and_give_the_positions() {
        let path: Vec<Pose> = (0..=10).map(|i| Pose::new(i as f64, 0.0, 0.0)).collect();
        let t = Trajectory::along_path(&path, 0.0, 2.0, 1.0, 0.3);
        let ps = t.pieces(0.0, f64::INFINITY);
        assert_eq!(ps.first().map(|p| (p.t0, p.t1)), Some((0.0, 2.0)));
        assert_eq!(ps.last().map(|p| (p.t0, p.t1)), Some((12.0, f64::INFINITY)));
        for p in &ps {
            let tm = if p.t1.is_finite() { 0.5 * (p.t0 + p.t1) } else { p.t0 + 5.0 };
            let (a, b) = (p.at(tm), t.position(tm));
            assert!((a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12, "{p:?}");
        }
        let lin = Trajectory::linear(0.0, 0.0, 1.0, 0.0, 5.0, 0.3);
        let ps = lin.pieces(1.0, 3.0);
        assert_eq!(ps.len(), 1);
        assert_eq!(ps[0].p0, (-4.0, 0.0));
    }

    #[test]
    fn a_braking_robot_rolls_to_rest_along_its_path_from_its_own_pose() {
        // Judge: the stepped car, v(t) = v0 - a t until rest, its arc length summed in small steps.
        let mut path: Vec<Pose> = (0..=4).map(|i| Pose::new(i as f64 * 0.1, 0.0, 0.0)).collect();
        path.extend((1..=20).map(|i| Pose::new(0.4, i as f64 * 0.1, 1.57)));
        let arc = cumulative_arc(&path);
        let (v0, a, t0) = (1.0, 1.5, 10.0);
        // Seen 5 cm beside its path, at arc length 0.2.
        let tr = Trajectory::braking_along(&path, &arc, 0.2, (0.2, 0.05), t0, v0, a, 0.3);
        assert_eq!(tr.position(t0), (0.2, 0.05));
        let (mut s, mut v, dt) = (0.2, v0, 1e-5);
        let mut t = t0;
        while t < t0 + 1.5 {
            let (px, py, _) = point_at_measured(&path, &arc, s);
            let (qx, qy) = tr.position(t);
            // A knot every 0.25 m: the chord runs off the decelerating car by at most
            // a dt^2 / 8 (and cuts the path's corner by a little more).
            assert!((px - qx).hypot(py + 0.05 - qy) < 0.06, "t {t}: car ({px}, {}) predicted ({qx}, {qy})", py + 0.05);
            s += v * dt;
            v = (v - a * dt).max(0.0);
            t += dt;
        }
        // At rest 1/3 m on, from 2/3 s on, and standing there for good.
        let rest = tr.position(t0 + 100.0);
        let (px, py, _) = point_at_measured(&path, &arc, 0.2 + 1.0 / 3.0);
        assert!((rest.0 - px).abs() < 1e-9 && (rest.1 - 0.05 - py).abs() < 1e-9, "{rest:?}");
        assert!((tr.end_time() - (t0 + 2.0 / 3.0)).abs() < 1e-9);
        // At rest already, or without a path: it stands where it was seen.
        for still in [Trajectory::braking_along(&path, &arc, 0.2, (0.2, 0.05), t0, 0.0, a, 0.3), Trajectory::braking_along(&[], &[], 0.0, (1.0, 2.0), t0, v0, a, 0.3)] {
            assert_eq!(still.position(t0), still.position(t0 + 5.0));
        }
        // Near the path's end it stops at the end.
        let end = Trajectory::braking_along(&path, &arc, arc[arc.len() - 1] - 0.1, (0.4, 1.9), t0, v0, a, 0.3);
        assert!((end.position(t0 + 10.0).1 - 2.0).abs() < 1e-9);
    }

    #[test]
    fn measured_lookups_agree_with_the_walks() {
        // A wiggly path with a repeated pose (a zero-length segment).
        let mut path: Vec<Pose> = (0..60).map(|i| Pose::new(i as f64 * 0.1, (i as f64 * 0.3).sin(), 0.0)).collect();
        path.insert(20, path[20]);
        let arc = cumulative_arc(&path);
        assert_eq!(arc.len(), path.len());
        for k in 0..=130 {
            let s = k as f64 * 0.05 - 0.2;
            let (a, b) = (point_at_arc_length(&path, s), point_at_measured(&path, &arc, s));
            assert!((a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12, "s {s}: {a:?} {b:?}");
            for from in [0, 7, 20, 21, 45] {
                let (x, y) = (s * 0.9, 0.3 + s.cos() * 0.2);
                let (p, q) = (project_onto_path(&path, x, y, from), project_onto_measured(&path, &arc, x, y, from));
                assert_eq!(p.1, q.1);
                assert!((p.0 - q.0).abs() < 1e-9 && (p.2 - q.2).abs() < 1e-12);
            }
            let (t1, t2) = (
                Trajectory::along_path_until(&path, s, 1.0, 0.7, 0.3, 5.0),
                Trajectory::along_measured_until(&path, &arc, s, 1.0, 0.7, 0.3, 5.0),
            );
            for j in 0..60 {
                let t = 0.9 + j as f64 * 0.1;
                let (a, b) = (t1.position(t), t2.position(t));
                assert!((a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9, "t {t}: {a:?} {b:?}");
            }
        }
    }

    #[test]
    fn bounds_hold_every_sampled_position() {
        // An L-shaped path: the box must reach the corner knot, not only the ends.
        let mut path: Vec<Pose> = (0..=10).map(|i| Pose::new(i as f64, 0.0, 0.0)).collect();
        path.extend((1..=10).map(|i| Pose::new(10.0, i as f64, 1.57)));
        let tr = Trajectory::along_path(&path, 0.0, 0.0, 1.0, 0.3);
        let (t0, t1) = (3.5, 14.2);
        let (x0, y0, x1, y1) = tr.bounds(t0, t1);
        let mut seen = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for k in 0..=10_000 {
            let (x, y) = tr.position(t0 + (t1 - t0) * k as f64 / 10_000.0);
            assert!(x >= x0 - 1e-9 && x <= x1 + 1e-9 && y >= y0 - 1e-9 && y <= y1 + 1e-9, "({x}, {y}) outside");
            seen = (seen.0.min(x), seen.1.min(y), seen.2.max(x), seen.3.max(y));
        }
        // ... and be tight.
        assert!((seen.0 - x0).abs() < 1e-3 && (seen.1 - y0).abs() < 1e-3 && (seen.2 - x1).abs() < 1e-3 && (seen.3 - y1).abs() < 1e-3);
        let ob = Trajectory::linear(1.0, 2.0, -1.0, 0.5, 0.0, 0.3);
        assert_eq!(ob.bounds(2.0, 0.0), (-1.0, 2.0, 1.0, 3.0));
    }

    /// Independent of [`SpeedUp::time_for`]: path length after `dt` seconds of speeding up
    /// from `v0` at `a` to `vmax`, integrated in 1 ms steps.
    fn stepped_ramp(v0: f64, vmax: f64, a: f64, dt: f64) -> f64 {
        let (mut s, mut v, mut t) = (0.0, v0, 0.0);
        while t < dt - 1e-12 {
            let h = (dt - t).min(1e-3);
            let v1 = (v + a * h).min(vmax);
            s += 0.5 * (v + v1) * h;
            v = v1;
            t += h;
        }
        s
    }

    #[test]
    fn a_robot_speeding_up_is_where_its_ramp_puts_it() {
        // Sparse poses (10 m apart) and dense ones (0.1 m): the knots, not the path's, follow
        // the ramp while it lasts.
        let sparse = vec![Pose::new(0.0, 0.0, 0.0), Pose::new(10.0, 0.0, 0.0), Pose::new(10.0, 10.0, 1.57)];
        let dense: Vec<Pose> = (0..=200).map(|i| Pose::new(i as f64 * 0.1, 0.0, 0.0)).collect();
        for path in [sparse, dense] {
            let arc = cumulative_arc(&path);
            for (v0, vmax, a) in [(0.0, 1.0, 1.5), (0.15, 1.0, 1.5), (0.5, 2.0, 0.5), (1.0, 1.0, 1.5)] {
                let tr = Trajectory::speeding_up_until(&path, &arc, 0.0, 2.0, SpeedUp::from(v0, vmax, a), 0.3, f64::INFINITY);
                for k in 0..=80 {
                    let dt = k as f64 * 0.1;
                    let want = stepped_ramp(v0, vmax, a, dt).min(20.0);
                    let (x, y) = tr.position(2.0 + dt);
                    let (wx, wy, _) = point_at_measured(&path, &arc, want);
                    let err = (x - wx).hypot(y - wy);
                    // The chord between knots leads the car by a*h^2/8 at most (h: seconds
                    // between knots, 0.58 s for the first 0.25 m from rest at 1.5 m/s²).
                    assert!(err < 0.07, "v0 {v0} vmax {vmax} a {a}: at +{dt:.1} s off by {err:.3} m");
                }
                let d = 7.5;
                let t = SpeedUp::from(v0, vmax, a).time_for(d);
                assert!((stepped_ramp(v0, vmax, a, t) - d).abs() < 1e-3, "time_for({d}) = {t}");
            }
        }
        // A constant profile is the constant-speed trajectory, knot for knot.
        let path: Vec<Pose> = (0..=20).map(|i| Pose::new(i as f64, 0.0, 0.0)).collect();
        let arc = cumulative_arc(&path);
        assert_eq!(
            Trajectory::speeding_up_until(&path, &arc, 0.5, 1.0, SpeedUp::constant(0.7), 0.3, 9.0),
            Trajectory::along_measured_until(&path, &arc, 0.5, 1.0, 0.7, 0.3, 9.0)
        );
        // Nothing that does not move, moves.
        assert!(SpeedUp::from(0.0, 1.0, 0.0).stands() && SpeedUp::constant(0.0).stands());
        let still = Trajectory::speeding_up_until(&path, &arc, 3.0, 0.0, SpeedUp::from(0.0, 1.0, 0.0), 0.3, 9.0);
        assert_eq!(still.position(5.0), (3.0, 0.0));
    }

    #[test]
    fn head_on_discs_meet_when_the_gap_closes() {
        // Robot at x=0 driving +x at 1 m/s, obstacle at x=10 driving -x at 1 m/s; radii 0.5 each.
        let path: Vec<Pose> = (0..=20).map(|i| Pose::new(i as f64, 0.0, 0.0)).collect();
        let robot = Trajectory::along_path(&path, 0.0, 100.0, 1.0, 0.5);
        let obst = Trajectory::linear(10.0, 0.0, -1.0, 0.0, 100.0, 0.5);
        let c = first_contact(&robot, &obst, 100.0, 130.0).unwrap();
        assert!((c.t - 104.5).abs() < 1e-9, "{}", c.t);
        assert!((c.point(0.5, 0.5).0 - 5.0).abs() < 1e-9);
    }

    #[test]
    fn parallel_far_motion_never_meets() {
        let path: Vec<Pose> = (0..=20).map(|i| Pose::new(i as f64, 0.0, 0.0)).collect();
        let robot = Trajectory::along_path(&path, 0.0, 0.0, 1.0, 0.3);
        let obst = Trajectory::linear(0.0, 2.0, 1.0, 0.0, 0.0, 0.3);
        assert_eq!(first_contact(&robot, &obst, 0.0, 60.0), None);
    }

    #[test]
    fn a_parked_robot_is_still_hit_after_its_path_ends() {
        let path = vec![Pose::new(0.0, 0.0, 0.0), Pose::new(1.0, 0.0, 0.0)];
        let robot = Trajectory::along_path(&path, 0.0, 0.0, 1.0, 0.3);
        let obst = Trajectory::linear(1.0, 10.0, 0.0, -1.0, 0.0, 0.2);
        let c = first_contact(&robot, &obst, 0.0, 20.0).unwrap();
        assert!((c.t - 9.5).abs() < 1e-9);
        assert!((c.a.0 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn agrees_with_a_stepped_clock_on_a_bent_path() {
        let path: Vec<Pose> = (0..=40)
            .map(|i| {
                let a = i as f64 * 0.05;
                Pose::new(5.0 * a.cos(), 5.0 * a.sin(), a + std::f64::consts::FRAC_PI_2)
            })
            .collect();
        for (ox, oy, vx, vy) in [(0.0, 6.0, 0.3, -0.5), (-2.0, 3.0, 0.9, 0.0), (4.0, 4.0, -0.2, -0.2), (9.0, 9.0, 0.0, 0.0)] {
            let robot = Trajectory::along_path(&path, 0.4, 3.0, 0.8, 0.3);
            let obst = Trajectory::linear(ox, oy, vx, vy, 2.0, 0.4);
            let exact = first_contact(&robot, &obst, 3.0, 23.0).map(|c| c.t);
            let stepped = stepped_first_contact(&robot, &obst, 3.0, 23.0);
            match (exact, stepped) {
                (Some(a), Some(b)) => assert!((a - b).abs() < 1e-3, "{a} vs {b}"),
                (None, None) => {}
                other => panic!("exact and stepped disagree: {other:?}"),
            }
        }
    }

    #[test]
    fn a_cut_trajectory_agrees_up_to_its_cut() {
        let path: Vec<Pose> = (0..=200).map(|i| Pose::new(i as f64 * 0.1, (i as f64 * 0.05).sin(), 0.0)).collect();
        let full = Trajectory::along_path(&path, 0.3, 1.0, 0.7, 0.2);
        let cut = Trajectory::along_path_until(&path, 0.3, 1.0, 0.7, 0.2, 6.0);
        assert!(cut.knots.len() < full.knots.len());
        for k in 0..=50 {
            let t = 1.0 + k as f64 * 0.1;
            assert_eq!(full.position(t), cut.position(t));
        }
    }

    #[test]
    fn overlap_now_is_contact_now() {
        let a = Trajectory::stationary(0.0, 0.0, 1.0);
        let b = Trajectory::linear(1.5, 0.0, 5.0, 0.0, 0.0, 1.0);
        assert_eq!(first_contact(&a, &b, 0.0, 10.0).map(|c| c.t), Some(0.0));
    }

    #[test]
    fn projection_finds_arc_length() {
        let path: Vec<Pose> = (0..=10).map(|i| Pose::new(i as f64, 0.0, 0.0)).collect();
        let (s, i, d) = project_onto_path(&path, 3.4, 0.2, 0);
        assert!((s - 3.4).abs() < 1e-12 && i == 3 && (d - 0.2).abs() < 1e-12);
        let (s, _, _) = project_onto_path(&path, 1.0, 0.0, 5);
        assert!((s - 5.0).abs() < 1e-12, "never projects behind from_index");
        assert_eq!(point_at_arc_length(&path, 2.5), (2.5, 0.0, 2));
    }
}
