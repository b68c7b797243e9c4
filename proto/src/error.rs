//! The contract's error codes and the JSON body sent with every `reply_err`.
use serde::{Deserialize, Serialize};

/// One of the contract's error codes. Serialised in `snake_case`, exactly as on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCode {
    /// Malformed payload: bad JSON, missing field, wrong type, NaN/infinite number, too large.
    InvalidRequest,
    /// The request names a map the service does not hold.
    UnknownMap,
    /// Start or goal lies outside the map.
    OutOfBounds,
    /// The robot's disc at the start touches an occupied cell.
    StartBlocked,
    /// The robot's disc at the goal touches an occupied cell.
    GoalBlocked,
    /// No path exists between start and goal.
    NoPath,
    /// The time limit ran out before a path was found.
    Timeout,
    /// The service is at capacity; retry later.
    Overloaded,
    /// A defect on the service side (a worker panic, a lost channel).
    Internal,
}

impl ErrorCode {
    /// The wire spelling, e.g. `"no_path"`.
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorCode::InvalidRequest => "invalid_request",
            ErrorCode::UnknownMap => "unknown_map",
            ErrorCode::OutOfBounds => "out_of_bounds",
            ErrorCode::StartBlocked => "start_blocked",
            ErrorCode::GoalBlocked => "goal_blocked",
            ErrorCode::NoPath => "no_path",
            ErrorCode::Timeout => "timeout",
            ErrorCode::Overloaded => "overloaded",
            ErrorCode::Internal => "internal",
        }
    }

    /// Every code, in contract order (used by tests that must cover them all).
    pub const ALL: [ErrorCode; 9] = [
        ErrorCode::InvalidRequest,
        ErrorCode::UnknownMap,
        ErrorCode::OutOfBounds,
        ErrorCode::StartBlocked,
        ErrorCode::GoalBlocked,
        ErrorCode::NoPath,
        ErrorCode::Timeout,
        ErrorCode::Overloaded,
        ErrorCode::Internal,
    ];
}

impl std::fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The wire `Error { code, message }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[error("{code}: {message}")]
pub struct Error {
    /// Machine-readable code.
    pub code: ErrorCode,
    /// Human-readable explanation naming the offending field or value.
    pub message: String,
}

impl Error {
    /// Builds an error from a code and any message.
    pub fn new(code: ErrorCode, message: impl Into<String>) -> Self {
        Error { code, message: message.into() }
    }

    /// Shorthand for an `invalid_request`.
    pub fn invalid(message: impl Into<String>) -> Self {
        Error::new(ErrorCode::InvalidRequest, message)
    }

    /// The JSON bytes sent with `reply_err`.
    pub fn to_json(&self) -> Vec<u8> {
        // Serialising a struct of a fieldless enum and a String cannot fail.
        serde_json::to_vec(self).unwrap_or_else(|_| b"{\"code\":\"internal\",\"message\":\"\"}".to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_serialise_as_the_contract_spells_them() {
        for code in ErrorCode::ALL {
            let json = serde_json::to_string(&code).unwrap();
            assert_eq!(json, format!("\"{}\"", code.as_str()));
            let back: ErrorCode = serde_json::from_str(&json).unwrap();
            assert_eq!(back, code);
        }
    }

    #[test]
    fn error_body_round_trips() {
        let e = Error::new(ErrorCode::NoPath, "goal unreachable");
        let v: serde_json::Value = serde_json::from_slice(&e.to_json()).unwrap();
        assert_eq!(v["code"], "no_path");
        assert_eq!(v["message"], "goal unreachable");
    }
}
