//! The router behind `planner-service router`: a plain zenoh router in the project's own
//! binary, so that a deployment needs no separate `zenohd` build (docs/deploy.md says why).
//!
//! It opens one zenoh session in router mode (the binary builds the config from the shared
//! zenoh flags; zenoh's router default is to listen on `tcp/[::]:7447`) and holds
//! it until the stop signal. Everything a router does (routing, TLS, user/password
//! authentication, access control, lease and keep-alive) comes from that config. There are no
//! storages and no plugins: state lives with its publishers (late joiners ask their
//! queryables), so a restarted router loses nothing.
use super::ServiceError;
use std::future::Future;

/// Runs a zenoh router with `config` until `shutdown` resolves, then closes it.
///
/// # Errors
/// [`ServiceError::Zenoh`] when the session cannot be opened (a bad config value, a port
/// already taken, an unreadable certificate or password file).
pub async fn run(config: zenoh::Config, shutdown: impl Future<Output = ()>) -> Result<(), ServiceError> {
    let session =
        zenoh::open(config).await.map_err(|e| ServiceError::Zenoh { what: "open router session", message: e.to_string() })?;
    let zid = session.info().zid().await;
    tracing::info!(%zid, "zenoh router ready");
    shutdown.await;
    if let Err(e) = session.close().await {
        tracing::warn!(error = %e, "closing the router session failed");
    }
    tracing::info!("zenoh router stopped");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn two_clients_talk_through_the_router_and_it_stops_on_the_signal() {
        let port = std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).unwrap().port();
        let mut rc = zenoh::Config::default();
        rc.insert_json5("mode", r#""router""#).unwrap();
        rc.insert_json5("listen/endpoints", &format!(r#"["tcp/127.0.0.1:{port}"]"#)).unwrap();
        rc.insert_json5("scouting/multicast/enabled", "false").unwrap();
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let router = tokio::spawn(run(rc, async move {
            let _ = rx.await;
        }));
        let client = || {
            let mut c = zenoh::Config::default();
            c.insert_json5("mode", r#""client""#).unwrap();
            c.insert_json5("connect/endpoints", &format!(r#"["tcp/127.0.0.1:{port}"]"#)).unwrap();
            c.insert_json5("connect/timeout_ms", "10000").unwrap();
            c.insert_json5("scouting/multicast/enabled", "false").unwrap();
            c
        };
        let step = std::time::Duration::from_secs(20);
        let a = tokio::time::timeout(step, zenoh::open(client())).await.unwrap().unwrap();
        let b = tokio::time::timeout(step, zenoh::open(client())).await.unwrap().unwrap();
        let sub = a.declare_subscriber("router_test/k").await.unwrap();
        // The subscription reaches the router asynchronously: put until it arrives.
        let got = tokio::time::timeout(step, async {
            loop {
                b.put("router_test/k", "hello").await.unwrap();
                if let Ok(Ok(s)) = tokio::time::timeout(std::time::Duration::from_millis(100), sub.recv_async()).await {
                    return s.payload().to_bytes().into_owned();
                }
            }
        })
        .await
        .unwrap();
        assert_eq!(got, b"hello");
        tx.send(()).unwrap();
        tokio::time::timeout(step, router).await.unwrap().unwrap().unwrap();
        let _ = a.close().await;
        let _ = b.close().await;
    }
}
