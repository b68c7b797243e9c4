//! The zenoh pieces every nomopp program shares, so that no binary reaches into another's
//! internals: the planner service, the simulator, the view and the tests all use them.
//!
//! # Layout
//! - [`cli`]: zenoh's example-program flags ([`CommonArgs`]: `-c -m -l -e
//!   --no-multicast-scouting --cfg`) and their translation into a zenoh `Config`.
//! - [`map_publisher`]: [`MapPublisher`], the put-plus-queryable helper every map publisher
//!   uses (the late-joiner design of docs/protocol.md).
#![deny(missing_docs)]

pub mod cli;
pub mod map_publisher;

pub use cli::CommonArgs;
pub use map_publisher::MapPublisher;
