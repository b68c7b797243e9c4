//! zenoh's example-program flags (`-c -m -l -e --no-multicast-scouting --cfg`), shared by
//! both binaries, and their translation into a zenoh [`Config`]: the file first, then each
//! flag written to its config path, as in zenoh's own `examples/src/lib.rs`.
use clap::Args;
use zenoh::config::Config;

/// The flags every nomopp program flattens.
#[derive(Debug, Clone, Default, Args)]
pub struct CommonArgs {
    /// A zenoh configuration file (JSON5), read before the other flags apply.
    #[arg(short = 'c', long = "config", env = "ZENOH_CONFIG")]
    pub config: Option<String>,
    /// The zenoh session mode.
    #[arg(short = 'm', long = "mode", value_parser = ["peer", "client", "router"])]
    pub mode: Option<String>,
    /// Endpoints to connect to, e.g. `tcp/127.0.0.1:7447` (repeatable).
    #[arg(short = 'e', long = "connect")]
    pub connect: Vec<String>,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:0` (repeatable).
    #[arg(short = 'l', long = "listen")]
    pub listen: Vec<String>,
    /// Turn off multicast scouting (always do so in containers and tests).
    #[arg(long = "no-multicast-scouting")]
    pub no_multicast_scouting: bool,
    /// Any other config value, `KEY:VALUE` with VALUE in JSON5 (repeatable).
    #[arg(long = "cfg")]
    pub cfg: Vec<String>,
}

/// Why a [`CommonArgs`] could not become a [`Config`].
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The config file could not be read or parsed.
    #[error("zenoh config file {path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// A flag's value was refused by zenoh.
    #[error("zenoh config {key}: {message}")]
    Value {
        /// The config path.
        key: String,
        /// What went wrong.
        message: String,
    },
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| serde_json::Value::String(s.clone()).to_string()).collect();
    format!("[{}]", quoted.join(","))
}

impl CommonArgs {
    /// Builds the zenoh config: the file (if any), then each flag.
    ///
    /// # Errors
    /// [`ConfigError`] when the file is unreadable or a value is refused.
    pub fn to_config(&self) -> Result<Config, ConfigError> {
        let mut config = match &self.config {
            Some(path) => Config::from_file(path)
                .map_err(|e| ConfigError::File { path: path.clone(), message: e.to_string() })?,
            None => Config::default(),
        };
        let mut set = |key: &str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|e| ConfigError::Value { key: key.to_string(), message: e.to_string() })
        };
        if let Some(mode) = &self.mode {
            set("mode", format!("\"{mode}\""))?;
        }
        if !self.connect.is_empty() {
            set("connect/endpoints", json_list(&self.connect))?;
        }
        if !self.listen.is_empty() {
            set("listen/endpoints", json_list(&self.listen))?;
        }
        if self.no_multicast_scouting {
            set("scouting/multicast/enabled", "false".to_string())?;
        }
        for kv in &self.cfg {
            let (k, v) = kv.split_once(':').ok_or_else(|| ConfigError::Value {
                key: kv.clone(),
                message: "expected KEY:VALUE".to_string(),
            })?;
            set(k, v.to_string())?;
        }
        Ok(config)
    }
}
