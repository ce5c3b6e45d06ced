//! POET's typed configuration (paper Table 4; App. A.4–A.5).

use serde::{Deserialize, Serialize};

/// POET settings. Defaults are the paper's Table 4 values where it lists one,
/// otherwise the documented choice of `docs/baselines/poet.md`.
///
/// Scores (reproduction threshold, minimal criterion) are on a `[0, 150]`
/// scale: see [`super::episode_score`] (POET strategy) and
/// [`super::PoetMutation`] (generator: 150 × sub-task success rate).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PoetConfig {
    /// Population capacity ("max num envs", Table 4): at most this many
    /// environment–agent pairs at once; the oldest are retired beyond it.
    /// For [`super::PoetMutation`]: capacity of its archive of mutations.
    /// Default 40.
    pub max_envs: usize,
    /// Memory cap on the pairs that hold a live agent (each a full SAC learner
    /// with its replay buffer). The population holds
    /// `min(max_envs, max_active)` pairs. Default 8 (see docs/baselines/poet.md).
    pub max_active: usize,
    /// Child environments tried per reproduction ("max children", Table 4).
    /// Default 8.
    pub max_children: usize,
    /// Children admitted per reproduction (POET's `max_admitted`; not in
    /// Table 4). Default 1, the original code's value.
    pub max_admitted: usize,
    /// A pair may reproduce when its agent's score on its own environment is
    /// at least this (Table 4: 80). Default 80.
    pub reproduction_threshold: f32,
    /// k of the novelty score: mean distance to the k nearest archived θ
    /// (Table 4: 6). Default 6.
    pub novelty_k: usize,
    /// Lower bound of the minimal criterion (Table 4: 10): a child whose score
    /// under its parent's agent is below it is too hard. Default 10.
    pub mc_low: f32,
    /// Upper bound of the minimal criterion (Table 4: 130): a child scored
    /// above it is too easy. Default 130.
    pub mc_high: f32,
    /// Mutation step as a fraction of each parameter's range (N_devi, Table 4
    /// and App. A.4: 0.1). Default 0.1.
    pub mutation_step: f32,
    /// Reproduce every this many POET iterations (POET's mutation interval;
    /// not in Table 4). Default 5.
    pub n_mutation: u64,
    /// Transfer agents between pairs every this many POET iterations
    /// (N_transfer, Table 4: 25). Default 25.
    pub n_transfer: u64,
    /// Training episodes of every pair in one POET iteration. Default 2.
    pub episodes_per_iteration: usize,
    /// Deterministic episodes that score an agent on an environment θ
    /// (reproduction eligibility, minimal criterion, transfer). Default 3.
    pub score_episodes: usize,
    /// Count the steps of scoring episodes into the environment-step budget
    /// (they are real environment interactions). Default `true`.
    pub count_score_steps: bool,
    /// Tries at finding a training task on which a pair's θ is feasible (θ is
    /// rejected on tasks whose start or goal it covers); after that the task's
    /// own layout is used. Default 10.
    pub task_tries: usize,
    /// [`super::PoetMutation`] only: sub-tasks each candidate mutation is
    /// proposed for before its minimal criterion is checked. Default 4.
    pub mutation_trials: usize,
}

impl Default for PoetConfig {
    fn default() -> Self {
        PoetConfig {
            max_envs: 40,
            max_active: 8,
            max_children: 8,
            max_admitted: 1,
            reproduction_threshold: 80.0,
            novelty_k: 6,
            mc_low: 10.0,
            mc_high: 130.0,
            mutation_step: 0.1,
            n_mutation: 5,
            n_transfer: 25,
            episodes_per_iteration: 2,
            score_episodes: 3,
            count_score_steps: true,
            task_tries: 10,
            mutation_trials: 4,
        }
    }
}

impl PoetConfig {
    /// The population size actually kept: `min(max_envs, max_active)`.
    pub fn capacity(&self) -> usize {
        self.max_envs.min(self.max_active)
    }

    /// Check value ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("max_envs", self.max_envs),
            ("max_active", self.max_active),
            ("max_children", self.max_children),
            ("max_admitted", self.max_admitted),
            ("novelty_k", self.novelty_k),
            ("episodes_per_iteration", self.episodes_per_iteration),
            ("score_episodes", self.score_episodes),
            ("task_tries", self.task_tries),
            ("mutation_trials", self.mutation_trials),
        ];
        for (name, v) in positive {
            if v == 0 {
                return Err(format!("poet.{name} = 0 (must be >= 1)"));
            }
        }
        if self.n_mutation == 0 {
            return Err("poet.n_mutation = 0 (must be >= 1)".into());
        }
        if self.n_transfer == 0 {
            return Err("poet.n_transfer = 0 (must be >= 1)".into());
        }
        if self.mc_low.is_nan() || self.mc_high.is_nan() || self.mc_low >= self.mc_high {
            return Err(format!(
                "poet.mc_low = {} (must be < poet.mc_high = {})",
                self.mc_low, self.mc_high
            ));
        }
        for (name, v) in [
            ("mc_low", self.mc_low),
            ("mc_high", self.mc_high),
            ("reproduction_threshold", self.reproduction_threshold),
        ] {
            if !(0.0..=150.0).contains(&v) {
                return Err(format!("poet.{name} = {v} (must be in [0, 150])"));
            }
        }
        if !(self.mutation_step > 0.0 && self.mutation_step <= 1.0) {
            return Err(format!(
                "poet.mutation_step = {} (must be in (0, 1], a fraction of each parameter's range)",
                self.mutation_step
            ));
        }
        Ok(())
    }
}
