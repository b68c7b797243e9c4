//! `sim-client`: flags in, [`sim_client::cli`] out. `run` exits 0 only when every run
//! succeeded, 1 when one failed, 130 when Ctrl-C cut it short (after writing the report of
//! what ran); `compare` exits 0 when it ran (failed iterations are counted, not fatal). A
//! reader that closes standard output early (`| head`) ends no command with a panic.
use clap::Parser;
use sim_client::cli::{Cli, Command};
use std::process::ExitCode;

#[tokio::main(flavor = "multi_thread")]
async fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn,tiny_skia=error")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Show { name } => match sim_client::builtin::by_name(&name) {
            Some(Ok(s)) => match sim_client::stdout::print(&format!("{}\n", sim_client::builtin::to_json(&s.spec))) {
                // A reader that closed the pipe (`| head`) wanted no more: a clean end.
                Ok(()) | Err(sim_client::stdout::Closed::Pipe) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("sim-client: {e}");
                    ExitCode::from(1)
                }
            },
            Some(Err(e)) => {
                eprintln!("sim-client: {e}");
                ExitCode::from(2)
            }
            None => {
                eprintln!("sim-client: no built-in scenario {name:?} (expected {})", sim_client::builtin::NAMES.join(", "));
                ExitCode::from(2)
            }
        },
        Command::Compare(args) => match sim_client::cli::compare(args).await {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("sim-client: {e:#}");
                ExitCode::from(2)
            }
        },
        Command::Run(args) => match sim_client::cli::run(args).await {
            Ok(outcome) => ExitCode::from(outcome.exit_code()),
            Err(e) => {
                eprintln!("sim-client: {e:#}");
                ExitCode::from(2)
            }
        },
    }
}
