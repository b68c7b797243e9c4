//! ROS 2 messages the front speaks, and their CDR encoding.
//!
//! The encoding is OMG CDR, little-endian, behind the 4-byte encapsulation header
//! `00 01 00 00` that every ROS 2 middleware puts first; primitives are aligned to their own
//! size counted from the end of the header. The `cdr` crate (0.2.4, the one
//! zenoh-bridge-ros2dds uses) does the encoding through serde; the structs below mirror the
//! `.msg` / `.action` definitions field for field, in order, since CDR carries no names.
//!
//! Decoding is bounded ([`decode`]): a payload longer than the caller's limit is refused
//! before it is read, strings are read byte by byte against [`MAX_STRING_BYTES`] (the `cdr`
//! crate would allocate whatever length a string claims), sequences grow only as their
//! elements arrive, and every failure is a [`CdrError`], never a panic.
use serde::de::{self, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Longest string accepted inside a message (frame ids, planner ids, error messages).
pub const MAX_STRING_BYTES: usize = 4096;

/// The encapsulation header of little-endian plain CDR.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why bytes could not become a message (or a message bytes).
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// The payload is longer than the limit for its topic or service.
    #[error("payload of {len} bytes is over the limit of {limit} bytes")]
    TooLarge {
        /// Bytes that arrived.
        len: usize,
        /// The limit.
        limit: usize,
    },
    /// The bytes are not a CDR encoding of the expected message.
    #[error("malformed CDR: {0}")]
    Malformed(String),
    /// Bytes were left over after the message.
    #[error("{0} bytes left over after the message")]
    Trailing(usize),
    /// The message could not be encoded.
    #[error("cannot encode: {0}")]
    Encode(String),
}

/// Encodes `msg` as little-endian CDR with its encapsulation header.
///
/// # Errors
/// [`CdrError::Encode`] if the `cdr` crate refuses the value (it does not for these types).
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, CdrError> {
    cdr::serialize::<_, _, cdr::CdrLe>(msg, cdr::Infinite).map_err(|e| CdrError::Encode(e.to_string()))
}

/// Decodes one message from `bytes`, refusing payloads over `limit` bytes.
///
/// Either byte order is accepted (the header says which). Up to 3 bytes of padding may
/// follow the message (some writers pad the payload to a multiple of 4); more is refused.
///
/// # Errors
/// [`CdrError::TooLarge`], [`CdrError::Malformed`] or [`CdrError::Trailing`].
pub fn decode<T: for<'de> Deserialize<'de>>(bytes: &[u8], limit: usize) -> Result<T, CdrError> {
    if bytes.len() > limit {
        return Err(CdrError::TooLarge { len: bytes.len(), limit });
    }
    let mut reader = bytes;
    let limit = u64::try_from(limit).unwrap_or(u64::MAX);
    let msg = cdr::deserialize_from::<_, T, _>(&mut reader, cdr::Bounded(limit)).map_err(|e| CdrError::Malformed(e.to_string()))?;
    if reader.len() > 3 {
        return Err(CdrError::Trailing(reader.len()));
    }
    Ok(msg)
}

/// A ROS `string`: UTF-8, at most [`MAX_STRING_BYTES`] when decoded.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RosString(pub String);

impl From<&str> for RosString {
    fn from(s: &str) -> Self {
        RosString(s.to_string())
    }
}

impl Serialize for RosString {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        // The cdr crate writes the length with the NUL, the bytes, then the NUL.
        s.serialize_str(&self.0)
    }
}

impl<'de> Deserialize<'de> for RosString {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // A CDR string is laid out as a sequence of octets (u32 length counting the NUL,
        // then the bytes): read it as one, element by element, so that a length that lies
        // costs nothing before the bytes run out or the limit is hit.
        struct Bytes;
        impl<'de> Visitor<'de> for Bytes {
            type Value = RosString;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "a NUL-terminated UTF-8 string of at most {MAX_STRING_BYTES} bytes")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RosString, A::Error> {
                let mut bytes = Vec::new();
                while let Some(b) = seq.next_element::<u8>()? {
                    if bytes.len() > MAX_STRING_BYTES {
                        return Err(de::Error::custom(format!("string longer than {MAX_STRING_BYTES} bytes")));
                    }
                    bytes.push(b);
                }
                match bytes.pop() {
                    Some(0) => {}
                    Some(_) => return Err(de::Error::custom("string without its terminating NUL")),
                    // Length 0: not what ROS writes, but unambiguous.
                    None => {}
                }
                String::from_utf8(bytes).map(RosString).map_err(|_| de::Error::custom("string is not UTF-8"))
            }
        }
        d.deserialize_seq(Bytes)
    }
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, 0..1e9.
    pub nanosec: u32,
}

/// `builtin_interfaces/msg/Duration`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, 0..1e9.
    pub nanosec: u32,
}

impl Duration {
    /// A duration from seconds (negative, NaN or huge values clamp into range).
    pub fn from_secs_f64(s: f64) -> Self {
        let s = if s.is_finite() { s.clamp(0.0, f64::from(i32::MAX)) } else { 0.0 };
        let sec = s.floor();
        // In 0..1e9 after the clamp above; `as` saturates anyway.
        let nanosec = (((s - sec) * 1e9).round() as u32).min(999_999_999);
        Duration { sec: sec as i32, nanosec }
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Time of the data.
    pub stamp: Time,
    /// Coordinate frame.
    pub frame_id: RosString,
}

/// `geometry_msgs/msg/Point`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// z, metres.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

/// `nav_msgs/msg/MapMetaData`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MapMetaData {
    /// When the map was loaded.
    pub map_load_time: Time,
    /// Cell edge, metres.
    pub resolution: f32,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// Pose of cell (0, 0)'s corner in the map frame.
    pub origin: Pose,
}

/// `nav_msgs/msg/OccupancyGrid`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGrid {
    /// Stamp and frame.
    pub header: Header,
    /// Geometry.
    pub info: MapMetaData,
    /// Row-major, row 0 at the origin: 0..100 occupancy probability, -1 unknown.
    pub data: Vec<i8>,
}

/// `nav_msgs/msg/Path`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    /// Stamp and frame.
    pub header: Header,
    /// The poses, start first.
    pub poses: Vec<PoseStamped>,
}

/// `unique_identifier_msgs/msg/UUID`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Uuid {
    /// The 16 bytes.
    pub uuid: [u8; 16],
}

/// `action_msgs/msg/GoalInfo`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GoalInfo {
    /// The goal.
    pub goal_id: Uuid,
    /// When it was accepted.
    pub stamp: Time,
}

/// `action_msgs/msg/GoalStatus`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GoalStatus {
    /// Which goal.
    pub goal_info: GoalInfo,
    /// One of the `STATUS_*` constants.
    pub status: i8,
}

impl GoalStatus {
    /// Status not known.
    pub const STATUS_UNKNOWN: i8 = 0;
    /// Accepted, not started.
    pub const STATUS_ACCEPTED: i8 = 1;
    /// Being processed.
    pub const STATUS_EXECUTING: i8 = 2;
    /// Cancel requested.
    pub const STATUS_CANCELING: i8 = 3;
    /// Finished with success.
    pub const STATUS_SUCCEEDED: i8 = 4;
    /// Cancelled.
    pub const STATUS_CANCELED: i8 = 5;
    /// Finished without success.
    pub const STATUS_ABORTED: i8 = 6;
}

/// `action_msgs/msg/GoalStatusArray`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GoalStatusArray {
    /// One entry per goal known.
    pub status_list: Vec<GoalStatus>,
}

/// `action_msgs/srv/CancelGoal` request.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CancelGoalRequest {
    /// Which goals: a zero id with a zero stamp means all of them (see the .srv).
    pub goal_info: GoalInfo,
}

/// `action_msgs/srv/CancelGoal` response.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CancelGoalResponse {
    /// One of the `ERROR_*` constants.
    pub return_code: i8,
    /// The goals now cancelling.
    pub goals_canceling: Vec<GoalInfo>,
}

impl CancelGoalResponse {
    /// Cancelling.
    pub const ERROR_NONE: i8 = 0;
    /// Refused.
    pub const ERROR_REJECTED: i8 = 1;
    /// No such goal.
    pub const ERROR_UNKNOWN_GOAL_ID: i8 = 2;
    /// The goal has finished already.
    pub const ERROR_GOAL_TERMINATED: i8 = 3;
}

/// `nav2_msgs/action/ComputePathToPose` goal (Jazzy).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ComputePathToPoseGoal {
    /// Where to go.
    pub goal: PoseStamped,
    /// Where to start, when `use_start`.
    pub start: PoseStamped,
    /// Which planner; empty for the default.
    pub planner_id: RosString,
    /// Whether `start` is used (otherwise the robot's current pose).
    pub use_start: bool,
}

/// `nav2_msgs/action/ComputePathToPose` result (Jazzy).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ComputePathToPoseResult {
    /// The path; empty on failure.
    pub path: Path,
    /// Time spent planning.
    pub planning_time: Duration,
    /// One of [`nav2_error`]'s codes.
    pub error_code: u16,
    /// What went wrong, empty on success.
    pub error_msg: RosString,
}

/// Error codes of `nav2_msgs/action/ComputePathToPose` on Jazzy (the constants of the
/// result definition).
pub mod nav2_error {
    /// Success.
    pub const NONE: u16 = 0;
    /// Any other failure.
    pub const UNKNOWN: u16 = 200;
    /// `planner_id` names no planner.
    pub const INVALID_PLANNER: u16 = 201;
    /// A transform (here: the robot's pose) is not available.
    pub const TF_ERROR: u16 = 202;
    /// Start outside the map.
    pub const START_OUTSIDE_MAP: u16 = 203;
    /// Goal outside the map.
    pub const GOAL_OUTSIDE_MAP: u16 = 204;
    /// Start in an occupied cell.
    pub const START_OCCUPIED: u16 = 205;
    /// Goal in an occupied cell.
    pub const GOAL_OCCUPIED: u16 = 206;
    /// The planner ran out of time.
    pub const TIMEOUT: u16 = 207;
    /// No path exists.
    pub const NO_VALID_PATH: u16 = 208;
}

/// `nav2_msgs/action/ComputePathToPose` feedback: an empty definition, which rosidl fills
/// with one `uint8 structure_needs_at_least_one_member`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ComputePathToPoseFeedback {
    /// rosidl's placeholder member of an empty message.
    pub structure_needs_at_least_one_member: u8,
}

/// `ComputePathToPose_SendGoal` request.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SendGoalRequest {
    /// The client's id for the goal.
    pub goal_id: Uuid,
    /// The goal.
    pub goal: ComputePathToPoseGoal,
}

/// `ComputePathToPose_SendGoal` response.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SendGoalResponse {
    /// Whether the goal was accepted.
    pub accepted: bool,
    /// When.
    pub stamp: Time,
}

/// `ComputePathToPose_GetResult` request.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GetResultRequest {
    /// Which goal.
    pub goal_id: Uuid,
}

/// `ComputePathToPose_GetResult` response.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetResultResponse {
    /// A [`GoalStatus`] `STATUS_*` value: succeeded, aborted, canceled, or unknown.
    pub status: i8,
    /// The result.
    pub result: ComputePathToPoseResult,
}

/// `ComputePathToPose_FeedbackMessage`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FeedbackMessage {
    /// Which goal.
    pub goal_id: Uuid,
    /// The (empty) feedback.
    pub feedback: ComputePathToPoseFeedback,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_alignment_follow_cdr() {
        let h = Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: "map".into() };
        let bytes = encode(&h).unwrap();
        // header, sec, nanosec, length 4 (with the NUL), "map\0"
        assert_eq!(bytes, [0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 4, 0, 0, 0, b'm', b'a', b'p', 0]);
        assert_eq!(decode::<Header>(&bytes, 1024).unwrap(), h);
        // A Point after a 1-byte field is aligned to 8 from the end of the header.
        let p = PoseStamped { header: Header { stamp: Time::default(), frame_id: "m".into() }, ..Default::default() };
        let bytes = encode(&p).unwrap();
        // 4 header + 8 stamp + 4 len + 2 "m\0" = 18 -> padded to 4 + 16 = 20 before x.
        assert_eq!(bytes.len(), 4 + 16 + 7 * 8);
    }

    #[test]
    fn messages_round_trip() {
        let goal = SendGoalRequest {
            goal_id: Uuid { uuid: [7; 16] },
            goal: ComputePathToPoseGoal { planner_id: "astar".into(), use_start: true, ..Default::default() },
        };
        assert_eq!(decode::<SendGoalRequest>(&encode(&goal).unwrap(), 1 << 20).unwrap(), goal);
        let grid = OccupancyGrid { data: vec![0, 100, -1], ..Default::default() };
        assert_eq!(decode::<OccupancyGrid>(&encode(&grid).unwrap(), 1 << 20).unwrap(), grid);
        let fb = FeedbackMessage::default();
        assert_eq!(encode(&fb).unwrap().len(), 4 + 16 + 1);
    }

    #[test]
    fn bad_bytes_are_errors() {
        assert!(matches!(decode::<Header>(&[0; 100], 10), Err(CdrError::TooLarge { .. })));
        assert!(decode::<Header>(&[], 10).is_err());
        // A string claiming 4 GiB: an error, not an allocation.
        let mut lying = vec![0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0];
        lying.extend_from_slice(&u32::MAX.to_le_bytes());
        lying.extend_from_slice(b"abc");
        assert!(matches!(decode::<Header>(&lying, 1 << 20), Err(CdrError::Malformed(_))));
        // An over-long string.
        let long = Header { frame_id: RosString("x".repeat(MAX_STRING_BYTES + 1)), ..Default::default() };
        assert!(decode::<Header>(&encode(&long).unwrap(), 1 << 20).is_err());
        // Trailing junk.
        let mut bytes = encode(&Time::default()).unwrap();
        bytes.extend_from_slice(&[0; 8]);
        assert!(matches!(decode::<Time>(&bytes, 1024), Err(CdrError::Trailing(8))));
    }

    #[test]
    fn durations_from_seconds() {
        assert_eq!(Duration::from_secs_f64(1.25), Duration { sec: 1, nanosec: 250_000_000 });
        assert_eq!(Duration::from_secs_f64(-3.0), Duration::default());
        assert_eq!(Duration::from_secs_f64(f64::NAN), Duration::default());
    }
}
