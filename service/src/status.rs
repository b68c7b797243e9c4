//! The status queryable `{p}/status/{instance}`: what the service holds (maps, robots,
//! obstacles), what it refused and why, how its plan queries and Replans went, and its
//! uptime, as one JSON [`Status`] per get (docs/protocol.md, "Status").
use crate::settings::Settings;
use crate::workers::PoolGauge;
use crate::world::World;
use nomopp_planning::supervise::RobotSummary;
use nomopp_proto::msg::Point;
use nomopp_proto::status::{LatencyMs, MapStatus, ObstacleCounts, PlanCounts, RobotStatus, Status};
use std::collections::HashMap;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;
use tokio::sync::watch;
use zenoh::bytes::Encoding;
use zenoh::handlers::FifoChannelHandler;
use zenoh::query::{Query, Queryable};

/// The status as of now.
pub fn snapshot(world: &World, settings: &Settings, pool: &PoolGauge) -> Status {
    let stats = world.stats();
    let now = Instant::now();
    let maps = world
        .map_ids()
        .into_iter()
        .filter_map(|id| world.map(&id))
        .map(|m| {
            let g = &m.grid;
            MapStatus {
                map_id: m.map_id.clone(),
                version: m.version,
                width: g.width() as u32,
                height: g.height() as u32,
                resolution: g.resolution(),
                origin: Point { x: g.origin().0, y: g.origin().1 },
                obstacles: world.obstacles(&m.map_id).len() as u32,
            }
        })
        .collect();
    let tracked: HashMap<String, RobotSummary> = stats.tracker.robots().into_iter().map(|r| (r.robot_id.clone(), r)).collect();
    let robots = world
        .robot_records(now)
        .into_iter()
        .map(|r| {
            let plan = world.tracked_plan(&r.robot_id);
            let summary = tracked.get(&r.robot_id).filter(|s| plan.as_ref().is_some_and(|p| p.plan_id == s.plan_id));
            RobotStatus {
                map_id: r.state.map_id.clone(),
                session: r.session,
                plan_id: plan.as_ref().map(|p| p.plan_id.clone()),
                revision: summary.map_or(0, |s| s.revision),
                last_stamp: r.state.stamp,
                silent_s: r.silent_s,
                state: match (&plan, summary) {
                    (None, _) => "idle".to_string(),
                    (Some(_), Some(s)) => s.activity.as_str().to_string(),
                    (Some(_), None) => "driving".to_string(),
                },
                remaining_m: summary.map(|s| s.remaining_m),
                speed: r.state.speed,
                replans: summary.map_or(0, |s| s.follows + s.waits + s.stops),
                waits: summary.map_or(0, |s| s.waits),
                examined_stamp: summary.and_then(|s| s.examined_stamp),
                robot_id: r.robot_id,
            }
        })
        .collect();
    let (answered, failed) = stats.plans.snapshot();
    let latency = stats.tracker.recent_replan_latency();
    Status {
        instance: settings.instance.clone(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        uptime_s: now.duration_since(stats.started).as_secs_f64(),
        maps,
        robots,
        obstacles: ObstacleCounts {
            held: world.obstacle_count() as u64,
            expired: stats.obstacles_expired.load(Ordering::Relaxed),
            deleted: stats.obstacles_deleted.load(Ordering::Relaxed),
        },
        robots_expired: stats.robots_expired.load(Ordering::Relaxed),
        refused: stats.refusals.all(),
        plans: PlanCounts { queued: pool.queued() as u32, running: pool.running() as u32, answered, failed },
        replans: stats.tracker.replans(),
        replan_latency_ms: LatencyMs {
            samples: latency.samples,
            p50: latency.p50_ms,
            p90: latency.p90_ms,
            p99: latency.p99_ms,
            max: latency.max_ms,
        },
        memory: crate::memory::usage(),
    }
}

/// Answers every get on the status queryable until `stop` fires.
pub(crate) async fn status_task(
    queryable: Queryable<FifoChannelHandler<Query>>,
    world: Arc<World>,
    settings: Arc<Settings>,
    pool: PoolGauge,
    mut stop: watch::Receiver<bool>,
) -> zenoh::Result<()> {
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            q = queryable.recv_async() => {
                let Ok(query) = q else { break };
                let body = match serde_json::to_vec(&snapshot(&world, &settings, &pool)) {
                    Ok(b) => b,
                    Err(e) => {
                        tracing::error!(error = %e, "encoding the status failed");
                        continue;
                    }
                };
                if let Err(e) = query.reply(query.key_expr().clone(), body).encoding(Encoding::APPLICATION_JSON).await {
                    tracing::warn!(error = %e, "status reply failed");
                }
            }
        }
    }
    queryable.undeclare().await
}

/// Forgets silent robots and expires stale obstacles ([`World::expire`]) every `period`
/// until `stop` fires.
pub(crate) async fn sweep_task(world: Arc<World>, period: std::time::Duration, mut stop: watch::Receiver<bool>) -> zenoh::Result<()> {
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            _ = tick.tick() => {
                let gone = world.expire(Instant::now());
                if !gone.robots.is_empty() {
                    tracing::info!(robots = ?gone.robots, "robots silent for the robot timeout forgotten");
                }
                if !gone.obstacles.is_empty() {
                    tracing::info!(count = gone.obstacles.len(), "obstacles not updated within their time to live expired");
                }
            }
        }
    }
    Ok(())
}
