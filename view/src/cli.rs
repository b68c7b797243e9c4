//! The view's flags: [`ViewOptions`] (HTTP address, update rate, limits) and [`ViewArgs`]
//! (those plus zenoh's flags and the prefix), flattened by `planner-service view`.
//! `sim-client run --view ADDR` uses the defaults with its own session and prefix.
use crate::{ViewLimits, ViewSettings};
use clap::Args;
use nomopp_net::CommonArgs;
use nomopp_proto::keys;
use std::net::SocketAddr;
use std::time::Duration;

/// The view's own flags.
#[derive(Debug, Clone, Args)]
pub struct ViewOptions {
    /// Address of the web page (publish it on loopback only unless you mean to share it).
    #[arg(long, env = "NOMOPP_VIEW_HTTP", default_value = "127.0.0.1:8090")]
    pub http: SocketAddr,
    /// Live frames per second sent to each open page.
    #[arg(long, env = "NOMOPP_VIEW_UPDATE_HZ", default_value_t = 15.0)]
    pub update_hz: f64,
    /// Most robots kept.
    #[arg(long, env = "NOMOPP_VIEW_MAX_ROBOTS", default_value_t = ViewLimits::default().max_robots)]
    pub max_robots: usize,
    /// Most obstacles kept (all maps).
    #[arg(long, env = "NOMOPP_VIEW_MAX_OBSTACLES", default_value_t = ViewLimits::default().max_obstacles)]
    pub max_obstacles: usize,
    /// Most maps kept.
    #[arg(long, env = "NOMOPP_VIEW_MAX_MAPS", default_value_t = ViewLimits::default().max_maps)]
    pub max_maps: usize,
    /// Largest map kept, cells.
    #[arg(long, env = "NOMOPP_VIEW_MAX_MAP_CELLS", default_value_t = ViewLimits::default().max_map_cells)]
    pub max_map_cells: u64,
    /// Largest payload read, bytes.
    #[arg(long, env = "NOMOPP_VIEW_MAX_PAYLOAD_BYTES", default_value_t = ViewLimits::default().max_payload_bytes)]
    pub max_payload_bytes: usize,
}

impl Default for ViewOptions {
    fn default() -> Self {
        let l = ViewLimits::default();
        ViewOptions {
            http: ViewSettings::default().http,
            update_hz: 15.0,
            max_robots: l.max_robots,
            max_obstacles: l.max_obstacles,
            max_maps: l.max_maps,
            max_map_cells: l.max_map_cells,
            max_payload_bytes: l.max_payload_bytes,
        }
    }
}

impl ViewOptions {
    /// The settings for `prefix`.
    ///
    /// # Errors
    /// A message naming the flag that cannot be used.
    pub fn settings(&self, prefix: &str) -> Result<ViewSettings, String> {
        if !(self.update_hz.is_finite() && self.update_hz > 0.0 && self.update_hz <= 100.0) {
            return Err(format!("--update-hz must be in (0, 100], got {}", self.update_hz));
        }
        Ok(ViewSettings {
            prefix: prefix.to_string(),
            http: self.http,
            limits: ViewLimits {
                max_payload_bytes: self.max_payload_bytes,
                max_map_cells: self.max_map_cells,
                max_maps: self.max_maps,
                max_robots: self.max_robots,
                max_obstacles: self.max_obstacles,
                ..ViewLimits::default()
            },
            update_every: Duration::from_secs_f64(1.0 / self.update_hz),
            ..ViewSettings::default()
        })
    }
}

/// Flags of a stand-alone view (`planner-service view`).
#[derive(Debug, Clone, Args)]
pub struct ViewArgs {
    /// zenoh flags.
    #[command(flatten)]
    pub zenoh: CommonArgs,
    /// Key prefix of every key.
    #[arg(long, env = "NOMOPP_PREFIX", default_value = keys::DEFAULT_PREFIX)]
    pub prefix: String,
    /// The view's flags.
    #[command(flatten)]
    pub view: ViewOptions,
}

impl ViewArgs {
    /// The zenoh config and the view's settings.
    ///
    /// # Errors
    /// A message naming the flag that cannot be used.
    pub fn resolve(&self) -> Result<(zenoh::Config, ViewSettings), String> {
        let config = self.zenoh.to_config().map_err(|e| e.to_string())?;
        Ok((config, self.view.settings(&self.prefix)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        view: ViewArgs,
    }

    #[test]
    fn defaults_and_refusals() {
        let cli = Cli::try_parse_from(["x", "--no-multicast-scouting", "--http", "127.0.0.1:0"]).unwrap();
        let (_, s) = cli.view.resolve().unwrap();
        assert_eq!(s.http.port(), 0);
        assert_eq!(s.limits, ViewLimits::default());
        let cli = Cli::try_parse_from(["x", "--update-hz", "0"]).unwrap();
        assert!(cli.view.resolve().is_err());
    }
}
