//! nomopp-ros2: the planner service's ROS 2 front over rmw_zenoh's conventions.
//!
//! A ROS 2 node on rmw_zenoh (Jazzy) sees a planner that takes `/map`
//! (nav_msgs/OccupancyGrid), serves the Nav2 action `compute_path_to_pose`
//! (nav2_msgs/action/ComputePathToPose) and publishes `/plan` (nav_msgs/Path). Behind it
//! the front speaks only the nomopp protocol (docs/protocol.md); docs/ros2.md has the
//! mapping. Nothing ROS-specific lives in the planning library or the service.
//!
//! # Layout
//! - [`cdr`]: the ROS 2 messages used, and their bounded CDR encoding.
//! - [`naming`]: rmw_zenoh's key expressions, type hashes, QoS strings, liveliness
//!   tokens, GIDs and attachments.
//! - [`convert`]: pure conversions between the ROS messages and the protocol's values.
//! - [`front`]: the async front on a zenoh session.
#![deny(missing_docs)]

pub mod cdr;
pub mod convert;
pub mod front;
pub mod naming;

pub use front::{run, FrontSettings, Naming};
