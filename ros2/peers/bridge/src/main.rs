//! A minimal zenoh-bridge-ros2dds for nomopp's bridge-mode end-to-end test.
//!
//! The upstream bridge binary is not on crates.io; this is its `main.rs` cut down to
//! what the test needs: a zenoh runtime with the `ros2dds` plugin loaded statically.
//!
//! Configuration, all from the environment so the test script stays simple:
//! - `NOMOPP_BRIDGE_CONNECT`: zenoh endpoint(s) to connect to, comma separated (required)
//! - `NOMOPP_BRIDGE_MODE`: zenoh mode, `peer` (default) or `client`
//! - `ROS_DOMAIN_ID`: the DDS domain (read by the plugin itself; default 0)
//! - `ROS_AUTOMATIC_DISCOVERY_RANGE` / `ROS_LOCALHOST_ONLY`: read by the plugin
//! - `NOMOPP_BRIDGE_NAMESPACE`: the bridge's ROS namespace (default `/`)
//! - `CYCLONEDDS_URI`: CycloneDDS configuration (the test confines it to loopback)
//!
//! Multicast scouting is off and the bridge listens nowhere: it reaches the zenoh
//! network only through the endpoints it is told to connect to.

use zenoh::{
    config::Config,
    internal::{plugins::PluginsManager, runtime::RuntimeBuilder},
};
use zenoh_plugin_trait::Plugin;

fn fail(msg: String) -> ! {
    eprintln!("nomopp-ros2dds-bridge: {msg}");
    std::process::exit(2);
}

fn config_from_env() -> Result<Config, String> {
    let connect = std::env::var("NOMOPP_BRIDGE_CONNECT")
        .map_err(|_| "NOMOPP_BRIDGE_CONNECT is not set".to_string())?;
    let endpoints: Vec<String> = connect
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect();
    if endpoints.is_empty() {
        return Err("NOMOPP_BRIDGE_CONNECT names no endpoint".into());
    }
    let mode = std::env::var("NOMOPP_BRIDGE_MODE").unwrap_or_else(|_| "peer".into());
    if mode != "peer" && mode != "client" {
        return Err(format!("NOMOPP_BRIDGE_MODE must be peer or client, not {mode:?}"));
    }
    let namespace = std::env::var("NOMOPP_BRIDGE_NAMESPACE").unwrap_or_else(|_| "/".into());

    let mut c = Config::default();
    let set = |c: &mut Config, key: &str, value: serde_json::Value| {
        c.insert_json5(key, &value.to_string())
            .map_err(|e| format!("config {key}: {e}"))
    };
    set(&mut c, "mode", serde_json::json!(mode))?;
    set(&mut c, "connect/endpoints", serde_json::json!(endpoints))?;
    set(&mut c, "listen/endpoints", serde_json::json!([]))?;
    // The test starts the bridge before the service: retry the connection often
    // (zenoh's default waits 1 s, then 2, then 4).
    set(
        &mut c,
        "connect/retry",
        serde_json::json!({ "period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5 }),
    )?;
    set(&mut c, "scouting/multicast/enabled", serde_json::json!(false))?;
    // The plugin's TRANSIENT_LOCAL routes use publication caches, which need timestamps.
    set(&mut c, "timestamping/enabled", serde_json::json!(true))?;
    set(&mut c, "adminspace/enabled", serde_json::json!(true))?;
    set(&mut c, "plugins_loading/enabled", serde_json::json!(true))?;
    // Domain and discovery range are left to the plugin, which reads ROS_DOMAIN_ID and
    // ROS_AUTOMATIC_DISCOVERY_RANGE itself.
    set(
        &mut c,
        "plugins/ros2dds",
        serde_json::json!({ "namespace": namespace }),
    )?;
    Ok(c)
}

#[tokio::main]
async fn main() {
    zenoh::init_log_from_env_or("z=info");
    tracing::info!(
        "nomopp-ros2dds-bridge (zenoh-plugin-ros2dds {})",
        zenoh_plugin_ros2dds::ROS2Plugin::PLUGIN_LONG_VERSION
    );
    let config = config_from_env().unwrap_or_else(|e| fail(e));

    let mut plugins = PluginsManager::static_plugins_only();
    plugins.declare_static_plugin::<zenoh_plugin_ros2dds::ROS2Plugin, &str>("ros2dds", true);

    let mut runtime = match RuntimeBuilder::new(config).plugins_manager(plugins).build().await {
        Ok(r) => r,
        Err(e) => fail(format!("cannot build the zenoh runtime: {e}")),
    };
    if let Err(e) = runtime.start().await {
        fail(format!("cannot start the zenoh runtime: {e}"));
    }
    println!("nomopp-ros2dds-bridge: started");
    // Run until SIGINT/SIGTERM.
    let mut term = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
        Ok(s) => s,
        Err(e) => fail(format!("cannot wait for SIGTERM: {e}")),
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {},
        _ = term.recv() => {},
    }
}
