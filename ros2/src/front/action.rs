//! The action server of `compute_path_to_pose`: the `send_goal`, `get_result` and
//! `cancel_goal` queries (size and attachment checked first), the goal table, and the
//! `status` topic.
use super::plan::plan_goal;
use super::stats::{refuse, FrontStats};
use super::{lock, now_time, put_attachment, Naming, Shared};
use crate::cdr::{self, GoalStatus};
use crate::naming::{self, Attachment};
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use zenoh::bytes::Encoding;
use zenoh::query::Query;

/// One goal's state.
struct GoalEntry {
    info: cdr::GoalInfo,
    status: i8,
    /// `Some((status, result))` once it has ended.
    outcome: watch::Sender<Option<(i8, cdr::ComputePathToPoseResult)>>,
}

#[derive(Default)]
pub(super) struct Goals {
    order: VecDeque<cdr::Uuid>,
    by_id: HashMap<cdr::Uuid, GoalEntry>,
}

impl Goals {
    fn status_array(&self) -> cdr::GoalStatusArray {
        cdr::GoalStatusArray {
            status_list: self.order.iter().filter_map(|id| self.by_id.get(id)).map(|g| GoalStatus { goal_info: g.info, status: g.status }).collect(),
        }
    }

    /// Forgets the oldest finished goals until at most `keep` remain.
    fn trim(&mut self, keep: usize) {
        while self.order.len() > keep {
            let Some(pos) = self.order.iter().position(|id| self.by_id.get(id).is_some_and(|g| g.outcome.borrow().is_some())) else {
                break;
            };
            if let Some(id) = self.order.remove(pos) {
                self.by_id.remove(&id);
            }
        }
    }
}

/// Checks size and attachment, then hands the query to its service.
pub(super) async fn handle_query(shared: &Arc<Shared>, what: &'static str, query: Query) {
    // rmw_zenoh's clients send an attachment that the reply must echo; the bridge sends its
    // DDS request id instead and restores it on the reply itself, so none is needed.
    let att = match shared.settings.naming {
        Naming::RmwZenoh => match query.attachment().and_then(|a| Attachment::from_zbytes(a).ok()) {
            Some(att) => Some(att),
            None => {
                refuse(&shared.stats.refused_attachment, what, &"a query without an rmw_zenoh attachment");
                let _ = query.reply_err("missing or malformed rmw_zenoh attachment").await;
                return;
            }
        },
        Naming::Bridge => None,
    };
    let payload = query.payload().map(|p| p.to_bytes().to_vec()).unwrap_or_default();
    if payload.len() > shared.settings.max_request_bytes {
        refuse(&shared.stats.refused_oversized, what, &format!("a request of {} bytes, limit {}", payload.len(), shared.settings.max_request_bytes));
        let _ = query.reply_err("request too large").await;
        return;
    }
    let limit = shared.settings.max_request_bytes;
    let payload = match shared.settings.naming {
        Naming::Bridge => bridge_request(&shared.stats, what, &payload, query.attachment(), limit),
        Naming::RmwZenoh => payload,
    };
    let refused = |e: cdr::CdrError| {
        refuse(&shared.stats.refused_malformed, what, &e);
        e.to_string()
    };
    match what {
        "send_goal" => match cdr::decode::<cdr::SendGoalRequest>(&payload, limit) {
            Ok(req) => send_goal(shared, query, att, req).await,
            Err(e) => {
                let _ = query.reply_err(refused(e)).await;
            }
        },
        "get_result" => match cdr::decode::<cdr::GetResultRequest>(&payload, limit) {
            Ok(req) => get_result(shared, query, att, req),
            Err(e) => {
                let _ = query.reply_err(refused(e)).await;
            }
        },
        _ => match cdr::decode::<cdr::CancelGoalRequest>(&payload, limit) {
            Ok(req) => cancel_goal(shared, query, att, req).await,
            Err(e) => {
                let _ = query.reply_err(refused(e)).await;
            }
        },
    }
}

/// zenoh-plugin-ros2dds's request-header attachment: `rqh`, the 16 bytes it cut from the
/// DDS request after the CDR header, and an endianness byte.
const BRIDGE_REQUEST_HEADER_KEY: &[u8] = b"rqh";

/// The request as the DDS client wrote it, from what zenoh-bridge-ros2dds forwards.
///
/// The bridge takes bytes 4..20 of every DDS request for rmw_cyclonedds's in-payload
/// request header and forwards the rest, with those 16 bytes in its attachment. An
/// rmw_cyclonedds client has that header, so the payload is the request. An
/// rmw_fastrtps client has none (FastDDS carries the request id out of band), so the
/// bridge has cut the first 16 bytes of the request itself (the goal id here). The
/// payload is used as it is when it decodes as `what`'s request; else, when the bridge's
/// attachment is there, the 16 bytes are put back, and that is used if it decodes.
fn bridge_request(stats: &FrontStats, what: &str, payload: &[u8], attachment: Option<&zenoh::bytes::ZBytes>, limit: usize) -> Vec<u8> {
    let decodes = |bytes: &[u8]| match what {
        "send_goal" => cdr::decode::<cdr::SendGoalRequest>(bytes, limit).is_ok(),
        "get_result" => cdr::decode::<cdr::GetResultRequest>(bytes, limit).is_ok(),
        _ => cdr::decode::<cdr::CancelGoalRequest>(bytes, limit).is_ok(),
    };
    if decodes(payload) || payload.len() < 4 {
        return payload.to_vec();
    }
    let Some(att) = attachment.map(|a| a.to_bytes()) else { return payload.to_vec() };
    let key = BRIDGE_REQUEST_HEADER_KEY.len();
    if att.len() != key + 17 || &att[..key] != BRIDGE_REQUEST_HEADER_KEY {
        return payload.to_vec();
    }
    let mut restored = Vec::with_capacity(payload.len() + 16);
    restored.extend_from_slice(&payload[..4]);
    restored.extend_from_slice(&att[key..key + 16]);
    restored.extend_from_slice(&payload[4..]);
    if !decodes(&restored) {
        return payload.to_vec();
    }
    let n = stats.bridge_requests_restored.fetch_add(1, Ordering::Relaxed);
    if n < 3 {
        tracing::info!(kind = what, "a bridged request without rmw_cyclonedds's request header (an rmw_fastrtps client?): its first 16 bytes restored from the bridge's attachment");
    }
    restored
}

/// Replies to a service call with `msg`, echoing the client's sequence number and GID
/// (rmw_zenoh), or with the bare payload (bridge: `att` is `None`).
async fn reply<T: serde::Serialize>(query: &Query, att: Option<Attachment>, msg: &T) {
    let bytes = match cdr::encode(msg) {
        Ok(b) => b,
        Err(e) => {
            tracing::warn!(error = %e, "cannot encode a reply");
            return;
        }
    };
    let att = att.map(|a| Attachment { source_timestamp_ns: naming::now_ns(), ..a }.to_zbytes());
    if let Err(e) = query.reply(query.key_expr().clone(), bytes).encoding(Encoding::ZENOH_BYTES).attachment(att).await {
        tracing::warn!(error = %e, "ROS 2 reply failed");
    }
}

async fn send_goal(shared: &Arc<Shared>, query: Query, att: Option<Attachment>, req: cdr::SendGoalRequest) {
    let stamp = now_time();
    let refused = cdr::SendGoalResponse { accepted: false, stamp };
    if lock(&shared.goals).by_id.contains_key(&req.goal_id) {
        refuse(&shared.stats.refused_busy, "send_goal", &"a goal id already in use");
        return reply(&query, att, &refused).await;
    }
    let Ok(permit) = shared.in_flight.clone().try_acquire_owned() else {
        refuse(&shared.stats.refused_busy, "send_goal", &format!("a goal beyond {} in flight", shared.settings.max_goals_in_flight));
        return reply(&query, att, &refused).await;
    };
    let info = cdr::GoalInfo { goal_id: req.goal_id, stamp };
    {
        let mut goals = lock(&shared.goals);
        goals.order.push_back(req.goal_id);
        goals.by_id.insert(req.goal_id, GoalEntry { info, status: GoalStatus::STATUS_EXECUTING, outcome: watch::channel(None).0 });
        goals.trim(shared.settings.max_goals_kept);
    }
    shared.stats.goals_accepted.fetch_add(1, Ordering::Relaxed);
    reply(&query, att, &cdr::SendGoalResponse { accepted: true, stamp }).await;
    drop(query);
    publish_status(shared).await;
    let shared = shared.clone();
    tokio::spawn(async move {
        let (status, result) = plan_goal(&shared, &req.goal).await;
        drop(permit);
        let counter = if status == GoalStatus::STATUS_SUCCEEDED { &shared.stats.goals_succeeded } else { &shared.stats.goals_aborted };
        counter.fetch_add(1, Ordering::Relaxed);
        if let Some(g) = lock(&shared.goals).by_id.get_mut(&req.goal_id) {
            g.status = status;
            g.outcome.send_replace(Some((status, result)));
        }
        publish_status(&shared).await;
    });
}

fn get_result(shared: &Arc<Shared>, query: Query, att: Option<Attachment>, req: cdr::GetResultRequest) {
    let outcome = lock(&shared.goals).by_id.get(&req.goal_id).map(|g| g.outcome.subscribe());
    let Some(mut outcome) = outcome else {
        // As rcl_action: an unknown goal gets STATUS_UNKNOWN and an empty result.
        tokio::spawn(async move {
            reply(&query, att, &cdr::GetResultResponse { status: GoalStatus::STATUS_UNKNOWN, ..Default::default() }).await;
        });
        return;
    };
    let Ok(permit) = shared.waiters.clone().try_acquire_owned() else {
        refuse(&shared.stats.refused_busy, "get_result", &"too many result requests waiting");
        tokio::spawn(async move {
            let _ = query.reply_err("too many result requests waiting").await;
        });
        return;
    };
    let timeout = shared.settings.plan_timeout + Duration::from_secs(5);
    tokio::spawn(async move {
        let _permit = permit;
        // The watch's guard must be gone before the reply is awaited (it is not Send).
        let ended = match tokio::time::timeout(timeout, outcome.wait_for(|o| o.is_some())).await {
            Ok(Ok(o)) => o.clone(),
            _ => None,
        };
        let response = match ended {
            Some((status, result)) => cdr::GetResultResponse { status, result },
            None => cdr::GetResultResponse { status: GoalStatus::STATUS_UNKNOWN, ..Default::default() },
        };
        reply(&query, att, &response).await;
    });
}

async fn cancel_goal(shared: &Arc<Shared>, query: Query, att: Option<Attachment>, req: cdr::CancelGoalRequest) {
    // Plans run for milliseconds and the protocol has no cancel: a running goal is not
    // cancelled (REJECTED), a finished one is TERMINATED.
    let code = match lock(&shared.goals).by_id.get(&req.goal_info.goal_id) {
        Some(g) if g.outcome.borrow().is_some() => cdr::CancelGoalResponse::ERROR_GOAL_TERMINATED,
        Some(_) => cdr::CancelGoalResponse::ERROR_REJECTED,
        None if req.goal_info.goal_id == cdr::Uuid::default() => cdr::CancelGoalResponse::ERROR_REJECTED,
        None => cdr::CancelGoalResponse::ERROR_UNKNOWN_GOAL_ID,
    };
    reply(&query, att, &cdr::CancelGoalResponse { return_code: code, goals_canceling: Vec::new() }).await;
}

pub(super) async fn publish_status(shared: &Shared) {
    let array = lock(&shared.goals).status_array();
    let Ok(bytes) = cdr::encode(&array) else { return };
    let att = put_attachment(shared, &shared.status_seq, shared.status_gid);
    if let Err(e) = shared.status_pub.put(bytes).attachment(att).await {
        tracing::warn!(error = %e, "publishing the action status failed");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use zenoh::bytes::ZBytes;

    fn send_goal_bytes() -> Vec<u8> {
        let req = cdr::SendGoalRequest {
            goal_id: cdr::Uuid { uuid: [7; 16] },
            goal: cdr::ComputePathToPoseGoal { planner_id: "astar".into(), use_start: true, ..Default::default() },
        };
        cdr::encode(&req).unwrap()
    }

    fn rqh(header: &[u8]) -> ZBytes {
        let mut a = b"rqh".to_vec();
        a.extend_from_slice(header);
        a.push(1);
        ZBytes::from(a)
    }

    #[test]
    fn bridged_requests_with_a_cyclonedds_header_pass_unchanged() {
        let stats = FrontStats::default();
        let full = send_goal_bytes();
        // What the bridge forwards for an rmw_cyclonedds client: the request, its own header in the attachment.
        let out = bridge_request(&stats, "send_goal", &full, Some(&rqh(&[9; 16])), 1 << 16);
        assert_eq!(out, full);
        assert_eq!(stats.bridge_requests_restored.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn bridged_requests_cut_by_16_bytes_are_restored() {
        let stats = FrontStats::default();
        let full = send_goal_bytes();
        // An rmw_fastrtps client: the bridge cut bytes 4..20 (the goal id) into its attachment.
        let cut: Vec<u8> = full[..4].iter().chain(&full[20..]).copied().collect();
        let out = bridge_request(&stats, "send_goal", &cut, Some(&rqh(&full[4..20])), 1 << 16);
        assert_eq!(out, full);
        assert_eq!(stats.bridge_requests_restored.load(Ordering::Relaxed), 1);
        // get_result: only the goal id, all of it cut.
        let get = cdr::encode(&cdr::GetResultRequest { goal_id: cdr::Uuid { uuid: [3; 16] } }).unwrap();
        assert_eq!(bridge_request(&stats, "get_result", &get[..4], Some(&rqh(&get[4..20])), 1 << 16), get);
        // Without the bridge's attachment, or with garbage, nothing is invented.
        assert_eq!(bridge_request(&stats, "send_goal", &cut, None, 1 << 16), cut);
        assert_eq!(bridge_request(&stats, "send_goal", &cut, Some(&ZBytes::from(vec![1, 2, 3])), 1 << 16), cut);
        assert_eq!(bridge_request(&stats, "send_goal", &[0, 1], Some(&rqh(&[0; 16])), 1 << 16), vec![0, 1]);
    }
}
