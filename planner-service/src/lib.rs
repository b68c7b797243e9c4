//! nomopp planning library and planner service.
//!
//! The planning modules are plain synchronous code with no zenoh or tokio inside, so they
//! can be tested, benchmarked and reused alone; the `service` module (feature `service`,
//! on by default) is the thin async shell that puts them on a zenoh network.
//!
//! # Layout
//! - [`geom`]: poses, angle wrapping, arcs, path length and densification.
//! - [`grid`]: the occupancy grid, its exact distance field, loaders (JSON Map, Moving AI
//!   `.map`, ROS `.yaml` + `.pgm`) and generated test worlds.
//! - [`collision`]: the one disc-against-cells check every planner uses ([`collision::Env`]).
//! - [`search`]: the [`search::Planner`] trait and the planners: grid A*, Hybrid-A*.
//! - [`path_check`]: an independent checker of the path contract, for tests.
//! - [`predict`]: motion in message time and closed-form first contact of two discs.
//! - [`patrol`]: movers that go back and forth, recognised from their track and predicted
//!   bouncing on their beat.
//! - [`sensing`]: sensor range and field of view.
//! - [`replan`]: NO-MOPP local replanning: predicted conflicts, follow / wait / stop, and
//!   the sub-path repair.
//! - [`error`]: [`error::PlanError`], one variant per wire error code.
//! - [`cli`]: the `planner-service plan` command.
//! - `service` (feature `service`): `planner-service serve`.
#![deny(missing_docs)]

pub mod cli;
pub mod collision;
pub mod error;
pub mod geom;
pub mod grid;
pub mod path_check;
pub mod patrol;
pub mod predict;
pub mod replan;
pub mod search;
pub mod sensing;

#[cfg(feature = "service")]
pub mod service;

pub use collision::Env;
pub use error::PlanError;
pub use grid::OccupancyGrid;
pub use search::{Budget, Planner, Problem, RobotModel, Solution};
