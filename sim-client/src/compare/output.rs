//! The comparison's files in one folder:
//! - `compare.json`: the whole [`Comparison`] (configuration, per-scenario summaries and
//!   margins, every iteration);
//! - `iterations.csv`: one row per (scenario, method, iteration);
//! - `summary.csv`: one row per (scenario, method), with the paper's figures beside ours;
//! - `<scenario>-length.svg`, `<scenario>-time.svg`: the per-iteration charts
//!   (Figs. 7-10; see [`super::plot`]).
use super::plot;
use super::summary::{Comparison, ScenarioComparison};
use std::path::{Path, PathBuf};

/// Why a file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The file system refused.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// JSON encoding failed.
    #[error("compare.json: {0}")]
    Json(#[from] serde_json::Error),
    /// CSV encoding failed.
    #[error("csv: {0}")]
    Csv(#[from] csv::Error),
}

/// One row of `iterations.csv`: its field names are the columns, so the header cannot drift
/// from the rows.
#[derive(Debug, serde::Serialize)]
struct IterationRow<'a> {
    scenario: &'a str,
    method: &'static str,
    iteration: u32,
    seed: u64,
    start_x: f64,
    start_y: f64,
    start_theta: f64,
    direct_distance_m: f64,
    reached_goal: bool,
    success: bool,
    path_length_m: f64,
    global_path_length_m: f64,
    execution_time_s: f64,
    global_planning_time_s: f64,
    replanning_time_s: f64,
    drive_time_s: Option<f64>,
    collisions: u32,
    replans: f64,
    waits: f64,
    failure: &'a str,
    protocol: String,
}

/// One row of `summary.csv`.
#[derive(Debug, serde::Serialize)]
struct SummaryRow<'a> {
    scenario: &'a str,
    method: &'static str,
    iterations: u32,
    reached: u32,
    successes: u32,
    success_rate: f64,
    path_length_mean_m: f64,
    path_length_std_m: f64,
    execution_time_mean_s: f64,
    execution_time_p50_s: f64,
    execution_time_p95_s: f64,
    paper_path_length_mean_m: Option<f64>,
    paper_execution_time_mean_s: Option<f64>,
}

/// The columns of `iterations.csv`.
pub const ITERATION_COLUMNS: [&str; 21] = [
    "scenario", "method", "iteration", "seed", "start_x", "start_y", "start_theta", "direct_distance_m",
    "reached_goal", "success", "path_length_m", "global_path_length_m", "execution_time_s",
    "global_planning_time_s", "replanning_time_s", "drive_time_s", "collisions", "replans", "waits", "failure",
    "protocol",
];

/// The columns of `summary.csv`.
pub const SUMMARY_COLUMNS: [&str; 13] = [
    "scenario", "method", "iterations", "reached", "successes", "success_rate", "path_length_mean_m",
    "path_length_std_m", "execution_time_mean_s", "execution_time_p50_s", "execution_time_p95_s",
    "paper_path_length_mean_m", "paper_execution_time_mean_s",
];

/// Rows as CSV text with a header from the row type (`csv` quotes what needs quoting).
fn to_csv<T: serde::Serialize>(rows: impl IntoIterator<Item = T>) -> Result<String, OutputError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    let bytes = w.into_inner().map_err(|e| OutputError::Csv(e.into_error().into()))?;
    String::from_utf8(bytes).map_err(|e| OutputError::Csv(csv::Error::from(std::io::Error::new(std::io::ErrorKind::InvalidData, e))))
}

/// `iterations.csv` as text.
///
/// # Errors
/// [`OutputError::Csv`] (a field the writer cannot encode).
pub fn iterations_csv(c: &Comparison) -> Result<String, OutputError> {
    let protocol = c.baselines.to_string();
    to_csv(c.scenarios.iter().flat_map(|sc| &sc.iterations).map(|i| IterationRow {
        scenario: &i.scenario,
        method: i.method.id(),
        iteration: i.iteration,
        seed: i.seed,
        start_x: i.start.x,
        start_y: i.start.y,
        start_theta: i.start.theta,
        direct_distance_m: i.direct_distance_m,
        reached_goal: i.reached_goal,
        success: i.success,
        path_length_m: i.path_length_m,
        global_path_length_m: i.global_path_length_m,
        execution_time_s: i.execution_time_s,
        global_planning_time_s: i.global_planning_time_s,
        replanning_time_s: i.replanning_time_s,
        drive_time_s: i.drive_time_s,
        collisions: i.collisions,
        replans: i.replans,
        waits: i.waits,
        failure: i.failure.as_deref().unwrap_or(""),
        protocol: if i.method == super::Method::NoMopp { "simulated".into() } else { protocol.clone() },
    }))
}

/// `summary.csv` as text.
///
/// # Errors
/// [`OutputError::Csv`].
pub fn summary_csv(c: &Comparison) -> Result<String, OutputError> {
    to_csv(c.scenarios.iter().flat_map(|sc| sc.methods.iter().map(move |m| (sc, m))).map(|(sc, m)| SummaryRow {
        scenario: &sc.scenario,
        method: m.method.id(),
        iterations: m.iterations,
        reached: m.reached,
        successes: m.successes,
        success_rate: m.success_rate,
        path_length_mean_m: m.path_length_mean_m,
        path_length_std_m: m.path_length_std_m,
        execution_time_mean_s: m.execution_time_mean_s,
        execution_time_p50_s: m.execution_time_p50_s,
        execution_time_p95_s: m.execution_time_p95_s,
        paper_path_length_mean_m: m.paper.map(|p| p.path_length_mean_m),
        paper_execution_time_mean_s: m.paper.map(|p| p.execution_time_mean_s),
    }))
}

/// The chart files of a scenario: `(length, time)`.
pub fn chart_paths(dir: &Path, sc: &ScenarioComparison) -> (PathBuf, PathBuf) {
    let stem = crate::scenario::sanitize_id(&sc.scenario);
    (dir.join(format!("{stem}-length.svg")), dir.join(format!("{stem}-time.svg")))
}

fn write(path: &Path, text: &str) -> Result<(), OutputError> {
    std::fs::write(path, text).map_err(|source| OutputError::Io { path: path.display().to_string(), source })
}

/// Writes every file into `dir` (created if missing); returns the paths written.
///
/// # Errors
/// [`OutputError`].
pub fn write_all(dir: &Path, c: &Comparison) -> Result<Vec<PathBuf>, OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io { path: dir.display().to_string(), source })?;
    let mut written = Vec::new();
    let json = dir.join("compare.json");
    write(&json, &serde_json::to_string_pretty(c)?)?;
    written.push(json);
    let it = dir.join("iterations.csv");
    write(&it, &iterations_csv(c)?)?;
    written.push(it);
    let su = dir.join("summary.csv");
    write(&su, &summary_csv(c)?)?;
    written.push(su);
    for sc in &c.scenarios {
        let (lp, tp) = chart_paths(dir, sc);
        write(&lp, &plot::svg(sc, plot::Quantity::PathLength))?;
        write(&tp, &plot::svg(sc, plot::Quantity::ExecutionTime))?;
        written.push(lp);
        written.push(tp);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_row_types_carry_the_documented_columns() {
        let header = |csv: String| csv.lines().next().unwrap_or_default().split(',').map(str::to_string).collect::<Vec<_>>();
        let it = IterationRow {
            scenario: "s",
            method: "no_mopp",
            iteration: 0,
            seed: 1,
            start_x: 0.0,
            start_y: 0.0,
            start_theta: 0.0,
            direct_distance_m: 1.0,
            reached_goal: true,
            success: false,
            path_length_m: 1.0,
            global_path_length_m: 1.0,
            execution_time_s: 1.0,
            global_planning_time_s: 0.0,
            replanning_time_s: 0.0,
            drive_time_s: None,
            collisions: 2,
            replans: 0.0,
            waits: 0.0,
            failure: "2 collision(s), timeout",
            protocol: "simulated".into(),
        };
        let text = to_csv([it]).unwrap();
        assert_eq!(header(text.clone()), ITERATION_COLUMNS.map(String::from).to_vec());
        assert!(text.contains("\"2 collision(s), timeout\""), "a field with a comma is quoted: {text}");
        let su = SummaryRow {
            scenario: "s",
            method: "rrt",
            iterations: 1,
            reached: 1,
            successes: 1,
            success_rate: 1.0,
            path_length_mean_m: 1.0,
            path_length_std_m: 0.0,
            execution_time_mean_s: 1.0,
            execution_time_p50_s: 1.0,
            execution_time_p95_s: 1.0,
            paper_path_length_mean_m: None,
            paper_execution_time_mean_s: Some(2.0),
        };
        assert_eq!(header(to_csv([su]).unwrap()), SUMMARY_COLUMNS.map(String::from).to_vec());
    }
}
