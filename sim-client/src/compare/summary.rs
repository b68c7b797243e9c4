//! Figures per method (Tables III-IV), the paper's own figures beside them, NO-MOPP's
//! margins over the baselines, and the printed table.
//!
//! - Path length: mean and sample standard deviation over the iterations that produced a
//!   path to the goal (a failed attempt has no length).
//! - Execution time: mean, p50 and p95 (nearest rank) over all iterations (a failed attempt
//!   costs its time too).
//! - Margin over a baseline: `100 * (1 - ours / baseline)`, "percent shorter" / "percent
//!   less time"; the paper's margins are computed the same way from its tables.
use super::{CompareConfig, Iteration, Method};
use serde::Serialize;

/// The paper's figures for one method in one table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperFigures {
    /// "Path length Mean in meters".
    pub path_length_mean_m: f64,
    /// "Avg_Execution Time in secs".
    pub execution_time_mean_s: f64,
}

/// The paper's table and figures for a case study: `(table, length figure, time figure)`.
pub fn paper_names(scenario: &str) -> Option<(&'static str, &'static str, &'static str)> {
    match scenario {
        "complex-maze" => Some(("Table III", "Fig. 7", "Fig. 8")),
        "warehouse-pickup" => Some(("Table IV", "Fig. 9", "Fig. 10")),
        _ => None,
    }
}

/// The paper's Tables III (complex map) and IV (warehouse), as printed.
pub fn paper_figures(scenario: &str, method: Method) -> Option<PaperFigures> {
    let (l, t) = match (scenario, method) {
        ("complex-maze", Method::Rrt) => (110.873295, 4.136285),
        ("complex-maze", Method::RrtStar) => (105.567284, 4.513792),
        ("complex-maze", Method::NoMopp) => (67.8374, 1.986376),
        ("warehouse-pickup", Method::Rrt) => (170.8753, 4.596832),
        ("warehouse-pickup", Method::RrtStar) => (150.3547, 4.975649),
        ("warehouse-pickup", Method::NoMopp) => (91.5263, 2.953216),
        _ => return None,
    };
    Some(PaperFigures { path_length_mean_m: l, execution_time_mean_s: t })
}

/// Mean; 0 for no values.
pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Sample standard deviation (n - 1); 0 for fewer than two values.
pub fn std_dev(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Nearest-rank percentile `p` (0..=100); 0 for no values.
pub fn percentile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * s.len() as f64).ceil() as usize;
    s[rank.clamp(1, s.len()) - 1]
}

/// One method's row of Table III / IV.
#[derive(Debug, Clone, Serialize)]
pub struct MethodSummary {
    /// Method.
    pub method: Method,
    /// Its name in the paper.
    pub label: &'static str,
    /// Iterations run.
    pub iterations: u32,
    /// Iterations with a path to the goal.
    pub reached: u32,
    /// Successful iterations.
    pub successes: u32,
    /// `successes / iterations`.
    pub success_rate: f64,
    /// Path length mean, metres (over `reached`).
    pub path_length_mean_m: f64,
    /// Path length sample standard deviation, metres (over `reached`).
    pub path_length_std_m: f64,
    /// Execution time mean, seconds (over all iterations).
    pub execution_time_mean_s: f64,
    /// Execution time median, seconds.
    pub execution_time_p50_s: f64,
    /// Execution time 95th percentile, seconds.
    pub execution_time_p95_s: f64,
    /// The paper's figures for this method and scenario, if it has them.
    pub paper: Option<PaperFigures>,
}

impl MethodSummary {
    /// Summarises `method`'s iterations among `all`.
    pub fn of(scenario: &str, method: Method, all: &[Iteration]) -> MethodSummary {
        let its: Vec<&Iteration> = all.iter().filter(|i| i.method == method).collect();
        let lengths: Vec<f64> = its.iter().filter(|i| i.reached_goal).map(|i| i.path_length_m).collect();
        let times: Vec<f64> = its.iter().map(|i| i.execution_time_s).collect();
        let n = its.len() as u32;
        let ok = its.iter().filter(|i| i.success).count() as u32;
        MethodSummary {
            method,
            label: method.label(),
            iterations: n,
            reached: lengths.len() as u32,
            successes: ok,
            success_rate: if n == 0 { 0.0 } else { ok as f64 / n as f64 },
            path_length_mean_m: mean(&lengths),
            path_length_std_m: std_dev(&lengths),
            execution_time_mean_s: mean(&times),
            execution_time_p50_s: percentile(&times, 50.0),
            execution_time_p95_s: percentile(&times, 95.0),
            paper: paper_figures(scenario, method),
        }
    }
}

/// NO-MOPP against one baseline.
#[derive(Debug, Clone, Serialize)]
pub struct Margin {
    /// The baseline.
    pub baseline: Method,
    /// Percent shorter path length mean (ours).
    pub shorter_pct: f64,
    /// Percent less execution time mean (ours).
    pub less_time_pct: f64,
    /// The same from the paper's table.
    pub paper_shorter_pct: Option<f64>,
    /// The same from the paper's table.
    pub paper_less_time_pct: Option<f64>,
}

fn pct_less(ours: f64, theirs: f64) -> f64 {
    if theirs > 0.0 {
        100.0 * (1.0 - ours / theirs)
    } else {
        f64::NAN
    }
}

/// A margin in words: `"38.8% shorter"`, or for a negative one the excess over the
/// baseline, `"392.2% more"`; `"n/a"` when there is nothing to compare.
fn say(pct: Option<f64>, less: &str, more: &str) -> String {
    match pct {
        Some(p) if p.is_finite() && p >= 0.0 => format!("{p:.1}% {less}"),
        // 100 * (1 - a/b) = p  <=>  100 * (a/b - 1) = -p.
        Some(p) if p.is_finite() => format!("{:.1}% {more}", -p),
        _ => "n/a".into(),
    }
}

/// Everything about one scenario.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioComparison {
    /// Scenario name.
    pub scenario: String,
    /// The paper's table for it ("Table III", "Table IV"), if any.
    pub paper_table: Option<&'static str>,
    /// Straight line start to goal, mean over NO-MOPP's iterations, metres.
    pub direct_distance_mean_m: f64,
    /// One row per method, in the paper's order (RRT, RRT*, NO-MOPP).
    pub methods: Vec<MethodSummary>,
    /// NO-MOPP against RRT and RRT*.
    pub margins: Vec<Margin>,
    /// Every run.
    pub iterations: Vec<Iteration>,
}

impl ScenarioComparison {
    /// Summarises a scenario's runs.
    pub fn new(scenario: &str, iterations: Vec<Iteration>) -> ScenarioComparison {
        let methods: Vec<MethodSummary> = Method::ALL.iter().map(|m| MethodSummary::of(scenario, *m, &iterations)).collect();
        let ours = methods.iter().find(|m| m.method == Method::NoMopp).cloned();
        let margins = match ours {
            Some(o) => methods
                .iter()
                .filter(|m| m.method != Method::NoMopp)
                .map(|b| Margin {
                    baseline: b.method,
                    shorter_pct: pct_less(o.path_length_mean_m, b.path_length_mean_m),
                    less_time_pct: pct_less(o.execution_time_mean_s, b.execution_time_mean_s),
                    paper_shorter_pct: o.paper.zip(b.paper).map(|(p, q)| pct_less(p.path_length_mean_m, q.path_length_mean_m)),
                    paper_less_time_pct: o
                        .paper
                        .zip(b.paper)
                        .map(|(p, q)| pct_less(p.execution_time_mean_s, q.execution_time_mean_s)),
                })
                .collect(),
            None => Vec::new(),
        };
        let direct: Vec<f64> = iterations.iter().filter(|i| i.method == Method::NoMopp).map(|i| i.direct_distance_m).collect();
        ScenarioComparison {
            scenario: scenario.to_string(),
            paper_table: paper_names(scenario).map(|p| p.0),
            direct_distance_mean_m: mean(&direct),
            methods,
            margins,
            iterations,
        }
    }

    /// The row of `method`.
    pub fn method(&self, method: Method) -> Option<&MethodSummary> {
        self.methods.iter().find(|m| m.method == method)
    }
}

/// The whole comparison, as written to `compare.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Iterations per method and scenario.
    pub iterations: u32,
    /// Seed of iteration 0.
    pub seed: u64,
    /// `global` or `simulated`.
    pub baselines: &'static str,
    /// Time limit of each global-plan baseline attempt, seconds.
    pub baseline_time_limit_s: f64,
    /// RRT\*'s sample cap in global-plan attempts (`None`: none, the time limit stops it).
    pub rrt_star_max_samples: Option<u64>,
    /// Simulated seconds per wall second.
    pub speedup: f64,
    /// `time_limit_s` of the simulator's plan requests.
    pub plan_time_limit_s: f64,
    /// Added to the robot's radius in plan requests (and global baselines), metres.
    pub plan_margin_m: f64,
    /// The paper's text: "reduced average 15% path length and execution time".
    pub paper_claim_shorter_pct: f64,
    /// Per scenario.
    pub scenarios: Vec<ScenarioComparison>,
}

impl Comparison {
    /// Bundles the scenarios with the configuration that produced them.
    pub fn new(cfg: &CompareConfig, scenarios: Vec<ScenarioComparison>) -> Comparison {
        Comparison {
            iterations: cfg.iterations,
            seed: cfg.seed,
            baselines: cfg.baselines.id(),
            baseline_time_limit_s: cfg.baseline_time_limit_s,
            rrt_star_max_samples: cfg.rrt_star_max_samples,
            speedup: cfg.sim.speedup,
            plan_time_limit_s: cfg.sim.plan_time_limit_s,
            plan_margin_m: cfg.sim.plan_margin_m,
            paper_claim_shorter_pct: 15.0,
            scenarios,
        }
    }

    /// The printed tables, shaped like the paper's Tables III-IV with its figures beside ours.
    pub fn table(&self) -> String {
        let mut s = String::new();
        for sc in &self.scenarios {
            s += &format!(
                "{} ({}): {} iterations from seed {}, baselines: {}{}; direct distance {:.2} m\n",
                sc.paper_table.unwrap_or("Comparison"),
                sc.scenario,
                self.iterations,
                self.seed,
                self.baselines,
                if self.baselines == "global" {
                    format!(
                        " (limit {} s, RRT* {})",
                        self.baseline_time_limit_s,
                        self.rrt_star_max_samples.map(|n| format!("capped at {n} samples")).unwrap_or_else(|| "anytime to the limit".into())
                    )
                } else {
                    String::new()
                },
                sc.direct_distance_mean_m
            );
            s += &format!(
                "{:<9} {:>10} {:>8} {:>10} {:>9} {:>9} {:>9} | {:>12} {:>10}\n",
                "planner", "length m", "std m", "time s", "p50 s", "p95 s", "success", "paper len m", "paper t s"
            );
            for m in &sc.methods {
                let (pl, pt) = m
                    .paper
                    .map(|p| (format!("{:.3}", p.path_length_mean_m), format!("{:.3}", p.execution_time_mean_s)))
                    .unwrap_or(("-".into(), "-".into()));
                s += &format!(
                    "{:<9} {:>10.3} {:>8.3} {:>10.4} {:>9.4} {:>9.4} {:>9} | {:>12} {:>10}\n",
                    m.label,
                    m.path_length_mean_m,
                    m.path_length_std_m,
                    m.execution_time_mean_s,
                    m.execution_time_p50_s,
                    m.execution_time_p95_s,
                    format!("{}/{}", m.successes, m.iterations),
                    pl,
                    pt
                );
            }
            for g in &sc.margins {
                s += &format!(
                    "NO-MOPP vs {:<5} path {} (paper {}), execution time {} (paper {})\n",
                    g.baseline.label(),
                    say(Some(g.shorter_pct), "shorter", "longer"),
                    say(g.paper_shorter_pct, "shorter", "longer"),
                    say(Some(g.less_time_pct), "less", "more"),
                    say(g.paper_less_time_pct, "less", "more"),
                );
            }
            s += "\n";
        }
        s += &format!(
            "The paper's text claims NO-MOPP {:.0}% shorter (and faster) than RRT and RRT*; its tables give the margins above.\n",
            self.paper_claim_shorter_pct
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_are_the_textbook_ones() {
        let v = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        assert_eq!(mean(&v), 5.0);
        assert!((std_dev(&v) - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
        assert_eq!(percentile(&v, 50.0), 4.0);
        assert_eq!(percentile(&v, 95.0), 9.0);
        assert_eq!(percentile(&[3.0], 95.0), 3.0);
        assert_eq!((mean(&[]), std_dev(&[1.0]), percentile(&[], 50.0)), (0.0, 0.0, 0.0));
    }

    #[test]
    fn the_papers_margins_come_from_its_tables() {
        let o = paper_figures("complex-maze", Method::NoMopp).unwrap();
        let r = paper_figures("complex-maze", Method::Rrt).unwrap();
        assert!((pct_less(o.path_length_mean_m, r.path_length_mean_m) - 38.8).abs() < 0.1);
        assert!(paper_figures("fleet", Method::Rrt).is_none());
    }

    #[test]
    fn negative_margins_read_as_excess() {
        assert_eq!(say(Some(pct_less(60.0, 80.0)), "shorter", "longer"), "25.0% shorter");
        assert_eq!(say(Some(pct_less(0.02, 0.004)), "less", "more"), "400.0% more");
        assert_eq!(say(Some(pct_less(1.0, 0.0)), "less", "more"), "n/a");
        assert_eq!(say(None, "less", "more"), "n/a");
    }
}
