//! The registry of tracked plans, one per robot, that local replanning watches, and the
//! tickets that keep it on each robot's newest request.
use super::{Refused, TrackedPlan, World};
use std::sync::Arc;
use nomopp_planning::supervise::Trigger;

/// A plan request's number, given when it arrived ([`World::number_request`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct TrackTicket(u64);

impl World {
    /// Numbers a plan request as it arrives (in the order the queryable hands requests
    /// over, before anything is spawned or decoded).
    pub fn number_request(&self) -> TrackTicket {
        TrackTicket(self.last_request.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1)
    }

    /// Notes that the request numbered `ticket` ([`World::number_request`]) asks `robot_id`
    /// for a tracked plan. Its answer is tracked only if no newer request of the robot asked
    /// for one too ([`World::track_answer`]): plans finish out of order (a slow search, a
    /// client that gave up waiting and asked again), and the robot follows the answer to its
    /// last question. Requests may be noted out of order (each is served on a task of its
    /// own); the newest number is kept. Tracked, an abandoned answer replaced the plan the
    /// robot drove: the service watched a path nobody followed, and the robot drove unwatched
    /// and unseen by the others for the rest of its trip (`fleet-large`, a request left in
    /// flight by the previous run).
    pub fn ask_to_track(&self, robot_id: &str, ticket: TrackTicket) {
        let mut s = self.lock();
        // Bounded like the robots: entries of robots neither held nor tracked go first.
        if !s.asked.contains_key(robot_id) && s.asked.len() >= self.limits.max_robots {
            let st = &mut *s;
            st.asked.retain(|r, _| st.robots.contains_key(r) || st.tracked.contains_key(r));
        }
        if s.asked.contains_key(robot_id) || s.asked.len() < self.limits.max_robots {
            let newest = s.asked.entry(robot_id.to_string()).or_insert(ticket.0);
            *newest = (*newest).max(ticket.0);
        }
    }

    /// Registers the answer to the request numbered `ticket` ([`World::ask_to_track`]); it
    /// replaces the robot's previous plan.
    ///
    /// # Errors
    /// [`Refused::Superseded`] when the robot asked for a tracked plan again after this
    /// request; as [`World::track`].
    pub fn track_answer(&self, plan: TrackedPlan, ticket: TrackTicket) -> Result<(), Refused> {
        let s = self.lock();
        if s.asked.get(&plan.robot_id).is_some_and(|newest| *newest > ticket.0) {
            return Err(Refused::Superseded);
        }
        self.insert_tracked(s, plan)
    }

    /// Registers a tracked plan; it replaces the robot's previous one.
    ///
    /// # Errors
    /// [`Refused::Full`] for a new robot beyond [`Limits::max_robots`] tracked plans.
    pub fn track(&self, plan: TrackedPlan) -> Result<(), Refused> {
        let s = self.lock();
        self.insert_tracked(s, plan)
    }

    /// [`World::track`] under the lock already taken.
    fn insert_tracked(&self, mut s: std::sync::MutexGuard<'_, super::State>, plan: TrackedPlan) -> Result<(), Refused> {
        if !s.tracked.contains_key(&plan.robot_id) && s.tracked.len() >= self.limits.max_robots {
            return Err(Refused::Full(format!("{} tracked plans", self.limits.max_robots)));
        }
        let robot_id = plan.robot_id.clone();
        s.tracked.insert(robot_id.clone(), Arc::new(plan));
        drop(s);
        self.changed(Trigger::Plan(robot_id));
        Ok(())
    }

    /// The tracked plan of a robot.
    pub fn tracked_plan(&self, robot_id: &str) -> Option<Arc<TrackedPlan>> {
        self.lock().tracked.get(robot_id).cloned()
    }

    /// Every tracked plan, sorted by robot id.
    pub fn tracked_plans(&self) -> Vec<Arc<TrackedPlan>> {
        self.lock().tracked.values().cloned().collect()
    }

    /// Ids of the robots with a tracked plan on `map_id`, sorted.
    pub fn tracked_robots_on(&self, map_id: &str) -> Vec<String> {
        self.lock().tracked.values().filter(|p| p.map_id == map_id).map(|p| p.robot_id.clone()).collect()
    }

    /// Stops tracking a robot's plan.
    pub fn untrack(&self, robot_id: &str) -> Option<Arc<TrackedPlan>> {
        let p = self.lock().tracked.remove(robot_id);
        if p.is_some() {
            self.changed(Trigger::Plan(robot_id.to_string()));
        }
        p
    }
}
