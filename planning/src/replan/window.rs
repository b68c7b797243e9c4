//! Sub-path repair in a local window: Hybrid-A\* from the sub-path's start to its rejoin
//! pose on a small copy of the map around them, with each mover's predicted positions over
//! the time the robot needs to drive the window stamped in as blocked cells (a stationary
//! obstacle is a disc; a moving one the capsule it sweeps).
//!
//! Why this and not only the paper's open-list repair: the paper picks "the neighbour with
//! the next minimum cost from the open list" of the global search, which only ever looks one
//! primitive sideways of the old path and knows nothing of time; a window search is complete
//! within its window, costs a distance field of a few thousand cells plus a short search,
//! and is conservative in time (it keeps clear of every position the mover takes while the
//! robot drives the window). The caller ([`super::decide`]) re-checks the whole new path in
//! time, so the conservative stamping can only make it wait more often, never collide.
use super::{Repair, RepairProblem};
use crate::collision::{point_segment_distance, segment_square_distance, Env};
use crate::geom::Pose;
use crate::grid::OccupancyGrid;
use crate::search::hybrid_astar::{HybridAstar, HybridAstarParams};
use crate::search::{Budget, Planner, Problem};
use std::sync::Arc;

/// Window repair parameters.
#[derive(Debug, Clone)]
pub struct WindowRepair {
    /// Margin around the bounding box of the sub-path's ends, metres. Default 2.
    pub margin_m: f64,
    /// Time budget of the local search (both tries below together), seconds. Default 0.003.
    pub time_limit_s: f64,
    /// Extra distance from walls the detour keeps where it can, metres: the search runs
    /// first with the robot's radius grown by this, then, if that finds nothing, with the
    /// bare radius. A car that tracks its path to a few centimetres should not be sent along
    /// a wall at the contract's bare minimum when there is room. Default 0 (off): at 0.05 m
    /// the median warehouse repair took 0.31-0.38 ms instead of 0.25-0.26 ms (bench
    /// `repair`), and the wall contacts it was meant for came from the simulator's braking
    /// (fixed there), not from the paths.
    pub wall_margin_m: f64,
    /// How much longer than the straight distance the detour may take, for the time window
    /// over which movers are stamped. Default 2.
    pub detour_factor: f64,
    /// The planner used inside the window.
    pub planner: HybridAstar,
}

impl Default for WindowRepair {
    fn default() -> Self {
        // Inside a small window the Dubins shot to the rejoin pose succeeds soon after the
        // obstacle is passed, so try it often; a greedier weight keeps the search short.
        let params = HybridAstarParams {
            analytic_interval: 2,
            heuristic_weight: 2.0,
            max_expansions: 4_000,
            obstacle_grid_factor: 3,
            ..HybridAstarParams::default()
        };
        WindowRepair { margin_m: 2.0, time_limit_s: 0.003, wall_margin_m: 0.0, detour_factor: 2.0, planner: HybridAstar::new(params) }
    }
}

/// Free cells get at least this distance (metres) in a window's field: 0 means blocked.
const FREE_FLOOR_M: f32 = 1e-4;

impl WindowRepair {
    /// The window for `problem` as an environment: static cells copied from `env`, movers
    /// stamped in, and a distance field put together without a transform. Each free cell
    /// takes the least of: the map's own field there (exact for the static cells, and those
    /// outside the window are farther than its edge), the distance to the window's edge
    /// (outside counts as blocked), `reach` (below), and for each stamped capsule a lower
    /// bound on the distance to its cells (a stamped cell's centre is within `r + res/sqrt 2`
    /// of the capsule's axis). No value is above the exact one, which is all the checks need
    /// ([`crate::grid::DistanceField::from_values`]); `reach` caps the cells too far from a
    /// capsule to have been lowered by it, so the bound holds there too, and every check of
    /// the robot's disc (with the wall margin) looks closer than that: `reach` is that
    /// radius plus three cells. The price: within a cell diagonal of a stamped capsule the
    /// field reads low, so the search's 2-D heuristic sees movers up to that much thicker
    /// (conservative: a gap that tight past a mover may be missed, never one that is not).
    pub fn window_env(&self, env: &Env, problem: &RepairProblem<'_>) -> Option<Env> {
        let (win, capsules) = self.window_with_capsules(env, problem)?;
        let (w, h, res) = (win.width(), win.height(), win.resolution());
        let (lo_x, lo_y) = env.grid().world_to_cell(win.origin().0 + 0.5 * res, win.origin().1 + 0.5 * res)?;
        let reach = (problem.robot.radius_m + self.wall_margin_m.max(0.0) + 10.0 * res) as f32;
        let global = env.field();
        let mut dist = vec![0f32; w * h];
        for cy in 0..h {
            for cx in 0..w {
                if win.is_blocked(cx, cy, false) {
                    continue;
                }
                let edge = ((cx + 1).min(w - cx).min(cy + 1).min(h - cy) as f64 * res) as f32;
                let d = (global.at_cell(lo_x + cx, lo_y + cy) as f32).min(edge).min(reach);
                dist[cy * w + cx] = d.max(FREE_FLOOR_M);
            }
        }
        let (ox, oy) = win.origin();
        let half_diag = res * std::f64::consts::FRAC_1_SQRT_2;
        for (a, b, r) in capsules {
            let grow = r + reach as f64 + res;
            let lx = ((a.0.min(b.0) - grow - ox) / res).floor().max(0.0) as usize;
            let ly = ((a.1.min(b.1) - grow - oy) / res).floor().max(0.0) as usize;
            let hx = (((a.0.max(b.0) + grow - ox) / res).floor() as i64).min(w as i64 - 1);
            let hy = (((a.1.max(b.1) + grow - oy) / res).floor() as i64).min(h as i64 - 1);
            if hx < lx as i64 || hy < ly as i64 {
                continue;
            }
            let (ux, uy) = (b.0 - a.0, b.1 - a.1);
            let l2 = ux * ux + uy * uy;
            let off = r + half_diag;
            let far2 = (off + reach as f64) * (off + reach as f64);
            for cy in ly..=hy as usize {
                let py = oy + (cy as f64 + 0.5) * res;
                for cx in lx..=hx as usize {
                    let k = cy * w + cx;
                    if dist[k] == 0.0 {
                        continue;
                    }
                    let px = ox + (cx as f64 + 0.5) * res;
                    let t = if l2 > 0.0 { (((px - a.0) * ux + (py - a.1) * uy) / l2).clamp(0.0, 1.0) } else { 0.0 };
                    let (dx, dy) = (px - (a.0 + t * ux), py - (a.1 + t * uy));
                    let d2 = dx * dx + dy * dy;
                    if d2 >= far2 {
                        continue;
                    }
                    let lb = ((d2.sqrt() - off).max(0.0) as f32).max(FREE_FLOOR_M);
                    dist[k] = dist[k].min(lb);
                }
            }
        }
        let field = crate::grid::DistanceField::from_values(w, h, res, dist)?;
        Env::with_field(Arc::new(win), field, false)
    }

    /// The window grid for `problem`: static cells copied from `env`, movers stamped in.
    pub fn window(&self, env: &Env, problem: &RepairProblem<'_>) -> Option<OccupancyGrid> {
        self.window_with_capsules(env, problem).map(|(g, _)| g)
    }

    /// [`WindowRepair::window`], and the capsules `(a, b, radius)` stamped into it.
    #[allow(clippy::type_complexity)]
    fn window_with_capsules(&self, env: &Env, problem: &RepairProblem<'_>) -> Option<(OccupancyGrid, Vec<((f64, f64), (f64, f64), f64)>)> {
        let g = env.grid();
        let res = g.resolution();
        let (ox, oy) = g.origin();
        let (a, b) = (problem.from, problem.to);
        let lo_x = ((a.x.min(b.x) - self.margin_m - ox) / res).floor().max(0.0) as usize;
        let lo_y = ((a.y.min(b.y) - self.margin_m - oy) / res).floor().max(0.0) as usize;
        let hi_x = (((a.x.max(b.x) + self.margin_m - ox) / res).ceil() as usize).min(g.width());
        let hi_y = (((a.y.max(b.y) + self.margin_m - oy) / res).ceil() as usize).min(g.height());
        if hi_x <= lo_x || hi_y <= lo_y {
            return None;
        }
        let (w, h) = (hi_x - lo_x, hi_y - lo_y);
        let mut data = Vec::with_capacity(w * h);
        for cy in lo_y..hi_y {
            for cx in lo_x..hi_x {
                data.push(if g.is_blocked(cx, cy, env.allow_unknown()) { 100 } else { 0 });
            }
        }
        let origin = (ox + lo_x as f64 * res, oy + lo_y as f64 * res);
        let mut win = OccupancyGrid::new(w, h, res, origin, data).ok()?;
        let straight = (b.x - a.x).hypot(b.y - a.y);
        let t1 = problem.t_from + self.detour_factor * straight / problem.speed_mps.max(1e-3);
        let (wx1, wy1) = (origin.0 + w as f64 * res, origin.1 + h as f64 * res);
        let mut capsules = Vec::new();
        for m in problem.movers {
            let tr = &m.trajectory;
            let inflate = tr.radius + problem.clearance_margin_m;
            // Movers that never come near the window over the time stamped in are skipped.
            let (bx0, by0, bx1, by1) = tr.bounds(problem.t_from, t1);
            if bx1 + inflate < origin.0 || by1 + inflate < origin.1 || bx0 - inflate > wx1 || by0 - inflate > wy1 {
                continue;
            }
            // The capsule each straight piece of its track over [t_from, t1] sweeps, the
            // track first drawn with fewer pieces (each within SIMPLIFY_M of the track, the
            // capsules that much wider): a robot's track has a knot every pose of its path,
            // and stamping a capsule per knot was most of a window's cost.
            let pts = simplified(&tr.polyline(problem.t_from, t1), SIMPLIFY_M);
            for seg in pts.windows(2) {
                stamp_capsule(&mut win, seg[0], seg[1], inflate + SIMPLIFY_M);
                capsules.push((seg[0], seg[1], inflate + SIMPLIFY_M));
            }
        }
        Some((win, capsules))
    }
}

/// Metres a mover's track may be moved by drawing it with fewer pieces in a window
/// ([`simplified`]); its capsules are widened by as much. A fifth of a 0.1 m cell.
const SIMPLIFY_M: f64 = 0.02;

/// The polyline `pts` drawn with fewer points, every dropped point within `tol` of the
/// piece that replaces it (greedy: each piece is stretched as far as it stays within `tol`
/// of the points it passes, over at most [`MAX_PIECE_KNOTS`] of them, which bounds the
/// work). So every point of the original polyline is within `tol` of the new one, and a
/// capsule of radius `r + tol` around the new one covers the old one's.
pub(crate) fn simplified(pts: &[(f64, f64)], tol: f64) -> Vec<(f64, f64)> {
    if pts.len() <= 2 {
        return pts.to_vec();
    }
    let mut out = vec![pts[0]];
    let mut anchor = 0;
    let mut end = 1;
    while end < pts.len() - 1 {
        let next = end + 1;
        let (a, b) = (pts[anchor], pts[next]);
        if next - anchor <= MAX_PIECE_KNOTS && pts[anchor + 1..next].iter().all(|p| to_segment(*p, a, b) <= tol) {
            end = next;
        } else {
            out.push(pts[end]);
            anchor = end;
            end = anchor + 1;
        }
    }
    out.push(pts[pts.len() - 1]);
    out
}

/// Most knots of a track one simplified piece spans ([`simplified`]).
const MAX_PIECE_KNOTS: usize = 64;

/// Distance from `p` to the segment `a`-`b`.
fn to_segment(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    point_segment_distance(p.0, p.1, a.0, a.1, b.0, b.1)
}

/// Marks every cell whose square comes within `r` of the segment `a`-`b` as occupied. Only
/// the cells whose centre lies within half a cell diagonal of the boundary need the exact
/// square-to-segment distance; the rest are decided by the centre's distance.
fn stamp_capsule(g: &mut OccupancyGrid, a: (f64, f64), b: (f64, f64), r: f64) {
    let res = g.resolution();
    let (ox, oy) = g.origin();
    let lo_x = ((a.0.min(b.0) - r - ox) / res).floor().max(0.0) as usize;
    let lo_y = ((a.1.min(b.1) - r - oy) / res).floor().max(0.0) as usize;
    let hi_x = (((a.0.max(b.0) + r - ox) / res).floor() as i64).min(g.width() as i64 - 1);
    let hi_y = (((a.1.max(b.1) + r - oy) / res).floor() as i64).min(g.height() as i64 - 1);
    if hi_x < lo_x as i64 || hi_y < lo_y as i64 {
        return;
    }
    let half_diag = res * std::f64::consts::FRAC_1_SQRT_2;
    let (inner, outer) = ((r - half_diag).max(0.0), r + half_diag);
    let (inner2, outer2) = (inner * inner, outer * outer);
    let (ux, uy) = (b.0 - a.0, b.1 - a.1);
    let l2 = ux * ux + uy * uy;
    for cy in lo_y..=hi_y as usize {
        let y0 = oy + cy as f64 * res;
        for cx in lo_x..=hi_x as usize {
            let x0 = ox + cx as f64 * res;
            let (px, py) = (x0 + 0.5 * res, y0 + 0.5 * res);
            let t = if l2 > 0.0 { (((px - a.0) * ux + (py - a.1) * uy) / l2).clamp(0.0, 1.0) } else { 0.0 };
            let (dx, dy) = (px - (a.0 + t * ux), py - (a.1 + t * uy));
            let d2 = dx * dx + dy * dy;
            let hit = d2 < inner2 || (d2 < outer2 && segment_square_distance(a.0, a.1, b.0, b.1, x0, y0, res) < r);
            if hit {
                g.set(cx, cy, 100);
            }
        }
    }
}

impl Repair for WindowRepair {
    fn repair(&self, env: &Env, problem: &RepairProblem<'_>) -> Option<Vec<Pose>> {
        let t0 = std::time::Instant::now();
        let win_env = self.window_env(env, problem)?;
        let bare = Problem { start: problem.from, goal: problem.to, robot: problem.robot };
        if self.wall_margin_m > 0.0 {
            let mut wide = bare;
            wide.robot.radius_m += self.wall_margin_m;
            if let Ok(sol) = self.planner.plan(&wide, &win_env, &Budget::with_time_limit(self.time_limit_s)) {
                return Some(sol.path);
            }
        }
        let left = (self.time_limit_s - t0.elapsed().as_secs_f64()).max(0.2 * self.time_limit_s);
        let sol = self.planner.plan(&bare, &win_env, &Budget::with_time_limit(left)).ok()?;
        Some(sol.path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_field_never_exceeds_the_exact_one() {
        use crate::predict::Trajectory;
        use crate::replan::Mover;
        use crate::search::RobotModel;
        let world = crate::grid::generate::warehouse(3);
        let env = Env::new(Arc::new(world.grid.clone()), false);
        let (fx, fy) = world.grid.far_corner();
        let mut checked = 0;
        for k in 0..12 {
            let (x, y) = (3.0 + (k as f64 * 7.3) % (fx - 14.0), 3.0 + (k as f64 * 5.1) % (fy - 8.0));
            let movers = [
                Mover { id: "box".into(), trajectory: Trajectory::stationary(x + 4.0, y + 1.0, 0.5), needs_sensing: true },
                Mover { id: "walker".into(), trajectory: Trajectory::linear(x, y + 3.0, 0.6, -0.4, 0.0, 0.3), needs_sensing: true },
            ];
            let problem = RepairProblem {
                from: Pose::new(x, y, 0.0),
                to: Pose::new(x + 8.0, y + 2.0, 0.0),
                t_from: 0.0,
                speed_mps: 1.0,
                robot: RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 },
                movers: &movers,
                clearance_margin_m: 0.1,
            };
            let repair = WindowRepair::default();
            let fast = repair.window_env(&env, &problem).expect("a window");
            let exact = Env::new(Arc::new(repair.window(&env, &problem).unwrap()), false);
            let (g, f, e) = (fast.grid(), fast.field(), exact.field());
            for cy in 0..g.height() {
                for cx in 0..g.width() {
                    let (a, b) = (f.at_cell(cx, cy), e.at_cell(cx, cy));
                    assert_eq!(a == 0.0, g.is_blocked(cx, cy, false), "0 exactly on blocked cells");
                    assert!(a <= b + 1e-5, "({cx}, {cy}): {a} above the exact {b}");
                }
            }
            // So no disc or motion is called free that is not.
            let (ox, oy) = g.origin();
            for i in 0..400 {
                let px = ox + 0.05 + (i as f64 * 0.37) % (g.width() as f64 * 0.1 - 0.1);
                let py = oy + 0.05 + (i as f64 * 0.23) % (g.height() as f64 * 0.1 - 0.1);
                if fast.disc_free(px, py, 0.3) {
                    assert!(exact.disc_free(px, py, 0.3), "({px}, {py})");
                    checked += 1;
                }
                if fast.segment_free(px, py, px + 0.2, py - 0.1, 0.3) {
                    assert!(exact.segment_free(px, py, px + 0.2, py - 0.1, 0.3));
                }
            }
        }
        assert!(checked > 500, "too few free discs to mean anything: {checked}");
    }

    #[test]
    fn a_simplified_track_stays_within_its_tolerance_and_drops_collinear_knots() {
        // A straight run with a knot every 0.1 m, a quarter circle of radius 1 m, a straight run.
        let mut pts: Vec<(f64, f64)> = (0..=30).map(|i| (i as f64 * 0.1, 0.0)).collect();
        pts.extend((1..=20).map(|i| {
            let a = i as f64 / 20.0 * std::f64::consts::FRAC_PI_2;
            (3.0 + a.sin(), 1.0 - a.cos())
        }));
        pts.extend((1..=30).map(|i| (4.0, 1.0 + i as f64 * 0.1)));
        let tol = 0.02;
        let s = simplified(&pts, tol);
        assert_eq!((s[0], s[s.len() - 1]), (pts[0], pts[pts.len() - 1]));
        assert!(s.len() <= 12, "collinear knots kept: {} of {}", s.len(), pts.len());
        // Every original point within the tolerance of the simplified polyline.
        for p in &pts {
            let d = s.windows(2).map(|w| to_segment(*p, w[0], w[1])).fold(f64::INFINITY, f64::min);
            assert!(d <= tol + 1e-12, "{p:?} is {d} from the simplified track");
        }
        // And so, every original segment inside the widened capsules (sampled).
        for w in pts.windows(2) {
            for k in 0..=10 {
                let f = k as f64 / 10.0;
                let q = (w[0].0 + f * (w[1].0 - w[0].0), w[0].1 + f * (w[1].1 - w[0].1));
                let d = s.windows(2).map(|v| to_segment(q, v[0], v[1])).fold(f64::INFINITY, f64::min);
                assert!(d <= tol + 1e-9, "{q:?} is {d} from the simplified track");
            }
        }
    }

    #[test]
    fn a_stamped_capsule_is_exactly_the_cells_within_reach() {
        let mut rng_state = 12345u64;
        let mut next = || {
            rng_state = rng_state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (rng_state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..50 {
            let mut g = OccupancyGrid::free(60, 50, 0.1, (-1.0, 2.0)).unwrap();
            let a = (-1.5 + next() * 7.0, 1.5 + next() * 6.0);
            let b = if next() < 0.2 { a } else { (-1.5 + next() * 7.0, 1.5 + next() * 6.0) };
            let r = 0.05 + next() * 0.6;
            stamp_capsule(&mut g, a, b, r);
            for cy in 0..g.height() {
                for cx in 0..g.width() {
                    let (x0, y0) = (-1.0 + cx as f64 * 0.1, 2.0 + cy as f64 * 0.1);
                    let want = segment_square_distance(a.0, a.1, b.0, b.1, x0, y0, 0.1) < r;
                    assert_eq!(g.is_blocked(cx, cy, false), want, "cell ({cx}, {cy}) for {a:?}-{b:?} r {r}");
                }
            }
        }
    }
}
