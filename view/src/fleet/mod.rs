//! What the view knows of the fleet: maps (with their cells reduced to free / occupied /
//! unknown), robots (latest state, colour, plan, last Replan, counts), obstacles, planners
//! (liveliness and latest status) and refusals. Pure state, no zenoh: [`crate::ingest`]
//! feeds it raw payloads, [`crate::web`] reads it as the `/api/state` snapshot and as the
//! frames of the live stream.
//!
//! # Layout
//! - this module: the [`Fleet`] itself, its read access and its bookkeeping (update count,
//!   maps to fetch, pruning).
//! - `entries`: what is kept per map, robot, obstacle and planner, and for how long
//!   ([`Lifetimes`]).
//! - `map`: decoding a Map payload into cell classes ([`decode_map`], [`cell`]).
//! - `plan`: a robot's plan as the view keeps it ([`Plan`]), thinned, and the length left.
//! - `color`: each robot's colour ([`robot_color`]).
//! - `update`: how each payload (state, Replan, schedule, obstacle, status, liveliness)
//!   changes the fleet.
//! - `json`: the `/api/state` snapshot and the live stream's frames ([`Cursor`]).
use crate::limits::{Reason, Refusals, ViewLimits};
use nomopp_proto::keys;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

mod color;
mod entries;
mod json;
mod map;
mod plan;
mod update;

pub use color::robot_color;
pub use entries::{Lifetimes, MapEntry, ObstacleEntry, PlannerEntry, RobotEntry};
pub use json::Cursor;
pub use map::{cell, decode_map, DecodedMap};
pub use plan::{length_left, Plan, PlanSource};

/// The whole state. Callers keep it behind a mutex and hold the lock only to apply one
/// decoded update or to serialise one snapshot.
#[derive(Debug)]
pub struct Fleet {
    prefix: String,
    limits: ViewLimits,
    lifetimes: Lifetimes,
    started: Instant,
    maps: BTreeMap<String, MapEntry>,
    robots: BTreeMap<String, RobotEntry>,
    obstacles: BTreeMap<(String, String), ObstacleEntry>,
    planners: BTreeMap<String, PlannerEntry>,
    refusals: Refusals,
    map_versions: u64,
    robots_seen: usize,
    revs: u64,
    updates: u64,
    changes: tokio::sync::watch::Sender<u64>,
    /// Maps named by a robot state or an obstacle but not held, with when they were last asked for.
    wanted: BTreeMap<String, Option<Instant>>,
}

impl Fleet {
    /// An empty fleet under `prefix`.
    pub fn new(prefix: &str, limits: ViewLimits, lifetimes: Lifetimes) -> Fleet {
        Fleet {
            prefix: prefix.to_string(),
            limits,
            lifetimes,
            started: Instant::now(),
            maps: BTreeMap::new(),
            robots: BTreeMap::new(),
            obstacles: BTreeMap::new(),
            planners: BTreeMap::new(),
            refusals: Refusals::default(),
            map_versions: 0,
            robots_seen: 0,
            revs: 0,
            updates: 0,
            changes: tokio::sync::watch::Sender::new(0),
            wanted: BTreeMap::new(),
        }
    }

    /// The key prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The limits.
    pub fn limits(&self) -> &ViewLimits {
        &self.limits
    }

    /// Refusals so far.
    pub fn refusals(&self) -> &Refusals {
        &self.refusals
    }

    /// Counts a refusal made outside the fleet (a busy decoder, an unreadable key).
    pub fn refuse(&mut self, reason: Reason, key: &str, detail: &str) {
        self.refusals.count(reason, key, detail);
    }

    /// Updates accepted so far (of any kind).
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// A receiver that sees [`Fleet::updates`] each time an update is accepted.
    pub fn subscribe(&self) -> tokio::sync::watch::Receiver<u64> {
        self.changes.subscribe()
    }

    fn want_map(&mut self, map_id: &str) {
        if !self.maps.contains_key(map_id) && !self.wanted.contains_key(map_id) && self.wanted.len() < self.limits.max_maps {
            self.wanted.insert(map_id.to_string(), None);
        }
    }

    /// Maps named by robot states or obstacles that the view does not hold and has not asked
    /// for within `every`: the caller gets them from their publishers (late joiners).
    pub fn maps_to_fetch(&mut self, every: Duration) -> Vec<String> {
        let now = Instant::now();
        let maps = &self.maps;
        self.wanted.retain(|id, _| !maps.contains_key(id));
        let mut out = Vec::new();
        for (id, asked) in self.wanted.iter_mut() {
            if asked.is_none_or(|t| now.duration_since(t) >= every) {
                *asked = Some(now);
                out.push(id.clone());
            }
        }
        out
    }

    fn accepted(&mut self) {
        self.updates += 1;
        self.changes.send_replace(self.updates);
    }

    /// The maps, by id.
    pub fn maps(&self) -> &BTreeMap<String, MapEntry> {
        &self.maps
    }

    /// The robots, by id.
    pub fn robots(&self) -> &BTreeMap<String, RobotEntry> {
        &self.robots
    }

    /// The obstacles, by (map id, obstacle id).
    pub fn obstacles(&self) -> &BTreeMap<(String, String), ObstacleEntry> {
        &self.obstacles
    }

    /// The planners, by instance.
    pub fn planners(&self) -> &BTreeMap<String, PlannerEntry> {
        &self.planners
    }

    /// Seconds since the fleet was made.
    pub fn uptime_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    fn id_ok(&mut self, id: &str, key: &str) -> bool {
        if keys::valid_id(id) {
            true
        } else {
            self.refusals.count(Reason::BadKey, key, "not a valid id");
            false
        }
    }

    fn small(&mut self, bytes: &[u8], key: &str) -> bool {
        if bytes.len() > self.limits.max_payload_bytes {
            self.refusals.count(Reason::PayloadTooLarge, key, &format!("{} bytes", bytes.len()));
            false
        } else {
            true
        }
    }

    /// Drops robots, obstacles and planners silent beyond their [`Lifetimes`].
    pub fn prune(&mut self) {
        let now = Instant::now();
        let l = self.lifetimes;
        self.robots.retain(|_, r| now.duration_since(r.received) < l.robot_timeout);
        self.obstacles.retain(|_, o| now.duration_since(o.received) < l.obstacle_ttl);
        self.planners.retain(|_, p| p.alive || now.duration_since(p.seen) < l.planner_timeout);
    }
}

#[cfg(test)]
mod tests;
