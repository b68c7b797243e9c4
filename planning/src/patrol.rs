//! Patrolling movers: recognising, from its track of updates, an obstacle that goes back and
//! forth between two points, and predicting it as a disc that keeps bouncing between them.
//!
//! The contract's prediction is linear (`x + vx*(t - stamp)`). For a mover that turns back at
//! the end of a beat (a guard, a shuttle, the simulator's `cross_path` and `line` obstacles)
//! the straight line is wrong exactly when it matters: it says the mover is leaving the path
//! just before it turns round and comes back into the robot. A [`PatrolTrack`] keeps the
//! points where the mover reversed; once it has reversed twice (`A`, then `B`, moving back
//! towards `A`) and is still between them on the line `AB` at the speed it keeps, it is
//! predicted to go on bouncing between `A` and `B` ([`PatrolTrack::trajectory`]); any update
//! that breaks the pattern (off the line, outside the beat, a turn that is not a reversal, a
//! stop) drops the model back to the linear one until the pattern is seen again.
//!
//! Pure and clock-free like [`crate::predict`]: times are the updates' stamps.
use crate::predict::Trajectory;

/// How far (metres) a mover may stray from its beat's line, or overshoot its ends, and
/// still count as patrolling it.
pub const BEAT_TOLERANCE_M: f64 = 0.3;

/// Slower than this (m/s) a mover is not moving: no reversal is read from it and a
/// patrol model is dropped.
const MIN_SPEED_MPS: f64 = 0.05;

/// A turn counts as a reversal when the new direction is within this angle of the opposite
/// of the old one: cos(150 degrees).
const REVERSAL_COS: f64 = -0.866;

/// One obstacle update: stamp, position, velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// World time, seconds.
    pub stamp: f64,
    /// Position, metres.
    pub x: f64,
    /// Position, metres.
    pub y: f64,
    /// Velocity, m/s.
    pub vx: f64,
    /// Velocity, m/s.
    pub vy: f64,
}

impl Sample {
    fn speed(&self) -> f64 {
        self.vx.hypot(self.vy)
    }
}

/// The track of one mover, as far as patrolling goes.
#[derive(Debug, Clone, PartialEq)]
pub struct PatrolTrack {
    last: Sample,
    /// The last two points where the mover reversed, older first.
    turns: Vec<(f64, f64)>,
}

impl PatrolTrack {
    /// A track that starts with `first`.
    pub fn new(first: Sample) -> Self {
        PatrolTrack { last: first, turns: Vec::new() }
    }

    /// Takes the next update. Updates not newer than the last one are ignored.
    pub fn observe(&mut self, s: Sample) {
        if !(s.stamp > self.last.stamp) {
            return;
        }
        let prev = self.last;
        self.last = s;
        let (sp, sn) = (prev.speed(), s.speed());
        if sn < MIN_SPEED_MPS {
            self.turns.clear();
            return;
        }
        if sp < MIN_SPEED_MPS {
            return;
        }
        let cos = (prev.vx * s.vx + prev.vy * s.vy) / (sp * sn);
        if cos <= REVERSAL_COS {
            // The turning point: where the old motion, run on from `prev`, meets the new
            // motion, run back from `s` (the two lines are about the same, so take the mean
            // of the two extrapolations to the midpoint in time).
            let dt = s.stamp - prev.stamp;
            let ahead = (prev.x + prev.vx * dt * 0.5, prev.y + prev.vy * dt * 0.5);
            let back = (s.x - s.vx * dt * 0.5, s.y - s.vy * dt * 0.5);
            let turn = ((ahead.0 + back.0) * 0.5, (ahead.1 + back.1) * 0.5);
            self.turns.push(turn);
            if self.turns.len() > 2 {
                self.turns.remove(0);
            }
        } else if cos < 0.9 {
            // Turned, but not back: not a beat (a loop, a random walker).
            self.turns.clear();
        }
    }

    /// Stamp of the last update taken.
    pub fn last_stamp(&self) -> f64 {
        self.last.stamp
    }

    /// The beat `(a, b)` the mover patrols, `b` the end it turned at last, if the track
    /// shows one and the last update still fits it: on the line `ab` (within
    /// [`BEAT_TOLERANCE_M`]), between its ends, moving along it.
    pub fn beat(&self) -> Option<((f64, f64), (f64, f64))> {
        let [a, b] = self.turns[..] else { return None };
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = dx.hypot(dy);
        if len < 2.0 * BEAT_TOLERANCE_M {
            return None;
        }
        let (ux, uy) = (dx / len, dy / len);
        let s = self.last;
        let along = (s.x - a.0) * ux + (s.y - a.1) * uy;
        let off = ((s.x - a.0) * uy - (s.y - a.1) * ux).abs();
        if off > BEAT_TOLERANCE_M || along < -BEAT_TOLERANCE_M || along > len + BEAT_TOLERANCE_M {
            return None;
        }
        let sp = s.speed();
        let cos = (s.vx * ux + s.vy * uy) / sp;
        (sp >= MIN_SPEED_MPS && cos.abs() >= 0.9).then_some((a, b))
    }

    /// The mover predicted from its last update until `until`: bouncing on its beat at its
    /// last speed if it patrols one, else the contract's straight line.
    pub fn trajectory(&self, radius: f64, until: f64) -> Trajectory {
        let s = self.last;
        let linear = || Trajectory::linear(s.x, s.y, s.vx, s.vy, s.stamp, radius);
        let Some((a, b)) = self.beat() else { return linear() };
        let speed = s.speed();
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = dx.hypot(dy);
        let (ux, uy) = (dx / len, dy / len);
        // Position on the beat, clamped to it, and which end it heads for.
        let along = ((s.x - a.0) * ux + (s.y - a.1) * uy).clamp(0.0, len);
        let towards_b = s.vx * ux + s.vy * uy > 0.0;
        let mut knots = vec![(s.stamp, a.0 + ux * along, a.1 + uy * along)];
        let to_end = if towards_b { len - along } else { along };
        let (mut t, mut at_b) = (s.stamp + to_end / speed, towards_b);
        // At most this many legs: a horizon is tens of seconds, a beat at least 0.6 m.
        for _ in 0..64 {
            let end = if at_b { b } else { a };
            knots.push((t, end.0, end.1));
            if t > until {
                break;
            }
            t += len / speed;
            at_b = !at_b;
        }
        Trajectory::from_knots(knots, radius).unwrap_or_else(linear)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mover bouncing between x = -1.2 and x = 1.2 on y = 3 at 0.4 m/s, starting at 0
    /// heading +x, sampled at 10 Hz: the simulator's `cross_path` obstacle.
    fn patroller(t: f64) -> Sample {
        let (half, v) = (1.2, 0.4);
        let period = 4.0 * half / v;
        let ph = (t + half / v).rem_euclid(period); // time since it was at -half heading +x
        let (x, vx) = if ph < period / 2.0 { (-half + v * ph, v) } else { (half - v * (ph - period / 2.0), -v) };
        Sample { stamp: t, x, y: 3.0, vx, vy: 0.0 }
    }

    fn track_until(t_end: f64) -> PatrolTrack {
        let mut tr = PatrolTrack::new(patroller(0.0));
        let mut k = 1;
        while k as f64 * 0.1 <= t_end + 1e-9 {
            tr.observe(patroller(k as f64 * 0.1));
            k += 1;
        }
        tr
    }

    #[test]
    fn one_reversal_is_not_a_beat() {
        // Turns at x = 1.2 at t = 3 s, at -1.2 at t = 9 s.
        assert!(track_until(8.5).beat().is_none());
        let tr = track_until(9.5);
        let (a, b) = tr.beat().expect("two reversals make a beat");
        assert!((a.0 - 1.2).abs() < 0.05 && (b.0 + 1.2).abs() < 0.05, "{a:?} {b:?}");
    }

    #[test]
    fn a_patroller_is_predicted_to_come_back() {
        let tr = track_until(10.0);
        let traj = tr.trajectory(0.3, 40.0);
        // Checked against the true motion over 25 s: within a few centimetres throughout.
        let mut worst: f64 = 0.0;
        for k in 0..250 {
            let t = 10.0 + k as f64 * 0.1;
            let (px, py) = traj.position(t);
            let truth = patroller(t);
            worst = worst.max((px - truth.x).hypot(py - truth.y));
        }
        assert!(worst < 0.1, "worst error {worst}");
        // The straight line it replaces is metres off within one beat.
        let lin = Trajectory::linear(tr.last.x, tr.last.y, tr.last.vx, tr.last.vy, tr.last.stamp, 0.3);
        let (lx, _) = lin.position(20.0);
        assert!((lx - patroller(20.0).x).abs() > 2.0);
    }

    #[test]
    fn breaking_the_pattern_falls_back_to_the_straight_line() {
        let mut tr = track_until(10.0);
        assert!(tr.beat().is_some());
        // It leaves the beat sideways.
        let s = tr.last;
        tr.observe(Sample { stamp: s.stamp + 0.1, x: s.x, y: s.y + 0.04, vx: 0.0, vy: 0.4 });
        assert!(tr.beat().is_none());
        let traj = tr.trajectory(0.3, 30.0);
        assert_eq!(traj, Trajectory::linear(s.x, s.y + 0.04, 0.0, 0.4, s.stamp + 0.1, 0.3));
        // A stop also clears it; stale updates change nothing.
        let mut tr = track_until(10.0);
        let before = tr.clone();
        tr.observe(patroller(5.0));
        assert_eq!(tr, before);
        let s = tr.last;
        tr.observe(Sample { stamp: s.stamp + 0.1, vx: 0.0, vy: 0.0, ..s });
        assert!(tr.beat().is_none());
    }

    #[test]
    fn a_straight_mover_and_a_loop_stay_linear() {
        let mut tr = PatrolTrack::new(Sample { stamp: 0.0, x: 0.0, y: 0.0, vx: 1.0, vy: 0.0 });
        for k in 1..100 {
            tr.observe(Sample { stamp: k as f64 * 0.1, x: k as f64 * 0.1, y: 0.0, vx: 1.0, vy: 0.0 });
        }
        assert!(tr.beat().is_none());
        // A square loop: four right-angle turns, never a reversal.
        let mut tr = PatrolTrack::new(Sample { stamp: 0.0, x: 0.0, y: 0.0, vx: 1.0, vy: 0.0 });
        let dirs = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)];
        let (mut x, mut y) = (0.0, 0.0);
        for k in 1..400 {
            let (vx, vy) = dirs[(k / 20) % 4];
            x += vx * 0.1;
            y += vy * 0.1;
            tr.observe(Sample { stamp: k as f64 * 0.1, x, y, vx, vy });
        }
        assert!(tr.beat().is_none());
    }
}
