//! Local repair against a full replan (the target: repair time at most 10% of a full
//! Hybrid-A* replan of the same remaining path), and the paper's open-list repair against
//! the window search.
//!
//! On each case-study world a stationary box (radius 0.5 m) is dropped on the global path
//! every 4 m, with the robot 6 m before it. For each repair the whole decision is timed
//! ([`decide`]: prediction, repair, re-check of the spliced path); the full replan is a
//! Hybrid-A* search from the same sub-path start to the goal on the map with the box drawn
//! in (search time only: building that map's distance field is left out, which favours the
//! full replan).
//!
//! `cargo bench -p nomopp-planning --bench repair`
use nomopp_planning::collision::Env;
use nomopp_planning::geom::Pose;
use nomopp_planning::grid::generate;
use nomopp_planning::predict::{point_at_arc_length, Trajectory};
use nomopp_planning::replan::open_list::{OpenListRepair, OpenListThenWindow};
use nomopp_planning::replan::window::WindowRepair;
use nomopp_planning::replan::{decide, Decision, Mover, Repair, ReplanParams, Watched};
use nomopp_planning::search::hybrid_astar::HybridAstar;
use nomopp_planning::search::{Budget, Planner, Problem, RobotModel};
use nomopp_planning::sensing::Sensor;
use std::sync::Arc;
use std::time::Instant;

/// Times every call into the repair it wraps.
struct Timed<'a> {
    inner: &'a dyn Repair,
    spent_s: std::cell::Cell<f64>,
}

impl Repair for Timed<'_> {
    fn repair(&self, env: &Env, problem: &nomopp_planning::replan::RepairProblem<'_>) -> Option<Vec<Pose>> {
        let t0 = Instant::now();
        let r = self.inner.repair(env, problem);
        self.spent_s.set(self.spent_s.get() + t0.elapsed().as_secs_f64());
        r
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let robot = RobotModel { radius_m: 0.3, min_turning_radius_m: 1.0 };
    let params = ReplanParams::default();
    println!(
        "{:<10} {:<22} {:>6} {:>7} {:>6} {:>6} {:>10} {:>10} {:>9} {:>7}",
        "world", "repair", "cases", "follow", "wait", "stop", "decide ms", "repair ms", "full ms", "ratio"
    );
    for (name, world) in [("maze", generate::maze(1)), ("warehouse", generate::warehouse(1))] {
        let env = Env::new(Arc::new(world.grid.clone()), false);
        let problem = Problem { start: world.start, goal: world.goal, robot };
        let global = HybridAstar::default().plan(&problem, &env, &Budget::unlimited()).expect("global plan");
        let path = global.path;
        let total = global.length_m;
        let mut cases = Vec::new();
        let mut s = 8.0;
        while s < total - 8.0 {
            cases.push(s);
            s += 4.0;
        }
        let variants: Vec<(&str, Box<dyn Repair>)> = vec![
            ("open_list (paper)", Box::new(OpenListRepair::default())),
            ("window", Box::new(WindowRepair::default())),
            ("open_list+window", Box::new(OpenListThenWindow::default())),
        ];
        // Full replans, once per case.
        let mut full_ms = Vec::new();
        for &sb in &cases {
            let (bx, by, _) = point_at_arc_length(&path, sb);
            let mut g = world.grid.clone();
            let res = g.resolution();
            let (ox, oy) = g.origin();
            for cy in 0..g.height() {
                for cx in 0..g.width() {
                    let (x, y) = (ox + (cx as f64 + 0.5) * res, oy + (cy as f64 + 0.5) * res);
                    if (x - bx).hypot(y - by) < 0.5 + res {
                        g.set(cx, cy, 100);
                    }
                }
            }
            let env_box = Env::new(Arc::new(g), false);
            let (rx, ry, i) = point_at_arc_length(&path, sb - 6.0 + 0.5);
            let from = Pose::new(rx, ry, path[i + 1].theta);
            let p = Problem { start: from, goal: world.goal, robot };
            let t0 = Instant::now();
            if HybridAstar::default().plan(&p, &env_box, &Budget::with_time_limit(5.0)).is_ok() {
                full_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            }
        }
        let full_median = median(&mut full_ms.clone());
        for (vname, repair) in &variants {
            let (mut follow, mut wait, mut stop) = (0, 0, 0);
            let mut times = Vec::new();
            let mut repair_times = Vec::new();
            let arc = nomopp_planning::predict::cumulative_arc(&path);
            for &sb in &cases {
                let (bx, by, _) = point_at_arc_length(&path, sb);
                let (rx, ry, i) = point_at_arc_length(&path, sb - 6.0);
                let movers = [Mover { id: "box".into(), trajectory: Trajectory::stationary(bx, by, 0.5), needs_sensing: true }];
                let w = Watched {
                    directions: None,
                    path: &path,
                    arc: &arc,
                    robot,
                    sensor: Sensor { range_m: 10.0, fov_deg: 360.0 },
                    cruise_speed_mps: 1.0,
                    pose: Pose::new(rx, ry, path[i].theta),
                    speed_mps: 1.0,
                    stamp: 0.0,
                    progress_index: i,
                    lag_s: 0.0,
                };
                let timed = Timed { inner: repair.as_ref(), spent_s: std::cell::Cell::new(0.0) };
                let t0 = Instant::now();
                let d = decide(&env, &w, &movers, &params, &timed);
                times.push(t0.elapsed().as_secs_f64() * 1e3);
                repair_times.push(timed.spent_s.get() * 1e3);
                match d {
                    Decision::Follow { .. } => follow += 1,
                    Decision::Wait { .. } => wait += 1,
                    Decision::Stop { .. } | Decision::Proceed { .. } => stop += 1,
                    Decision::Clear => {}
                }
            }
            let m = median(&mut times);
            let r = median(&mut repair_times);
            println!(
                "{:<10} {:<22} {:>6} {:>7} {:>6} {:>6} {:>10.3} {:>10.3} {:>9.2} {:>7.3}",
                name,
                vname,
                cases.len(),
                follow,
                wait,
                stop,
                m,
                r,
                full_median,
                r / full_median
            );
        }
    }
}
