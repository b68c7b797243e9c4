//! The clearance preference: extra cost for driving close to obstacles, over an inflation
//! band (after Nav2 Smac's `cost_penalty` on the inflated costmap).
//!
//! The gap of a position is its clearance (read in O(1) from the distance field: the field
//! value of its cell minus half a cell) minus the robot's radius: how far the disc's edge is
//! from the nearest blocked cell. A metre driven with gap `d` costs
//! `weight * ((band - d) / band)^2` extra when `d < band`, nothing beyond the band. The
//! penalty only adds cost, so every heuristic stays a lower bound.
use crate::collision::Env;
use crate::geom::{distance, Pose};

/// The clearance preference of a request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClearanceCost {
    /// Extra cost per metre driven touching the band's inner edge (gap 0), metres per
    /// metre. Default [`nomopp_proto::msg::ClearancePreference::DEFAULT_WEIGHT`].
    pub weight: f64,
    /// Width of the band beyond the robot's radius, metres. Default
    /// [`nomopp_proto::msg::ClearancePreference::DEFAULT_BAND_M`].
    pub band_m: f64,
}

impl From<&nomopp_proto::msg::ClearancePreference> for ClearanceCost {
    fn from(c: &nomopp_proto::msg::ClearancePreference) -> Self {
        ClearanceCost { weight: c.weight(), band_m: c.band_m() }
    }
}

impl ClearanceCost {
    /// Whether the numbers are usable (weight finite and not negative, band positive).
    pub fn is_valid(&self) -> bool {
        self.weight.is_finite() && self.weight >= 0.0 && self.band_m.is_finite() && self.band_m > 0.0
    }

    /// Extra cost per metre at `(x, y)` for a disc of `radius_m`.
    #[inline]
    pub fn density(&self, env: &Env, x: f64, y: f64, radius_m: f64) -> f64 {
        let gap = gap_at(env, x, y) - radius_m;
        if gap >= self.band_m {
            return 0.0;
        }
        let s = ((self.band_m - gap) / self.band_m).min(1.0);
        self.weight * s * s
    }

    /// Extra cost of the segment `a`-`b` (its length times the density at its midpoint).
    #[inline]
    pub fn penalty_of_segment(&self, env: &Env, a: &Pose, b: &Pose, radius_m: f64) -> f64 {
        let l = distance(a, b);
        if l == 0.0 || self.weight == 0.0 {
            return 0.0;
        }
        l * self.density(env, 0.5 * (a.x + b.x), 0.5 * (a.y + b.y), radius_m)
    }
}

/// Approximate clearance of `(x, y)`, metres (0 outside the map).
#[inline]
pub fn gap_at(env: &Env, x: f64, y: f64) -> f64 {
    let g = env.grid();
    match g.world_to_cell(x, y) {
        Some((cx, cy)) => (env.field().at_cell(cx, cy) - 0.5 * g.resolution()).max(0.0),
        None => 0.0,
    }
}

/// The least exact clearance over the poses of `path` and the midpoints of its segments,
/// metres (capped at `cap`): what the benchmark reports.
pub fn min_clearance(env: &Env, path: &[Pose], cap: f64) -> f64 {
    let mut best = cap;
    for (i, p) in path.iter().enumerate() {
        best = best.min(env.clearance(p.x, p.y, cap));
        if let Some(q) = path.get(i + 1) {
            best = best.min(env.clearance(0.5 * (p.x + q.x), 0.5 * (p.y + q.y), cap));
        }
    }
    best
}
