//! The simulator as a zenoh client of the planner: plan queries with retry and backoff, and
//! the planner's liveliness.
//!
//! In zenoh 1.10 a get that matches no queryable ends at once with no reply, so "no reply"
//! means "no planner yet": [`request_plan`] retries with exponential backoff (50 ms doubling
//! to 1 s) until its patience runs out. An `overloaded` answer is retried the same way; any
//! other Error reply is final and returned as data, never a panic.
use nomopp_proto::msg::{PlanRequestExt, PlanResponseExt};
use nomopp_proto::{keys, ErrorCode};
use serde::Serialize;
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::Session;

/// Why a robot got no plan.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[error("{code}: {message}")]
pub struct PlanFailure {
    /// A contract error code (`no_path`, `timeout`, ...), or `no_planner` when nothing
    /// answered within the patience, or `bad_reply` for an undecodable reply.
    pub code: String,
    /// The planner's message, or ours.
    pub message: String,
}

impl PlanFailure {
    fn new(code: &str, message: impl Into<String>) -> Self {
        PlanFailure { code: code.to_string(), message: message.into() }
    }
}

/// How long one get may wait for its reply (plans are capped at 5 s by the service).
pub const GET_TIMEOUT: Duration = Duration::from_secs(15);

/// One get on `{prefix}/plan/{robot_id}`; `Ok(None)` when nothing answered.
async fn get_once(session: &Session, key: &str, body: &[u8]) -> Result<Option<PlanResponseExt>, PlanFailure> {
    let replies = session
        .get(key)
        .payload(body.to_vec())
        .encoding(Encoding::APPLICATION_JSON)
        .timeout(GET_TIMEOUT)
        .await
        .map_err(|e| PlanFailure::new("internal", format!("get {key}: {e}")))?;
    let Ok(reply) = replies.recv_async().await else {
        return Ok(None);
    };
    match reply.result() {
        Ok(sample) => serde_json::from_slice::<PlanResponseExt>(&sample.payload().to_bytes())
            .map(Some)
            .map_err(|e| PlanFailure::new("bad_reply", format!("PlanResponse: {e}"))),
        Err(err) => match serde_json::from_slice::<nomopp_proto::Error>(&err.payload().to_bytes()) {
            Ok(e) => Err(PlanFailure::new(e.code.as_str(), e.message)),
            Err(_) => Err(PlanFailure::new("bad_reply", String::from_utf8_lossy(&err.payload().to_bytes()).into_owned())),
        },
    }
}

/// Asks for a plan, retrying "no reply" and `overloaded` with backoff for up to `patience`.
///
/// # Errors
/// The planner's Error (code and message), `no_planner` when nothing answered in time.
pub async fn request_plan(
    session: &Session,
    prefix: &str,
    robot_id: &str,
    req: &PlanRequestExt,
    patience: Duration,
) -> Result<PlanResponseExt, PlanFailure> {
    let key = keys::plan(prefix, robot_id);
    let body = serde_json::to_vec(req).map_err(|e| PlanFailure::new("internal", e.to_string()))?;
    let deadline = Instant::now() + patience;
    let mut backoff = Duration::from_millis(50);
    loop {
        let last = match get_once(session, &key, &body).await {
            Ok(Some(plan)) => return Ok(plan),
            Ok(None) => PlanFailure::new("no_planner", format!("no planner answered on {key} within {patience:?}")),
            Err(e) if e.code == ErrorCode::Overloaded.as_str() => e,
            Err(e) => return Err(e),
        };
        if Instant::now() + backoff > deadline {
            return Err(last);
        }
        tokio::time::sleep(backoff).await;
        backoff = (backoff * 2).min(Duration::from_secs(1));
    }
}

/// Which planner instances are alive, from the liveliness tokens `{p}/alive/planner/*`.
#[derive(Debug, Default, Clone)]
pub struct Alive {
    instances: std::collections::BTreeSet<String>,
}

impl Alive {
    /// Applies one liveliness sample; returns whether "any planner alive" changed.
    pub fn apply(&mut self, key: &str, put: bool) -> bool {
        let before = self.any();
        if put {
            self.instances.insert(key.to_string());
        } else {
            self.instances.remove(key);
        }
        before != self.any()
    }
    /// Whether any planner is alive.
    pub fn any(&self) -> bool {
        !self.instances.is_empty()
    }
}
