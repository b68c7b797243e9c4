//! `planner-service status` run as a process against a real service on loopback: the table
//! for a person, `--json` for a script, and exit 1 when no planner answers.
use nomopp_proto::status::Status;
use std::process::Command;
use std::time::Duration;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).unwrap()
}

fn status(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_planner-service")).arg("status").args(args).output().expect("run planner-service status")
}

#[tokio::test(flavor = "multi_thread")]
async fn status_prints_a_running_service_and_fails_without_one() {
    let port = free_port();
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", r#""peer""#).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    c.insert_json5("listen/endpoints", &format!(r#"["tcp/127.0.0.1:{port}"]"#)).unwrap();
    let prefix = format!("status_cli/{}", std::process::id());
    // Heap trims every 20 ms, so the status shows some soon after the start.
    let settings = nomopp_service::Settings {
        prefix: prefix.clone(),
        instance: "cli-test".into(),
        workers: 1,
        malloc_trim_period: Some(Duration::from_millis(20)),
        ..Default::default()
    };
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let svc = tokio::spawn(nomopp_service::run(c, settings, async move {
        let _ = rx.await;
    }));
    let ep = format!("tcp/127.0.0.1:{port}");
    let flags = ["-e", ep.as_str(), "--no-multicast-scouting", "--prefix", prefix.as_str(), "--timeout-s", "10"];
    let out = tokio::task::spawn_blocking({
        let flags: Vec<String> = flags.iter().map(|s| s.to_string()).collect();
        move || {
            let mut a: Vec<&str> = flags.iter().map(String::as_str).collect();
            a.push("--json");
            status(&a)
        }
    })
    .await
    .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s: Status = serde_json::from_slice(out.stdout.split(|b| *b == b'\n').next().unwrap()).expect("one Status JSON line");
    assert_eq!(s.instance, "cli-test");
    assert!(s.refused.contains_key("stale") && s.uptime_s >= 0.0);
    // The process's memory as the allocator counts it (glibc), and the trims done so far.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        let m = s.memory.expect("the status carries the memory");
        assert!(m.resident_bytes > 0 && m.heap_in_use_bytes > 0, "{m:?}");
        let first = m.trims;
        let deadline = std::time::Instant::now() + Duration::from_secs(20);
        loop {
            let flags: Vec<String> = flags.iter().map(|s| s.to_string()).chain(["--json".to_string()]).collect();
            let out = tokio::task::spawn_blocking(move || status(&flags.iter().map(String::as_str).collect::<Vec<_>>())).await.unwrap();
            let again: Status = serde_json::from_slice(out.stdout.split(|b| *b == b'\n').next().unwrap()).expect("one Status JSON line");
            if again.memory.is_some_and(|m| m.trims > first) {
                break;
            }
            assert!(std::time::Instant::now() < deadline, "no heap trim within 20 s at a 20 ms period: {:?}", again.memory);
        }
    }
    let flags_owned: Vec<String> = flags.iter().map(|s| s.to_string()).collect();
    let out = tokio::task::spawn_blocking(move || status(&flags_owned.iter().map(String::as_str).collect::<Vec<_>>())).await.unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("planner cli-test") && text.contains("refused: nothing"), "{text}");
    let _ = tx.send(());
    tokio::time::timeout(Duration::from_secs(30), svc).await.unwrap().unwrap().unwrap();
    // Nobody there any more (not even a session to open): exit 1 and say why.
    let out = tokio::task::spawn_blocking(move || status(&["-e", &ep, "--no-multicast-scouting", "--timeout-s", "1"])).await.unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no planner answered") || err.contains("zenoh open"), "{err}");
}
