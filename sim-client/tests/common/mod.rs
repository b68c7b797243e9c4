//! Worlds shared by this crate's integration tests.
use nomopp_planning::grid::OccupancyGrid;

/// A 14 x 6 m room (0.1 m cells) with a wall two cells thick round it.
pub fn walled_room() -> OccupancyGrid {
    let (w, h) = (140, 60);
    let mut g = OccupancyGrid::free(w, h, 0.1, (0.0, 0.0)).unwrap();
    for cx in 0..w {
        for cy in [0, 1, h - 2, h - 1] {
            g.set(cx, cy, 100);
        }
    }
    for cy in 0..h {
        for cx in [0, 1, w - 2, w - 1] {
            g.set(cx, cy, 100);
        }
    }
    g
}
