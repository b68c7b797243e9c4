//! The nomopp wire contract, v1 (`docs/protocol.md` is its text).
//!
//! This crate knows nothing about planning. It owns what crosses the network:
//!
//! # Layout
//! - [`msg`]: the serde message types (`Map`, `Obstacle`, `RobotState`, `PlanRequest`,
//!   `PlanResponse`, `Replan`), named as on the wire.
//! - [`keys`]: one function per key expression, built from the prefix.
//! - [`status`]: the planner service's status (`{p}/status/{instance}`).
//! - [`schedule`]: the fleet's schedule (`{p}/schedule/{map_id}`).
//! - [`error`]: [`ErrorCode`] and the wire [`Error`] body of every failed query.
//! - [`validate`]: decoding with size limits, NaN/infinity refusal and angle wrapping, so
//!   that nothing malformed gets past the boundary.
#![deny(missing_docs)]

pub mod error;
pub mod keys;
pub mod msg;
pub mod schedule;
pub mod status;
#[cfg(feature = "testkit")]
#[doc(hidden)]
pub mod testkit;
pub mod validate;

pub use error::{Error, ErrorCode};
