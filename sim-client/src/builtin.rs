//! Built-in scenarios, by name: the paper's two case studies and a fleet.
//!
//! - `complex-maze` (paper Fig. 5, Table I): [`generate::maze`] with the goal moved to the
//!   maze cell about 52 m (straight line) from the start; two stationary obstacles dropped on
//!   the robot's global path as it comes near, two moving ones crossing it.
//! - `warehouse-pickup` (Fig. 6, Table II): [`generate::warehouse`], dock corner to a pickup
//!   in the far corner about 61 m away; two stationary obstacles dropped on the path, two
//!   crossing it, one walking up and down the first cross aisle.
//! - `fleet`: ten robots from the dock to the ends of the aisles (goals permuted so routes
//!   cross), two obstacles walking the cross aisles and one random walker.
//!
//! Starts and goals are free by construction (corridor and aisle centres of the generated
//! worlds), and each is checked with [`crate::truth::clearance`].
use crate::scenario::{Jitter, MapSpec, Motion, ObstacleSpec, PathAnchor, RobotSpec, Scenario, ScenarioError, ScenarioFile};
use crate::truth::clearance;
use nomopp_proto::msg::{PlannerKind, Point, Pose, RobotParams};
use nomopp_planning::grid::{generate, OccupancyGrid};
use std::f64::consts::{FRAC_PI_2, PI};

/// The built-in names.
pub const NAMES: [&str; 5] = ["complex-maze", "warehouse-pickup", "fleet", "fleet-swap", "fleet-large"];

/// The seed of the generated map of every built-in.
pub const MAP_SEED: u64 = 1;

/// The built-in scenario `name`, or `None` when there is none by that name.
pub fn by_name(name: &str) -> Option<Result<Scenario, ScenarioError>> {
    let (file, grid) = match name {
        "complex-maze" => complex_maze(MAP_SEED),
        "warehouse-pickup" => warehouse_pickup(MAP_SEED),
        "fleet" => fleet(MAP_SEED),
        "fleet-swap" => fleet_swap(MAP_SEED),
        "fleet-large" => fleet_large(MAP_SEED),
        _ => return None,
    };
    Some(Scenario::with_grid(file, name.to_string(), grid))
}

fn robot(id: &str, start: Pose, goal: Pose) -> RobotSpec {
    RobotSpec {
        id: id.into(),
        start: start.into(),
        goal: goal.into(),
        robot: RobotParams {
            radius: Some(RobotParams::DEFAULT_RADIUS_M),
            min_turning_radius: Some(RobotParams::DEFAULT_MIN_TURNING_RADIUS_M),
            speed: Some(RobotParams::DEFAULT_SPEED_MPS),
            sensor_range: Some(RobotParams::DEFAULT_SENSOR_RANGE_M),
            fov_deg: Some(RobotParams::DEFAULT_FOV_DEG),
        },
        planner: PlannerKind::HybridAstar,
    }
}

fn on_path(id: &str, fraction: f64, offset_m: f64) -> ObstacleSpec {
    ObstacleSpec {
        id: id.into(),
        radius: 0.3,
        appear_s: 0.0,
        trigger_distance_m: Some(8.0),
        trigger_robot: None,
        motion: Motion::Stationary {
            at: None,
            on_path: Some(PathAnchor { robot: "r1".into(), fraction, offset_m }),
        },
    }
}

fn crossing(id: &str, fraction: f64, speed: f64) -> ObstacleSpec {
    ObstacleSpec {
        id: id.into(),
        radius: 0.3,
        appear_s: 0.0,
        trigger_distance_m: None,
        trigger_robot: None,
        motion: Motion::CrossPath {
            anchor: PathAnchor { robot: "r1".into(), fraction, offset_m: 0.0 },
            half_span_m: 1.2,
            speed,
        },
    }
}

fn line(id: &str, from: (f64, f64), to: (f64, f64), speed: f64) -> ObstacleSpec {
    ObstacleSpec {
        id: id.into(),
        radius: 0.3,
        appear_s: 0.0,
        trigger_distance_m: None,
        trigger_robot: None,
        motion: Motion::Line { from: Point { x: from.0, y: from.1 }, to: Point { x: to.0, y: to.1 }, speed },
    }
}

fn file(name: &str, builtin: &str, robots: Vec<RobotSpec>, obstacles: Vec<ObstacleSpec>, limit: f64) -> ScenarioFile {
    ScenarioFile {
        name: Some(name.into()),
        map: MapSpec { builtin: Some(builtin.into()), seed: Some(MAP_SEED), file: None },
        map_id: Some(name.into()),
        robots,
        obstacles,
        step_s: 0.05,
        time_limit_s: limit,
        jitter: Jitter::default(),
    }
}

/// The free point within `search_m` of `(x, y)` farthest from any wall (a corridor centre),
/// nearest to `(x, y)` among equals.
pub fn corridor_centre(grid: &OccupancyGrid, x: f64, y: f64, search_m: f64) -> (f64, f64) {
    let res = grid.resolution();
    let n = (search_m / res).ceil() as i64;
    let mut best = (f64::NEG_INFINITY, 0.0, x, y);
    for i in -n..=n {
        for j in -n..=n {
            let (px, py) = (x + i as f64 * res, y + j as f64 * res);
            let d = (px - x).hypot(py - y);
            if d > search_m || !grid.contains(px, py) {
                continue;
            }
            // Clearance rounded to 5 cm, so that nearness decides between near-equals.
            let c = (clearance(grid, px, py, 2.0) / 0.05).floor();
            if c > best.0 || (c == best.0 && d < best.1) {
                best = (c, d, px, py);
            }
        }
    }
    (best.2, best.3)
}

/// The axis heading at `(x, y)` with the most room behind it (the way a robot drives in).
fn arrival_heading(grid: &OccupancyGrid, x: f64, y: f64) -> f64 {
    let mut best = (f64::NEG_INFINITY, 0.0);
    for theta in [0.0, FRAC_PI_2, PI, -FRAC_PI_2] {
        let room = (1..=15)
            .map(|k| {
                let d = k as f64 * 0.1;
                clearance(grid, x - d * f64::cos(theta), y - d * f64::sin(theta), 1.5)
            })
            .fold(f64::INFINITY, f64::min);
        if room > best.0 + 1e-9 {
            best = (room, theta);
        }
    }
    best.1
}

/// `complex-maze`: see the module docs. Returns the file form and its grid.
pub fn complex_maze(seed: u64) -> (ScenarioFile, OccupancyGrid) {
    let w = generate::maze(seed);
    let (s, g) = (w.start, w.goal);
    let d = (g.x - s.x).hypot(g.y - s.y);
    let k = (52.0 / d).min(1.0);
    let (gx, gy) = corridor_centre(&w.grid, s.x + (g.x - s.x) * k, s.y + (g.y - s.y) * k, 1.6);
    let goal = Pose::new(gx, gy, arrival_heading(&w.grid, gx, gy));
    let robots = vec![robot("r1", s, goal)];
    let obstacles = vec![
        on_path("s1", 0.3, 0.4),
        on_path("s2", 0.65, -0.4),
        crossing("m1", 0.45, 0.4),
        crossing("m2", 0.82, 0.4),
    ];
    (file("complex-maze", "maze", robots, obstacles, 240.0), w.grid)
}

/// `warehouse-pickup`: see the module docs.
pub fn warehouse_pickup(seed: u64) -> (ScenarioFile, OccupancyGrid) {
    let w = generate::warehouse(seed);
    let start = Pose::new(0.9, 0.9, 0.0);
    let goal = Pose::new(48.5, 38.5, 0.0);
    let (start, goal) = if clearance(&w.grid, start.x, start.y, 1.0) >= 0.5 && clearance(&w.grid, goal.x, goal.y, 1.0) >= 0.5 {
        (start, goal)
    } else {
        (w.start, w.goal)
    };
    let robots = vec![robot("r1", start, goal)];
    let obstacles = vec![
        on_path("s1", 0.35, 0.4),
        on_path("s2", 0.7, -0.4),
        crossing("m1", 0.5, 0.4),
        crossing("m2", 0.88, 0.4),
        line("m3", (18.5, 3.0), (18.5, 36.0), 0.5),
    ];
    (file("warehouse-pickup", "warehouse", robots, obstacles, 240.0), w.grid)
}

/// Aisle-centre y coordinates of the generated warehouse, bottom area to top corridor.
const FLEET_LANES_Y: [f64; 10] = [2.6, 7.3, 10.9, 14.5, 18.1, 21.7, 25.3, 28.9, 32.5, 37.3];

/// `fleet`: see the module docs.
pub fn fleet(seed: u64) -> (ScenarioFile, OccupancyGrid) {
    let w = generate::warehouse(seed);
    let n = FLEET_LANES_Y.len();
    let robots = (0..n)
        .map(|i| {
            let j = (i + n / 2) % n;
            let gx = if j == 0 || j == n - 1 { 44.0 } else { 40.5 };
            robot(&format!("r{}", i + 1), Pose::new(1.5, FLEET_LANES_Y[i], 0.0), Pose::new(gx, FLEET_LANES_Y[j], 0.0))
        })
        .collect();
    let obstacles = vec![
        line("m1", (18.5, 3.0), (18.5, 36.0), 0.4),
        line("m2", (33.5, 36.0), (33.5, 3.0), 0.5),
        ObstacleSpec {
            id: "w1".into(),
            radius: 0.3,
            appear_s: 0.0,
            trigger_distance_m: None,
            trigger_robot: None,
            motion: Motion::RandomWalk { start: Point { x: 25.0, y: 37.3 }, speed: 0.3, seed: 7, turn_every_s: 2.0 },
        },
    ];
    (file("fleet", "warehouse", robots, obstacles, 300.0), w.grid)
}

/// A random walker (a person) from `start` at `speed`.
fn walker(id: &str, start: (f64, f64), speed: f64, seed: u64) -> ObstacleSpec {
    ObstacleSpec {
        id: id.into(),
        radius: 0.3,
        appear_s: 0.0,
        trigger_distance_m: None,
        trigger_robot: None,
        motion: Motion::RandomWalk { start: Point { x: start.0, y: start.1 }, speed, seed, turn_every_s: 2.0 },
    }
}

/// `fleet-swap`: twelve robots change sides of the case-study warehouse, six from the dock
/// on the left to the corridor on the right and six the other way, through the same aisles:
/// head-on traffic in the aisles and the cross aisles; two people walk the cross aisles.
pub fn fleet_swap(seed: u64) -> (ScenarioFile, OccupancyGrid) {
    let w = generate::warehouse(seed);
    let lanes = [2.6, 10.9, 18.1, 25.3, 32.5, 37.3];
    let n = lanes.len();
    let mut robots = Vec::new();
    for i in 0..n {
        robots.push(robot(&format!("w{}", i + 1), Pose::new(1.5, lanes[i], 0.0), Pose::new(47.5, lanes[(i + 1) % n], 0.0)));
        robots.push(robot(&format!("e{}", i + 1), Pose::new(47.5, lanes[(i + 3) % n], PI), Pose::new(1.5, lanes[(i + 4) % n], PI)));
    }
    let obstacles = vec![line("p1", (18.5, 3.0), (18.5, 36.0), 0.4), walker("p2", (33.5, 20.0), 0.3, 11)];
    (file("fleet-swap", "warehouse", robots, obstacles, 300.0), w.grid)
}

/// `fleet-large`: forty robots on a 100 x 60 m warehouse, twenty from the dock on the left
/// to the corridor on the right and twenty back, with forklifts driving the three cross
/// aisles and people walking the corridors.
pub fn fleet_large(seed: u64) -> (ScenarioFile, OccupancyGrid) {
    let layout = generate::WarehouseLayout::large();
    let grid = generate::warehouse_of(&layout, seed);
    let lanes: Vec<f64> = (0..layout.rows).map(|k| layout.aisle_y(k)).chain(std::iter::once(layout.top_corridor_y())).collect();
    let n = lanes.len();
    let mut robots = Vec::new();
    for i in 0..20 {
        let (from, to) = (lanes[i % n], lanes[(i + 5) % n]);
        let x0 = if i < n { 1.5 } else { 3.5 };
        robots.push(robot(&format!("w{:02}", i + 1), Pose::new(x0, from, 0.0), Pose::new(if i < n { 97.5 } else { 96.0 }, to, 0.0)));
        let (from, to) = (lanes[(i + 2) % n], lanes[(i + 9) % n]);
        let x0 = if i < n { 98.3 } else { 96.3 };
        robots.push(robot(&format!("e{:02}", i + 1), Pose::new(x0, from, PI), Pose::new(if i < n { 2.5 } else { 4.0 }, to, PI)));
    }
    let top = layout.top_corridor_y();
    let mut obstacles = Vec::new();
    for (k, x) in [26.5, 49.5, 72.5].into_iter().enumerate() {
        obstacles.push(ObstacleSpec {
            radius: 0.5,
            ..line(&format!("forklift{}", k + 1), (x, 3.0), (x, top), 0.8)
        });
    }
    for (k, (x, y)) in [(20.0, top), (60.0, top), (40.0, 2.5), (85.0, 2.5)].into_iter().enumerate() {
        obstacles.push(walker(&format!("person{}", k + 1), (x, y), 0.4, 21 + k as u64));
    }
    let mut f = file("fleet-large", "warehouse-large", robots, obstacles, 600.0);
    f.map.builtin = Some("warehouse-large".into());
    (f, grid)
}

/// A scenario written out as its file form (for `scenarios/*.json` and docs).
pub fn to_json(file: &ScenarioFile) -> String {
    serde_json::to_string_pretty(file).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::truth::disc_hits_wall;

    #[test]
    fn builtins_load_and_have_free_starts_and_goals() {
        for name in NAMES {
            let s = by_name(name).unwrap().unwrap();
            for r in &s.spec.robots {
                for p in [r.start, r.goal] {
                    assert!(!disc_hits_wall(&s.grid, p.x, p.y, 0.3 + 0.1), "{name} {} {:?}", r.id, p);
                }
            }
        }
    }

    #[test]
    fn case_study_distances_are_the_papers() {
        let d = |name: &str| {
            let s = by_name(name).unwrap().unwrap();
            let r = &s.spec.robots[0];
            (r.goal.x - r.start.x).hypot(r.goal.y - r.start.y)
        };
        let maze = d("complex-maze");
        assert!((50.0..=54.0).contains(&maze), "{maze}");
        let wh = d("warehouse-pickup");
        assert!((59.0..=63.0).contains(&wh), "{wh}");
        assert!(by_name("fleet").unwrap().unwrap().spec.robots.len() >= 10);
        assert!(by_name("nope").is_none());
    }
}
