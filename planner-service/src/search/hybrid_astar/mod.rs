//! Hybrid-A*, the paper's global planner.
use super::{Budget, Planner, Problem, Solution};
use crate::collision::Env;
use crate::error::PlanError;

/// Hybrid-A* parameters.
#[derive(Debug, Clone, Default)]
pub struct HybridAstar {}

impl Planner for HybridAstar {
    fn name(&self) -> &'static str {
        "hybrid_astar"
    }
    fn plan(&self, _problem: &Problem, _env: &Env, _budget: &Budget) -> Result<Solution, PlanError> {
        Err(PlanError::Invalid("Hybrid-A* not written yet".into()))
    }
}
