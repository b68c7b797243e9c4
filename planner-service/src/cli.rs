//! `planner-service plan`: one-shot planning from files, one PlanResponse JSON per line.
use clap::Args;

/// Flags of `planner-service plan`.
#[derive(Debug, Clone, Args)]
pub struct PlanArgs {
    /// Map file: `.map` (Moving AI), `.yaml` (ROS map_server) or `.json` (contract Map).
    #[arg(long)]
    pub map: String,
}

/// Runs the command, writing one JSON object per line to `out`.
///
/// # Errors
/// Unreadable or malformed files.
pub fn run(_args: &PlanArgs, _out: &mut dyn std::io::Write) -> Result<(), String> {
    Err("not written yet".into())
}
