//! The `planner-service` binary: flag parsing and glue. `serve` runs the zenoh service,
//! `plan` plans from files, `router` runs a plain zenoh router, `health` probes a
//! deployment, `status` prints the planners' status and `view` serves the live web view
//! (see `planner-service --help`).
use clap::{Parser, Subcommand};
use planner_service::{health, plan, router, serve, status};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "planner-service", version, about = "nomopp path-planning service (Hybrid-A* with NO-MOPP local replanning) on Eclipse Zenoh")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Join a zenoh network and answer plan queries, watching every tracked plan.
    Serve(serve::ServeArgs),
    /// Plan from files and print one PlanResponse (or Error) JSON per line. Exit 0 when
    /// every query got a path, 1 when any query failed (its Error line is printed and the
    /// later queries still run), 2 when the flags, the map or the query file are unusable.
    Plan(plan::PlanArgs),
    /// Run a zenoh router (no storages, no plugins) until Ctrl-C or SIGTERM.
    Router(router::RouterArgs),
    /// Probe a deployment: exit 0 if a planner's liveliness token is seen (or, with
    /// --session-only, if a session opens), 1 if not, 2 on bad flags; prints one JSON line.
    Health(health::HealthArgs),
    /// Print the status of the planner services under a prefix: maps, robots (session,
    /// plan, driving / waiting / stopped), obstacles, refusals by reason, plan queue,
    /// Replan latency, uptime. Exit 0 when a planner answered, 1 when none did.
    Status(status::StatusArgs),
    /// Serve a live web view of everything under a prefix (maps, robots, plans, Replans,
    /// obstacles, planners) on --http (default 127.0.0.1:8090) until Ctrl-C or SIGTERM.
    View(nomopp_view::ViewArgs),
}

/// Why a command ended badly, and the exit code it gets: 2 for flags or inputs that cannot be
/// used, 1 for a failure while running.
enum Failure {
    Usage(String),
    Run(String),
}

impl Failure {
    fn exit(self, command: &str) -> ExitCode {
        let (code, message) = match self {
            Failure::Usage(m) => (2, m),
            Failure::Run(m) => (1, m),
        };
        eprintln!("planner-service {command}: {message}");
        ExitCode::from(code)
    }
}

fn init_logging(default: &str) {
    // Logging from RUST_LOG, else `default`; colours only on a terminal (not in container logs).
    use std::io::IsTerminal;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_ansi(std::io::stderr().is_terminal()).init();
}

/// Flushes the plan output, a closed pipe reported as [`plan::OUTPUT_CLOSED`].
fn flush(out: &mut impl std::io::Write) -> Result<(), String> {
    out.flush().map_err(|e| {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            plan::OUTPUT_CLOSED.to_string()
        } else {
            format!("cannot write the output: {e}")
        }
    })
}

/// Prints to standard output; a reader that closed the pipe is not an error (`println!`
/// would panic), other failures are reported on standard error.
fn say(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            eprintln!("planner-service: cannot write the output: {e}");
        }
    }
}

fn runtime() -> Result<tokio::runtime::Runtime, Failure> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| Failure::Run(format!("cannot start the async runtime: {e}")))
}

fn run(command: Command) -> Result<ExitCode, Failure> {
    match command {
        Command::Plan(args) => {
            let stdout = std::io::stdout();
            let mut out = std::io::BufWriter::new(stdout.lock());
            let summary = match plan::run(&args, &mut out).and_then(|s| flush(&mut out).map(|()| s)) {
                Ok(s) => s,
                // The reader went away (`| head`): it wanted no more.
                Err(e) if e == plan::OUTPUT_CLOSED => return Ok(ExitCode::SUCCESS),
                Err(e) => return Err(Failure::Usage(e)),
            };
            if summary.failed > 0 {
                return Err(Failure::Run(format!("{} of {} queries failed", summary.failed, summary.queries)));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Router(args) => {
            init_logging("info,zenoh=warn");
            let config = args.to_config().map_err(Failure::Usage)?;
            let shutdown = nomopp_service::shutdown::signal();
            runtime()?.block_on(nomopp_service::router::run(config, shutdown)).map_err(|e| Failure::Run(e.to_string()))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Health(args) => {
            init_logging("error");
            let probe = args.probe().map_err(Failure::Usage)?;
            let report = runtime()?.block_on(probe.run());
            say(&format!("{}\n", serde_json::to_string(&report).unwrap_or_else(|_| "{}".to_string())));
            Ok(if report.ok { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Command::Status(args) => {
            init_logging("error");
            let (config, key, timeout) = args.query().map_err(Failure::Usage)?;
            let (found, bad) = runtime()?.block_on(status::fetch(config, &key, timeout)).map_err(Failure::Run)?;
            for b in &bad {
                eprintln!("planner-service status: an unreadable reply: {b}");
            }
            for s in &found {
                if args.json {
                    say(&format!("{}\n", serde_json::to_string(s).unwrap_or_else(|_| "{}".to_string())));
                } else {
                    say(&status::render(s));
                }
            }
            if found.is_empty() {
                return Err(Failure::Run(format!("no planner answered on {key} within {timeout:?}")));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::View(args) => {
            init_logging("info,zenoh=warn");
            let (config, settings) = args.resolve().map_err(Failure::Usage)?;
            let shutdown = nomopp_service::shutdown::signal();
            runtime()?.block_on(nomopp_view::run(config, settings, shutdown)).map_err(|e| Failure::Run(e.to_string()))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Serve(args) => {
            // Logging from RUST_LOG (default: info for nomopp, warn for zenoh).
            init_logging("info,zenoh=warn");
            // Before the runtime starts its threads (see nomopp_service::memory).
            if nomopp_service::memory::limit_arenas(args.malloc_arenas) {
                tracing::info!(arenas = args.malloc_arenas, "malloc arenas limited");
            }
            let config = args.zenoh.to_config().map_err(|e| Failure::Usage(e.to_string()))?;
            let settings = args.settings().map_err(Failure::Usage)?;
            let front = args.ros2_front(&settings).map_err(Failure::Usage)?;
            let front_config = match front {
                Some(_) => Some(args.ros2_zenoh_config().map_err(Failure::Usage)?),
                None => None,
            };
            let deadline = serve::exit_deadline(settings.shutdown_grace);
            let shutdown = async move {
                nomopp_service::shutdown::signal().await;
                serve::exit_watchdog(deadline);
            };
            let rt = runtime()?;
            let result = rt.block_on(async move {
                match (front, front_config) {
                    (Some(front), Some(front_config)) => serve::run_with_ros2(config, settings, front_config, front, shutdown).await,
                    _ => nomopp_service::run(config, settings, shutdown).await.map_err(|e| e.to_string()),
                }
            });
            // A planning thread abandoned at shutdown must not hold the process: dropping
            // the runtime would wait for it, this waits 1 s and leaves it to the exit.
            rt.shutdown_timeout(std::time::Duration::from_secs(1));
            result.map_err(Failure::Run)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let name = match &cli.command {
        Command::Serve(_) => "serve",
        Command::Plan(_) => "plan",
        Command::Router(_) => "router",
        Command::Health(_) => "health",
        Command::Status(_) => "status",
        Command::View(_) => "view",
    };
    run(cli.command).unwrap_or_else(|f| f.exit(name))
}
