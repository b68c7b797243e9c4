//! The `planner-service` binary: flag parsing and glue. `serve` runs the zenoh service,
//! `plan` plans from files, `router` runs a plain zenoh router and `health` probes a
//! deployment (see `planner-service --help`).
use clap::{Parser, Subcommand};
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
    Serve(planner_service::service::ServeArgs),
    /// Plan from files and print one PlanResponse (or Error) JSON per line.
    Plan(planner_service::cli::PlanArgs),
    /// Run a zenoh router (no storages, no plugins) until Ctrl-C or SIGTERM.
    Router(planner_service::service::router::RouterArgs),
    /// Probe a deployment: exit 0 if a planner's liveliness token is seen (or, with
    /// --session-only, if a session opens), 1 if not, 2 on bad flags; prints one JSON line.
    Health(planner_service::service::health::HealthArgs),
}

fn init_logging(default: &str) {
    // Logging from RUST_LOG, else `default`; colours only on a terminal (not in container logs).
    use std::io::IsTerminal;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
}

fn runtime(what: &str) -> Result<tokio::runtime::Runtime, ExitCode> {
    tokio::runtime::Builder::new_multi_thread().enable_all().build().map_err(|e| {
        eprintln!("planner-service {what}: cannot start the async runtime: {e}");
        ExitCode::from(1)
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Plan(args) => {
            let stdout = std::io::stdout();
            let mut out = std::io::BufWriter::new(stdout.lock());
            match planner_service::cli::run(&args, &mut out) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("planner-service plan: {e}");
                    ExitCode::from(2)
                }
            }
        }
        Command::Router(args) => {
            init_logging("info,zenoh=warn");
            let config = match args.to_config() {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("planner-service router: {e}");
                    return ExitCode::from(2);
                }
            };
            let runtime = match runtime("router") {
                Ok(r) => r,
                Err(code) => return code,
            };
            let shutdown = planner_service::service::shutdown::signal();
            match runtime.block_on(planner_service::service::router::run(config, shutdown)) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("planner-service router: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Command::Health(args) => {
            init_logging("error");
            let probe = match args.probe() {
                Ok(p) => p,
                Err(e) => {
                    eprintln!("planner-service health: {e}");
                    return ExitCode::from(2);
                }
            };
            let runtime = match runtime("health") {
                Ok(r) => r,
                Err(code) => return code,
            };
            let report = runtime.block_on(probe.run());
            println!("{}", serde_json::to_string(&report).unwrap_or_else(|_| "{}".to_string()));
            if report.ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Command::Serve(args) => {
            // Logging from RUST_LOG (default: info for nomopp, warn for zenoh).
            init_logging("info,zenoh=warn");
            let config = match args.zenoh.to_config() {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("planner-service serve: {e}");
                    return ExitCode::from(2);
                }
            };
            let settings = match args.settings() {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("planner-service serve: {e}");
                    return ExitCode::from(2);
                }
            };
            let runtime = match runtime("serve") {
                Ok(r) => r,
                Err(code) => return code,
            };
            let shutdown = planner_service::service::shutdown::signal();
            match runtime.block_on(planner_service::service::run(config, settings, shutdown)) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("planner-service serve: {e}");
                    ExitCode::from(1)
                }
            }
        }
    }
}
