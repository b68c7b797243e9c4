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
        Command::Serve(_args) => {
            eprintln!("planner-service serve: not written yet");
            ExitCode::from(2)
        }
    }
}
