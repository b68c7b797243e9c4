//! An independent checker of the path contract, for tests: it shares no code with
//! [`crate::collision`] (different geometry: segment-against-edge distances, brute force
//! over every blocked cell near the segment) so that a bug in the planner's check cannot
//! hide itself.
//!
//! The contract (docs/protocol.md, PlanResponse): the path starts at the start, ends at
//! the goal, consecutive poses are at most `2*resolution` apart, every straight segment
//! keeps the robot's disc off blocked cells and inside the map; for car-like planners the
//! curvature never exceeds `1/min_turning_radius` and headings follow the travel direction.
//!
//! Reverse driving (the nomopp extension, [`check_path_with_directions`]): a segment
//! flagged [`Direction::Reverse`] must have its headings *against* its travel direction;
//! an unflagged segment driven backward fails as a heading error. The curvature test skips
//! the poses where the direction changes (a cusp: the robot stops and drives back along
//! another arc, so three consecutive poses there need not lie on one drivable arc).
use crate::geom::Pose;
use crate::grid::OccupancyGrid;
use nomopp_proto::msg::Direction;

/// What a path must satisfy.
#[derive(Debug, Clone, Copy)]
pub struct PathContract {
    /// Start pose (position must match to 1e-6 m).
    pub start: Pose,
    /// Goal pose.
    pub goal: Pose,
    /// Distance the last pose may be from the goal, metres.
    pub goal_tolerance_m: f64,
    /// Heading error allowed at the goal, radians; `None` to not check it (grid A*).
    pub goal_heading_tolerance_rad: Option<f64>,
    /// The robot's disc radius, metres.
    pub radius_m: f64,
    /// Largest allowed gap between consecutive poses, metres.
    pub max_step_m: f64,
    /// `Some(1/min_turning_radius)` for car-like planners: checks curvature and that each
    /// pose's heading is tangent to the path. `None` for grid paths: checks only that each
    /// pose's heading points along the segment leaving it.
    pub max_curvature: Option<f64>,
    /// Unknown cells count as free.
    pub allow_unknown: bool,
}

impl PathContract {
    /// A grid path's contract: from `start` exactly to `goal`, poses at most
    /// `2 * resolution` apart, headings along each segment, no curvature rule, unknown cells
    /// blocked.
    pub fn grid(start: Pose, goal: Pose, radius_m: f64, resolution: f64) -> Self {
        PathContract {
            start,
            goal,
            goal_tolerance_m: 1e-9,
            goal_heading_tolerance_rad: None,
            radius_m,
            max_step_m: 2.0 * resolution,
            max_curvature: None,
            allow_unknown: false,
        }
    }

    /// A car-like path's contract for `robot`: from `start` to `goal` exactly (position and
    /// heading to 1e-6), poses at most `2 * resolution` apart, curvature at most
    /// `1 / min_turning_radius` with headings tangent to the path, unknown cells blocked.
    pub fn car(start: Pose, goal: Pose, robot: &crate::search::RobotModel, resolution: f64) -> Self {
        PathContract {
            goal_tolerance_m: 1e-6,
            goal_heading_tolerance_rad: Some(1e-6),
            max_curvature: Some(1.0 / robot.min_turning_radius_m),
            ..PathContract::grid(start, goal, robot.radius_m, resolution)
        }
    }

    /// The same contract with the goal reached within `position_m` and, if `heading_rad` is
    /// given, that heading error.
    pub fn with_goal_tolerance(self, position_m: f64, heading_rad: Option<f64>) -> Self {
        PathContract { goal_tolerance_m: position_m, goal_heading_tolerance_rad: heading_rad, ..self }
    }

    /// The same contract with unknown cells counted as free.
    pub fn with_unknown_free(self) -> Self {
        PathContract { allow_unknown: true, ..self }
    }
}

fn seg_seg_distance(a: (f64, f64), b: (f64, f64), c: (f64, f64), d: (f64, f64)) -> f64 {
    fn cross(o: (f64, f64), p: (f64, f64), q: (f64, f64)) -> f64 {
        (p.0 - o.0) * (q.1 - o.1) - (p.1 - o.1) * (q.0 - o.0)
    }
    fn pt_seg(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
        let (vx, vy) = (b.0 - a.0, b.1 - a.1);
        let len2 = vx * vx + vy * vy;
        let mut t = if len2 == 0.0 { 0.0 } else { ((p.0 - a.0) * vx + (p.1 - a.1) * vy) / len2 };
        t = t.clamp(0.0, 1.0);
        let (qx, qy) = (a.0 + t * vx, a.1 + t * vy);
        ((p.0 - qx).powi(2) + (p.1 - qy).powi(2)).sqrt()
    }
    let (d1, d2, d3, d4) = (cross(c, d, a), cross(c, d, b), cross(a, b, c), cross(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return 0.0;
    }
    pt_seg(a, c, d).min(pt_seg(b, c, d)).min(pt_seg(c, a, b)).min(pt_seg(d, a, b))
}

/// Distance from segment `ab` to the closed square with corner `(x0, y0)` and side `s`.
fn seg_square(a: (f64, f64), b: (f64, f64), x0: f64, y0: f64, s: f64) -> f64 {
    let inside = |p: (f64, f64)| p.0 >= x0 && p.0 <= x0 + s && p.1 >= y0 && p.1 <= y0 + s;
    if inside(a) || inside(b) {
        return 0.0;
    }
    let c = [(x0, y0), (x0 + s, y0), (x0 + s, y0 + s), (x0, y0 + s)];
    (0..4).map(|i| seg_seg_distance(a, b, c[i], c[(i + 1) % 4])).fold(f64::INFINITY, f64::min)
}

/// Checks `path` against `contract` on `grid`, every segment driven forward.
///
/// # Errors
/// A message naming the first violated rule and the pose index.
pub fn check_path(grid: &OccupancyGrid, path: &[Pose], contract: &PathContract) -> Result<(), String> {
    check_path_with_directions(grid, path, None, contract)
}

/// Checks `path` against `contract` on `grid`, with `directions` (one per pose, the
/// direction driven from that pose to the next; `None`: all forward).
///
/// # Errors
/// A message naming the first violated rule and the pose index.
pub fn check_path_with_directions(
    grid: &OccupancyGrid,
    path: &[Pose],
    directions: Option<&[Direction]>,
    contract: &PathContract,
) -> Result<(), String> {
    let c = contract;
    if let Some(d) = directions {
        if d.len() != path.len() {
            return Err(format!("{} directions for {} poses", d.len(), path.len()));
        }
    }
    let reverse = |i: usize| directions.is_some_and(|d| d[i] == Direction::Reverse);
    let first = path.first().ok_or("empty path")?;
    let last = path.last().ok_or("empty path")?;
    if (first.x - c.start.x).hypot(first.y - c.start.y) > 1e-6 {
        return Err(format!("path[0] = ({:.4}, {:.4}) is not the start", first.x, first.y));
    }
    let goal_err = (last.x - c.goal.x).hypot(last.y - c.goal.y);
    if goal_err > c.goal_tolerance_m + 1e-9 {
        return Err(format!("last pose is {goal_err:.4} m from the goal"));
    }
    if let Some(tol) = c.goal_heading_tolerance_rad {
        let e = nomopp_proto::validate::wrap_angle(last.theta - c.goal.theta).abs();
        if e > tol + 1e-9 {
            return Err(format!("last heading is {e:.4} rad off the goal heading"));
        }
    }
    for (i, p) in path.iter().enumerate() {
        if !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()) {
            return Err(format!("pose {i} is not finite"));
        }
    }
    let res = grid.resolution();
    let (ox, oy) = grid.origin();
    let (w, h) = (grid.width() as i64, grid.height() as i64);
    let (ex, ey) = (ox + w as f64 * res, oy + h as f64 * res);
    let r = c.radius_m;
    for (i, p) in path.iter().enumerate() {
        let edge = (p.x - ox).min(ex - p.x).min(p.y - oy).min(ey - p.y);
        if edge < r - 1e-9 || edge < 0.0 {
            return Err(format!("pose {i} ({:.4}, {:.4}) is {edge:.4} m from the map edge", p.x, p.y));
        }
    }
    for i in 0..path.len().saturating_sub(1) {
        let (p, q) = (path[i], path[i + 1]);
        let step = ((q.x - p.x).powi(2) + (q.y - p.y).powi(2)).sqrt();
        if step > c.max_step_m + 1e-9 {
            return Err(format!("poses {i} and {} are {step:.4} m apart", i + 1));
        }
        let (a, b) = ((p.x, p.y), (q.x, q.y));
        let lo_x = (((p.x.min(q.x) - r - ox) / res).floor() as i64 - 1).max(0);
        let hi_x = (((p.x.max(q.x) + r - ox) / res).floor() as i64 + 1).min(w - 1);
        let lo_y = (((p.y.min(q.y) - r - oy) / res).floor() as i64 - 1).max(0);
        let hi_y = (((p.y.max(q.y) + r - oy) / res).floor() as i64 + 1).min(h - 1);
        for cy in lo_y..=hi_y {
            for cx in lo_x..=hi_x {
                let v = grid.data()[(cy * w + cx) as usize];
                let blocked = v >= 50 || (v < 0 && !c.allow_unknown);
                if !blocked {
                    continue;
                }
                let d = seg_square(a, b, ox + cx as f64 * res, oy + cy as f64 * res, res);
                if d < r - 1e-9 || (r == 0.0 && d == 0.0) {
                    return Err(format!(
                        "segment {i}-{} passes {d:.4} m from blocked cell ({cx}, {cy}), radius {r}",
                        i + 1
                    ));
                }
            }
        }
        if step > 1e-9 {
            let travel = (q.y - p.y).atan2(q.x - p.x);
            // The robot's heading: along the travel, or against it when driving backward.
            let dir = if reverse(i) { travel + std::f64::consts::PI } else { travel };
            let off_p = nomopp_proto::validate::wrap_angle(p.theta - dir).abs();
            match c.max_curvature {
                Some(k) => {
                    // A chord of an arc of curvature k and length s differs from the tangent at
                    // either end by k*s/2 (s is at most a little more than the chord).
                    let tol = 0.5 * k * step * 1.05 + 1e-6;
                    let off_q = nomopp_proto::validate::wrap_angle(q.theta - dir).abs();
                    if off_p > tol || off_q > tol {
                        return Err(format!(
                            "headings at {i}/{} are {off_p:.4}/{off_q:.4} rad off the travel direction (tol {tol:.4})",
                            i + 1
                        ));
                    }
                }
                None => {
                    if off_p > 1e-6 {
                        return Err(format!("heading at {i} is {off_p:.4} rad off the travel direction"));
                    }
                }
            }
        }
    }
    if let Some(k) = c.max_curvature {
        for i in 1..path.len().saturating_sub(1) {
            if reverse(i - 1) != reverse(i) {
                continue;
            }
            let (a, b, d) = (path[i - 1], path[i], path[i + 1]);
            let ab = (b.x - a.x).hypot(b.y - a.y);
            let bd = (d.x - b.x).hypot(d.y - b.y);
            let ad = (d.x - a.x).hypot(d.y - a.y);
            if ab < 1e-6 || bd < 1e-6 {
                continue;
            }
            let area2 = ((b.x - a.x) * (d.y - a.y) - (b.y - a.y) * (d.x - a.x)).abs();
            let menger = 2.0 * area2 / (ab * bd * ad.max(1e-12));
            if menger > k * 1.02 + 1e-6 {
                return Err(format!("curvature {menger:.4} at pose {i} is above {k:.4}"));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contract(start: Pose, goal: Pose, r: f64) -> PathContract {
        PathContract {
            start,
            goal,
            goal_tolerance_m: 1e-6,
            goal_heading_tolerance_rad: None,
            radius_m: r,
            max_step_m: 2.0,
            max_curvature: None,
            allow_unknown: false,
        }
    }

    #[test]
    fn catches_a_segment_through_a_wall() {
        let mut g = OccupancyGrid::free(5, 5, 1.0, (0.0, 0.0)).unwrap();
        g.set(2, 2, 100);
        let (s, t) = (Pose::new(1.5, 2.5, 0.0), Pose::new(3.5, 2.5, 0.0));
        let path = [s, Pose::new(2.5, 2.5, 0.0), t];
        assert!(check_path(&g, &path, &contract(s, t, 0.0)).unwrap_err().contains("blocked cell (2, 2)"));
        let s2 = Pose::new(1.5, 1.5, 0.0);
        let t2 = Pose::new(3.5, 1.5, 0.0);
        let path = [s2, Pose::new(2.5, 1.5, 0.0), t2];
        assert!(check_path(&g, &path, &contract(s2, t2, 0.4)).is_ok());
        assert!(check_path(&g, &path, &contract(s2, t2, 0.6)).is_err());
    }

    #[test]
    fn catches_gaps_wrong_ends_and_headings() {
        let g = OccupancyGrid::free(10, 10, 1.0, (0.0, 0.0)).unwrap();
        let (s, t) = (Pose::new(1.0, 1.0, 0.0), Pose::new(5.0, 1.0, 0.0));
        assert!(check_path(&g, &[s, t], &contract(s, t, 0.1)).unwrap_err().contains("apart"));
        let mid = Pose::new(3.0, 1.0, 0.0);
        assert!(check_path(&g, &[s, mid, t], &contract(s, t, 0.1)).is_ok());
        assert!(check_path(&g, &[s, mid], &contract(s, t, 0.1)).unwrap_err().contains("goal"));
        let bad = Pose::new(3.0, 1.0, 1.0);
        assert!(check_path(&g, &[s, bad, t], &contract(s, t, 0.1)).unwrap_err().contains("heading"));
    }

    #[test]
    fn reverse_segments_pass_only_when_flagged() {
        let g = OccupancyGrid::free(10, 10, 1.0, (0.0, 0.0)).unwrap();
        // Backing up along x with the heading still along +x.
        let path = [Pose::new(5.0, 5.0, 0.0), Pose::new(4.0, 5.0, 0.0), Pose::new(3.0, 5.0, 0.0)];
        let c = contract(path[0], path[2], 0.1);
        assert!(check_path(&g, &path, &c).unwrap_err().contains("heading"));
        let back = [Direction::Reverse; 3];
        assert!(check_path_with_directions(&g, &path, Some(&back), &c).is_ok());
        // Flagging a forward segment as reverse fails too.
        let fwd = [Pose::new(3.0, 5.0, 0.0), Pose::new(4.0, 5.0, 0.0)];
        let c2 = contract(fwd[0], fwd[1], 0.1);
        assert!(check_path_with_directions(&g, &fwd, Some(&back[..2]), &c2).is_err());
        assert!(check_path_with_directions(&g, &fwd, Some(&back[..1]), &c2).unwrap_err().contains("directions"));
        // A cusp: back up, then drive forward again on another line; curvature is not
        // judged across it.
        let cusp = [Pose::new(5.0, 5.0, 0.0), Pose::new(4.0, 5.0, 0.0), Pose::new(5.0, 5.0, 0.0)];
        let mut c3 = contract(cusp[0], cusp[2], 0.1);
        c3.max_curvature = Some(1.0);
        let dirs = [Direction::Reverse, Direction::Forward, Direction::Forward];
        assert!(check_path_with_directions(&g, &cusp, Some(&dirs), &c3).is_ok());
    }

    #[test]
    fn catches_a_turn_sharper_than_the_robot_can_drive() {
        let g = OccupancyGrid::free(10, 10, 1.0, (0.0, 0.0)).unwrap();
        let s = Pose::new(2.0, 2.0, 0.0);
        let b = Pose::new(3.0, 2.0, std::f64::consts::FRAC_PI_4);
        let t = Pose::new(3.0, 3.0, std::f64::consts::FRAC_PI_2);
        let mut c = contract(s, t, 0.1);
        c.max_curvature = Some(0.5);
        assert!(check_path(&g, &[s, b, t], &c).is_err());
    }
}
