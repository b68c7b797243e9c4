//! `--embedded-planner`: the planner service in the same process, on a loopback port, so
//! that one command runs everything (README's first command).
//!
//! The service runs [`nomopp_service::run`] as a task with multicast scouting off,
//! listening on `tcp/127.0.0.1:{free port}`; the simulator's session connects to it.
use nomopp_service::{ServiceError, Settings};
use std::time::Duration;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

/// A running in-process planner service.
pub struct EmbeddedPlanner {
    /// The endpoint it listens on, e.g. `tcp/127.0.0.1:41234`.
    pub endpoint: String,
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<Result<(), ServiceError>>>,
}

/// A free TCP port on 127.0.0.1 (bound, read back, released).
pub fn free_port() -> std::io::Result<u16> {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port())
}

fn set(c: &mut zenoh::Config, k: &str, v: &str) -> Result<(), String> {
    c.insert_json5(k, v).map_err(|e| format!("zenoh config {k}: {e}"))
}

impl EmbeddedPlanner {
    /// Starts the service with `settings` and waits (up to 20 s) until its port accepts
    /// connections.
    ///
    /// # Errors
    /// A message when no port is free, the config is refused or the service does not come up.
    pub async fn start(settings: Settings) -> Result<EmbeddedPlanner, String> {
        let port = free_port().map_err(|e| format!("no free port: {e}"))?;
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let mut c = zenoh::Config::default();
        set(&mut c, "mode", r#""peer""#)?;
        set(&mut c, "scouting/multicast/enabled", "false")?;
        set(&mut c, "listen/endpoints", &format!(r#"["{endpoint}"]"#))?;
        let (tx, rx) = oneshot::channel::<()>();
        let task = tokio::spawn(nomopp_service::run(c, settings, async move {
            let _ = rx.await;
        }));
        let deadline = tokio::time::Instant::now() + Duration::from_secs(20);
        loop {
            if task.is_finished() {
                let r = task.await;
                return Err(format!("embedded planner stopped at start: {r:?}"));
            }
            if tokio::net::TcpStream::connect(("127.0.0.1", port)).await.is_ok() {
                break;
            }
            if tokio::time::Instant::now() > deadline {
                return Err(format!("embedded planner did not listen on {endpoint} within 20 s"));
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        Ok(EmbeddedPlanner { endpoint, stop: Some(tx), task: Some(task) })
    }

    /// Stops the service and waits (up to 10 s) for it to finish.
    pub async fn stop(mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        if let Some(task) = self.task.take() {
            match tokio::time::timeout(Duration::from_secs(10), task).await {
                Ok(Ok(Ok(()))) => {}
                Ok(Ok(Err(e))) => tracing::warn!(error = %e, "embedded planner stopped with an error"),
                Ok(Err(e)) => tracing::warn!(error = %e, "embedded planner task failed"),
                Err(_) => tracing::warn!("embedded planner did not stop within 10 s"),
            }
        }
    }
}

impl Drop for EmbeddedPlanner {
    fn drop(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
    }
}
