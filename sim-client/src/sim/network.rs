//! The simulator's network side: the planner's liveliness, plan requests sent off the loop
//! (their replies come back on a channel as [`PlanReply`]s), and the JSON puts of states
//! and obstacles.
use super::robot::{Phase, SimRobot};
use super::{Sim, SimError};
use crate::net::{self, PlanFailure};
use nomopp_proto::keys;
use nomopp_proto::msg::{PlanRequestExt, PlanResponseExt};
use std::time::Instant;
use tokio::sync::mpsc;
use zenoh::bytes::Encoding;
use zenoh::sample::SampleKind;

pub(super) type PlanReply = (usize, u64, Result<PlanResponseExt, PlanFailure>);

impl Sim {
    pub(super) fn drain_alive(&mut self) -> bool {
        let mut changed = false;
        while let Ok(Some(s)) = self.alive_sub.try_recv() {
            changed |= self.alive.apply(s.key_expr().as_str(), s.kind() == SampleKind::Put);
        }
        changed
    }

    /// Waits until a planner's liveliness token is seen.
    ///
    /// # Errors
    /// [`SimError::NoPlanner`] after `opts.planner_patience`.
    pub async fn wait_for_planner(&mut self) -> Result<(), SimError> {
        let t0 = Instant::now();
        let deadline = tokio::time::Instant::now() + self.opts.planner_patience;
        while !self.alive.any() {
            let next = tokio::select! {
                r = tokio::time::timeout_at(deadline, self.alive_sub.recv_async()) => r,
                () = self.opts.interrupt.wait() => return Err(SimError::Interrupted),
            };
            match next {
                Ok(Ok(s)) => {
                    self.alive.apply(s.key_expr().as_str(), s.kind() == SampleKind::Put);
                }
                _ => {
                    return Err(SimError::NoPlanner {
                        key: keys::alive_planner_all(&self.opts.prefix),
                        waited: t0.elapsed(),
                    })
                }
            }
        }
        Ok(())
    }

    /// Asks for a new plan for robot `i` from where it is; `around`: go around what stands
    /// (the robot was stopped for too long, or refused a Replan it could not join).
    pub(super) fn spawn_request(&self, i: usize, r: &mut SimRobot, around: bool, tx: &mpsc::UnboundedSender<PlanReply>) {
        r.generation += 1;
        r.phase = Phase::Requesting;
        let (session, prefix, id) = (self.session.clone(), self.opts.prefix.clone(), r.spec.id.clone());
        let req = r.request(&self.scenario.map_id, &self.opts);
        let (gen, tx, patience) = (r.generation, tx.clone(), self.opts.planner_patience);
        tokio::spawn(async move {
            // A robot held too long goes around the robots and obstacles that stand now (one
            // stopped head-on by another in a one-lane aisle is sent another way, not back
            // into it). Forward first: backing up is slower and a car tracks a path less
            // closely backward; the reverse extension is the way out when forward finds
            // none. When neither finds a way around, the plan on the map alone (the tracker
            // then holds the robot until the way is clear).
            let asked = PlanRequestExt { avoid_standing: around, ..req.clone() };
            let mut later = Vec::new();
            if req.reverse.is_some() {
                later.push(asked.clone());
            }
            if around {
                later.push(PlanRequestExt { reverse: None, ..req });
            }
            let first = PlanRequestExt { reverse: None, ..asked };
            let mut res = net::request_plan(&session, &prefix, &id, &first, patience).await;
            for next in &later {
                if !matches!(&res, Err(f) if f.code == "no_path" || f.code == "timeout") {
                    break;
                }
                res = net::request_plan(&session, &prefix, &id, next, patience).await;
            }
            let _ = tx.send((i, gen, res));
        });
    }

    pub(super) async fn put_json(&self, key: &str, v: &impl serde::Serialize) {
        if let Ok(body) = serde_json::to_vec(v) {
            if let Err(e) = self.session.put(key, body).encoding(Encoding::APPLICATION_JSON).await {
                tracing::warn!(key, error = %e, "put failed");
            }
        }
    }
}
