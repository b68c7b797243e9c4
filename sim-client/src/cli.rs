//! The `sim-client` command line: `run` (the contract's `sim-client run`), `compare` (the
//! paper's comparison with RRT and RRT\*, see [`crate::compare`]) and `show` (print a
//! built-in scenario in the file format, to start a scenario file from).
use crate::compare::{BaselineProtocol, CompareConfig};
#[cfg(feature = "embedded")]
use crate::embedded::EmbeddedPlanner;
use crate::{render, run_scenario, RunConfig, Scenario, SimOptions};
use clap::{Args, Parser, Subcommand};
use nomopp_net::cli::CommonArgs;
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
    /// Run a scenario against a planner service and report. Exit 0 when every run
    /// succeeded, 1 when one failed, 130 on Ctrl-C (the report and picture of what ran are
    /// written first, the report marked "interrupted": true).
    Run(RunArgs),
    /// The paper's comparison (Tables III-IV, Figs. 7-10): NO-MOPP against RRT and RRT*.
    Compare(CompareArgs),
    /// Print a built-in scenario (complex-maze, warehouse-pickup, fleet, fleet-swap, fleet-large) as a scenario file.
    Show {
        /// The built-in's name.
        name: String,
    },
}

/// Flags of `sim-client run`.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// A built-in scenario (complex-maze, warehouse-pickup, fleet, fleet-swap, fleet-large) or a scenario file (.json).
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
    /// Draw the first run here (.svg or .png; any other name is refused before the run).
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
    /// With --embedded-planner: predict obstacles on straight lines only (the service's
    /// --linear-prediction), for comparing against the patrol-aware prediction.
    #[arg(long, requires = "embedded_planner")]
    pub linear_prediction: bool,
    /// With --embedded-planner: how the service keeps robots apart (`schedule` or
    /// `reactive`, the service's --coordination).
    #[arg(long, requires = "embedded_planner", default_value = "reactive")]
    pub coordination: nomopp_planning::replan::Coordination,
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
    /// Serve the live web view of this run on ADDR (e.g. 127.0.0.1:8090) from this process,
    /// on the simulator's own zenoh session (docs/view.md).
    #[arg(long, value_name = "ADDR")]
    pub view: Option<std::net::SocketAddr>,
}

/// Flags of `sim-client compare`.
#[derive(Debug, Clone, Args)]
pub struct CompareArgs {
    /// Scenarios (built-in names or one-robot scenario files); repeatable. Default: the two case studies.
    #[arg(long = "scenario")]
    pub scenarios: Vec<String>,
    /// Iterations per method and scenario.
    #[arg(long, default_value_t = 100)]
    pub iterations: u32,
    /// Seed of iteration 0 (iteration i uses seed + i: start jitter, obstacle timing, RRT sampler).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// What the baselines run: the planner alone (global, as the paper reports) or the simulator.
    #[arg(long, value_enum, default_value_t = BaselineProtocol::Global)]
    pub baselines: BaselineProtocol,
    /// Time limit of each global-plan baseline attempt, seconds (the service's ceiling).
    #[arg(long, default_value_t = 5.0)]
    pub baseline_time_limit_s: f64,
    /// RRT*'s sample cap in global-plan attempts (the service's default is 4000); without
    /// it RRT* improves until --baseline-time-limit-s.
    #[arg(long)]
    pub rrt_star_max_samples: Option<u64>,
    /// Folder for compare.json, iterations.csv, summary.csv and the charts.
    #[arg(long, default_value = "out/compare")]
    pub out: PathBuf,
    /// Key prefix of every key.
    #[arg(long, env = "NOMOPP_PREFIX", default_value = keys::DEFAULT_PREFIX)]
    pub prefix: String,
    /// Simulated seconds per wall second (docs/simulator.md: 5 keeps late Replans from
    /// causing wall contacts; 0: as fast as possible).
    #[arg(long, default_value_t = 5.0)]
    pub speedup: f64,
    /// Planning time limit sent with each of the simulator's requests, seconds.
    #[arg(long, default_value_t = SimOptions::default().plan_time_limit_s)]
    pub plan_time_limit_s: f64,
    /// Added to the robot's radius in plan requests and global baselines, metres.
    #[arg(long, default_value_t = SimOptions::default().plan_margin_m)]
    pub plan_margin_m: f64,
    /// Seconds to wait for the embedded planner and for each plan.
    #[arg(long, default_value_t = 60.0)]
    pub planner_wait_s: f64,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

/// Runs `sim-client compare`: prints the tables and writes the files.
///
/// # Errors
/// Bad flags or scenarios, and anything that stops the comparison from running.
pub async fn compare(args: CompareArgs) -> anyhow::Result<()> {
    let names = if args.scenarios.is_empty() {
        vec!["complex-maze".to_string(), "warehouse-pickup".to_string()]
    } else {
        args.scenarios.clone()
    };
    let scenarios = names.iter().map(|n| Scenario::load(n).map(Arc::new)).collect::<Result<Vec<_>, _>>()?;
    if args.iterations == 0 {
        anyhow::bail!("--iterations must be at least 1");
    }
    if !(args.baseline_time_limit_s.is_finite() && args.baseline_time_limit_s > 0.0) {
        anyhow::bail!("--baseline-time-limit-s must be a positive number");
    }
    let patience = Duration::try_from_secs_f64(args.planner_wait_s).map_err(|_| anyhow::anyhow!("--planner-wait-s must be a non-negative number"))?;
    let cfg = CompareConfig {
        iterations: args.iterations,
        seed: args.seed,
        sim: SimOptions {
            prefix: args.prefix.clone(),
            speedup: args.speedup,
            planner_patience: patience,
            plan_time_limit_s: args.plan_time_limit_s,
            plan_margin_m: args.plan_margin_m,
            ..SimOptions::default()
        },
        baselines: args.baselines,
        baseline_time_limit_s: args.baseline_time_limit_s,
        rrt_star_max_samples: args.rrt_star_max_samples,
        progress: !args.no_progress,
    };
    let result = crate::compare::run(&scenarios, &cfg).await?;
    let mut out = Out::default();
    out.say(&result.table());
    for path in crate::compare::output::write_all(&args.out, &result)? {
        out.say(&format!("written: {}\n", path.display()));
    }
    Ok(())
}

/// How `sim-client run` ended (its exit code: 0, 1, 130).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunOutcome {
    /// Every run succeeded.
    Passed,
    /// Some run failed.
    Failed,
    /// Ctrl-C cut the runs short; the report and picture hold what ran.
    Interrupted,
}

impl RunOutcome {
    /// The process exit code: 0, 1, or 130 (128 + SIGINT, as a shell reports Ctrl-C).
    pub fn exit_code(self) -> u8 {
        match self {
            RunOutcome::Passed => 0,
            RunOutcome::Failed => 1,
            RunOutcome::Interrupted => 130,
        }
    }
}

/// Standard output for the command's lines: once the reader has closed the pipe, further
/// lines are dropped and the command goes on (its files are still written).
#[derive(Debug, Default)]
struct Out {
    closed: bool,
}

impl Out {
    fn say(&mut self, text: &str) {
        if self.closed {
            return;
        }
        match crate::stdout::print(text) {
            Ok(()) => {}
            Err(crate::stdout::Closed::Pipe) => self.closed = true,
            Err(e) => {
                eprintln!("sim-client: {e}");
                self.closed = true;
            }
        }
    }
}

/// Sets `interrupt` on the first Ctrl-C; a second Ctrl-C ends the process at once (130).
fn interrupt_on_ctrl_c(interrupt: crate::interrupt::Interrupt) {
    tokio::spawn(async move {
        if tokio::signal::ctrl_c().await.is_err() {
            return;
        }
        eprintln!("sim-client: interrupted: finishing the report of what ran (Ctrl-C again to quit at once)");
        interrupt.trigger();
        if tokio::signal::ctrl_c().await.is_ok() {
            std::process::exit(130);
        }
    });
}

/// `--embedded-planner`: starts the planner service in this process and points the
/// simulator's zenoh flags at it (peer mode, multicast scouting off).
#[cfg(feature = "embedded")]
async fn start_embedded(args: &RunArgs, zargs: &mut CommonArgs) -> anyhow::Result<EmbeddedPlanner> {
    let settings = nomopp_service::Settings {
        prefix: args.prefix.clone(),
        instance: format!("embedded-{}", std::process::id()),
        replan: nomopp_planning::replan::ReplanParams {
            predict_patrols: !args.linear_prediction,
            coordination: args.coordination,
            ..Default::default()
        },
        ..Default::default()
    };
    let p = EmbeddedPlanner::start(settings).await.map_err(anyhow::Error::msg)?;
    zargs.connect.push(p.endpoint.clone());
    zargs.no_multicast_scouting = true;
    if zargs.mode.is_none() {
        zargs.mode = Some("peer".into());
    }
    Ok(p)
}

/// The in-process planner service of `--embedded-planner`, which a build without the
/// `embedded` feature does not have: no value of this type exists.
#[cfg(not(feature = "embedded"))]
enum EmbeddedPlanner {}

#[cfg(not(feature = "embedded"))]
impl EmbeddedPlanner {
    async fn stop(self) {
        match self {}
    }
}

/// `--embedded-planner` in a build without the `embedded` feature: a clear error.
#[cfg(not(feature = "embedded"))]
async fn start_embedded(_args: &RunArgs, _zargs: &mut CommonArgs) -> anyhow::Result<EmbeddedPlanner> {
    anyhow::bail!(
        "--embedded-planner needs the planner service built in, and this sim-client was built without the `embedded` feature: \
         rebuild with default features, or start `planner-service serve` and connect to it with -e"
    )
}

/// Runs `sim-client run`: whether every run succeeded, or Ctrl-C cut them short (the
/// report and the picture are written for what ran, the report marked `interrupted`).
///
/// # Errors
/// Anything that stops the simulator from running (bad scenario, zenoh, no planner).
pub async fn run(args: RunArgs) -> anyhow::Result<RunOutcome> {
    if let Some(path) = &args.render {
        render::check_path(path)?;
    }
    let scenario = Arc::new(Scenario::load(&args.scenario)?);
    let interrupt = crate::interrupt::Interrupt::default();
    interrupt_on_ctrl_c(interrupt.clone());
    let mut zargs = args.zenoh.clone();
    let embedded = if args.embedded_planner { Some(start_embedded(&args, &mut zargs).await?) } else { None };
    let config = zargs.to_config()?;
    let session = zenoh::open(config).await.map_err(|e| anyhow::anyhow!("zenoh open: {e}"))?;
    let view = match args.view {
        Some(http) => {
            let settings = nomopp_view::ViewSettings { prefix: args.prefix.clone(), http, ..Default::default() };
            let v = nomopp_view::View::start(&session, settings).await.map_err(|e| anyhow::anyhow!("view: {e}"))?;
            eprintln!("live view: {}", v.url());
            Some(v)
        }
        None => None,
    };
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
            interrupt: interrupt.clone(),
            ..SimOptions::default()
        },
        progress: !args.no_progress,
    };
    let result = run_scenario(session.clone(), scenario.clone(), &cfg).await;
    if let Some(v) = view {
        v.stop().await;
    }
    let _ = session.close().await;
    if let Some(p) = embedded {
        p.stop().await;
    }
    let (report, trace) = result?;
    let mut out = Out::default();
    out.say(&report.table());
    for r in report.per_run.iter().filter(|r| !r.success).take(10) {
        out.say(&format!("run {} (seed {}) failed: {}\n", r.run, r.seed, r.failure.as_deref().unwrap_or("?")));
    }
    if report.interrupted {
        out.say(&format!("interrupted after {} run(s)\n", report.per_run.len()));
    }
    if let Some(path) = &args.report {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
        }
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        out.say(&format!("report written to {}\n", path.display()));
    }
    if let Some(path) = args.render.as_ref().filter(|_| !report.per_run.is_empty()) {
        let title = format!("{} (run 0, seed {}{})", scenario.name, args.seed, if report.interrupted { ", interrupted" } else { "" });
        let outcome = report.per_run.first().map(|r| render::Outcome::of_run(r, &trace));
        render::write(path, &scenario.grid, &trace, &title, outcome.as_ref())?;
        out.say(&format!("picture written to {}\n", path.display()));
    }
    Ok(if report.interrupted {
        RunOutcome::Interrupted
    } else if report.success_rate >= 1.0 {
        RunOutcome::Passed
    } else {
        RunOutcome::Failed
    })
}
