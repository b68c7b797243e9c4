//! How each payload changes the fleet: maps, obstacles, robot states, Replans, schedules,
//! planner liveliness and status. Every update checks its key id and payload size first and
//! counts a refusal (by [`Reason`]) instead of storing anything it cannot accept.
use super::entries::{MapEntry, ObstacleEntry, PlannerEntry, RobotEntry};
use super::map::DecodedMap;
use super::plan::{thin, Plan, PlanSource};
use super::{robot_color, Fleet};
use crate::limits::Reason;
use nomopp_proto::keys;
use nomopp_proto::msg::{Obstacle, Replan, ReplanAction};
use nomopp_proto::schedule::Schedule;
use nomopp_proto::status::Status;
use nomopp_proto::validate::{self, Limits};
use std::sync::Arc;
use std::time::Instant;
#[cfg(doc)]
use super::decode_map;

impl Fleet {
    /// Stores a map decoded by [`decode_map`] as `map_id` (counted as a refusal when it would
    /// be one map too many).
    pub fn put_map(&mut self, map_id: &str, key: &str, map: DecodedMap) {
        if !self.id_ok(map_id, key) {
            return;
        }
        if !self.maps.contains_key(map_id) && self.maps.len() >= self.limits.max_maps {
            self.refusals.count(Reason::TooManyMaps, key, &format!("{} maps held", self.maps.len()));
            return;
        }
        self.map_versions += 1;
        self.accepted();
        let entry = MapEntry {
            version: self.map_versions,
            width: map.width,
            height: map.height,
            resolution: map.resolution,
            origin: map.origin,
            cells: Arc::new(map.cells),
        };
        self.maps.insert(map_id.to_string(), entry);
    }

    /// A delete on a map's key: the map and its obstacles go.
    pub fn delete_map(&mut self, map_id: &str) {
        self.maps.remove(map_id);
        self.obstacles.retain(|(m, _), _| m != map_id);
        self.accepted();
    }

    /// An obstacle payload on `{p}/obstacles/{map_id}/{obstacle_id}`.
    pub fn put_obstacle(&mut self, map_id: &str, obstacle_id: &str, key: &str, bytes: &[u8]) {
        if !self.id_ok(map_id, key) || !self.id_ok(obstacle_id, key) || !self.small(bytes, key) {
            return;
        }
        let o = match serde_json::from_slice::<Obstacle>(bytes).map_err(|e| e.to_string()).and_then(|o| {
            validate::check_obstacle(&o).map_err(|e| e.message)?;
            Ok(o)
        }) {
            Ok(o) => o,
            Err(e) => return self.refusals.count(Reason::Malformed, key, &e),
        };
        let k = (map_id.to_string(), obstacle_id.to_string());
        if !self.obstacles.contains_key(&k) && self.obstacles.len() >= self.limits.max_obstacles {
            return self.refusals.count(Reason::TooManyObstacles, key, &format!("{} obstacles held", self.obstacles.len()));
        }
        self.accepted();
        self.obstacles.insert(k, ObstacleEntry { obstacle: o, received: Instant::now() });
        self.want_map(map_id);
    }

    /// A delete on an obstacle's key.
    pub fn delete_obstacle(&mut self, map_id: &str, obstacle_id: &str) {
        self.obstacles.remove(&(map_id.to_string(), obstacle_id.to_string()));
        self.accepted();
    }

    fn robot_entry(&mut self, robot_id: &str, key: &str) -> Option<&mut RobotEntry> {
        if !self.robots.contains_key(robot_id) {
            if self.robots.len() >= self.limits.max_robots {
                self.refusals.count(Reason::TooManyRobots, key, &format!("{} robots held", self.robots.len()));
                return None;
            }
            let color = robot_color(self.robots_seen);
            self.robots_seen += 1;
            self.robots.insert(
                robot_id.to_string(),
                RobotEntry {
                    color,
                    state: None,
                    received: Instant::now(),
                    radius: nomopp_proto::msg::RobotParams::DEFAULT_RADIUS_M,
                    replans: 0,
                    waits: 0,
                    last_replan: None,
                    plan: None,
                    state_name: None,
                    status_remaining_m: None,
                    rev: 0,
                },
            );
        }
        self.robots.get_mut(robot_id)
    }

    fn next_rev(&mut self) -> u64 {
        self.revs += 1;
        self.revs
    }

    /// A RobotState payload on `{p}/robots/{robot_id}/state`.
    pub fn put_robot_state(&mut self, robot_id: &str, key: &str, bytes: &[u8]) {
        if !self.id_ok(robot_id, key) || !self.small(bytes, key) {
            return;
        }
        let proto_limits = Limits { max_payload_bytes: self.limits.max_payload_bytes, ..Limits::default() };
        let state = match validate::decode_robot_state(bytes, &proto_limits) {
            Ok(s) => s,
            Err(e) => return self.refusals.count(Reason::Malformed, key, &e.message),
        };
        let map_id = state.map_id.clone();
        if let Some(r) = self.robot_entry(robot_id, key) {
            r.state = Some(state);
            r.received = Instant::now();
            self.accepted();
            self.want_map(&map_id);
        }
    }

    /// A Replan payload on `{p}/robots/{robot_id}/replan`.
    pub fn put_replan(&mut self, robot_id: &str, key: &str, bytes: &[u8]) {
        if !self.id_ok(robot_id, key) || !self.small(bytes, key) {
            return;
        }
        let mut replan: Replan = match serde_json::from_slice(bytes) {
            Ok(r) => r,
            Err(e) => return self.refusals.count(Reason::Malformed, key, &e.to_string()),
        };
        let finite = |p: &nomopp_proto::msg::Pose| p.x.is_finite() && p.y.is_finite() && p.theta.is_finite();
        if !replan.path.iter().all(finite) || !replan.subpath.iter().all(finite) {
            return self.refusals.count(Reason::Malformed, key, "a non-finite pose");
        }
        let max = self.limits.max_path_points;
        let points = thin(replan.path.iter().map(|p| [p.x, p.y]), max);
        if replan.subpath.len() > max {
            let sub = thin(replan.subpath.iter().map(|p| [p.x, p.y]), max);
            replan.subpath = sub.into_iter().map(|[x, y]| nomopp_proto::msg::Pose::new(x, y, 0.0)).collect();
        }
        replan.path = Vec::new();
        replan.directions = None;
        let rev = self.next_rev();
        if let Some(r) = self.robot_entry(robot_id, key) {
            r.replans += 1;
            if replan.action == ReplanAction::Wait {
                r.waits += 1;
            }
            r.state_name = Some(
                match replan.action {
                    ReplanAction::Follow => "driving",
                    ReplanAction::Wait => "waiting",
                    ReplanAction::Stop => "stopped",
                }
                .to_string(),
            );
            if !points.is_empty() {
                r.plan = Some(Plan { source: PlanSource::Replan, plan_id: replan.plan_id.clone(), revision: replan.revision, points });
            }
            r.last_replan = Some(replan);
            r.rev = rev;
            self.accepted();
        }
    }

    /// A Schedule payload on `{p}/schedule/{map_id}`: radii, states, and the itinerary as the
    /// plan of every robot whose plan (id, revision) the view has not seen yet.
    pub fn put_schedule(&mut self, map_id: &str, key: &str, bytes: &[u8]) {
        if !self.id_ok(map_id, key) || !self.small(bytes, key) {
            return;
        }
        let schedule: Schedule = match serde_json::from_slice(bytes) {
            Ok(s) => s,
            Err(e) => return self.refusals.count(Reason::Malformed, key, &e.to_string()),
        };
        self.accepted();
        let max = self.limits.max_path_points;
        for s in schedule.robots {
            if !keys::valid_id(&s.robot_id) {
                self.refusals.count(Reason::BadKey, key, "robot id in a schedule");
                continue;
            }
            let fresh = self.robots.get(&s.robot_id).is_none_or(|r| {
                r.plan.as_ref().is_none_or(|p| p.plan_id != s.plan_id || p.revision != s.revision)
            });
            let rev = if fresh && !s.itinerary.is_empty() { Some(self.next_rev()) } else { None };
            let Some(r) = self.robot_entry(&s.robot_id, key) else { continue };
            if s.radius.is_finite() && s.radius > 0.0 {
                r.radius = s.radius;
            }
            r.state_name = Some(s.state.clone());
            if let Some(rev) = rev {
                let points = thin(s.itinerary.iter().filter(|k| k.x.is_finite() && k.y.is_finite()).map(|k| [k.x, k.y]).collect::<Vec<_>>().into_iter(), max);
                r.plan = Some(Plan { source: PlanSource::Schedule, plan_id: s.plan_id, revision: s.revision, points });
                r.rev = rev;
            }
        }
    }

    /// A planner's liveliness token appeared (`true`) or went (`false`).
    pub fn planner_alive(&mut self, instance: &str, key: &str, alive: bool) {
        if !self.id_ok(instance, key) {
            return;
        }
        if !self.planners.contains_key(instance) {
            if !alive {
                return;
            }
            if self.planners.len() >= self.limits.max_planners {
                return self.refusals.count(Reason::TooManyPlanners, key, "");
            }
            self.planners.insert(instance.to_string(), PlannerEntry { alive, status: None, status_at: None, seen: Instant::now() });
        }
        if let Some(p) = self.planners.get_mut(instance) {
            p.alive = alive;
            p.seen = Instant::now();
        }
        self.accepted();
    }

    /// A Status reply from `{p}/status/{instance}`.
    pub fn put_status(&mut self, key: &str, bytes: &[u8]) {
        if !self.small(bytes, key) {
            return;
        }
        let status: Status = match serde_json::from_slice(bytes) {
            Ok(s) => s,
            Err(e) => return self.refusals.count(Reason::Malformed, key, &e.to_string()),
        };
        if !self.id_ok(&status.instance, key) {
            return;
        }
        for rs in &status.robots {
            if let Some(r) = self.robots.get_mut(&rs.robot_id) {
                r.status_remaining_m = rs.remaining_m;
                r.state_name = Some(rs.state.clone());
            }
        }
        let instance = status.instance.clone();
        if !self.planners.contains_key(&instance) {
            if self.planners.len() >= self.limits.max_planners {
                return self.refusals.count(Reason::TooManyPlanners, key, "");
            }
            self.planners.insert(instance.clone(), PlannerEntry { alive: false, status: None, status_at: None, seen: Instant::now() });
        }
        if let Some(p) = self.planners.get_mut(&instance) {
            p.status = Some(status);
            p.status_at = Some(Instant::now());
            p.seen = Instant::now();
        }
        self.accepted();
    }
}
