//! Time as the tracker sees it. Decisions are made in world time (the robots' `stamp`s);
//! the service's own clock only measures how late a Replan lands: queueing, the decision's
//! wall time, and how fast each robot's world clock runs against it ([`StateClock`]).
//!
//! The clock is injected ([`Clock`]): the service runs on [`SystemClock`], tests on a
//! [`ManualClock`] they advance themselves, so every decision in a test is deterministic.
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// A monotonic clock: seconds from an arbitrary origin.
pub trait Clock: Send + Sync + std::fmt::Debug {
    /// Seconds since the clock's origin; never decreases.
    fn now_s(&self) -> f64;
}

/// The process's monotonic clock (`std::time::Instant`).
#[derive(Debug, Clone, Copy)]
pub struct SystemClock {
    origin: Instant,
}

impl SystemClock {
    /// A clock whose origin is now.
    pub fn new() -> Self {
        SystemClock { origin: Instant::now() }
    }
}

impl Default for SystemClock {
    fn default() -> Self {
        SystemClock::new()
    }
}

impl Clock for SystemClock {
    fn now_s(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }
}

/// A clock that moves only when told to: for tests.
#[derive(Debug, Default)]
pub struct ManualClock {
    bits: AtomicU64,
}

impl ManualClock {
    /// A clock reading `now_s`.
    pub fn at(now_s: f64) -> Self {
        ManualClock { bits: AtomicU64::new(now_s.to_bits()) }
    }

    /// Moves the clock forward by `dt_s` seconds (a negative step is ignored).
    pub fn advance(&self, dt_s: f64) {
        let now = self.now_s();
        self.bits.store((now + dt_s.max(0.0)).to_bits(), Ordering::SeqCst);
    }
}

impl Clock for ManualClock {
    fn now_s(&self) -> f64 {
        f64::from_bits(self.bits.load(Ordering::SeqCst))
    }
}

/// Shortest interval of the service's clock over which a world clock's rate is measured, s.
const RATE_WINDOW_S: f64 = 0.1;

/// How fast one robot's world clock runs against the service's: from the stamps of its
/// states and the instants they arrived. A simulator running 20x faster than real time
/// reads 20; a real robot 1. The service's own latency (queueing plus the decision) is
/// service time; times this rate it is the world time the robot drives on before a Replan
/// reaches it, which is how far ahead a repair must start.
#[derive(Debug, Clone, Copy)]
pub struct StateClock {
    anchor_stamp: f64,
    anchor_at_s: f64,
    /// Service time of the last state seen.
    pub last_at_s: f64,
    /// World seconds per service second, once measured.
    pub rate: Option<f64>,
}

impl StateClock {
    /// A clock first seen at world time `stamp`, service time `at_s`.
    pub fn new(stamp: f64, at_s: f64) -> Self {
        StateClock { anchor_stamp: stamp, anchor_at_s: at_s, last_at_s: at_s, rate: None }
    }

    /// Records a state of world time `stamp` that arrived at service time `at_s`. A stamp
    /// behind the anchor starts the measurement afresh (a new run of the world clock).
    pub fn observe(&mut self, stamp: f64, at_s: f64) {
        self.last_at_s = at_s;
        if stamp < self.anchor_stamp {
            *self = StateClock::new(stamp, at_s);
            return;
        }
        let wall = at_s - self.anchor_at_s;
        if wall >= RATE_WINDOW_S {
            let sample = (stamp - self.anchor_stamp) / wall;
            self.rate = Some(match self.rate {
                Some(r) => 0.5 * r + 0.5 * sample,
                None => sample,
            });
            self.anchor_stamp = stamp;
            self.anchor_at_s = at_s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_manual_clock_moves_only_forward_when_told() {
        let c = ManualClock::at(1.0);
        assert_eq!(c.now_s(), 1.0);
        c.advance(0.5);
        c.advance(-3.0);
        assert_eq!(c.now_s(), 1.5);
    }

    #[test]
    fn the_world_clock_rate_is_measured_and_restarts_with_a_new_run() {
        let mut c = StateClock::new(0.0, 0.0);
        c.observe(1.0, 0.05);
        assert_eq!(c.rate, None, "measured over less than the window");
        c.observe(2.0, 0.1);
        assert_eq!(c.rate, Some(20.0));
        c.observe(0.0, 0.2);
        assert_eq!(c.rate, None, "a stamp behind the anchor is a new run");
    }
}
