//! The followed path as a curve: its stretches of one driving direction (split at cusps),
//! the projection of the robot onto it within an arc-length window, and the point and frame
//! (position, heading of travel, curvature) at an arc length.
use super::Follower;
use nomopp_proto::msg::{Direction, Pose};

/// The stretches of one driving direction of a path with `directions` (one per pose, the
/// direction from that pose to the next; empty: all forward).
pub(super) fn stretches(cum: &[f64], directions: &[Direction]) -> Vec<(f64, f64, bool)> {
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
pub(super) fn project(a: &Pose, b: &Pose, x: f64, y: f64) -> (f64, f64) {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let l2 = dx * dx + dy * dy;
    let t = if l2 < 1e-18 { 0.0 } else { (((x - a.x) * dx + (y - a.y) * dy) / l2).clamp(0.0, 1.0) };
    ((a.x + t * dx - x).hypot(a.y + t * dy - y), t)
}

impl Follower {
    /// Arc length of the nearest path point to `pose` among segments overlapping [lo, hi].
    pub(super) fn nearest_s(&self, pose: &Pose, lo: f64, hi: f64) -> f64 {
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

    pub(super) fn frame_along(&self, s: f64, backward: bool) -> (f64, f64, f64, f64) {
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
}
