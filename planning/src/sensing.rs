//! What a robot's sensor sees: an obstacle counts once any part of its disc is within the
//! sensor's range and inside its field of view (centred on the heading). The paper's views
//! are +-45, +-90 and +-180 degrees (`fov_deg` 90, 180, 360).
use crate::geom::{angle_diff, Pose};

/// A sensor: range in metres and total field of view in degrees (360 = all around).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Range, metres, from the robot's centre to the obstacle's nearest surface.
    pub range_m: f64,
    /// Total field of view, degrees, in (0, 360].
    pub fov_deg: f64,
}

impl Sensor {
    /// Whether a disc of `radius` centred at `(x, y)` is seen from `pose`.
    pub fn sees(&self, pose: &Pose, x: f64, y: f64, radius: f64) -> bool {
        let d = (x - pose.x).hypot(y - pose.y);
        if d - radius > self.range_m {
            return false;
        }
        if self.fov_deg >= 360.0 || d <= radius {
            return true;
        }
        let half = 0.5 * self.fov_deg.to_radians();
        let bearing = (y - pose.y).atan2(x - pose.x);
        // The disc spans asin(r/d) either side of its bearing.
        let spread = (radius / d).clamp(0.0, 1.0).asin();
        angle_diff(pose.theta, bearing).abs() <= half + spread
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_counts_to_the_nearest_surface() {
        let s = Sensor { range_m: 10.0, fov_deg: 360.0 };
        let p = Pose::new(0.0, 0.0, 0.0);
        assert!(s.sees(&p, 10.4, 0.0, 0.5));
        assert!(!s.sees(&p, 10.6, 0.0, 0.5));
    }

    #[test]
    fn field_of_view_is_centred_on_the_heading() {
        let front = Sensor { range_m: 10.0, fov_deg: 90.0 };
        let p = Pose::new(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        assert!(front.sees(&p, 0.0, 5.0, 0.1));
        assert!(front.sees(&p, 3.0, 3.3, 0.1)); // 42 deg off the heading
        assert!(!front.sees(&p, 5.0, 0.0, 0.1)); // 90 deg to the right
        assert!(!front.sees(&p, 0.0, -5.0, 0.1)); // behind
        let half = Sensor { range_m: 10.0, fov_deg: 180.0 };
        assert!(half.sees(&p, 5.0, 0.01, 0.1));
        assert!(!half.sees(&p, 0.0, -5.0, 0.1));
    }
}
