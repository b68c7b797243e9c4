//! `planner-service plan`: one-shot planning from files, one PlanResponse JSON per line.
//!
//! ```text
//! planner-service plan --map FILE (.map | .yaml | .json Map)
//!                      (--start X,Y,THETA --goal X,Y,THETA | --requests FILE.jsonl | --scen FILE.scen)
//!                      [--planner NAME] [--radius R] [--min-turning-radius R]
//!                      [--time-limit S] [--allow-unknown]
//!                      [--reverse [--reverse-penalty K] [--switch-penalty M]]
//! ```
//!
//! Each query prints one line: a `PlanResponse` (`plan_id` `cli-<n>` with `n` counting
//! queries from 1, `robot_id` `cli`, `map_id` the map file's stem, the planner's wire name,
//! the path, `length`, `planning_time_s`, `expansions`), or, if that query failed, an
//! `Error` object `{"code": .., "message": ..}`. A later query still runs after a failed
//! one. The command itself fails (and prints nothing more) only when the map, the requests
//! file or the scenario file cannot be read, or the flags are inconsistent. [`run`] returns
//! how many queries ran and failed: the binary exits 1 when any failed, 0 when all were
//! answered with a path, 2 when the command itself failed. A reader that closes standard
//! output early ends the command quietly ([`OUTPUT_CLOSED`]).
//!
//! The three query sources:
//! - `--start X,Y,THETA --goal X,Y,THETA`: one query, metres and radians (write
//!   `--start=-1,2,0` for a negative first number). Planner default `hybrid_astar` and robot
//!   radius default 0.3 m, as on the wire.
//! - `--requests FILE.jsonl`: one `PlanRequest` JSON per non-blank line, validated as on
//!   the wire. Its `map_id` must be a valid id but is otherwise **ignored**: every request
//!   plans on `--map`, and the response names the map by the file's stem. Flags given on the
//!   command line override the request's own `planner`, `robot.radius`,
//!   `robot.min_turning_radius` and `time_limit_s`; `--allow-unknown` is or-ed with the
//!   request's `allow_unknown`. The line's path quality, goal and time options (`smooth`,
//!   `clearance`, `goal_tolerance`, `goal_heading`, `best_effort`) are planned as the
//!   service plans them. A malformed line prints an `invalid_request` Error.
//! - `--scen FILE.scen`: one query per Moving AI scenario row, in the file's order, from the
//!   centre of the start cell to the centre of the goal cell (column x, row y, read as
//!   `(cx, cy)` exactly as the `.map` reader reads the map). `length` is in cells (metres
//!   divided by the resolution). Defaults here are planner `astar` and radius 0 (the
//!   benchmark's point agent) unless the flags say otherwise. The row's map column is
//!   ignored; a row made for a map of another size prints an `invalid_request` Error.
//!
//! `--time-limit S` (nomopp extension) bounds each query; without it (and without a
//! request's `time_limit_s`) a query runs until it finishes.
//!
//! `--reverse` (nomopp extension, `hybrid_astar` only) lets the robot drive backward, with
//! `--reverse-penalty` (cost multiplier of a reversed metre, default 2) and
//! `--switch-penalty` (metres per change of direction, default 1); a request line's own
//! `reverse` object does the same and the flags override it. A response whose path drives
//! backward anywhere carries `directions`, one per pose (docs/protocol.md).
use nomopp_planning::collision::Env;
use nomopp_planning::error::PlanError;
use nomopp_planning::geom::Pose;
use nomopp_planning::grid::load::{load_map, map_id_for, scen::load_scen};
use nomopp_planning::grid::OccupancyGrid;
use nomopp_planning::search::{planner_for_parts, Budget, PlanOptions, Problem, RobotModel};
use clap::{ArgGroup, Args};
use nomopp_proto::msg::{ClearancePreference, PlanRequestExt, PlanResponse, PlanResponseExt, PlannerKind, ReverseMotion, RobotParams};
use nomopp_proto::validate::{check_plan_request_ext, check_pose, decode_plan_request_ext, Limits};
use std::io::{BufRead, Read, Write};
use std::sync::Arc;
use std::time::Instant;

/// Flags of `planner-service plan`.
#[derive(Debug, Clone, Default, Args)]
#[command(group(ArgGroup::new("queries").required(true).args(["start", "requests", "scen"])))]
pub struct PlanArgs {
    /// Map file: `.map` (Moving AI), `.yaml` (ROS map_server) or `.json` (contract Map).
    #[arg(long, value_name = "FILE")]
    pub map: String,
    /// Start pose `X,Y,THETA` (metres, radians); needs `--goal`.
    #[arg(long, value_name = "X,Y,THETA", value_parser = parse_pose, allow_hyphen_values = true, requires = "goal")]
    pub start: Option<Pose>,
    /// Goal pose `X,Y,THETA` (metres, radians); needs `--start`.
    #[arg(long, value_name = "X,Y,THETA", value_parser = parse_pose, allow_hyphen_values = true,
          requires = "start", conflicts_with_all = ["requests", "scen"])]
    pub goal: Option<Pose>,
    /// A file of PlanRequest JSON objects, one per line (their `map_id` is ignored).
    #[arg(long, value_name = "FILE.jsonl")]
    pub requests: Option<String>,
    /// A Moving AI scenario file: cell centre to cell centre, `length` in cells.
    #[arg(long, value_name = "FILE.scen")]
    pub scen: Option<String>,
    /// Planner: hybrid_astar, astar, rrt or rrt_star (default hybrid_astar; astar with --scen).
    #[arg(long, value_name = "NAME")]
    pub planner: Option<PlannerKind>,
    /// Robot disc radius, metres (default 0.3; 0 with --scen).
    #[arg(long, value_name = "R", value_parser = parse_non_negative)]
    pub radius: Option<f64>,
    /// Minimum turning radius, metres (default 1).
    #[arg(long, value_name = "R", value_parser = parse_positive)]
    pub min_turning_radius: Option<f64>,
    /// Time limit per query, seconds (default: none).
    #[arg(long, value_name = "S", value_parser = parse_positive)]
    pub time_limit: Option<f64>,
    /// Treat unknown cells (-1) as free.
    #[arg(long)]
    pub allow_unknown: bool,
    /// Let hybrid_astar drive backward (Reeds-Shepp motions, off by default).
    #[arg(long)]
    pub reverse: bool,
    /// Cost multiplier of a metre driven backward, at least 1 (default 2); needs --reverse.
    #[arg(long, value_name = "K", value_parser = parse_finite, requires = "reverse")]
    pub reverse_penalty: Option<f64>,
    /// Extra cost of each change of direction, metres (default 1); needs --reverse.
    #[arg(long, value_name = "M", value_parser = parse_non_negative, requires = "reverse")]
    pub switch_penalty: Option<f64>,
}

impl PlanArgs {
    /// The reverse-driving options the flags give (`None` without `--reverse`).
    fn reverse_motion(&self) -> Option<ReverseMotion> {
        self.reverse.then_some(ReverseMotion {
            enabled: true,
            penalty: self.reverse_penalty,
            switch_penalty_m: self.switch_penalty,
        })
    }
}

/// Parses `X,Y,THETA` into a pose: three finite numbers, the angle wrapped into (-pi, pi].
///
/// # Errors
/// A message naming what is wrong.
pub fn parse_pose(s: &str) -> Result<Pose, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected X,Y,THETA, got {s:?}"));
    }
    let mut v = [0.0; 3];
    for (o, p) in v.iter_mut().zip(&parts) {
        *o = p.parse::<f64>().map_err(|_| format!("{p:?} is not a number"))?;
    }
    check_pose("pose", Pose::new(v[0], v[1], v[2])).map_err(|e| e.message)
}

fn parse_finite(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("{s:?} is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{s:?} is not a finite number"))
    }
}

fn parse_non_negative(s: &str) -> Result<f64, String> {
    let v = parse_finite(s)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("{v} must not be negative"))
    }
}

fn parse_positive(s: &str) -> Result<f64, String> {
    let v = parse_finite(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{v} must be positive"))
    }
}

/// One query, with every default applied.
#[derive(Debug, Clone, Copy)]
struct Query {
    start: Pose,
    goal: Pose,
    planner: PlannerKind,
    robot: RobotModel,
    time_limit_s: Option<f64>,
    allow_unknown: bool,
    /// Reverse driving (hybrid_astar only); `None`: forward only.
    reverse: Option<ReverseMotion>,
    /// Smooth the hybrid_astar path (the request's `smooth`, default true).
    smooth: bool,
    /// The request's clearance preference (hybrid_astar only).
    clearance: Option<ClearancePreference>,
    /// The request's goal tolerance, goal heading and `best_effort`.
    options: PlanOptions,
    /// Multiplies metres into the reported `length` (1, or 1/resolution with --scen).
    length_scale: f64,
}

impl Query {
    /// A query from the command's flags alone (`--start/--goal` and `--scen`): the flags'
    /// planner, robot, time limit, unknown-cell and reverse settings over the defaults given
    /// here; the request options at the protocol's defaults (smoothed, no clearance
    /// preference, exact goal).
    fn from_flags(args: &PlanArgs, start: Pose, goal: Pose, default_planner: PlannerKind, default_radius_m: f64) -> Self {
        Query {
            start,
            goal,
            planner: args.planner.unwrap_or(default_planner),
            robot: RobotModel {
                radius_m: args.radius.unwrap_or(default_radius_m),
                min_turning_radius_m: args.min_turning_radius.unwrap_or(RobotParams::DEFAULT_MIN_TURNING_RADIUS_M),
            },
            time_limit_s: args.time_limit,
            allow_unknown: args.allow_unknown,
            reverse: args.reverse_motion(),
            smooth: true,
            clearance: None,
            options: PlanOptions::default(),
            length_scale: 1.0,
        }
    }

    /// A query from one `--requests` line: the request's own fields, where a flag given
    /// on the command line overrides them (planner and reverse are applied before the
    /// request is checked, see [`run`]).
    fn from_request(args: &PlanArgs, ext: PlanRequestExt) -> Self {
        let options = PlanOptions::from_request(&ext);
        let req = ext.base;
        Query {
            start: req.start,
            goal: req.goal,
            planner: req.planner,
            robot: RobotModel {
                radius_m: args.radius.unwrap_or(req.robot.radius_m()),
                min_turning_radius_m: args.min_turning_radius.unwrap_or(req.robot.min_turning_radius_m()),
            },
            time_limit_s: args.time_limit.or(req.time_limit_s),
            allow_unknown: args.allow_unknown || req.allow_unknown,
            reverse: ext.reverse,
            smooth: ext.smooth,
            clearance: ext.clearance,
            options,
            length_scale: 1.0,
        }
    }
}

/// The map and its two possible environments (unknown blocked or free), built on demand.
struct World {
    grid: Arc<OccupancyGrid>,
    envs: [Option<Env>; 2],
}

impl World {
    fn env(&mut self, allow_unknown: bool) -> &Env {
        let grid = &self.grid;
        self.envs[allow_unknown as usize].get_or_insert_with(|| Env::new(grid.clone(), allow_unknown))
    }
}

fn plan_one(world: &mut World, q: &Query, n: usize, map_id: &str) -> Result<PlanResponseExt, nomopp_proto::Error> {
    let planner = planner_for_parts(q.planner, q.reverse.as_ref(), q.smooth, q.clearance.as_ref()).map_err(|e| e.to_wire())?;
    let env = world.env(q.allow_unknown);
    let problem = Problem { start: q.start, goal: q.goal, robot: q.robot };
    let budget = q.time_limit_s.map_or_else(Budget::unlimited, Budget::with_time_limit);
    let t0 = Instant::now();
    let sol = planner.plan_with(&problem, env, &budget, &q.options).map_err(|e| e.to_wire())?;
    let planning_time_s = t0.elapsed().as_secs_f64();
    Ok(PlanResponseExt {
        base: PlanResponse {
            plan_id: format!("cli-{n}"),
            robot_id: "cli".into(),
            map_id: map_id.to_string(),
            planner: planner.name().to_string(),
            path: sol.path,
            length: sol.length_m * q.length_scale,
            planning_time_s,
            expansions: sol.expansions,
        },
        directions: sol.directions,
        partial: sol.partial,
    })
}

/// The error [`run`] returns when standard output's reader went away (a closed pipe).
pub const OUTPUT_CLOSED: &str = "standard output closed";

/// Longest line of a `--requests` file, bytes: the network's payload limit.
pub const MAX_REQUEST_LINE_BYTES: u64 = Limits::DEFAULT_MAX_PAYLOAD_BYTES as u64;

/// The next line of a requests file (line number `n`), without its line end; `None` at the
/// end. A line over [`MAX_REQUEST_LINE_BYTES`] (a file that never ends, `/dev/zero`) or
/// not UTF-8 fails the command.
fn read_request_line<R: BufRead>(reader: &mut R, path: &str, n: usize) -> Result<Option<String>, String> {
    let mut buf = Vec::new();
    let got = Read::take(&mut *reader, MAX_REQUEST_LINE_BYTES + 1).read_until(b'\n', &mut buf).map_err(|e| format!("{path}:{n}: {e}"))?;
    if got == 0 {
        return Ok(None);
    }
    if buf.len() as u64 > MAX_REQUEST_LINE_BYTES {
        return Err(format!("{path}:{n}: line longer than the limit of {MAX_REQUEST_LINE_BYTES} bytes"));
    }
    let text = String::from_utf8(buf).map_err(|_| format!("{path}:{n}: the line is not UTF-8"))?;
    Ok(Some(text.trim_end_matches(['\n', '\r']).to_string()))
}

/// How many queries ran and how many of them printed an Error line.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Summary {
    /// Queries run.
    pub queries: usize,
    /// Queries answered with an Error.
    pub failed: usize,
}

impl Summary {
    fn emit(&mut self, out: &mut dyn Write, line: Result<PlanResponseExt, nomopp_proto::Error>) -> Result<(), String> {
        self.queries += 1;
        self.failed += line.is_err() as usize;
        let text = match line {
            Ok(resp) => serde_json::to_string(&resp),
            Err(err) => serde_json::to_string(&err),
        }
        .map_err(|e| format!("cannot encode the answer: {e}"))?;
        writeln!(out, "{text}").map_err(|e| {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                OUTPUT_CLOSED.to_string()
            } else {
                format!("cannot write the output: {e}")
            }
        })
    }
}

fn check_flag(name: &str, v: Option<f64>, positive: bool) -> Result<(), String> {
    match v {
        Some(x) if !x.is_finite() || x < 0.0 || (positive && x == 0.0) => {
            Err(format!("--{name} {x} must be a finite {} number", if positive { "positive" } else { "non-negative" }))
        }
        _ => Ok(()),
    }
}

/// Runs the command, writing one JSON object per line to `out`; returns how many queries
/// ran and failed.
///
/// # Errors
/// Inconsistent flags, an unreadable or malformed map, requests or scenario file, or a
/// failed write ([`OUTPUT_CLOSED`] when the reader went away). A query that fails is not
/// an error of the command: it prints an Error line and counts in [`Summary::failed`].
pub fn run(args: &PlanArgs, out: &mut dyn Write) -> Result<Summary, String> {
    let mut summary = Summary::default();
    let sources = [args.start.is_some() || args.goal.is_some(), args.requests.is_some(), args.scen.is_some()];
    match sources.iter().filter(|s| **s).count() {
        1 => {}
        0 => return Err("give one of --start/--goal, --requests or --scen".into()),
        _ => return Err("--start/--goal, --requests and --scen exclude each other".into()),
    }
    check_flag("radius", args.radius, false)?;
    check_flag("min-turning-radius", args.min_turning_radius, true)?;
    check_flag("time-limit", args.time_limit, true)?;
    if let Some(k) = args.reverse_penalty.filter(|k| *k < 1.0) {
        return Err(format!("--reverse-penalty {k} must be at least 1"));
    }
    let grid = load_map(&args.map).map_err(|e| e.to_string())?;
    let map_id = map_id_for(&args.map);
    let res = grid.resolution();
    let (w, h) = (grid.width(), grid.height());
    let mut world = World { grid: Arc::new(grid), envs: [None, None] };
    if let (Some(start), Some(goal)) = (args.start, args.goal) {
        let start = check_pose("start", start).map_err(|e| e.message)?;
        let goal = check_pose("goal", goal).map_err(|e| e.message)?;
        let q = Query::from_flags(args, start, goal, PlannerKind::default(), RobotParams::DEFAULT_RADIUS_M);
        summary.emit(out, plan_one(&mut world, &q, 1, &map_id))?;
        return Ok(summary);
    }
    if args.start.is_some() || args.goal.is_some() {
        return Err("--start and --goal go together".into());
    }

    if let Some(path) = &args.requests {
        let file = std::fs::File::open(path).map_err(|e| format!("{path}: {e}"))?;
        let mut reader = std::io::BufReader::new(file);
        let mut n = 0;
        for i in 0.. {
            let Some(line) = read_request_line(&mut reader, path, i + 1)? else { break };
            if line.trim().is_empty() {
                continue;
            }
            n += 1;
            let decoded = decode_plan_request_ext(line.as_bytes(), &Limits::default()).and_then(|mut ext| {
                // The flags override the line's own planner and reverse options; the
                // result is checked again as a whole (reverse only with hybrid_astar).
                ext.base.planner = args.planner.unwrap_or(ext.base.planner);
                ext.reverse = args.reverse_motion().or(ext.reverse);
                check_plan_request_ext(ext)
            });
            let answer = match decoded {
                Err(e) => Err(nomopp_proto::Error::new(e.code, format!("{path}:{}: {}", i + 1, e.message))),
                Ok(ext) => plan_one(&mut world, &Query::from_request(args, ext), n, &map_id),
            };
            summary.emit(out, answer)?;
        }
        return Ok(summary);
    }

    if let Some(path) = &args.scen {
        let entries = load_scen(std::path::Path::new(path)).map_err(|e| e.to_string())?;
        for (k, e) in entries.iter().enumerate() {
            let n = k + 1;
            if (e.map_width, e.map_height) != (w, h) {
                let err = PlanError::Invalid(format!(
                    "{path}:{}: the row is for a {} x {} map, {} is {w} x {h}",
                    e.line, e.map_width, e.map_height, args.map
                ));
                summary.emit(out, Err(err.to_wire()))?;
                continue;
            }
            let cell = |c: (usize, usize)| {
                let (x, y) = world.grid.cell_to_world(c.0, c.1);
                Pose::new(x, y, 0.0)
            };
            let q = Query {
                length_scale: 1.0 / res,
                ..Query::from_flags(args, cell(e.start), cell(e.goal), PlannerKind::Astar, 0.0)
            };
            summary.emit(out, plan_one(&mut world, &q, n, &map_id))?;
        }
        return Ok(summary);
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        plan: PlanArgs,
    }

    #[test]
    fn flags_parse_as_the_protocol_spells_them() {
        let c = Cli::try_parse_from([
            "plan", "--map", "m.map", "--start=-1,2,0", "--goal", "3,4,7", "--planner", "astar", "--radius", "0.2",
            "--min-turning-radius", "2", "--time-limit", "1.5", "--allow-unknown",
        ])
        .unwrap()
        .plan;
        assert_eq!(c.start, Some(Pose::new(-1.0, 2.0, 0.0)));
        let g = c.goal.unwrap();
        assert!((g.theta - (7.0 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
        assert_eq!(c.planner, Some(PlannerKind::Astar));
        assert_eq!((c.radius, c.min_turning_radius, c.time_limit, c.allow_unknown), (Some(0.2), Some(2.0), Some(1.5), true));
        for bad in [
            &["plan", "--map", "m.map"][..],
            &["plan", "--map", "m.map", "--start", "1,2,0"],
            &["plan", "--map", "m.map", "--start", "1,2,0", "--goal", "1,2,0", "--scen", "s.scen"],
            &["plan", "--map", "m.map", "--requests", "r", "--scen", "s.scen"],
            &["plan", "--map", "m.map", "--scen", "s", "--radius", "-1"],
            &["plan", "--map", "m.map", "--scen", "s", "--radius", "nan"],
            &["plan", "--map", "m.map", "--scen", "s", "--planner", "dijkstra"],
            &["plan", "--map", "m.map", "--start", "1,2", "--goal", "1,2,0"],
            &["plan", "--map", "m.map", "--start", "1,inf,0", "--goal", "1,2,0"],
        ] {
            assert!(Cli::try_parse_from(bad).is_err(), "{bad:?}");
        }
    }
}
