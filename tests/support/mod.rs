//! Shared helpers of the end-to-end tests: free loopback ports, zenoh configs with multicast
//! scouting off, an in-process planner service with its stop handle, plan queries and maps.
//!
//! Every await in a test goes through [`within`] (or an explicit timeout), so a broken
//! service fails a test instead of hanging it.
use nomopp_proto::msg::{Map, PlanResponse, PlanResponseExt, Point, Pose};
use nomopp_proto::{keys, Error};
use nomopp_service::{ServiceError, Settings, World};
use std::future::IntoFuture;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;
use zenoh::bytes::Encoding;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;
use zenoh::Session;

/// The longest any single await in a test may take.
pub const STEP: Duration = Duration::from_secs(30);

/// Awaits `f`, panicking with `what` if it takes longer than [`STEP`].
pub async fn within<T>(what: &str, f: impl IntoFuture<Output = T>) -> T {
    match tokio::time::timeout(STEP, f.into_future()).await {
        Ok(v) => v,
        Err(_) => panic!("timed out after {STEP:?}: {what}"),
    }
}

/// A free TCP port on 127.0.0.1 (bound, read back, released).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("no free port")
}

/// A prefix no other test uses.
pub fn unique_prefix(name: &str) -> String {
    static N: AtomicUsize = AtomicUsize::new(0);
    format!("nomopp_test/{name}{}_{}", std::process::id(), N.fetch_add(1, Ordering::Relaxed))
}

fn base_config() -> zenoh::Config {
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", r#""peer""#),
        ("scouting/multicast/enabled", "false"),
        ("connect/retry", "{period_init_ms: 20, period_max_ms: 200, period_increase_factor: 2}"),
    ] {
        c.insert_json5(k, v).unwrap_or_else(|e| panic!("{k}: {e}"));
    }
    c
}

/// A peer that listens on `tcp/127.0.0.1:{port}` and connects nowhere.
pub fn listen_config(port: u16) -> zenoh::Config {
    let mut c = base_config();
    c.insert_json5("listen/endpoints", &format!(r#"["tcp/127.0.0.1:{port}"]"#)).unwrap();
    c
}

/// A peer that listens nowhere and connects to each port on 127.0.0.1.
pub fn connect_config(ports: &[u16]) -> zenoh::Config {
    let mut c = base_config();
    let eps: Vec<String> = ports.iter().map(|p| format!(r#""tcp/127.0.0.1:{p}""#)).collect();
    c.insert_json5("connect/endpoints", &format!("[{}]", eps.join(","))).unwrap();
    c.insert_json5("listen/endpoints", "[]").unwrap();
    c
}

/// A peer that listens on `port` and also connects to `ports`.
pub fn listen_and_connect_config(port: u16, ports: &[u16]) -> zenoh::Config {
    let mut c = connect_config(ports);
    c.insert_json5("listen/endpoints", &format!(r#"["tcp/127.0.0.1:{port}"]"#)).unwrap();
    c
}

/// Test settings: a unique prefix, a named instance, 2 workers, short map fetches.
pub fn settings(name: &str) -> Settings {
    Settings {
        prefix: unique_prefix(name),
        instance: format!("{name}-{}", std::process::id()),
        workers: 2,
        queue_depth: 16,
        map_fetch_timeout: Duration::from_secs(2),
        shutdown_grace: Duration::from_secs(5),
        ..Settings::default()
    }
}

/// An in-process planner service and a client session connected to it.
pub struct Harness {
    /// The settings the service runs with.
    pub settings: Settings,
    /// The service's world (read-only use: watch maps and tracked plans).
    pub world: Arc<World>,
    /// The port the service listens on.
    pub port: u16,
    /// A client session connected to the service.
    pub client: Session,
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<Result<(), ServiceError>>>,
}

/// Opens a session, within [`STEP`].
pub async fn open(config: zenoh::Config) -> Session {
    within("zenoh::open", zenoh::open(config)).await.expect("zenoh::open failed")
}

/// Waits until the planner's liveliness token `{p}/alive/planner/{instance}` is seen.
pub async fn wait_alive(session: &Session, prefix: &str, instance: &str) {
    let key = keys::alive_planner(prefix, instance);
    let sub = within("liveliness subscriber", session.liveliness().declare_subscriber(&key).history(true))
        .await
        .expect("liveliness subscriber");
    loop {
        let s = within("planner liveliness token", sub.recv_async()).await.expect("liveliness channel closed");
        if s.kind() == SampleKind::Put {
            return;
        }
    }
}

impl Harness {
    /// Starts the service on a free port with `settings`, opens a client connected to it and
    /// waits for the service's liveliness token.
    pub async fn start(settings: Settings) -> Harness {
        let port = free_port();
        Self::start_with(settings, listen_config(port), port).await
    }

    /// Starts the service with its own zenoh `config` (listening on `port`).
    pub async fn start_with(settings: Settings, config: zenoh::Config, port: u16) -> Harness {
        let world = Arc::new(World::with_lifetimes(settings.limits, settings.lifetimes));
        let (tx, rx) = oneshot::channel::<()>();
        let task = tokio::spawn(nomopp_service::run_with_world(config, settings.clone(), world.clone(), async move {
            let _ = rx.await;
        }));
        let client = open(connect_config(&[port])).await;
        wait_alive(&client, &settings.prefix, &settings.instance).await;
        Harness { settings, world, port, client, stop: Some(tx), task: Some(task) }
    }

    /// The prefix.
    pub fn prefix(&self) -> &str {
        &self.settings.prefix
    }

    /// Fires the stop signal without waiting.
    pub fn signal_stop(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
    }

    /// Stops the service and returns what `run` returned.
    pub async fn stop(mut self) -> Result<(), ServiceError> {
        self.signal_stop();
        let task = self.task.take().expect("stopped twice");
        let r = within("service shutdown", task).await.expect("service task panicked");
        let _ = within("client close", self.client.close()).await;
        r
    }

    /// Puts a map on `{p}/maps/{id}` and waits until the service holds a new version of it.
    pub async fn put_map(&self, map_id: &str, map: &Map) -> u64 {
        let before = self.world.map_version(map_id);
        let mut changes = self.world.changes();
        let body = serde_json::to_vec(map).unwrap();
        // Big payloads are fragmented; with the default congestion control (drop) a busy link
        // may lose a fragment and so the whole map. Maps are state: block instead.
        within(
            "put map",
            self.client
                .put(keys::map(self.prefix(), map_id), body)
                .encoding(Encoding::APPLICATION_JSON)
                .congestion_control(CongestionControl::Block),
        )
        .await
        .unwrap();
        self.wait_map(map_id, |v| v.is_some() && v != before, &mut changes).await.unwrap()
    }

    /// Waits until the service's version of `map_id` satisfies `pred`.
    pub async fn wait_map(
        &self,
        map_id: &str,
        pred: impl Fn(Option<u64>) -> bool,
        changes: &mut tokio::sync::watch::Receiver<u64>,
    ) -> Option<u64> {
        within("map version", async {
            loop {
                let v = self.world.map_version(map_id);
                if pred(v) {
                    return v;
                }
                changes.changed().await.expect("world dropped");
            }
        })
        .await
    }

    /// Waits until `pred` holds of the service's world (checked whenever the world changes,
    /// and every 5 ms for what the tracker and the counters keep beside it).
    pub async fn settle(&self, what: &str, pred: impl Fn(&World) -> bool) {
        let mut changes = self.world.changes();
        within(what, async {
            while !pred(&self.world) {
                let _ = tokio::time::timeout(Duration::from_millis(5), changes.changed()).await;
            }
        })
        .await
    }

    /// Waits until the tracker has examined robot `robot_id`'s state of `stamp` (or a later
    /// one): its decision on it, and any Replan it brought, are out.
    pub async fn examined(&self, robot_id: &str, stamp: f64) {
        self.settle(&format!("the tracker examines {robot_id}'s state of {stamp}"), |w| {
            w.stats().tracker.robots().iter().any(|r| r.robot_id == robot_id && r.examined_stamp.is_some_and(|s| s >= stamp))
        })
        .await
    }

    /// The service's status, from a get on `{p}/status/{instance}` (the contract's way).
    pub async fn status(&self) -> nomopp_proto::status::Status {
        let key = keys::status(self.prefix(), &self.settings.instance);
        let replies = within("status get", self.client.get(&key).timeout(Duration::from_secs(10))).await.expect("status get");
        let reply = within("status reply", replies.recv_async()).await.expect("no status reply");
        let sample = reply.result().expect("status is answered with a sample");
        serde_json::from_slice(&sample.payload().to_bytes()).expect("Status JSON")
    }

    /// Sends a plan query with `body` for `robot_id` and returns its one reply.
    pub async fn plan_raw(&self, robot_id: &str, body: Vec<u8>) -> Result<PlanResponse, Error> {
        plan_raw(&self.client, self.prefix(), robot_id, body).await
    }

    /// Sends a plan query with a JSON body.
    pub async fn plan(&self, robot_id: &str, body: &serde_json::Value) -> Result<PlanResponse, Error> {
        self.plan_raw(robot_id, serde_json::to_vec(body).unwrap()).await
    }

    /// Sends a plan query with a JSON body; the reply with the nomopp extensions.
    pub async fn plan_ext(&self, robot_id: &str, body: &serde_json::Value) -> Result<PlanResponseExt, Error> {
        let body = serde_json::to_vec(body).unwrap();
        send_plan(&self.client, self.prefix(), robot_id, body).await.reply_ext().await
    }
}

impl Drop for Harness {
    fn drop(&mut self) {
        self.signal_stop();
    }
}

/// A plan query on `{prefix}/plan/{robot_id}`: the first reply, decoded as a PlanResponse or
/// an Error. Panics if no reply comes (the service must answer every query).
pub async fn plan_raw(session: &Session, prefix: &str, robot_id: &str, body: Vec<u8>) -> Result<PlanResponse, Error> {
    let pending = send_plan(session, prefix, robot_id, body).await;
    pending.reply().await
}

/// A plan query that has been sent (the get has left this session) but whose reply is
/// still to come: lets a test order the query against later puts.
pub struct SentPlan {
    key: String,
    replies: zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>,
}

/// Sends a plan query and returns once it is on its way.
pub async fn send_plan(session: &Session, prefix: &str, robot_id: &str, body: Vec<u8>) -> SentPlan {
    let key = format!("{prefix}/plan/{robot_id}");
    let replies = within(
        "plan get",
        session.get(&key).payload(body).encoding(Encoding::APPLICATION_JSON).timeout(Duration::from_secs(20)),
    )
    .await
    .expect("get failed");
    SentPlan { key, replies }
}

impl SentPlan {
    /// The one reply.
    pub async fn reply(self) -> Result<PlanResponse, Error> {
        self.reply_ext().await.map(|r| r.base)
    }

    /// The one reply, with the nomopp extensions (`directions`).
    pub async fn reply_ext(self) -> Result<PlanResponseExt, Error> {
        let key = self.key;
        let reply = within("plan reply", self.replies.recv_async()).await.unwrap_or_else(|_| panic!("no reply to {key}"));
        match reply.result() {
            Ok(sample) => {
                assert_eq!(sample.encoding(), &Encoding::APPLICATION_JSON);
                let resp: PlanResponseExt = serde_json::from_slice(&sample.payload().to_bytes()).expect("PlanResponse JSON");
                if let Some(d) = &resp.directions {
                    assert_eq!(d.len(), resp.base.path.len(), "one direction per pose");
                }
                Ok(resp)
            }
            Err(e) => Err(serde_json::from_slice(&e.payload().to_bytes()).expect("Error JSON")),
        }
    }
}

/// A plan request body.
pub fn request(map_id: &str, planner: &str, start: (f64, f64, f64), goal: (f64, f64, f64)) -> serde_json::Value {
    serde_json::json!({
        "map_id": map_id,
        "planner": planner,
        "start": {"x": start.0, "y": start.1, "theta": start.2},
        "goal": {"x": goal.0, "y": goal.1, "theta": goal.2},
        "robot": {"radius": 0.3},
    })
}

/// An all-free map of `w x h` cells of `res` metres at the origin.
pub fn open_map(w: u32, h: u32, res: f64) -> Map {
    Map { width: w, height: h, resolution: res, origin: Point { x: 0.0, y: 0.0 }, data: vec![0; (w * h) as usize] }
}

/// Sets cells `x in xs, y in ys` to occupied.
pub fn block(map: &mut Map, xs: std::ops::Range<u32>, ys: std::ops::Range<u32>) {
    for y in ys {
        for x in xs.clone() {
            map.data[(y * map.width + x) as usize] = 100;
        }
    }
}

/// A pose from a tuple.
pub fn pose(p: (f64, f64, f64)) -> Pose {
    Pose::new(p.0, p.1, p.2)
}
