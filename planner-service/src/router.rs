//! `planner-service router`: its flags. The router itself is `nomopp_service::router`.
use clap::Args;
use nomopp_net::CommonArgs;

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
}
