//! How long the world keeps what stops arriving ([`Lifetimes`]), and forgetting what has
//! gone silent ([`World::expire`]).
use super::World;
use nomopp_planning::supervise::Trigger;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// How long the world keeps what stops arriving, and when a stream starts afresh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lifetimes {
    /// A robot state or obstacle update whose stamp is more than this many world seconds
    /// behind the one held starts a new session instead of being refused as stale.
    /// Default 1 s.
    pub session_rewind_s: f64,
    /// A robot that sent no state for this long (service time) is forgotten. Default 10 s.
    pub robot_timeout: Duration,
    /// An obstacle not updated for this long (service time) expires. Default 10 s.
    pub obstacle_ttl: Duration,
}

impl Default for Lifetimes {
    fn default() -> Self {
        Lifetimes { session_rewind_s: 1.0, robot_timeout: Duration::from_secs(10), obstacle_ttl: Duration::from_secs(10) }
    }
}

/// What [`World::expire`] removed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Expired {
    /// Robots forgotten.
    pub robots: Vec<String>,
    /// Obstacles expired, `(map_id, obstacle_id)`.
    pub obstacles: Vec<(String, String)>,
}

impl World {
    /// Forgets the robots silent for `robot_timeout` and expires the obstacles not updated
    /// for `obstacle_ttl`, as of `now`. Each goes the way a delete would.
    pub fn expire(&self, now: Instant) -> Expired {
        let (robot_timeout, obstacle_ttl) = (self.lifetimes.robot_timeout, self.lifetimes.obstacle_ttl);
        let mut s = self.lock();
        let robots: Vec<String> =
            s.robots.iter().filter(|(_, e)| now.saturating_duration_since(e.seen) >= robot_timeout).map(|(k, _)| k.clone()).collect();
        let obstacles: Vec<(String, String)> = s
            .obstacles
            .iter()
            .flat_map(|(m, per)| {
                per.iter().filter(|(_, e)| now.saturating_duration_since(e.seen) >= obstacle_ttl).map(move |(o, _)| (m.clone(), o.clone()))
            })
            .collect();
        let mut untracked = Vec::new();
        for r in &robots {
            s.robots.remove(r);
            s.asked.remove(r);
            if s.tracked.remove(r).is_some() {
                untracked.push(r.clone());
            }
        }
        for (m, o) in &obstacles {
            if let Some(per) = s.obstacles.get_mut(m) {
                per.remove(o);
                if per.is_empty() {
                    s.obstacles.remove(m);
                }
            }
        }
        drop(s);
        self.stats.robots_expired.fetch_add(robots.len() as u64, Ordering::Relaxed);
        self.stats.obstacles_expired.fetch_add(obstacles.len() as u64, Ordering::Relaxed);
        for r in untracked {
            self.changed(Trigger::Plan(r));
        }
        for (m, o) in &obstacles {
            self.changed(Trigger::Obstacle(m.clone(), o.clone()));
        }
        Expired { robots, obstacles }
    }
}
