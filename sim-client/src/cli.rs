//! The `sim-client` command line: `run` (the contract's `sim-client run`) and `show` (print
//! a built-in scenario in the file format, to start a scenario file from).
use crate::embedded::EmbeddedPlanner;
use crate::{render, run_scenario, RunConfig, Scenario, SimOptions};
use clap::{Args, Parser, Subcommand};
use nomopp_proto::cli::CommonArgs;
use nomopp_proto::keys;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// nomopp simulator: plays robots and obstacles over zenoh, follows plans, measures the outcome.
#[derive(Debug, Parser)]
#[command(name = "sim-client", version)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The sub-commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scenario against a planner service and report.
    Run(RunArgs),
    /// Print a built-in scenario (complex-maze, warehouse-pickup, fleet) as a scenario file.
    Show {
        /// The built-in's name.
        name: String,
    },
}

/// Flags of `sim-client run`.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// A built-in scenario (complex-maze, warehouse-pickup, fleet) or a scenario file (.json).
    #[arg(long)]
    pub scenario: String,
    /// zenoh flags.
    #[command(flatten)]
    pub zenoh: CommonArgs,
    /// Key prefix of every key.
    #[arg(long, env = "NOMOPP_PREFIX", default_value = keys::DEFAULT_PREFIX)]
    pub prefix: String,
    /// Number of runs (seeded: run i uses seed + i for start jitter and obstacle timing).
    #[arg(long, default_value_t = 1)]
    pub runs: u32,
    /// Seed of run 0.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the Simulator report (JSON) here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Draw the first run here (.svg, or .png).
    #[arg(long)]
    pub render: Option<PathBuf>,
    /// Pace simulated time at wall-clock speed (same as --speedup 1).
    #[arg(long)]
    pub realtime: bool,
    /// Simulated seconds per wall second (0: as fast as possible).
    #[arg(long, default_value_t = SimOptions::default().speedup)]
    pub speedup: f64,
    /// Start the planner service in this process on a loopback port and use it.
    #[arg(long)]
    pub embedded_planner: bool,
    /// Seconds to wait for a planner (liveliness token) and for each plan.
    #[arg(long, default_value_t = 60.0)]
    pub planner_wait_s: f64,
    /// Planning time limit sent with each request, seconds.
    #[arg(long, default_value_t = SimOptions::default().plan_time_limit_s)]
    pub plan_time_limit_s: f64,
    /// Added to each robot's radius in plan requests, metres (ground truth uses the true radius).
    #[arg(long, default_value_t = SimOptions::default().plan_margin_m)]
    pub plan_margin_m: f64,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

/// Runs `sim-client run`; returns whether every run succeeded.
///
/// # Errors
/// Anything that stops the simulator from running (bad scenario, zenoh, no planner).
pub async fn run(args: RunArgs) -> anyhow::Result<bool> {
    let scenario = Arc::new(Scenario::load(&args.scenario)?);
    let mut zargs = args.zenoh.clone();
    let embedded = if args.embedded_planner {
        let settings = planner_service::service::Settings {
            prefix: args.prefix.clone(),
            instance: format!("embedded-{}", std::process::id()),
            ..Default::default()
        };
        let p = EmbeddedPlanner::start(settings).await.map_err(anyhow::Error::msg)?;
        zargs.connect.push(p.endpoint.clone());
        zargs.no_multicast_scouting = true;
        if zargs.mode.is_none() {
            zargs.mode = Some("peer".into());
        }
        Some(p)
    } else {
        None
    };
    let config = zargs.to_config()?;
    let session = zenoh::open(config).await.map_err(|e| anyhow::anyhow!("zenoh open: {e}"))?;
    let patience = Duration::try_from_secs_f64(args.planner_wait_s).map_err(|_| anyhow::anyhow!("--planner-wait-s must be a non-negative number"))?;
    let cfg = RunConfig {
        runs: args.runs.max(1),
        seed: args.seed,
        sim: SimOptions {
            prefix: args.prefix.clone(),
            speedup: if args.realtime { 1.0 } else { args.speedup },
            planner_patience: patience,
            plan_time_limit_s: args.plan_time_limit_s,
            plan_margin_m: args.plan_margin_m,
            ..SimOptions::default()
        },
        progress: !args.no_progress,
    };
    let result = run_scenario(session.clone(), scenario.clone(), &cfg).await;
    let _ = session.close().await;
    if let Some(p) = embedded {
        p.stop().await;
    }
    let (report, trace) = result?;
    print!("{}", report.table());
    for r in report.per_run.iter().filter(|r| !r.success).take(10) {
        println!("run {} (seed {}) failed: {}", r.run, r.seed, r.failure.as_deref().unwrap_or("?"));
    }
    if let Some(path) = &args.report {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
        }
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        println!("report written to {}", path.display());
    }
    if let Some(path) = &args.render {
        let title = format!("{} (run 0, seed {})", scenario.name, args.seed);
        render::write(path, &scenario.grid, &trace, &title)?;
        println!("picture written to {}", path.display());
    }
    Ok(report.success_rate >= 1.0)
}
