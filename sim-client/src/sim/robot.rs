//! A simulated robot ([`SimRobot`]): its car, its plan follower and phase, what it records
//! for the report and the pictures, the plan requests it sends from where it stands, and
//! the adoption of its first plan.
use super::run_trace::{Event, RobotTrace};
use super::SimOptions;
use crate::report::RobotOutcome;
use crate::scenario::RobotSpec;
use crate::truth::{clearance, Contact};
use crate::vehicle::{Car, CarParams, Follower};
use nomopp_planning::grid::OccupancyGrid;
use nomopp_proto::msg::{ClearancePreference, PlanRequest, PlanRequestExt, PlanResponseExt, PlannerKind, Pose, ReverseMotion};
use std::collections::HashSet;

/// What a robot is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Phase {
    /// Wants a plan at or after this simulated time (when a planner is alive).
    NeedPlan { at: f64 },
    /// A plan request is in flight.
    Requesting,
    /// Following (or waiting/stopped on) a plan.
    Following,
    /// At its goal.
    Done,
    /// Gave up.
    Failed,
}

pub(super) struct SimRobot {
    pub(super) spec: RobotSpec,
    pub(super) params: CarParams,
    pub(super) car: Car,
    pub(super) goal: Pose,
    pub(super) follower: Option<Follower>,
    pub(super) phase: Phase,
    /// Generation of the latest request; replies of older ones are dropped.
    pub(super) generation: u64,
    pub(super) failures: u32,
    pub(super) outcome: RobotOutcome,
    pub(super) trace: RobotTrace,
    pub(super) contacts: HashSet<Contact>,
    pub(super) lost_planner: bool,
}

impl SimRobot {
    pub(super) fn new(spec: &RobotSpec, start: Pose) -> Self {
        let rp = &spec.robot;
        let params = CarParams::new(rp.radius_m(), rp.min_turning_radius_m(), rp.speed_mps());
        let goal: Pose = spec.goal.into();
        SimRobot {
            spec: spec.clone(),
            params,
            car: Car::at(start),

            goal,
            follower: None,
            phase: Phase::NeedPlan { at: 0.0 },
            generation: 0,
            failures: 0,
            outcome: RobotOutcome {
                id: spec.id.clone(),
                direct_distance: (goal.x - start.x).hypot(goal.y - start.y),
                min_wall_clearance_m: f64::INFINITY,
                global_path_min_clearance_m: f64::INFINITY,
                ..Default::default()
            },
            trace: RobotTrace {
                id: spec.id.clone(),
                radius: params.radius_m,
                start: Some(start),
                goal: Some(goal),
                ..Default::default()
            },
            contacts: HashSet::new(),
            lost_planner: false,
        }
    }

    /// The plan request from where the robot is. A re-plan (after a stop, or the planner's
    /// return) may drive backward: a car that braked to a stop facing a rack can only leave
    /// backing out, and the simulated car can
    /// ([`Sim::spawn_request`](super::Sim::spawn_request) asks forward-only first and
    /// backward only when that finds no way).
    pub(super) fn request(&self, map_id: &str, opts: &SimOptions) -> PlanRequestExt {
        let replan = self.follower.is_some() || !self.trace.global_path.is_empty();
        let reverse = replan.then_some(ReverseMotion { enabled: true, penalty: None, switch_penalty_m: None });
        // The service's default clearance preference: paths keep off walls where there is
        // room, so the car's tracking error near a rack is not a contact.
        let base = self.request_v1(map_id, opts);
        let clearance = (base.planner == PlannerKind::HybridAstar).then_some(ClearancePreference { weight: None, band_m: None });
        PlanRequestExt { reverse, clearance, ..PlanRequestExt::v1(base) }
    }

    fn request_v1(&self, map_id: &str, opts: &SimOptions) -> PlanRequest {
        let mut robot = self.spec.robot;
        robot.radius = Some(self.params.radius_m + opts.plan_margin_m.max(0.0));
        PlanRequest {
            map_id: map_id.to_string(),
            start: self.car.pose,
            goal: self.goal,
            planner: self.spec.planner,
            robot,
            time_limit_s: Some(opts.plan_time_limit_s),
            track: true,
            allow_unknown: false,
            seed: None,
        }
    }

    pub(super) fn event(&mut self, t: f64, kind: &'static str) {
        let wall_s = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
        let e = Event { x: self.car.pose.x, y: self.car.pose.y, t, kind, wall_s };
        self.trace.events.push(e);
        if self.outcome.events.len() < 200 {
            self.outcome.events.push(e);
        }
    }

    pub(super) fn active(&self) -> bool {
        !matches!(self.phase, Phase::Done | Phase::Failed)
    }
}

pub(super) fn adopt_first(r: &mut SimRobot, plan: PlanResponseExt, grid: &OccupancyGrid) {
    let dirs = plan.directions.unwrap_or_default();
    let plan = plan.base;
    r.outcome.global_path_length = path_length(&plan.path);
    r.outcome.global_path_min_clearance_m = plan
        .path
        .iter()
        .map(|p| clearance(grid, p.x, p.y, r.params.radius_m + 1.0) - r.params.radius_m)
        .fold(f64::INFINITY, f64::min);
    r.outcome.global_planning_time_s = plan.planning_time_s;
    r.trace.global_path = plan.path.clone();
    r.follower = Some(Follower::with_directions(plan.plan_id, plan.path, &dirs, &r.car.pose));
    r.phase = Phase::Following;
}

/// Length of a polyline of poses, metres.
pub fn path_length(path: &[Pose]) -> f64 {
    path.windows(2).map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y)).sum()
}
