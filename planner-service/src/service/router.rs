//! `planner-service router`: a plain zenoh router in this binary, so that a deployment needs
//! no separate `zenohd` build (docs/deploy.md says why).
//!
//! It opens one zenoh session in router mode from the shared zenoh flags (config file first,
//! then `-l`, `-e`, `--cfg`; zenoh's router default is to listen on `tcp/[::]:7447`) and holds
//! it until the stop signal. Everything a router does (routing, TLS, user/password
//! authentication, access control, lease and keep-alive) comes from that config. There are no
//! storages and no plugins: state lives with its publishers (late joiners ask their
//! queryables), so a restarted router loses nothing.
use super::ServiceError;
use clap::Args;
use nomopp_proto::cli::CommonArgs;
use std::future::Future;

/// Flags of `planner-service router`.
#[derive(Debug, Clone, Args)]
pub struct RouterArgs {
    /// zenoh flags (`-m` may only be `router`).
    #[command(flatten)]
    pub zenoh: CommonArgs,
}

impl RouterArgs {
    /// The zenoh config these flags describe, in router mode.
    ///
    /// # Errors
    /// A message when `-m` names another mode, or the config cannot be built.
    pub fn to_config(&self) -> Result<zenoh::Config, String> {
        let mut args = self.zenoh.clone();
        match args.mode.as_deref() {
            None | Some("router") => args.mode = Some("router".to_string()),
            Some(other) => return Err(format!("`router` runs in router mode only, not {other:?}")),
        }
        args.to_config().map_err(|e| e.to_string())
    }
}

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
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        router: RouterArgs,
    }

    #[test]
    fn router_mode_is_forced_and_other_modes_refused() {
        let cli = Cli::try_parse_from(["x", "-l", "tcp/127.0.0.1:0"]).unwrap();
        let c = cli.router.to_config().unwrap();
        assert_eq!(c.get_json("mode").unwrap(), r#""router""#);
        let cli = Cli::try_parse_from(["x", "-m", "client"]).unwrap();
        assert!(cli.router.to_config().unwrap_err().contains("router mode only"));
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn two_clients_talk_through_the_router_and_it_stops_on_the_signal() {
        let port = std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).unwrap().port();
        let cli = Cli::try_parse_from(["x", "-l", &format!("tcp/127.0.0.1:{port}"), "--no-multicast-scouting"]).unwrap();
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let router = tokio::spawn(run(cli.router.to_config().unwrap(), async move {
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
