//! nomopp-planning: the synchronous planning library of nomopp.
//!
//! Everything here is plain synchronous code with no zenoh, tokio or clap inside (`cargo tree
//! -p nomopp-planning -e normal` shows it), so it can be tested, benchmarked and reused
//! alone. Times are the world's `stamp`s passed in as arguments; nothing here reads a clock
//! except a planner's [`Budget`] (its deadline) and the tracker's injected
//! [`supervise::Clock`].
//!
//! # Layout
//! - [`geom`]: poses, angle wrapping, arcs, path length and densification.
//! - [`grid`]: the occupancy grid, its exact distance field, loaders (JSON Map, Moving AI
//!   `.map`, ROS `.yaml` + `.pgm`) and generated test worlds.
//! - [`collision`]: the one disc-against-cells check every planner uses ([`collision::Env`]).
//! - [`search`]: the [`search::Planner`] trait and the planners: grid A*, Hybrid-A*, RRT, RRT*.
//! - [`path_check`]: an independent checker of the path contract, for tests.
//! - [`predict`]: motion in message time and closed-form first contact of two discs.
//! - [`patrol`]: movers that go back and forth, recognised from their track and predicted
//!   bouncing on their beat.
//! - [`sensing`]: sensor range and field of view.
//! - [`replan`]: NO-MOPP local replanning: predicted conflicts, follow / wait / stop, and
//!   the sub-path repair.
//! - [`schedule`]: the fleet's schedule: timed itineraries, waits at safe points, priorities.
//! - [`supervise`]: the tracker's decision core: what each watched robot is doing, turned
//!   into Replans, behind a small [`supervise::WorldView`] and an injected clock.
//! - [`error`]: [`error::PlanError`], one variant per wire error code.
#![deny(missing_docs)]

pub mod collision;
pub mod error;
pub mod geom;
pub mod grid;
pub mod path_check;
pub mod patrol;
pub mod predict;
pub mod replan;
pub mod schedule;
pub mod search;
pub mod sensing;
pub mod supervise;

pub use collision::Env;
pub use error::PlanError;
pub use grid::OccupancyGrid;
pub use search::{Budget, Planner, Problem, RobotModel, Solution};
