//! What the front is and how much it accepts ([`FrontSettings`]), and why it could not start
//! ([`FrontError`]).
use crate::convert::UnknownCells;
use nomopp_proto::keys;
use std::time::Duration;

/// Which zenoh convention the front's ROS keys follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Naming {
    /// rmw_zenoh's: `<domain>/<name>/<type>/<hash>` keys, the attachment on every put,
    /// query and reply, and `@ros2_lv` liveliness tokens (docs/ros2.md, "Keys and QoS").
    #[default]
    RmwZenoh,
    /// zenoh-bridge-ros2dds's: the plain name (`map`, `plan`,
    /// `compute_path_to_pose/_action/send_goal`, ...) under the namespace, no domain or type
    /// hash, no attachment required or sent, no liveliness tokens. The bridge finds the
    /// front's keys by zenoh matching; the DDS domain is the bridge's.
    Bridge,
}

/// What the front is and how much it accepts.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontSettings {
    /// Which convention the keys follow.
    pub naming: Naming,
    /// The nomopp key prefix.
    pub prefix: String,
    /// ROS domain id (the first chunk of every ROS key).
    pub domain_id: u32,
    /// ROS namespace of the node and of its relative names; empty for none.
    pub namespace: String,
    /// The node's name.
    pub node_name: String,
    /// The map id under which `/map` is installed.
    pub map_id: String,
    /// The robot id of the plan queries (the last chunk of `{p}/plan/{robot_id}`).
    pub robot_id: String,
    /// The map topic, relative to the namespace unless it starts with `/`.
    pub map_topic: String,
    /// The topic each path is published on.
    pub plan_topic: String,
    /// The action's name.
    pub action_name: String,
    /// What unknown cells become.
    pub unknown: UnknownCells,
    /// Largest OccupancyGrid accepted, bytes.
    pub max_map_bytes: usize,
    /// Largest action request accepted, bytes.
    pub max_request_bytes: usize,
    /// Goals planned at once; more are not accepted.
    pub max_goals_in_flight: usize,
    /// Goals remembered (for get_result, cancel and status); the oldest finished go first.
    pub max_goals_kept: usize,
    /// How long a plan query may take.
    pub plan_timeout: Duration,
}

impl Default for FrontSettings {
    fn default() -> Self {
        FrontSettings {
            naming: Naming::RmwZenoh,
            prefix: keys::DEFAULT_PREFIX.to_string(),
            domain_id: 0,
            namespace: String::new(),
            node_name: "nomopp_planner".to_string(),
            map_id: "ros".to_string(),
            robot_id: "ros".to_string(),
            map_topic: "map".to_string(),
            plan_topic: "plan".to_string(),
            action_name: "compute_path_to_pose".to_string(),
            unknown: UnknownCells::Occupied,
            max_map_bytes: 64 << 20,
            max_request_bytes: 64 << 10,
            max_goals_in_flight: 16,
            max_goals_kept: 256,
            plan_timeout: Duration::from_secs(10),
        }
    }
}

impl FrontSettings {
    /// Checks the settings.
    ///
    /// # Errors
    /// A message naming the first unusable setting.
    pub fn check(&self) -> Result<(), String> {
        if !keys::valid_id(&self.map_id) {
            return Err(format!("ROS map id {:?} is not a valid key chunk", self.map_id));
        }
        if !keys::valid_id(&self.robot_id) {
            return Err(format!("ROS robot id {:?} is not a valid key chunk", self.robot_id));
        }
        if self.domain_id > 232 {
            return Err(format!("ROS domain id {} is over 232", self.domain_id));
        }
        for (what, name) in [("namespace", &self.namespace), ("node name", &self.node_name), ("map topic", &self.map_topic),
            ("plan topic", &self.plan_topic), ("action name", &self.action_name)]
        {
            let ok_chars = name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/');
            if !ok_chars || name.contains("//") {
                return Err(format!("ROS {what} {name:?}: only letters, digits, '_' and single '/' are allowed"));
            }
        }
        if self.node_name.is_empty() || self.node_name.contains('/') {
            return Err(format!("ROS node name {:?} must be one non-empty name", self.node_name));
        }
        if self.max_goals_in_flight == 0 || self.max_goals_kept < self.max_goals_in_flight {
            return Err("goals in flight must be at least 1 and at most the goals kept".to_string());
        }
        Ok(())
    }
}

/// Why the front could not start.
#[derive(Debug, thiserror::Error)]
pub enum FrontError {
    /// The settings are unusable.
    #[error("ROS 2 front settings: {0}")]
    Settings(String),
    /// A zenoh declaration failed.
    #[error("ROS 2 front: zenoh: {what}: {message}")]
    Zenoh {
        /// What the front was declaring.
        what: &'static str,
        /// zenoh's message.
        message: String,
    },
}

pub(super) fn zerr(what: &'static str) -> impl FnOnce(zenoh::Error) -> FrontError {
    move |e| FrontError::Zenoh { what, message: e.to_string() }
}
