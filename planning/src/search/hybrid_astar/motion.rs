//! The motion table of Hybrid-A*: five forward steering actions (the paper's max-left, left,
//! straight, right, max-right), all driven for one arc length, and the chord poses that both
//! the collision check and the returned path use for each of them. With reverse driving on
//! ([`MotionTable::with_reverse`]) the same five arcs driven backward join them.
//!
//! The arc length is chosen like Nav2 Smac's hybrid motion table: the shortest arc whose
//! chord leaves the cell (`sqrt(2) * resolution`, paper eq. 4), lengthened so that a max turn
//! changes the heading by a whole, even number of heading bins (so a half turn is a whole
//! number of bins too and headings stay on bin centres).
use crate::error::PlanError;
use crate::geom::{drive_arc, Pose};
pub use nomopp_proto::msg::Direction;
use std::f64::consts::{SQRT_2, TAU};

/// One of the five forward steering actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Steering {
    /// Curvature `+kappa_max`.
    MaxLeft,
    /// Curvature `+kappa_max / 2`.
    Left,
    /// Curvature 0.
    Straight,
    /// Curvature `-kappa_max / 2`.
    Right,
    /// Curvature `-kappa_max`.
    MaxRight,
}

impl Steering {
    /// All five, in table order.
    pub const ALL: [Steering; 5] =
        [Steering::MaxLeft, Steering::Left, Steering::Straight, Steering::Right, Steering::MaxRight];

    /// Curvature as a multiple of `kappa_max`, in [-1, 1].
    pub fn curvature_share(self) -> f64 {
        match self {
            Steering::MaxLeft => 1.0,
            Steering::Left => 0.5,
            Steering::Straight => 0.0,
            Steering::Right => -0.5,
            Steering::MaxRight => -1.0,
        }
    }
}

/// One motion primitive: an arc of fixed curvature and length, driven forward or backward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    /// Which steering action.
    pub steering: Steering,
    /// Forward or backward.
    pub direction: Direction,
    /// Signed curvature, 1/m (positive turns left).
    pub curvature: f64,
    /// Arc length, metres.
    pub length_m: f64,
    /// Number of chord pieces the arc is split into for checking and output.
    pub pieces: u32,
}

/// The five primitives of a query and the heading discretisation they are built for.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionTable {
    /// The forward primitives, in [`Steering::ALL`] order.
    pub primitives: [Primitive; 5],
    /// The same arcs driven backward, in the same order; empty unless reverse driving is on.
    pub reverse_primitives: Vec<Primitive>,
    /// Heading bins over a full turn.
    pub heading_bins: u32,
    /// Maximum curvature, 1/m.
    pub kappa_max: f64,
}

/// Chord pieces needed for an arc of `length` and `curvature` so that each piece is at most
/// `max_piece_m` long and strays at most `max_chord_error_m` from the arc (sagitta
/// `s^2 * kappa / 8`).
pub fn pieces_for(length: f64, curvature: f64, max_piece_m: f64, max_chord_error_m: f64) -> u32 {
    let mut n = (length / max_piece_m).ceil().max(1.0);
    let k = curvature.abs();
    if k > 1e-12 {
        let s = (8.0 * max_chord_error_m / k).sqrt();
        n = n.max((length / s).ceil());
    }
    n as u32
}

impl MotionTable {
    /// Builds the table.
    ///
    /// - `resolution`: grid cell edge, metres; pieces are at most `2 * resolution`.
    /// - `min_turning_radius_m`: sets `kappa_max = 1 / radius`.
    /// - `heading_bins`: bins over a full turn (>= 4).
    /// - `min_length_m`: a requested arc length, raised to at least `sqrt(2) * resolution`
    ///   and then to the next whole even number of bins at max turn; `None` for the shortest.
    /// - `max_chord_error_m`: largest distance between a chord piece and its arc.
    ///
    /// # Errors
    /// [`PlanError::Invalid`] for a non-positive or non-finite radius or resolution, fewer
    /// than 4 bins, or a non-positive chord error.
    pub fn new(
        resolution: f64,
        min_turning_radius_m: f64,
        heading_bins: u32,
        min_length_m: Option<f64>,
        max_chord_error_m: f64,
    ) -> Result<Self, PlanError> {
        if !(min_turning_radius_m.is_finite() && min_turning_radius_m > 0.0) {
            return Err(PlanError::Invalid(format!(
                "min turning radius {min_turning_radius_m} must be positive and finite"
            )));
        }
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(PlanError::Invalid(format!("resolution {resolution} must be positive")));
        }
        if heading_bins < 4 {
            return Err(PlanError::Invalid(format!("{heading_bins} heading bins: need at least 4")));
        }
        if !(max_chord_error_m.is_finite() && max_chord_error_m > 0.0) {
            return Err(PlanError::Invalid(format!("chord error {max_chord_error_m} must be positive")));
        }
        let r = min_turning_radius_m;
        let bin = TAU / heading_bins as f64;
        // Heading change of the shortest max-turn arc whose chord is sqrt(2)*res (eq. 4).
        let chord_min = SQRT_2 * resolution;
        let mut angle = if chord_min >= 2.0 * r { std::f64::consts::PI } else { 2.0 * (chord_min / (2.0 * r)).asin() };
        if let Some(l) = min_length_m.filter(|l| l.is_finite() && *l > 0.0) {
            angle = angle.max(l / r);
        }
        let mut bins = (angle / bin - 1e-9).ceil().max(1.0) as u32;
        if bins % 2 == 1 {
            bins += 1;
        }
        let length = bins as f64 * bin * r;
        let kappa_max = 1.0 / r;
        let max_piece = 2.0 * resolution;
        let make = |steering: Steering| {
            let curvature = steering.curvature_share() * kappa_max;
            Primitive {
                steering,
                direction: Direction::Forward,
                curvature,
                length_m: length,
                pieces: pieces_for(length, curvature, max_piece, max_chord_error_m),
            }
        };
        Ok(MotionTable { primitives: Steering::ALL.map(make), reverse_primitives: Vec::new(), heading_bins, kappa_max })
    }

    /// The table with the five arcs also driven backward.
    pub fn with_reverse(mut self) -> Self {
        self.reverse_primitives = self.primitives.iter().map(|p| Primitive { direction: Direction::Reverse, ..*p }).collect();
        self
    }

    /// Every primitive: the forward ones, then the reverse ones.
    pub fn all(&self) -> impl Iterator<Item = &Primitive> {
        self.primitives.iter().chain(self.reverse_primitives.iter())
    }

    /// The primitive of `steering` driven in `direction`, if the table has it.
    pub fn find(&self, steering: Steering, direction: Direction) -> Option<&Primitive> {
        self.all().find(|p| p.steering == steering && p.direction == direction)
    }

    /// The shared arc length, metres.
    pub fn length_m(&self) -> f64 {
        self.primitives[0].length_m
    }

    /// The heading bin of `theta`.
    pub fn heading_bin(&self, theta: f64) -> u32 {
        let b = (theta / (TAU / self.heading_bins as f64)).round() as i64;
        b.rem_euclid(self.heading_bins as i64) as u32
    }

    /// The chord poses of primitive `p` driven from `from`, excluding `from`: `p.pieces`
    /// poses exactly on the arc, the last one its end. Headings are the arc's tangent (the
    /// robot's own heading: against the travel for a reverse primitive).
    pub fn chord_poses(from: &Pose, p: &Primitive) -> impl Iterator<Item = Pose> {
        let n = p.pieces;
        let from = *from;
        let p = *p;
        let sign = if p.direction == Direction::Reverse { -1.0 } else { 1.0 };
        (1..=n).map(move |k| {
            let s = if k == n { p.length_m } else { p.length_m * k as f64 / n as f64 };
            drive_arc(&from, p.curvature, sign * s)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::distance;

    #[test]
    fn default_arcs_leave_the_cell_and_turn_whole_bins() {
        let t = MotionTable::new(0.1, 1.0, 72, None, 0.002).unwrap();
        let bin = TAU / 72.0;
        let l = t.length_m();
        // Chord of the max turn is longer than the cell diagonal.
        let end = drive_arc(&Pose::new(0.0, 0.0, 0.0), t.kappa_max, l);
        assert!(distance(&Pose::new(0.0, 0.0, 0.0), &end) > SQRT_2 * 0.1);
        let turn = t.kappa_max * l / bin;
        assert!((turn - turn.round()).abs() < 1e-9 && turn.round() as i64 % 2 == 0, "{turn}");
        assert_eq!(t.primitives[2].curvature, 0.0);
        assert_eq!(t.primitives[0].curvature, 1.0);
        assert_eq!(t.primitives[3].curvature, -0.5);
    }

    #[test]
    fn chord_pieces_are_short_and_close_to_the_arc() {
        let t = MotionTable::new(0.1, 1.0, 72, Some(1.0), 0.002).unwrap();
        for p in &t.primitives {
            let start = Pose::new(1.0, 2.0, 0.4);
            let poses: Vec<Pose> = std::iter::once(start).chain(MotionTable::chord_poses(&start, p)).collect();
            assert_eq!(poses.len() as u32, p.pieces + 1);
            for w in poses.windows(2) {
                let s = distance(&w[0], &w[1]);
                assert!(s <= 0.2 + 1e-12);
                assert!(s * s * p.curvature.abs() / 8.0 <= 0.002 + 1e-12);
            }
            let end = drive_arc(&start, p.curvature, p.length_m);
            assert_eq!(*poses.last().unwrap(), end);
        }
    }

    #[test]
    fn reverse_arcs_retrace_the_forward_ones() {
        let t = MotionTable::new(0.1, 1.0, 72, None, 0.002).unwrap().with_reverse();
        assert_eq!(t.all().count(), 10);
        let start = Pose::new(1.0, 2.0, 0.4);
        for f in &t.primitives {
            let r = t.find(f.steering, Direction::Reverse).unwrap();
            let ahead = MotionTable::chord_poses(&start, f).last().unwrap();
            // Backing up along the same arc from its end comes back to the start.
            let back = MotionTable::chord_poses(&ahead, r).last().unwrap();
            assert!(distance(&back, &start) < 1e-9 && (back.theta - start.theta).abs() < 1e-9);
        }
    }

    #[test]
    fn bins_wrap() {
        let t = MotionTable::new(0.1, 1.0, 72, None, 0.002).unwrap();
        assert_eq!(t.heading_bin(0.0), 0);
        assert_eq!(t.heading_bin(std::f64::consts::PI), 36);
        assert_eq!(t.heading_bin(-std::f64::consts::PI), 36);
        assert_eq!(t.heading_bin(-TAU / 72.0), 71);
        assert!(MotionTable::new(0.1, 0.0, 72, None, 0.002).is_err());
    }
}
