//! The parameters of Hybrid-A* ([`HybridAstarParams`], with reverse driving in
//! [`ReverseParams`]): their documented defaults and the check run before each search.
use super::{ClearanceCost, Heuristic, SmoothParams};
use crate::error::PlanError;
#[cfg(doc)]
use super::{clearance, smooth, HybridAstar};
#[cfg(doc)]
use crate::search::Planner;

/// Reverse driving (off by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReverseParams {
    /// Whether the robot may drive backward. Default false.
    pub enabled: bool,
    /// Cost multiplier of a backward metre, at least 1. Default 2 (Nav2 Smac's
    /// `reverse_penalty`).
    pub penalty: f64,
    /// Extra cost of each change of direction, metres. Default 1.
    pub switch_penalty_m: f64,
}

impl Default for ReverseParams {
    fn default() -> Self {
        let wire = nomopp_proto::msg::ReverseMotion::default();
        ReverseParams { enabled: false, penalty: wire.penalty(), switch_penalty_m: wire.switch_penalty_m() }
    }
}

impl From<&nomopp_proto::msg::ReverseMotion> for ReverseParams {
    fn from(r: &nomopp_proto::msg::ReverseMotion) -> Self {
        ReverseParams { enabled: r.enabled, penalty: r.penalty(), switch_penalty_m: r.switch_penalty_m() }
    }
}

/// Hybrid-A* parameters. The defaults are the ones the benchmark was measured with.
#[derive(Debug, Clone, PartialEq)]
pub struct HybridAstarParams {
    /// Heading bins over a full turn. Default 72 (5 degrees).
    pub heading_bins: u32,
    /// Requested primitive arc length, metres; raised to at least `sqrt(2) * resolution`
    /// (paper eq. 4) and then to a whole even number of heading bins at max turn (Nav2 Smac's
    /// rule). `None` asks for the shortest such arc (0.175 m for 0.1 m cells and a 1 m
    /// turning radius). Default `Some(0.5)`: 0.524 m (6 bins at max turn) for those numbers;
    /// on the generated 50 x 40 m worlds it needs about 8 times fewer expansions than the
    /// shortest arc for paths of the same length.
    pub primitive_length_m: Option<f64>,
    /// Largest distance between a chord piece and its arc, metres. Default 0.002.
    pub max_chord_error_m: f64,
    /// Extra cost share of a turning primitive (`length * (1 + p)`). Default 0.05: among
    /// equally long routes, prefer straight driving.
    pub non_straight_penalty: f64,
    /// The paper's switching-orientation cost SO: extra `length * p * |delta curvature| /
    /// kappa_max` when the steering differs from the parent's. Default 0.1.
    pub steering_change_penalty: f64,
    /// Analytic (Dubins) shot to the goal at most every this many expansions. Default 8.
    pub analytic_interval: u32,
    /// Below `analytic_interval * this` metres of estimated cost to go the shot is tried more
    /// often, every `max(1, h / this)` expansions (Nav2's idea). Default 2.0 m.
    pub analytic_near_goal_m: f64,
    /// Expansions after which the search gives up with `NoPath` (bounds memory: about 100
    /// bytes per node). Default 1,000,000.
    pub max_expansions: u64,
    /// Heuristic. Default [`Heuristic::DubinsAndObstacle`].
    pub heuristic: Heuristic,
    /// Weighted A*: `f = g + w * h`. Both heuristics are lower bounds, so a path costs at
    /// most `w` times the optimum over the motion table; `1.0` is plain (optimal) A*, which on
    /// a 50 x 40 m map explores far too many states (the 2-D bound ignores heading, the
    /// Dubins one ignores walls). Default 1.5: on the generated worlds the paths come out
    /// within 1% of those found with 1.3, with half the expansions.
    pub heuristic_weight: f64,
    /// Coarsening factor of the 2-D obstacle search (computed per query, and used by both
    /// heuristics to detect unreachable goals and prune states that cannot reach the goal).
    /// Default 2.
    pub obstacle_grid_factor: usize,
    /// Poll the budget every this many expansions. Default 256.
    pub budget_check_interval: u64,
    /// Reverse driving. Default off.
    pub reverse: ReverseParams,
    /// The smoother run on the found path by [`Planner::plan_with`] ([`smooth`]); `None`
    /// returns the lattice path as searched. Default `None` in these parameters, which local
    /// replanning's window repairs use (they want the lattice path within a 3 ms budget);
    /// the planner for a request or a wire name ([`crate::search::planner_for_request`],
    /// [`crate::search::planner_for`], [`HybridAstar::smoothed`]) smooths unless the
    /// request says `"smooth": false`.
    pub smooth: Option<SmoothParams>,
    /// Extra cost near obstacles ([`clearance`]). Default none.
    pub clearance: Option<ClearanceCost>,
}

impl Default for HybridAstarParams {
    fn default() -> Self {
        HybridAstarParams {
            heading_bins: 72,
            primitive_length_m: Some(0.5),
            max_chord_error_m: 0.002,
            non_straight_penalty: 0.05,
            steering_change_penalty: 0.1,
            analytic_interval: 8,
            analytic_near_goal_m: 2.0,
            max_expansions: 1_000_000,
            heuristic: Heuristic::DubinsAndObstacle,
            heuristic_weight: 1.5,
            obstacle_grid_factor: 2,
            budget_check_interval: 256,
            reverse: ReverseParams::default(),
            smooth: None,
            clearance: None,
        }
    }
}

impl HybridAstarParams {
    /// Checks the parameters (the query is checked by the search).
    pub(super) fn validate(&self) -> Result<(), PlanError> {
        let p = self;
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !ok(p.non_straight_penalty) || !ok(p.steering_change_penalty) {
            return Err(PlanError::Invalid("penalties must be finite and not negative".into()));
        }
        if !(p.heuristic_weight.is_finite() && p.heuristic_weight >= 1.0) {
            return Err(PlanError::Invalid(format!("heuristic weight {} must be at least 1", p.heuristic_weight)));
        }
        if !(p.analytic_near_goal_m.is_finite() && p.analytic_near_goal_m > 0.0) {
            return Err(PlanError::Invalid("analytic_near_goal_m must be positive".into()));
        }
        if p.analytic_interval == 0 || p.budget_check_interval == 0 || p.obstacle_grid_factor == 0 {
            return Err(PlanError::Invalid("intervals and the grid factor must be at least 1".into()));
        }
        if p.clearance.is_some_and(|c| !c.is_valid()) {
            return Err(PlanError::Invalid("the clearance weight must be finite and not negative, its band positive".into()));
        }
        if p.smooth.is_some_and(|sm| !(sm.refine_min_step_m.is_finite() && sm.refine_min_step_m >= 1e-3)) {
            return Err(PlanError::Invalid("the smoother's smallest anchor step must be at least 1 mm".into()));
        }
        let rev = &p.reverse;
        if !(rev.penalty.is_finite() && rev.penalty >= 1.0) || !ok(rev.switch_penalty_m) {
            return Err(PlanError::Invalid("the reverse penalty must be at least 1 and the switch penalty not negative".into()));
        }
        Ok(())
    }
}
