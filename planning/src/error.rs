//! Why a plan failed, and how each failure maps onto one wire [`ErrorCode`].
use nomopp_proto::ErrorCode;

/// A planning failure. Each variant is one protocol error code.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// Start or goal lies outside the map.
    #[error("{which} ({x:.3}, {y:.3}) is outside the map")]
    OutOfBounds {
        /// `"start"` or `"goal"`.
        which: &'static str,
        /// x, metres.
        x: f64,
        /// y, metres.
        y: f64,
    },
    /// The robot's disc at the start touches an occupied cell.
    #[error("start ({x:.3}, {y:.3}) is blocked: the robot's disc touches an occupied cell")]
    StartBlocked {
        /// x, metres.
        x: f64,
        /// y, metres.
        y: f64,
    },
    /// The robot's disc at the goal touches an occupied cell.
    #[error("goal ({x:.3}, {y:.3}) is blocked: the robot's disc touches an occupied cell")]
    GoalBlocked {
        /// x, metres.
        x: f64,
        /// y, metres.
        y: f64,
    },
    /// No path exists.
    #[error("no path: {0}")]
    NoPath(String),
    /// The budget ran out.
    #[error("time limit of {limit_s:.3} s reached after {expansions} expansions")]
    Timeout {
        /// The limit that ran out, seconds.
        limit_s: f64,
        /// Expansions done by then.
        expansions: u64,
    },
    /// The problem itself is malformed (bad parameter).
    #[error("invalid problem: {0}")]
    Invalid(String),
}

impl PlanError {
    /// The wire code for this failure.
    pub fn code(&self) -> ErrorCode {
        match self {
            PlanError::OutOfBounds { .. } => ErrorCode::OutOfBounds,
            PlanError::StartBlocked { .. } => ErrorCode::StartBlocked,
            PlanError::GoalBlocked { .. } => ErrorCode::GoalBlocked,
            PlanError::NoPath(_) => ErrorCode::NoPath,
            PlanError::Timeout { .. } => ErrorCode::Timeout,
            PlanError::Invalid(_) => ErrorCode::InvalidRequest,
        }
    }

    /// The wire error body.
    pub fn to_wire(&self) -> nomopp_proto::Error {
        nomopp_proto::Error::new(self.code(), self.to_string())
    }
}
