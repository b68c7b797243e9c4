//! sim-client: the nomopp simulator. It plays a world of car-like robots and disc obstacles
//! in simulated time and talks to the planner service only over zenoh, with the contract's
//! keys and messages (docs/protocol.md): it publishes the map, obstacle updates and robot
//! states, asks for plans and applies the Replans the service pushes, checks collisions
//! itself, and reports the figures of the paper's Tables I-II.
//!
//! # Layout
//! - [`scenario`]: the scenario file format (JSON) and its checks.
//! - [`builtin`]: the built-in scenarios `complex-maze`, `warehouse-pickup`, `fleet`.
//! - [`obstacles`]: obstacle motion in simulated time (stationary, line, loop, crossing a
//!   path, random walk).
//! - [`vehicle`]: the kinematic car (bicycle model) and the pure-pursuit plan follower that
//!   applies Replans (follow / wait / stop).
//! - [`truth`]: ground-truth collision checks, independent of the planner's code.
//! - [`net`]: plan queries with retry and backoff, planner liveliness.
//! - [`sim`]: the world loop ([`sim::Sim`]).
//! - [`report`]: the contract's Simulator report and the printed table.
//! - [`render`]: SVG / PNG pictures of a run.
//! - [`compare`]: the paper's comparison with RRT and RRT\* (Tables III-IV, Figs. 7-10).
//! - [`embedded`]: the planner service in the same process (`--embedded-planner`; only with
//!   the `embedded` feature, on by default).
//! - [`interrupt`]: the flag that cuts a simulation short (Ctrl-C).
//! - [`stdout`]: printing that survives a closed pipe.
//! - [`cli`]: the `sim-client` command line.
#![deny(missing_docs)]

pub mod builtin;
pub mod cli;
pub mod compare;
#[cfg(feature = "embedded")]
pub mod embedded;
pub mod guard;
pub mod interrupt;
pub mod net;
pub mod obstacles;
pub mod render;
pub mod report;
pub mod scenario;
pub mod sim;
pub mod stdout;
pub mod truth;
pub mod vehicle;

pub use report::Report;
pub use scenario::Scenario;
pub use sim::{RunTrace, Sim, SimError, SimOptions};

use std::sync::Arc;

/// How to run a scenario.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// Number of runs.
    pub runs: u32,
    /// Seed of run 0; run i uses `seed + i`.
    pub seed: u64,
    /// World-loop options.
    pub sim: SimOptions,
    /// Show a progress bar (stderr).
    pub progress: bool,
}

/// Runs `scenario` `cfg.runs` times on `session`: waits for a planner, plays each run, and
/// returns the report with the first run's trace (for pictures).
///
/// # Errors
/// [`SimError`] when zenoh declarations fail or no planner shows up.
pub async fn run_scenario(session: zenoh::Session, scenario: Arc<Scenario>, cfg: &RunConfig) -> Result<(Report, RunTrace), SimError> {
    let interrupt = cfg.sim.interrupt.clone();
    let robots = scenario.spec.robots.len() as u32;
    let mut sim = Sim::new(session, scenario.clone(), cfg.sim.clone()).await?;
    match sim.wait_for_planner().await {
        Ok(()) => {}
        Err(SimError::Interrupted) => {
            let mut report = Report::new(&scenario.name, robots, cfg.seed, Vec::new());
            report.interrupted = true;
            return Ok((report, RunTrace::default()));
        }
        Err(e) => return Err(e),
    }
    let bar = if cfg.progress {
        let b = indicatif::ProgressBar::new(cfg.runs as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} runs, {elapsed} ({eta} left) {msg}") {
            b.set_style(style.progress_chars("=> "));
        }
        b.set_prefix(scenario.name.clone());
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut per_run = Vec::with_capacity(cfg.runs as usize);
    let mut first = RunTrace::default();
    let mut ok = 0;
    for run in 0..cfg.runs {
        let (rep, trace) = sim.run(run, cfg.seed.wrapping_add(run as u64)).await;
        ok += rep.success as u32;
        if run == 0 {
            first = trace;
        }
        per_run.push(rep);
        bar.set_message(format!("{ok} succeeded"));
        bar.inc(1);
        if interrupt.is_set() {
            break;
        }
    }
    bar.finish_and_clear();
    let mut report = Report::new(&scenario.name, robots, cfg.seed, per_run);
    report.interrupted = interrupt.is_set();
    Ok((report, first))
}
