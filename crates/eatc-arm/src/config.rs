//! Configuration of the arm environment ([`ArmConfig`]).

use crate::diffik::DiffIkConfig;
use crate::ik::IkConfig;
use crate::rrt::RrtConfig;
use crate::ArmError;
use serde::{Deserialize, Serialize};

/// How actions drive the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ActionMode {
    /// 3 dims in [−1, 1]: end-effector velocity (scaled by `max_ee_speed`,
    /// norm-clipped), turned into joint velocities by the differential-IK QP.
    #[default]
    CartesianVelocity,
    /// dof dims in [−1, 1]: joint velocities as fractions of each joint's
    /// velocity limit (clipped at the position limits).
    JointVelocity,
}

/// Which check a task of the suite must pass before it is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum TaskCheck {
    /// A bounded RRT-Connect path in joint space from the start to a goal
    /// configuration (the feasibility check of the environment generator).
    Rrt,
    /// The RRT path, and the scripted controller ([`RrtFollower`](crate::RrtFollower))
    /// solves the task through the Cartesian action interface within the
    /// horizon (so every task is solvable by the agent's own actions; about
    /// 10–20 ms more per generated task).
    #[default]
    RrtAndScripted,
}

/// Axis-aligned bounds in the root frame (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bounds3 {
    /// Lower corner.
    pub low: [f64; 3],
    /// Upper corner.
    pub high: [f64; 3],
}

/// Ranges of the obstacle parameters θ_i = (x, y, z, s): centre and cube edge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObstacleRanges {
    /// Lower end of the initial sampling range (default `[0.30, −0.45, 0.10, 0.06]`).
    pub init_low: [f64; 4],
    /// Upper end of the initial sampling range (default `[0.75, 0.45, 0.70, 0.14]`).
    pub init_high: [f64; 4],
    /// Smallest valid value (default `[0.15, −0.60, 0.00, 0.02]`; Table 3's "minimal value").
    pub min: [f64; 4],
    /// Largest valid value (default `[0.90, 0.60, 1.00, 0.20]`; Table 3's "maximal value").
    pub max: [f64; 4],
    /// Eq. 5 bound of one generator change per parameter (default
    /// `[0.03, 0.03, 0.03, 0.02]` m; β = step / half of the valid range,
    /// i.e. β ≈ (0.08, 0.05, 0.06, 0.22)).
    pub step: [f64; 4],
}

impl Default for ObstacleRanges {
    fn default() -> Self {
        ObstacleRanges {
            init_low: [0.30, -0.45, 0.10, 0.06],
            init_high: [0.75, 0.45, 0.70, 0.14],
            min: [0.15, -0.60, 0.00, 0.02],
            max: [0.90, 0.60, 1.00, 0.20],
            step: [0.03, 0.03, 0.03, 0.02],
        }
    }
}

/// Configuration of [`ArmEnv`](crate::ArmEnv). Every field has a default; the
/// paper (App. A.3) fixes only the 5 obstacles and the 100 test tasks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmConfig {
    /// Seed of the task suite (default 0).
    pub seed: u64,
    /// Number of cube obstacles (default 5, paper A.3).
    pub obstacles: usize,
    /// Control period: simulated seconds per environment step (default 0.05 s = 20 Hz).
    pub control_period: f64,
    /// End-effector speed at a unit Cartesian action (m/s; default 0.5).
    pub max_ee_speed: f64,
    /// Action mode (default Cartesian velocity).
    pub action_mode: ActionMode,
    /// Episode horizon in steps (default 200 = 10 s).
    pub horizon: usize,
    /// τ_max, steps per sub-task (default 50).
    pub subtask_budget: usize,
    /// ε: goal tolerance (m; default 0.03).
    pub goal_tolerance: f64,
    /// Training environments (obstacle layouts; default 50).
    pub train_envs: usize,
    /// Tasks (start, goal) per training environment (default 20).
    pub tasks_per_train_env: usize,
    /// New tasks per training environment for the held-out-task split (default 2).
    pub heldout_tasks_per_train_env: usize,
    /// Held-out test environments, one task each (default 100, paper A.3).
    pub test_tasks: usize,
    /// Scale of the goal-distance shaping term
    /// `goal_shaping_scale · (d_{t−1} − d_t) / goal_shaping_unit`, d = distance
    /// of the end effector to the goal (default 1.0: 0.5 per step at full speed
    /// straight at the goal, 13 over the average 0.66 m reach; 0 switches it off).
    /// Potential-based (Ng et al. 1999): it sums to `scale · (d_0 − d_T) / unit`
    /// over an episode, so it does not change which policies are optimal.
    pub goal_shaping_scale: f64,
    /// Distance unit of the shaping term (m; default 0.05, the unit the pusher's
    /// shaping uses, ≈ one full-speed step of 0.025 m twice over).
    pub goal_shaping_unit: f64,
    /// Scale of the speed-only exploration term
    /// `exploration_scale · 0.01 · min(1, ‖Δp_TCP‖ / (max_ee_speed · dt))`
    /// (the paper's "small instantaneous reward after taking any action",
    /// App. D; its factor is 0.3 for EAT-C). Default **0**: it pays for moving
    /// in any direction — away from the goal or into a cube — so it says nothing
    /// about the task; the goal-distance shaping replaces it. Kept as an option
    /// for the paper's per-method factors.
    pub exploration_scale: f64,
    /// Reward for reaching the final goal (default 150, paid once by the
    /// environment on the step that reaches it).
    pub success_reward: f64,
    /// Reward added on the step that ends in a collision (the episode
    /// terminates). Default −10: 20 full-speed steps of shaping progress, so
    /// that colliding is clearly worse than stopping short of a cube, yet small
    /// against the 150 of a success.
    pub collision_reward: f64,
    /// Smallest start-to-goal distance of the end effector (m; default 0.25).
    pub min_goal_distance: f64,
    /// Workspace = goal / sub-goal space (default x ∈ [0.1, 0.85], y ∈ [−0.6, 0.6], z ∈ [0.02, 1.0]).
    pub workspace: Bounds3,
    /// Obstacle parameter ranges and generator steps.
    pub obstacle_ranges: ObstacleRanges,
    /// Floor at z = 0 checked against every body but the base (default true).
    pub floor: bool,
    /// Rest posture for the QP's posture term (`None`: the centre of the joint ranges).
    pub rest_posture: Option<Vec<f64>>,
    /// Differential-IK QP weights.
    pub diffik: DiffIkConfig,
    /// Position IK (goal sampling).
    pub ik: IkConfig,
    /// RRT-Connect feasibility search.
    pub feasibility: RrtConfig,
    /// What a generated task must pass (default: RRT and the scripted
    /// controller; Cartesian action mode only — in joint-velocity mode the
    /// RRT path itself is followable and only the RRT is checked).
    pub task_check: TaskCheck,
}

impl Default for ArmConfig {
    fn default() -> Self {
        ArmConfig {
            seed: 0,
            obstacles: 5,
            control_period: 0.05,
            max_ee_speed: 0.5,
            action_mode: ActionMode::CartesianVelocity,
            horizon: 200,
            subtask_budget: 50,
            goal_tolerance: 0.03,
            train_envs: 50,
            tasks_per_train_env: 20,
            heldout_tasks_per_train_env: 2,
            test_tasks: 100,
            goal_shaping_scale: 1.0,
            goal_shaping_unit: 0.05,
            exploration_scale: 0.0,
            success_reward: 150.0,
            collision_reward: -10.0,
            min_goal_distance: 0.25,
            workspace: Bounds3 {
                low: [0.10, -0.60, 0.02],
                high: [0.85, 0.60, 1.00],
            },
            obstacle_ranges: ObstacleRanges::default(),
            floor: true,
            rest_posture: None,
            diffik: DiffIkConfig::default(),
            ik: IkConfig::default(),
            feasibility: RrtConfig::default(),
            task_check: TaskCheck::default(),
        }
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), ArmError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ArmError::Config {
            field,
            value: v.to_string(),
            reason: "must be finite and > 0",
        })
    }
}

fn nonzero(field: &'static str, v: usize) -> Result<(), ArmError> {
    if v > 0 {
        Ok(())
    } else {
        Err(ArmError::Config {
            field,
            value: v.to_string(),
            reason: "must be > 0",
        })
    }
}

impl ArmConfig {
    /// Check every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ArmError> {
        positive("control_period", self.control_period)?;
        positive("max_ee_speed", self.max_ee_speed)?;
        positive("goal_tolerance", self.goal_tolerance)?;
        positive("goal_shaping_unit", self.goal_shaping_unit)?;
        positive("feasibility.step", self.feasibility.step)?;
        positive("feasibility.resolution", self.feasibility.resolution)?;
        for (f, v) in [
            ("obstacles", self.obstacles),
            ("horizon", self.horizon),
            ("subtask_budget", self.subtask_budget),
            ("train_envs", self.train_envs),
            ("tasks_per_train_env", self.tasks_per_train_env),
            (
                "heldout_tasks_per_train_env",
                self.heldout_tasks_per_train_env,
            ),
            ("test_tasks", self.test_tasks),
        ] {
            nonzero(f, v)?;
        }
        for (f, v) in [
            ("goal_shaping_scale", self.goal_shaping_scale),
            ("exploration_scale", self.exploration_scale),
            ("success_reward", self.success_reward),
            ("collision_reward", self.collision_reward),
            ("min_goal_distance", self.min_goal_distance),
        ] {
            if !v.is_finite() {
                return Err(ArmError::Config {
                    field: f,
                    value: v.to_string(),
                    reason: "must be finite",
                });
            }
        }
        let w = &self.workspace;
        if !(0..3).all(|i| w.low[i].is_finite() && w.high[i].is_finite() && w.low[i] < w.high[i]) {
            return Err(ArmError::Config {
                field: "workspace",
                value: format!("{w:?}"),
                reason: "needs finite low < high per axis",
            });
        }
        let r = &self.obstacle_ranges;
        let ok = (0..4).all(|i| {
            let vals = [r.min[i], r.init_low[i], r.init_high[i], r.max[i], r.step[i]];
            vals.iter().all(|v| v.is_finite())
                && r.min[i] <= r.init_low[i]
                && r.init_low[i] <= r.init_high[i]
                && r.init_high[i] <= r.max[i]
                && r.step[i] >= 0.0
        }) && r.min[3] > 0.0;
        if !ok {
            return Err(ArmError::Config {
                field: "obstacle_ranges",
                value: format!("{r:?}"),
                reason: "needs finite min <= init_low <= init_high <= max, step >= 0, min size > 0",
            });
        }
        Ok(())
    }
}
