//! `planner-service serve`: the async zenoh shell around the planning library.
use clap::Args;

/// Flags of `planner-service serve`.
#[derive(Debug, Clone, Args)]
pub struct ServeArgs {
    /// zenoh flags.
    #[command(flatten)]
    pub zenoh: nomopp_proto::cli::CommonArgs,
}
