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
//! Everything that arrives is bounded (bytes per payload, goals in flight, goals kept,
//! result waiters); every refusal is counted in [`FrontStats`] and logged at `warn`
//! (the first ten of each kind, then every hundredth).
use crate::cdr::{self, nav2_error, GoalStatus};
use crate::convert::{self, UnknownCells};
use crate::naming::{self, type_hash, type_name, Attachment, EntityKind, NodeInfo, Qos, TopicInfo};
use nomopp_proto::error::{Error as ProtoError, ErrorCode};
use nomopp_proto::keys;
use nomopp_proto::msg::{Map, PlanResponse, PlannerKind};
use std::collections::{HashMap, VecDeque};
use std::future::Future;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::{watch, Semaphore};
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::query::Query;
use zenoh::Session;
use zenoh_ext::{AdvancedPublisherBuilderExt, AdvancedSubscriberBuilderExt, CacheConfig, HistoryConfig, MissDetectionConfig, RecoveryConfig};

/// rmw_zenoh's heartbeat period of a RELIABLE + TRANSIENT_LOCAL publisher's miss detection.
pub const SAMPLE_MISS_HEARTBEAT: Duration = Duration::from_millis(500);

/// How long the `/map` subscription's history query may take (a big map over a slow link).
const MAP_HISTORY_TIMEOUT: Duration = Duration::from_secs(60);

/// What the front is and how much it accepts.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontSettings {
    /// The nomopp key prefix.
    pub prefix: String,
    /// ROS domain id (the first chunk of every ROS key).
    pub domain_id: u32,
    /// ROS namespace of the node and of its relative names; empty for none.
    pub namespace: String,
    /// The node's name.
    pub node_name: String,
    /// The map id under which `/map` is installed.
    pub map_id: String,
    /// The robot id of the plan queries (the last chunk of `{p}/plan/{robot_id}`).
    pub robot_id: String,
    /// The map topic, relative to the namespace unless it starts with `/`.
    pub map_topic: String,
    /// The topic each path is published on.
    pub plan_topic: String,
    /// The action's name.
    pub action_name: String,
    /// What unknown cells become.
    pub unknown: UnknownCells,
    /// Largest OccupancyGrid accepted, bytes.
    pub max_map_bytes: usize,
    /// Largest action request accepted, bytes.
    pub max_request_bytes: usize,
    /// Goals planned at once; more are not accepted.
    pub max_goals_in_flight: usize,
    /// Goals remembered (for get_result, cancel and status); the oldest finished go first.
    pub max_goals_kept: usize,
    /// How long a plan query may take.
    pub plan_timeout: Duration,
}

impl Default for FrontSettings {
    fn default() -> Self {
        FrontSettings {
            prefix: keys::DEFAULT_PREFIX.to_string(),
            domain_id: 0,
            namespace: String::new(),
            node_name: "nomopp_planner".to_string(),
            map_id: "ros".to_string(),
            robot_id: "ros".to_string(),
            map_topic: "map".to_string(),
            plan_topic: "plan".to_string(),
            action_name: "compute_path_to_pose".to_string(),
            unknown: UnknownCells::Occupied,
            max_map_bytes: 64 << 20,
            max_request_bytes: 64 << 10,
            max_goals_in_flight: 16,
            max_goals_kept: 256,
            plan_timeout: Duration::from_secs(10),
        }
    }
}

impl FrontSettings {
    /// Checks the settings.
    ///
    /// # Errors
    /// A message naming the first unusable setting.
    pub fn check(&self) -> Result<(), String> {
        if !keys::valid_id(&self.map_id) {
            return Err(format!("ROS map id {:?} is not a valid key chunk", self.map_id));
        }
        if !keys::valid_id(&self.robot_id) {
            return Err(format!("ROS robot id {:?} is not a valid key chunk", self.robot_id));
        }
        if self.domain_id > 232 {
            return Err(format!("ROS domain id {} is over 232", self.domain_id));
        }
        for (what, name) in [("namespace", &self.namespace), ("node name", &self.node_name), ("map topic", &self.map_topic),
            ("plan topic", &self.plan_topic), ("action name", &self.action_name)]
        {
            let ok_chars = name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/');
            if !ok_chars || name.contains("//") {
                return Err(format!("ROS {what} {name:?}: only letters, digits, '_' and single '/' are allowed"));
            }
        }
        if self.node_name.is_empty() || self.node_name.contains('/') {
            return Err(format!("ROS node name {:?} must be one non-empty name", self.node_name));
        }
        if self.max_goals_in_flight == 0 || self.max_goals_kept < self.max_goals_in_flight {
            return Err("goals in flight must be at least 1 and at most the goals kept".to_string());
        }
        Ok(())
    }
}

/// Why the front could not start.
#[derive(Debug, thiserror::Error)]
pub enum FrontError {
    /// The settings are unusable.
    #[error("ROS 2 front settings: {0}")]
    Settings(String),
    /// A zenoh declaration failed.
    #[error("ROS 2 front: zenoh: {what}: {message}")]
    Zenoh {
        /// What the front was declaring.
        what: &'static str,
        /// zenoh's message.
        message: String,
    },
}

fn zerr(what: &'static str) -> impl FnOnce(zenoh::Error) -> FrontError {
    move |e| FrontError::Zenoh { what, message: e.to_string() }
}

/// Counters of what the front did and refused.
#[derive(Debug, Default)]
pub struct FrontStats {
    /// Maps installed.
    pub maps_installed: AtomicU64,
    /// Goals accepted.
    pub goals_accepted: AtomicU64,
    /// Goals that ended with a path.
    pub goals_succeeded: AtomicU64,
    /// Goals that ended without one.
    pub goals_aborted: AtomicU64,
    /// Payloads over their limit.
    pub refused_oversized: AtomicU64,
    /// Payloads that are not the expected CDR message, or maps that do not convert.
    pub refused_malformed: AtomicU64,
    /// Queries without a readable rmw_zenoh attachment.
    pub refused_attachment: AtomicU64,
    /// Goals not accepted: too many in flight, or the id is in use.
    pub refused_busy: AtomicU64,
}

impl FrontStats {
    /// Total refusals of every kind.
    pub fn refusals(&self) -> u64 {
        [&self.refused_oversized, &self.refused_malformed, &self.refused_attachment, &self.refused_busy]
            .iter()
            .map(|c| c.load(Ordering::Relaxed))
            .sum()
    }
}

fn refuse(counter: &AtomicU64, kind: &'static str, detail: &dyn std::fmt::Display) {
    let n = counter.fetch_add(1, Ordering::Relaxed) + 1;
    // `is_multiple_of` is newer than the workspace's rust-version (1.85).
    #[allow(clippy::manual_is_multiple_of)]
    if n <= 10 || n % 100 == 0 {
        tracing::warn!(kind, count = n, "ROS 2 front refused: {detail}");
    }
}

/// The keys of the front's topics and services.
#[derive(Debug, Clone)]
struct Keys {
    map: String,
    plan: String,
    send_goal: String,
    get_result: String,
    cancel_goal: String,
    feedback: String,
    status: String,
}

/// Names (fully qualified) and types of the front's entities, with their keys.
fn entities(s: &FrontSettings) -> (Keys, Vec<(EntityKind, TopicInfo)>) {
    let ns = naming::normalised_namespace(&s.namespace);
    let action = naming::fully_qualified(&ns, &s.action_name);
    let topic = |name: String, ty: &str, hash: &str, qos: Qos| TopicInfo { name, type_name: ty.to_string(), type_hash: hash.to_string(), qos };
    let map = topic(naming::fully_qualified(&ns, &s.map_topic), type_name::OCCUPANCY_GRID, type_hash::OCCUPANCY_GRID, Qos::MAP);
    let plan = topic(naming::fully_qualified(&ns, &s.plan_topic), type_name::PATH, type_hash::PATH, Qos::PLAN);
    let send_goal = topic(format!("{action}/_action/send_goal"), type_name::COMPUTE_PATH_TO_POSE_SEND_GOAL,
        type_hash::COMPUTE_PATH_TO_POSE_SEND_GOAL, Qos::SERVICES);
    let get_result = topic(format!("{action}/_action/get_result"), type_name::COMPUTE_PATH_TO_POSE_GET_RESULT,
        type_hash::COMPUTE_PATH_TO_POSE_GET_RESULT, Qos::SERVICES);
    let cancel_goal = topic(format!("{action}/_action/cancel_goal"), type_name::CANCEL_GOAL, type_hash::CANCEL_GOAL, Qos::SERVICES);
    let feedback = topic(format!("{action}/_action/feedback"), type_name::COMPUTE_PATH_TO_POSE_FEEDBACK_MESSAGE,
        type_hash::COMPUTE_PATH_TO_POSE_FEEDBACK_MESSAGE, Qos::ACTION_FEEDBACK);
    let status = topic(format!("{action}/_action/status"), type_name::GOAL_STATUS_ARRAY, type_hash::GOAL_STATUS_ARRAY, Qos::ACTION_STATUS);
    let key = |t: &TopicInfo| naming::data_key(s.domain_id, &t.name, &t.type_name, &t.type_hash);
    let keys = Keys {
        map: key(&map),
        plan: key(&plan),
        send_goal: key(&send_goal),
        get_result: key(&get_result),
        cancel_goal: key(&cancel_goal),
        feedback: key(&feedback),
        status: key(&status),
    };
    let list = vec![
        (EntityKind::Subscription, map),
        (EntityKind::Publisher, plan),
        (EntityKind::Service, send_goal),
        (EntityKind::Service, get_result),
        (EntityKind::Service, cancel_goal),
        (EntityKind::Publisher, feedback),
        (EntityKind::Publisher, status),
    ];
    (keys, list)
}

/// The ROS key of each of the front's topics and services, for clients and tests.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RosKeys {
    /// `/map`.
    pub map: String,
    /// `/plan`.
    pub plan: String,
    /// The action's goal service.
    pub send_goal: String,
    /// The action's result service.
    pub get_result: String,
    /// The action's cancel service.
    pub cancel_goal: String,
    /// The action's feedback topic.
    pub feedback: String,
    /// The action's status topic.
    pub status: String,
}

/// The keys the front with `settings` uses.
pub fn ros_keys(settings: &FrontSettings) -> RosKeys {
    let (k, _) = entities(settings);
    RosKeys { map: k.map, plan: k.plan, send_goal: k.send_goal, get_result: k.get_result, cancel_goal: k.cancel_goal, feedback: k.feedback, status: k.status }
}

/// The map the front installed last, as the protocol holds it, with its ROS frame.
#[derive(Debug, Clone)]
struct InstalledMap {
    map: Map,
    frame_id: String,
}

/// One goal's state.
struct GoalEntry {
    info: cdr::GoalInfo,
    status: i8,
    /// `Some((status, result))` once it has ended.
    outcome: watch::Sender<Option<(i8, cdr::ComputePathToPoseResult)>>,
}

#[derive(Default)]
struct Goals {
    order: VecDeque<cdr::Uuid>,
    by_id: HashMap<cdr::Uuid, GoalEntry>,
}

impl Goals {
    fn status_array(&self) -> cdr::GoalStatusArray {
        cdr::GoalStatusArray {
            status_list: self.order.iter().filter_map(|id| self.by_id.get(id)).map(|g| GoalStatus { goal_info: g.info, status: g.status }).collect(),
        }
    }

    /// Forgets the oldest finished goals until at most `keep` remain.
    fn trim(&mut self, keep: usize) {
        while self.order.len() > keep {
            let Some(pos) = self.order.iter().position(|id| self.by_id.get(id).is_some_and(|g| g.outcome.borrow().is_some())) else {
                break;
            };
            if let Some(id) = self.order.remove(pos) {
                self.by_id.remove(&id);
            }
        }
    }
}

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
    for (_, token) in &tokens {
        declared.push(session.liveliness().declare_token(token.clone()).await.map_err(zerr("declare liveliness token"))?);
    }
    tracing::info!(
        domain_id = shared.settings.domain_id,
        map = %shared.keys.map,
        send_goal = %shared.keys.send_goal,
        "ROS 2 front (rmw_zenoh) ready"
    );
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

/// Converts and installs one `/map` sample.
async fn install_map(shared: &Shared, publisher: &mut Option<nomopp_net::MapPublisher>, payload: &ZBytes) {
    let s = &shared.settings;
    if payload.len() > s.max_map_bytes {
        refuse(&shared.stats.refused_oversized, "map", &format!("a /map of {} bytes, limit {}", payload.len(), s.max_map_bytes));
        return;
    }
    let bytes = payload.to_bytes();
    let grid: cdr::OccupancyGrid = match cdr::decode(&bytes, s.max_map_bytes) {
        Ok(g) => g,
        Err(e) => return refuse(&shared.stats.refused_malformed, "map", &e),
    };
    let map = match convert::map_from_occupancy_grid(&grid, s.unknown) {
        Ok(m) => m,
        Err(e) => return refuse(&shared.stats.refused_malformed, "map", &e),
    };
    let frame_id = if grid.header.frame_id.0.is_empty() { "map".to_string() } else { grid.header.frame_id.0.clone() };
    let result = match publisher {
        Some(p) => p.put(&map).await,
        None => match nomopp_net::MapPublisher::declare(&shared.session, &s.prefix, &s.map_id, &map).await {
            Ok(p) => {
                *publisher = Some(p);
                Ok(())
            }
            Err(e) => Err(e),
        },
    };
    match result {
        Ok(()) => {
            shared.stats.maps_installed.fetch_add(1, Ordering::Relaxed);
            tracing::info!(map_id = %s.map_id, width = map.width, height = map.height, resolution = map.resolution, frame = %frame_id, "ROS map installed");
            *lock(&shared.map) = Some(InstalledMap { map, frame_id });
        }
        Err(e) => tracing::warn!(error = %e, "installing the ROS map failed"),
    }
}

/// Checks size and attachment, then hands the query to its service.
async fn handle_query(shared: &Arc<Shared>, what: &'static str, query: Query) {
    let Some(att) = query.attachment().and_then(|a| Attachment::from_zbytes(a).ok()) else {
        refuse(&shared.stats.refused_attachment, what, &"a query without an rmw_zenoh attachment");
        let _ = query.reply_err("missing or malformed rmw_zenoh attachment").await;
        return;
    };
    let payload = query.payload().map(|p| p.to_bytes().to_vec()).unwrap_or_default();
    if payload.len() > shared.settings.max_request_bytes {
        refuse(&shared.stats.refused_oversized, what, &format!("a request of {} bytes, limit {}", payload.len(), shared.settings.max_request_bytes));
        let _ = query.reply_err("request too large").await;
        return;
    }
    let limit = shared.settings.max_request_bytes;
    let refused = |e: cdr::CdrError| {
        refuse(&shared.stats.refused_malformed, what, &e);
        e.to_string()
    };
    match what {
        "send_goal" => match cdr::decode::<cdr::SendGoalRequest>(&payload, limit) {
            Ok(req) => send_goal(shared, query, att, req).await,
            Err(e) => {
                let _ = query.reply_err(refused(e)).await;
            }
        },
        "get_result" => match cdr::decode::<cdr::GetResultRequest>(&payload, limit) {
            Ok(req) => get_result(shared, query, att, req),
            Err(e) => {
                let _ = query.reply_err(refused(e)).await;
            }
        },
        _ => match cdr::decode::<cdr::CancelGoalRequest>(&payload, limit) {
            Ok(req) => cancel_goal(shared, query, att, req).await,
            Err(e) => {
                let _ = query.reply_err(refused(e)).await;
            }
        },
    }
}

/// Replies to a service call with `msg`, echoing the client's sequence number and GID.
async fn reply<T: serde::Serialize>(query: &Query, att: Attachment, msg: &T) {
    let bytes = match cdr::encode(msg) {
        Ok(b) => b,
        Err(e) => {
            tracing::warn!(error = %e, "cannot encode a reply");
            return;
        }
    };
    let att = Attachment { source_timestamp_ns: naming::now_ns(), ..att };
    if let Err(e) = query.reply(query.key_expr().clone(), bytes).encoding(Encoding::ZENOH_BYTES).attachment(att.to_zbytes()).await {
        tracing::warn!(error = %e, "ROS 2 reply failed");
    }
}

async fn send_goal(shared: &Arc<Shared>, query: Query, att: Attachment, req: cdr::SendGoalRequest) {
    let stamp = now_time();
    let refused = cdr::SendGoalResponse { accepted: false, stamp };
    if lock(&shared.goals).by_id.contains_key(&req.goal_id) {
        refuse(&shared.stats.refused_busy, "send_goal", &"a goal id already in use");
        return reply(&query, att, &refused).await;
    }
    let Ok(permit) = shared.in_flight.clone().try_acquire_owned() else {
        refuse(&shared.stats.refused_busy, "send_goal", &format!("a goal beyond {} in flight", shared.settings.max_goals_in_flight));
        return reply(&query, att, &refused).await;
    };
    let info = cdr::GoalInfo { goal_id: req.goal_id, stamp };
    {
        let mut goals = lock(&shared.goals);
        goals.order.push_back(req.goal_id);
        goals.by_id.insert(req.goal_id, GoalEntry { info, status: GoalStatus::STATUS_EXECUTING, outcome: watch::channel(None).0 });
        goals.trim(shared.settings.max_goals_kept);
    }
    shared.stats.goals_accepted.fetch_add(1, Ordering::Relaxed);
    reply(&query, att, &cdr::SendGoalResponse { accepted: true, stamp }).await;
    drop(query);
    publish_status(shared).await;
    let shared = shared.clone();
    tokio::spawn(async move {
        let (status, result) = plan_goal(&shared, &req.goal).await;
        drop(permit);
        let counter = if status == GoalStatus::STATUS_SUCCEEDED { &shared.stats.goals_succeeded } else { &shared.stats.goals_aborted };
        counter.fetch_add(1, Ordering::Relaxed);
        if let Some(g) = lock(&shared.goals).by_id.get_mut(&req.goal_id) {
            g.status = status;
            g.outcome.send_replace(Some((status, result)));
        }
        publish_status(&shared).await;
    });
}

fn get_result(shared: &Arc<Shared>, query: Query, att: Attachment, req: cdr::GetResultRequest) {
    let outcome = lock(&shared.goals).by_id.get(&req.goal_id).map(|g| g.outcome.subscribe());
    let Some(mut outcome) = outcome else {
        // As rcl_action: an unknown goal gets STATUS_UNKNOWN and an empty result.
        tokio::spawn(async move {
            reply(&query, att, &cdr::GetResultResponse { status: GoalStatus::STATUS_UNKNOWN, ..Default::default() }).await;
        });
        return;
    };
    let Ok(permit) = shared.waiters.clone().try_acquire_owned() else {
        refuse(&shared.stats.refused_busy, "get_result", &"too many result requests waiting");
        tokio::spawn(async move {
            let _ = query.reply_err("too many result requests waiting").await;
        });
        return;
    };
    let timeout = shared.settings.plan_timeout + Duration::from_secs(5);
    tokio::spawn(async move {
        let _permit = permit;
        // The watch's guard must be gone before the reply is awaited (it is not Send).
        let ended = match tokio::time::timeout(timeout, outcome.wait_for(|o| o.is_some())).await {
            Ok(Ok(o)) => o.clone(),
            _ => None,
        };
        let response = match ended {
            Some((status, result)) => cdr::GetResultResponse { status, result },
            None => cdr::GetResultResponse { status: GoalStatus::STATUS_UNKNOWN, ..Default::default() },
        };
        reply(&query, att, &response).await;
    });
}

async fn cancel_goal(shared: &Arc<Shared>, query: Query, att: Attachment, req: cdr::CancelGoalRequest) {
    // Plans run for milliseconds and the protocol has no cancel: a running goal is not
    // cancelled (REJECTED), a finished one is TERMINATED.
    let code = match lock(&shared.goals).by_id.get(&req.goal_info.goal_id) {
        Some(g) if g.outcome.borrow().is_some() => cdr::CancelGoalResponse::ERROR_GOAL_TERMINATED,
        Some(_) => cdr::CancelGoalResponse::ERROR_REJECTED,
        None if req.goal_info.goal_id == cdr::Uuid::default() => cdr::CancelGoalResponse::ERROR_REJECTED,
        None => cdr::CancelGoalResponse::ERROR_UNKNOWN_GOAL_ID,
    };
    reply(&query, att, &cdr::CancelGoalResponse { return_code: code, goals_canceling: Vec::new() }).await;
}

async fn publish_status(shared: &Shared) {
    let array = lock(&shared.goals).status_array();
    let Ok(bytes) = cdr::encode(&array) else { return };
    let att = Attachment { sequence_number: next_seq(&shared.status_seq), source_timestamp_ns: naming::now_ns(), source_gid: shared.status_gid };
    if let Err(e) = shared.status_pub.put(bytes).attachment(att.to_zbytes()).await {
        tracing::warn!(error = %e, "publishing the action status failed");
    }
}

fn next_seq(counter: &AtomicU64) -> i64 {
    i64::try_from(counter.fetch_add(1, Ordering::Relaxed)).unwrap_or(i64::MAX)
}

fn aborted(code: u16, msg: impl Into<String>) -> (i8, cdr::ComputePathToPoseResult) {
    let msg = msg.into();
    tracing::info!(error_code = code, "ComputePathToPose goal aborted: {msg}");
    (GoalStatus::STATUS_ABORTED, cdr::ComputePathToPoseResult { error_code: code, error_msg: cdr::RosString(msg), ..Default::default() })
}

/// Plans one goal: checks it, issues the plan query, and turns the answer into a result.
async fn plan_goal(shared: &Shared, goal: &cdr::ComputePathToPoseGoal) -> (i8, cdr::ComputePathToPoseResult) {
    let s = &shared.settings;
    let planner = if goal.planner_id.0.is_empty() {
        PlannerKind::default()
    } else {
        match goal.planner_id.0.parse::<PlannerKind>() {
            Ok(p) => p,
            Err(e) => return aborted(nav2_error::INVALID_PLANNER, e),
        }
    };
    if !goal.use_start {
        return aborted(
            nav2_error::TF_ERROR,
            "use_start is false, but the planner has no tf and no robot pose: send the start with use_start true",
        );
    }
    let installed = lock(&shared.map).clone();
    let frame = installed.as_ref().map_or("map", |m| m.frame_id.as_str()).to_string();
    for (what, p) in [("goal", &goal.goal), ("start", &goal.start)] {
        let f = &p.header.frame_id.0;
        if !f.is_empty() && f.trim_start_matches('/') != frame.trim_start_matches('/') {
            return aborted(nav2_error::TF_ERROR, format!("{what} is in frame {f:?}, the map in {frame:?}; there is no tf to transform it"));
        }
    }
    let (start, end) = match (convert::pose_from_pose_stamped(&goal.start), convert::pose_from_pose_stamped(&goal.goal)) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) => return aborted(nav2_error::UNKNOWN, format!("start: {e}")),
        (_, Err(e)) => return aborted(nav2_error::UNKNOWN, format!("goal: {e}")),
    };
    let request = serde_json::json!({
        "map_id": s.map_id,
        "start": start,
        "goal": end,
        "planner": planner,
        "track": false,
    });
    let body = match serde_json::to_vec(&request) {
        Ok(b) => b,
        Err(e) => return aborted(nav2_error::UNKNOWN, e.to_string()),
    };
    let replies = match shared
        .session
        .get(keys::plan(&s.prefix, &s.robot_id))
        .payload(body)
        .encoding(Encoding::APPLICATION_JSON)
        .timeout(s.plan_timeout)
        .await
    {
        Ok(r) => r,
        Err(e) => return aborted(nav2_error::UNKNOWN, format!("plan query failed: {e}")),
    };
    let Ok(reply) = replies.recv_async().await else {
        return aborted(nav2_error::UNKNOWN, "no planner answered");
    };
    match reply.result() {
        Ok(sample) => match serde_json::from_slice::<PlanResponse>(&sample.payload().to_bytes()) {
            Ok(plan) => {
                let path = convert::path_to_ros(&plan.path, &frame, now_time());
                publish_plan(shared, &path).await;
                (
                    GoalStatus::STATUS_SUCCEEDED,
                    cdr::ComputePathToPoseResult {
                        path,
                        planning_time: cdr::Duration::from_secs_f64(plan.planning_time_s),
                        error_code: nav2_error::NONE,
                        error_msg: cdr::RosString::default(),
                    },
                )
            }
            Err(e) => aborted(nav2_error::UNKNOWN, format!("unreadable plan response: {e}")),
        },
        Err(err) => match serde_json::from_slice::<ProtoError>(&err.payload().to_bytes()) {
            Ok(e) => {
                let start_outside = installed.as_ref().is_some_and(|m| convert::outside(&m.map, start.x, start.y));
                let code = convert::nav2_error_code(e.code, start_outside && e.code == ErrorCode::OutOfBounds);
                aborted(code, format!("{}: {}", e.code, e.message))
            }
            Err(e) => aborted(nav2_error::UNKNOWN, format!("unreadable plan error: {e}")),
        },
    }
}

async fn publish_plan(shared: &Shared, path: &cdr::Path) {
    let Ok(bytes) = cdr::encode(path) else { return };
    let att = Attachment { sequence_number: next_seq(&shared.plan_seq), source_timestamp_ns: naming::now_ns(), source_gid: shared.plan_gid };
    if let Err(e) = shared.plan_pub.put(bytes).encoding(Encoding::ZENOH_BYTES).attachment(att.to_zbytes()).await {
        tracing::warn!(error = %e, "publishing /plan failed");
    }
}
