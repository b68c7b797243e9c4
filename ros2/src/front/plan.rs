//! One goal planned: checked (planner, start, frames), sent as a plan query on
//! `{p}/plan/{robot_id}`, its answer turned into the action's result, and a path published
//! on `/plan`.
use super::{lock, now_time, put_attachment, Shared};
use crate::cdr::{self, nav2_error, GoalStatus};
use crate::convert;
use nomopp_proto::error::{Error as ProtoError, ErrorCode};
use nomopp_proto::keys;
use nomopp_proto::msg::{PlanResponse, PlannerKind};
use zenoh::bytes::Encoding;

fn aborted(code: u16, msg: impl Into<String>) -> (i8, cdr::ComputePathToPoseResult) {
    let msg = msg.into();
    tracing::info!(error_code = code, "ComputePathToPose goal aborted: {msg}");
    (GoalStatus::STATUS_ABORTED, cdr::ComputePathToPoseResult { error_code: code, error_msg: cdr::RosString(msg), ..Default::default() })
}

/// Plans one goal: checks it, issues the plan query, and turns the answer into a result.
pub(super) async fn plan_goal(shared: &Shared, goal: &cdr::ComputePathToPoseGoal) -> (i8, cdr::ComputePathToPoseResult) {
    let s = &shared.settings;
    let planner = if goal.planner_id.0.is_empty() {
        PlannerKind::default()
    } else {
        match goal.planner_id.0.parse::<PlannerKind>() {
            Ok(p) => p,
            Err(e) => return aborted(nav2_error::INVALID_PLANNER, e),
        }
    };
    if !goal.use_start {
        return aborted(
            nav2_error::TF_ERROR,
            "use_start is false, but the planner has no tf and no robot pose: send the start with use_start true",
        );
    }
    let installed = lock(&shared.map).clone();
    let frame = installed.as_ref().map_or("map", |m| m.frame_id.as_str()).to_string();
    for (what, p) in [("goal", &goal.goal), ("start", &goal.start)] {
        let f = &p.header.frame_id.0;
        if !f.is_empty() && f.trim_start_matches('/') != frame.trim_start_matches('/') {
            return aborted(nav2_error::TF_ERROR, format!("{what} is in frame {f:?}, the map in {frame:?}; there is no tf to transform it"));
        }
    }
    let (start, end) = match (convert::pose_from_pose_stamped(&goal.start), convert::pose_from_pose_stamped(&goal.goal)) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) => return aborted(nav2_error::UNKNOWN, format!("start: {e}")),
        (_, Err(e)) => return aborted(nav2_error::UNKNOWN, format!("goal: {e}")),
    };
    let request = serde_json::json!({
        "map_id": s.map_id,
        "start": start,
        "goal": end,
        "planner": planner,
        "track": false,
    });
    let body = match serde_json::to_vec(&request) {
        Ok(b) => b,
        Err(e) => return aborted(nav2_error::UNKNOWN, e.to_string()),
    };
    let replies = match shared
        .session
        .get(keys::plan(&s.prefix, &s.robot_id))
        .payload(body)
        .encoding(Encoding::APPLICATION_JSON)
        .timeout(s.plan_timeout)
        .await
    {
        Ok(r) => r,
        Err(e) => return aborted(nav2_error::UNKNOWN, format!("plan query failed: {e}")),
    };
    let Ok(reply) = replies.recv_async().await else {
        return aborted(nav2_error::UNKNOWN, "no planner answered");
    };
    match reply.result() {
        Ok(sample) => match serde_json::from_slice::<PlanResponse>(&sample.payload().to_bytes()) {
            Ok(plan) => {
                let path = convert::path_to_ros(&plan.path, &frame, now_time());
                publish_plan(shared, &path).await;
                (
                    GoalStatus::STATUS_SUCCEEDED,
                    cdr::ComputePathToPoseResult {
                        path,
                        planning_time: cdr::Duration::from_secs_f64(plan.planning_time_s),
                        error_code: nav2_error::NONE,
                        error_msg: cdr::RosString::default(),
                    },
                )
            }
            Err(e) => aborted(nav2_error::UNKNOWN, format!("unreadable plan response: {e}")),
        },
        Err(err) => match serde_json::from_slice::<ProtoError>(&err.payload().to_bytes()) {
            Ok(e) => {
                let start_outside = installed.as_ref().is_some_and(|m| convert::outside(&m.map, start.x, start.y));
                let code = convert::nav2_error_code(e.code, start_outside && e.code == ErrorCode::OutOfBounds);
                aborted(code, format!("{}: {}", e.code, e.message))
            }
            Err(e) => aborted(nav2_error::UNKNOWN, format!("unreadable plan error: {e}")),
        },
    }
}

async fn publish_plan(shared: &Shared, path: &cdr::Path) {
    let Ok(bytes) = cdr::encode(path) else { return };
    let att = put_attachment(shared, &shared.plan_seq, shared.plan_gid);
    if let Err(e) = shared.plan_pub.put(bytes).encoding(Encoding::ZENOH_BYTES).attachment(att).await {
        tracing::warn!(error = %e, "publishing /plan failed");
    }
}
