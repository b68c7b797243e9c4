//! The `planner-service` binary: flag parsing and glue. `serve` runs the zenoh service,
//! `plan` plans from files (see `planner-service --help`).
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
        Command::Serve(args) => {
            // Logging from RUST_LOG (default: info for nomopp, warn for zenoh).
            let filter = tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn"));
            tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();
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
            let runtime = match tokio::runtime::Builder::new_multi_thread().enable_all().build() {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("planner-service serve: cannot start the async runtime: {e}");
                    return ExitCode::from(1);
                }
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
