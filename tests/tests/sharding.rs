//! Two planner shards (`Settings::maps`, `--maps`) behind one `planner-service router`, as
//! in deploy/'s `shards` profile: each holds and answers only its own maps, a map nobody
//! serves gets no reply, and `planner-service health` sees each shard's token.
use nomopp_e2e::*;
use nomopp_service::health::Probe;
use nomopp_net::MapPublisher;
use nomopp_service::World;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::oneshot;
use zenoh::bytes::Encoding;

fn client_config(port: u16) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", r#""client""#.to_string()),
        ("connect/endpoints", format!(r#"["tcp/127.0.0.1:{port}"]"#)),
        ("connect/timeout_ms", "10000".to_string()),
        ("scouting/multicast/enabled", "false".to_string()),
    ] {
        c.insert_json5(k, &v).unwrap_or_else(|e| panic!("{k}: {e}"));
    }
    c
}

/// Every reply to one plan query, until the query ends: (plan_id or error code).
async fn all_replies(session: &zenoh::Session, prefix: &str, robot: &str, body: Vec<u8>) -> Vec<Result<String, String>> {
    let replies = within(
        "plan get",
        session.get(format!("{prefix}/plan/{robot}")).payload(body).encoding(Encoding::APPLICATION_JSON).timeout(Duration::from_secs(20)),
    )
    .await
    .unwrap();
    let mut out = Vec::new();
    while let Ok(reply) = within("plan replies", replies.recv_async()).await {
        out.push(match reply.result() {
            Ok(s) => Ok(serde_json::from_slice::<serde_json::Value>(&s.payload().to_bytes()).unwrap()["plan_id"].as_str().unwrap().to_string()),
            Err(e) => Err(serde_json::from_slice::<serde_json::Value>(&e.payload().to_bytes()).unwrap()["code"].as_str().unwrap().to_string()),
        });
    }
    out
}

async fn health(port: u16, prefix: &str, instance: &str) -> bool {
    let args = nomopp_net::cli::CommonArgs {
        mode: Some("client".into()),
        connect: vec![format!("tcp/127.0.0.1:{port}")],
        no_multicast_scouting: true,
        ..Default::default()
    };
    let probe = Probe::planner(args.to_config().unwrap(), prefix, Some(instance), std::time::Duration::from_secs(5)).unwrap();
    within("health probe", probe.run()).await.ok
}

async fn put_state(client: &zenoh::Session, prefix: &str, robot: &str, map_id: &str) {
    let state = serde_json::json!({"map_id": map_id, "pose": {"x": 1.0, "y": 1.0, "theta": 0.0}, "speed": 0.0, "stamp": 1.0});
    within("state put", client.put(format!("{prefix}/robots/{robot}/state"), serde_json::to_vec(&state).unwrap())).await.unwrap();
}

async fn wait_state(world: &World, robot: &str) {
    within("robot state held", async {
        while world.robot_state(robot).is_none() {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_shards_answer_only_their_own_maps() {
    // The router.
    let port = free_port();
    let mut rc = zenoh::Config::default();
    rc.insert_json5("mode", r#""router""#).unwrap();
    rc.insert_json5("listen/endpoints", &format!(r#"["tcp/127.0.0.1:{port}"]"#)).unwrap();
    rc.insert_json5("scouting/multicast/enabled", "false").unwrap();
    let (router_stop, router_rx) = oneshot::channel::<()>();
    let router = tokio::spawn(nomopp_service::router::run(rc, async move {
        let _ = router_rx.await;
    }));

    // The maps are published before the shards start: each must fetch its own at start-up.
    let client = open(client_config(port)).await;
    let base = settings("shard");
    let prefix = base.prefix.clone();
    let map = open_map(40, 20, 0.25);
    let pa = within("publish a", MapPublisher::declare(&client, &prefix, "map-a", &map)).await.unwrap();
    let pb = within("publish b", MapPublisher::declare(&client, &prefix, "map-b", &map)).await.unwrap();

    let mut shards = Vec::new();
    for (name, id) in [("shard-a", "map-a"), ("shard-b", "map-b")] {
        let s = nomopp_service::Settings { instance: name.into(), maps: Some(vec![id.into()]), ..base.clone() };
        let world = Arc::new(World::new(s.limits));
        let (tx, rx) = oneshot::channel::<()>();
        let task = tokio::spawn(nomopp_service::run_with_world(client_config(port), s.clone(), world.clone(), async move {
            let _ = rx.await;
        }));
        wait_alive(&client, &prefix, name).await;
        shards.push((name, id, world, tx, task));
    }
    for (name, id, world, ..) in &shards {
        assert_eq!(world.map_ids(), vec![id.to_string()], "{name} holds exactly its map");
    }
    assert!(health(port, &prefix, "shard-a").await);
    assert!(health(port, &prefix, "shard-b").await);
    assert!(!health(port, &prefix, "shard-c").await);

    // Each request reaches both shards; exactly one answers, the one serving the map, with
    // small (decoded inline) and big (decoded on a blocking thread) payloads alike.
    for (name, id, ..) in &shards {
        let mut req = request(id, "astar", (1.0, 1.0, 0.0), (8.0, 4.0, 0.0));
        let small = all_replies(&client, &prefix, "r1", serde_json::to_vec(&req).unwrap()).await;
        assert_eq!(small.len(), 1, "{small:?}");
        assert!(small[0].as_ref().unwrap().starts_with(&format!("{name}-")), "{small:?}");
        req["padding"] = serde_json::Value::String("x".repeat(100 * 1024));
        let big = all_replies(&client, &prefix, "r2", serde_json::to_vec(&req).unwrap()).await;
        assert_eq!(big.len(), 1, "{big:?}");
        assert!(big[0].as_ref().unwrap().starts_with(&format!("{name}-")), "{big:?}");
    }
    // A map nobody serves: the query ends with no reply at all.
    let none = all_replies(&client, &prefix, "r3", serde_json::to_vec(&request("map-c", "astar", (1.0, 1.0, 0.0), (8.0, 4.0, 0.0))).unwrap()).await;
    assert!(none.is_empty(), "{none:?}");
    // Robot states are kept only by the shard serving their map. One publisher, one
    // subscription per shard: FIFO, so once a shard holds the last state sent on its map it
    // has seen (and dropped) the earlier ones on the other map.
    put_state(&client, &prefix, "rb", "map-b").await;
    put_state(&client, &prefix, "ra", "map-a").await;
    put_state(&client, &prefix, "ra2", "map-a").await;
    put_state(&client, &prefix, "rb2", "map-b").await;
    wait_state(&shards[0].2, "ra2").await;
    wait_state(&shards[1].2, "rb2").await;
    assert!(shards[0].2.robot_state("ra").is_some() && shards[1].2.robot_state("rb").is_some());
    assert!(shards[0].2.robot_state("rb").is_none(), "shard-a kept a state on map-b");
    for r in ["ra", "ra2"] {
        assert!(shards[1].2.robot_state(r).is_none(), "shard-b kept {r}, a state on map-a");
    }

    for (_, _, _, tx, task) in shards {
        let _ = tx.send(());
        within("shard stop", task).await.unwrap().unwrap();
    }
    within("unpublish", pa.delete()).await.unwrap();
    within("unpublish", pb.delete()).await.unwrap();
    let _ = within("close", client.close()).await;
    let _ = router_stop.send(());
    within("router stop", router).await.unwrap().unwrap();
}
