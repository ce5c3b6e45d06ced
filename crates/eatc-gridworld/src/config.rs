//! The three tasks and the configuration of a gridworld suite.

use crate::cell::Cell;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Which compositional task (paper Fig. 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TaskKind {
    /// Pick up wood, place it on metal (→ axe), place the axe on the deer.
    Hunting,
    /// Eat two food items (2 points each) while a predator chases the agent.
    Scavenging,
    /// Pick up lettuce, place it on the tomato (→ salad), place the salad on the plate.
    Salad,
}

impl TaskKind {
    /// All tasks, in registry order.
    pub const ALL: [TaskKind; 3] = [TaskKind::Hunting, TaskKind::Scavenging, TaskKind::Salad];

    /// The registered environment name (`gridworld-hunting`, ...).
    pub const fn env_name(self) -> &'static str {
        match self {
            TaskKind::Hunting => "gridworld-hunting",
            TaskKind::Scavenging => "gridworld-scavenging",
            TaskKind::Salad => "gridworld-salad",
        }
    }

    /// Number of key steps (= planner phases).
    pub const fn key_steps(self) -> usize {
        match self {
            TaskKind::Hunting | TaskKind::Salad => 3,
            TaskKind::Scavenging => 2,
        }
    }

    /// Human-readable description of key step `k` (`k < key_steps()`).
    pub const fn key_step_name(self, k: usize) -> &'static str {
        match (self, k) {
            (TaskKind::Hunting, 0) => "pick up the wood",
            (TaskKind::Hunting, 1) => "place the wood on the metal (make an axe)",
            (TaskKind::Hunting, _) => "place the axe on the deer (hunt it)",
            (TaskKind::Scavenging, 0) => "eat a first food",
            (TaskKind::Scavenging, _) => "eat a second food",
            (TaskKind::Salad, 0) => "pick up the lettuce",
            (TaskKind::Salad, 1) => "place the lettuce on the tomato (make a salad)",
            (TaskKind::Salad, _) => "place the salad on the plate (deliver it)",
        }
    }

    /// What the agent must carry while it pursues the sub-goals of phase
    /// `phase` (the object that the phase's key step places): hunting and
    /// salad carry the wood / lettuce in phase 1 and the axe / salad in phase
    /// 2; nothing is required in phase 0 and in scavenging.
    pub const fn carried_in_phase(self, phase: usize) -> Option<Cell> {
        match (self, phase) {
            (TaskKind::Hunting, 1) => Some(Cell::Wood),
            (TaskKind::Hunting, 2) => Some(Cell::Axe),
            (TaskKind::Salad, 1) => Some(Cell::Lettuce),
            (TaskKind::Salad, 2) => Some(Cell::Salad),
            _ => None,
        }
    }

    /// Reward of one key step (scavenging: 2 points per food, paper Fig. 4).
    pub const fn key_step_reward(self) -> f32 {
        match self {
            TaskKind::Scavenging => 2.0,
            TaskKind::Hunting | TaskKind::Salad => 1.0,
        }
    }
}

impl fmt::Display for TaskKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.env_name())
    }
}

/// An unknown task / environment name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown gridworld environment `{0}`; known: gridworld-hunting, gridworld-scavenging, gridworld-salad")]
pub struct UnknownTask(pub String);

impl FromStr for TaskKind {
    type Err = UnknownTask;
    /// Accepts the registered name (`gridworld-hunting`) or the bare task
    /// name (`hunting`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bare = s.strip_prefix("gridworld-").unwrap_or(s);
        match bare {
            "hunting" => Ok(TaskKind::Hunting),
            "scavenging" => Ok(TaskKind::Scavenging),
            "salad" | "salad-making" => Ok(TaskKind::Salad),
            _ => Err(UnknownTask(s.to_string())),
        }
    }
}

/// Configuration of a gridworld suite. Every field has a default; a config file
/// may give any subset (`#[serde(default)]`), unknown fields are rejected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridConfig {
    /// Seed of the suite: every layout and task is a pure function of it.
    /// Default 0.
    pub seed: u64,
    /// Training environments (layouts). Default 250 (paper App. A.2).
    pub train_envs: usize,
    /// Tasks per training environment. Default 1 (paper: one task each).
    pub tasks_per_train_env: usize,
    /// Held-out test environments. Default 100 (paper App. A.2).
    pub test_envs: usize,
    /// Tasks per test environment. Default 1.
    pub tasks_per_test_env: usize,
    /// New tasks per training environment for the held-out-task split. Default 1.
    pub heldout_tasks_per_train_env: usize,
    /// Episode horizon in steps (truncation). Default 200 (paper: not given).
    pub horizon: usize,
    /// τ_max, the step budget of one sub-task. Default 40 (paper: not given).
    pub subtask_budget: usize,
    /// Scale of the exploration reward: entering a cell not yet visited in
    /// this episode pays `exploration_scale * 0.01`. Default 0.3 (paper App. A.5:
    /// 0.3 for EAT-C/ALP-GMM/POET, 8.0 for HRL/VDS/Ecological RL).
    pub exploration_scale: f32,
    /// Trees per layout (movable obstacles). Default 4.
    pub trees: usize,
    /// Stones per layout (movable obstacles). Default 4.
    pub stones: usize,
    /// Interior wall segments per layout, each 3 cells long. Default 2.
    pub wall_segments: usize,
    /// Probability that the deer tries a random move in a step. Default 0.2 (docs/DESIGN.md §4.1).
    pub deer_move_prob: f32,
    /// The deer never leaves the cells within this Manhattan distance of its
    /// start cell, so the hunting phase target stays meaningful. Default 2.
    pub deer_leash: u8,
    /// The predator acts on every `predator_period`-th step. Default 2 (half
    /// the agent's speed, so the agent can evade it).
    pub predator_period: u32,
    /// Probability that an acting predator moves at random instead of
    /// towards the agent. Default 0.25 (docs/DESIGN.md §4.1).
    pub predator_random_prob: f32,
    /// Minimum Manhattan distance between the agent's and the predator's start
    /// cells. Default 6.
    pub predator_min_distance: u32,
}

impl Default for GridConfig {
    fn default() -> Self {
        GridConfig {
            seed: 0,
            train_envs: 250,
            tasks_per_train_env: 1,
            test_envs: 100,
            tasks_per_test_env: 1,
            heldout_tasks_per_train_env: 1,
            horizon: 200,
            subtask_budget: 40,
            exploration_scale: 0.3,
            trees: 4,
            stones: 4,
            wall_segments: 2,
            deer_move_prob: 0.2,
            deer_leash: 2,
            predator_period: 2,
            predator_random_prob: 0.25,
            predator_min_distance: 6,
        }
    }
}

/// The exploration reward for entering a new cell, per unit of `exploration_scale`.
pub const EXPLORATION_UNIT: f32 = 0.01;

/// A configuration value that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// A field has an invalid value.
    #[error("invalid gridworld config: field `{field}` = {value}: {reason}")]
    InvalidConfig {
        /// The field name.
        field: &'static str,
        /// The rejected value, printed.
        value: String,
        /// Why.
        reason: &'static str,
    },
    /// Layout or task generation found no feasible placement.
    #[error("could not generate a feasible {what} for seed {seed}, index {index}")]
    Generation {
        /// `layout` or `task`.
        what: &'static str,
        /// Suite seed.
        seed: u64,
        /// Environment index.
        index: usize,
    },
}

impl GridConfig {
    /// Check every field; the first bad one is reported.
    pub fn validate(&self) -> Result<(), GridError> {
        let bad = |field, value: String, reason| {
            Err(GridError::InvalidConfig {
                field,
                value,
                reason,
            })
        };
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
        ] {
            if v == 0 {
                return bad(field, v.to_string(), "must be > 0");
            }
        }
        if self.trees + self.stones > crate::cell::MAX_OBSTACLES {
            return bad(
                "trees + stones",
                (self.trees + self.stones).to_string(),
                "at most 16 movable obstacles",
            );
        }
        if self.trees + self.stones + 3 * self.wall_segments > 30 {
            return bad(
                "wall_segments",
                self.wall_segments.to_string(),
                "obstacles and walls may fill at most 30 of the 64 interior cells",
            );
        }
        if !self.exploration_scale.is_finite() || self.exploration_scale < 0.0 {
            return bad(
                "exploration_scale",
                self.exploration_scale.to_string(),
                "must be finite and >= 0",
            );
        }
        for (field, p) in [
            ("deer_move_prob", self.deer_move_prob),
            ("predator_random_prob", self.predator_random_prob),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return bad(field, p.to_string(), "must be a probability in [0, 1]");
            }
        }
        if self.predator_period == 0 {
            return bad("predator_period", "0".into(), "must be > 0");
        }
        if self.predator_min_distance > 12 {
            return bad(
                "predator_min_distance",
                self.predator_min_distance.to_string(),
                "must be <= 12 on the 8x8 interior",
            );
        }
        Ok(())
    }
}
