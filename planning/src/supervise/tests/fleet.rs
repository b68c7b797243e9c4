//! Fleets driven through the tracker on the schedule, stepped in world time by a driver
//! written here: each robot follows its path at its speed, brakes for `wait` and `stop`,
//! takes a `follow`'s path; the judge is stepped geometry (every pair of discs, every 20 ms,
//! and every disc against the walls), not the schedule's own prediction.
use super::*;
use crate::collision::Env;
use crate::predict::{cumulative_arc, point_at_measured, project_onto_measured};
use crate::schedule::tests::joined;
use nomopp_proto::msg::ReplanAction;

const R: f64 = 0.3;
const DT: f64 = 0.02;
const DECEL: f64 = 1.5;

fn line(from: (f64, f64), to: (f64, f64)) -> Vec<Pose> {
    crate::schedule::tests::line(from, to, 0.1)
}

/// A simulated robot.
struct Bot {
    id: String,
    plan_id: String,
    path: Vec<Pose>,
    arc: Vec<f64>,
    s: f64,
    speed: f64,
    cruise: f64,
    /// Standing (braking) until this world time; infinity for a stop.
    hold_until: f64,
    /// Held still by the test (an unforeseen delay) over this world-time window.
    stall: Option<(f64, f64)>,
    /// When it set off (it stands at its start before).
    starts_at: f64,
    waits: u32,
}

impl Bot {
    fn new(id: &str, path: Vec<Pose>, starts_at: f64) -> Self {
        let arc = cumulative_arc(&path);
        Bot { id: id.into(), plan_id: format!("p-{id}"), path, arc, s: 0.0, speed: 0.0, cruise: 1.0, hold_until: f64::NEG_INFINITY, stall: None, starts_at, waits: 0 }
    }

    fn pos(&self) -> (f64, f64) {
        let (x, y, _) = point_at_measured(&self.path, &self.arc, self.s);
        (x, y)
    }

    fn home(&self) -> bool {
        self.arc.last().is_some_and(|l| self.s >= l - 0.05)
    }

    fn step(&mut self, t: f64) {
        let held = t < self.hold_until || t < self.starts_at;
        if self.stall.is_some_and(|(a, b)| t >= a && t < b) {
            self.speed = 0.0;
            return;
        }
        let left = self.arc.last().copied().unwrap_or(0.0) - self.s;
        let want = if held || left <= 0.0 { 0.0 } else { self.cruise.min((2.0 * DECEL * left).sqrt()) };
        self.speed = if want > self.speed { (self.speed + DECEL * DT).min(want) } else { (self.speed - DECEL * DT).max(want) };
        self.s = (self.s + self.speed * DT).min(self.arc.last().copied().unwrap_or(0.0));
    }

    fn apply(&mut self, r: &Replan, t: f64) {
        match r.action {
            ReplanAction::Follow => {
                let (x, y) = self.pos();
                self.path = r.path.clone();
                self.arc = cumulative_arc(&self.path);
                self.s = project_onto_measured(&self.path, &self.arc, x, y, 0).0;
                self.hold_until = f64::NEG_INFINITY;
            }
            ReplanAction::Wait => {
                self.hold_until = t + r.wait_s.unwrap_or(1.0);
                self.waits += 1;
            }
            ReplanAction::Stop => self.hold_until = f64::INFINITY,
        }
    }
}

/// What a run did.
#[derive(Debug)]
struct Outcome {
    /// Closest two robots came, surface to surface, and who and when.
    closest: (f64, String, String, f64),
    /// Closest a robot came to a wall.
    wall_touches: Vec<(String, f64)>,
    home: Vec<(String, bool)>,
    replans: Vec<Replan>,
    makespan: f64,
    /// Every robot's position at every step: `(robot, t, x, y)`.
    track: Vec<(String, f64, f64, f64)>,
}

impl Outcome {
    /// When robot `id` first came within 0.3 m of `p`.
    fn reached(&self, id: &str, p: (f64, f64)) -> Option<f64> {
        self.track.iter().find(|(r, _, x, y)| r == id && (x - p.0).hypot(y - p.1) < 0.3).map(|e| e.1)
    }
}

/// Runs `bots` on `world`'s map `m` until all are home or `t_max`: states at 10 Hz into the
/// tracker, its Replans applied at once.
fn run(world: &TestWorld, mut bots: Vec<Bot>, params: ReplanParams, t_max: f64) -> Outcome {
    for b in &bots {
        track(world, &b.id, &b.plan_id, "m", &b.path);
        if let Some(p) = world.tracked.lock().unwrap().get_mut(&b.id) {
            Arc::make_mut(p).robot.speed = Some(b.cruise);
        }
    }
    let env: Env = world.map("m").unwrap().env.clone();
    let clock = Arc::new(ManualClock::at(0.0));
    let mut tracker = Tracker::new(params, clock.clone());
    let mut out = Outcome { closest: (f64::INFINITY, String::new(), String::new(), 0.0), wall_touches: Vec::new(), home: Vec::new(), replans: Vec::new(), makespan: 0.0, track: Vec::new() };
    let mut t = 0.0;
    let mut k = 0usize;
    while t < t_max && !bots.iter().all(Bot::home) {
        if k % 5 == 0 {
            for i in 0..bots.len() {
                let b = &bots[i];
                let (x, y) = b.pos();
                let (_, _, seg) = point_at_measured(&b.path, &b.arc, b.s);
                let st = RobotState { map_id: "m".into(), pose: Pose::new(x, y, b.path[seg].theta), speed: b.speed, stamp: t, plan_id: Some(b.plan_id.clone()), session: None };
                world.put_robot_state(&b.id, st);
                for r in tracker.handle(world, &Trigger::RobotState(b.id.clone())) {
                    if let Some(target) = bots.iter_mut().find(|x| x.id == r.robot_id) {
                        target.apply(&r, t);
                    }
                    out.replans.push(r);
                }
            }
        }
        for b in bots.iter_mut() {
            b.step(t);
        }
        t += DT;
        k += 1;
        clock.advance(DT);
        for i in 0..bots.len() {
            let (xi, yi) = bots[i].pos();
            out.track.push((bots[i].id.clone(), t, xi, yi));
            if !env.disc_free(xi, yi, R - 0.02) && !out.wall_touches.iter().any(|w| w.0 == bots[i].id) {
                out.wall_touches.push((bots[i].id.clone(), t));
            }
            for j in i + 1..bots.len() {
                let (xj, yj) = bots[j].pos();
                let gap = (xi - xj).hypot(yi - yj) - 2.0 * R;
                if gap < out.closest.0 {
                    out.closest = (gap, bots[i].id.clone(), bots[j].id.clone(), t);
                }
            }
        }
    }
    out.makespan = t;
    out.home = bots.iter().map(|b| (b.id.clone(), b.home())).collect();
    out
}

/// A floor of `w x h` metres at 0.1 m with `blocks` (metre rectangles `x0, y0, x1, y1`)
/// blocked, as map `m`.
fn floor(w: f64, h: f64, blocks: &[(f64, f64, f64, f64)]) -> TestWorld {
    let world = TestWorld::default();
    let (cw, ch) = ((w * 10.0) as usize, (h * 10.0) as usize);
    let mut g = OccupancyGrid::free(cw, ch, 0.1, (0.0, 0.0)).unwrap();
    for &(x0, y0, x1, y1) in blocks {
        for cy in ((y0 * 10.0) as usize)..((y1 * 10.0) as usize).min(ch) {
            for cx in ((x0 * 10.0) as usize)..((x1 * 10.0) as usize).min(cw) {
                g.set(cx, cy, 100);
            }
        }
    }
    world.put_map("m", g);
    world
}

/// The Replans in short: robot, revision, action, reason, whom for, wait.
fn brief(o: &Outcome) -> Vec<String> {
    o.replans
        .iter()
        .map(|r| format!("{} r{} {:?} {} {:?} {:?}", r.robot_id, r.revision, r.action, r.reason.kind, r.reason.obstacle_id, r.wait_s.map(|w| (w * 100.0).round() / 100.0)))
        .collect()
}

fn assert_clean(o: &Outcome) {
    assert!(o.closest.0 > 0.0, "robots touched: {:?}; replans {:#?}", o.closest, brief(o));
    assert!(o.wall_touches.is_empty(), "wall contacts {:?}", o.wall_touches);
    assert!(o.home.iter().all(|h| h.1), "not home after {} s: {:?}; {:?}", o.makespan, o.home, brief(o));
}

fn scheduled() -> ReplanParams {
    ReplanParams { coordination: crate::replan::Coordination::Schedule, ..ReplanParams::default() }
}

#[test]
fn a_head_on_meeting_in_an_aisle_passes_clean() {
    // A 20 m aisle 2.6 m wide (y 3.7 to 6.3) between open ends; two robots swap its ends.
    let world = floor(30.0, 10.0, &[(5.0, 0.0, 25.0, 3.7), (5.0, 6.3, 25.0, 10.0)]);
    let a = Bot::new("a", line((2.0, 5.0), (28.0, 5.0)), 0.0);
    let b = Bot::new("b", line((28.0, 5.0), (2.0, 5.0)), 0.0);
    // 26 m each at 1 m/s: settled when the plans are made, by one passing the other side by
    // side, not by stopping and waiting in turn.
    let o = run(&world, vec![a, b], scheduled(), 35.0);
    assert_clean(&o);
    let steps: Vec<&Replan> = o.replans.iter().filter(|r| r.reason.kind == "scheduled" && r.action == ReplanAction::Follow).collect();
    assert_eq!(steps.len(), 1, "one side step: {:?}", brief(&o));
    assert!(o.replans.iter().all(|r| r.action != ReplanAction::Stop), "{:?}", brief(&o));
}

#[test]
fn a_crossing_at_an_intersection_is_settled_by_a_scheduled_wait() {
    // Two corridors 2.6 m wide crossing at (15, 15); both robots reach the crossing together.
    let world = floor(30.0, 30.0, &[(0.0, 0.0, 13.7, 13.7), (16.3, 0.0, 30.0, 13.7), (0.0, 16.3, 13.7, 30.0), (16.3, 16.3, 30.0, 30.0)]);
    let a = Bot::new("a", line((2.0, 15.0), (28.0, 15.0)), 0.0);
    let b = Bot::new("b", line((15.0, 2.0), (15.0, 28.0)), 0.0);
    let o = run(&world, vec![a, b], scheduled(), 120.0);
    assert_clean(&o);
    let waits: Vec<&Replan> = o.replans.iter().filter(|r| r.action == ReplanAction::Wait).collect();
    assert!(!waits.is_empty(), "a conflict at the crossing must be settled by a wait: {:?}", brief(&o));
    assert!(waits.iter().all(|w| w.reason.kind == "scheduled" && w.robot_id == "b"), "the later mission waits: {:?}", brief(&o));
    assert!(o.replans.iter().all(|r| r.robot_id != "a"), "the first mission keeps its way: {:?}", brief(&o));
    let (ta, tb) = (o.reached("a", (15.0, 15.0)).unwrap(), o.reached("b", (15.0, 15.0)).unwrap());
    assert!(ta < tb, "a crosses first ({ta} s, b at {tb} s)");
}

#[test]
fn three_robots_in_a_cycle_all_get_through() {
    // A 6 x 6 m room at (12..18, 12..18) with corridors 2.6 m wide to the west, east and
    // north; each robot heads for the corridor the next one comes from.
    let world = floor(
        30.0,
        30.0,
        &[(0.0, 0.0, 30.0, 12.0), (0.0, 12.0, 12.0, 13.7), (0.0, 16.3, 12.0, 30.0), (18.0, 12.0, 30.0, 13.7), (18.0, 16.3, 30.0, 30.0), (12.0, 18.0, 13.7, 30.0), (16.3, 18.0, 18.0, 30.0)],
    );
    let west = (2.0, 15.0);
    let east = (28.0, 15.0);
    let north = (15.0, 28.0);
    let centre = (15.0, 15.0);
    let a = Bot::new("a", joined(&[line(west, centre), line(centre, east)]), 0.0);
    let b = Bot::new("b", joined(&[line(east, centre), line(centre, north)]), 0.0);
    let c = Bot::new("c", joined(&[line(north, centre), line(centre, west)]), 0.0);
    // 26 m each: all home within 40 s of world time, none stopped for want of a way.
    let o = run(&world, vec![a, b, c], scheduled(), 40.0);
    assert_clean(&o);
    assert!(o.replans.iter().all(|r| r.action != ReplanAction::Stop), "{:?}", brief(&o));
}

#[test]
fn a_robot_that_runs_late_is_re_timed_and_the_others_adapt() {
    // a (the first mission) is due at the crossing first, b waits for it; then a is held
    // still for 4 s just before the crossing, which the service learns only from its states.
    let world = floor(30.0, 30.0, &[(0.0, 0.0, 13.7, 13.7), (16.3, 0.0, 30.0, 13.7), (0.0, 16.3, 13.7, 30.0), (16.3, 16.3, 30.0, 30.0)]);
    let mut a = Bot::new("a", line((2.0, 15.0), (28.0, 15.0)), 0.0);
    a.stall = Some((10.5, 14.5));
    let b = Bot::new("b", line((15.0, 2.0), (15.0, 28.0)), 0.0);
    let o = run(&world, vec![a, b], scheduled(), 120.0);
    assert_clean(&o);
    // On time, a crosses first and b waits for it (the test above); a's delay is seen in its
    // states, a is re-timed later and b, re-timed against it, crosses first.
    let (ta, tb) = (o.reached("a", (15.0, 15.0)).unwrap(), o.reached("b", (15.0, 15.0)).unwrap());
    assert!(tb < ta, "b crosses while a stands ({tb} s, a at {ta} s): {:?}", brief(&o));
}

#[test]
fn a_robot_behind_a_slower_one_that_yields_to_it_follows_instead_of_running_into_it() {
    // An aisle 1.6 m wide (y 4.2 to 5.8), too narrow to pass in, open to the north at x 11-13.
    // b (which yields to a) drives it at 0.5 m/s from x = 5 and turns out north at x = 12; a
    // comes from x = 2 at 1 m/s and would catch b up at x = 8. b cannot leave a's way, so a
    // must keep behind it: ignored while it drives, b was caught up with and driven into.
    let world = floor(30.0, 20.0, &[(0.0, 0.0, 30.0, 4.2), (0.0, 5.8, 11.0, 20.0), (13.0, 5.8, 30.0, 20.0)]);
    let a = Bot::new("a", line((2.0, 5.0), (28.0, 5.0)), 0.0);
    let mut b = Bot::new("b", joined(&[line((5.0, 5.0), (12.0, 5.0)), line((12.0, 5.0), (12.0, 18.0))]), 0.0);
    b.cruise = 0.5;
    let reactive = ReplanParams { coordination: crate::replan::Coordination::Reactive, ..ReplanParams::default() };
    let o = run(&world, vec![a, b], reactive, 80.0);
    assert_clean(&o);
    assert!(o.replans.iter().any(|r| r.robot_id == "a" && r.reason.obstacle_id.as_deref() == Some("b")), "a held back for b: {:?}", brief(&o));
}
