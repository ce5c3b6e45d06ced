//! The planner's construction errors.

/// Constructing a planner failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlannerError {
    /// The goal space must be a box with finite bounds.
    #[error("planner: the goal space must be a box with finite bounds, got {0}")]
    GoalSpace(String),
    /// A config value is out of range.
    #[error("planner config: {0}")]
    Config(String),
}
