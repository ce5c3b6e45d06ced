//! [`PusherConfig`]: every tunable of the pusher benchmark, with its default and
//! (where the paper gives one) the paper's value.

use crate::PusherError;
use serde::{Deserialize, Serialize};

/// Configuration of a [`PusherEnv`](crate::PusherEnv) and its seeded task suite.
///
/// Serialisable (TOML/JSON through serde); unknown fields are rejected, missing
/// fields take their defaults. [`PusherConfig::validate`] checks the ranges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PusherConfig {
    /// Seed of the task suite (layouts and tasks of all splits). Default 0.
    pub seed: u64,
    /// Number of box obstacles n per environment. Default 6 (docs/DESIGN.md §4.2). 0 gives
    /// obstacle-free environments.
    pub n_obstacles: usize,
    /// Training environments. Default 50 (paper App. A.1).
    pub train_envs: usize,
    /// Which environment of the suite's training stream the training split
    /// starts at: training environment e is environment `first_train_env + e`
    /// of the default suite (its layout and its tasks). With `train_envs = 1`
    /// it picks the one fixed training environment of the paper's ablation
    /// setting. The test split does not depend on it. Default 0.
    pub first_train_env: usize,
    /// Tasks per training environment. Default 80 (paper App. A.1).
    pub tasks_per_train_env: usize,
    /// Held-out test environments. Default 30 (paper App. A.1).
    pub test_envs: usize,
    /// Tasks per held-out environment. Default 1 (paper App. A.1).
    pub tasks_per_test_env: usize,
    /// New tasks per training environment (the "training environments, new
    /// tasks" column of paper Table 2). Default 1.
    pub heldout_tasks_per_train_env: usize,
    /// Episode horizon in environment steps. Default 800 (the scripted
    /// controller needs about 250–400 steps; the paper: "≥ 250 steps").
    pub horizon: usize,
    /// τ_max, step budget of one sub-task. Default 200 (= horizon / 4, i.e. a
    /// depth-2 tree's four sub-tasks fill the horizon).
    pub subtask_budget: usize,
    /// Goal tolerance ε for sub-goals and phase targets. Default 0.05 (paper A.1).
    pub goal_tolerance: f32,
    /// Physics timestep in seconds. Default 0.025.
    pub physics_dt: f32,
    /// Physics steps per environment step. Default 2, so an environment step is
    /// 0.05 s of simulated time, as Gymnasium's Pusher-v5.
    pub action_repeat: usize,
    /// Rapier solver iterations (TGS substeps) per physics step. Default 4.
    pub solver_iterations: usize,
    /// Base speed at action ±1 in m/s (holonomic base). Default 0.05 m/s
    /// (2.5 mm per step): the scripted controller then needs ≈ 250 steps per
    /// task, the paper's "≥ 250 steps".
    pub base_max_speed: f32,
    /// Joint speed at action ±1 in rad/s. Default 1.5.
    pub joint_max_speed: f32,
    /// Scale of the exploration reward term (docs/DESIGN.md §3): 0.3 for EAT-C, ALP-GMM and
    /// POET, 8.0 for HRL, VDS and Ecological RL (paper App. B). Default 0.3.
    /// The term is `exploration_scale · (d_{t−1} − d_t) / 0.05` with d the
    /// shaping distance of the current phase (`crate::push::phase_distance`:
    /// end effector → pre-push point behind the object, then object → goal
    /// plus that).
    pub exploration_scale: f32,
    /// β of paper Eq. 5: every Δθ component is clipped to `±β · max(|min|, |max|)`
    /// of its Table 3 range before it is applied. Default 0.2 (so the Table 3
    /// mutation step, not β, is the binding limit).
    pub eg_beta: f32,
    /// What the Eq. 5 bound of `eg_beta` limits. `proposal` (the default):
    /// each generator proposal's change, so successive proposals of one
    /// episode add up (a layer of five sub-tasks can grow an obstacle by
    /// five mutation steps). `layout`: also the total change from the layout
    /// the episode loaded, so every obstacle stays within `±β·max(|min|, |max|)`
    /// of where the task's environment put it however many proposals an
    /// episode makes (docs/benchmarks/pusher.md "Environment generator").
    pub eg_bound: EgBound,
    /// Which obstacles the generator sees and moves. `base` (the default):
    /// the three nearest the robot's base. `path`: the three nearest the
    /// object's straight line to the goal, the ones that can get in the
    /// push's way (docs/benchmarks/pusher.md "Environment generator").
    pub eg_select: EgSelect,
    /// Number of range-finder rays around the base in the observation. Default 16.
    pub n_rays: usize,
    /// Range of the rays in metres (readings are divided by it). Default 0.5.
    pub ray_range: f32,
    /// Cell size of the occupancy grid of the feasibility check, metres. Default 0.01.
    pub grid_cell: f32,
    /// While the agent pursues an interior sub-goal of the push phase (an
    /// object position, [`GoalEnv::pursue`](eatc_core::GoalEnv::pursue)),
    /// the observation's goal entries (the goal, object → goal, end
    /// effector → pre-push point) describe that sub-goal instead of the final
    /// goal, so that a push to a sub-goal looks to the agent exactly like a
    /// push to a nearer goal, with the reward and shaping it pays. With
    /// `false` they always show the final goal, which then disagrees with
    /// what the sub-task pays (docs/benchmarks/pusher.md). Default true.
    pub observe_pursued_goal: bool,
}

impl Default for PusherConfig {
    fn default() -> Self {
        PusherConfig {
            seed: 0,
            n_obstacles: 6,
            train_envs: 50,
            first_train_env: 0,
            tasks_per_train_env: 80,
            test_envs: 30,
            tasks_per_test_env: 1,
            heldout_tasks_per_train_env: 1,
            horizon: 800,
            subtask_budget: 200,
            goal_tolerance: 0.05,
            physics_dt: 0.025,
            action_repeat: 2,
            solver_iterations: 4,
            base_max_speed: 0.05,
            joint_max_speed: 1.5,
            exploration_scale: 0.3,
            eg_beta: 0.2,
            eg_bound: EgBound::Proposal,
            eg_select: EgSelect::Base,
            n_rays: 16,
            ray_range: 0.5,
            grid_cell: 0.01,
            observe_pursued_goal: true,
        }
    }
}

/// Which obstacles the generator sees and moves ([`PusherConfig::eg_select`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EgSelect {
    /// The three obstacles nearest the robot's base.
    #[default]
    Base,
    /// The three obstacles nearest the segment from the object to the goal.
    Path,
}

/// What the generator's Eq. 5 bound limits ([`PusherConfig::eg_bound`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EgBound {
    /// Each proposal's change (Δθ of one generator step).
    #[default]
    Proposal,
    /// Each proposal's change and the total change from the episode's layout.
    Layout,
}

fn bad(field: &'static str, value: impl std::fmt::Display, reason: &'static str) -> PusherError {
    PusherError::InvalidConfig {
        field,
        value: value.to_string(),
        reason,
    }
}

impl PusherConfig {
    /// Simulated seconds per environment step (`physics_dt · action_repeat`).
    pub fn step_seconds(&self) -> f32 {
        self.physics_dt * self.action_repeat as f32
    }

    /// Check every field's range.
    pub fn validate(&self) -> Result<(), PusherError> {
        let positive = |field, v: f32| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(field, v, "must be finite and > 0"))
            }
        };
        if self.n_obstacles > 64 {
            return Err(bad("n_obstacles", self.n_obstacles, "must be <= 64"));
        }
        for (field, v) in [
            ("train_envs", self.train_envs),
            ("tasks_per_train_env", self.tasks_per_train_env),
            ("test_envs", self.test_envs),
            ("tasks_per_test_env", self.tasks_per_test_env),
            (
                "heldout_tasks_per_train_env",
                self.heldout_tasks_per_train_env,
            ),
            ("horizon", self.horizon),
            ("subtask_budget", self.subtask_budget),
            ("action_repeat", self.action_repeat),
            ("solver_iterations", self.solver_iterations),
        ] {
            if v == 0 {
                return Err(bad(field, v, "must be >= 1"));
            }
        }
        if self.train_envs >= 1 << 20 || self.test_envs >= 1 << 20 {
            return Err(bad(
                "train_envs/test_envs",
                self.train_envs.max(self.test_envs),
                "must be < 2^20",
            ));
        }
        if self.first_train_env.saturating_add(self.train_envs) >= 1 << 20 {
            return Err(bad(
                "first_train_env",
                self.first_train_env,
                "plus train_envs must be < 2^20",
            ));
        }
        positive("goal_tolerance", self.goal_tolerance)?;
        positive("physics_dt", self.physics_dt)?;
        if self.physics_dt > 0.1 {
            return Err(bad("physics_dt", self.physics_dt, "must be <= 0.1 s"));
        }
        positive("base_max_speed", self.base_max_speed)?;
        positive("joint_max_speed", self.joint_max_speed)?;
        positive("ray_range", self.ray_range)?;
        if !(self.exploration_scale.is_finite() && self.exploration_scale >= 0.0) {
            return Err(bad(
                "exploration_scale",
                self.exploration_scale,
                "must be finite and >= 0",
            ));
        }
        if !(self.eg_beta.is_finite() && (0.0..=1.0).contains(&self.eg_beta)) {
            return Err(bad(
                "eg_beta",
                self.eg_beta,
                "must lie in [0, 1] (paper Eq. 5)",
            ));
        }
        if self.n_rays == 0 || self.n_rays > 256 {
            return Err(bad("n_rays", self.n_rays, "must lie in 1..=256"));
        }
        if !(self.grid_cell.is_finite() && (0.002..=0.05).contains(&self.grid_cell)) {
            return Err(bad(
                "grid_cell",
                self.grid_cell,
                "must lie in [0.002, 0.05] m",
            ));
        }
        Ok(())
    }
}
