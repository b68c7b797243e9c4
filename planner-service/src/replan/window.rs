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
use crate::collision::Env;
use crate::geom::Pose;
use crate::grid::OccupancyGrid;
use crate::search::hybrid_astar::{HybridAstar, HybridAstarParams};
use crate::search::{Budget, Planner, Problem};
use std::sync::Arc;

/// Window repair parameters.
#[derive(Debug, Clone)]
pub struct WindowRepair {
    /// Margin around the bounding box of the sub-path's ends, metres. Default 3.
    pub margin_m: f64,
    /// Time budget of the local search, seconds. Default 0.05.
    pub time_limit_s: f64,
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
            max_expansions: 20_000,
            ..HybridAstarParams::default()
        };
        WindowRepair { margin_m: 3.0, time_limit_s: 0.05, detour_factor: 2.0, planner: HybridAstar::new(params) }
    }
}

impl WindowRepair {
    /// The window grid for `problem`: static cells copied from `env`, movers stamped in.
    pub fn window(&self, env: &Env, problem: &RepairProblem<'_>) -> Option<OccupancyGrid> {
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
        for m in problem.movers {
            let tr = &m.trajectory;
            let inflate = tr.radius + problem.clearance_margin_m;
            // Movers that never come near the window over the time stamped in are skipped.
            let (bx0, by0, bx1, by1) = tr.bounds(problem.t_from, t1);
            if bx1 + inflate < origin.0 || by1 + inflate < origin.1 || bx0 - inflate > wx1 || by0 - inflate > wy1 {
                continue;
            }
            // Sample the mover's track over [t_from, t1] finely enough that consecutive
            // stamped discs overlap (at most half a cell apart).
            let (p0, p1) = (tr.position(problem.t_from), tr.position(t1));
            let travel = (p1.0 - p0.0).hypot(p1.1 - p0.1);
            let n = ((travel / (0.5 * res)).ceil() as usize).clamp(1, 4000);
            for k in 0..=n {
                let t = problem.t_from + (t1 - problem.t_from) * k as f64 / n as f64;
                let (x, y) = tr.position(t);
                stamp_disc(&mut win, x, y, inflate);
            }
        }
        Some(win)
    }
}

/// Marks every cell whose square comes within `r` of `(x, y)` as occupied.
fn stamp_disc(g: &mut OccupancyGrid, x: f64, y: f64, r: f64) {
    let res = g.resolution();
    let (ox, oy) = g.origin();
    let lo_x = ((x - r - ox) / res).floor().max(0.0) as usize;
    let lo_y = ((y - r - oy) / res).floor().max(0.0) as usize;
    let hi_x = (((x + r - ox) / res).floor() as i64).min(g.width() as i64 - 1);
    let hi_y = (((y + r - oy) / res).floor() as i64).min(g.height() as i64 - 1);
    if hi_x < 0 || hi_y < 0 {
        return;
    }
    for cy in lo_y..=hi_y as usize {
        for cx in lo_x..=hi_x as usize {
            let x0 = ox + cx as f64 * res;
            let y0 = oy + cy as f64 * res;
            let dx = (x0 - x).max(x - (x0 + res)).max(0.0);
            let dy = (y0 - y).max(y - (y0 + res)).max(0.0);
            if dx.hypot(dy) < r {
                g.set(cx, cy, 100);
            }
        }
    }
}

impl Repair for WindowRepair {
    fn repair(&self, env: &Env, problem: &RepairProblem<'_>) -> Option<Vec<Pose>> {
        let win = self.window(env, problem)?;
        let win_env = Env::new(Arc::new(win), false);
        let p = Problem { start: problem.from, goal: problem.to, robot: problem.robot };
        let sol = self.planner.plan(&p, &win_env, &Budget::with_time_limit(self.time_limit_s)).ok()?;
        Some(sol.path)
    }
}
