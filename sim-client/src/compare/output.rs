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

/// One CSV field: quoted when it holds a comma, a quote or a line break.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn row(fields: &[String]) -> String {
    let mut line = fields.iter().map(|f| csv_field(f)).collect::<Vec<_>>().join(",");
    line.push('\n');
    line
}

/// `iterations.csv` as text.
pub fn iterations_csv(c: &Comparison) -> String {
    let mut s = row(&ITERATION_COLUMNS.map(String::from));
    for sc in &c.scenarios {
        for i in &sc.iterations {
            s += &row(&[
                i.scenario.clone(),
                i.method.id().into(),
                i.iteration.to_string(),
                i.seed.to_string(),
                i.start.x.to_string(),
                i.start.y.to_string(),
                i.start.theta.to_string(),
                i.direct_distance_m.to_string(),
                i.reached_goal.to_string(),
                i.success.to_string(),
                i.path_length_m.to_string(),
                i.global_path_length_m.to_string(),
                i.execution_time_s.to_string(),
                i.global_planning_time_s.to_string(),
                i.replanning_time_s.to_string(),
                i.drive_time_s.map(|v| v.to_string()).unwrap_or_default(),
                i.collisions.to_string(),
                i.replans.to_string(),
                i.waits.to_string(),
                i.failure.clone().unwrap_or_default(),
                if i.method == super::Method::NoMopp { "simulated".into() } else { c.baselines.to_string() },
            ]);
        }
    }
    s
}

/// `summary.csv` as text.
pub fn summary_csv(c: &Comparison) -> String {
    let mut s = row(&SUMMARY_COLUMNS.map(String::from));
    for sc in &c.scenarios {
        for m in &sc.methods {
            let opt = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
            s += &row(&[
                sc.scenario.clone(),
                m.method.id().into(),
                m.iterations.to_string(),
                m.reached.to_string(),
                m.successes.to_string(),
                m.success_rate.to_string(),
                m.path_length_mean_m.to_string(),
                m.path_length_std_m.to_string(),
                m.execution_time_mean_s.to_string(),
                m.execution_time_p50_s.to_string(),
                m.execution_time_p95_s.to_string(),
                opt(m.paper.map(|p| p.path_length_mean_m)),
                opt(m.paper.map(|p| p.execution_time_mean_s)),
            ]);
        }
    }
    s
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
    write(&it, &iterations_csv(c))?;
    written.push(it);
    let su = dir.join("summary.csv");
    write(&su, &summary_csv(c))?;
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
    fn fields_with_commas_or_quotes_are_quoted() {
        assert_eq!(csv_field("a"), "a");
        assert_eq!(csv_field("2 collision(s), timeout"), "\"2 collision(s), timeout\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
    }
}
