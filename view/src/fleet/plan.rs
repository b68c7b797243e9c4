//! A robot's plan as the view keeps it ([`Plan`]): where it came from, its points thinned to
//! the view's limit, and the path length left from a pose.
use serde::Serialize;
#[cfg(doc)]
use crate::limits::ViewLimits;

/// Where a robot's plan comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanSource {
    /// The `path` of its latest Replan.
    Replan,
    /// Its itinerary in the latest schedule of its map.
    Schedule,
}

/// A robot's plan as the view keeps it: points (x, y) in metres, at most
/// [`ViewLimits::max_path_points`] of them.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// Where it came from.
    pub source: PlanSource,
    /// The plan id.
    pub plan_id: String,
    /// The revision of its path.
    pub revision: u32,
    /// The points.
    pub points: Vec<[f64; 2]>,
}

/// Thins `points` to at most `max` (keeping the first and the last).
pub(super) fn thin(points: impl ExactSizeIterator<Item = [f64; 2]>, max: usize) -> Vec<[f64; 2]> {
    let n = points.len();
    if n <= max || max < 2 {
        return points.collect();
    }
    let all: Vec<[f64; 2]> = points.collect();
    (0..max).map(|i| all[i * (n - 1) / (max - 1)]).collect()
}

/// Path length from the point of `points` nearest to `(x, y)` to the end, metres.
pub fn length_left(points: &[[f64; 2]], x: f64, y: f64) -> Option<f64> {
    let nearest = points
        .iter()
        .enumerate()
        .min_by(|a, b| {
            let da = (a.1[0] - x).powi(2) + (a.1[1] - y).powi(2);
            let db = (b.1[0] - x).powi(2) + (b.1[1] - y).powi(2);
            da.total_cmp(&db)
        })?
        .0;
    let tail: f64 = points[nearest..].windows(2).map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt()).sum();
    let head = ((points[nearest][0] - x).powi(2) + (points[nearest][1] - y).powi(2)).sqrt();
    Some(tail + head)
}
