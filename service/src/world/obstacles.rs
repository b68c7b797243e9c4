//! Obstacles per map: updates in stamp order (a jump back starts afresh), the limits on how
//! many are held, deletes and the lookups.
use super::{Refused, World};
use nomopp_planning::supervise::Trigger;
use nomopp_proto::msg::Obstacle;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// An obstacle held.
#[derive(Debug, Clone, Copy)]
pub(super) struct ObstacleEntry {
    obstacle: Obstacle,
    pub(super) seen: Instant,
}

impl World {
    /// Stores an obstacle update that arrived now; see [`World::put_obstacle_at`].
    ///
    /// # Errors
    /// As [`World::put_obstacle_at`].
    pub fn put_obstacle(&self, map_id: &str, obstacle_id: &str, o: Obstacle) -> Result<(), Refused> {
        self.put_obstacle_at(map_id, obstacle_id, o, Instant::now())
    }

    /// Stores an obstacle update that arrived at `now`. An older `stamp` never overwrites a
    /// newer one, unless it is more than `session_rewind_s` behind (a new run reusing the
    /// id: it replaces the old one).
    ///
    /// Obstacles on maps the world holds are limited per map only; obstacles on maps it does
    /// not hold (yet) are kept for at most `max_maps` such map ids, so junk on made-up map
    /// ids can never take the place of obstacles on a real map (and it expires).
    ///
    /// # Errors
    /// [`Refused::Stale`], or [`Refused::Full`] when the obstacle is new and its map holds
    /// [`Limits::max_obstacles_per_map`], or its map is not held and obstacles are kept for
    /// `max_maps` unknown maps already.
    pub fn put_obstacle_at(&self, map_id: &str, obstacle_id: &str, o: Obstacle, now: Instant) -> Result<(), Refused> {
        let mut s = self.lock();
        if !s.obstacles.contains_key(map_id) && !s.maps.contains_key(map_id) {
            let unknown = s.obstacles.keys().filter(|m| !s.maps.contains_key(*m)).count();
            if unknown >= self.limits.max_maps {
                return Err(Refused::Full(format!("obstacles held for {} maps this service does not hold", self.limits.max_maps)));
            }
        }
        let held = s.obstacles.get(map_id).and_then(|m| m.get(obstacle_id));
        let count = s.obstacles.get(map_id).map_or(0, |m| m.len());
        match held {
            Some(h) if o.stamp < h.obstacle.stamp && h.obstacle.stamp - o.stamp <= self.lifetimes.session_rewind_s => {
                return Err(Refused::Stale { got: o.stamp, held: h.obstacle.stamp })
            }
            None if count >= self.limits.max_obstacles_per_map => {
                return Err(Refused::Full(format!("{} obstacles on map {map_id}", self.limits.max_obstacles_per_map)))
            }
            _ => {}
        }
        s.obstacles.entry(map_id.to_string()).or_default().insert(obstacle_id.to_string(), ObstacleEntry { obstacle: o, seen: now });
        drop(s);
        self.changed(Trigger::Obstacle(map_id.to_string(), obstacle_id.to_string()));
        Ok(())
    }

    /// Removes an obstacle (a delete on its key).
    pub fn remove_obstacle(&self, map_id: &str, obstacle_id: &str) -> bool {
        let removed = self.take_obstacle(map_id, obstacle_id);
        if removed {
            self.stats.obstacles_deleted.fetch_add(1, Ordering::Relaxed);
            self.changed(Trigger::Obstacle(map_id.to_string(), obstacle_id.to_string()));
        }
        removed
    }

    fn take_obstacle(&self, map_id: &str, obstacle_id: &str) -> bool {
        let mut s = self.lock();
        let Some(per_map) = s.obstacles.get_mut(map_id) else { return false };
        let removed = per_map.remove(obstacle_id).is_some();
        if per_map.is_empty() {
            s.obstacles.remove(map_id);
        }
        removed
    }

    /// The obstacles on a map, `(obstacle_id, obstacle)`, sorted by id.
    pub fn obstacles(&self, map_id: &str) -> Vec<(String, Obstacle)> {
        let s = self.lock();
        let mut v: Vec<(String, Obstacle)> =
            s.obstacles.get(map_id).map(|m| m.iter().map(|(k, e)| (k.clone(), e.obstacle)).collect()).unwrap_or_default();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }

    /// One obstacle of a map.
    pub fn obstacle(&self, map_id: &str, obstacle_id: &str) -> Option<Obstacle> {
        self.lock().obstacles.get(map_id).and_then(|m| m.get(obstacle_id)).map(|e| e.obstacle)
    }

    /// How many obstacles are held, on all maps.
    pub fn obstacle_count(&self) -> usize {
        self.lock().obstacles.values().map(|m| m.len()).sum()
    }
}
