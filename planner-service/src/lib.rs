//! The `planner-service` command line: the definition of each command's flags and the glue
//! that turns them into calls of the libraries. `main.rs` is `run(Cli::parse())`.
//!
//! # Layout
//! - [`serve`]: `serve`, the planner service on zenoh (`nomopp_service::run`).
//! - [`plan`]: `plan`, one-shot planning from files (`nomopp_planning`'s planners).
//! - [`router`]: `router`, a plain zenoh router (`nomopp_service::router`).
//! - [`health`]: `health`, the probe behind container healthchecks (`nomopp_service::health`).
//! - [`status`]: `status`, what the planners under a prefix hold and did, for a person or a script.
#![deny(missing_docs)]

pub mod health;
pub mod plan;
pub mod router;
pub mod serve;
pub mod status;
