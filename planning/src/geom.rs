//! Plane geometry shared by every planner: poses, angle wrapping, arcs of a car-like robot,
//! path length and densification. Pure functions only.
pub use nomopp_proto::msg::Pose;
pub use nomopp_proto::validate::wrap_angle;

/// Euclidean distance between the positions of two poses, metres.
pub fn distance(a: &Pose, b: &Pose) -> f64 {
    let (dx, dy) = (a.x - b.x, a.y - b.y);
    (dx * dx + dy * dy).sqrt()
}

/// Smallest signed difference `b - a` between two headings, in (-pi, pi].
pub fn angle_diff(a: f64, b: f64) -> f64 {
    wrap_angle(b - a)
}

/// Sum of the straight-line distances between consecutive poses, metres.
pub fn path_length(path: &[Pose]) -> f64 {
    path.windows(2).map(|w| distance(&w[0], &w[1])).sum()
}

/// The pose reached by driving `length` metres from `from` with signed curvature
/// `curvature` (1/m, positive turns left). Exact arc, no integration error.
pub fn drive_arc(from: &Pose, curvature: f64, length: f64) -> Pose {
    if curvature.abs() < 1e-12 {
        Pose::new(
            from.x + length * from.theta.cos(),
            from.y + length * from.theta.sin(),
            from.theta,
        )
    } else {
        let dtheta = curvature * length;
        let r = 1.0 / curvature;
        let theta = from.theta + dtheta;
        Pose::new(
            from.x + r * (theta.sin() - from.theta.sin()),
            from.y - r * (theta.cos() - from.theta.cos()),
            wrap_angle(theta),
        )
    }
}

/// Inserts poses so that consecutive ones are at most `max_step` apart, by linear
/// interpolation of position (headings keep the direction of travel of each segment).
pub fn densify(path: &[Pose], max_step: f64) -> Vec<Pose> {
    let mut out = Vec::with_capacity(path.len());
    for (i, p) in path.iter().enumerate() {
        if i > 0 {
            let q = &path[i - 1];
            let d = distance(q, p);
            let n = (d / max_step).ceil() as usize;
            for k in 1..n {
                let t = k as f64 / n as f64;
                let heading = (p.y - q.y).atan2(p.x - q.x);
                out.push(Pose::new(q.x + t * (p.x - q.x), q.y + t * (p.y - q.y), heading));
            }
        }
        out.push(*p);
    }
    out
}

/// Sets each pose's heading to the direction of the segment leaving it (the last pose keeps
/// its own heading). For grid paths, whose cells carry no heading.
pub fn headings_along_travel(path: &mut [Pose]) {
    for i in 0..path.len().saturating_sub(1) {
        let (a, b) = (path[i], path[i + 1]);
        if distance(&a, &b) > 0.0 {
            path[i].theta = (b.y - a.y).atan2(b.x - a.x);
        }
    }
    if path.len() >= 2 {
        let n = path.len();
        let (a, b) = (path[n - 2], path[n - 1]);
        if distance(&a, &b) > 0.0 {
            path[n - 1].theta = (b.y - a.y).atan2(b.x - a.x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn a_full_circle_returns_home() {
        let p = Pose::new(1.0, 2.0, 0.3);
        let r = 2.0;
        let q = drive_arc(&p, 1.0 / r, 2.0 * PI * r);
        assert!(distance(&p, &q) < 1e-9);
        assert!(angle_diff(p.theta, q.theta).abs() < 1e-9);
    }

    #[test]
    fn a_quarter_left_turn_ends_where_geometry_says() {
        let q = drive_arc(&Pose::new(0.0, 0.0, 0.0), 1.0, PI / 2.0);
        assert!((q.x - 1.0).abs() < 1e-12 && (q.y - 1.0).abs() < 1e-12);
        assert!((q.theta - PI / 2.0).abs() < 1e-12);
        let q = drive_arc(&Pose::new(0.0, 0.0, 0.0), -1.0, PI / 2.0);
        assert!((q.x - 1.0).abs() < 1e-12 && (q.y + 1.0).abs() < 1e-12);
    }

    #[test]
    fn densify_bounds_the_step_and_keeps_the_ends() {
        let path = vec![Pose::new(0.0, 0.0, 0.0), Pose::new(1.0, 0.0, 0.0), Pose::new(1.0, 0.35, 0.0)];
        let d = densify(&path, 0.2);
        assert_eq!(d.first(), path.first());
        assert_eq!(d.last(), path.last());
        assert!(d.windows(2).all(|w| distance(&w[0], &w[1]) <= 0.2 + 1e-12));
        assert!((path_length(&d) - 1.35).abs() < 1e-12);
    }
}
