//! Analytic expansion: the shortest obstacle-free Dubins curve from a search node to the goal
//! pose (dubins_paths crate, through [`dubins_path`]), or with reverse driving on the
//! shortest Reeds-Shepp curve ([`reeds_shepp_path`]), cut into chord pieces and accepted
//! only if every piece passes [`Env::segment_free`]. On success the search ends with this
//! curve as the path's tail, which ends exactly at the goal pose.
use super::motion::pieces_for;
use crate::search::GoalHeading;
use crate::collision::Env;
use crate::geom::{distance, drive_arc, Pose};
use super::heuristic::dubins_path;
use super::motion::Direction;
use super::reeds_shepp::{reeds_shepp_path_weighted, Weights};
use dubins_paths::SegmentType;

/// How a Dubins shot is cut and checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShotSpec {
    /// Turning radius, metres.
    pub turning_radius_m: f64,
    /// Longest chord piece, metres (`2 * resolution`).
    pub max_piece_m: f64,
    /// Largest chord-to-arc distance, metres.
    pub max_chord_error_m: f64,
    /// Robot disc radius, metres.
    pub robot_radius_m: f64,
}

/// The poses of the shortest Dubins curve from `from` to `goal`, excluding `from` and ending
/// exactly at `goal`, if every chord piece is collision free; `None` otherwise.
pub fn dubins_shot(env: &Env, from: &Pose, goal: &Pose, spec: &ShotSpec) -> Option<Vec<Pose>> {
    if distance(from, goal) < 1e-9 && crate::geom::angle_diff(from.theta, goal.theta).abs() < 1e-9 {
        return Some(vec![*goal]);
    }
    let mut out = walk_dubins(env, from, goal, spec, f64::INFINITY)?;
    if out.is_empty() && distance(from, goal) <= 1e-6 {
        // A heading change below rounding: the goal is one (checked) piece away.
        out.push(*from);
    }
    end_at(env, from, &mut out, goal, spec)?.then_some(out)
}

/// The first `max_len_m` of the shortest Dubins curve from `from` toward `toward` (all of it
/// when shorter), excluding `from`, if every chord piece is collision free; `None` otherwise.
/// The last pose is where the step ends, on the curve (`toward` itself when the curve was
/// short enough): RRT's steering function, as OMPL's RRT interpolates its Dubins motion up
/// to its range.
pub fn dubins_steer(env: &Env, from: &Pose, toward: &Pose, max_len_m: f64, spec: &ShotSpec) -> Option<Vec<Pose>> {
    let mut out = walk_dubins(env, from, toward, spec, max_len_m)?;
    if out.is_empty() {
        return None;
    }
    end_at(env, from, &mut out, toward, spec)?;
    Some(out)
}

/// Whether the walk `out` (from `from`) ended at `to`: if its last pose is within 1e-5 m of
/// `to` (the loop removal of `dubins_path` may move the end by 1e-6 * rho), that pose becomes
/// `to` itself and its piece is checked again as returned (`None` if now blocked).
fn end_at(env: &Env, from: &Pose, out: &mut [Pose], to: &Pose, spec: &ShotSpec) -> Option<bool> {
    let before = if out.len() >= 2 { out[out.len() - 2] } else { *from };
    let Some(last) = out.last_mut() else { return Some(false) };
    if distance(last, to) >= 1e-5 {
        return Some(false);
    }
    *last = *to;
    env.segment_free(before.x, before.y, to.x, to.y, spec.robot_radius_m).then_some(true)
}

/// Walks the shortest Dubins curve from `from` to `to` for at most `max_len_m`, in chord
/// pieces of `spec`, each checked with [`Env::segment_free`]; `None` at the first blocked
/// piece (or when no Dubins word exists).
fn walk_dubins(env: &Env, from: &Pose, to: &Pose, spec: &ShotSpec, max_len_m: f64) -> Option<Vec<Pose>> {
    let rho = spec.turning_radius_m;
    let path = dubins_path(from, to, rho)?;
    let types = path.path_type.to_segment_types();
    let mut out = Vec::new();
    let mut seg_start = *from;
    let mut prev = *from;
    let mut left = max_len_m;
    let r = spec.robot_radius_m;
    for (i, ty) in types.iter().enumerate() {
        let len = path.segment_length(i).min(left);
        if len <= 0.0 {
            continue;
        }
        left -= len;
        let curvature = match ty {
            SegmentType::L => 1.0 / rho,
            SegmentType::R => -1.0 / rho,
            SegmentType::S => 0.0,
        };
        let n = pieces_for(len, curvature, spec.max_piece_m, spec.max_chord_error_m);
        for k in 1..=n {
            let p = drive_arc(&seg_start, curvature, len * k as f64 / n as f64);
            if distance(&prev, &p) < 1e-9 {
                continue;
            }
            if !env.segment_free(prev.x, prev.y, p.x, p.y, r) {
                return None;
            }
            out.push(p);
            prev = p;
        }
        seg_start = drive_arc(&seg_start, curvature, len);
    }
    Some(out)
}

/// The poses of the Reeds-Shepp curve of least cost under `weights` (with
/// [`Weights::LENGTH`], the shortest) from `from` to `goal`, excluding `from` and ending
/// exactly at `goal`, each with the direction driven to reach it, if every chord piece is
/// collision free; `None` otherwise.
pub fn reeds_shepp_shot(env: &Env, from: &Pose, goal: &Pose, spec: &ShotSpec, weights: &Weights) -> Option<Vec<(Pose, Direction)>> {
    if distance(from, goal) < 1e-9 && crate::geom::angle_diff(from.theta, goal.theta).abs() < 1e-9 {
        return Some(vec![(*goal, Direction::Forward)]);
    }
    let rho = spec.turning_radius_m;
    let path = reeds_shepp_path_weighted(from, goal, rho, weights)?;
    let r = spec.robot_radius_m;
    let mut out: Vec<(Pose, Direction)> = Vec::new();
    let mut seg_start = *from;
    let mut prev = *from;
    for seg in &path.segments {
        let curvature = seg.turn / rho;
        let dir = if seg.length_m < 0.0 { Direction::Reverse } else { Direction::Forward };
        let n = pieces_for(seg.length_m.abs(), curvature, spec.max_piece_m, spec.max_chord_error_m);
        for k in 1..=n {
            let p = drive_arc(&seg_start, curvature, seg.length_m * k as f64 / n as f64);
            if distance(&prev, &p) < 1e-9 {
                continue;
            }
            if !env.segment_free(prev.x, prev.y, p.x, p.y, r) {
                return None;
            }
            out.push((p, dir));
            prev = p;
        }
        seg_start = drive_arc(&seg_start, curvature, seg.length_m);
    }
    // The computed end equals the goal up to rounding (checked by `reeds_shepp_path`):
    // return the goal itself, and check the last piece as returned.
    let before = if out.len() >= 2 { out[out.len() - 2].0 } else { *from };
    let last = out.last_mut()?;
    if distance(&last.0, goal) > 1e-5 {
        return None;
    }
    last.0 = *goal;
    if !env.segment_free(before.x, before.y, goal.x, goal.y, r) {
        return None;
    }
    Some(out)
}

/// The goal poses an analytic shot from `from` aims at, nearest (by `curve`) first.
pub(crate) fn goal_targets(from: &Pose, goal: &Pose, mode: GoalHeading, curve: &dyn Fn(&Pose, &Pose) -> f64) -> Vec<Pose> {
    let at = |theta: f64| Pose::new(goal.x, goal.y, crate::geom::wrap_angle(theta));
    let mut targets = match mode {
        GoalHeading::Exact => return vec![*goal],
        GoalHeading::Either => vec![*goal, at(goal.theta + std::f64::consts::PI)],
        GoalHeading::Any => {
            let bearing = (goal.y - from.y).atan2(goal.x - from.x);
            let mut v: Vec<Pose> = (0..8).map(|k| at(bearing + k as f64 * std::f64::consts::FRAC_PI_4)).collect();
            v.push(*goal);
            v
        }
    };
    let mut keyed: Vec<(f64, Pose)> = targets.drain(..).map(|t| (curve(from, &t), t)).collect();
    keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
    keyed.into_iter().take(3).map(|k| k.1).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::OccupancyGrid;
    use std::sync::Arc;

    fn spec() -> ShotSpec {
        ShotSpec { turning_radius_m: 1.0, max_piece_m: 0.2, max_chord_error_m: 0.002, robot_radius_m: 0.3 }
    }

    #[test]
    fn a_free_shot_ends_exactly_at_the_goal_in_short_pieces() {
        let env = Env::new(Arc::new(OccupancyGrid::free(100, 100, 0.1, (0.0, 0.0)).unwrap()), false);
        let from = Pose::new(2.0, 2.0, 0.0);
        let goal = Pose::new(7.0, 6.0, std::f64::consts::PI);
        let tail = dubins_shot(&env, &from, &goal, &spec()).unwrap();
        assert_eq!(*tail.last().unwrap(), goal);
        let mut prev = from;
        for p in &tail {
            assert!(distance(&prev, p) <= 0.2 + 1e-12);
            prev = *p;
        }
    }

    #[test]
    fn a_reeds_shepp_shot_backs_straight_up_to_a_goal_behind() {
        let env = Env::new(Arc::new(OccupancyGrid::free(100, 100, 0.1, (0.0, 0.0)).unwrap()), false);
        let from = Pose::new(6.0, 5.0, 0.0);
        let goal = Pose::new(4.0, 5.0, 0.0);
        let tail = reeds_shepp_shot(&env, &from, &goal, &spec(), &Weights::LENGTH).unwrap();
        assert_eq!(tail.last().unwrap().0, goal);
        assert!(tail.iter().all(|(_, d)| *d == Direction::Reverse));
        let len: f64 = std::iter::once(from).chain(tail.iter().map(|t| t.0)).collect::<Vec<_>>().windows(2).map(|w| distance(&w[0], &w[1])).sum();
        assert!((len - 2.0).abs() < 1e-9);
    }

    #[test]
    fn a_steer_stops_on_the_curve_after_its_step_or_at_a_near_target() {
        let env = Env::new(Arc::new(OccupancyGrid::free(100, 100, 0.1, (0.0, 0.0)).unwrap()), false);
        let from = Pose::new(2.0, 2.0, 0.0);
        let far = Pose::new(8.0, 7.0, std::f64::consts::FRAC_PI_2);
        let step = dubins_steer(&env, &from, &far, 2.0, &spec()).unwrap();
        let len = |path: &[Pose]| std::iter::once(&from).chain(path).collect::<Vec<_>>().windows(2).map(|w| distance(w[0], w[1])).sum::<f64>();
        // The chords of a 2 m arc-length walk: a hair under 2 m, never more.
        assert!(len(&step) <= 2.0 + 1e-9 && len(&step) > 2.0 - 1e-3, "{}", len(&step));
        let end = *step.last().unwrap();
        assert!(distance(&end, &far) > 3.0);
        // The same curve driven in full ends at the target pose itself.
        let whole = dubins_steer(&env, &from, &far, 100.0, &spec()).unwrap();
        assert_eq!(*whole.last().unwrap(), far);
        assert_eq!(whole, dubins_shot(&env, &from, &far, &spec()).unwrap());
    }

    #[test]
    fn a_steer_is_refused_only_when_its_own_step_is_blocked() {
        let mut g = OccupancyGrid::free(100, 100, 0.1, (0.0, 0.0)).unwrap();
        for cy in 0..100 {
            g.set(50, cy, 100);
        }
        let env = Env::new(Arc::new(g), false);
        let from = Pose::new(1.0, 5.0, 0.0);
        let beyond = Pose::new(9.0, 5.0, 0.0);
        assert!(dubins_steer(&env, &from, &beyond, 3.0, &spec()).is_some(), "3 m stops short of the wall");
        assert!(dubins_steer(&env, &from, &beyond, 4.0, &spec()).is_none(), "4 m reaches it");
    }

    #[test]
    fn a_wall_in_the_way_refuses_the_shot() {
        let mut g = OccupancyGrid::free(100, 100, 0.1, (0.0, 0.0)).unwrap();
        for cy in 0..100 {
            g.set(50, cy, 100);
        }
        let env = Env::new(Arc::new(g), false);
        let from = Pose::new(2.0, 5.0, 0.0);
        let goal = Pose::new(8.0, 5.0, 0.0);
        assert!(dubins_shot(&env, &from, &goal, &spec()).is_none());
    }
}
