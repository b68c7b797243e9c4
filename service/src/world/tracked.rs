//! The registry of tracked plans, one per robot, that local replanning watches.
use super::{Refused, TrackedPlan, World};
use nomopp_planning::supervise::Trigger;



impl World {
    /// Registers a tracked plan; it replaces the robot's previous one.
    ///
    /// # Errors
    /// [`Refused::Full`] for a new robot beyond [`Limits::max_robots`] tracked plans.
    pub fn track(&self, plan: TrackedPlan) -> Result<(), Refused> {
        let mut s = self.lock();
        if !s.tracked.contains_key(&plan.robot_id) && s.tracked.len() >= self.limits.max_robots {
            return Err(Refused::Full(format!("{} tracked plans", self.limits.max_robots)));
        }
        let robot_id = plan.robot_id.clone();
        s.tracked.insert(robot_id.clone(), plan);
        drop(s);
        self.changed(Trigger::Plan(robot_id));
        Ok(())
    }

    /// The tracked plan of a robot.
    pub fn tracked_plan(&self, robot_id: &str) -> Option<TrackedPlan> {
        self.lock().tracked.get(robot_id).cloned()
    }

    /// Every tracked plan, sorted by robot id.
    pub fn tracked_plans(&self) -> Vec<TrackedPlan> {
        let s = self.lock();
        let mut v: Vec<TrackedPlan> = s.tracked.values().cloned().collect();
        v.sort_by(|a, b| a.robot_id.cmp(&b.robot_id));
        v
    }

    /// Ids of the robots with a tracked plan on `map_id`, sorted.
    pub fn tracked_robots_on(&self, map_id: &str) -> Vec<String> {
        let s = self.lock();
        let mut v: Vec<String> = s.tracked.values().filter(|p| p.map_id == map_id).map(|p| p.robot_id.clone()).collect();
        v.sort();
        v
    }

    /// Stops tracking a robot's plan.
    pub fn untrack(&self, robot_id: &str) -> Option<TrackedPlan> {
        let p = self.lock().tracked.remove(robot_id);
        if p.is_some() {
            self.changed(Trigger::Plan(robot_id.to_string()));
        }
        p
    }
}
