//! Path smoothing after the search: shortcuts the lattice path with collision-checked
//! Dubins curves between its own poses, so that the result is shorter (never longer), keeps
//! curvature at most `1 / min_turning_radius` and keeps the robot's disc clear everywhere
//! between poses.
//!
//! # Method
//! The path is cut at its cusps (poses where the driving direction changes) into stretches
//! driven one way; the cusps, the start and the goal stay where they are (as in Nav2 Smac's
//! smoother, which smooths each same-direction stretch separately). A stretch driven
//! backward is smoothed as the forward stretch of the robot turned around (headings + pi),
//! which has the same geometry.
//!
//! On each stretch, from anchor pose `i`, the farthest pose `j` that a shortcut can reach is
//! searched by doubling `j - i` and then halving back: a shortcut is the shortest Dubins
//! curve from pose `i` to pose `j` (both with their headings) in chord pieces at most
//! `2 * resolution` long, each passing [`Env::segment_free`] for the disc, and counts only if
//! it costs no more than the poses it replaces. It is then taken when strictly cheaper
//! (else the original poses are kept) and `j` becomes the next anchor. Each anchor that
//! joins a shortcut is then moved (sideways, along its heading, or turned; steps 0.4, 0.2
//! and 0.1 m, at most 4 rounds each) while the two curves through it get cheaper and stay free: the lattice
//! put it where the search happened to pass, not where the shortest curve would. Passes repeat on the
//! result until one gains less than [`SmoothParams::min_gain_m`] or [`SmoothParams::passes`]
//! are done. The cost of a polyline is its length, plus the clearance penalty of
//! [`super::clearance::ClearanceCost`] when the request has one, so that shortcuts do not
//! undo a clearance preference.
//!
//! Every piece is a Dubins arc or line of the given radius, joined tangentially to the next,
//! so the chord poses satisfy the independent checker's curvature and heading rules
//! ([`crate::path_check`]). The budget is polled at every anchor: once it is spent, the rest
//! of the path is kept as it was (still a complete, checked path).
use super::analytic::{dubins_shot, ShotSpec};
use super::clearance::ClearanceCost;
use super::heuristic::dubins_distance;
use crate::collision::Env;
use crate::geom::{distance, wrap_angle, Pose};
use crate::search::{Budget, Direction};
use std::f64::consts::PI;

/// Smoother settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothParams {
    /// Passes at most. Default 4.
    pub passes: u32,
    /// A pass gaining less than this (metres of cost) ends the smoothing. Default 0.01.
    pub min_gain_m: f64,
    /// After each pass, move the anchors between shortcuts while that shortens the two
    /// curves through them. Default true.
    pub refine: bool,
    /// The anchor moves' steps halve from 0.4 m down to this. Default 0.1 m.
    pub refine_min_step_m: f64,
    /// Rounds over the anchors per step at most. Default 4.
    pub refine_rounds: u32,
}

impl Default for SmoothParams {
    fn default() -> Self {
        SmoothParams { passes: 4, min_gain_m: 0.01, refine: true, refine_min_step_m: 0.1, refine_rounds: 4 }
    }
}

/// What the smoother needs to know of the robot and the map.
#[derive(Debug, Clone, Copy)]
pub struct SmoothSpec<'a> {
    /// The map with its distance field.
    pub env: &'a Env,
    /// Dubins radius, chord pieces and disc radius.
    pub shot: ShotSpec,
    /// The clearance preference, if any.
    pub clearance: Option<ClearanceCost>,
}

impl SmoothSpec<'_> {
    /// Cost of driving the polyline `poses`: its length, plus the clearance penalty.
    pub fn cost(&self, poses: &[Pose]) -> f64 {
        poses
            .windows(2)
            .map(|w| {
                let l = distance(&w[0], &w[1]);
                match &self.clearance {
                    Some(c) => l + c.penalty_of_segment(self.env, &w[0], &w[1], self.shot.robot_radius_m),
                    None => l,
                }
            })
            .sum()
    }
}

/// Chord polylines of an arc are at most this share shorter than the arc (pieces of at most
/// 0.2 rad of turn at the radius: `1 - sin(0.1)/0.1 < 1.7e-3`), so a curve whose arc length
/// times `1 - CHORD_SHORTFALL` is not below a cost cannot be cheaper, and is not walked.
const CHORD_SHORTFALL: f64 = 2e-3;

/// A smoothed path: poses and, if any segment is driven backward, one direction per pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Smoothed {
    /// The poses, from the same start to the same end.
    pub path: Vec<Pose>,
    /// One per pose (the direction driven from it to the next), `None` when all forward.
    pub directions: Option<Vec<Direction>>,
}

/// Smooths `path` (with `directions` per pose as in [`crate::search::Solution`], `None` for
/// all forward) under `spec`.
pub fn smooth_path(path: &[Pose], directions: Option<&[Direction]>, spec: &SmoothSpec<'_>, params: &SmoothParams, budget: &Budget) -> Smoothed {
    let keep = || Smoothed { path: path.to_vec(), directions: directions.map(<[Direction]>::to_vec) };
    if path.len() < 3 || directions.is_some_and(|d| d.len() != path.len()) {
        return keep();
    }
    let dir = |i: usize| directions.map_or(Direction::Forward, |d| d[i]);
    // Stretches [a, b] between cusps: segments a..b all driven `dir(a)`.
    let mut out: Vec<Pose> = vec![path[0]];
    let mut out_dirs: Vec<Direction> = Vec::new();
    let mut a = 0;
    while a < path.len() - 1 {
        let d = dir(a);
        let mut b = a + 1;
        while b < path.len() - 1 && dir(b) == d {
            b += 1;
        }
        let stretch = &path[a..=b];
        let smoothed = if d == Direction::Reverse {
            let turned: Vec<Pose> = stretch.iter().map(turn_around).collect();
            smooth_stretch(&turned, spec, params, budget).iter().map(turn_around).collect()
        } else {
            smooth_stretch(stretch, spec, params, budget)
        };
        // The stretch's first pose is already in `out` (the start or the cusp).
        out.extend_from_slice(&smoothed[1..]);
        out_dirs.resize(out.len() - 1, d);
        a = b;
    }
    let directions = directions.map(|_| {
        let mut v = out_dirs.clone();
        v.push(out_dirs.last().copied().unwrap_or_default());
        v
    });
    // Exact ends, as the search returned them.
    if let (Some(first), Some(last)) = (out.first_mut(), path.first()) {
        *first = *last;
    }
    if let (Some(l), Some(g)) = (out.last_mut(), path.last()) {
        *l = *g;
    }
    Smoothed { path: out, directions }
}

fn turn_around(p: &Pose) -> Pose {
    Pose::new(p.x, p.y, wrap_angle(p.theta + PI))
}

/// Smooths one stretch driven forward: passes of [`shortcut_pass`] until one gains too little.
fn smooth_stretch(stretch: &[Pose], spec: &SmoothSpec<'_>, params: &SmoothParams, budget: &Budget) -> Vec<Pose> {
    let mut cur = stretch.to_vec();
    let mut cost = spec.cost(&cur);
    for _ in 0..params.passes {
        let next = shortcut_pass(&cur, spec, params, budget);
        let c = spec.cost(&next);
        if c < cost {
            cur = next;
        }
        let gain = cost - c;
        cost = cost.min(c);
        if gain < params.min_gain_m || budget.exhausted() {
            break;
        }
    }
    cur
}

/// A piece of a smoothed stretch: the poses after its start anchor, ending at its end
/// anchor, and whether it is a Dubins shortcut (else a piece of the input).
#[derive(Debug, Clone)]
struct Piece {
    poses: Vec<Pose>,
    shortcut: bool,
}

impl Piece {
    fn end(&self) -> Pose {
        *self.poses.last().expect("a piece has at least its end")
    }
}

/// One greedy pass of shortcuts over `q` (driven forward), never costlier than `q`, then
/// [`refine`] of the anchors between shortcuts; flattened.
fn shortcut_pass(q: &[Pose], spec: &SmoothSpec<'_>, params: &SmoothParams, budget: &Budget) -> Vec<Pose> {
    let mut pieces = shortcut_pieces(q, spec, budget);
    if params.refine {
        refine(q[0], &mut pieces, spec, params, budget);
    }
    let mut out = vec![q[0]];
    for pose in pieces.into_iter().flat_map(|p| p.poses) {
        push_distinct(&mut out, pose);
    }
    out
}

/// Segments shorter than this (m) are not kept: a Dubins shot sampled up to its end can
/// leave its last sample a micrometre from the end anchor, on either side, and a step
/// backward of a micrometre is a path driven the wrong way.
const MIN_STEP_M: f64 = 1e-4;

/// Appends `pose` unless it is within [`MIN_STEP_M`] of the last pose. A repeated place
/// takes the later pose, so a stretch still ends on its end anchor; the first pose (the
/// stretch's start) is never replaced.
fn push_distinct(out: &mut Vec<Pose>, pose: Pose) {
    let n = out.len();
    match out.last_mut() {
        Some(last) if (last.x - pose.x).hypot(last.y - pose.y) < MIN_STEP_M => {
            if n > 1 {
                *last = pose;
            }
        }
        _ => out.push(pose),
    }
}

/// Moves each anchor that joins a shortcut to its neighbours (sideways, along, turned) while
/// the two curves through it get cheaper and stay free: coordinate descent with steps of
/// 0.4, 0.2, ... m down to [`SmoothParams::refine_min_step_m`] (half that in radians), at
/// most [`SmoothParams::refine_rounds`] rounds over the anchors per step. A move is walked
/// (collision-checked) only if the two arcs' lengths could beat the cost.
fn refine(start: Pose, pieces: &mut [Piece], spec: &SmoothSpec<'_>, params: &SmoothParams, budget: &Budget) {
    let n = pieces.len();
    if n < 2 {
        return;
    }
    let mut step_m = 0.4;
    while step_m >= params.refine_min_step_m - 1e-12 {
        let step_rad = 0.5 * step_m;
        let mut rounds = 0;
        loop {
            let mut improved = false;
            for k in 0..n - 1 {
                if !(pieces[k].shortcut || pieces[k + 1].shortcut) {
                    continue;
                }
                if budget.exhausted() {
                    return;
                }
                let from = if k == 0 { start } else { pieces[k - 1].end() };
                let (a, to) = (pieces[k].end(), pieces[k + 1].end());
                let old = spec.cost(&[&[from][..], &pieces[k].poses[..]].concat()) + spec.cost(&[&[a][..], &pieces[k + 1].poses[..]].concat());
                let (c, s) = (a.theta.cos(), a.theta.sin());
                let moves = [
                    (-s * step_m, c * step_m, 0.0),
                    (s * step_m, -c * step_m, 0.0),
                    (c * step_m, s * step_m, 0.0),
                    (-c * step_m, -s * step_m, 0.0),
                    (0.0, 0.0, step_rad),
                    (0.0, 0.0, -step_rad),
                ];
                let rho = spec.shot.turning_radius_m;
                for (dx, dy, dt) in moves {
                    let m = Pose::new(a.x + dx, a.y + dy, wrap_angle(a.theta + dt));
                    let arcs = dubins_distance(&from, &m, rho) + dubins_distance(&m, &to, rho);
                    if arcs * (1.0 - CHORD_SHORTFALL) >= old {
                        continue;
                    }
                    let Some(first) = dubins_shot(spec.env, &from, &m, &spec.shot) else { continue };
                    let c1 = spec.cost(&[&[from][..], &first[..]].concat());
                    if c1 >= old {
                        continue;
                    }
                    let Some(second) = dubins_shot(spec.env, &m, &to, &spec.shot) else { continue };
                    let c2 = spec.cost(&[&[m][..], &second[..]].concat());
                    if c1 + c2 < old - 1e-9 {
                        pieces[k] = Piece { poses: first, shortcut: true };
                        pieces[k + 1] = Piece { poses: second, shortcut: true };
                        improved = true;
                        break;
                    }
                }
            }
            rounds += 1;
            if !improved || rounds >= params.refine_rounds {
                break;
            }
        }
        step_m *= 0.5;
    }
}

/// The greedy shortcuts over `q`: pieces from `q[0]` to its last pose.
fn shortcut_pieces(q: &[Pose], spec: &SmoothSpec<'_>, budget: &Budget) -> Vec<Piece> {
    let n = q.len();
    // prefix[k]: cost of q[0..=k].
    let mut prefix = vec![0.0; n];
    for k in 1..n {
        prefix[k] = prefix[k - 1] + spec.cost(&q[k - 1..=k]);
    }
    let mut out = Vec::new();
    let mut i = 0;
    while i < n - 1 {
        if budget.exhausted() {
            out.extend(q[i + 1..].iter().map(|p| Piece { poses: vec![*p], shortcut: false }));
            break;
        }
        // `try_to(j)`: the shortcut from i to j if free and no costlier than q[i..=j].
        let rho = spec.shot.turning_radius_m;
        let try_to = |j: usize| -> Option<(Vec<Pose>, f64)> {
            if dubins_distance(&q[i], &q[j], rho) * (1.0 - CHORD_SHORTFALL) > prefix[j] - prefix[i] + 1e-9 {
                return None;
            }
            let tail = dubins_shot(spec.env, &q[i], &q[j], &spec.shot)?;
            let mut c = spec.cost(&[q[i], tail[0]]);
            c += spec.cost(&tail);
            (c <= prefix[j] - prefix[i] + 1e-9).then_some((tail, c))
        };
        let mut lo = i + 1;
        let mut lo_shot: Option<(Vec<Pose>, f64)> = None;
        let mut hi = None;
        let mut step = 2;
        while i + step < n {
            match try_to(i + step) {
                Some(s) => {
                    lo = i + step;
                    lo_shot = Some(s);
                    step *= 2;
                }
                None => {
                    hi = Some(i + step);
                    break;
                }
            }
        }
        if hi.is_none() && lo < n - 1 {
            match try_to(n - 1) {
                Some(s) => {
                    lo = n - 1;
                    lo_shot = Some(s);
                }
                None => hi = Some(n - 1),
            }
        }
        if let Some(mut h) = hi {
            while h - lo > 1 {
                let mid = lo + (h - lo) / 2;
                match try_to(mid) {
                    Some(s) => {
                        lo = mid;
                        lo_shot = Some(s);
                    }
                    None => h = mid,
                }
            }
        }
        match lo_shot {
            Some((tail, c)) if c < prefix[lo] - prefix[i] - 1e-9 => out.push(Piece { poses: tail, shortcut: true }),
            _ => out.extend(q[i + 1..=lo].iter().map(|p| Piece { poses: vec![*p], shortcut: false })),
        }
        i = lo;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::path_length;
    use crate::grid::OccupancyGrid;
    use crate::path_check::{check_path_with_directions, PathContract};
    use crate::search::hybrid_astar::{ClearanceCost, HybridAstar, HybridAstarParams, ReverseParams};
    use crate::search::{Planner, Problem, RobotModel};
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::sync::Arc;

    const ROBOT: RobotModel = RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 };

    fn spec(env: &Env) -> SmoothSpec<'_> {
        SmoothSpec {
            env,
            shot: ShotSpec { turning_radius_m: 1.0, max_piece_m: 0.2, max_chord_error_m: 0.002, robot_radius_m: 0.3 },
            clearance: None,
        }
    }

    /// A 20 x 16 m room at 0.1 m with `boxes` random blocks, and a free start and goal.
    fn cluttered(seed: u64, boxes: usize) -> (OccupancyGrid, Pose, Pose) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut g = OccupancyGrid::free(200, 160, 0.1, (0.0, 0.0)).unwrap();
        for _ in 0..boxes {
            let (w, h) = (rng.random_range(3..25usize), rng.random_range(3..25usize));
            let (x, y) = (rng.random_range(0..200 - w), rng.random_range(0..160 - h));
            for cy in y..y + h {
                for cx in x..x + w {
                    g.set(cx, cy, 100);
                }
            }
        }
        let env = Env::new(Arc::new(g.clone()), false);
        let mut free_pose = |x0: f64, x1: f64| loop {
            let p = Pose::new(rng.random_range(x0..x1), rng.random_range(1.0..15.0), rng.random_range(-3.1..3.1));
            if env.disc_free(p.x, p.y, 1.2) {
                break p;
            }
        };
        let s = free_pose(1.0, 6.0);
        let t = free_pose(14.0, 19.0);
        (g, s, t)
    }

    fn contract(pb: &Problem, res: f64) -> PathContract {
        PathContract::car(pb.start, pb.goal, &pb.robot, res)
    }

    #[test]
    fn a_straight_path_stays_as_it_is() {
        let env = Env::new(Arc::new(OccupancyGrid::free(100, 100, 0.1, (0.0, 0.0)).unwrap()), false);
        let path: Vec<Pose> = (0..=40).map(|k| Pose::new(1.0 + 0.2 * k as f64, 5.0, 0.0)).collect();
        let s = smooth_path(&path, None, &spec(&env), &SmoothParams::default(), &Budget::unlimited());
        assert_eq!(s.path, path);
        assert_eq!(s.directions, None);
    }

    #[test]
    fn a_lattice_path_around_a_wall_gets_shorter_and_stays_valid() {
        let mut g = OccupancyGrid::free(100, 80, 0.1, (0.0, 0.0)).unwrap();
        for cy in 0..55 {
            for cx in 48..52 {
                g.set(cx, cy, 100);
            }
        }
        let env = Env::new(Arc::new(g.clone()), false);
        let pb = Problem { start: Pose::new(2.0, 2.0, 0.0), goal: Pose::new(8.0, 2.0, 0.0), robot: ROBOT };
        let raw = HybridAstar::new(HybridAstarParams { smooth: None, ..Default::default() }).plan(&pb, &env, &Budget::unlimited()).unwrap();
        let sm = HybridAstar::smoothed().plan(&pb, &env, &Budget::unlimited()).unwrap();
        check_path_with_directions(&g, &sm.path, None, &contract(&pb, 0.1)).unwrap();
        assert!(sm.length_m < raw.length_m - 0.05, "{} vs {}", sm.length_m, raw.length_m);
        assert!((sm.length_m - path_length(&sm.path)).abs() < 1e-9);
    }

    #[test]
    fn a_spent_budget_keeps_the_path() {
        let (g, s, t) = cluttered(3, 12);
        let env = Env::new(Arc::new(g), false);
        let pb = Problem { start: s, goal: t, robot: ROBOT };
        let raw = HybridAstar::new(HybridAstarParams { smooth: None, ..Default::default() }).plan(&pb, &env, &Budget::unlimited()).unwrap();
        let out = smooth_path(&raw.path, None, &spec(&env), &SmoothParams::default(), &Budget::with_time_limit(0.0));
        assert_eq!(out.path, raw.path);
    }

    #[test]
    fn cusps_stay_where_they_are() {
        // Parked facing a wall: reverse driving needs a cusp.
        let mut g = OccupancyGrid::free(120, 80, 0.1, (0.0, 0.0)).unwrap();
        for cy in 0..80 {
            for cx in 70..75 {
                g.set(cx, cy, 100);
            }
        }
        let env = Env::new(Arc::new(g.clone()), false);
        let pb = Problem { start: Pose::new(6.0, 4.0, 0.0), goal: Pose::new(2.0, 4.0, 0.0), robot: ROBOT };
        let reverse = ReverseParams { enabled: true, ..Default::default() };
        let raw = HybridAstar::new(HybridAstarParams { reverse, smooth: None, ..Default::default() }).plan(&pb, &env, &Budget::unlimited()).unwrap();
        let dirs = raw.directions.clone().expect("a reverse path");
        let out = smooth_path(&raw.path, Some(&dirs), &spec(&env), &SmoothParams::default(), &Budget::unlimited());
        let od = out.directions.clone().unwrap();
        check_path_with_directions(&g, &out.path, Some(&od), &contract(&pb, 0.1)).unwrap();
        let cusps = |p: &[Pose], d: &[Direction]| -> Vec<Pose> { (1..d.len()).filter(|&i| d[i] != d[i - 1]).map(|i| p[i]).collect() };
        assert_eq!(cusps(&raw.path, &dirs), cusps(&out.path, &od));
        assert!(path_length(&out.path) <= path_length(&raw.path) + 1e-9);
    }

    /// A world the random test below found: two shots met within a micrometre of their
    /// shared anchor, one sample a micrometre behind the other (a path driven backward for
    /// a micrometre, which the checker refuses).
    #[test]
    fn no_step_backward_where_shots_meet() {
        let (g, s, t) = cluttered(7801, 25);
        let env = Env::new(Arc::new(g.clone()), false);
        let pb = Problem { start: s, goal: t, robot: ROBOT };
        let clearance = Some(ClearanceCost { weight: 2.0, band_m: 0.6 });
        let raw = HybridAstar::new(HybridAstarParams { clearance, smooth: None, max_expansions: 50_000, ..Default::default() })
            .plan(&pb, &env, &Budget::unlimited())
            .unwrap();
        let mut sp = spec(&env);
        sp.clearance = clearance;
        let out = smooth_path(&raw.path, None, &sp, &SmoothParams::default(), &Budget::unlimited());
        check_path_with_directions(&g, &out.path, None, &contract(&pb, 0.1)).unwrap();
        assert!(out.path.windows(2).all(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y) >= MIN_STEP_M));
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

        /// On random cluttered rooms, smoothed paths pass the independent checker and are
        /// never longer than the searched ones (forward and with reverse driving); with a
        /// clearance preference their cost (length plus penalty) never rises.
        #[test]
        fn smoothed_paths_pass_the_checker_and_are_never_longer(seed in 0u64..10_000, boxes in 0usize..30, mode in 0u8..3) {
            let (g, s, t) = cluttered(seed, boxes);
            let env = Env::new(Arc::new(g.clone()), false);
            let pb = Problem { start: s, goal: t, robot: ROBOT };
            let reverse = ReverseParams { enabled: mode == 1, ..Default::default() };
            let clearance = (mode == 2).then_some(ClearanceCost { weight: 2.0, band_m: 0.6 });
            let raw_planner = HybridAstar::new(HybridAstarParams { reverse, clearance, smooth: None, max_expansions: 50_000, ..Default::default() });
            let Ok(raw) = raw_planner.plan(&pb, &env, &Budget::unlimited()) else { return Ok(()) };
            let mut sp = spec(&env);
            sp.clearance = clearance;
            let out = smooth_path(&raw.path, raw.directions.as_deref(), &sp, &SmoothParams::default(), &Budget::unlimited());
            check_path_with_directions(&g, &out.path, out.directions.as_deref(), &contract(&pb, 0.1))
                .map_err(|e| TestCaseError::fail(format!("checker: {e}")))?;
            // Never costlier; without a clearance preference the cost is the length.
            prop_assert!(sp.cost(&out.path) <= sp.cost(&raw.path) + 1e-9, "mode {}", mode);
            if clearance.is_none() {
                prop_assert!(path_length(&out.path) <= path_length(&raw.path) + 1e-9, "mode {}", mode);
            }
            prop_assert_eq!(env.first_blocked_segment(&out.path, 0.3), None);
            prop_assert_eq!(out.directions.as_ref().map(Vec::len), raw.directions.as_ref().map(|_| out.path.len()));
        }
    }
}
