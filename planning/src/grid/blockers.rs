//! Robots and obstacles that stand still, written into a copy of the grid as blocked
//! discs: the world a plan around them sees (the `avoid_standing` request option).
//!
//! A plan is made on the map alone; the tracker then keeps it clear of what moves. Two
//! robots that meet head-on in a one-lane aisle both stop, and a plan made again on the map
//! alone sends each back into the other (each re-plan starts, is stopped at once, and the
//! robot creeps a little closer every time). Planned with the standing robots as blocked
//! discs, a robot turns away, backs out or takes another aisle: the standing robot is no
//! longer in its way. A disc that covers the request's start or goal is left out (a robot
//! cannot plan out of a disc it stands in, and one parked on the goal is waited for, not
//! planned around).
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

/// A copy of `grid` with every cell whose square meets one of `discs` blocked. Discs that
/// are not finite or lie wholly outside the map change nothing.
pub fn with_standing(grid: &OccupancyGrid, discs: &[StandingDisc]) -> OccupancyGrid {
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
                if (nx - d.x).hypot(ny - d.y) < d.radius {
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
    fn a_disc_blocks_the_cells_it_covers_and_nothing_else() {
        let g = OccupancyGrid::free(100, 100, 0.1, (0.0, 0.0)).unwrap();
        let d = StandingDisc { x: 5.0, y: 5.0, radius: 0.5 };
        let s = with_standing(&g, &[d]);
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
        assert_eq!(with_standing(&g, &discs).blocked_count(false), 0);
    }

    #[test]
    fn a_disc_across_the_edge_blocks_the_part_inside() {
        let g = OccupancyGrid::free(50, 50, 0.1, (0.0, 0.0)).unwrap();
        let s = with_standing(&g, &[StandingDisc { x: 0.0, y: 2.5, radius: 0.3 }]);
        assert!(s.is_blocked(0, 25, false) && s.is_blocked(2, 25, false));
        assert!(!s.is_blocked(4, 25, false));
    }
}
