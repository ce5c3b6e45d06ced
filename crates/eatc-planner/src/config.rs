//! Planner hyperparameters.

use serde::{Deserialize, Serialize};

/// Settings of [`crate::PathPlanner`]. The paper gives no planner
/// hyperparameters; these defaults are ours (docs/DECISIONS.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Hidden layer sizes of the policy and of the cost model. Default `[64, 64]`.
    pub hidden: Vec<usize>,
    /// Policy learning rate (Adam). Default 3e-4.
    pub lr: f32,
    /// Cost-model learning rate (Adam). Default 1e-3.
    pub cost_lr: f32,
    /// Initial log-std of the midpoint, in normalised goal units (the goal
    /// box mapped to [−1, 1]). Default −1.5.
    pub init_log_std: f32,
    /// Learn the log-std by the policy gradient (else it stays at
    /// `init_log_std`). Default false: with the few midpoints of one episode
    /// per update, a learned std drifts to its upper clamp.
    pub learn_log_std: bool,
    /// Lower clamp of the log-std. Default −4.
    pub min_log_std: f32,
    /// Upper clamp of the log-std. Default 0.
    pub max_log_std: f32,
    /// Decay of the per-layer running-mean baseline. Default 0.9.
    pub baseline_decay: f32,
    /// Policy gradient steps per `train` call. Default 1.
    pub policy_steps: usize,
    /// Cost-model gradient steps per `train` call. Default 2.
    pub cost_steps: usize,
    /// Cost-model minibatch size. Default 128.
    pub cost_batch: usize,
    /// Segments in D_p before the cost model is trained. Default 64.
    pub cost_min_data: usize,
    /// Gradient steps the cost model takes before its predictions replace
    /// the Euclidean prior. Default 100 (50 `train` calls at the default
    /// `cost_steps`): a regressor after its first couple of steps predicts
    /// about 0 steps for every segment, which made unexecuted segments look
    /// free to the planner's credit assignment.
    pub cost_warmup_steps: usize,
    /// Steps per unit of goal-space distance for the Euclidean prior; 0 means
    /// `1 / ε` (an agent covering ε per step). Default 0.
    pub prior_steps_per_unit: f32,
    /// Gradient-norm clip. Default 1.0.
    pub max_grad_norm: f32,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            hidden: vec![64, 64],
            lr: 3e-4,
            cost_lr: 1e-3,
            init_log_std: -1.5,
            learn_log_std: false,
            min_log_std: -4.0,
            max_log_std: 0.0,
            baseline_decay: 0.9,
            policy_steps: 1,
            cost_steps: 2,
            cost_batch: 128,
            cost_min_data: 64,
            cost_warmup_steps: 100,
            prior_steps_per_unit: 0.0,
            max_grad_norm: 1.0,
        }
    }
}
