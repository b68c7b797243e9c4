//! Applying a Replan to the follower ([`Follower::apply`]): the plan and revision checks,
//! the new path (a whole `path`, or a `subpath` spliced in with [`splice`]) with its driving
//! directions, and the mode it sets (follow, wait, stop).
use super::path::stretches;
use super::{Applied, Follower, Mode};
use nomopp_planning::predict::cumulative_arc;
use nomopp_proto::msg::{Direction, Pose, Replan, ReplanAction};

impl Follower {
    /// Replaces the path (a follow) and its directions, re-projecting the robot on it: on the
    /// stretch of the direction it is driving nearest to it.
    fn set_path(&mut self, mut path: Vec<Pose>, directions: &[Direction], pose: &Pose) {
        if path.is_empty() {
            path.push(*pose);
        }
        let backward = self.backward();
        self.cum = cumulative_arc(&path);
        self.path = path;
        self.stretches = stretches(&self.cum, directions);
        self.progress_m = self.nearest_s(pose, 0.0, f64::INFINITY);
        let here = self.progress_m;
        self.stretch = self
            .stretches
            .iter()
            .position(|&(a, b, back)| here >= a - 1e-9 && here <= b + 1e-9 && back == backward)
            .or_else(|| self.stretches.iter().position(|&(a, b, _)| here >= a - 1e-9 && here <= b + 1e-9))
            .unwrap_or(0);
    }

    /// Applies a Replan for this plan (others and old revisions are ignored).
    ///
    /// `follow` takes the Replan's whole `path` when it has one, else splices `subpath` over
    /// `path[from_index..=rejoin_index]` of the current revision; `wait` holds for `wait_s`
    /// (1 s when absent) from `now`; `stop` holds until a later Replan.
    pub fn apply(&mut self, r: &Replan, pose: &Pose, now: f64) -> Applied {
        if r.plan_id != self.plan_id || r.revision <= self.revision || self.mode == Mode::Done {
            return Applied::Ignored;
        }
        let new_path = if !r.path.is_empty() {
            Some(r.path.clone())
        } else if !r.subpath.is_empty() {
            splice(&self.path, r.from_index as usize, r.rejoin_index as usize, &r.subpath)
        } else {
            None
        };
        if r.action == ReplanAction::Follow && new_path.is_none() {
            return Applied::Ignored;
        }
        self.revision = r.revision;
        if let Some(p) = new_path {
            let dirs = r.directions.as_deref().filter(|d| d.len() == p.len()).unwrap_or(&[]);
            self.set_path(p, dirs, pose);
        }
        match r.action {
            ReplanAction::Follow => {
                self.mode = Mode::Driving;
                Applied::Followed
            }
            ReplanAction::Wait => {
                let w = r.wait_s.filter(|w| w.is_finite() && *w >= 0.0).unwrap_or(1.0);
                self.mode = Mode::Waiting { until: now + w };
                Applied::Waiting
            }
            ReplanAction::Stop => {
                self.mode = Mode::Stopped { since: now };
                Applied::Stopped
            }
        }
    }
}

/// `old[..from] + sub + old[rejoin+1..]`, or `None` when the indices do not fit.
pub fn splice(old: &[Pose], from: usize, rejoin: usize, sub: &[Pose]) -> Option<Vec<Pose>> {
    if from > rejoin || rejoin >= old.len() {
        return None;
    }
    let mut out = Vec::with_capacity(old.len() + sub.len());
    out.extend_from_slice(&old[..from]);
    out.extend_from_slice(sub);
    out.extend_from_slice(&old[rejoin + 1..]);
    Some(out)
}
