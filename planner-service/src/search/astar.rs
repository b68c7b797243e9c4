//! 8-connected grid A*.
use super::{Budget, Planner, Problem, Solution};
use crate::collision::Env;
use crate::error::PlanError;

/// Grid A* parameters.
#[derive(Debug, Clone, Default)]
pub struct GridAstar {}

impl Planner for GridAstar {
    fn name(&self) -> &'static str {
        "astar"
    }
    fn plan(&self, _problem: &Problem, _env: &Env, _budget: &Budget) -> Result<Solution, PlanError> {
        Err(PlanError::Invalid("grid A* not written yet".into()))
    }
}
