//! The ROS 2 front end to end on loopback: a real planner service, the front on its own
//! session (a client of the service, as `serve --ros2 rmw-zenoh` runs it), and a "ROS node"
//! session that speaks rmw_zenoh's conventions by hand. Every await has a timeout; nothing
//! sleeps.
use nomopp_ros2::cdr::{self, nav2_error, GoalStatus};
use nomopp_ros2::convert::quaternion_from_yaw;
use nomopp_ros2::front::{self, FrontSettings, FrontStats, RosKeys};
use nomopp_ros2::naming::{self, Attachment};
use std::future::IntoFuture;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;
use zenoh::bytes::ZBytes;
use zenoh::query::QueryTarget;
use zenoh::sample::SampleKind;
use zenoh::Session;
use zenoh_ext::{AdvancedPublisherBuilderExt, CacheConfig, MissDetectionConfig};

const STEP: Duration = Duration::from_secs(30);

async fn within<T>(what: &str, f: impl IntoFuture<Output = T>) -> T {
    match tokio::time::timeout(STEP, f.into_future()).await {
        Ok(v) => v,
        Err(_) => panic!("timed out after {STEP:?}: {what}"),
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("no free port")
}

fn config(mode: &str, listen: Option<u16>, connect: Option<u16>) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    let listen = listen.map_or("[]".to_string(), |p| format!(r#"["tcp/127.0.0.1:{p}"]"#));
    let connect = connect.map_or("[]".to_string(), |p| format!(r#"["tcp/127.0.0.1:{p}"]"#));
    for (k, v) in [
        ("mode", format!("{mode:?}")),
        ("scouting/multicast/enabled", "false".to_string()),
        ("listen/endpoints", listen),
        ("connect/endpoints", connect),
        ("connect/timeout_ms", "-1".to_string()),
    ] {
        c.insert_json5(k, &v).unwrap_or_else(|e| panic!("{k}: {e}"));
    }
    c
}

/// A 20 x 10 grid of 0.5 m cells with its origin at (-2, -1): a wall across x in [3, 3.5)
/// from the bottom up to y = 2.5, leaving a gap of 1.5 m at the top.
fn grid() -> cdr::OccupancyGrid {
    let (w, h) = (20u32, 10u32);
    let mut data = vec![0i8; (w * h) as usize];
    for cy in 0..7 {
        data[(cy * w + 10) as usize] = 100;
    }
    let mut g = cdr::OccupancyGrid { data, ..Default::default() };
    g.header.frame_id = "map".into();
    g.info.resolution = 0.5;
    g.info.width = w;
    g.info.height = h;
    g.info.origin.position = cdr::Point { x: -2.0, y: -1.0, z: 0.0 };
    g
}

fn cell_value(g: &cdr::OccupancyGrid, x: f64, y: f64) -> i8 {
    let res = f64::from(g.info.resolution);
    let cx = ((x - g.info.origin.position.x) / res).floor() as i64;
    let cy = ((y - g.info.origin.position.y) / res).floor() as i64;
    assert!(cx >= 0 && cy >= 0 && cx < i64::from(g.info.width) && cy < i64::from(g.info.height), "({x}, {y}) outside the map");
    g.data[(cy * i64::from(g.info.width) + cx) as usize]
}

fn pose(x: f64, y: f64, yaw: f64) -> cdr::PoseStamped {
    let mut p = cdr::PoseStamped::default();
    p.header.frame_id = "map".into();
    p.pose.position = cdr::Point { x, y, z: 0.0 };
    p.pose.orientation = quaternion_from_yaw(yaw);
    p
}

/// A ROS node's side of a service call: CDR request, rmw_zenoh attachment, one reply.
struct Client {
    session: Session,
    gid: [u8; 16],
    seq: i64,
}

impl Client {
    async fn call_raw(&mut self, key: &str, payload: Vec<u8>, attach: bool) -> Result<ZBytes, String> {
        self.seq += 1;
        let att = Attachment { sequence_number: self.seq, source_timestamp_ns: naming::now_ns(), source_gid: self.gid };
        let mut get = self.session.get(key).payload(payload).target(QueryTarget::AllComplete).timeout(Duration::from_secs(20));
        if attach {
            get = get.attachment(att.to_zbytes());
        }
        let replies = within("service call", get).await.expect("get");
        let reply = within("service reply", replies.recv_async()).await.map_err(|_| "no reply".to_string())?;
        match reply.result() {
            Ok(sample) => {
                let back = Attachment::from_zbytes(sample.attachment().expect("reply attachment")).expect("attachment");
                assert_eq!((back.sequence_number, back.source_gid), (self.seq, self.gid), "the reply echoes the request");
                Ok(sample.payload().clone())
            }
            Err(e) => Err(String::from_utf8_lossy(&e.payload().to_bytes()).into_owned()),
        }
    }

    async fn call<Req: serde::Serialize, Resp: for<'de> serde::Deserialize<'de>>(&mut self, key: &str, req: &Req) -> Resp {
        let bytes = self.call_raw(key, cdr::encode(req).expect("encode"), true).await.expect("a reply");
        cdr::decode(&bytes.to_bytes(), 1 << 24).expect("decode reply")
    }

    /// Sends a goal and waits for its result.
    async fn plan(&mut self, keys: &RosKeys, id: u8, goal: cdr::ComputePathToPoseGoal) -> cdr::GetResultResponse {
        let goal_id = cdr::Uuid { uuid: [id; 16] };
        let accepted: cdr::SendGoalResponse = self.call(&keys.send_goal, &cdr::SendGoalRequest { goal_id, goal }).await;
        assert!(accepted.accepted, "goal {id} accepted");
        self.call(&keys.get_result, &cdr::GetResultRequest { goal_id }).await
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ros_node_plans_through_the_front() {
    let port = free_port();
    let prefix = format!("nomopp_test/ros2_{}", std::process::id());
    // 1. The planner service, listening.
    let settings = nomopp_service::Settings {
        prefix: prefix.clone(),
        instance: format!("ros2-{}", std::process::id()),
        workers: 2,
        map_fetch_timeout: Duration::from_secs(1),
        ..nomopp_service::Settings::default()
    };
    let (stop_service, service_stopped) = tokio::sync::oneshot::channel::<()>();
    let service = tokio::spawn(nomopp_service::run(config("peer", Some(port), None), settings.clone(), async move {
        let _ = service_stopped.await;
    }));
    // 2. The ROS node: a peer connected to the service. It publishes /map transient local
    //    (an advanced publisher with a cache, as rmw_zenoh does) before the front exists.
    let node = within("open node", zenoh::open(config("peer", None, Some(port)))).await.expect("open");
    let alive = within("alive sub", node.liveliness().declare_subscriber(nomopp_proto::keys::alive_planner_all(&prefix)).history(true))
        .await
        .expect("liveliness");
    while within("planner token", alive.recv_async()).await.expect("token").kind() != SampleKind::Put {}
    let front_settings = FrontSettings { prefix: prefix.clone(), ..FrontSettings::default() };
    let keys = front::ros_keys(&front_settings);
    assert_eq!(keys.map, format!("0/map/nav_msgs::msg::dds_::OccupancyGrid_/{}", naming::type_hash::OCCUPANCY_GRID));
    let g = grid();
    let map_pub = within("map publisher", node
            .declare_publisher(keys.map.clone())
            .cache(CacheConfig::default().max_samples(1))
            .sample_miss_detection(MissDetectionConfig::default().sporadic_heartbeat(front::SAMPLE_MISS_HEARTBEAT))
            .publisher_detection())
        .await
        .expect("map publisher");
    let gid = naming::gid("test-node-map-publisher");
    let att = Attachment { sequence_number: 1, source_timestamp_ns: naming::now_ns(), source_gid: gid };
    within("put map", map_pub.put(cdr::encode(&g).expect("encode map")).attachment(att.to_zbytes())).await.expect("put map");
    let installed = within("installed sub", node.declare_subscriber(nomopp_proto::keys::map(&prefix, "ros"))).await.expect("sub");
    let plans = within("plan sub", node.declare_subscriber(keys.plan.clone())).await.expect("plan sub");
    let tokens = within("ros tokens", node.liveliness().declare_subscriber("@ros2_lv/0/**").history(true)).await.expect("tokens");

    // 3. The front, on its own session: a client of the service.
    let front_session = within("open front", zenoh::open(config("client", None, Some(port)))).await.expect("open front");
    let stats = Arc::new(FrontStats::default());
    let (stop_front, front_stopped) = tokio::sync::oneshot::channel::<()>();
    let front_task = tokio::spawn(front::run_with_stats(front_session.clone(), front_settings.clone(), stats.clone(), async move {
        let _ = front_stopped.await;
    }));

    // The map published before the front started is installed on {p}/maps/ros.
    let sample = within("map installed", installed.recv_async()).await.expect("installed map");
    let map: nomopp_proto::msg::Map = serde_json::from_slice(&sample.payload().to_bytes()).expect("a Map");
    assert_eq!((map.width, map.height, map.resolution, map.origin.x, map.origin.y), (20, 10, 0.5, -2.0, -1.0));
    assert_eq!(map.data[10], 100);
    // The front announces itself the rmw_zenoh way: the node, and the action's goal service.
    let mut seen_node = false;
    let mut seen_send_goal = false;
    while !(seen_node && seen_send_goal) {
        let t = within("front tokens", tokens.recv_async()).await.expect("token");
        let k = t.key_expr().as_str();
        seen_node |= k.contains("/NN/%/%/nomopp_planner");
        seen_send_goal |= k.contains("/SS/%/%/nomopp_planner/%compute_path_to_pose%_action%send_goal/");
    }

    let statuses = within("status sub", node.declare_subscriber(keys.status.clone())).await.expect("status sub");
    let mut client = Client { session: node.clone(), gid: naming::gid("test-node-action-client"), seq: 0 };
    // 4. A goal through the action: a Path in free space from start to goal, in "map".
    let (start, goal) = (pose(-1.0, 0.0, 0.0), pose(6.0, 0.0, 0.0));
    let request = cdr::ComputePathToPoseGoal { goal: goal.clone(), start: start.clone(), planner_id: "astar".into(), use_start: true };
    let result = client.plan(&keys, 1, request).await;
    assert_eq!(result.status, GoalStatus::STATUS_SUCCEEDED, "{:?}", result.result.error_msg);
    assert_eq!(result.result.error_code, nav2_error::NONE);
    let path = &result.result.path;
    assert_eq!(path.header.frame_id.0, "map");
    assert!(path.poses.len() >= 2);
    for p in &path.poses {
        assert!(cell_value(&g, p.pose.position.x, p.pose.position.y) < 65, "pose {:?} is not in free space", p.pose.position);
    }
    let (first, last) = (&path.poses[0].pose.position, &path.poses[path.poses.len() - 1].pose.position);
    assert!((first.x + 1.0).abs() < 0.01 && first.y.abs() < 0.01, "path starts at the start: {first:?}");
    assert!((last.x - 6.0).abs() <= 0.5 && last.y.abs() <= 0.5, "path ends at the goal (within a cell): {last:?}");
    // It passes the gap above the wall.
    assert!(path.poses.iter().any(|p| p.pose.position.y >= 2.5));
    // The action's status topic reports the goal SUCCEEDED.
    loop {
        let sample = within("goal status", statuses.recv_async()).await.expect("status sample");
        let array: cdr::GoalStatusArray = cdr::decode(&sample.payload().to_bytes(), 1 << 20).expect("a GoalStatusArray");
        if array.status_list.iter().any(|s| s.goal_info.goal_id.uuid == [1; 16] && s.status == GoalStatus::STATUS_SUCCEEDED) {
            break;
        }
    }
    // The same path is published on /plan.
    let published = within("/plan", plans.recv_async()).await.expect("plan sample");
    let published: cdr::Path = cdr::decode(&published.payload().to_bytes(), 1 << 24).expect("a Path");
    assert_eq!(published.poses.len(), path.poses.len());

    // 5. A goal in the wall: Nav2's GOAL_OCCUPIED.
    let request = cdr::ComputePathToPoseGoal { goal: pose(3.2, 0.0, 0.0), start, planner_id: "".into(), use_start: true };
    let result = client.plan(&keys, 2, request).await;
    assert_eq!((result.status, result.result.error_code), (GoalStatus::STATUS_ABORTED, nav2_error::GOAL_OCCUPIED), "{:?}", result.result.error_msg);
    assert!(result.result.path.poses.is_empty());
    // An unknown planner, and use_start false (no tf, no robot pose).
    let request = cdr::ComputePathToPoseGoal { goal: goal.clone(), start: pose(-1.0, 0.0, 0.0), planner_id: "navfn".into(), use_start: true };
    assert_eq!(client.plan(&keys, 3, request).await.result.error_code, nav2_error::INVALID_PLANNER);
    let request = cdr::ComputePathToPoseGoal { goal: goal.clone(), use_start: false, ..Default::default() };
    assert_eq!(client.plan(&keys, 4, request).await.result.error_code, nav2_error::TF_ERROR);
    // An unknown goal's result is STATUS_UNKNOWN; cancelling a finished goal is TERMINATED.
    let unknown: cdr::GetResultResponse = client.call(&keys.get_result, &cdr::GetResultRequest { goal_id: cdr::Uuid { uuid: [99; 16] } }).await;
    assert_eq!(unknown.status, GoalStatus::STATUS_UNKNOWN);
    let cancel = cdr::CancelGoalRequest { goal_info: cdr::GoalInfo { goal_id: cdr::Uuid { uuid: [1; 16] }, stamp: cdr::Time::default() } };
    let cancelled: cdr::CancelGoalResponse = client.call(&keys.cancel_goal, &cancel).await;
    assert_eq!(cancelled.return_code, cdr::CancelGoalResponse::ERROR_GOAL_TERMINATED);

    // 6. Garbage: refused with an error reply, counted, and the front still serves.
    let refused_before = stats.refusals();
    assert!(client.call_raw(&keys.send_goal, vec![0xde, 0xad, 0xbe, 0xef, 1, 2, 3], true).await.is_err());
    assert!(client.call_raw(&keys.get_result, vec![0, 1, 0, 0], true).await.is_err());
    assert!(client.call_raw(&keys.send_goal, cdr::encode(&cdr::SendGoalRequest::default()).expect("encode"), false).await.is_err());
    assert!(client.call_raw(&keys.send_goal, vec![0; 100_000], true).await.is_err());
    assert_eq!(stats.refusals(), refused_before + 4);
    // A goal id in use is not accepted.
    let again: cdr::SendGoalResponse = client.call(&keys.send_goal, &cdr::SendGoalRequest { goal_id: cdr::Uuid { uuid: [1; 16] }, goal: Default::default() }).await;
    assert!(!again.accepted);
    // A malformed map is refused; the map task takes samples in order, so once the good
    // map put after it is installed, the bad one has been refused.
    within("bad map", map_pub.put(vec![0, 1, 0, 0, 9, 9])).await.expect("put");
    within("good map", map_pub.put(cdr::encode(&g).expect("encode map"))).await.expect("put");
    within("map installed again", installed.recv_async()).await.expect("installed map");
    let request = cdr::ComputePathToPoseGoal { goal, start: pose(-1.0, 0.0, 0.0), planner_id: "astar".into(), use_start: true };
    assert_eq!(client.plan(&keys, 5, request).await.status, GoalStatus::STATUS_SUCCEEDED);
    assert!(stats.refused_malformed.load(Ordering::Relaxed) >= 3);
    assert_eq!(stats.goals_succeeded.load(Ordering::Relaxed), 2);

    // 7. Stop the front (its tokens go), then the service.
    let _ = stop_front.send(());
    within("front stops", front_task).await.expect("front task").expect("front ran");
    let _ = front_session.close().await;
    let _ = stop_service.send(());
    within("service stops", service).await.expect("service task").expect("service ran");
}
