//! Scenario files: what world to play (map, robots, obstacles, step, time limit), in JSON.
//!
//! The format is documented in `docs/simulator.md`; `scenarios/*.json` holds examples. A
//! scenario is read in two stages: [`ScenarioFile`] is the file as written (serde), and
//! [`Scenario`] is the same with its map loaded into an [`OccupancyGrid`] and every field
//! checked, so the world loop never meets a bad value. Built-in scenarios (`complex-maze`,
//! `warehouse-pickup`, `fleet`, `demo`) are made in code by [`crate::builtin`].
use nomopp_proto::msg::{PlannerKind, Point, Pose, RobotParams};
use nomopp_planning::grid::{generate, load, OccupancyGrid};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why a scenario could not be read. Every message names the scenario and the field.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Neither a built-in name nor a readable file.
    #[error("scenario {name:?}: not a built-in ({builtins}) and not a readable file")]
    NotFound {
        /// What was asked for.
        name: String,
        /// The built-in names.
        builtins: String,
        /// Why the file could not be read.
        #[source]
        source: std::io::Error,
    },
    /// The JSON does not parse or has the wrong shape.
    #[error("scenario {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// serde's message, with line and column.
        message: String,
    },
    /// A field has a value the simulator cannot use.
    #[error("scenario {scenario}: field `{field}`: {message}")]
    Field {
        /// The scenario.
        scenario: String,
        /// The field, e.g. `robots[1].goal`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The map could not be loaded.
    #[error("scenario {scenario}: map: {source}")]
    Map {
        /// The scenario.
        scenario: String,
        /// The loader's error.
        #[source]
        source: nomopp_planning::grid::GridError,
    },
}

/// A pose in a scenario file; `theta` defaults to 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseSpec {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Heading, radians. Default 0.
    #[serde(default)]
    pub theta: f64,
}

impl From<PoseSpec> for Pose {
    fn from(p: PoseSpec) -> Pose {
        Pose::new(p.x, p.y, nomopp_proto::validate::wrap_angle(p.theta))
    }
}

impl From<Pose> for PoseSpec {
    fn from(p: Pose) -> PoseSpec {
        PoseSpec { x: p.x, y: p.y, theta: p.theta }
    }
}

/// The map of a scenario: exactly one of `builtin` (with `seed`) or `file`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MapSpec {
    /// `maze` or `warehouse` (the generated 50 x 40 m worlds).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub builtin: Option<String>,
    /// Seed of the generated world. Default 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// A map file: `.yaml`/`.yml` (ROS), `.map` (Moving AI) or `.json` (contract Map);
    /// relative to the scenario file's folder, else to the working directory.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
}

/// One robot of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotSpec {
    /// Robot id: one key chunk.
    pub id: String,
    /// Start pose.
    pub start: PoseSpec,
    /// Goal pose.
    pub goal: PoseSpec,
    /// Robot and sensor parameters (each optional, the contract's defaults apply).
    #[serde(default)]
    pub robot: RobotParams,
    /// Planner to ask for. Default `hybrid_astar`.
    #[serde(default)]
    pub planner: PlannerKind,
}

/// Where a path-anchored obstacle sits: on robot `robot`'s first global path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathAnchor {
    /// The robot whose first plan anchors the obstacle.
    pub robot: String,
    /// How far along that path, 0..1 of its length.
    pub fraction: f64,
    /// Sideways offset from the path, metres (positive to the left). Default 0.
    #[serde(default)]
    pub offset_m: f64,
}

/// How an obstacle moves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Motion {
    /// Standing still at `at`, or on a robot's global path (`on_path`).
    Stationary {
        /// Fixed position.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        at: Option<Point>,
        /// Or anchored on a path.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        on_path: Option<PathAnchor>,
    },
    /// Back and forth between `from` and `to` at `speed`.
    Line {
        /// One end.
        from: Point,
        /// The other end.
        to: Point,
        /// m/s.
        speed: f64,
    },
    /// Round a closed polygon of `waypoints` at `speed`.
    Loop {
        /// At least two points; the last joins the first.
        waypoints: Vec<Point>,
        /// m/s.
        speed: f64,
    },
    /// Back and forth across robot `robot`'s first global path at `fraction` of it,
    /// `half_span_m` to each side (clipped to free space), at `speed`.
    CrossPath {
        /// Where to cross.
        #[serde(flatten)]
        anchor: PathAnchor,
        /// Half the crossing length, metres.
        half_span_m: f64,
        /// m/s.
        speed: f64,
    },
    /// A random walk from `start`: a new random heading every `turn_every_s`, bouncing off
    /// walls, at `speed`; `seed` makes it repeatable (mixed with the run's seed).
    RandomWalk {
        /// Where it starts.
        start: Point,
        /// m/s.
        speed: f64,
        /// Seed.
        #[serde(default)]
        seed: u64,
        /// Seconds between heading changes. Default 2.
        #[serde(default = "default_turn_every")]
        turn_every_s: f64,
    },
}

fn default_turn_every() -> f64 {
    2.0
}

/// One obstacle: a disc that appears at `appear_s` (or when a robot comes near).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObstacleSpec {
    /// Obstacle id: one key chunk.
    pub id: String,
    /// Disc radius, metres.
    pub radius: f64,
    /// Simulated time it appears, seconds. Default 0.
    #[serde(default)]
    pub appear_s: f64,
    /// Also wait until robot `trigger_robot` (default: the anchor's robot, else the first)
    /// is this close (straight line), metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trigger_distance_m: Option<f64>,
    /// The robot `trigger_distance_m` refers to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trigger_robot: Option<String>,
    /// How it moves.
    #[serde(flatten)]
    pub motion: Motion,
}

/// Seeded randomness of `--runs N`: each run draws these from its own seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Jitter {
    /// Start position jitter, metres (uniform in a square of this half-size). Default 0.1.
    #[serde(default = "d_start_m")]
    pub start_m: f64,
    /// Start heading jitter, radians. Default 0.05.
    #[serde(default = "d_start_rad")]
    pub start_rad: f64,
    /// Obstacle appearance and phase jitter, seconds (uniform in [0, this)). Default 2.
    #[serde(default = "d_obst_s")]
    pub obstacle_time_s: f64,
}
fn d_start_m() -> f64 {
    0.1
}
fn d_start_rad() -> f64 {
    0.05
}
fn d_obst_s() -> f64 {
    2.0
}
impl Default for Jitter {
    fn default() -> Self {
        Jitter { start_m: d_start_m(), start_rad: d_start_rad(), obstacle_time_s: d_obst_s() }
    }
}

/// A scenario file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioFile {
    /// Name shown in the report. Default: the file stem.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// The map.
    pub map: MapSpec,
    /// Map id on the wire. Default: the scenario name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map_id: Option<String>,
    /// Robots.
    pub robots: Vec<RobotSpec>,
    /// Obstacles. Default none.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Simulation step, seconds. Default 0.05.
    #[serde(default = "d_step")]
    pub step_s: f64,
    /// Simulated time after which a run fails, seconds. Default 300.
    #[serde(default = "d_limit")]
    pub time_limit_s: f64,
    /// Randomness across runs.
    #[serde(default)]
    pub jitter: Jitter,
}
fn d_step() -> f64 {
    0.05
}
fn d_limit() -> f64 {
    300.0
}

/// A checked scenario with its map loaded.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Map id on the wire.
    pub map_id: String,
    /// The map.
    pub grid: Arc<OccupancyGrid>,
    /// The file form (robots, obstacles, step, limit, jitter), checked.
    pub spec: ScenarioFile,
}

impl Scenario {
    /// A built-in by name, or a file.
    ///
    /// # Errors
    /// [`ScenarioError`] naming the file and field.
    pub fn load(name_or_file: &str) -> Result<Scenario, ScenarioError> {
        if let Some(s) = crate::builtin::by_name(name_or_file) {
            return s;
        }
        let path = Path::new(name_or_file);
        let bytes = std::fs::read(path).map_err(|source| ScenarioError::NotFound {
            name: name_or_file.to_string(),
            builtins: crate::builtin::NAMES.join(", "),
            source,
        })?;
        let file: ScenarioFile = serde_json::from_slice(&bytes)
            .map_err(|e| ScenarioError::Parse { path: path.display().to_string(), message: e.to_string() })?;
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scenario".into());
        Scenario::from_file(file, &stem, path.parent())
    }

    /// Parses scenario JSON text (relative map files resolve against `base`).
    ///
    /// # Errors
    /// As [`Scenario::load`].
    pub fn from_json(text: &str, default_name: &str, base: Option<&Path>) -> Result<Scenario, ScenarioError> {
        let file: ScenarioFile = serde_json::from_str(text)
            .map_err(|e| ScenarioError::Parse { path: default_name.to_string(), message: e.to_string() })?;
        Scenario::from_file(file, default_name, base)
    }

    /// Checks a parsed file and loads its map.
    ///
    /// # Errors
    /// As [`Scenario::load`].
    pub fn from_file(file: ScenarioFile, default_name: &str, base: Option<&Path>) -> Result<Scenario, ScenarioError> {
        let name = file.name.clone().unwrap_or_else(|| default_name.to_string());
        let grid = load_map_spec(&file.map, &name, base)?;
        Scenario::with_grid(file, name, grid)
    }

    /// Checks a parsed file against an already built grid.
    ///
    /// # Errors
    /// [`ScenarioError::Field`].
    pub fn with_grid(mut file: ScenarioFile, name: String, grid: OccupancyGrid) -> Result<Scenario, ScenarioError> {
        let fe = |field: String, message: String| ScenarioError::Field { scenario: name.clone(), field, message };
        let map_id = file.map_id.clone().unwrap_or_else(|| sanitize_id(&name));
        if !nomopp_proto::keys::valid_id(&map_id) {
            return Err(fe("map_id".into(), format!("{map_id:?} is not a valid key chunk")));
        }
        file.name = Some(name.clone());
        file.map_id = Some(map_id.clone());
        if !(file.step_s.is_finite() && file.step_s > 0.0 && file.step_s <= 1.0) {
            return Err(fe("step_s".into(), format!("must be in (0, 1], got {}", file.step_s)));
        }
        if !(file.time_limit_s.is_finite() && file.time_limit_s > 0.0) {
            return Err(fe("time_limit_s".into(), format!("must be positive, got {}", file.time_limit_s)));
        }
        if file.robots.is_empty() {
            return Err(fe("robots".into(), "at least one robot is needed".into()));
        }
        let mut ids = std::collections::HashSet::new();
        for (i, r) in file.robots.iter().enumerate() {
            let f = |what: &str| format!("robots[{i}].{what}");
            if !nomopp_proto::keys::valid_id(&r.id) {
                return Err(fe(f("id"), format!("{:?} is not a valid key chunk", r.id)));
            }
            if !ids.insert(r.id.clone()) {
                return Err(fe(f("id"), format!("{:?} is used twice", r.id)));
            }
            for (what, p) in [("start", r.start), ("goal", r.goal)] {
                if !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()) {
                    return Err(fe(f(what), "must be finite".into()));
                }
                if !grid.contains(p.x, p.y) {
                    return Err(fe(f(what), format!("({}, {}) is outside the map", p.x, p.y)));
                }
            }
            let rp = &r.robot;
            for (what, v) in [
                ("robot.radius", rp.radius_m()),
                ("robot.min_turning_radius", rp.min_turning_radius_m()),
                ("robot.speed", rp.speed_mps()),
                ("robot.sensor_range", rp.sensor_range_m()),
                ("robot.fov_deg", rp.fov_deg()),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(fe(f(what), format!("must be positive, got {v}")));
                }
            }
        }
        let mut oids = std::collections::HashSet::new();
        for (i, o) in file.obstacles.iter().enumerate() {
            let f = |what: &str| format!("obstacles[{i}].{what}");
            if !nomopp_proto::keys::valid_id(&o.id) {
                return Err(fe(f("id"), format!("{:?} is not a valid key chunk", o.id)));
            }
            if !oids.insert(o.id.clone()) {
                return Err(fe(f("id"), format!("{:?} is used twice", o.id)));
            }
            if !(o.radius.is_finite() && o.radius > 0.0) {
                return Err(fe(f("radius"), format!("must be positive, got {}", o.radius)));
            }
            if !(o.appear_s.is_finite() && o.appear_s >= 0.0) {
                return Err(fe(f("appear_s"), format!("must not be negative, got {}", o.appear_s)));
            }
            let check_robot = |what: &str, id: &str| {
                if ids.contains(id) {
                    Ok(())
                } else {
                    Err(fe(f(what), format!("no robot {id:?} in this scenario")))
                }
            };
            if let Some(t) = &o.trigger_robot {
                check_robot("trigger_robot", t)?;
            }
            let check_anchor = |a: &PathAnchor| -> Result<(), ScenarioError> {
                check_robot("robot", &a.robot)?;
                if !(0.0..=1.0).contains(&a.fraction) {
                    return Err(fe(f("fraction"), format!("must be in [0, 1], got {}", a.fraction)));
                }
                Ok(())
            };
            let speed_ok = |s: f64| -> Result<(), ScenarioError> {
                if s.is_finite() && s > 0.0 {
                    Ok(())
                } else {
                    Err(fe(f("speed"), format!("must be positive, got {s}")))
                }
            };
            match &o.motion {
                Motion::Stationary { at, on_path } => match (at, on_path) {
                    (Some(_), None) => {}
                    (None, Some(a)) => check_anchor(a)?,
                    _ => return Err(fe(f("at"), "a stationary obstacle needs exactly one of `at` or `on_path`".into())),
                },
                Motion::Line { speed, .. } => speed_ok(*speed)?,
                Motion::Loop { waypoints, speed } => {
                    speed_ok(*speed)?;
                    if waypoints.len() < 2 {
                        return Err(fe(f("waypoints"), "a loop needs at least two waypoints".into()));
                    }
                }
                Motion::CrossPath { anchor, half_span_m, speed } => {
                    speed_ok(*speed)?;
                    check_anchor(anchor)?;
                    if !(half_span_m.is_finite() && *half_span_m > 0.0) {
                        return Err(fe(f("half_span_m"), format!("must be positive, got {half_span_m}")));
                    }
                }
                Motion::RandomWalk { speed, turn_every_s, .. } => {
                    speed_ok(*speed)?;
                    if !(turn_every_s.is_finite() && *turn_every_s > 0.0) {
                        return Err(fe(f("turn_every_s"), format!("must be positive, got {turn_every_s}")));
                    }
                }
            }
        }
        Ok(Scenario { name, map_id, grid: Arc::new(grid), spec: file })
    }
}

/// Turns a name into a valid key chunk (anything odd becomes `_`).
pub fn sanitize_id(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| if matches!(c, '/' | '*' | '$' | '?' | '#' | '@') || c.is_whitespace() { '_' } else { c })
        .take(nomopp_proto::keys::MAX_ID_LEN)
        .collect();
    if s.is_empty() {
        "map".into()
    } else {
        s
    }
}

/// Loads the map a [`MapSpec`] names.
///
/// # Errors
/// [`ScenarioError::Field`] for a spec that names none or both; [`ScenarioError::Map`] when
/// the file does not load.
pub fn load_map_spec(spec: &MapSpec, scenario: &str, base: Option<&Path>) -> Result<OccupancyGrid, ScenarioError> {
    let fe = |message: String| ScenarioError::Field { scenario: scenario.to_string(), field: "map".into(), message };
    match (&spec.builtin, &spec.file) {
        (Some(b), None) => {
            let seed = spec.seed.unwrap_or(1);
            match b.as_str() {
                "maze" => Ok(generate::maze(seed).grid),
                "warehouse" => Ok(generate::warehouse(seed).grid),
                "warehouse-large" => Ok(generate::warehouse_of(&generate::WarehouseLayout::large(), seed)),
                other => Err(fe(format!("unknown builtin map {other:?} (expected maze, warehouse or warehouse-large)"))),
            }
        }
        (None, Some(f)) => {
            let p = resolve(f, base);
            load::load_map(&p).map_err(|source| ScenarioError::Map { scenario: scenario.to_string(), source })
        }
        _ => Err(fe("needs exactly one of `builtin` (with `seed`) or `file`".into())),
    }
}

fn resolve(f: &str, base: Option<&Path>) -> PathBuf {
    let p = PathBuf::from(f);
    if p.is_absolute() {
        return p;
    }
    if let Some(b) = base {
        let joined = b.join(&p);
        if joined.exists() {
            return joined;
        }
    }
    p
}
