//! rmw_zenoh's naming: data keys, type names and hashes, QoS strings, liveliness tokens,
//! GIDs and the attachment every message carries.
//!
//! From ros2/rmw_zenoh (`docs/design.md`, `liveliness_utils.cpp`, `attachment_helpers.cpp`,
//! `qos.cpp`):
//! - a topic or service is the key `<domain>/<fully qualified name without the outer '/'>/
//!   <DDS type name>/<type hash>`; an action is three services and two topics under
//!   `<name>/_action/`;
//! - an entity announces itself with the liveliness token `@ros2_lv/<domain>/<zid>/<nid>/
//!   <eid>/<NN|MP|MS|SS|SC>/<enclave>/<namespace>/<node>[/<name>/<type>/<hash>/<qos>]`, each
//!   chunk with `/` written `%` (an empty one is `%`), and its GID is the XXH3-128 of that
//!   token (low 64 bits first, little-endian);
//! - every put, query and reply carries the attachment `(i64 sequence number, i64 source
//!   timestamp ns, [u8; 16] GID)` in zenoh-ext's serializer layout.
use zenoh::bytes::ZBytes;

/// The hash of a type: `RIHS01_` and the SHA-256 of its type description (REP 2016), as
/// ROS 2 Jazzy computes it. Checked against rosbags' `hash_rihs01` by the Python peer
/// (ros2/tests/python).
pub mod type_hash {
    /// `nav_msgs/msg/OccupancyGrid`.
    pub const OCCUPANCY_GRID: &str = "RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7";
    /// `nav_msgs/msg/Path`.
    pub const PATH: &str = "RIHS01_1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b";
    /// `nav2_msgs/action/ComputePathToPose_SendGoal` (Jazzy's .action).
    pub const COMPUTE_PATH_TO_POSE_SEND_GOAL: &str = "RIHS01_e800806a220935f225495784663dfdd78b509335309a5127ed1112f6ce6b9dbc";
    /// `nav2_msgs/action/ComputePathToPose_GetResult` (Jazzy's .action).
    pub const COMPUTE_PATH_TO_POSE_GET_RESULT: &str = "RIHS01_386ab12c2f62a441596ef1140b3beca654a957eaac87e769c10de01b0e28208f";
    /// `nav2_msgs/action/ComputePathToPose_FeedbackMessage` (Jazzy's .action).
    pub const COMPUTE_PATH_TO_POSE_FEEDBACK_MESSAGE: &str = "RIHS01_a086c8f040554ab5883b433bded128a1d1a732d21ca57596b7fdbe7ad2d0b64a";
    /// `action_msgs/srv/CancelGoal`.
    pub const CANCEL_GOAL: &str = "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a";
    /// `action_msgs/msg/GoalStatusArray`.
    pub const GOAL_STATUS_ARRAY: &str = "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e";
}

/// DDS type names as rmw_zenoh writes them (`<pkg>::<msg|srv|action>::dds_::<Type>_`).
pub mod type_name {
    /// `nav_msgs/msg/OccupancyGrid`.
    pub const OCCUPANCY_GRID: &str = "nav_msgs::msg::dds_::OccupancyGrid_";
    /// `nav_msgs/msg/Path`.
    pub const PATH: &str = "nav_msgs::msg::dds_::Path_";
    /// The action's goal service.
    pub const COMPUTE_PATH_TO_POSE_SEND_GOAL: &str = "nav2_msgs::action::dds_::ComputePathToPose_SendGoal_";
    /// The action's result service.
    pub const COMPUTE_PATH_TO_POSE_GET_RESULT: &str = "nav2_msgs::action::dds_::ComputePathToPose_GetResult_";
    /// The action's feedback topic.
    pub const COMPUTE_PATH_TO_POSE_FEEDBACK_MESSAGE: &str = "nav2_msgs::action::dds_::ComputePathToPose_FeedbackMessage_";
    /// Every action's cancel service.
    pub const CANCEL_GOAL: &str = "action_msgs::srv::dds_::CancelGoal_";
    /// Every action's status topic.
    pub const GOAL_STATUS_ARRAY: &str = "action_msgs::msg::dds_::GoalStatusArray_";
}

/// A ROS name made fully qualified: `name` if it starts with `/`, else `namespace/name`
/// (a namespace without its leading `/` gets one; an empty namespace is `/`).
pub fn fully_qualified(namespace: &str, name: &str) -> String {
    if name.starts_with('/') {
        return name.to_string();
    }
    let ns = namespace.trim_end_matches('/');
    if ns.is_empty() {
        format!("/{name}")
    } else if ns.starts_with('/') {
        format!("{ns}/{name}")
    } else {
        format!("/{ns}/{name}")
    }
}

/// The namespace as ROS writes it: `/` when empty, else with one leading `/`.
pub fn normalised_namespace(namespace: &str) -> String {
    let ns = namespace.trim_matches('/');
    if ns.is_empty() {
        "/".to_string()
    } else {
        format!("/{ns}")
    }
}

/// The data key of a topic or service: `<domain>/<fq name without outer '/'>/<type>/<hash>`.
pub fn data_key(domain_id: u32, fq_name: &str, type_name: &str, type_hash: &str) -> String {
    format!("{domain_id}/{}/{type_name}/{type_hash}", fq_name.trim_matches('/'))
}

/// The key zenoh-bridge-ros2dds uses for a topic, service or action part: the fully
/// qualified name without its outer `/` (the bridge's own namespace, when it has one, is
/// the front's namespace here).
pub fn bridge_key(fq_name: &str) -> String {
    fq_name.trim_matches('/').to_string()
}

/// rmw's reliability, durability and history enums, by their numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// 1 reliable, 2 best effort.
    pub reliability: u8,
    /// 1 transient local, 2 volatile.
    pub durability: u8,
    /// 1 keep last, 2 keep all.
    pub history: u8,
    /// Depth of the history.
    pub depth: u32,
}

impl Qos {
    /// rmw_zenoh's defaults: reliable, volatile, keep last 42 (and infinite deadline,
    /// lifespan and lease, automatic liveliness, which every profile here keeps).
    pub const RMW_ZENOH_DEFAULT: Qos = Qos { reliability: 1, durability: 2, history: 1, depth: 42 };
    /// `/map` as map_server publishes it and Nav2 subscribes: reliable, transient local,
    /// keep last 1.
    pub const MAP: Qos = Qos { reliability: 1, durability: 1, history: 1, depth: 1 };
    /// rmw's services default: reliable, volatile, keep last 10.
    pub const SERVICES: Qos = Qos { reliability: 1, durability: 2, history: 1, depth: 10 };
    /// An action's status topic: reliable, transient local, keep last 1.
    pub const ACTION_STATUS: Qos = Qos { reliability: 1, durability: 1, history: 1, depth: 1 };
    /// An action's feedback topic: the default profile, keep last 10.
    pub const ACTION_FEEDBACK: Qos = Qos { reliability: 1, durability: 2, history: 1, depth: 10 };
    /// Nav2's planner server's `plan` publisher: the default profile, keep last 1.
    pub const PLAN: Qos = Qos { reliability: 1, durability: 2, history: 1, depth: 1 };

    /// The token's QoS chunk, `R:D:H,depth:deadline_s,deadline_ns:lifespan_s,lifespan_ns:
    /// liveliness,lease_s,lease_ns`, with every value at rmw_zenoh's default left empty.
    pub fn to_keyexpr(&self) -> String {
        let d = Qos::RMW_ZENOH_DEFAULT;
        let field = |v: u32, default: u32| if v == default { String::new() } else { v.to_string() };
        format!(
            "{}:{}:{},{}:,:,:,,",
            field(self.reliability.into(), d.reliability.into()),
            field(self.durability.into(), d.durability.into()),
            field(self.history.into(), d.history.into()),
            field(self.depth, d.depth),
        )
    }
}

/// What a liveliness token announces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntityKind {
    /// A node (`NN`).
    Node,
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscription,
    /// A service server (`SS`).
    Service,
    /// A service client (`SC`).
    Client,
}

impl EntityKind {
    /// The token's chunk.
    pub fn as_str(self) -> &'static str {
        match self {
            EntityKind::Node => "NN",
            EntityKind::Publisher => "MP",
            EntityKind::Subscription => "MS",
            EntityKind::Service => "SS",
            EntityKind::Client => "SC",
        }
    }
}

/// A name made one key chunk: `/` becomes `%`, and an empty name is `%`.
pub fn mangle(name: &str) -> String {
    if name.is_empty() {
        "%".to_string()
    } else {
        name.replace('/', "%")
    }
}

/// The node an entity belongs to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// ROS domain id.
    pub domain_id: u32,
    /// The session's zenoh id, as zenoh prints it.
    pub zid: String,
    /// The node's id within the session.
    pub node_id: u32,
    /// The security enclave, `/` by default.
    pub enclave: String,
    /// The namespace, normalised (`/` when empty).
    pub namespace: String,
    /// The node's name.
    pub name: String,
}

/// The topic or service of an entity other than a node.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// Fully qualified name.
    pub name: String,
    /// DDS type name.
    pub type_name: String,
    /// RIHS01 type hash.
    pub type_hash: String,
    /// Its QoS.
    pub qos: Qos,
}

/// The liveliness token of entity `entity_id` of `node` (a node's own token has no topic).
pub fn liveliness_token(node: &NodeInfo, entity_id: u32, kind: EntityKind, topic: Option<&TopicInfo>) -> String {
    let mut token = format!(
        "@ros2_lv/{}/{}/{}/{}/{}/{}/{}/{}",
        node.domain_id,
        node.zid,
        node.node_id,
        entity_id,
        kind.as_str(),
        mangle(&node.enclave),
        mangle(&node.namespace),
        mangle(&node.name)
    );
    if let Some(t) = topic {
        token.push_str(&format!("/{}/{}/{}/{}", mangle(&t.name), mangle(&t.type_name), mangle(&t.type_hash), t.qos.to_keyexpr()));
    }
    token
}

/// The GID of the entity with this liveliness token: XXH3-128 of the token, low 64 bits
/// first, each half little-endian (rmw_zenoh copies the two `u64`s of the hash in order).
pub fn gid(token: &str) -> [u8; 16] {
    let h = xxhash_rust::xxh3::xxh3_128(token.as_bytes());
    let mut out = [0u8; 16];
    out[..8].copy_from_slice(&(h as u64).to_le_bytes());
    out[8..].copy_from_slice(&((h >> 64) as u64).to_le_bytes());
    out
}

/// The attachment of every rmw_zenoh put, query and reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// The writer's sequence number (a reply echoes the request's).
    pub sequence_number: i64,
    /// When it was sent, nanoseconds since the Unix epoch.
    pub source_timestamp_ns: i64,
    /// The writer's GID (a reply echoes the client's).
    pub source_gid: [u8; 16],
}

impl Attachment {
    /// The bytes: zenoh-ext's serialisation of `(i64, i64, [u8; 16])`, that is two
    /// little-endian i64, then the array as a LEB128 length (16) and its bytes.
    pub fn to_zbytes(&self) -> ZBytes {
        zenoh_ext::z_serialize(&(self.sequence_number, self.source_timestamp_ns, self.source_gid))
    }

    /// Reads an attachment.
    ///
    /// # Errors
    /// A message when the bytes are not an rmw_zenoh attachment.
    pub fn from_zbytes(bytes: &ZBytes) -> Result<Self, String> {
        if bytes.len() != 33 {
            return Err(format!("attachment of {} bytes, expected 33", bytes.len()));
        }
        let (sequence_number, source_timestamp_ns, source_gid) =
            zenoh_ext::z_deserialize::<(i64, i64, [u8; 16])>(bytes).map_err(|e| format!("attachment: {e:?}"))?;
        Ok(Attachment { sequence_number, source_timestamp_ns, source_gid })
    }
}

/// Nanoseconds since the Unix epoch by the system clock (0 if the clock is before it).
pub fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_rmw_zenoh() {
        assert_eq!(fully_qualified("", "map"), "/map");
        assert_eq!(fully_qualified("/robot1/", "map"), "/robot1/map");
        assert_eq!(fully_qualified("robot1", "map"), "/robot1/map");
        assert_eq!(fully_qualified("robot1", "/map"), "/map");
        assert_eq!(
            data_key(0, "/map", type_name::OCCUPANCY_GRID, type_hash::OCCUPANCY_GRID),
            "0/map/nav_msgs::msg::dds_::OccupancyGrid_/RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7"
        );
        assert_eq!(
            data_key(3, "/r1/compute_path_to_pose/_action/send_goal", "T", "H"),
            "3/r1/compute_path_to_pose/_action/send_goal/T/H"
        );
    }

    #[test]
    fn qos_strings_leave_defaults_empty() {
        // The service token of rmw_zenoh's design document ends in `::,10:,:,:,,`.
        assert_eq!(Qos::SERVICES.to_keyexpr(), "::,10:,:,:,,");
        assert_eq!(Qos::MAP.to_keyexpr(), ":1:,1:,:,:,,");
        assert_eq!(Qos::RMW_ZENOH_DEFAULT.to_keyexpr(), "::,:,:,:,,");
    }

    #[test]
    fn tokens_mangle_slashes() {
        let node = NodeInfo {
            domain_id: 0,
            zid: "f1eec80b0794deb18ff9ee5a0182029d".into(),
            node_id: 0,
            enclave: "/".into(),
            namespace: "/".into(),
            name: "simple_service_server".into(),
        };
        let srv = TopicInfo {
            name: "/add_two_ints".into(),
            type_name: "example_interfaces::srv::dds_::AddTwoInts_".into(),
            type_hash: "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a".into(),
            qos: Qos::SERVICES,
        };
        // As a token rmw_zenoh declared for this service server.
        assert_eq!(
            liveliness_token(&node, 10, EntityKind::Service, Some(&srv)),
            "@ros2_lv/0/f1eec80b0794deb18ff9ee5a0182029d/0/10/SS/%/%/simple_service_server/%add_two_ints/\
             example_interfaces::srv::dds_::AddTwoInts_/RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a/::,10:,:,:,,"
        );
        assert_eq!(
            liveliness_token(&node, 0, EntityKind::Node, None),
            "@ros2_lv/0/f1eec80b0794deb18ff9ee5a0182029d/0/0/NN/%/%/simple_service_server"
        );
        assert_eq!(mangle(""), "%");
    }

    #[test]
    fn gid_is_xxh3_128_low_half_first() {
        // XXH3-128 of the empty input is 0x99aa06d3014798d86001c324468d497f.
        let g = gid("");
        assert_eq!(g[..8], 0x6001c324468d497f_u64.to_le_bytes());
        assert_eq!(g[8..], 0x99aa06d3014798d8_u64.to_le_bytes());
    }

    #[test]
    fn attachment_layout_is_pinned() {
        let a = Attachment { sequence_number: 1, source_timestamp_ns: 0x0102030405060708, source_gid: [0xab; 16] };
        let bytes = a.to_zbytes().to_bytes().to_vec();
        let mut expected = vec![1, 0, 0, 0, 0, 0, 0, 0, 8, 7, 6, 5, 4, 3, 2, 1, 16];
        expected.extend_from_slice(&[0xab; 16]);
        assert_eq!(bytes, expected);
        assert_eq!(Attachment::from_zbytes(&ZBytes::from(bytes)).unwrap(), a);
        assert!(Attachment::from_zbytes(&ZBytes::from(vec![1, 2, 3])).is_err());
    }
}
