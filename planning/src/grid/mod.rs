//! The world model: an occupancy grid laid out exactly as the wire contract says, its
//! distance field, and loaders for the three map formats.
//!
//! Cell `(cx, cy)` covers `x in [origin.x + cx*res, origin.x + (cx+1)*res)` and the same in y;
//! its value is `data[cy*width + cx]`: 0..49 free, 50..100 occupied, -1 unknown (blocked
//! unless the caller allows unknown cells).
pub mod blockers;
pub mod distance;
pub mod generate;
pub mod load;

pub use distance::DistanceField;

use nomopp_proto::msg::{Map, Point};

/// Why a grid could not be built or loaded. Messages name the file and the line or field.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A line of a text format is malformed.
    #[error("{path}:{line}: {message}")]
    Line {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A field of a structured format is missing or malformed.
    #[error("{path}: field `{field}`: {message}")]
    Field {
        /// The file.
        path: String,
        /// The field.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The grid's own numbers are inconsistent (sizes, resolution, values).
    #[error("invalid grid: {0}")]
    Invalid(String),
}

/// Whether a cell value blocks the robot. Occupied is 50..=100; unknown (-1) blocks unless
/// `allow_unknown`.
pub fn value_is_blocked(v: i8, allow_unknown: bool) -> bool {
    v >= 50 || (v < 0 && !allow_unknown)
}

/// An occupancy grid: `width x height` cells of `resolution` metres from `origin`.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    width: usize,
    height: usize,
    resolution: f64,
    origin_x: f64,
    origin_y: f64,
    data: Vec<i8>,
}

impl OccupancyGrid {
    /// Builds a grid, checking that `data.len() == width*height`, that the resolution is
    /// positive and finite, that the origin is finite, and that both lie within the bounds of
    /// `nomopp_proto::validate::check_map_geometry` (resolution 1 mm to 100 m, every corner
    /// within 1e6 m): the same bounds as a Map over the network.
    ///
    /// # Errors
    /// [`GridError::Invalid`] naming the inconsistency.
    pub fn new(
        width: usize,
        height: usize,
        resolution: f64,
        origin: (f64, f64),
        data: Vec<i8>,
    ) -> Result<Self, GridError> {
        if width == 0 || height == 0 {
            return Err(GridError::Invalid(format!("size {width} x {height} has no cells")));
        }
        if width.checked_mul(height) != Some(data.len()) {
            return Err(GridError::Invalid(format!(
                "{} values for {width} x {height} cells",
                data.len()
            )));
        }
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(GridError::Invalid(format!("resolution {resolution} must be positive and finite")));
        }
        if !(origin.0.is_finite() && origin.1.is_finite()) {
            return Err(GridError::Invalid("origin must be finite".into()));
        }
        nomopp_proto::validate::check_map_geometry(width as u64, height as u64, resolution, origin)
            .map_err(|e| GridError::Invalid(e.message))?;
        Ok(OccupancyGrid { width, height, resolution, origin_x: origin.0, origin_y: origin.1, data })
    }

    /// A grid with every cell free (value 0).
    pub fn free(width: usize, height: usize, resolution: f64, origin: (f64, f64)) -> Result<Self, GridError> {
        Self::new(width, height, resolution, origin, vec![0; width * height])
    }

    /// From the wire Map (already validated or not: this checks again).
    ///
    /// # Errors
    /// [`GridError::Invalid`] when the Map's numbers are inconsistent.
    pub fn from_map(map: &Map) -> Result<Self, GridError> {
        Self::new(
            map.width as usize,
            map.height as usize,
            map.resolution,
            (map.origin.x, map.origin.y),
            map.data.clone(),
        )
    }

    /// To the wire Map.
    pub fn to_map(&self) -> Map {
        Map {
            width: self.width as u32,
            height: self.height as u32,
            resolution: self.resolution,
            origin: Point { x: self.origin_x, y: self.origin_y },
            data: self.data.clone(),
        }
    }

    /// Cells along x.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Cells along y.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Cell edge, metres.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }
    /// World position of the corner of cell (0, 0).
    pub fn origin(&self) -> (f64, f64) {
        (self.origin_x, self.origin_y)
    }
    /// The far corner `(origin + size*res)`.
    pub fn far_corner(&self) -> (f64, f64) {
        (
            self.origin_x + self.width as f64 * self.resolution,
            self.origin_y + self.height as f64 * self.resolution,
        )
    }
    /// Row-major cell values.
    pub fn data(&self) -> &[i8] {
        &self.data
    }
    /// Flat index of a cell. The caller keeps `cx < width`, `cy < height`.
    #[inline]
    pub fn index(&self, cx: usize, cy: usize) -> usize {
        cy * self.width + cx
    }
    /// Value of a cell. The caller keeps `cx < width`, `cy < height`.
    #[inline]
    pub fn value(&self, cx: usize, cy: usize) -> i8 {
        self.data[self.index(cx, cy)]
    }
    /// Sets a cell's value (maps built in code, tests).
    pub fn set(&mut self, cx: usize, cy: usize, v: i8) {
        let i = self.index(cx, cy);
        self.data[i] = v;
    }
    /// Whether a cell blocks the robot.
    #[inline]
    pub fn is_blocked(&self, cx: usize, cy: usize, allow_unknown: bool) -> bool {
        value_is_blocked(self.value(cx, cy), allow_unknown)
    }
    /// Whether `(x, y)` lies inside the map's rectangle.
    #[inline]
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (fx, fy) = self.far_corner();
        x >= self.origin_x && y >= self.origin_y && x < fx && y < fy
    }
    /// The cell that holds `(x, y)`, or `None` outside the map.
    #[inline]
    pub fn world_to_cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        if !self.contains(x, y) {
            return None;
        }
        let cx = ((x - self.origin_x) / self.resolution).floor() as usize;
        let cy = ((y - self.origin_y) / self.resolution).floor() as usize;
        // Rounding at the far edge can land one past the end.
        Some((cx.min(self.width - 1), cy.min(self.height - 1)))
    }
    /// World position of a cell's centre.
    #[inline]
    pub fn cell_to_world(&self, cx: usize, cy: usize) -> (f64, f64) {
        (
            self.origin_x + (cx as f64 + 0.5) * self.resolution,
            self.origin_y + (cy as f64 + 0.5) * self.resolution,
        )
    }
    /// Number of blocked cells.
    pub fn blocked_count(&self, allow_unknown: bool) -> usize {
        self.data.iter().filter(|v| value_is_blocked(**v, allow_unknown)).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_cover_half_open_squares() {
        let g = OccupancyGrid::free(4, 3, 0.5, (-1.0, 2.0)).unwrap();
        assert_eq!(g.world_to_cell(-1.0, 2.0), Some((0, 0)));
        assert_eq!(g.world_to_cell(-0.5, 2.0), Some((1, 0)));
        assert_eq!(g.world_to_cell(-0.500001, 2.49999), Some((0, 0)));
        assert_eq!(g.world_to_cell(0.99, 3.49), Some((3, 2)));
        assert_eq!(g.world_to_cell(1.0, 3.0), None);
        assert_eq!(g.world_to_cell(-1.01, 2.0), None);
        assert_eq!(g.cell_to_world(1, 2), (-0.25, 3.25));
    }

    #[test]
    fn data_is_row_major() {
        let mut data = vec![0i8; 6];
        data[1 * 3 + 2] = 100;
        let g = OccupancyGrid::new(3, 2, 1.0, (0.0, 0.0), data).unwrap();
        assert!(g.is_blocked(2, 1, false));
        assert!(!g.is_blocked(1, 2 - 1, false));
    }

    #[test]
    fn unknown_blocks_unless_allowed() {
        assert!(value_is_blocked(-1, false));
        assert!(!value_is_blocked(-1, true));
        assert!(!value_is_blocked(49, false));
        assert!(value_is_blocked(50, true));
    }

    #[test]
    fn inconsistent_grids_are_refused() {
        assert!(OccupancyGrid::new(2, 2, 1.0, (0.0, 0.0), vec![0; 3]).is_err());
        assert!(OccupancyGrid::new(2, 2, f64::NAN, (0.0, 0.0), vec![0; 4]).is_err());
        assert!(OccupancyGrid::new(2, 2, 1.0, (f64::INFINITY, 0.0), vec![0; 4]).is_err());
        assert!(OccupancyGrid::new(0, 2, 1.0, (0.0, 0.0), vec![]).is_err());
    }
}
