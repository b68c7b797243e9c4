//! Pure conversions between the ROS 2 messages ([`crate::cdr`]) and the nomopp protocol
//! (`nomopp_proto`): the map in, poses in, the path out, error codes out.
//!
//! Frames and units: both sides use metres and radians in one planar map frame, `x`
//! forward, `y` left, yaw counter-clockwise from `+x`; `z`, roll and pitch are dropped on
//! the way in and zero on the way out. Both grids are row-major with row 0 at the origin
//! (the bottom-left corner, `y` up), so cells map one to one.
use crate::cdr::{self, nav2_error};
use nomopp_proto::error::ErrorCode;
use nomopp_proto::msg::{Map, Point, Pose};

/// Cell values at or above this are occupied: Nav2 map_server's default `occupied_thresh`
/// of 0.65, on the 0..100 scale of an OccupancyGrid.
pub const OCCUPIED_THRESHOLD: i8 = 65;

/// A map origin rotated by more than this (radians) is refused: the protocol's grids are
/// axis-aligned.
pub const MAX_ORIGIN_YAW_RAD: f64 = 1e-6;

/// Why a ROS message cannot become a protocol value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvertError {
    /// `data` does not hold `width * height` cells.
    #[error("grid of {width} x {height} cells carries {len} values")]
    CellCount {
        /// Cells along x.
        width: u32,
        /// Cells along y.
        height: u32,
        /// Values carried.
        len: usize,
    },
    /// The grid has no cells.
    #[error("grid has no cells")]
    Empty,
    /// The map origin is rotated.
    #[error("map origin is rotated by {yaw_rad} rad; only axis-aligned grids are supported")]
    RotatedOrigin {
        /// The origin's yaw.
        yaw_rad: f64,
    },
    /// A number is NaN or infinite, or the resolution is not positive.
    #[error("{0} is not a usable number")]
    NotFinite(&'static str),
    /// The quaternion has (almost) no length.
    #[error("orientation quaternion has zero length")]
    ZeroQuaternion,
}

/// How unknown cells (-1) are handed to the planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UnknownCells {
    /// Occupied (the default: Nav2's planners do not cross unknown space unless told to).
    #[default]
    Occupied,
    /// Free.
    Free,
}

/// The protocol's Map from an OccupancyGrid.
///
/// Values `0..65` become 0 (free), `65..=100` become 100 (occupied), `-1` becomes 100 or
/// 0 as `unknown` says, and anything else (not a valid occupancy) counts as unknown.
///
/// # Errors
/// [`ConvertError`] when the cell count, origin or resolution is unusable.
pub fn map_from_occupancy_grid(grid: &cdr::OccupancyGrid, unknown: UnknownCells) -> Result<Map, ConvertError> {
    let info = &grid.info;
    let cells = u64::from(info.width) * u64::from(info.height);
    if cells == 0 {
        return Err(ConvertError::Empty);
    }
    if usize::try_from(cells).ok() != Some(grid.data.len()) {
        return Err(ConvertError::CellCount { width: info.width, height: info.height, len: grid.data.len() });
    }
    let resolution = f64::from(info.resolution);
    if !resolution.is_finite() || resolution <= 0.0 {
        return Err(ConvertError::NotFinite("resolution"));
    }
    let origin = &info.origin;
    if !origin.position.x.is_finite() || !origin.position.y.is_finite() {
        return Err(ConvertError::NotFinite("origin"));
    }
    let yaw_rad = yaw_from_quaternion(&origin.orientation)?;
    if yaw_rad.abs() > MAX_ORIGIN_YAW_RAD {
        return Err(ConvertError::RotatedOrigin { yaw_rad });
    }
    let unknown_value = match unknown {
        UnknownCells::Occupied => 100,
        UnknownCells::Free => 0,
    };
    let data = grid
        .data
        .iter()
        .map(|&v| match v {
            0..OCCUPIED_THRESHOLD => 0,
            OCCUPIED_THRESHOLD..=100 => 100,
            _ => unknown_value,
        })
        .collect();
    Ok(Map {
        width: info.width,
        height: info.height,
        resolution,
        origin: Point { x: origin.position.x, y: origin.position.y },
        data,
    })
}

/// Yaw (rotation about `z`, radians in (-pi, pi]) of a quaternion, which need not be
/// normalised.
///
/// # Errors
/// [`ConvertError::ZeroQuaternion`] or [`ConvertError::NotFinite`].
pub fn yaw_from_quaternion(q: &cdr::Quaternion) -> Result<f64, ConvertError> {
    let n = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    if !n.is_finite() {
        return Err(ConvertError::NotFinite("orientation"));
    }
    if n < 1e-9 {
        return Err(ConvertError::ZeroQuaternion);
    }
    let (x, y, z, w) = (q.x / n, q.y / n, q.z / n, q.w / n);
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    // atan2 gives [-pi, pi]; the protocol wants (-pi, pi].
    Ok(if yaw <= -std::f64::consts::PI { std::f64::consts::PI } else { yaw })
}

/// The quaternion of a pure yaw.
pub fn quaternion_from_yaw(yaw_rad: f64) -> cdr::Quaternion {
    let half = yaw_rad / 2.0;
    cdr::Quaternion { x: 0.0, y: 0.0, z: half.sin(), w: half.cos() }
}

/// The protocol's pose from a PoseStamped (its frame is the caller's to check).
///
/// # Errors
/// [`ConvertError`] when a coordinate is not finite or the orientation is degenerate.
pub fn pose_from_pose_stamped(p: &cdr::PoseStamped) -> Result<Pose, ConvertError> {
    let pos = &p.pose.position;
    if !pos.x.is_finite() || !pos.y.is_finite() {
        return Err(ConvertError::NotFinite("position"));
    }
    Ok(Pose::new(pos.x, pos.y, yaw_from_quaternion(&p.pose.orientation)?))
}

/// A nav_msgs/Path of `path` in `frame_id`, every pose stamped `stamp`.
pub fn path_to_ros(path: &[Pose], frame_id: &str, stamp: cdr::Time) -> cdr::Path {
    let header = cdr::Header { stamp, frame_id: frame_id.into() };
    cdr::Path {
        header: header.clone(),
        poses: path
            .iter()
            .map(|p| cdr::PoseStamped {
                header: header.clone(),
                pose: cdr::Pose {
                    position: cdr::Point { x: p.x, y: p.y, z: 0.0 },
                    orientation: quaternion_from_yaw(p.theta),
                },
            })
            .collect(),
    }
}

/// The Nav2 ComputePathToPose error code of a protocol error code.
///
/// `out_of_bounds` does not say which end is outside: `start_outside` (known from the map
/// the front installed) picks START_OUTSIDE_MAP, else GOAL_OUTSIDE_MAP. Codes with no Nav2
/// counterpart (`invalid_request`, `unknown_map`, `overloaded`, `internal`) are UNKNOWN,
/// with the protocol's message in `error_msg`.
pub fn nav2_error_code(code: ErrorCode, start_outside: bool) -> u16 {
    match code {
        ErrorCode::OutOfBounds if start_outside => nav2_error::START_OUTSIDE_MAP,
        ErrorCode::OutOfBounds => nav2_error::GOAL_OUTSIDE_MAP,
        ErrorCode::StartBlocked => nav2_error::START_OCCUPIED,
        ErrorCode::GoalBlocked => nav2_error::GOAL_OCCUPIED,
        ErrorCode::NoPath => nav2_error::NO_VALID_PATH,
        ErrorCode::Timeout => nav2_error::TIMEOUT,
        ErrorCode::InvalidRequest | ErrorCode::UnknownMap | ErrorCode::Overloaded | ErrorCode::Internal => nav2_error::UNKNOWN,
    }
}

/// Whether `(x, y)` lies outside `map`'s cells.
pub fn outside(map: &Map, x: f64, y: f64) -> bool {
    let w = f64::from(map.width) * map.resolution;
    let h = f64::from(map.height) * map.resolution;
    !(x >= map.origin.x && x < map.origin.x + w && y >= map.origin.y && y < map.origin.y + h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn grid(width: u32, height: u32, data: Vec<i8>) -> cdr::OccupancyGrid {
        let mut g = cdr::OccupancyGrid { data, ..Default::default() };
        g.info.width = width;
        g.info.height = height;
        g.info.resolution = 0.5;
        g.info.origin.position = cdr::Point { x: -1.0, y: 2.0, z: 0.3 };
        g
    }

    #[test]
    fn grids_keep_row_order_and_threshold_at_65() {
        // Row 0 (the bottom, at the origin) then row 1: the same layout on both sides.
        let g = grid(3, 2, vec![0, 64, 65, 100, -1, 42]);
        let m = map_from_occupancy_grid(&g, UnknownCells::Occupied).unwrap();
        assert_eq!((m.width, m.height, m.resolution), (3, 2, 0.5));
        assert_eq!((m.origin.x, m.origin.y), (-1.0, 2.0));
        assert_eq!(m.data, vec![0, 0, 100, 100, 100, 0]);
        let m = map_from_occupancy_grid(&g, UnknownCells::Free).unwrap();
        assert_eq!(m.data[4], 0);
        // Out-of-range values count as unknown.
        let m = map_from_occupancy_grid(&grid(1, 1, vec![101]), UnknownCells::Occupied).unwrap();
        assert_eq!(m.data, vec![100]);
    }

    #[test]
    fn bad_grids_are_refused() {
        assert!(matches!(map_from_occupancy_grid(&grid(2, 2, vec![0; 3]), UnknownCells::Occupied), Err(ConvertError::CellCount { .. })));
        assert_eq!(map_from_occupancy_grid(&grid(0, 2, vec![]), UnknownCells::Occupied), Err(ConvertError::Empty));
        let mut g = grid(1, 1, vec![0]);
        g.info.origin.orientation = quaternion_from_yaw(0.5);
        assert!(matches!(map_from_occupancy_grid(&g, UnknownCells::Occupied), Err(ConvertError::RotatedOrigin { .. })));
        let mut g = grid(1, 1, vec![0]);
        g.info.resolution = 0.0;
        assert!(map_from_occupancy_grid(&g, UnknownCells::Occupied).is_err());
        let mut g = grid(1, 1, vec![0]);
        g.info.origin.position.x = f64::NAN;
        assert!(map_from_occupancy_grid(&g, UnknownCells::Occupied).is_err());
    }

    #[test]
    fn yaw_round_trips_through_quaternions() {
        for yaw in [0.0, 0.3, -1.2, PI / 2.0, 3.0, -3.0, PI] {
            let back = yaw_from_quaternion(&quaternion_from_yaw(yaw)).unwrap();
            assert!((back - yaw).abs() < 1e-12, "{yaw} -> {back}");
        }
        // -pi is reported as pi; an unnormalised quaternion is fine.
        assert!((yaw_from_quaternion(&quaternion_from_yaw(-PI)).unwrap() - PI).abs() < 1e-12);
        let q = cdr::Quaternion { x: 0.0, y: 0.0, z: 2.0, w: 2.0 };
        assert!((yaw_from_quaternion(&q).unwrap() - PI / 2.0).abs() < 1e-12);
        let zero = cdr::Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 };
        assert_eq!(yaw_from_quaternion(&zero), Err(ConvertError::ZeroQuaternion));
    }

    #[test]
    fn poses_and_paths_convert() {
        let mut p = cdr::PoseStamped::default();
        p.pose.position = cdr::Point { x: 1.5, y: -2.0, z: 9.0 };
        p.pose.orientation = quaternion_from_yaw(0.7);
        let pose = pose_from_pose_stamped(&p).unwrap();
        assert!((pose.x - 1.5).abs() < 1e-12 && (pose.y + 2.0).abs() < 1e-12 && (pose.theta - 0.7).abs() < 1e-12);
        let path = path_to_ros(&[Pose::new(0.0, 0.0, 0.0), Pose::new(1.0, 1.0, PI / 2.0)], "map", cdr::Time { sec: 5, nanosec: 0 });
        assert_eq!(path.header.frame_id.0, "map");
        assert_eq!(path.poses.len(), 2);
        assert_eq!(path.poses[1].header.stamp.sec, 5);
        assert!((path.poses[1].pose.orientation.z - (PI / 4.0).sin()).abs() < 1e-12);
    }

    #[test]
    fn every_error_code_maps() {
        use nav2_error::*;
        let expect = [
            (ErrorCode::InvalidRequest, UNKNOWN),
            (ErrorCode::UnknownMap, UNKNOWN),
            (ErrorCode::OutOfBounds, GOAL_OUTSIDE_MAP),
            (ErrorCode::StartBlocked, START_OCCUPIED),
            (ErrorCode::GoalBlocked, GOAL_OCCUPIED),
            (ErrorCode::NoPath, NO_VALID_PATH),
            (ErrorCode::Timeout, TIMEOUT),
            (ErrorCode::Overloaded, UNKNOWN),
            (ErrorCode::Internal, UNKNOWN),
        ];
        for (code, nav2) in expect {
            assert_eq!(nav2_error_code(code, false), nav2, "{code}");
        }
        assert_eq!(nav2_error_code(ErrorCode::OutOfBounds, true), START_OUTSIDE_MAP);
        assert_eq!(ErrorCode::ALL.len(), expect.len());
    }

    #[test]
    fn outside_uses_the_cells() {
        let m = map_from_occupancy_grid(&grid(2, 2, vec![0; 4]), UnknownCells::Occupied).unwrap();
        assert!(!outside(&m, -1.0, 2.0));
        assert!(outside(&m, 0.0, 2.0));
        assert!(outside(&m, -1.1, 2.5));
    }
}
