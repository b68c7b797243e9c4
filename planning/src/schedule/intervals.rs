//! When points of a path are taken: for each sample of a robot's path, the times at which a
//! disc there would overlap another robot's disc moving along its itinerary, in closed form
//! per piece of that itinerary (a disc is convex and the motion linear, so one window per
//! piece). The safe intervals of a sample are what is left of time.
use crate::predict::{Piece, Trajectory};
use std::collections::HashMap;

/// One sample of a path: its arc length and position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Arc length along the path, metres.
    pub s: f64,
    /// Position.
    pub x: f64,
    /// Position.
    pub y: f64,
}

/// A time window during which a sample is taken, and by whom (index into the others).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Taken {
    /// From.
    pub t0: f64,
    /// To (may be infinite: a robot parked there for ever).
    pub t1: f64,
    /// The other trajectory's index.
    pub by: usize,
}

/// The window in `[piece.t0, piece.t1]` during which the piece's centre is within `reach`
/// of `p`, if any.
pub fn window(piece: &Piece, p: (f64, f64), reach: f64) -> Option<(f64, f64)> {
    let d = (piece.p0.0 - p.0, piece.p0.1 - p.1);
    let (vx, vy) = piece.v;
    let a = vx * vx + vy * vy;
    let c = d.0 * d.0 + d.1 * d.1 - reach * reach;
    if a <= 1e-18 {
        return (c < 0.0).then_some((piece.t0, piece.t1));
    }
    let b = d.0 * vx + d.1 * vy;
    let disc = b * b - a * c;
    if disc <= 0.0 {
        return None;
    }
    let r = disc.sqrt();
    let (lo, hi) = ((-b - r) / a, (-b + r) / a);
    let span = piece.t1 - piece.t0;
    let (lo, hi) = (lo.max(0.0), hi.min(span));
    (hi > lo).then_some((piece.t0 + lo, piece.t0 + hi))
}

/// Cell edge of the hash the samples are looked up in, metres.
const CELL_M: f64 = 1.0;

fn cell(x: f64, y: f64) -> (i64, i64) {
    ((x / CELL_M).floor() as i64, (y / CELL_M).floor() as i64)
}

/// For every sample, the windows in `[t_from, t_to]` during which one of `others` comes
/// closer than `radius + other.radius` (each window tagged with the other's index), sorted
/// by start.
pub fn taken_windows(samples: &[Sample], radius: f64, others: &[&Trajectory], t_from: f64, t_to: f64) -> Vec<Vec<Taken>> {
    let mut out: Vec<Vec<Taken>> = vec![Vec::new(); samples.len()];
    if samples.is_empty() || others.is_empty() {
        return out;
    }
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for (i, s) in samples.iter().enumerate() {
        grid.entry(cell(s.x, s.y)).or_default().push(i);
        (x0, y0, x1, y1) = (x0.min(s.x), y0.min(s.y), x1.max(s.x), y1.max(s.y));
    }
    for (k, other) in others.iter().enumerate() {
        let reach = radius + other.radius;
        // The other's whole motion over the window, against the path's box first.
        let (bx0, by0, bx1, by1) = other.bounds(t_from, t_to.min(other.end_time().max(t_from)));
        if bx1 + reach < x0 || bx0 - reach > x1 || by1 + reach < y0 || by0 - reach > y1 {
            continue;
        }
        for piece in other.pieces(t_from, t_to) {
            let end = if piece.t1.is_finite() { piece.at(piece.t1) } else { piece.p0 };
            if !piece.t1.is_finite() && (piece.v.0 != 0.0 || piece.v.1 != 0.0) {
                continue; // a tail moving for ever: not a robot's itinerary
            }
            let (px0, px1) = (piece.p0.0.min(end.0) - reach, piece.p0.0.max(end.0) + reach);
            let (py0, py1) = (piece.p0.1.min(end.1) - reach, piece.p0.1.max(end.1) + reach);
            let (c0, c1) = (cell(px0, py0), cell(px1, py1));
            for cx in c0.0..=c1.0 {
                for cy in c0.1..=c1.1 {
                    let Some(idx) = grid.get(&(cx, cy)) else { continue };
                    for &i in idx {
                        let s = samples[i];
                        if let Some((a, b)) = window(&piece, (s.x, s.y), reach) {
                            out[i].push(Taken { t0: a, t1: b, by: k });
                        }
                    }
                }
            }
        }
    }
    for w in &mut out {
        w.sort_by(|a, b| a.t0.total_cmp(&b.t0));
    }
    out
}

/// A safe interval of a sample: free from `t0` to `t1`; `blocked_by` names who takes the
/// sample at `t1` (none when `t1` is infinite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Safe {
    /// From.
    pub t0: f64,
    /// To.
    pub t1: f64,
    /// Who ends it.
    pub blocked_by: Option<usize>,
}

/// The safe intervals from `t_from` on, given a sample's taken windows (sorted by start).
pub fn safe_intervals(taken: &[Taken], t_from: f64) -> Vec<Safe> {
    let mut out = Vec::new();
    let mut free_from = t_from;
    for w in taken {
        if w.t1 <= free_from {
            continue;
        }
        if w.t0 > free_from {
            out.push(Safe { t0: free_from, t1: w.t0, blocked_by: Some(w.by) });
        }
        free_from = free_from.max(w.t1);
        if !free_from.is_finite() {
            return out;
        }
    }
    out.push(Safe { t0: free_from, t1: f64::INFINITY, blocked_by: None });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_is_when_the_centre_is_within_reach() {
        // Along x at 1 m/s from x = -5 at t = 0: within 1 m of the origin for t in [4, 6].
        let p = Piece { t0: 0.0, t1: 20.0, p0: (-5.0, 0.0), v: (1.0, 0.0) };
        let (a, b) = window(&p, (0.0, 0.0), 1.0).unwrap();
        assert!((a - 4.0).abs() < 1e-12 && (b - 6.0).abs() < 1e-12);
        assert_eq!(window(&p, (0.0, 2.0), 1.0), None);
        let still = Piece { t0: 3.0, t1: f64::INFINITY, p0: (0.5, 0.0), v: (0.0, 0.0) };
        assert_eq!(window(&still, (0.0, 0.0), 1.0), Some((3.0, f64::INFINITY)));
    }

    #[test]
    fn safe_intervals_are_the_complement() {
        let taken = [Taken { t0: 2.0, t1: 4.0, by: 0 }, Taken { t0: 3.0, t1: 5.0, by: 1 }, Taken { t0: 8.0, t1: f64::INFINITY, by: 2 }];
        let safe = safe_intervals(&taken, 0.0);
        assert_eq!(
            safe,
            vec![Safe { t0: 0.0, t1: 2.0, blocked_by: Some(0) }, Safe { t0: 5.0, t1: 8.0, blocked_by: Some(2) }]
        );
        assert_eq!(safe_intervals(&[], 1.0), vec![Safe { t0: 1.0, t1: f64::INFINITY, blocked_by: None }]);
    }

    #[test]
    fn taken_windows_match_a_stepped_clock() {
        use crate::geom::Pose;
        // A robot crossing the samples' line, checked against stepping its position.
        let samples: Vec<Sample> = (0..40).map(|i| Sample { s: i as f64 * 0.25, x: i as f64 * 0.25, y: 0.0 }).collect();
        let path: Vec<Pose> = (0..=40).map(|i| Pose::new(5.0, -10.0 + i as f64 * 0.5, 0.0)).collect();
        let other = Trajectory::along_path(&path, 0.0, 1.0, 0.8, 0.3);
        let w = taken_windows(&samples, 0.4, &[&other], 0.0, 100.0);
        for (i, s) in samples.iter().enumerate() {
            for k in 0..10_000 {
                let t = k as f64 * 0.01;
                let (x, y) = other.position(t);
                let inside = (x - s.x).hypot(y - s.y) < 0.7 - 1e-6;
                let listed = w[i].iter().any(|tw| t >= tw.t0 - 1e-9 && t <= tw.t1 + 1e-9);
                assert!(!inside || listed, "sample {i} taken at {t} but not listed");
                let deep = (x - s.x).hypot(y - s.y) > 0.7 + 1e-6;
                assert!(!(deep && w[i].iter().any(|tw| t > tw.t0 + 1e-6 && t < tw.t1 - 1e-6)), "sample {i} listed at {t} but free");
            }
        }
    }
}
