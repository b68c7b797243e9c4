//! Ground truth: does a robot's disc touch a wall cell, an obstacle disc or another robot?
//!
//! Deliberately independent of the planner's collision and prediction code (which is what
//! it checks): it reads the grid's cells directly and measures the exact distance from the
//! disc's centre to each blocked cell's square. Anything outside the map counts as wall.
//! Unknown cells (-1) count as wall too, as the contract says.
use nomopp_planning::grid::OccupancyGrid;

/// Contacts closer than this are not counted (rounding), metres.
pub const EPS_M: f64 = 1e-9;

/// Distance from `(px, py)` to the axis-aligned square `[x0, x1] x [y0, y1]` (0 inside).
pub fn point_square_distance(px: f64, py: f64, x0: f64, y0: f64, x1: f64, y1: f64) -> f64 {
    let dx = (x0 - px).max(0.0).max(px - x1);
    let dy = (y0 - py).max(0.0).max(py - y1);
    dx.hypot(dy)
}

fn cell_blocked(grid: &OccupancyGrid, cx: i64, cy: i64) -> bool {
    if cx < 0 || cy < 0 || cx >= grid.width() as i64 || cy >= grid.height() as i64 {
        return true;
    }
    let v = grid.value(cx as usize, cy as usize);
    v >= 50 || v < 0
}

/// Distance from `(x, y)` to the nearest blocked cell (or the outside of the map), searched
/// out to `max_m`; returns `max_m` when nothing blocked is that close.
pub fn clearance(grid: &OccupancyGrid, x: f64, y: f64, max_m: f64) -> f64 {
    let res = grid.resolution();
    let (ox, oy) = grid.origin();
    let cx0 = ((x - max_m - ox) / res).floor() as i64;
    let cx1 = ((x + max_m - ox) / res).floor() as i64;
    let cy0 = ((y - max_m - oy) / res).floor() as i64;
    let cy1 = ((y + max_m - oy) / res).floor() as i64;
    let mut best = max_m;
    for cy in cy0..=cy1 {
        for cx in cx0..=cx1 {
            if cell_blocked(grid, cx, cy) {
                let (x0, y0) = (ox + cx as f64 * res, oy + cy as f64 * res);
                let d = point_square_distance(x, y, x0, y0, x0 + res, y0 + res);
                if d < best {
                    best = d;
                }
            }
        }
    }
    best
}

/// Whether a disc of `radius` at `(x, y)` overlaps a blocked cell (or leaves the map).
pub fn disc_hits_wall(grid: &OccupancyGrid, x: f64, y: f64, radius: f64) -> bool {
    clearance(grid, x, y, radius + 2.0 * grid.resolution()) < radius - EPS_M
}

/// Whether two discs overlap.
pub fn discs_overlap(ax: f64, ay: f64, ar: f64, bx: f64, by: f64, br: f64) -> bool {
    (ax - bx).hypot(ay - by) < ar + br - EPS_M
}

/// What a robot touched.
#[derive(Debug, Clone, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(tag = "with", content = "id", rename_all = "snake_case")]
pub enum Contact {
    /// A wall cell or the map's edge.
    Wall,
    /// An obstacle, by id.
    Obstacle(String),
    /// Another robot, by id.
    Robot(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_with_wall() -> OccupancyGrid {
        // 10 x 10 cells of 0.1 m; column cx = 5 blocked.
        let mut g = OccupancyGrid::free(10, 10, 0.1, (0.0, 0.0)).unwrap();
        for cy in 0..10 {
            g.set(5, cy, 100);
        }
        g
    }

    #[test]
    fn point_square_distance_is_exact() {
        assert_eq!(point_square_distance(0.5, 0.5, 0.0, 0.0, 1.0, 1.0), 0.0);
        assert!((point_square_distance(2.0, 0.5, 0.0, 0.0, 1.0, 1.0) - 1.0).abs() < 1e-12);
        assert!((point_square_distance(2.0, 2.0, 0.0, 0.0, 1.0, 1.0) - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn wall_contact_is_detected_at_the_exact_distance() {
        let g = grid_with_wall();
        // The wall's left face is x = 0.5. A 0.1 m disc at x = 0.35 is 0.05 m clear.
        assert!(!disc_hits_wall(&g, 0.35, 0.5, 0.1));
        assert!(disc_hits_wall(&g, 0.45, 0.5, 0.1));
        // Outside the map counts as wall: the left edge x = 0.
        assert!(disc_hits_wall(&g, 0.05, 0.5, 0.1));
        assert!(!disc_hits_wall(&g, 0.15, 0.5, 0.1));
    }

    #[test]
    fn a_robot_driven_into_a_wall_is_detected_when_its_disc_reaches_it() {
        use crate::vehicle::{Car, CarParams, Follower};
        use nomopp_proto::msg::Pose;
        // 4 x 1 m corridor, a wall across it at x = 3.0 .. 3.1.
        let mut g = OccupancyGrid::free(40, 10, 0.1, (0.0, 0.0)).unwrap();
        for cy in 0..10 {
            g.set(30, cy, 100);
        }
        let p = CarParams::new(0.2, 1.0, 1.0);
        let mut car = Car::at(Pose::new(0.5, 0.5, 0.0));
        // A (bad) plan straight through the wall.
        let path: Vec<Pose> = (0..=35).map(|i| Pose::new(0.5 + i as f64 * 0.1, 0.5, 0.0)).collect();
        let mut f = Follower::new("p", path, &car.pose);
        let mut t = 0.0;
        let mut hit_at = None;
        while t < 10.0 && hit_at.is_none() {
            let (v, k) = f.command(&car, &p, t, 0.01);
            car.step(&p, v, k, 0.01);
            t += 0.01;
            if disc_hits_wall(&g, car.pose.x, car.pose.y, p.radius_m) {
                hit_at = Some(car.pose.x);
            }
        }
        let x = hit_at.expect("the contact is detected");
        // First contact when the disc's front (x + 0.2) passes the wall face at 3.0.
        assert!(x > 2.8 - 1e-9 && x < 2.82, "{x}");
    }

    #[test]
    fn unknown_cells_are_walls() {
        let mut g = OccupancyGrid::free(10, 10, 0.1, (0.0, 0.0)).unwrap();
        g.set(2, 2, -1);
        assert!(disc_hits_wall(&g, 0.25, 0.25, 0.05));
    }

    #[test]
    fn discs_overlap_only_when_closer_than_the_radii() {
        assert!(discs_overlap(0.0, 0.0, 0.3, 0.5, 0.0, 0.3));
        assert!(!discs_overlap(0.0, 0.0, 0.3, 0.7, 0.0, 0.3));
    }
}
