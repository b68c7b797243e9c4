//! The zenoh-facing front: a ROS 2 node over rmw_zenoh's conventions that translates to
//! the nomopp protocol and back.
//!
//! It needs nothing of the service's internals, only its public protocol
//! (docs/protocol.md), so it may run in the service's process (`planner-service serve
//! --ros2 rmw-zenoh`) or anywhere on the same zenoh network:
//! - **map in.** An advanced subscriber on `/map` (nav_msgs/OccupancyGrid) with history and
//!   late-publisher detection, which is how rmw_zenoh implements a TRANSIENT_LOCAL
//!   subscription: a map published (into an advanced publisher's cache) before the front
//!   started still arrives. Each grid is converted ([`crate::convert`]) and installed on
//!   `{p}/maps/{map_id}` through `nomopp_net::MapPublisher` (put plus the late-joiner
//!   queryable).
//! - **the action.** `compute_path_to_pose` (nav2_msgs/action/ComputePathToPose):
//!   queryables for `send_goal`, `get_result` and `cancel_goal`, publishers for `feedback`
//!   and `status` (the latter transient local). An accepted goal becomes one plan query on
//!   `{p}/plan/{robot_id}` (`track: false`); its answer becomes the result (the path,
//!   `planning_time`, the mapped error code) and, on success, a put on `/plan`.
//! - **discovery.** rmw_zenoh liveliness tokens for the node, the subscription, the
//!   publishers and the action's services, so `ros2 node list`, `ros2 topic list` and
//!   `ros2 action list` on rmw_zenoh see it.
//!
//! With [`Naming::Bridge`] the same front uses zenoh-bridge-ros2dds's plain keys, needs and
//! sends no attachment and declares no token (the bridge activates its routes on zenoh
//! matching); see docs/ros2.md, "Bridge mode".
//!
//! Everything that arrives is bounded (bytes per payload, goals in flight, goals kept,
//! result waiters); every refusal is counted in [`FrontStats`] and logged at `warn`
//! (the first ten of each kind, then every hundredth).
//!
//! # Layout
//! - `settings`: [`FrontSettings`], [`FrontError`].
//! - `stats`: [`FrontStats`] and the refusal log.
//! - `entities`: names, types and keys of the front's topics and services ([`RosKeys`]).
//! - `map`: the `/map` subscription's samples, converted and installed.
//! - `action`: the action's queries, the goal table and the `status` topic.
//! - `plan`: one goal as a plan query, its result and the `/plan` put.
use crate::cdr;
use crate::naming::{self, EntityKind, NodeInfo};
use std::future::Future;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::{watch, Semaphore};
use zenoh::Session;
use zenoh_ext::{AdvancedPublisherBuilderExt, AdvancedSubscriberBuilderExt, CacheConfig, HistoryConfig, MissDetectionConfig, RecoveryConfig};

mod action;
mod entities;
mod map;
mod plan;
mod settings;
mod stats;

use action::{handle_query, publish_status, Goals};
use entities::{entities, Keys};
pub use entities::{ros_keys, RosKeys};
use map::{install_map, InstalledMap};
use settings::zerr;
pub use settings::{FrontError, FrontSettings, Naming};
pub use stats::FrontStats;

/// rmw_zenoh's heartbeat period of a RELIABLE + TRANSIENT_LOCAL publisher's miss detection.
pub const SAMPLE_MISS_HEARTBEAT: Duration = Duration::from_millis(500);

/// How long the `/map` subscription's history query may take (a big map over a slow link).
const MAP_HISTORY_TIMEOUT: Duration = Duration::from_secs(60);

struct Shared {
    session: Session,
    settings: FrontSettings,
    keys: Keys,
    stats: Arc<FrontStats>,
    map: Mutex<Option<InstalledMap>>,
    goals: Mutex<Goals>,
    in_flight: Arc<Semaphore>,
    waiters: Arc<Semaphore>,
    status_pub: zenoh_ext::AdvancedPublisher<'static>,
    status_gid: [u8; 16],
    plan_pub: zenoh::pubsub::Publisher<'static>,
    plan_gid: [u8; 16],
    /// Sequence numbers, one series per publisher (rmw_zenoh counts gaps per GID as lost).
    status_seq: AtomicU64,
    plan_seq: AtomicU64,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

fn now_time() -> cdr::Time {
    let ns = naming::now_ns();
    cdr::Time { sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX), nanosec: u32::try_from(ns % 1_000_000_000).unwrap_or(0) }
}

/// Runs the front on `session` until `shutdown` completes.
///
/// # Errors
/// [`FrontError`] when the settings are unusable or a declaration fails.
pub async fn run(session: Session, settings: FrontSettings, shutdown: impl Future<Output = ()>) -> Result<(), FrontError> {
    run_with_stats(session, settings, Arc::new(FrontStats::default()), shutdown).await
}

/// [`run`], counting into `stats` (which the caller may watch).
///
/// # Errors
/// As [`run`].
pub async fn run_with_stats(
    session: Session,
    settings: FrontSettings,
    stats: Arc<FrontStats>,
    shutdown: impl Future<Output = ()>,
) -> Result<(), FrontError> {
    settings.check().map_err(FrontError::Settings)?;
    let (keys, list) = entities(&settings);
    let node = NodeInfo {
        domain_id: settings.domain_id,
        zid: session.zid().to_string(),
        node_id: 0,
        enclave: "/".to_string(),
        namespace: naming::normalised_namespace(&settings.namespace),
        name: settings.node_name.clone(),
    };
    let tokens: Vec<(EntityKind, String)> = std::iter::once((EntityKind::Node, naming::liveliness_token(&node, 0, EntityKind::Node, None)))
        .chain(list.iter().zip(1u32..).map(|((kind, t), eid)| (*kind, naming::liveliness_token(&node, eid, *kind, Some(t)))))
        .collect();
    let gid_of = |key_name: &str| {
        list.iter().zip(tokens.iter().skip(1)).find(|((_, t), _)| t.name == key_name).map(|(_, (_, tok))| naming::gid(tok)).unwrap_or_default()
    };
    let plan_gid = gid_of(&list[1].1.name);
    let status_gid = gid_of(&list[6].1.name);

    // Publishers first, then the action's queryables, then the map subscriber, then the
    // tokens: a ROS tool that sees the tokens finds everything declared.
    let plan_pub = session.declare_publisher(keys.plan.clone()).await.map_err(zerr("declare /plan publisher"))?;
    let feedback_pub = session.declare_publisher(keys.feedback.clone()).await.map_err(zerr("declare feedback publisher"))?;
    let status_pub = session
        .declare_publisher(keys.status.clone())
        .cache(CacheConfig::default().max_samples(1))
        // As rmw_zenoh for RELIABLE + TRANSIENT_LOCAL (it also spares the session from
        // needing `timestamping` enabled).
        .sample_miss_detection(MissDetectionConfig::default().sporadic_heartbeat(SAMPLE_MISS_HEARTBEAT))
        .publisher_detection()
        .await
        .map_err(zerr("declare status publisher"))?;
    let shared = Arc::new(Shared {
        session: session.clone(),
        in_flight: Arc::new(Semaphore::new(settings.max_goals_in_flight)),
        waiters: Arc::new(Semaphore::new(settings.max_goals_kept)),
        settings,
        keys,
        stats,
        map: Mutex::new(None),
        goals: Mutex::new(Goals::default()),
        status_pub,
        status_gid,
        plan_pub,
        plan_gid,
        status_seq: AtomicU64::new(1),
        plan_seq: AtomicU64::new(1),
    });

    let (stop_tx, stop_rx) = watch::channel(false);
    let mut tasks = Vec::new();
    for (what, key) in [("send_goal", &shared.keys.send_goal), ("get_result", &shared.keys.get_result), ("cancel_goal", &shared.keys.cancel_goal)] {
        let q = session.declare_queryable(key.clone()).complete(true).await.map_err(zerr("declare action queryable"))?;
        let shared = shared.clone();
        let mut stop = stop_rx.clone();
        tasks.push(tokio::spawn(async move {
            loop {
                tokio::select! {
                    _ = stop.changed() => break,
                    query = q.recv_async() => match query {
                        Ok(query) => handle_query(&shared, what, query).await,
                        Err(_) => break,
                    },
                }
            }
        }));
    }
    let map_sub = session
        .declare_subscriber(shared.keys.map.clone())
        // As rmw_zenoh's RELIABLE + TRANSIENT_LOCAL subscription: history from the caches of
        // publishers, late ones included, recovery of missed samples on heartbeats, and
        // detectable itself.
        .history(HistoryConfig::default().detect_late_publishers().max_samples(1))
        .recovery(RecoveryConfig::default().heartbeat())
        .subscriber_detection()
        .query_timeout(MAP_HISTORY_TIMEOUT)
        .await
        .map_err(zerr("declare /map subscriber"))?;
    {
        let shared = shared.clone();
        let mut stop = stop_rx.clone();
        tasks.push(tokio::spawn(async move {
            let mut publisher: Option<nomopp_net::MapPublisher> = None;
            loop {
                tokio::select! {
                    _ = stop.changed() => break,
                    sample = map_sub.recv_async() => match sample {
                        Ok(sample) => install_map(&shared, &mut publisher, sample.payload()).await,
                        Err(_) => break,
                    },
                }
            }
        }));
    }
    let mut declared = Vec::new();
    match shared.settings.naming {
        Naming::RmwZenoh => {
            for (_, token) in &tokens {
                declared.push(session.liveliness().declare_token(token.clone()).await.map_err(zerr("declare liveliness token"))?);
            }
            tracing::info!(
                domain_id = shared.settings.domain_id,
                map = %shared.keys.map,
                send_goal = %shared.keys.send_goal,
                "ROS 2 front (rmw_zenoh) ready"
            );
        }
        // zenoh-bridge-ros2dds needs no token: it routes a DDS entity it discovers as soon
        // as zenoh matching shows a counterpart on the plain key (docs/ros2.md).
        Naming::Bridge => tracing::info!(
            map = %shared.keys.map,
            plan = %shared.keys.plan,
            send_goal = %shared.keys.send_goal,
            "ROS 2 front (zenoh-bridge-ros2dds naming) ready"
        ),
    }
    publish_status(&shared).await;

    shutdown.await;
    let _ = stop_tx.send(true);
    drop(declared);
    for t in tasks {
        let _ = t.await;
    }
    drop(feedback_pub);
    tracing::info!("ROS 2 front stopped");
    Ok(())
}

fn next_seq(counter: &AtomicU64) -> i64 {
    i64::try_from(counter.fetch_add(1, Ordering::Relaxed)).unwrap_or(i64::MAX)
}

/// The attachment of a put by the publisher with `gid`: rmw_zenoh's, or none for the
/// bridge (which forwards only the payload to DDS).
fn put_attachment(shared: &Shared, counter: &AtomicU64, gid: [u8; 16]) -> Option<zenoh::bytes::ZBytes> {
    match shared.settings.naming {
        Naming::RmwZenoh => {
            Some(naming::Attachment { sequence_number: next_seq(counter), source_timestamp_ns: naming::now_ns(), source_gid: gid }.to_zbytes())
        }
        Naming::Bridge => None,
    }
}
