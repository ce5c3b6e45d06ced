//! The arm's restorable episode state, the step diagnostics, the lifetime
//! counters and the data a suite task loads.

use crate::diffik::QpInfo;
use eatc_core::TaskRef;

/// Everything that determines the future of an episode (see [`Restore`](eatc_core::Restore)).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmState {
    /// The loaded task.
    pub task: Option<TaskRef>,
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint positions at the start of the task (the suite's, or the ones set
    /// by [`EnvParams::set_task_params`](eatc_core::EnvParams::set_task_params)).
    pub start_q: Vec<f64>,
    /// Joint velocities of the last step.
    pub qdot: Vec<f64>,
    /// Obstacle parameters θ (flat, `PARAMS_PER_OBSTACLE` per obstacle).
    pub theta: Vec<f64>,
    /// Goal end-effector position.
    pub goal: [f64; 3],
    /// A collision-free joint solution of the goal.
    pub goal_q: Vec<f64>,
    /// End-effector position at the start of the task.
    pub start_ee: [f64; 3],
    /// Current end-effector position.
    pub ee: [f64; 3],
    /// Steps taken in this episode.
    pub steps: usize,
    /// 0 while running, 1 once the goal is reached.
    pub phase: usize,
    /// The episode ended (success or collision).
    pub done: bool,
    /// The last step ended in a collision.
    pub last_step_collided: bool,
    /// The interior sub-goal the agent pursues
    /// ([`GoalEnv::pursue`](eatc_core::GoalEnv::pursue)): the goal-distance
    /// shaping measures progress toward it; `None` (after a reset) toward
    /// the goal.
    pub pursued: Option<[f64; 3]>,
}

/// What a suite task loads: obstacles θ, the start configuration, the goal
/// and a collision-free joint solution of the goal.
#[derive(Debug, Clone)]
pub(crate) struct TaskData {
    pub(crate) theta: Vec<f64>,
    pub(crate) start_q: Vec<f64>,
    pub(crate) goal: [f64; 3],
    pub(crate) goal_q: Vec<f64>,
}

/// Non-trait diagnostics of the last step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmStepInfo {
    /// The step ended in a collision (the episode terminated).
    pub collided: bool,
    /// The differential-IK QP of this step (Cartesian mode only).
    pub qp: Option<QpInfo>,
}

/// Counters over the environment's lifetime (not part of the restorable state).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ArmCounters {
    /// Episodes ended by a collision.
    pub collisions: u64,
    /// Episodes ended by reaching the goal.
    pub successes: u64,
    /// Generator / parameter proposals reverted as infeasible.
    pub infeasible_proposals: u64,
    /// Generator proposals reverted because a cube would have covered a
    /// pending sub-goal.
    pub protected_proposals: u64,
    /// Proposals accepted.
    pub accepted_proposals: u64,
}
