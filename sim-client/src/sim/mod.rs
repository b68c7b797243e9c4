//! The world loop: robots and obstacles in simulated time, talking to the planner over zenoh.
//!
//! # One run
//! 1. Every robot asks for its first plan (a get on `{p}/plan/{id}`, `track: true`) from its
//!    (jittered) start. The world clock starts at 0 once every first plan has been answered,
//!    so planning speed never changes what happens in the world. Path-anchored obstacles
//!    are placed on the first plans.
//! 2. Each step of `step_s` simulated seconds: take what arrived (liveliness, plan replies,
//!    Replans), move the obstacles, drive each robot (pure pursuit on a kinematic car), check
//!    ground truth (walls, obstacles, robots), and at 10 Hz of simulated time put every robot
//!    state and visible obstacle (stamps are simulated time).
//! 3. Pacing: simulated time runs `speedup` times faster than wall time (1 = `--realtime`).
//!    The planner answers in wall time, so each step also yields to the network: the loop
//!    sleeps until `wall_start + t / speedup`, and at least yields to the runtime every step.
//!    At the default 20x a planner that takes 50 ms to send a Replan costs the robot 1 s of
//!    simulated time, which is the honest price of a slow replanner.
//! 4. The run ends when every robot is home or has failed, or at `time_limit_s` (a timeout).
//!    Obstacles and robots are deleted from the planner's world (`delete` on their keys) at
//!    the end.
//!    Runs follow each other on one monotonic world clock (stamps = run start + simulated
//!    time, the next run 10 s after the last): a clock that went back to 0 each run would
//!    leave the planner holding waits until a time of an earlier run.
//!
//! # Robustness
//! - Planner gone (its liveliness token deleted): every driving robot brakes to a stop at
//!   once (from 1 m/s in 0.67 s), in-flight plan replies are dropped; when a token is back,
//!   each robot asks for a new plan from where it is (counted as a replan).
//! - A `stop` Replan holds the robot; if no later Replan comes within `stop_retry_s`
//!   (default 3 s simulated), it asks for a new plan from where it is.
//! - Error replies are recorded per robot (`error` in the report); a robot whose re-plan
//!   fails retries up to 3 times, 2 s apart, then gives up (the run fails).
//!
//! # Layout
//! - `options`: [`SimOptions`], [`SimError`].
//! - `run_trace`: [`RunTrace`] and what it holds of each robot and obstacle.
//! - `robot`: the per-robot state and its plan requests.
//! - `network`: liveliness, plan requests off the loop, puts.
use crate::net::Alive;
use crate::guard;
use crate::obstacles::SimObstacle;
use crate::report::RunReport;
use crate::scenario::Scenario;
use crate::truth::{clearance, disc_hits_wall, discs_overlap, Contact};
use crate::vehicle::{Applied, Follower, Mode};
use nomopp_proto::keys;
use nomopp_proto::msg::{Pose, Replan, RobotState};
use nomopp_net::MapPublisher;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{HashMap, HashSet};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;
use zenoh::Session;

mod network;
mod options;
mod robot;
mod run_trace;

use network::PlanReply;
use options::zerr;
pub use options::{SimError, SimOptions};
use robot::{adopt_first, Phase, SimRobot};
pub use robot::path_length;
pub use run_trace::{Event, ObstacleTrace, RobotTrace, RunTrace};

/// The simulator: one zenoh session, the published map, the Replan and liveliness
/// subscriptions; [`Sim::run`] plays one run.
pub struct Sim {
    session: Session,
    scenario: Arc<Scenario>,
    opts: SimOptions,
    _map: MapPublisher,
    replans: Subscriber<FifoChannelHandler<Sample>>,
    alive_sub: Subscriber<FifoChannelHandler<Sample>>,
    alive: Alive,
    /// World-clock time at which the current run's simulated time 0 falls: runs follow each
    /// other on one monotonic world clock (stamps never go back, so the planner's holds and
    /// predictions stay valid across runs), while each run reports its own times from 0.
    epoch: f64,
}

impl Sim {
    /// Publishes the scenario's map (put + a queryable for late joiners) and subscribes to
    /// Replans and to the planner's liveliness.
    ///
    /// # Errors
    /// [`SimError::Zenoh`] when a declaration fails.
    pub async fn new(session: Session, scenario: Arc<Scenario>, opts: SimOptions) -> Result<Sim, SimError> {
        let p = &opts.prefix;
        let replans = session.declare_subscriber(format!("{p}/robots/*/replan")).await.map_err(zerr)?;
        let alive_sub = session
            .liveliness()
            .declare_subscriber(keys::alive_planner_all(p))
            .history(true)
            .await
            .map_err(zerr)?;
        let map = MapPublisher::declare(&session, p, &scenario.map_id, &scenario.grid.to_map()).await.map_err(zerr)?;
        Ok(Sim { session, scenario, opts, _map: map, replans, alive_sub, alive: Alive::default(), epoch: 0.0 })
    }

    /// Plays run number `run` with `seed` (start jitter, obstacle timing); returns its
    /// figures and its trace.
    pub async fn run(&mut self, run: u32, seed: u64) -> (RunReport, RunTrace) {
        let sc = self.scenario.clone();
        let spec = &sc.spec;
        let grid = sc.grid.clone();
        let dt = spec.step_s;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let jit = spec.jitter;
        // Each run is a session of its robots (docs/protocol.md, "Robot sessions"): the
        // process id, the wall clock and the run make it unique to this run.
        let started_ms = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis());
        let run_session = format!("sim-{}-{started_ms}-{run}", std::process::id());

        // Robots, with start jitter that keeps the disc free.
        let mut robots: Vec<SimRobot> = spec
            .robots
            .iter()
            .map(|rs| {
                let s: Pose = rs.start.into();
                let mut start = s;
                if jit.start_m > 0.0 || jit.start_rad > 0.0 {
                    let cand = Pose::new(
                        s.x + rng.random_range(-1.0..=1.0) * jit.start_m,
                        s.y + rng.random_range(-1.0..=1.0) * jit.start_m,
                        nomopp_proto::validate::wrap_angle(s.theta + rng.random_range(-1.0..=1.0) * jit.start_rad),
                    );
                    if !disc_hits_wall(&grid, cand.x, cand.y, rs.robot.radius_m() + 0.05) {
                        start = cand;
                    }
                }
                SimRobot::new(rs, start)
            })
            .collect();
        let index: HashMap<String, usize> = robots.iter().enumerate().map(|(i, r)| (r.spec.id.clone(), i)).collect();
        let mut obstacles: Vec<SimObstacle> = spec
            .obstacles
            .iter()
            .map(|o| SimObstacle::new(o, &mut rng, jit.obstacle_time_s, seed, |id| index.get(id).copied()))
            .collect();

        let (tx, mut rx) = mpsc::unbounded_channel::<PlanReply>();
        self.drain_alive();
        // Drop Replans left over from an earlier run.
        while let Ok(Some(_)) = self.replans.try_recv() {}

        // 1. First plans; the clock starts when all are answered.
        for (i, r) in robots.iter_mut().enumerate() {
            self.spawn_request(i, r, false, &tx);
        }
        let mut pending = robots.len();
        let mut interrupted = false;
        while pending > 0 {
            let next = tokio::select! {
                r = rx.recv() => r,
                () = self.opts.interrupt.wait() => {
                    interrupted = true;
                    break;
                }
            };
            let Some((i, gen, res)) = next else { break };
            if gen != robots[i].generation {
                continue;
            }
            pending -= 1;
            let r = &mut robots[i];
            match res {
                Ok(plan) => adopt_first(r, plan, &grid),
                Err(e) => {
                    r.outcome.error = Some(e);
                    r.phase = Phase::Failed;
                }
            }
        }
        for r in robots.iter().filter(|r| !r.trace.global_path.is_empty()) {
            for o in obstacles.iter_mut() {
                if o.waiting_for_anchor() == Some(r.spec.id.as_str()) {
                    o.anchor(&r.trace.global_path, &grid);
                }
            }
        }

        // 2. The loop.
        let publish_every = ((0.1 / dt).round() as u64).max(1);
        let wall0 = Instant::now();
        let mut step: u64 = 0;
        let mut t = 0.0;
        let mut timed_out = false;
        let mut published: HashSet<usize> = HashSet::new();
        while !interrupted {
            // Arrivals: liveliness.
            if self.drain_alive() {
                if self.alive.any() {
                    for r in robots.iter_mut().filter(|r| r.lost_planner) {
                        r.lost_planner = false;
                        r.phase = Phase::NeedPlan { at: t };
                        r.event(t, "planner_back");
                    }
                } else {
                    for r in robots.iter_mut().filter(|r| r.active()) {
                        if let Some(f) = r.follower.as_mut() {
                            f.hold(t);
                        }
                        r.generation += 1; // drop replies in flight
                        r.lost_planner = true;
                        r.phase = Phase::NeedPlan { at: f64::INFINITY };
                        r.event(t, "planner_lost");
                    }
                }
            }
            // Plan replies (re-plans after a stop or the planner's return).
            while let Ok((i, gen, res)) = rx.try_recv() {
                let r = &mut robots[i];
                if gen != r.generation || r.phase != Phase::Requesting {
                    continue;
                }
                match res {
                    Ok(plan) => {
                        let dirs = plan.directions.unwrap_or_default();
                        let plan = plan.base;
                        r.outcome.replanning_time_s += plan.planning_time_s;
                        r.follower = Some(Follower::with_directions(plan.plan_id.clone(), plan.path.clone(), &dirs, &r.car.pose));
                        r.trace.later_paths.push(plan.path);
                        r.phase = Phase::Following;
                        r.failures = 0;
                    }
                    Err(e) => {
                        r.failures += 1;
                        r.outcome.error = Some(e);
                        r.phase = if r.failures > 3 { Phase::Failed } else { Phase::NeedPlan { at: t + 2.0 } };
                    }
                }
            }
            // Replans.
            while let Ok(Some(s)) = self.replans.try_recv() {
                let bytes = s.payload().to_bytes();
                let Ok(value) = serde_json::from_slice::<serde_json::Value>(&bytes) else { continue };
                let extra_time = value.get("planning_time_s").and_then(|v| v.as_f64()).unwrap_or(0.0);
                let Ok(rp) = serde_json::from_value::<Replan>(value) else {
                    tracing::warn!(key = %s.key_expr(), "undecodable Replan");
                    continue;
                };
                let Some(&i) = index.get(&rp.robot_id) else { continue };
                let r = &mut robots[i];
                if r.phase != Phase::Following {
                    continue;
                }
                let Some(f) = r.follower.as_mut() else { continue };
                let same_path = rp.path.as_slice() == f.path();
                tracing::debug!(
                    same_path,
                    robot = %rp.robot_id, t, action = ?rp.action, revision = rp.revision, from = rp.from_index,
                    rejoin = rp.rejoin_index, subpath = rp.subpath.len(), path = rp.path.len(),
                    first = ?rp.path.first(), pose = ?r.car.pose, "replan"
                );
                // The robot drives a new path in its head first and refuses one it can no
                // longer join without touching a wall (a Replan that came too late).
                let mut trial = f.clone();
                let applied = trial.apply(&rp, &r.car.pose, t);
                if applied == Applied::Followed && !guard::joinable(&trial, &r.car, &r.params, &grid, t, guard::LOOKAHEAD_S, dt) {
                    tracing::debug!(robot = %rp.robot_id, t, revision = rp.revision, "replan refused: cannot be joined from here");
                    r.outcome.refused_replans += 1;
                    r.outcome.replans += 1;
                    f.hold(t);
                    r.event(t, "refused");
                    self.spawn_request(i, r, true, &tx);
                    continue;
                }
                *f = trial;
                match applied {
                    Applied::Followed => {
                        if tracing::enabled!(tracing::Level::DEBUG) {
                            let p = f.path();
                            let clear = p.iter().map(|q| clearance(&grid, q.x, q.y, 1.0) - r.params.radius_m).fold(f64::INFINITY, f64::min);
                            let kink = p
                                .windows(2)
                                .map(|w| nomopp_proto::validate::wrap_angle(w[1].theta - w[0].theta).abs())
                                .fold(0.0, f64::max);
                            tracing::debug!(robot = %rp.robot_id, t, min_clearance_m = clear, max_heading_step_rad = kink, "followed path");
                        }
                        r.outcome.replans += 1;
                        r.outcome.replanning_time_s += extra_time;
                        r.trace.later_paths.push(f.path().to_vec());
                        r.event(t, "replan");
                    }
                    Applied::Waiting => {
                        r.outcome.waits += 1;
                        r.outcome.replanning_time_s += extra_time;
                        r.event(t, "wait");
                    }
                    Applied::Stopped => {
                        r.outcome.stops += 1;
                        r.outcome.replanning_time_s += extra_time;
                        r.event(t, "stop");
                    }
                    Applied::Ignored => {}
                }
            }
            // Robots that want a plan, and stops that lasted too long.
            for i in 0..robots.len() {
                let (want, long_stop) = {
                    let r = &robots[i];
                    let long_stop = r.phase == Phase::Following
                        && matches!(r.follower.as_ref().map(|f| f.mode), Some(Mode::Stopped { since }) if t - since >= self.opts.stop_retry_s)
                        && !r.lost_planner;
                    (matches!(r.phase, Phase::NeedPlan { at } if t >= at) && self.alive.any(), long_stop)
                };
                if want || long_stop {
                    let r = &mut robots[i];
                    r.outcome.replans += 1;
                    if let Some(f) = r.follower.as_mut() {
                        f.hold(t);
                    }
                    self.spawn_request(i, r, long_stop, &tx);
                }
            }

            // Obstacles.
            let positions: Vec<(f64, f64)> = robots.iter().map(|r| (r.car.pose.x, r.car.pose.y)).collect();
            let standing: Vec<(f64, f64, f64)> =
                robots.iter().filter(|r| !r.outcome.reached_goal && r.car.speed.abs() < 0.05).map(|r| (r.car.pose.x, r.car.pose.y, r.params.radius_m)).collect();
            let mut appeared = Vec::new();
            for (k, o) in obstacles.iter_mut().enumerate() {
                let before = o.pos;
                if o.update(t, dt, &positions, &grid) {
                    appeared.push(k);
                } else {
                    o.give_way(before, dt, &standing);
                }
            }

            // Robots drive.
            for r in robots.iter_mut() {
                let (v, k) = match (r.phase, r.follower.as_mut()) {
                    (Phase::Following, Some(f)) => f.command(&r.car, &r.params, t, dt),
                    _ => (0.0, 0.0),
                };
                let ds = r.car.step(&r.params, v, k, dt);
                r.outcome.travelled_length += ds;
                if r.lost_planner && r.car.speed == 0.0 && r.trace.events.last().is_some_and(|e| e.kind == "planner_lost") {
                    r.event(t + dt, "halted");
                }
                if r.phase == Phase::Following && r.follower.as_ref().map(|f| f.mode) == Some(Mode::Done) && r.car.speed < 0.05 {
                    r.phase = Phase::Done;
                    r.outcome.reached_goal = true;
                    r.outcome.execution_time_s = t + dt;
                }
            }
            t += dt;
            step += 1;

            // Ground truth.
            for a in 0..robots.len() {
                // A robot whose first plan was refused (start_blocked, ...) never drives: its
                // failure is that answer, not contacts where the scenario put it.
                if robots[a].phase == Phase::Failed && robots[a].trace.global_path.is_empty() {
                    continue;
                }
                let (ax, ay, ar) = (robots[a].car.pose.x, robots[a].car.pose.y, robots[a].params.radius_m);
                let mut now: HashSet<Contact> = HashSet::new();
                let c = clearance(&grid, ax, ay, ar + 1.0) - ar;
                if c < robots[a].outcome.min_wall_clearance_m {
                    robots[a].outcome.min_wall_clearance_m = c;
                }
                if c < -crate::truth::EPS_M {
                    now.insert(Contact::Wall);
                }
                for o in obstacles.iter().filter(|o| o.visible) {
                    if discs_overlap(ax, ay, ar, o.pos.0, o.pos.1, o.radius) {
                        now.insert(Contact::Obstacle(o.id.clone()));
                    }
                }
                for b in 0..robots.len() {
                    if a != b {
                        let rb = &robots[b];
                        if discs_overlap(ax, ay, ar, rb.car.pose.x, rb.car.pose.y, rb.params.radius_m) {
                            now.insert(Contact::Robot(rb.spec.id.clone()));
                        }
                    }
                }
                let r = &mut robots[a];
                let new: Vec<Contact> = now.difference(&r.contacts).cloned().collect();
                for c in new {
                    r.outcome.collisions += 1;
                    r.event(t, "collision");
                    if r.outcome.contacts.len() < 16 {
                        r.outcome.contacts.push(c);
                    }
                }
                r.contacts = now;
            }

            // Publish at 10 Hz (and an obstacle at once when it appears).
            let tick = step % publish_every == 0;
            if tick {
                for r in robots.iter_mut() {
                    let state = RobotState {
                        map_id: sc.map_id.clone(),
                        pose: r.car.pose,
                        speed: r.car.speed.abs(),
                        stamp: self.epoch + t,
                        plan_id: r.follower.as_ref().map(|f| f.plan_id.clone()),
                        session: Some(run_session.clone()),
                    };
                    r.trace.travelled.push((r.car.pose.x, r.car.pose.y));
                    self.put_json(&keys::robot_state(&self.opts.prefix, &r.spec.id), &state).await;
                }
            }
            for (k, o) in obstacles.iter_mut().enumerate() {
                if o.visible && (tick || appeared.contains(&k)) {
                    if tick {
                        o.track.push(o.pos);
                    }
                    published.insert(k);
                    self.put_json(&keys::obstacle(&self.opts.prefix, &sc.map_id, &o.id), &o.message(self.epoch + t)).await;
                }
            }

            // End?
            if robots.iter().all(|r| !r.active()) {
                break;
            }
            if t >= spec.time_limit_s {
                timed_out = true;
                break;
            }
            if self.opts.interrupt.is_set() {
                interrupted = true;
                break;
            }
            // Pacing: sleep until wall_start + t / speedup; always yield.
            if self.opts.speedup > 0.0 {
                let target = wall0 + Duration::from_secs_f64(t / self.opts.speedup);
                let now = Instant::now();
                if target > now {
                    tokio::time::sleep(target - now).await;
                } else {
                    tokio::task::yield_now().await;
                }
            } else {
                tokio::task::yield_now().await;
            }
        }

        // 3. Clean up: withdraw the obstacles and the robots (the planner forgets them and
        //    their tracked plans); the next run starts 10 s later on the world clock.
        self.epoch += t + 10.0;
        let withdrawn = published
            .into_iter()
            .map(|k| keys::obstacle(&self.opts.prefix, &sc.map_id, &obstacles[k].id))
            .chain(robots.iter().map(|r| keys::robot_state(&self.opts.prefix, &r.spec.id)));
        for key in withdrawn {
            if let Err(e) = self.session.delete(&key).await {
                tracing::warn!(key, error = %e, "delete failed");
            }
        }
        let trace = RunTrace {
            robots: robots.iter().map(|r| r.trace.clone()).collect(),
            obstacles: obstacles
                .iter()
                .map(|o| ObstacleTrace { id: o.id.clone(), radius: o.radius, moving: o.is_moving(), track: o.track.clone() })
                .collect(),
        };
        let outcomes = robots
            .into_iter()
            .map(|mut r| {
                if !r.outcome.reached_goal {
                    r.outcome.execution_time_s = t;
                }
                for v in [&mut r.outcome.min_wall_clearance_m, &mut r.outcome.global_path_min_clearance_m] {
                    if !v.is_finite() {
                        *v = 0.0;
                    }
                }
                r.outcome
            })
            .collect();
        let mut report = RunReport::from_outcomes(run, seed, t, timed_out, outcomes);
        if interrupted {
            report.mark_interrupted();
        }
        (report, trace)
    }

    /// The session (to close it).
    pub fn session(&self) -> &Session {
        &self.session
    }
}
