//! Robots and obstacles that stand still, written into a copy of the grid as blocked
//! discs: the world a plan around them sees (the `avoid_standing` request option).
//!
//! A plan is made on the map alone; the tracker then keeps it clear of what moves. Two
//! robots that meet head-on in a one-lane aisle both stop, and a plan made again on the map
//! alone sends each back into the other (each re-plan starts, is stopped at once, and the
//! robot creeps a little closer every time). Planned with the standing robots as blocked
//! discs, a robot turns away, backs out or takes another aisle: the standing robot is no
//! longer in its way. A disc that covers the request's goal is left out (one parked on the
//! goal is waited for, not planned around). A disc that touches the start is left out too
//! (a robot cannot plan out of a disc it stands in), except the disc of a robot the
//! planning robot yields to: that one is kept, and only the cells within the robot's own
//! disc at its start stay as the map has them (`keep_free` of [`with_standing`]), so the
//! robot can leave its start but not drive on into the other. Of two robots stopped nose
//! to nose, the one that yields is planned away from the other (backing out, with reverse
//! allowed), while the one with priority is planned on and held by the tracker until the
//! way is clear. Both re-planned through each other is what made them creep together.
use super::OccupancyGrid;

/// Value written into a cell a standing disc covers (blocked for every request).
const STANDING: i8 = 100;

/// A robot or obstacle slower than this (m/s) stands.
pub const STANDING_SPEED_MPS: f64 = 0.05;

/// Added to each standing disc's radius, so a plan around it does not graze it.
pub const MARGIN_M: f64 = 0.1;

/// A disc that stands still: centre and radius in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandingDisc {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Radius (the robot's or obstacle's own, plus any margin the caller adds).
    pub radius: f64,
}

impl StandingDisc {
    /// Whether a disc of radius `r` at `(x, y)` would touch this one.
    pub fn touches(&self, x: f64, y: f64, r: f64) -> bool {
        (self.x - x).hypot(self.y - y) < self.radius + r
    }
}

/// A copy of `grid` with every cell whose square meets one of `discs` blocked, except the
/// cells whose square meets the `keep_free` disc (the planning robot's own disc at its
/// start), which keep the map's value. Discs that are not finite or lie wholly outside the
/// map change nothing.
pub fn with_standing(grid: &OccupancyGrid, discs: &[StandingDisc], keep_free: Option<StandingDisc>) -> OccupancyGrid {
    let mut out = grid.clone();
    let res = grid.resolution();
    let (ox, oy) = grid.origin();
    let (fx, fy) = grid.far_corner();
    // The cell of coordinate `v` along an axis from `o` with `n` cells, clamped onto the map.
    let cell = |v: f64, o: f64, n: usize| (((v - o) / res).floor().max(0.0) as usize).min(n.saturating_sub(1));
    for d in discs {
        if !(d.x.is_finite() && d.y.is_finite() && d.radius.is_finite()) || d.radius <= 0.0 {
            continue;
        }
        if d.x + d.radius < ox || d.y + d.radius < oy || d.x - d.radius > fx || d.y - d.radius > fy {
            continue;
        }
        let (x0, x1) = (cell(d.x - d.radius, ox, grid.width()), cell(d.x + d.radius, ox, grid.width()));
        let (y0, y1) = (cell(d.y - d.radius, oy, grid.height()), cell(d.y + d.radius, oy, grid.height()));
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                // The nearest point of the cell's square to the centre.
                let (sx, sy) = (ox + cx as f64 * res, oy + cy as f64 * res);
                let nx = d.x.clamp(sx, sx + res);
                let ny = d.y.clamp(sy, sy + res);
                let kept = keep_free.is_some_and(|k| (k.x.clamp(sx, sx + res) - k.x).hypot(k.y.clamp(sy, sy + res) - k.y) < k.radius);
                if (nx - d.x).hypot(ny - d.y) < d.radius && !kept {
                    out.set(cx, cy, STANDING);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_start_disc_kept_free_leaves_the_rest_of_a_disc_blocked() {
        use crate::collision::Env;
        use std::sync::Arc;
        let g = OccupancyGrid::free(100, 100, 0.1, (0.0, 0.0)).unwrap();
        // A standing robot's disc (0.3 m + 0.1 m margin) at (5, 5); the planning robot
        // (0.3 m) starts 0.65 m away, inside that disc's reach.
        let other = StandingDisc { x: 5.0, y: 5.0, radius: 0.4 };
        let start = StandingDisc { x: 4.35, y: 5.0, radius: 0.3 };
        let blocked = Env::new(Arc::new(with_standing(&g, &[other], None)), false);
        assert!(!blocked.disc_free(start.x, start.y, start.radius), "the whole disc blocks the start");
        let carved = Env::new(Arc::new(with_standing(&g, &[other], Some(start))), false);
        assert!(carved.disc_free(start.x, start.y, start.radius), "the start is free");
        // One step on towards the other robot is blocked; one step back is free.
        assert!(!carved.disc_free(4.6, 5.0, 0.3));
        assert!(carved.disc_free(4.1, 5.0, 0.3));
        // The other robot's own place stays blocked.
        assert!(!carved.disc_free(5.0, 5.0, 0.05));
    }

    #[test]
    fn a_disc_blocks_the_cells_it_covers_and_nothing_else() {
        let g = OccupancyGrid::free(100, 100, 0.1, (0.0, 0.0)).unwrap();
        let d = StandingDisc { x: 5.0, y: 5.0, radius: 0.5 };
        let s = with_standing(&g, &[d], None);
        assert!(s.is_blocked(50, 50, false));
        assert!(s.is_blocked(45, 50, false), "0.45 m from the centre");
        assert!(!s.is_blocked(56, 50, false), "0.6 m from the centre");
        assert!(!s.is_blocked(53, 54, false), "the square nearest the centre at exactly 0.5 m");
        let blocked = s.blocked_count(false);
        // About pi r^2 / res^2 = 78.5 cells, plus the rim cells a square touches.
        assert!((78..=120).contains(&blocked), "{blocked} cells");
        assert_eq!(g.blocked_count(false), 0, "the map itself is not changed");
    }

    #[test]
    fn discs_off_the_map_or_not_finite_change_nothing() {
        let g = OccupancyGrid::free(50, 50, 0.1, (0.0, 0.0)).unwrap();
        let discs = [
            StandingDisc { x: -3.0, y: 2.0, radius: 0.5 },
            StandingDisc { x: f64::NAN, y: 2.0, radius: 0.5 },
            StandingDisc { x: 2.0, y: 2.0, radius: f64::INFINITY },
            StandingDisc { x: 2.0, y: 2.0, radius: -1.0 },
            StandingDisc { x: 1e300, y: 1e300, radius: 1.0 },
        ];
        assert_eq!(with_standing(&g, &discs, None).blocked_count(false), 0);
    }

    #[test]
    fn a_disc_across_the_edge_blocks_the_part_inside() {
        let g = OccupancyGrid::free(50, 50, 0.1, (0.0, 0.0)).unwrap();
        let s = with_standing(&g, &[StandingDisc { x: 0.0, y: 2.5, radius: 0.3 }], None);
        assert!(s.is_blocked(0, 25, false) && s.is_blocked(2, 25, false));
        assert!(!s.is_blocked(4, 25, false));
    }
}
