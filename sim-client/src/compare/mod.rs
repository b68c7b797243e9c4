//! `sim-client compare`: the paper's comparison of NO-MOPP with RRT and RRT\* (Tables III-IV,
//! Figs. 7-10), seeded and rerunnable.
//!
//! For each scenario (by default the two case studies, `complex-maze` and
//! `warehouse-pickup`) it plays `iterations` runs of each method, iteration `i` with seed
//! `seed + i`:
//! - **NO-MOPP**: the simulator against a planner service started in this process (as
//!   `--embedded-planner`): Hybrid-A\* global plan, then the service's local replanning while
//!   the robot drives among the scenario's static and moving obstacles. Path length is what
//!   the robot drove (the paper's "after local replanning"), execution time is the paper's
//!   Eq. (2), `T_global + T_local`: the first plan's `planning_time_s` plus the run's
//!   replanning time.
//! - **RRT, RRT\***: by [`BaselineProtocol`]. `global` (default): the planner alone, from the
//!   same (jittered) start as NO-MOPP's iteration `i` to the same goal on the same map, with
//!   sampler seed `seed + i`; length is the plan's, execution time its planning time (the
//!   paper describes no local level for its baselines, see docs/benchmarks.md). `simulated`:
//!   the same simulator runs as NO-MOPP with the robot's planner set to `rrt` / `rrt_star`.
//!
//! Every (scenario, method) group of simulator runs gets a fresh embedded planner service
//! and zenoh session, so no state (robot stamps, holds, tracked plans) leaks between groups.
//!
//! # Layout
//! - this file: the configuration, one [`Iteration`] per run, and [`run`].
//! - [`baseline`]: one global-plan baseline attempt, timed and independently checked.
//! - [`summary`]: statistics per method, the paper's figures, margins and the printed table.
//! - [`output`]: the JSON and CSV files.
//! - [`plot`]: the per-iteration charts (SVG) of Figs. 7-10.
pub mod baseline;
pub mod output;
pub mod plot;
pub mod summary;

#[cfg(feature = "embedded")]
use crate::embedded::EmbeddedPlanner;
use crate::report::RunReport;
use crate::{Scenario, Sim, SimError, SimOptions};
use nomopp_proto::msg::{PlannerKind, Pose};
use serde::Serialize;
use std::sync::Arc;

pub use summary::{Comparison, ScenarioComparison};

/// The three methods of Tables III-IV.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Hybrid-A\* global plan plus local replanning, in the simulator.
    NoMopp,
    /// RRT with Dubins steering.
    Rrt,
    /// RRT\* with Dubins steering.
    RrtStar,
}

impl Method {
    /// All three, in the paper's table order.
    pub const ALL: [Method; 3] = [Method::Rrt, Method::RrtStar, Method::NoMopp];

    /// The id used in files (`no_mopp`, `rrt`, `rrt_star`).
    pub fn id(self) -> &'static str {
        match self {
            Method::NoMopp => "no_mopp",
            Method::Rrt => "rrt",
            Method::RrtStar => "rrt_star",
        }
    }

    /// The name in the paper's tables.
    pub fn label(self) -> &'static str {
        match self {
            Method::NoMopp => "NO-MOPP",
            Method::Rrt => "RRT",
            Method::RrtStar => "RRT*",
        }
    }

    /// The planner a robot asks for under this method.
    pub fn planner(self) -> PlannerKind {
        match self {
            Method::NoMopp => PlannerKind::HybridAstar,
            Method::Rrt => PlannerKind::Rrt,
            Method::RrtStar => PlannerKind::RrtStar,
        }
    }
}

/// What the baselines run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum BaselineProtocol {
    /// The planner alone, start to goal on the static map (what the paper reports).
    Global,
    /// The simulator with the robot's planner set to the baseline (local replanning by the
    /// service, which is NO-MOPP's second level).
    Simulated,
}

impl BaselineProtocol {
    /// The wire-style name.
    pub fn id(self) -> &'static str {
        match self {
            BaselineProtocol::Global => "global",
            BaselineProtocol::Simulated => "simulated",
        }
    }
}

/// How to run the comparison.
#[derive(Debug, Clone)]
pub struct CompareConfig {
    /// Iterations per method and scenario.
    pub iterations: u32,
    /// Seed of iteration 0; iteration i uses `seed + i`.
    pub seed: u64,
    /// The simulator's options (prefix, pacing, plan limits and margin).
    pub sim: SimOptions,
    /// What the baselines run.
    pub baselines: BaselineProtocol,
    /// Time limit of each global-plan baseline attempt, seconds.
    pub baseline_time_limit_s: f64,
    /// RRT\*'s sample cap in global-plan attempts; `None`: none (the time limit stops it).
    pub rrt_star_max_samples: Option<u64>,
    /// Show a progress bar (stderr).
    pub progress: bool,
}

/// One run of one method.
#[derive(Debug, Clone, Serialize)]
pub struct Iteration {
    /// Scenario name.
    pub scenario: String,
    /// Method.
    pub method: Method,
    /// Iteration number, from 0.
    pub iteration: u32,
    /// Its seed (start jitter and obstacle timing; the sampler's seed for global baselines).
    pub seed: u64,
    /// The start pose used.
    pub start: Pose,
    /// Straight line from the start to the goal, metres.
    pub direct_distance_m: f64,
    /// A path to the goal exists: the robot reached it, or the planner returned one.
    pub reached_goal: bool,
    /// Reached with no collision (simulated) / a path that passes the independent path
    /// check (global baselines).
    pub success: bool,
    /// Path length, metres: driven (simulated) or planned (global baselines); 0 when none.
    pub path_length_m: f64,
    /// Length of the first (global) plan, metres.
    pub global_path_length_m: f64,
    /// Eq. (2): global planning time plus replanning time, seconds.
    pub execution_time_s: f64,
    /// The first plan's planning time, seconds.
    pub global_planning_time_s: f64,
    /// Replanning time over the run, seconds (0 for global baselines).
    pub replanning_time_s: f64,
    /// Simulated driving time to the goal, seconds (simulated runs that reached it).
    pub drive_time_s: Option<f64>,
    /// Ground-truth contacts (simulated runs).
    pub collisions: u32,
    /// Replans applied (simulated runs).
    pub replans: f64,
    /// Waits applied (simulated runs).
    pub waits: f64,
    /// Why it failed, if it did.
    pub failure: Option<String>,
}

impl Iteration {
    /// The record of a simulated run (one robot).
    pub fn from_run(scenario: &str, method: Method, start: Pose, r: &RunReport) -> Iteration {
        let reached = r.robot_outcomes.first().is_some_and(|o| o.reached_goal);
        Iteration {
            scenario: scenario.to_string(),
            method,
            iteration: r.run,
            seed: r.seed,
            start,
            direct_distance_m: r.direct_distance,
            reached_goal: reached,
            success: r.success,
            path_length_m: if reached { r.travelled_length } else { 0.0 },
            global_path_length_m: r.global_path_length,
            execution_time_s: r.global_planning_time_s + r.replanning_time_s,
            global_planning_time_s: r.global_planning_time_s,
            replanning_time_s: r.replanning_time_s,
            drive_time_s: reached.then_some(r.execution_time_s),
            collisions: r.collisions,
            replans: r.replans,
            waits: r.waits,
            failure: r.failure.clone(),
        }
    }
}

/// Why the comparison could not run.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// The comparison is of one robot's paths.
    #[error("scenario {scenario}: the comparison needs exactly one robot, it has {robots}")]
    NotOneRobot {
        /// Scenario name.
        scenario: String,
        /// How many it has.
        robots: usize,
    },
    /// The embedded planner service did not start.
    #[error("embedded planner: {0}")]
    Planner(String),
    /// zenoh refused the session.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The simulator could not run.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A baseline attempt could not be run (its task died).
    #[error("baseline {method} on {scenario}: {message}")]
    Baseline {
        /// Scenario name.
        scenario: String,
        /// Method id.
        method: &'static str,
        /// What happened.
        message: String,
    },
}

fn progress_bar(total: u64, show: bool) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(total);
    if let Ok(style) = indicatif::ProgressStyle::with_template("compare [{bar:30}] {pos}/{len} runs, {elapsed} ({eta} left) {msg}") {
        b.set_style(style.progress_chars("=> "));
    }
    b
}

/// `scenario` with every robot's planner set to `method`'s.
#[cfg_attr(not(feature = "embedded"), allow(dead_code))]
fn with_planner(scenario: &Scenario, method: Method) -> Scenario {
    let mut s = scenario.clone();
    for r in &mut s.spec.robots {
        r.planner = method.planner();
    }
    s
}

/// Plays `cfg.iterations` simulator runs of `scenario` under `method`, against a fresh
/// embedded planner service; returns each run with its start pose.
#[cfg(feature = "embedded")]
async fn simulate(
    scenario: &Scenario,
    method: Method,
    cfg: &CompareConfig,
    bar: &indicatif::ProgressBar,
) -> Result<Vec<Iteration>, CompareError> {
    let scenario = Arc::new(with_planner(scenario, method));
    let settings = nomopp_service::Settings {
        prefix: cfg.sim.prefix.clone(),
        instance: format!("compare-{}-{}", std::process::id(), method.id()),
        ..Default::default()
    };
    let planner = EmbeddedPlanner::start(settings).await.map_err(CompareError::Planner)?;
    let result = simulate_on(&planner.endpoint, scenario, method, cfg, bar).await;
    planner.stop().await;
    result
}

/// Simulator runs need the planner service in this process, which a build without the
/// `embedded` feature does not have: a clear error.
#[cfg(not(feature = "embedded"))]
async fn simulate(
    _scenario: &Scenario,
    _method: Method,
    _cfg: &CompareConfig,
    _bar: &indicatif::ProgressBar,
) -> Result<Vec<Iteration>, CompareError> {
    Err(CompareError::Planner("simulator runs need the planner service built in, and this sim-client was built without the `embedded` feature".into()))
}

#[cfg_attr(not(feature = "embedded"), allow(dead_code))]
async fn simulate_on(
    endpoint: &str,
    scenario: Arc<Scenario>,
    method: Method,
    cfg: &CompareConfig,
    bar: &indicatif::ProgressBar,
) -> Result<Vec<Iteration>, CompareError> {
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", r#""peer""#.to_string()),
        ("scouting/multicast/enabled", "false".to_string()),
        ("connect/endpoints", format!(r#"["{endpoint}"]"#)),
    ] {
        c.insert_json5(k, &v).map_err(|e| CompareError::Zenoh(format!("config {k}: {e}")))?;
    }
    let session = zenoh::open(c).await.map_err(|e| CompareError::Zenoh(e.to_string()))?;
    let out = async {
        let mut sim = Sim::new(session.clone(), scenario.clone(), cfg.sim.clone()).await?;
        sim.wait_for_planner().await?;
        let nominal: Pose = scenario.spec.robots[0].start.into();
        let mut runs = Vec::with_capacity(cfg.iterations as usize);
        let mut ok = 0;
        for i in 0..cfg.iterations {
            bar.set_message(format!("{} {} {}/{} ({ok} ok)", scenario.name, method.label(), i + 1, cfg.iterations));
            let (rep, trace) = sim.run(i, cfg.seed.wrapping_add(i as u64)).await;
            let start = trace.robots.first().and_then(|r| r.start).unwrap_or(nominal);
            let it = Iteration::from_run(&scenario.name, method, start, &rep);
            ok += it.success as u32;
            runs.push(it);
            bar.inc(1);
        }
        Ok::<_, CompareError>(runs)
    }
    .await;
    let _ = session.close().await;
    out
}

/// Runs the comparison on each scenario and summarises it.
///
/// # Errors
/// [`CompareError`] when a scenario has other than one robot, or the planner service, zenoh
/// or the simulator cannot run. Failed runs are not errors: they are counted.
pub async fn run(scenarios: &[Arc<Scenario>], cfg: &CompareConfig) -> Result<Comparison, CompareError> {
    for s in scenarios {
        if s.spec.robots.len() != 1 {
            return Err(CompareError::NotOneRobot { scenario: s.name.clone(), robots: s.spec.robots.len() });
        }
    }
    let bar = progress_bar(scenarios.len() as u64 * cfg.iterations as u64 * 3, cfg.progress);
    let mut out = Vec::with_capacity(scenarios.len());
    for s in scenarios {
        let mut iterations = simulate(s, Method::NoMopp, cfg, &bar).await?;
        match cfg.baselines {
            BaselineProtocol::Simulated => {
                for m in [Method::Rrt, Method::RrtStar] {
                    iterations.extend(simulate(s, m, cfg, &bar).await?);
                }
            }
            BaselineProtocol::Global => {
                let starts: Vec<(u32, u64, Pose)> = iterations.iter().map(|it| (it.iteration, it.seed, it.start)).collect();
                let env = nomopp_planning::Env::new(s.grid.clone(), false);
                let spec = &s.spec.robots[0];
                let robot = nomopp_planning::RobotModel {
                    radius_m: spec.robot.radius_m() + cfg.sim.plan_margin_m.max(0.0),
                    min_turning_radius_m: spec.robot.min_turning_radius_m(),
                };
                for m in [Method::Rrt, Method::RrtStar] {
                    for (i, seed, start) in &starts {
                        bar.set_message(format!("{} {} {}/{}", s.name, m.label(), i + 1, cfg.iterations));
                        let job = baseline::Job {
                            scenario: s.name.clone(),
                            env: env.clone(),
                            method: m,
                            iteration: *i,
                            seed: *seed,
                            start: *start,
                            goal: spec.goal.into(),
                            robot,
                            time_limit_s: cfg.baseline_time_limit_s,
                            rrt_star_max_samples: cfg.rrt_star_max_samples,
                        };
                        let it = tokio::task::spawn_blocking(move || baseline::attempt(&job)).await.map_err(|e| {
                            CompareError::Baseline { scenario: s.name.clone(), method: m.id(), message: e.to_string() }
                        })?;
                        iterations.push(it);
                        bar.inc(1);
                    }
                }
            }
        }
        out.push(ScenarioComparison::new(&s.name, iterations));
    }
    bar.finish_and_clear();
    Ok(Comparison::new(cfg, out))
}
