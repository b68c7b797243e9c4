//! Passing side by side: a robot that meets one with the right of way head-on in an aisle
//! or a corridor, where no wait lets it through, moves over to one side of its path for the
//! stretch where the other comes close, and back (keeping to the right first, as traffic
//! does). The side step is a smooth lateral offset of the path (a half-cosine ramp in and
//! out), so its curvature stays small where the path is straight; where the path turns, an
//! offset would sharpen the turn, and [`side_step`] refuses what exceeds the turning radius.
use crate::geom::{headings_along_travel, Pose};
use crate::predict::point_at_measured;

/// A path with a stretch moved aside, as a splice of the old one.
#[derive(Debug, Clone, PartialEq)]
pub struct SideStep {
    /// First replaced index of the old path.
    pub from_index: usize,
    /// Last replaced index of the old path.
    pub rejoin_index: usize,
    /// The new poses, from `path[from_index]` to `path[rejoin_index]` inclusive.
    pub subpath: Vec<Pose>,
    /// The whole new path.
    pub path: Vec<Pose>,
}

/// `path` with its stretch `[s_from, s_to]` (arc lengths) moved `offset_m` to the left
/// (negative: right), ramping in over `ramp_m` before `s_from` and out over `ramp_m` after
/// it, at poses at most `step_m` apart, headings along the travel; `None` when the stretch
/// is empty or the offset path turns tighter than `max_curvature`.
pub fn side_step(path: &[Pose], arc: &[f64], s_from: f64, s_to: f64, offset_m: f64, ramp_m: f64, step_m: f64, max_curvature: f64) -> Option<SideStep> {
    let end = arc.last().copied()?;
    let ramp = ramp_m.max(step_m);
    let (a, b) = ((s_from - ramp).max(0.0), (s_to + ramp).min(end));
    let i0 = arc.partition_point(|s| *s < a).min(path.len() - 1);
    let i1 = arc.partition_point(|s| *s <= b).saturating_sub(1).max(i0);
    if i1 <= i0 + 1 {
        return None;
    }
    let (sa, sb) = (arc[i0], arc[i1]);
    let (in_to, out_from) = (s_from.clamp(sa, sb), s_to.clamp(sa, sb));
    let weight = |s: f64| -> f64 {
        if s <= sa || s >= sb {
            0.0
        } else if s < in_to {
            0.5 * (1.0 - (std::f64::consts::PI * (s - sa) / (in_to - sa).max(1e-9)).cos())
        } else if s <= out_from {
            1.0
        } else {
            0.5 * (1.0 + (std::f64::consts::PI * (s - out_from) / (sb - out_from).max(1e-9)).cos())
        }
    };
    let n = (((sb - sa) / step_m).ceil() as usize).max(2);
    let mut sub: Vec<Pose> = (0..=n)
        .map(|i| {
            let s = sa + (sb - sa) * i as f64 / n as f64;
            let (x, y, seg) = point_at_measured(path, arc, s);
            let th = path[seg].theta;
            let w = offset_m * weight(s);
            Pose::new(x - w * th.sin(), y + w * th.cos(), th)
        })
        .collect();
    sub[0] = path[i0];
    sub[n] = path[i1];
    headings_along_travel(&mut sub);
    sub[0].theta = path[i0].theta;
    sub[n].theta = path[i1].theta;
    // The turning radius: the heading may change by at most max_curvature per metre.
    for w in sub.windows(3) {
        let ds = (w[1].x - w[0].x).hypot(w[1].y - w[0].y).max(1e-9);
        let turn = crate::geom::angle_diff(w[2].theta, w[1].theta).abs();
        if turn / ds > max_curvature * 1.05 + 1e-9 {
            return None;
        }
    }
    let mut whole = path[..i0].to_vec();
    whole.extend_from_slice(&sub);
    whole.extend_from_slice(&path[i1 + 1..]);
    Some(SideStep { from_index: i0, rejoin_index: i1, subpath: sub, path: whole })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::cumulative_arc;

    #[test]
    fn a_side_step_moves_over_on_the_stretch_and_back() {
        let path: Vec<Pose> = (0..=200).map(|i| Pose::new(i as f64 * 0.1, 0.0, 0.0)).collect();
        let arc = cumulative_arc(&path);
        let st = side_step(&path, &arc, 8.0, 12.0, -0.9, 3.0, 0.1, 1.0).unwrap();
        let p = &st.path;
        assert_eq!((p[0], *p.last().unwrap()), (path[0], path[200]));
        // A splice of the old path.
        let mut spliced = path[..st.from_index].to_vec();
        spliced.extend_from_slice(&st.subpath);
        spliced.extend_from_slice(&path[st.rejoin_index + 1..]);
        assert_eq!(&spliced, p);
        for q in p {
            if q.x >= 8.0 && q.x <= 12.0 {
                assert!((q.y + 0.9).abs() < 1e-9, "{q:?}");
            }
            if q.x <= 5.0 - 1e-9 || q.x >= 15.0 + 1e-9 {
                assert!(q.y.abs() < 1e-9, "{q:?}");
            }
        }
        // Gentle: the lateral offset changes by at most 0.1 m per 0.1 m of travel.
        assert!(p.windows(2).all(|w| (w[1].y - w[0].y).abs() <= (w[1].x - w[0].x).abs() + 1e-9));
        // Too sharp for a tight turning radius.
        assert!(side_step(&path, &arc, 8.0, 12.0, -0.9, 0.3, 0.1, 1.0).is_none());
    }
}
