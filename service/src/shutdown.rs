//! The binary's stop signal: the first of Ctrl-C (SIGINT) and SIGTERM.
//!
//! [`crate::run`] takes any future as its stop signal (mini-redis's shape): the
//! binary passes [`signal`], a test passes a `oneshot` receiver.

/// Resolves on Ctrl-C or, on Unix, SIGTERM. If a handler cannot be installed, it logs and
/// waits for the other one only.
pub async fn signal() {
    let ctrl_c = async {
        if let Err(e) = tokio::signal::ctrl_c().await {
            tracing::error!(error = %e, "cannot listen for Ctrl-C");
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(e) => {
                tracing::error!(error = %e, "cannot listen for SIGTERM");
                std::future::pending::<()>().await;
            }
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => tracing::info!("Ctrl-C: shutting down"),
        _ = term => tracing::info!("SIGTERM: shutting down"),
    }
}
