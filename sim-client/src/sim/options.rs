//! How the world loop is set up ([`SimOptions`]) and why it could not run ([`SimError`]).
use nomopp_proto::keys;
use std::time::Duration;

/// Options of the world loop.
#[derive(Debug, Clone)]
pub struct SimOptions {
    /// Key prefix.
    pub prefix: String,
    /// Simulated seconds per wall second; 1 is real time, 0 or less as fast as possible.
    pub speedup: f64,
    /// How long to wait (wall) for a planner and for each plan reply.
    pub planner_patience: Duration,
    /// Seconds a `stop` may last (simulated) before the robot asks for a new plan.
    pub stop_retry_s: f64,
    /// The planning time limit each request carries, seconds.
    pub plan_time_limit_s: f64,
    /// Added to each robot's radius in its plan requests, metres (a safety margin: plans
    /// may graze walls, and a car's arcs bulge up to chord^2 / 8R, 5 mm at 0.2 m chords and
    /// R = 1 m, outside a plan's straight segments). Ground truth uses the true radius.
    pub plan_margin_m: f64,
    /// Set to end the current run at its next step and start no more (Ctrl-C).
    pub interrupt: crate::interrupt::Interrupt,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            prefix: keys::DEFAULT_PREFIX.to_string(),
            speedup: 20.0,
            planner_patience: Duration::from_secs(60),
            stop_retry_s: 3.0,
            plan_time_limit_s: 5.0,
            plan_margin_m: 0.03,
            interrupt: crate::interrupt::Interrupt::default(),
        }
    }
}

/// Why the simulator could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A zenoh declaration failed.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// No planner's liveliness token was seen in time.
    #[error("no planner alive on {key} after {waited:?}")]
    NoPlanner {
        /// The liveliness key expression.
        key: String,
        /// How long we waited.
        waited: Duration,
    },
    /// The [`SimOptions::interrupt`] flag was set while waiting for a planner.
    #[error("interrupted")]
    Interrupted,
}

pub(super) fn zerr(e: zenoh::Error) -> SimError {
    SimError::Zenoh(e.to_string())
}
