//! The fleet as JSON for the page: the `/api/state` snapshot and the live stream's frames,
//! each client's frames resending a robot's plan and last Replan only when they changed
//! ([`Cursor`]).
use super::entries::{PlannerEntry, RobotEntry};
use super::plan::{length_left, Plan};
use super::Fleet;
use crate::limits::ViewLimits;
use nomopp_proto::msg::{Obstacle, Point, Replan, ReplanAction, RobotState};
use nomopp_proto::status::Status;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::time::Instant;

/// What one live-stream client has been sent already: the rev of each robot's details.
#[derive(Debug, Default)]
pub struct Cursor {
    sent: HashMap<String, u64>,
    seq: u64,
}

#[derive(Serialize)]
struct MapMeta<'a> {
    id: &'a str,
    version: u64,
    width: u32,
    height: u32,
    resolution: f64,
    origin: Point,
}

#[derive(Serialize)]
struct RobotOut<'a> {
    id: &'a str,
    color: &'a str,
    map_id: Option<&'a str>,
    x: Option<f64>,
    y: Option<f64>,
    theta: Option<f64>,
    speed: Option<f64>,
    stamp: Option<f64>,
    plan_id: Option<&'a str>,
    radius: f64,
    state: Option<&'a str>,
    left_m: Option<f64>,
    replans: u32,
    waits: u32,
    action: Option<ReplanAction>,
    silent_s: f64,
    rev: u64,
}

#[derive(Serialize)]
struct Details<'a> {
    plan: Option<&'a Plan>,
    replan: Option<&'a Replan>,
}

#[derive(Serialize)]
struct ObstacleOut<'a> {
    map_id: &'a str,
    id: &'a str,
    #[serde(flatten)]
    obstacle: &'a Obstacle,
    /// Seconds since it arrived.
    age_s: f64,
}

#[derive(Serialize)]
struct PlannerOut<'a> {
    instance: &'a str,
    alive: bool,
    status_age_s: Option<f64>,
    version: Option<&'a str>,
    uptime_s: Option<f64>,
    maps: Option<usize>,
    robots: Option<usize>,
    obstacles: Option<u64>,
    refused: Option<u64>,
    plans_answered: Option<u64>,
    plans_failed: Option<u64>,
    replans: Option<u64>,
    replan_p50_ms: Option<f64>,
    replan_p99_ms: Option<f64>,
}

#[derive(Serialize)]
struct FrameOut<'a> {
    seq: u64,
    uptime_s: f64,
    prefix: &'a str,
    maps: Vec<MapMeta<'a>>,
    robots: Vec<RobotOut<'a>>,
    details: BTreeMap<&'a str, Details<'a>>,
    obstacles: Vec<ObstacleOut<'a>>,
    planners: Vec<PlannerOut<'a>>,
    refused: BTreeMap<&'static str, u64>,
}

fn robot_out<'a>(id: &'a str, r: &'a RobotEntry, now: Instant) -> RobotOut<'a> {
    let s = r.state.as_ref();
    let left_m = match (s, &r.plan) {
        (Some(s), Some(p)) => length_left(&p.points, s.pose.x, s.pose.y),
        _ => None,
    }
    .or(r.status_remaining_m);
    RobotOut {
        id,
        color: &r.color,
        map_id: s.map(|s| s.map_id.as_str()),
        x: s.map(|s| s.pose.x),
        y: s.map(|s| s.pose.y),
        theta: s.map(|s| s.pose.theta),
        speed: s.map(|s| s.speed),
        stamp: s.map(|s| s.stamp),
        plan_id: s.and_then(|s| s.plan_id.as_deref()),
        radius: r.radius,
        state: r.state_name.as_deref(),
        left_m,
        replans: r.replans,
        waits: r.waits,
        action: r.last_replan.as_ref().map(|p| p.action),
        silent_s: now.duration_since(r.received).as_secs_f64(),
        rev: r.rev,
    }
}

fn planner_out<'a>(instance: &'a str, p: &'a PlannerEntry, now: Instant) -> PlannerOut<'a> {
    let s = p.status.as_ref();
    PlannerOut {
        instance,
        alive: p.alive,
        status_age_s: p.status_at.map(|t| now.duration_since(t).as_secs_f64()),
        version: s.map(|s| s.version.as_str()),
        uptime_s: s.map(|s| s.uptime_s),
        maps: s.map(|s| s.maps.len()),
        robots: s.map(|s| s.robots.len()),
        obstacles: s.map(|s| s.obstacles.held),
        refused: s.map(|s| s.refused.values().sum()),
        plans_answered: s.map(|s| s.plans.answered),
        plans_failed: s.map(|s| s.plans.failed.values().sum()),
        replans: s.map(|s| s.replans),
        replan_p50_ms: s.map(|s| s.replan_latency_ms.p50),
        replan_p99_ms: s.map(|s| s.replan_latency_ms.p99),
    }
}

impl Fleet {
    /// One frame of the live stream for the client behind `cursor`, as JSON: every map's
    /// geometry, every robot, obstacle and planner, and the plan and last Replan of each
    /// robot whose details changed since this client's previous frame.
    pub fn frame_json(&self, cursor: &mut Cursor) -> String {
        let now = Instant::now();
        cursor.seq += 1;
        cursor.sent.retain(|id, _| self.robots.contains_key(id));
        let mut details = BTreeMap::new();
        for (id, r) in &self.robots {
            if cursor.sent.get(id) != Some(&r.rev) {
                details.insert(id.as_str(), Details { plan: r.plan.as_ref(), replan: r.last_replan.as_ref() });
                cursor.sent.insert(id.clone(), r.rev);
            }
        }
        let frame = FrameOut {
            seq: cursor.seq,
            uptime_s: self.uptime_s(),
            prefix: &self.prefix,
            maps: self
                .maps
                .iter()
                .map(|(id, m)| MapMeta { id, version: m.version, width: m.width, height: m.height, resolution: m.resolution, origin: m.origin })
                .collect(),
            robots: self.robots.iter().map(|(id, r)| robot_out(id, r, now)).collect(),
            details,
            obstacles: self
                .obstacles
                .iter()
                .map(|((m, id), o)| ObstacleOut { map_id: m, id, obstacle: &o.obstacle, age_s: now.duration_since(o.received).as_secs_f64() })
                .collect(),
            planners: self.planners.iter().map(|(i, p)| planner_out(i, p, now)).collect(),
            refused: self.refusals.by_name(),
        };
        serde_json::to_string(&frame).unwrap_or_else(|e| format!(r#"{{"error":{:?}}}"#, e.to_string()))
    }

    /// The `/api/state` snapshot as JSON (docs/view.md has its shape).
    pub fn snapshot_json(&self) -> String {
        let now = Instant::now();
        #[derive(Serialize)]
        struct MapOut {
            version: u64,
            width: u32,
            height: u32,
            resolution: f64,
            origin: Point,
            cells_url: String,
        }
        #[derive(Serialize)]
        struct PlannerSnap<'a> {
            alive: bool,
            status: Option<&'a Status>,
        }
        #[derive(Serialize)]
        struct RobotSnap<'a> {
            color: &'a str,
            state: Option<&'a RobotState>,
            radius: f64,
            state_name: Option<&'a str>,
            left_m: Option<f64>,
            replans: u32,
            waits: u32,
            silent_s: f64,
        }
        #[derive(Serialize)]
        struct Snapshot<'a> {
            prefix: &'a str,
            uptime_s: f64,
            maps: BTreeMap<&'a str, MapOut>,
            robots: BTreeMap<&'a str, RobotSnap<'a>>,
            obstacles: BTreeMap<&'a str, BTreeMap<&'a str, &'a Obstacle>>,
            plans: BTreeMap<&'a str, &'a Plan>,
            replans: BTreeMap<&'a str, &'a Replan>,
            planners: BTreeMap<&'a str, PlannerSnap<'a>>,
            refused: BTreeMap<&'static str, u64>,
            limits: &'a ViewLimits,
        }
        let mut obstacles: BTreeMap<&str, BTreeMap<&str, &Obstacle>> = BTreeMap::new();
        for ((m, id), o) in &self.obstacles {
            obstacles.entry(m.as_str()).or_default().insert(id.as_str(), &o.obstacle);
        }
        let snap = Snapshot {
            prefix: &self.prefix,
            uptime_s: self.uptime_s(),
            maps: self
                .maps
                .iter()
                .map(|(id, m)| {
                    (
                        id.as_str(),
                        MapOut {
                            version: m.version,
                            width: m.width,
                            height: m.height,
                            resolution: m.resolution,
                            origin: m.origin,
                            cells_url: format!("/api/maps/{id}/cells"),
                        },
                    )
                })
                .collect(),
            robots: self
                .robots
                .iter()
                .map(|(id, r)| {
                    let o = robot_out(id, r, now);
                    (
                        id.as_str(),
                        RobotSnap {
                            color: &r.color,
                            state: r.state.as_ref(),
                            radius: r.radius,
                            state_name: r.state_name.as_deref(),
                            left_m: o.left_m,
                            replans: r.replans,
                            waits: r.waits,
                            silent_s: o.silent_s,
                        },
                    )
                })
                .collect(),
            obstacles,
            plans: self.robots.iter().filter_map(|(id, r)| r.plan.as_ref().map(|p| (id.as_str(), p))).collect(),
            replans: self.robots.iter().filter_map(|(id, r)| r.last_replan.as_ref().map(|p| (id.as_str(), p))).collect(),
            planners: self.planners.iter().map(|(i, p)| (i.as_str(), PlannerSnap { alive: p.alive, status: p.status.as_ref() })).collect(),
            refused: self.refusals.by_name(),
            limits: &self.limits,
        };
        serde_json::to_string(&snap).unwrap_or_else(|e| format!(r#"{{"error":{:?}}}"#, e.to_string()))
    }
}
