//! The Simulator report of the contract (docs/protocol.md, "Simulator report") and the printed
//! table shaped like the paper's Tables I-II.
//!
//! Per run, each figure is the mean over the run's robots (for the one-robot case studies:
//! that robot's figure). `replanning_time_s` is a robot's total replanning time in the run:
//! the `planning_time_s` of every plan it asked for after its first (after a `stop` or the
//! planner's return), plus the `planning_time_s` a Replan carries when the service adds
//! that field (a nomopp extension; a Replan without it counts 0). Report-level figures are
//! means over runs.
use serde::Serialize;

/// How one robot's run ended, and its figures.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RobotOutcome {
    /// Robot id.
    pub id: String,
    /// Reached its goal.
    pub reached_goal: bool,
    /// Ground-truth contacts (each contact counted once, when it begins).
    pub collisions: u32,
    /// Straight line start to goal, metres.
    pub direct_distance: f64,
    /// Length of the first plan, metres (0 without one).
    pub global_path_length: f64,
    /// Driven, metres.
    pub travelled_length: f64,
    /// The first plan's planning time, seconds.
    pub global_planning_time_s: f64,
    /// Total replanning time, seconds.
    pub replanning_time_s: f64,
    /// Replans applied (`follow`, plus plans asked again after a stop or the planner's return).
    pub replans: u32,
    /// `wait` Replans applied.
    pub waits: u32,
    /// `stop` Replans applied.
    pub stops: u32,
    /// `follow` Replans the robot refused because it could no longer join them without
    /// touching a wall (it braked and asked for a new plan instead; see `guard`).
    pub refused_replans: u32,
    /// Closest the robot's disc came to a wall, surface to surface, metres (negative: into it).
    pub min_wall_clearance_m: f64,
    /// Closest the first plan's poses bring the disc to a wall, metres.
    pub global_path_min_clearance_m: f64,
    /// Simulated seconds from its first plan to its goal (or to the end of the run).
    pub execution_time_s: f64,
    /// The last error the planner answered (code and message), if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<crate::net::PlanFailure>,
    /// What happened to it and where (replan, wait, stop, collision, planner_lost), up to 200.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<crate::sim::Event>,
    /// What it collided with, first contacts.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub contacts: Vec<crate::truth::Contact>,
}

/// One run's figures.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RunReport {
    /// Run number, from 0.
    pub run: u32,
    /// Its seed.
    pub seed: u64,
    /// Every robot reached its goal, with no collision, before the time limit.
    pub success: bool,
    /// Ground-truth contacts.
    pub collisions: u32,
    /// Means over the robots.
    pub direct_distance: f64,
    /// ...
    pub global_path_length: f64,
    /// ...
    pub travelled_length: f64,
    /// ...
    pub global_planning_time_s: f64,
    /// ...
    pub replanning_time_s: f64,
    /// ...
    pub replans: f64,
    /// ...
    pub waits: f64,
    /// Mean over the robots that reached their goal.
    pub execution_time_s: f64,
    /// Simulated time the run lasted.
    pub sim_time_s: f64,
    /// Why it failed, if it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// nomopp extension: the run was cut short (Ctrl-C); its figures are those so far.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub interrupted: bool,
    /// Per robot.
    pub robot_outcomes: Vec<RobotOutcome>,
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        0.0
    } else {
        s / n as f64
    }
}

impl RunReport {
    /// Figures of a run from its robots' outcomes.
    pub fn from_outcomes(run: u32, seed: u64, sim_time_s: f64, timed_out: bool, robots: Vec<RobotOutcome>) -> Self {
        let collisions = robots.iter().map(|r| r.collisions).sum();
        let all_reached = robots.iter().all(|r| r.reached_goal);
        let failure = if collisions > 0 {
            Some(format!("{collisions} collision(s)"))
        } else if let Some(r) = robots.iter().find(|r| r.error.is_some() && !r.reached_goal) {
            Some(format!("robot {}: {}", r.id, r.error.as_ref().map(|e| e.to_string()).unwrap_or_default()))
        } else if !all_reached {
            Some(if timed_out { "timeout".to_string() } else { "not every robot reached its goal".to_string() })
        } else {
            None
        };
        RunReport {
            run,
            seed,
            success: failure.is_none(),
            collisions,
            direct_distance: mean(robots.iter().map(|r| r.direct_distance)),
            global_path_length: mean(robots.iter().map(|r| r.global_path_length)),
            travelled_length: mean(robots.iter().map(|r| r.travelled_length)),
            global_planning_time_s: mean(robots.iter().map(|r| r.global_planning_time_s)),
            replanning_time_s: mean(robots.iter().map(|r| r.replanning_time_s)),
            replans: mean(robots.iter().map(|r| r.replans as f64)),
            waits: mean(robots.iter().map(|r| r.waits as f64)),
            execution_time_s: mean(robots.iter().filter(|r| r.reached_goal).map(|r| r.execution_time_s)),
            sim_time_s,
            failure,
            interrupted: false,
            robot_outcomes: robots,
        }
    }

    /// Marks a run cut short: not a success, and `interrupted` unless it had already failed
    /// for another reason (a collision, a planner error).
    pub fn mark_interrupted(&mut self) {
        self.interrupted = true;
        self.success = false;
        if self.failure.is_none() || self.failure.as_deref() == Some("not every robot reached its goal") {
            self.failure = Some("interrupted".into());
        }
    }
}

/// The contract's Simulator report.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Report {
    /// Scenario name.
    pub scenario: String,
    /// Runs.
    pub runs: u32,
    /// Robots per run.
    pub robots: u32,
    /// Share of runs in which every robot reached its goal (no collision, no timeout).
    pub success_rate: f64,
    /// Ground-truth contacts over all runs.
    pub collisions: u32,
    /// Means over runs.
    pub direct_distance_mean: f64,
    /// ...
    pub global_path_length_mean: f64,
    /// ...
    pub travelled_length_mean: f64,
    /// ...
    pub global_planning_time_mean_s: f64,
    /// ...
    pub replanning_time_mean_s: f64,
    /// ...
    pub replans_mean: f64,
    /// ...
    pub waits_mean: f64,
    /// nomopp extension: mean simulated driving time to the goal, seconds.
    pub execution_time_mean_s: f64,
    /// nomopp extension: the seed of run 0 (run i uses seed + i).
    pub seed: u64,
    /// nomopp extension: the runs were cut short (Ctrl-C): `per_run` holds those that
    /// started, the last one stopped where it was.
    pub interrupted: bool,
    /// Per run.
    pub per_run: Vec<RunReport>,
}

impl Report {
    /// Aggregates runs.
    pub fn new(scenario: &str, robots: u32, seed: u64, per_run: Vec<RunReport>) -> Self {
        let n = per_run.len();
        let ok = per_run.iter().filter(|r| r.success).count();
        Report {
            scenario: scenario.to_string(),
            runs: n as u32,
            robots,
            success_rate: if n == 0 { 0.0 } else { ok as f64 / n as f64 },
            collisions: per_run.iter().map(|r| r.collisions).sum(),
            direct_distance_mean: mean(per_run.iter().map(|r| r.direct_distance)),
            global_path_length_mean: mean(per_run.iter().map(|r| r.global_path_length)),
            travelled_length_mean: mean(per_run.iter().map(|r| r.travelled_length)),
            global_planning_time_mean_s: mean(per_run.iter().map(|r| r.global_planning_time_s)),
            replanning_time_mean_s: mean(per_run.iter().map(|r| r.replanning_time_s)),
            replans_mean: mean(per_run.iter().map(|r| r.replans)),
            waits_mean: mean(per_run.iter().map(|r| r.waits)),
            execution_time_mean_s: mean(per_run.iter().map(|r| r.execution_time_s)),
            seed,
            interrupted: false,
            per_run,
        }
    }

    /// The table, shaped like the paper's Tables I-II, with the paper's figures beside ours
    /// for the two case studies.
    pub fn table(&self) -> String {
        let paper = match self.scenario.as_str() {
            "complex-maze" => Some(("Table I", 67.84, 51.86, 0.458, 1.99)),
            "warehouse-pickup" => Some(("Table II", 91.53, 62.15, 0.495, 2.95)),
            _ => None,
        };
        let mut s = String::new();
        let p = |v: Option<f64>, unit: &str| v.map(|v| format!("{v:.3}{unit}")).unwrap_or_else(|| "-".into());
        s += &format!(
            "scenario {}: {} run(s), {} robot(s), success {:.1}%, collisions {}\n",
            self.scenario,
            self.runs,
            self.robots,
            100.0 * self.success_rate,
            self.collisions
        );
        s += &format!("{:<44} {:>14} {:>14}\n", "", "nomopp", paper.map(|p| p.0).unwrap_or("paper"));
        let rows: [(&str, f64, Option<f64>, &str); 8] = [
            ("Path length mean, global plan (m)", self.global_path_length_mean, None, ""),
            ("Path length mean, after local replanning (m)", self.travelled_length_mean, paper.map(|p| p.1), ""),
            ("Direct distance, start to goal (m)", self.direct_distance_mean, paper.map(|p| p.2), ""),
            ("Global planning time mean (s)", self.global_planning_time_mean_s, paper.map(|p| p.3), ""),
            ("Replanning time per run mean (s)", self.replanning_time_mean_s, paper.map(|p| p.4), ""),
            ("Execution (driving) time mean, simulated (s)", self.execution_time_mean_s, None, ""),
            ("Replans (follow) per run mean", self.replans_mean, None, ""),
            ("Waits per run mean", self.waits_mean, None, ""),
        ];
        for (name, ours, theirs, unit) in rows {
            s += &format!("{:<44} {:>14} {:>14}\n", name, format!("{ours:.3}{unit}"), p(theirs, unit));
        }
        if self.global_path_length_mean > 0.0 {
            s += &format!(
                "{:<44} {:>14}\n",
                "Travelled / global plan",
                format!("{:.3}", self.travelled_length_mean / self.global_path_length_mean)
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(reached: bool, collisions: u32, travelled: f64) -> RobotOutcome {
        RobotOutcome { id: "r".into(), reached_goal: reached, collisions, travelled_length: travelled, ..Default::default() }
    }

    #[test]
    fn a_run_succeeds_only_without_collisions_and_with_every_robot_home() {
        assert!(RunReport::from_outcomes(0, 1, 10.0, false, vec![outcome(true, 0, 3.0)]).success);
        let r = RunReport::from_outcomes(0, 1, 10.0, false, vec![outcome(true, 1, 3.0)]);
        assert!(!r.success && r.collisions == 1);
        let r = RunReport::from_outcomes(0, 1, 10.0, true, vec![outcome(true, 0, 3.0), outcome(false, 0, 1.0)]);
        assert_eq!(r.failure.as_deref(), Some("timeout"));
        assert_eq!(r.travelled_length, 2.0);
    }

    #[test]
    fn the_report_has_the_contract_fields() {
        let runs = vec![
            RunReport::from_outcomes(0, 1, 10.0, false, vec![outcome(true, 0, 3.0)]),
            RunReport::from_outcomes(1, 2, 10.0, false, vec![outcome(false, 2, 5.0)]),
        ];
        let rep = Report::new("x", 1, 1, runs);
        assert_eq!(rep.success_rate, 0.5);
        assert_eq!(rep.collisions, 2);
        let v = serde_json::to_value(&rep).unwrap();
        for k in [
            "scenario", "runs", "robots", "success_rate", "collisions", "direct_distance_mean",
            "global_path_length_mean", "travelled_length_mean", "global_planning_time_mean_s",
            "replanning_time_mean_s", "replans_mean", "waits_mean", "per_run",
        ] {
            assert!(v.get(k).is_some(), "{k}");
        }
        assert!(rep.table().contains("after local replanning"));
    }
}
