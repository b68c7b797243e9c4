//! The one collision check every planner uses: a round robot (a disc) against the blocked
//! cells of a grid, where outside the map counts as blocked.
//!
//! Clearance of a point is its exact distance to the nearest blocked cell *square* (or to
//! the map's edge). The distance field gives it in O(1) up to a band of `sqrt(2)*res`:
//! with `D` the field at the point's cell, the clearance lies in
//! `[D - sqrt(2)*res, D + res/sqrt(2)]`. Only inside that band is the exact value computed,
//! by a scan of the few cells within reach. A segment is free when the capsule it sweeps
//! touches no blocked square: an O(1) test at its midpoint proves most segments free, the
//! rest are halved down to one cell and then tested exactly.
use crate::grid::{DistanceField, OccupancyGrid};
use std::sync::Arc;

/// A grid with its distance field: what a planner needs to check states and motions.
#[derive(Debug, Clone)]
pub struct Env {
    grid: Arc<OccupancyGrid>,
    field: Arc<DistanceField>,
    allow_unknown: bool,
}

/// Distance from point `(px, py)` to the axis-aligned square `[x0, x0+s] x [y0, y0+s]`.
#[inline]
fn point_square_distance(px: f64, py: f64, x0: f64, y0: f64, s: f64) -> f64 {
    let dx = (x0 - px).max(px - (x0 + s)).max(0.0);
    let dy = (y0 - py).max(py - (y0 + s)).max(0.0);
    // Not `hypot`: libm's guards against overflow cost a fifth of a search here, and these
    // are distances of a few metres.
    (dx * dx + dy * dy).sqrt()
}

/// Distance from point `p` to segment `ab`.
#[inline]
pub(crate) fn point_segment_distance(px: f64, py: f64, ax: f64, ay: f64, bx: f64, by: f64) -> f64 {
    let (ux, uy) = (bx - ax, by - ay);
    let l2 = ux * ux + uy * uy;
    let t = if l2 > 0.0 { (((px - ax) * ux + (py - ay) * uy) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let (dx, dy) = (px - (ax + t * ux), py - (ay + t * uy));
    (dx * dx + dy * dy).sqrt()
}

/// Whether segment `ab` meets the square `[x0, x1] x [y0, y1]` (Liang-Barsky clipping).
fn segment_hits_box(ax: f64, ay: f64, bx: f64, by: f64, x0: f64, y0: f64, x1: f64, y1: f64) -> bool {
    let (dx, dy) = (bx - ax, by - ay);
    let mut t0 = 0.0f64;
    let mut t1 = 1.0f64;
    for (p, q) in [(-dx, ax - x0), (dx, x1 - ax), (-dy, ay - y0), (dy, y1 - ay)] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// Distance between segment `ab` and the square `[x0, x0+s] x [y0, y0+s]`.
pub fn segment_square_distance(ax: f64, ay: f64, bx: f64, by: f64, x0: f64, y0: f64, s: f64) -> f64 {
    if segment_hits_box(ax, ay, bx, by, x0, y0, x0 + s, y0 + s) {
        return 0.0;
    }
    let mut d = point_square_distance(ax, ay, x0, y0, s).min(point_square_distance(bx, by, x0, y0, s));
    for (cx, cy) in [(x0, y0), (x0 + s, y0), (x0, y0 + s), (x0 + s, y0 + s)] {
        d = d.min(point_segment_distance(cx, cy, ax, ay, bx, by));
    }
    d
}

impl Env {
    /// Builds the distance field for `grid` (O(cells)).
    pub fn new(grid: Arc<OccupancyGrid>, allow_unknown: bool) -> Self {
        let field = Arc::new(DistanceField::new(&grid, allow_unknown));
        Env { grid, field, allow_unknown }
    }

    /// An environment on a field built by the caller
    /// ([`DistanceField::from_values`]: 0 exactly on `grid`'s blocked cells, nowhere above
    /// the exact distance). `None` when the two differ in size or resolution.
    pub fn with_field(grid: Arc<OccupancyGrid>, field: DistanceField, allow_unknown: bool) -> Option<Self> {
        let same = field.width() == grid.width() && field.height() == grid.height() && field.resolution() == grid.resolution();
        same.then(|| Env { grid, field: Arc::new(field), allow_unknown })
    }

    /// The grid.
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }
    /// The shared grid.
    pub fn grid_arc(&self) -> &Arc<OccupancyGrid> {
        &self.grid
    }
    /// The distance field.
    pub fn field(&self) -> &DistanceField {
        &self.field
    }
    /// Whether unknown cells count as free.
    pub fn allow_unknown(&self) -> bool {
        self.allow_unknown
    }

    /// Whether a cell is blocked (outside the map is).
    #[inline]
    pub fn cell_blocked(&self, cx: i64, cy: i64) -> bool {
        cx < 0
            || cy < 0
            || cx >= self.grid.width() as i64
            || cy >= self.grid.height() as i64
            || self.field.at_cell(cx as usize, cy as usize) == 0.0
    }

    /// A lower bound on the clearance of `(x, y)` in O(1); negative or zero near walls.
    #[inline]
    pub fn clearance_lower_bound(&self, x: f64, y: f64) -> f64 {
        match self.grid.world_to_cell(x, y) {
            Some((cx, cy)) => self.field.at_cell(cx, cy) - std::f64::consts::SQRT_2 * self.grid.resolution(),
            None => 0.0,
        }
    }

    /// Exact clearance of `(x, y)`: distance to the nearest blocked square or the map's edge,
    /// searched up to `cap` metres (returns at most `cap`). 0 outside the map or on a blocked cell.
    pub fn clearance(&self, x: f64, y: f64, cap: f64) -> f64 {
        let g = &*self.grid;
        let Some((cx, cy)) = g.world_to_cell(x, y) else { return 0.0 };
        if self.field.at_cell(cx, cy) == 0.0 {
            return 0.0;
        }
        let (ox, oy) = g.origin();
        let (fx, fy) = g.far_corner();
        let res = g.resolution();
        let mut best = cap.min(x - ox).min(fx - x).min(y - oy).min(fy - y);
        let reach = (best / res).ceil() as i64 + 1;
        let (cx, cy) = (cx as i64, cy as i64);
        let (w, h) = (g.width() as i64, g.height() as i64);
        for qy in (cy - reach).max(0)..=(cy + reach).min(h - 1) {
            for qx in (cx - reach).max(0)..=(cx + reach).min(w - 1) {
                if self.field.at_cell(qx as usize, qy as usize) == 0.0 {
                    let d = point_square_distance(x, y, ox + qx as f64 * res, oy + qy as f64 * res, res);
                    best = best.min(d);
                }
            }
        }
        best.max(0.0)
    }

    /// Whether a disc of radius `r` centred at `(x, y)` stays off every blocked cell and
    /// inside the map. A disc that only touches a blocked square's edge is free.
    #[inline]
    pub fn disc_free(&self, x: f64, y: f64, r: f64) -> bool {
        let Some((cx, cy)) = self.grid.world_to_cell(x, y) else { return false };
        let d = self.field.at_cell(cx, cy);
        if d == 0.0 {
            return false;
        }
        let res = self.grid.resolution();
        if d - std::f64::consts::SQRT_2 * res >= r {
            return true;
        }
        if d + std::f64::consts::FRAC_1_SQRT_2 * res < r {
            return false;
        }
        self.clearance(x, y, r + res) >= r
    }

    /// Whether the capsule swept by a disc of radius `r` moving straight from `a` to `b`
    /// stays off every blocked cell and inside the map.
    pub fn segment_free(&self, ax: f64, ay: f64, bx: f64, by: f64, r: f64) -> bool {
        if !self.grid.contains(ax, ay) || !self.grid.contains(bx, by) {
            return false;
        }
        self.segment_free_inside(ax, ay, bx, by, r)
    }

    fn segment_free_inside(&self, ax: f64, ay: f64, bx: f64, by: f64, r: f64) -> bool {
        let len = ((bx - ax) * (bx - ax) + (by - ay) * (by - ay)).sqrt();
        let (mx, my) = (0.5 * (ax + bx), 0.5 * (ay + by));
        // Every point of the segment is within len/2 of its midpoint.
        if self.clearance_lower_bound(mx, my) - 0.5 * len >= r {
            return true;
        }
        let res = self.grid.resolution();
        if len > res {
            return self.segment_free_inside(ax, ay, mx, my, r) && self.segment_free_inside(mx, my, bx, by, r);
        }
        self.segment_free_exact(ax, ay, bx, by, r)
    }

    /// Exact capsule test for a short segment (both ends inside the map).
    fn segment_free_exact(&self, ax: f64, ay: f64, bx: f64, by: f64, r: f64) -> bool {
        let g = &*self.grid;
        let (ox, oy) = g.origin();
        let (fx, fy) = g.far_corner();
        // The map is convex: the segment's distance to its edge is least at an endpoint.
        let edge = (ax - ox).min(fx - ax).min(ay - oy).min(fy - ay)
            .min((bx - ox).min(fx - bx).min(by - oy).min(fy - by));
        if edge < r {
            return false;
        }
        let res = g.resolution();
        let x_lo = ((ax.min(bx) - r - ox) / res).floor() as i64 - 1;
        let x_hi = ((ax.max(bx) + r - ox) / res).floor() as i64 + 1;
        let y_lo = ((ay.min(by) - r - oy) / res).floor() as i64 - 1;
        let y_hi = ((ay.max(by) + r - oy) / res).floor() as i64 + 1;
        let (w, h) = (g.width() as i64, g.height() as i64);
        for qy in y_lo.max(0)..=y_hi.min(h - 1) {
            for qx in x_lo.max(0)..=x_hi.min(w - 1) {
                if self.field.at_cell(qx as usize, qy as usize) == 0.0 {
                    let d = segment_square_distance(ax, ay, bx, by, ox + qx as f64 * res, oy + qy as f64 * res, res);
                    if d < r || (r == 0.0 && d == 0.0) {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// Index of the first segment of `path` (from pose `i` to `i+1`) that is not free, or of
    /// the first pose if a single-pose path is blocked; `None` when the whole path is free.
    pub fn first_blocked_segment(&self, path: &[crate::geom::Pose], r: f64) -> Option<usize> {
        if path.len() == 1 && !self.disc_free(path[0].x, path[0].y, r) {
            return Some(0);
        }
        path.windows(2).position(|w| !self.segment_free(w[0].x, w[0].y, w[1].x, w[1].y, r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env_with(cells: &[(usize, usize)], w: usize, h: usize, res: f64) -> Env {
        let mut g = OccupancyGrid::free(w, h, res, (0.0, 0.0)).unwrap();
        for &(x, y) in cells {
            g.set(x, y, 100);
        }
        Env::new(Arc::new(g), false)
    }

    #[test]
    fn a_disc_touching_a_wall_cell_is_blocked() {
        let env = env_with(&[(5, 5)], 11, 11, 1.0);
        // The blocked square is [5,6]x[5,6]. A disc at (4.25, 5.5) of radius 0.75 just touches.
        assert!(env.disc_free(4.25, 5.5, 0.75));
        assert!(!env.disc_free(4.25, 5.5, 0.76));
        // Diagonal from the corner (5,5): distance sqrt(0.5).
        assert!(env.disc_free(4.5, 4.5, 0.70));
        assert!(!env.disc_free(4.5, 4.5, 0.71));
        assert!(!env.disc_free(5.5, 5.5, 0.0));
        assert!(env.disc_free(4.9, 5.5, 0.0));
    }

    #[test]
    fn the_map_edge_blocks() {
        let env = env_with(&[], 10, 10, 0.5);
        assert!(env.disc_free(0.3, 2.0, 0.3));
        assert!(!env.disc_free(0.29, 2.0, 0.3));
        assert!(!env.disc_free(-0.1, 2.0, 0.0));
        assert!(!env.segment_free(1.0, 1.0, 6.0, 1.0, 0.1));
    }

    #[test]
    fn segments_sweep_a_capsule() {
        let env = env_with(&[(5, 5)], 11, 11, 1.0);
        // Passes 0.5 below the blocked square [5,6]x[5,6].
        assert!(env.segment_free(0.5, 4.5, 10.5, 4.5, 0.49));
        assert!(!env.segment_free(0.5, 4.5, 10.5, 4.5, 0.51));
        // Diagonal through the square.
        assert!(!env.segment_free(0.5, 0.5, 10.5, 10.5, 0.0));
        // Endpoints free, middle blocked: the check must not only look at ends.
        assert!(env.disc_free(0.5, 5.5, 0.3) && env.disc_free(10.5, 5.5, 0.3));
        assert!(!env.segment_free(0.5, 5.5, 10.5, 5.5, 0.3));
    }

    #[test]
    fn exact_clearance_agrees_with_brute_force() {
        let env = env_with(&[(2, 7), (8, 3), (4, 4)], 12, 12, 0.5);
        for i in 0..40 {
            for j in 0..40 {
                let (x, y) = (0.05 + i as f64 * 0.15, 0.05 + j as f64 * 0.15);
                let mut want = x.min(6.0 - x).min(y).min(6.0 - y);
                for &(cx, cy) in &[(2usize, 7usize), (8, 3), (4, 4)] {
                    want = want.min(point_square_distance(x, y, cx as f64 * 0.5, cy as f64 * 0.5, 0.5));
                }
                let got = env.clearance(x, y, 100.0);
                assert!((got - want).abs() < 1e-9, "({x},{y}) {got} vs {want}");
                let lb = env.clearance_lower_bound(x, y);
                assert!(lb <= want + 1e-9, "bound {lb} above {want}");
            }
        }
    }
}
