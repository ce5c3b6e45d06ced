//! The trainer's typed configuration (paper Alg. 3–5 and App. C; SPEC §2).

use serde::{Deserialize, Serialize};

/// Which components are on (paper Table 2). Ablations are switches of the same
/// trainer, not separate code paths.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Full EAT-C: planner (depth K) and environment generator.
    Eatc,
    /// EAT-C without the environment generator.
    NoEg,
    /// EAT-C without the planner: layer 0 only, generator on.
    NoPlanner,
    /// Plain goal-conditioned SAC: neither planner nor generator.
    Sac,
}

impl Method {
    /// All methods, in the paper's Table 2 order.
    pub const ALL: [Method; 4] = [Method::Eatc, Method::NoEg, Method::NoPlanner, Method::Sac];

    /// Whether the environment generator perturbs sub-tasks.
    pub fn uses_generator(self) -> bool {
        matches!(self, Method::Eatc | Method::NoPlanner)
    }

    /// Whether the planner builds a sub-goal tree.
    pub fn uses_planner(self) -> bool {
        matches!(self, Method::Eatc | Method::NoEg)
    }

    /// The name used on the command line and in run folders.
    pub fn name(self) -> &'static str {
        match self {
            Method::Eatc => "eatc",
            Method::NoEg => "no-eg",
            Method::NoPlanner => "no-planner",
            Method::Sac => "sac",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Method::ALL.iter().map(|m| m.name()).collect();
                format!("unknown method `{s}`; known: {}", names.join(", "))
            })
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Trainer settings. Every field has the paper's value (or the documented
/// choice where the paper is silent) as its default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainerConfig {
    /// Method / ablation switch. Default `eatc`.
    pub method: Method,
    /// Tree depth K (T = 2^K bottom-layer sub-tasks per phase). Default 3.
    pub depth: usize,
    /// Episodes n per sampled task (Alg. 3). Default 3 (SPEC §2).
    pub episodes_per_task: usize,
    /// REACH re-plans per layer before the layer is given up. Default 2.
    pub max_replans: usize,
    /// Extra cost of a failed segment, as a multiple of its budget (the
    /// failure cost is budget × (1 + this)). Default 1.0 (SPEC §2: τ_max penalty).
    pub failure_penalty: f32,
    /// Gradient updates of the agent per environment step collected. Default 1.0.
    pub updates_per_step: f32,
    /// Environment-step budget of the run.
    pub total_env_steps: u64,
    /// Evaluate every this many environment steps (and at the end).
    pub eval_every: u64,
    /// Tasks per evaluation split (held-out environments; training environments
    /// with new tasks). Default 20.
    pub eval_tasks: usize,
    /// Write a checkpoint every this many environment steps (and at the end).
    pub checkpoint_every: u64,
    /// Capacity of the planner's data set D_p (oldest dropped first).
    pub planner_data_capacity: usize,
}

impl Default for TrainerConfig {
    fn default() -> Self {
        TrainerConfig {
            method: Method::Eatc,
            depth: 3,
            episodes_per_task: 3,
            max_replans: 2,
            failure_penalty: 1.0,
            updates_per_step: 1.0,
            total_env_steps: 1_000_000,
            eval_every: 20_000,
            eval_tasks: 20,
            checkpoint_every: 50_000,
            planner_data_capacity: 20_000,
        }
    }
}

impl TrainerConfig {
    /// The tree depth actually used (0 when the method has no planner).
    pub fn effective_depth(&self) -> usize {
        if self.method.uses_planner() {
            self.depth
        } else {
            0
        }
    }

    /// Check value ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), String> {
        if self.depth > 8 {
            return Err(format!("trainer.depth = {} (at most 8)", self.depth));
        }
        if self.episodes_per_task == 0 {
            return Err("trainer.episodes_per_task = 0 (at least 1)".into());
        }
        if !(self.updates_per_step >= 0.0 && self.updates_per_step.is_finite()) {
            return Err(format!(
                "trainer.updates_per_step = {} (finite, >= 0)",
                self.updates_per_step
            ));
        }
        if self.failure_penalty.is_nan() || self.failure_penalty < 0.0 {
            return Err(format!(
                "trainer.failure_penalty = {} (>= 0)",
                self.failure_penalty
            ));
        }
        if self.eval_every == 0 || self.checkpoint_every == 0 {
            return Err("trainer.eval_every and trainer.checkpoint_every must be > 0".into());
        }
        if self.planner_data_capacity == 0 {
            return Err("trainer.planner_data_capacity = 0 (at least 1)".into());
        }
        Ok(())
    }
}
