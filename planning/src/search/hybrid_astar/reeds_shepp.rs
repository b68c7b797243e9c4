//! Reeds-Shepp curves: the shortest paths of a car that drives forward and backward with a
//! bounded turning radius (Reeds and Shepp, Pacific J. Math. 145(2), 1990), as the 48
//! words of the families CSC, CCC, CCCC, CCSC and CCSCC with their time-flip and reflection
//! symmetries. The formulas follow OMPL's `ReedsSheppStateSpace` (which corrects the typos
//! of the paper in 8.3/8.4 and 8.11).
//!
//! For costs other than length ([`Weights`]: backward metres and direction switches costed
//! as the search costs them) the shortest Dubins (forward-only) curve is a candidate too.
//!
//! Each candidate word is driven numerically from the start and kept only if it ends on
//! the goal pose (within 1e-6 m and 1e-6 rad): a wrong or degenerate formula can cost
//! optimality but can never return a path that misses the goal. No crate on crates.io is
//! used: none is as widely used and kept as OMPL.
use crate::geom::{angle_diff, drive_arc, Pose};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// One piece of a Reeds-Shepp path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Signed curvature share: +1 left, -1 right, 0 straight (times `1/rho`).
    pub turn: f64,
    /// Signed length, metres: positive forward, negative backward.
    pub length_m: f64,
}

/// A Reeds-Shepp path: up to five segments from a start pose.
#[derive(Debug, Clone, PartialEq)]
pub struct ReedsSheppPath {
    /// The segments, in driving order (zero-length ones removed).
    pub segments: Vec<Segment>,
    /// Turning radius, metres.
    pub rho: f64,
}

impl ReedsSheppPath {
    /// Total length driven (forward and backward), metres.
    pub fn length(&self) -> f64 {
        self.segments.iter().map(|s| s.length_m.abs()).sum()
    }

    /// The pose reached from `from` after driving all segments.
    pub fn end(&self, from: &Pose) -> Pose {
        self.segments.iter().fold(*from, |p, s| drive_arc(&p, s.turn / self.rho, s.length_m))
    }
}

const ZERO: f64 = 1e-9;

#[derive(Clone, Copy, PartialEq)]
enum T {
    L,
    R,
    S,
}

fn mod2pi(x: f64) -> f64 {
    let mut v = x % TAU;
    if v < -PI {
        v += TAU;
    } else if v > PI {
        v -= TAU;
    }
    v
}

fn polar(x: f64, y: f64) -> (f64, f64) {
    (x.hypot(y), y.atan2(x))
}

fn tau_omega(u: f64, v: f64, xi: f64, eta: f64, phi: f64) -> (f64, f64) {
    let delta = mod2pi(u - v);
    let a = u.sin() - delta.sin();
    let b = u.cos() - delta.cos() - 1.0;
    let t1 = (eta * a - xi * b).atan2(xi * a + eta * b);
    let t2 = 2.0 * (delta.cos() - v.cos() - u.cos()) + 3.0;
    let tau = if t2 < 0.0 { mod2pi(t1 + PI) } else { mod2pi(t1) };
    (tau, mod2pi(tau - u + v - phi))
}

// The base formulas, in units of rho, for a goal at (x, y, phi) relative to the start.
// Each returns (t, u, v) when its word exists.

fn lp_sp_lp(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (u, t) = polar(x - phi.sin(), y - 1.0 + phi.cos());
    if t >= -ZERO {
        let v = mod2pi(phi - t);
        if v >= -ZERO {
            return Some((t, u, v));
        }
    }
    None
}

fn lp_sp_rp(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (u1, t1) = polar(x + phi.sin(), y - 1.0 - phi.cos());
    let u1 = u1 * u1;
    if u1 >= 4.0 {
        let u = (u1 - 4.0).sqrt();
        let theta = 2.0f64.atan2(u);
        let t = mod2pi(t1 + theta);
        let v = mod2pi(t - phi);
        if t >= -ZERO && v >= -ZERO {
            return Some((t, u, v));
        }
    }
    None
}

fn lp_rm_l(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (u1, theta) = polar(x - phi.sin(), y - 1.0 + phi.cos());
    if u1 <= 4.0 {
        let u = -2.0 * (0.25 * u1).asin();
        let t = mod2pi(theta + 0.5 * u + PI);
        let v = mod2pi(phi - t + u);
        if t >= -ZERO && u <= ZERO {
            return Some((t, u, v));
        }
    }
    None
}

fn lp_rup_lum_rm(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (xi, eta) = (x + phi.sin(), y - 1.0 - phi.cos());
    let rho = 0.25 * (2.0 + xi.hypot(eta));
    if rho <= 1.0 {
        let u = rho.acos();
        let (t, v) = tau_omega(u, -u, xi, eta, phi);
        if t >= -ZERO && v <= ZERO {
            return Some((t, u, v));
        }
    }
    None
}

fn lp_rum_lum_rp(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (xi, eta) = (x + phi.sin(), y - 1.0 - phi.cos());
    let rho = (20.0 - xi * xi - eta * eta) / 16.0;
    if (0.0..=1.0).contains(&rho) {
        let u = -rho.acos();
        if u >= -0.5 * PI {
            let (t, v) = tau_omega(u, u, xi, eta, phi);
            if t >= -ZERO && v >= -ZERO {
                return Some((t, u, v));
            }
        }
    }
    None
}

fn lp_rm_sm_lm(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (rho, theta) = polar(x - phi.sin(), y - 1.0 + phi.cos());
    if rho >= 2.0 {
        let r = (rho * rho - 4.0).sqrt();
        let u = 2.0 - r;
        let t = mod2pi(theta + r.atan2(-2.0));
        let v = mod2pi(phi - 0.5 * PI - t);
        if t >= -ZERO && u <= ZERO && v <= ZERO {
            return Some((t, u, v));
        }
    }
    None
}

fn lp_rm_sm_rm(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (xi, eta) = (x + phi.sin(), y - 1.0 - phi.cos());
    let (rho, theta) = polar(-eta, xi);
    if rho >= 2.0 {
        let t = theta;
        let u = 2.0 - rho;
        let v = mod2pi(t + 0.5 * PI - phi);
        if t >= -ZERO && u <= ZERO && v <= ZERO {
            return Some((t, u, v));
        }
    }
    None
}

fn lp_rm_s_lm_rp(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (xi, eta) = (x + phi.sin(), y - 1.0 - phi.cos());
    let (rho, _) = polar(xi, eta);
    if rho >= 2.0 {
        let u = 4.0 - (rho * rho - 4.0).sqrt();
        if u <= ZERO {
            let t = mod2pi(((4.0 - u) * xi - 2.0 * eta).atan2(-2.0 * xi + (u - 4.0) * eta));
            let v = mod2pi(t - phi);
            if t >= -ZERO && v >= -ZERO {
                return Some((t, u, v));
            }
        }
    }
    None
}

/// Every candidate word (types and signed lengths in units of rho) for a goal at
/// `(x, y, phi)` relative to the start, in units of rho.
fn candidates(x: f64, y: f64, phi: f64) -> Vec<(Vec<T>, Vec<f64>)> {
    use T::{L, R, S};
    let mut out: Vec<(Vec<T>, Vec<f64>)> = Vec::new();
    let reflect = |w: &[T]| -> Vec<T> {
        w.iter()
            .map(|t| match t {
                L => R,
                R => L,
                S => S,
            })
            .collect()
    };
    // A base formula under the four symmetries: as is, time-flipped (-x, -phi: lengths
    // negated), reflected (-y, -phi: left and right swapped), both (-x, -y).
    let mut four = |f: fn(f64, f64, f64) -> Option<(f64, f64, f64)>,
                    x: f64,
                    y: f64,
                    word: &[T],
                    make: &dyn Fn(f64, f64, f64) -> Vec<f64>| {
        for (sx, sy, flip, refl) in [(1.0, 1.0, false, false), (-1.0, 1.0, true, false), (1.0, -1.0, false, true), (-1.0, -1.0, true, true)] {
            let ph = if flip != refl { -phi } else { phi };
            if let Some((t, u, v)) = f(sx * x, sy * y, ph) {
                let mut l = make(t, u, v);
                if flip {
                    l.iter_mut().for_each(|a| *a = -*a);
                }
                out.push((if refl { reflect(word) } else { word.to_vec() }, l));
            }
        }
    };
    let (xb, yb) = (x * phi.cos() + y * phi.sin(), x * phi.sin() - y * phi.cos());
    // CSC
    four(lp_sp_lp, x, y, &[L, S, L], &|t, u, v| vec![t, u, v]);
    four(lp_sp_rp, x, y, &[L, S, R], &|t, u, v| vec![t, u, v]);
    // CCC, and backwards
    four(lp_rm_l, x, y, &[L, R, L], &|t, u, v| vec![t, u, v]);
    four(lp_rm_l, xb, yb, &[L, R, L], &|t, u, v| vec![v, u, t]);
    // CCCC
    four(lp_rup_lum_rm, x, y, &[L, R, L, R], &|t, u, v| vec![t, u, -u, v]);
    four(lp_rum_lum_rp, x, y, &[L, R, L, R], &|t, u, v| vec![t, u, u, v]);
    // CCSC, and backwards
    four(lp_rm_sm_lm, x, y, &[L, R, S, L], &|t, u, v| vec![t, -FRAC_PI_2, u, v]);
    four(lp_rm_sm_rm, x, y, &[L, R, S, R], &|t, u, v| vec![t, -FRAC_PI_2, u, v]);
    four(lp_rm_sm_lm, xb, yb, &[L, S, R, L], &|t, u, v| vec![v, u, -FRAC_PI_2, t]);
    four(lp_rm_sm_rm, xb, yb, &[R, S, R, L], &|t, u, v| vec![v, u, -FRAC_PI_2, t]);
    // CCSCC
    four(lp_rm_s_lm_rp, x, y, &[L, R, S, L, R], &|t, u, v| vec![t, -FRAC_PI_2, u, -FRAC_PI_2, v]);
    out
}

/// The shortest Reeds-Shepp path of turning radius `rho` (> 0) from `from` to `to`, among
/// the candidate words that, driven, end on `to`. `None` if none does (not seen in tests).
pub fn reeds_shepp_path(from: &Pose, to: &Pose, rho: f64) -> Option<ReedsSheppPath> {
    reeds_shepp_path_weighted(from, to, rho, &Weights::LENGTH)
}

/// How a Reeds-Shepp word is costed when choosing among the candidates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// Cost of a backward metre (a forward one costs 1).
    pub reverse: f64,
    /// Cost of each change between forward and backward, metres.
    pub switch_m: f64,
    /// Whether the robot arrives at the start driving backward (a forward first segment
    /// is then a switch too); `None` when it may leave either way.
    pub arriving_reverse: Option<bool>,
}

impl Weights {
    /// Plain length: the classical shortest Reeds-Shepp path.
    pub const LENGTH: Weights = Weights { reverse: 1.0, switch_m: 0.0, arriving_reverse: None };

    /// The cost of signed segment lengths `l` (metres).
    fn cost(&self, l: &[f64]) -> f64 {
        let mut c = 0.0;
        let mut last = self.arriving_reverse;
        for &v in l.iter().filter(|v| v.abs() > 1e-12) {
            let back = v < 0.0;
            c += v.abs() * if back { self.reverse } else { 1.0 };
            if last.is_some_and(|b| b != back) {
                c += self.switch_m;
            }
            last = Some(back);
        }
        c
    }
}

/// The Reeds-Shepp path from `from` to `to` of least cost under `weights` (the shortest
/// one for [`Weights::LENGTH`]), among the candidate words that end on `to`.
pub fn reeds_shepp_path_weighted(from: &Pose, to: &Pose, rho: f64, weights: &Weights) -> Option<ReedsSheppPath> {
    if !(rho.is_finite() && rho > 0.0) {
        return None;
    }
    let (dx, dy) = ((to.x - from.x) / rho, (to.y - from.y) / rho);
    let (c, s) = (from.theta.cos(), from.theta.sin());
    let (x, y) = (c * dx + s * dy, -s * dx + c * dy);
    let phi = angle_diff(from.theta, to.theta);
    let mut words = candidates(x, y, phi);
    if *weights != Weights::LENGTH {
        // The Reeds-Shepp words are the ones that can be shortest; when reversing costs
        // more, an all-forward curve can be cheaper: the shortest Dubins one joins them.
        if let Some(d) = super::heuristic::dubins_path(from, to, rho) {
            let (mut types, mut lengths) = (Vec::new(), Vec::new());
            for (i, ty) in d.path_type.to_segment_types().iter().enumerate() {
                types.push(match ty {
                    dubins_paths::SegmentType::L => T::L,
                    dubins_paths::SegmentType::R => T::R,
                    dubins_paths::SegmentType::S => T::S,
                });
                lengths.push(d.segment_length(i) / rho);
            }
            words.push((types, lengths));
        }
    }
    words.sort_by(|a, b| weights.cost(&a.1).total_cmp(&weights.cost(&b.1)));
    for (types, lengths) in words {
        let segments: Vec<Segment> = types
            .iter()
            .zip(&lengths)
            .filter(|(_, l)| l.abs() > 1e-12)
            .map(|(t, l)| Segment {
                turn: match t {
                    T::L => 1.0,
                    T::R => -1.0,
                    T::S => 0.0,
                },
                length_m: l * rho,
            })
            .collect();
        let path = ReedsSheppPath { segments, rho };
        let end = path.end(from);
        if (end.x - to.x).hypot(end.y - to.y) < 1e-6 && angle_diff(end.theta, to.theta).abs() < 1e-6 {
            return Some(path);
        }
    }
    None
}

/// Length of the shortest Reeds-Shepp path (obstacles ignored); the Euclidean distance if
/// none is found.
pub fn reeds_shepp_distance(from: &Pose, to: &Pose, rho: f64) -> f64 {
    reeds_shepp_path(from, to, rho).map_or_else(|| crate::geom::distance(from, to), |p| p.length())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::distance;
    use crate::search::hybrid_astar::heuristic::dubins_distance;

    #[test]
    fn every_random_query_has_a_path_no_longer_than_dubins_nor_shorter_than_a_line() {
        let mut state = 99u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % 1_000_000) as f64 / 1_000_000.0
        };
        for _ in 0..3000 {
            let from = Pose::new(10.0 * next() - 5.0, 10.0 * next() - 5.0, TAU * next() - PI);
            let to = Pose::new(10.0 * next() - 5.0, 10.0 * next() - 5.0, TAU * next() - PI);
            let rho = 0.5 + 2.0 * next();
            let p = reeds_shepp_path(&from, &to, rho).unwrap_or_else(|| panic!("no path {from:?} -> {to:?}"));
            let end = p.end(&from);
            assert!(distance(&end, &to) < 1e-6);
            let l = p.length();
            assert!(l >= distance(&from, &to) - 1e-9);
            assert!(l <= dubins_distance(&from, &to, rho) + 1e-6, "{l} vs dubins {}", dubins_distance(&from, &to, rho));
            // Driving the path backwards from the goal is a path back: same length.
            let back = reeds_shepp_path(&to, &from, rho).unwrap();
            assert!((back.length() - l).abs() < 1e-6, "{} vs {l}", back.length());
        }
    }

    #[test]
    fn known_cases() {
        let o = Pose::new(0.0, 0.0, 0.0);
        // Straight back: pure reverse.
        let p = reeds_shepp_path(&o, &Pose::new(-3.0, 0.0, 0.0), 1.0).unwrap();
        assert!((p.length() - 3.0).abs() < 1e-9);
        assert!(p.segments.iter().all(|s| s.length_m < 0.0));
        // A quarter circle to the left, forward.
        let p = reeds_shepp_path(&o, &Pose::new(1.0, 1.0, FRAC_PI_2), 1.0).unwrap();
        assert!((p.length() - FRAC_PI_2).abs() < 1e-9);
        // Sideways by a little: far shorter than any forward-only path.
        let side = Pose::new(0.0, 0.5, 0.0);
        assert!(reeds_shepp_distance(&o, &side, 1.0) < 0.6 * dubins_distance(&o, &side, 1.0));
    }

    #[test]
    fn weights_trade_reversing_for_length() {
        let o = Pose::new(0.0, 0.0, 0.0);
        let behind = Pose::new(-2.0, 0.0, 0.0);
        let costly = Weights { reverse: 100.0, switch_m: 5.0, arriving_reverse: None };
        let p = reeds_shepp_path_weighted(&o, &behind, 1.0, &costly).unwrap();
        assert!(distance(&p.end(&o), &behind) < 1e-6);
        assert!(p.segments.iter().all(|s| s.length_m > 0.0), "{p:?}");
        assert!(p.length() > 4.0);
        // Arriving backward, a forward start is a switch: the straight reverse stays best.
        let w = Weights { reverse: 1.0, switch_m: 10.0, arriving_reverse: Some(true) };
        let p = reeds_shepp_path_weighted(&o, &behind, 1.0, &w).unwrap();
        assert!((p.length() - 2.0).abs() < 1e-9);
    }
}
